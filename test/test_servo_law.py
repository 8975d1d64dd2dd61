"""The cooperative servo's control law, ROS-free (coop_kinematics/servo/): exact values.

Robots: the seed pair 3TR (tool) + 2R (part), exactly determined (6 x 6), part base 1.2 m
along x and turned to face the tool robot; and a redundant pair, a UR5 (tool) and a Franka
Panda (part) from example-robot-data (6 + 7 = 13 joints).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pinocchio_reference import example_robot_chain, example_robot_urdf

from coop_kinematics import Cooperation, load_robot
from coop_kinematics.rotation import rotation_from_rpy
from coop_kinematics.servo import (
    CommandFrame,
    CooperativeServo,
    JointLimitSet,
    PoseCommand,
    Refusal,
    RefusalReason,
    ServoConfig,
    ServoState,
    TwistCommand,
    limits_from_model,
    pose_command,
    twist_command,
)
from coop_kinematics.servo.law import (
    column_scale,
    damping_factors,
    pose_error,
    rotation_vector,
    solve_relative_velocity,
)
from coop_kinematics.servo.limits import acceleration_ramp, uniform_scale, velocity_bounds

DT = 0.01
SECOND = 1_000_000_000
T0 = 5 * SECOND  # a clock origin away from zero (zero stamps mean "now")


def pose_matrix(xyz_rpy: list[float]) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = rotation_from_rpy(*xyz_rpy[3:])
    pose[:3, 3] = xyz_rpy[:3]
    return pose


@pytest.fixture(scope="module")
def seed_pair() -> Cooperation:
    coop = Cooperation(load_robot("3tr"), load_robot("2r"), np.eye(4),
                       pose_matrix([1.2, 0.0, 0.0, 0.0, 0.0, math.pi]))
    return coop


@pytest.fixture(scope="module")
def arm_pair() -> Cooperation:
    robots = []
    for name in ("ur5", "panda"):
        base, tip, _ = example_robot_chain(name)
        robots.append(load_robot(str(example_robot_urdf(name)), base_link=base, tip_link=tip))
    coop = Cooperation(*robots, np.eye(4), pose_matrix([0.9, 0.0, 0.0, 0.0, 0.0, math.pi]))
    return coop


SEED_LIMITS = JointLimitSet(
    lower=[-0.5, -0.5, -0.5, -3.0, -3.0, -3.0],
    upper=[0.5, 0.5, 0.5, 3.0, 3.0, 3.0],
    velocity=[0.25, 0.25, 0.25, 1.0, 1.0, 1.0],
    acceleration=[2.0, 2.0, 2.0, 5.0, 5.0, 5.0],
)
SEED_Q = (np.array([0.0, 0.0, 0.0, 0.1]), np.array([0.6, 0.2]))  # sigma_min 0.41


def arm_limits(coop: Cooperation) -> JointLimitSet:
    n = coop.n_joints
    return JointLimitSet(np.full(n, -2.8), np.full(n, 2.8), np.full(n, 2.0), np.full(n, 10.0))


ARM_Q = (np.array([0.3, -1.2, 1.5, -1.8, -1.5, 0.2]),
         np.array([0.1, 0.3, -0.2, -2.0, 0.1, 2.2, 0.5]))  # sigma_min 0.39


def relative_jacobian(coop: Cooperation, q_tool, q_part) -> np.ndarray:
    return coop.evaluate(q_tool, None, None, q_part, None, None).jacobian


def live_twist(servo: CooperativeServo, now: int, values, frame: str = "part") -> None:
    command = twist_command(now, frame, values, "part", "tool")
    assert servo.accept(command, now) is None


# ----------------------------------------------------------------------------- the solve


@pytest.mark.parametrize("seed", range(5))
def test_dls_equals_numpy_least_squares_away_from_singularities(seed_pair, seed):
    rng = np.random.default_rng(seed)
    q_tool = np.concatenate((rng.uniform(-0.3, 0.3, 3), rng.uniform(-1, 1, 1)))
    q_part = np.array([rng.uniform(0.5, 1.4), rng.uniform(-1.0, 1.0)])
    jac = relative_jacobian(seed_pair, q_tool, q_part)
    v = rng.normal(size=6)
    solution = solve_relative_velocity(jac, v, np.ones(6), 0.1, 0.1)
    assert solution.sigma_min > 0.1 and solution.damping == 0.0
    expected = np.linalg.lstsq(jac, v, rcond=None)[0]
    np.testing.assert_allclose(solution.qd, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    np.testing.assert_allclose(jac @ solution.qd, v, rtol=0, atol=1e-12)


@pytest.mark.parametrize("share", [0.5, 0.2, 0.9])
def test_weighted_dls_on_a_redundant_pair_equals_least_squares_of_the_scaled_problem(
        arm_pair, share):
    jac = relative_jacobian(arm_pair, *ARM_Q)
    v = np.array([0.02, -0.01, 0.03, 0.1, -0.05, 0.2])
    d = column_scale(share, 6, 7)
    solution = solve_relative_velocity(jac, v, d, 0.1, 0.1)
    expected = d * np.linalg.lstsq(jac * d, v, rcond=None)[0]
    np.testing.assert_allclose(solution.qd, expected, rtol=0, atol=1e-13)
    np.testing.assert_allclose(jac @ solution.qd, v, rtol=0, atol=1e-13)


def test_damping_is_chiaverini_eq_15_zero_outside_and_continuous_at_the_threshold():
    sigma = np.array([0.5, 0.1, 0.099999, 0.05, 0.0])
    lam2 = damping_factors(sigma, 0.1, 0.2)
    np.testing.assert_allclose(
        lam2, [0.0, 0.0, (1 - 0.99999**2) * 0.04, 0.75 * 0.04, 0.04], rtol=1e-12, atol=0)
    assert lam2[2] < 1e-6  # continuous: vanishes as sigma reaches the threshold


def test_part_motion_share_changes_nothing_for_the_exactly_determined_seed_pair(seed_pair):
    jac = relative_jacobian(seed_pair, *SEED_Q)
    v = np.array([0.01, -0.02, 0.005, 0.02, -0.01, 0.05])
    reference = np.linalg.solve(jac, v)
    for share in (0.05, 0.2, 0.5, 0.8, 0.95):
        solution = solve_relative_velocity(jac, v, column_scale(share, 4, 2), 0.1, 0.1)
        assert solution.damping == 0.0
        np.testing.assert_allclose(solution.qd, reference, rtol=0, atol=1e-13)


def test_part_motion_share_moves_the_motion_between_the_robots_of_a_redundant_pair(arm_pair):
    jac = relative_jacobian(arm_pair, *ARM_Q)
    v = np.array([0.02, -0.01, 0.03, 0.1, -0.05, 0.2])
    fractions = []
    for share in (0.0, 0.25, 0.5, 0.75, 1.0):
        qd = solve_relative_velocity(jac, v, column_scale(share, 6, 7), 0.1, 0.1).qd
        np.testing.assert_allclose(jac @ qd, v, rtol=0, atol=1e-13)  # same relative motion
        fractions.append(np.linalg.norm(qd[6:]) / np.linalg.norm(qd))
        if share == 0.0:
            assert np.all(qd[6:] == 0.0)  # the part robot does not move at all
        if share == 1.0:
            assert np.all(qd[:6] == 0.0)  # the tool robot does not move at all
    assert fractions[0] == 0.0 and fractions[-1] == 1.0
    assert all(b > a for a, b in itertools.pairwise(fractions))


def test_null_space_motion_leaves_the_relative_twist_and_pulls_toward_mid_range(arm_pair):
    jac = relative_jacobian(arm_pair, *ARM_Q)
    q = np.concatenate(ARM_Q)
    limits = arm_limits(arm_pair)
    from coop_kinematics.servo.law import mid_range_velocity

    qd0 = mid_range_velocity(q, limits.lower, limits.upper, 1.0, np.full(13, np.inf))
    np.testing.assert_allclose(qd0, -q, rtol=0, atol=0)  # mid-range is 0 for +-2.8
    bounded = mid_range_velocity(q, limits.lower, limits.upper, 1.0, np.full(13, 0.5))
    np.testing.assert_array_equal(bounded, np.clip(-q, -0.5, 0.5))
    for share in (0.5, 0.3):
        solution = solve_relative_velocity(jac, np.zeros(6), column_scale(share, 6, 7), 0.1,
                                           0.1, secondary=qd0)
        np.testing.assert_allclose(jac @ solution.qd_null, 0.0, rtol=0, atol=1e-13)
        assert np.linalg.norm(solution.qd_null) > 0.1
        assert (q @ solution.qd_null) < 0.0  # d/dt (1/2 |q - q_mid|^2) < 0


def test_near_and_at_singularity_joint_speeds_stay_bounded_by_one_over_threshold(seed_pair):
    # q5 = 0 puts the part's q6 axis parallel to the tool's q4 axis: rank 5
    v = np.array([0.0, 0.0, 0.0, 0.3, 0.4, 0.5])
    for q5 in (0.0, 1e-9, 1e-4, 0.02, 0.05):
        jac = relative_jacobian(seed_pair, SEED_Q[0], np.array([q5, 0.2]))
        solution = solve_relative_velocity(jac, v, np.ones(6), 0.1, 0.1)
        assert solution.sigma_min < 0.1 and solution.damping > 0.0
        # with max_damping = threshold every direction's gain is at most 1 / threshold
        assert np.linalg.norm(solution.qd) <= np.linalg.norm(v) / 0.1 * (1 + 1e-12)
        assert np.isfinite(solution.qd).all()


@pytest.mark.parametrize("q5", [0.0, 1e-6, 0.03])
def test_servo_at_and_near_a_singularity_reads_singular_within_the_velocity_limits(
        seed_pair, q5):
    servo = new_servo(seed_pair, SEED_LIMITS)
    q = np.array([0.0, 0.0, 0.0, 0.1, q5, 0.2])
    v = np.array([0.05, -0.02, 0.03, 0.4, 0.3, -0.5])  # includes the lost direction
    states = []
    for _, _q, out in run_closed_loop(servo, q, 100, lambda s, now, k: live_twist(s, now, v)):
        states.append(out.state)
        assert np.all(np.abs(out.qd) <= SEED_LIMITS.velocity)
        assert out.damping > 0.0 or out.sigma_min_weighted >= 0.1
    assert states[0] is ServoState.SINGULAR
    assert states.count(ServoState.SINGULAR) >= 10


# ----------------------------------------------------------------------------- geometry


def test_rotation_vector_is_axis_times_angle_near_zero_and_near_pi():
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    for angle in (0.0, 1e-9, 1e-3, 1.0, 3.0, math.pi - 1e-7):
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        rot = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
        np.testing.assert_allclose(rotation_vector(rot), angle * axis, rtol=0, atol=2e-9)


def test_pose_error_is_position_difference_and_rotation_to_go_in_the_part_frame():
    current = pose_matrix([0.1, 0.2, 0.3, 0.2, -0.1, 0.4])
    turn = rotation_from_rpy(0.0, 0.0, 0.3)
    target = current.copy()
    target[:3, :3] = turn @ current[:3, :3]
    target[:3, 3] += [0.02, 0.0, -0.01]
    np.testing.assert_allclose(pose_error(current, target), [0.02, 0, -0.01, 0, 0, 0.3],
                               rtol=0, atol=1e-15)


# ----------------------------------------------------------------------------- limits


def test_braking_bound_is_eq_L1_and_never_passes_the_limit_in_one_period():
    limits = JointLimitSet([-1.0], [1.0], [2.0], [4.0])
    for q in (0.0, 0.9, 0.99, 0.99999, 1.0, 1.2):
        lo, hi = velocity_bounds(np.array([q]), limits, DT)
        d = 1.0 - q
        expected = 0.0 if d <= 0 else min(2.0, max(0.0, math.sqrt(8.0 * d) - 0.02))
        assert hi[0] == pytest.approx(expected, rel=1e-15, abs=0)
        assert q + hi[0] * DT <= 1.0 or d <= 0
        assert lo[0] < 0.0  # may always move away from the upper limit


def test_uniform_scale_and_ramp_keep_the_direction():
    qd = np.array([0.5, -2.0, 0.1])
    lo, hi = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0])
    assert uniform_scale(qd, lo, hi) == 0.5
    out, beta = acceleration_ramp(np.zeros(3), qd, np.array([10.0, 10.0, 10.0]), DT)
    assert beta == pytest.approx(0.05, rel=1e-15)
    np.testing.assert_allclose(out, 0.05 * qd, rtol=1e-15, atol=0)


def new_servo(coop, limits, **config) -> CooperativeServo:
    return CooperativeServo(coop, limits, ServoConfig(period_s=DT, **config))


def run_closed_loop(servo: CooperativeServo, q: np.ndarray, steps: int, command=None,
                    start: int = T0):
    """Steps the servo, integrating its output exactly (q += qd dt); yields (now, q, step)."""
    q = q.copy()
    for k in range(steps):
        now = start + k * round(DT * 1e9)
        if command is not None:
            command(servo, now, k)
        out = servo.step(now, q[: servo.n_tool], q[servo.n_tool:], True)
        yield now, q.copy(), out
        q += out.qd * DT


def test_twist_tracking_is_exact_at_the_state_it_was_computed_from(seed_pair):
    servo = new_servo(seed_pair, SEED_LIMITS)
    v = np.array([0.01, -0.005, 0.008, 0.02, -0.03, 0.05])
    tracked = 0
    for _now, q, out in run_closed_loop(servo, np.concatenate(SEED_Q), 300,
                                        lambda s, now, k: live_twist(s, now, v)):
        if out.state is ServoState.TRACKING:
            tracked += 1
            jac = relative_jacobian(seed_pair, q[:4], q[4:])
            np.testing.assert_allclose(jac @ out.qd, v, rtol=0, atol=1e-12)
    assert tracked >= 290  # after the acceleration ramp of the first periods


def test_tool_frame_twist_is_rotated_into_the_part_frame(seed_pair):
    servo = new_servo(seed_pair, SEED_LIMITS)
    pose = seed_pair.evaluate(*SEED_Q[:1], None, None, SEED_Q[1], None, None).pose
    v_tool = np.array([0.01, 0.02, -0.01, 0.03, 0.0, -0.02])
    live_twist(servo, T0, v_tool, frame="tool")
    assert servo.command.frame is CommandFrame.TOOL
    rot = pose[:3, :3]
    np.testing.assert_allclose(servo.desired_twist(pose),
                               np.concatenate((rot @ v_tool[:3], rot @ v_tool[3:])),
                               rtol=0, atol=1e-16)


def test_pose_target_2cm_10deg_away_converges_below_0p1mm_and_0p01deg(seed_pair):
    servo = new_servo(seed_pair, SEED_LIMITS, pose_gain=10.0)
    start = seed_pair.evaluate(SEED_Q[0], None, None, SEED_Q[1], None, None).pose
    target = start.copy()
    offset = np.array([0.012, -0.010, 0.0116])
    target[:3, 3] += 0.02 * offset / np.linalg.norm(offset)  # 2 cm
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    angle = math.radians(10.0)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    target[:3, :3] = (np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k) @ start[
        :3, :3]
    assert np.linalg.norm(target[:3, 3] - start[:3, 3]) == pytest.approx(0.02, rel=1e-14)

    def send(s, now, _k):
        assert s.accept(PoseCommand(now, target), now) is None

    errors = []
    for _, q, _out in run_closed_loop(servo, np.concatenate(SEED_Q), 300, send):
        pose = seed_pair.evaluate(q[:4], None, None, q[4:], None, None).pose
        err = pose_error(pose, target)
        errors.append((np.linalg.norm(err[:3]), np.linalg.norm(err[3:])))
    position, rotation = errors[-1]
    assert position < 1e-4 and math.degrees(rotation) < 0.01
    assert errors[0][0] == pytest.approx(0.02, rel=1e-12)
    assert math.degrees(errors[0][1]) == pytest.approx(10.0, rel=1e-9)


def test_joint_at_a_position_limit_stops_there_and_the_relative_motion_keeps_its_direction(
        seed_pair):
    limits = JointLimitSet(SEED_LIMITS.lower, [0.05, 0.5, 0.5, 3.0, 3.0, 3.0],
                           SEED_LIMITS.velocity, [0.2, 2.0, 2.0, 5.0, 5.0, 5.0])
    servo = new_servo(seed_pair, limits)
    v = np.array([0.0, -0.1, 0.0, 0.0, 0.0, 0.0])  # drives q1 up at about 0.098 m/s
    q = np.concatenate(SEED_Q)
    limited = 0
    previous = np.zeros(6)
    for _, q_now, out in run_closed_loop(servo, q, 600,
                                         lambda s, now, k: live_twist(s, now, v)):
        assert np.all(np.abs(out.qd) <= limits.velocity)
        assert np.all(q_now + out.qd * DT <= limits.upper + 1e-15)
        assert np.all(np.abs(out.qd - previous) <= limits.acceleration * DT * (1 + 1e-12))
        previous = out.qd
        if out.state is ServoState.JOINT_BOUND and out.qd.any():  # q1's braking bound
            limited += 1
            jac = relative_jacobian(seed_pair, q_now[:4], q_now[4:])
            twist = jac @ out.qd
            cosine = twist @ v / (np.linalg.norm(twist) * np.linalg.norm(v))
            assert cosine == pytest.approx(1.0, abs=1e-10)
    assert limited >= 40  # about 0.098 / (0.2 * 0.01) = 49 periods of braking
    assert q_now[0] <= 0.05 and q_now[0] > 0.0499  # reached the limit, not beyond


# ----------------------------------------------------------------------------- safety


def test_expired_command_halts_within_deceleration_time_plus_one_period(seed_pair):
    servo = new_servo(seed_pair, SEED_LIMITS)
    v = np.array([0.02, 0.0, 0.01, 0.0, 0.05, 0.1])
    sent_until = 100
    outputs = []

    def send(s, now, k):
        if k < sent_until:
            live_twist(s, now, v)

    for now, _, out in run_closed_loop(servo, np.concatenate(SEED_Q), 200, send):
        outputs.append((now, out))
    last_stamp = T0 + (sent_until - 1) * round(DT * 1e9)
    moving = outputs[sent_until - 1][1].qd
    decel = np.max(np.abs(moving) / SEED_LIMITS.acceleration)
    deadline = last_stamp + (0.1 + decel + DT) * 1e9
    zero_at = next(now for now, out in outputs if now > last_stamp and not out.qd.any())
    assert zero_at <= deadline
    states = [out.state for now, out in outputs if now > last_stamp + 0.1 * 1e9 + 1]
    assert states[0] is ServoState.HALTING and states[-1] is ServoState.IDLE
    assert set(states) == {ServoState.HALTING, ServoState.IDLE}


def test_stale_joint_states_bring_both_robots_to_zero_and_read_stale(seed_pair):
    servo = new_servo(seed_pair, SEED_LIMITS)
    q = np.concatenate(SEED_Q)
    v = np.array([0.02, 0.0, 0.01, 0.0, 0.05, 0.1])
    steps = list(run_closed_loop(servo, q, 50, lambda s, now, k: live_twist(s, now, v)))
    now = steps[-1][0]
    moving = servo.previous.copy()
    periods = math.ceil(np.max(np.abs(moving) / (SEED_LIMITS.acceleration * DT)))
    for k in range(periods + 3):
        now += round(DT * 1e9)
        live_twist(servo, now, v)  # commands keep coming: the states are what is missing
        out = servo.step(now, q[:4], q[4:], states_live=False)
        assert out.state is ServoState.STALE
        assert np.all(np.abs(out.qd) <= np.abs(moving) + 1e-15)
        if k >= periods - 1:
            assert not out.qd.any()


def test_no_command_at_all_is_idle_with_zero_output(seed_pair):
    servo = new_servo(seed_pair, SEED_LIMITS)
    out = servo.step(T0, *SEED_Q, True)
    assert out.state is ServoState.IDLE and not out.qd.any() and out.command_age_s is None
    # sigma_min of the relative Jacobian built here by central differences of the pose
    q, h = np.concatenate(SEED_Q), 1e-6
    rotation = seed_pair.evaluate(*SEED_Q[:1], None, None, SEED_Q[1], None, None).pose[:3, :3]
    columns = []
    for j in range(6):
        step = np.zeros(6)
        step[j] = h
        plus, minus = (seed_pair.evaluate(x[:4], None, None, x[4:], None, None).pose
                       for x in (q + step, q - step))
        rate = (plus - minus) / (2 * h)
        omega = rate[:3, :3] @ rotation.T  # dR/dq R^T: skew
        columns.append(np.concatenate((rate[:3, 3], [omega[2, 1], omega[0, 2], omega[1, 0]])))
    sigma = np.linalg.svd(np.array(columns).T, compute_uv=False)
    assert out.sigma_min == pytest.approx(sigma[-1], abs=1e-6)


def test_command_refusals_and_zero_stamp_means_now(seed_pair):
    servo = new_servo(seed_pair, SEED_LIMITS)
    assert twist_command(T0, "world", [0.0] * 6, "part", "tool").reason is (
        RefusalReason.WRONG_FRAME)
    assert twist_command(T0, "", [0.0] * 6, "part", "tool").reason is RefusalReason.WRONG_FRAME
    assert twist_command(T0, "part", [math.nan] + [0.0] * 5, "part", "tool").reason is (
        RefusalReason.NON_FINITE)
    assert twist_command(T0, "part", [0.0] * 5 + [-math.inf], "part", "tool").reason is (
        RefusalReason.NON_FINITE)
    assert twist_command(T0, "part", [2e9] + [0.0] * 5, "part", "tool").reason is (
        RefusalReason.OUT_OF_RANGE)
    assert pose_command(T0, "tool", [0.0] * 3, [0, 0, 0, 1], "part").reason is (
        RefusalReason.WRONG_FRAME)
    assert pose_command(T0, "part", [0.0] * 3, [0, 0, 0, 0.5], "part").reason is (
        RefusalReason.BAD_QUATERNION)
    old = twist_command(T0 - round(0.2 * 1e9), "part", [0.0] * 6, "part", "tool")
    assert servo.accept(old, T0).reason is RefusalReason.EXPIRED
    future = twist_command(T0 + round(0.2 * 1e9), "part", [0.0] * 6, "part", "tool")
    assert servo.accept(future, T0).reason is RefusalReason.FUTURE_STAMP
    assert servo.command is None
    now_stamped = twist_command(0, "part", [0.01] + [0.0] * 5, "part", "tool")
    assert servo.accept(now_stamped, T0) is None
    assert servo.command.stamp_ns == T0 and servo.command_age_s(T0) == 0.0
    assert isinstance(servo.command, TwistCommand)


def test_limits_from_model_reads_the_model_arrays():
    # the built-in 2R: q5 within +-pi/2 at 1.5 rad/s and 5 rad/s^2, q6 within +-pi at 3 and 10
    limits = limits_from_model(load_robot("2r"))
    np.testing.assert_array_equal(limits.lower, [-math.pi / 2, -math.pi])
    np.testing.assert_array_equal(limits.upper, [math.pi / 2, math.pi])
    np.testing.assert_array_equal(limits.velocity, [1.5, 3.0])
    np.testing.assert_array_equal(limits.acceleration, [5.0, 10.0])


# ----------------------------------------------------------------------------- fuzz

TWIST_VALUES = st.one_of(
    st.floats(-1.0, 1.0),
    st.floats(-1e9, 1e9),
    st.sampled_from([0.0, 1e-300, -1e-300, 1e9, -1e9, math.nan, math.inf, -math.inf]),
)


@settings(max_examples=60)
@given(
    q_tool=st.lists(st.floats(-0.6, 0.6), min_size=4, max_size=4),
    q_part=st.lists(st.floats(-3.2, 3.2), min_size=2, max_size=2),
    commands=st.lists(
        st.tuples(st.lists(TWIST_VALUES, min_size=6, max_size=6),
                  st.sampled_from(["part", "tool", "world"]), st.booleans()),
        min_size=1, max_size=25),
)
def test_every_output_respects_every_velocity_and_position_limit(seed_pair, q_tool, q_part,
                                                                 commands):
    servo = new_servo(seed_pair, SEED_LIMITS)
    limits = SEED_LIMITS
    q = np.array(q_tool + q_part)
    start_inside = (q >= limits.lower) & (q <= limits.upper)
    for k, (values, frame, as_pose) in enumerate(commands):
        now = T0 + k * round(DT * 1e9)
        if as_pose:
            command = pose_command(now, frame, values[:3], [0.0, 0.0, 0.0, 1.0], "part")
        else:
            command = twist_command(now, frame, values, "part", "tool")
        if not isinstance(command, Refusal):
            servo.accept(command, now)
        out = servo.step(now, q[:4], q[4:], True)
        assert np.isfinite(out.qd).all()
        assert np.all(np.abs(out.qd) <= limits.velocity)
        after = q + out.qd * DT
        inside = (after >= limits.lower) & (after <= limits.upper)
        assert np.all(inside[start_inside])  # never commanded past a limit
        # a joint outside its range may only move back toward it
        assert np.all(out.qd[q > limits.upper] <= 0.0)
        assert np.all(out.qd[q < limits.lower] >= 0.0)
        q = after
        start_inside = start_inside | ((q >= limits.lower) & (q <= limits.upper))


def test_the_python_example_of_the_servo_docs_runs(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "ros-interface-servo.md").read_text()
    block = doc.split("## In Python (no ROS)", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    script = tmp_path / "example.py"
    script.write_text(block)
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split()[0] in ("tracking", "limited")


_PLAIN_RUN = """
import json, math, sys
import numpy as np
sys.path.insert(0, {test_dir!r})
from test_servo_law import closed_loop_trace
print(json.dumps(closed_loop_trace()))
"""


def closed_loop_trace() -> list[list[float]]:
    """200 periods of the seed pair under a pose target, then a twist: every output."""
    coop = Cooperation(load_robot("3tr"), load_robot("2r"), np.eye(4),
                       pose_matrix([1.2, 0.0, 0.0, 0.0, 0.0, math.pi]))
    servo = new_servo(coop, SEED_LIMITS, pose_gain=20.0)
    start = coop.evaluate(SEED_Q[0], None, None, SEED_Q[1], None, None).pose
    target = start.copy()
    target[:3, 3] += [0.3, -0.2, 0.25]  # far: the velocity limits scale it

    def send(s, now, k):
        if k < 100:
            s.accept(PoseCommand(now, target), now)
        else:
            live_twist(s, now, [0.02, -0.01, 0.0, 0.1, 0.2, -0.3], frame="tool")

    return [out.qd.tolist() for _, _, out in run_closed_loop(servo, np.concatenate(SEED_Q),
                                                              200, send)]


def test_compiled_law_gives_the_numbers_of_its_plain_python_source():
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    compiled = np.array(closed_loop_trace())
    code = _PLAIN_RUN.format(test_dir=str(Path(__file__).resolve().parent))
    env = dict(os.environ, COOP_KINEMATICS_NO_NUMBA="1")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=300, env=env)
    assert result.returncode == 0, result.stderr
    plain = np.array(json.loads(result.stdout.strip().splitlines()[-1]))
    assert np.abs(compiled).max() > 0.1  # the trace moves (limits active for a while)
    np.testing.assert_allclose(compiled, plain, rtol=0, atol=1e-13)
