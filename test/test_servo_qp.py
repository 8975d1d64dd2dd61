"""The servo's constrained solve (coop_kinematics/servo/constrained.py), ROS-free.

Every effect is measured from the motion: the tests integrate ``q += qd dt`` and compute the
relative pose with the kinematics, finite-difference it and compare with ``s v`` computed
here; distances to the obstacles are computed here from the tip poses; the reference
solutions (damped least squares, eq. L1, the largest task scale of the 6-joint pair) are
computed here with numpy. The collision source is a small one written here (a tool-tip point
against a plane in the world, or linear "distances" in joint space), with the rows of the
velocity damper of Faverjon and Tournassoud.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from pinocchio_reference import example_robot_chain, example_robot_urdf
from test_servo_law import ARM_Q, SEED_LIMITS, SEED_Q, T0, pose_matrix

from coop_kinematics import Cooperation, load_robot
from coop_kinematics.jit import numba_enabled
from coop_kinematics.servo import (
    CooperativeServo,
    JointLimitSet,
    PoseCommand,
    ServoConfig,
    ServoState,
    constrained,
    law,
    limits,
    twist_command,
)

DT = 0.002  # short periods: the finite differences of the motion stay within 1e-3
PERIOD_NS = round(DT * 1e9)
D_INFLUENCE, D_SAFETY = 0.05, 0.01


@pytest.fixture(scope="module")
def seed_robots():
    return load_robot("3tr"), load_robot("2r")


@pytest.fixture(scope="module")
def seed_pair(seed_robots) -> Cooperation:
    return Cooperation(*seed_robots, np.eye(4), pose_matrix([1.2, 0.0, 0.0, 0.0, 0.0, math.pi]))


@pytest.fixture(scope="module")
def arm_robots():
    robots = []
    for name in ("ur5", "panda"):
        base, tip, _ = example_robot_chain(name)
        robots.append(load_robot(str(example_robot_urdf(name)), base_link=base, tip_link=tip))
    return tuple(robots)


@pytest.fixture(scope="module")
def arm_pair(arm_robots) -> Cooperation:
    return Cooperation(*arm_robots, np.eye(4), pose_matrix([0.9, 0.0, 0.0, 0.0, 0.0, math.pi]))


def arm_limits(n: int = 13) -> JointLimitSet:
    return JointLimitSet(np.full(n, -2.8), np.full(n, 2.8), np.full(n, 2.0), np.full(n, 10.0))


# ----------------------------------------------------------------------------- helpers


@dataclass(frozen=True)
class Rows:
    """Damper rows as a collision source returns them."""

    A: np.ndarray
    b: np.ndarray
    distance: np.ndarray
    pairs: tuple
    min_distance: float
    closest_pair: tuple | None


def damper_b(d: np.ndarray, gain: float) -> np.ndarray:
    return -gain * (d - D_SAFETY) / (D_INFLUENCE - D_SAFETY)


class PlaneSource:
    """The tool robot's tip against the plane ``normal . x = offset`` of the world (the
    solid side below it); the tool robot's base is the world frame."""

    influence_distance = D_INFLUENCE
    safety_distance = D_SAFETY

    def __init__(self, tool_robot, n_part: int, normal, offset: float, gain: float) -> None:
        self.robot, self.n_part = tool_robot, n_part
        self.normal, self.offset, self.gain = np.asarray(normal, float), offset, gain

    def distance(self, q_tool) -> float:
        return float(self.normal @ self.robot.kinematics(q_tool).pose[:3, 3] - self.offset)

    def damper_rows(self, q_tool, q_part) -> Rows:
        state = self.robot.kinematics(q_tool)
        d = float(self.normal @ state.pose[:3, 3] - self.offset)
        pair = ("tool/tip", "world/plane")
        if d >= D_INFLUENCE:
            return Rows(np.zeros((0, q_tool.size + self.n_part)), np.zeros(0), np.zeros(0), (),
                        d, pair)
        row = np.concatenate((self.normal @ state.jacobian[:3], np.zeros(self.n_part)))
        return Rows(row[None, :], damper_b(np.array([d]), self.gain), np.array([d]), (pair,),
                    d, pair)


class LinearSource:
    """Distances ``d_i(q) = c_i + g_i . q``, exactly linear in the joints: one period moves
    ``d_i`` by ``g_i . qd dt``, so the damper's promise (never below d_s) is exact."""

    influence_distance = D_INFLUENCE
    safety_distance = D_SAFETY

    def __init__(self, gradients: np.ndarray, offsets: np.ndarray, gain: float) -> None:
        self.g, self.c, self.gain = gradients, offsets, gain

    def distances(self, q) -> np.ndarray:
        return self.c + self.g @ q

    def damper_rows(self, q_tool, q_part) -> Rows:
        d = self.distances(np.concatenate((q_tool, q_part)))
        near = d < D_INFLUENCE
        pairs = tuple((f"a{i}", f"b{i}") for i in np.flatnonzero(near))
        if d.size == 0:
            return Rows(self.g[near], d, d, (), math.inf, None)
        closest = int(np.argmin(d))
        return Rows(self.g[near], damper_b(d[near], self.gain), d[near], pairs,
                    float(d[closest]), (f"a{closest}", f"b{closest}"))


def relative_pose(coop: Cooperation, q: np.ndarray, n_tool: int) -> np.ndarray:
    return coop.evaluate(q[:n_tool], None, None, q[n_tool:], None, None).pose


def relative_jacobian(coop: Cooperation, q: np.ndarray, n_tool: int) -> np.ndarray:
    return coop.evaluate(q[:n_tool], None, None, q[n_tool:], None, None).jacobian


def rotation_angle(r: np.ndarray) -> float:
    """arccos((tr R - 1) / 2), computed here."""
    return math.acos(min(1.0, max(-1.0, (np.trace(r) - 1.0) / 2.0)))


def measured_twist(first: np.ndarray, second: np.ndarray, dt: float) -> np.ndarray:
    """The twist in {S} between two relative poses: (p2 - p1) / dt and the rotation vector
    of R2 R1^T over dt (angle from the trace, axis from the skew part)."""
    r = second[:3, :3] @ first[:3, :3].T
    angle = rotation_angle(r)
    skew = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    factor = 1.0 if angle < 1e-12 else angle / math.sin(angle)
    return np.concatenate(((second[:3, 3] - first[:3, 3]) / dt, factor * skew / dt))


def run(servo: CooperativeServo, q: np.ndarray, periods: int, v=None, command=None):
    """Steps the servo with a live twist ``v`` (or ``command(servo, now)``), integrating its
    output exactly; yields (q the step was computed at, step)."""
    q = q.copy()
    for k in range(periods):
        now = T0 + k * PERIOD_NS
        if v is not None:
            assert servo.accept(twist_command(now, "part", v, "part", "tool"), now) is None
        if command is not None:
            command(servo, now)
        out = servo.step(now, q[: servo.n_tool], q[servo.n_tool:], True)
        yield q.copy(), out
        q += out.qd * DT


def braking_bound(distance: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
    """Eq. L1 computed here: max(0, sqrt(2 a d) - a dt / 2), 0 for d <= 0."""
    with np.errstate(invalid="ignore"):
        b = np.sqrt(2.0 * acceleration * np.maximum(distance, 0.0)) - 0.5 * acceleration * DT
    return np.where(distance > 0.0, np.maximum(b, 0.0), 0.0)


def box(q: np.ndarray, previous: np.ndarray, lim: JointLimitSet):
    """The bounds on qd this period (eq. L1, velocity, acceleration), computed here."""
    hi = np.minimum(np.minimum(lim.velocity, braking_bound(lim.upper - q, lim.acceleration)),
                    previous + lim.acceleration * DT)
    lo = np.maximum(-np.minimum(lim.velocity, braking_bound(q - lim.lower, lim.acceleration)),
                    previous - lim.acceleration * DT)
    return lo, hi


def damped_least_squares(jac: np.ndarray, v: np.ndarray, threshold: float = 0.1,
                         max_damping: float = 0.1, pull: np.ndarray | None = None):
    """Eqs. S2, S3 and S5 at D = 1 with numpy's SVD, computed here."""
    u, sigma, vt = np.linalg.svd(jac, full_matrices=True)
    lam2 = np.where(sigma < threshold, (1.0 - (sigma / threshold) ** 2) * max_damping ** 2, 0.0)
    qd = vt[: sigma.size].T @ (sigma / (sigma ** 2 + lam2) * (u.T @ v))
    if pull is not None:
        rows = vt[: sigma.size]
        qd = qd + pull - rows.T @ (rows @ pull)
    return qd


def assert_within_limits(q, out, previous, lim: JointLimitSet, tolerance: float = 1e-12):
    after = q + out.qd * DT
    inside = (q >= lim.lower) & (q <= lim.upper)
    assert np.all(np.abs(out.qd) <= lim.velocity * (1 + 1e-15))
    assert np.all(after[inside] <= lim.upper[inside] + tolerance)
    assert np.all(after[inside] >= lim.lower[inside] - tolerance)
    assert np.all(np.abs(out.qd - previous) <= lim.acceleration * DT * (1 + 1e-12) + 1e-15)


# ----------------------------------------------------------------------------- no constraint


def test_away_from_every_limit_the_redundant_pair_gets_the_damped_solution_with_its_pull(
        arm_pair):
    lim = arm_limits()
    servo = CooperativeServo(arm_pair, lim, ServoConfig(period_s=DT, nullspace_gain=0.2))
    v = np.array([0.01, -0.005, 0.008, 0.02, -0.03, 0.05])
    compared = 0
    for k, (q, out) in enumerate(run(servo, np.concatenate(ARM_Q), 150, v)):
        if k < 20:  # the acceleration limit holds the first periods from rest
            continue
        jac = relative_jacobian(arm_pair, q, 6)
        # mid-range is 0 for +-2.8; the pull within 0.1 of the 2 rad/s limits (eq. S4)
        expected = damped_least_squares(jac, v, pull=np.clip(-0.2 * q, -0.2, 0.2))
        np.testing.assert_allclose(out.qd, expected, rtol=0, atol=1e-9)
        assert out.task_scale == 1.0 and out.state is ServoState.TRACKING
        assert out.active_constraints == 0
        compared += 1
    assert compared == 130


def test_in_the_singular_region_the_output_is_eq_S3s_damped_solution(seed_pair):
    servo = CooperativeServo(seed_pair, SEED_LIMITS, ServoConfig(period_s=DT))
    v = np.array([0.001, -0.0005, 0.0008, 0.004, 0.003, -0.005])  # includes the lost direction
    q0 = np.array([0.0, 0.0, 0.0, 0.1, 0.03, 0.2])  # q5 = 0.03: sigma_min below 0.1
    compared = 0
    for k, (q, out) in enumerate(run(servo, q0, 100, v)):
        jac = relative_jacobian(seed_pair, q, 4)
        sigma_min = np.linalg.svd(jac, compute_uv=False)[-1]
        if k < 20:
            continue
        assert sigma_min < 0.1 and out.state is ServoState.SINGULAR
        np.testing.assert_allclose(out.qd, damped_least_squares(jac, v), rtol=0, atol=1e-9)
        compared += 1
    assert compared == 80


# ----------------------------------------------------------------------------- task scaling


def test_an_infeasible_twist_slows_along_its_direction_at_the_largest_feasible_scale(
        seed_pair):
    lim = SEED_LIMITS
    servo = CooperativeServo(seed_pair, lim, ServoConfig(period_s=DT))
    v = np.array([0.3, -0.2, 0.25, 0.8, -0.6, 1.0])  # far beyond the velocity limits
    q_prev, pose_prev, s_prev, previous = None, None, None, np.zeros(6)
    scales = []
    for q, out in run(servo, np.concatenate(SEED_Q), 200, v):
        jac = relative_jacobian(seed_pair, q, 4)
        qd_t = np.linalg.solve(jac, v)  # away from singularities: the exact solution
        lo, hi = box(q, previous, lim)
        with np.errstate(divide="ignore"):
            ratios = np.where(qd_t > 0, hi / qd_t, np.where(qd_t < 0, lo / qd_t, np.inf))
        s_expected = min(1.0, ratios.min())
        assert out.task_scale == pytest.approx(s_expected, rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(out.qd, s_expected * qd_t, rtol=0, atol=1e-12)
        assert_within_limits(q, out, previous, lim)
        pose = relative_pose(seed_pair, q, 4)
        if q_prev is not None:  # the motion of the last period, against s v
            twist = measured_twist(pose_prev, pose, DT)
            np.testing.assert_allclose(twist, s_prev * v, rtol=0,
                                       atol=1e-3 * np.linalg.norm(s_prev * v))
        q_prev, pose_prev, s_prev, previous = q, pose, out.task_scale, out.qd
        scales.append(out.task_scale)
        assert out.state is ServoState.LIMITED
    assert min(scales) > 0.0 and max(scales) < 0.5


def test_near_a_singularity_the_kept_direction_is_the_damped_twists(seed_pair):
    servo = CooperativeServo(seed_pair, SEED_LIMITS, ServoConfig(period_s=DT))
    v = np.array([0.05, -0.02, 0.03, 0.4, 0.3, -0.5])  # the damped solution exceeds the limits
    for k, (q, out) in enumerate(run(servo, np.array([0.0, 0.0, 0.0, 0.1, 0.03, 0.2]), 60,
                                     v)):
        jac = relative_jacobian(seed_pair, q, 4)
        damped_twist = jac @ damped_least_squares(jac, v)  # v_f: what eq. S3 lets through
        assert out.task_scale < 1.0
        np.testing.assert_allclose(jac @ out.qd, out.task_scale * damped_twist, rtol=0,
                                   atol=1e-12)
        if k > 0:
            assert out.state is ServoState.SINGULAR


# ----------------------------------------------------------------------------- spare joints


def test_redundant_pair_at_a_joint_limit_keeps_the_full_twist_with_its_other_joints(arm_pair):
    v = np.array([0.02, -0.01, 0.015, 0.05, -0.04, 0.06])
    q0 = np.concatenate(ARM_Q)
    qd_t = damped_least_squares(relative_jacobian(arm_pair, q0, 6), v)
    joint = int(np.argmax(qd_t))  # the joint the plain solution drives up fastest
    upper = np.full(13, 2.8)
    upper[joint] = q0[joint] + 0.01
    lim = JointLimitSet(np.full(13, -2.8), upper, np.full(13, 2.0), np.full(13, 10.0))
    servo = CooperativeServo(arm_pair, lim, ServoConfig(period_s=DT, nullspace_gain=0.0))
    previous, pose_prev, bound_periods = np.zeros(13), None, 0
    for k, (q, out) in enumerate(run(servo, q0, 400, v)):
        assert_within_limits(q, out, previous, lim)
        pose = relative_pose(arm_pair, q, 6)
        if k > 10:  # past the ramp from rest
            assert out.task_scale == 1.0 and out.state is ServoState.TRACKING
            twist = measured_twist(pose_prev, pose, DT)
            np.testing.assert_allclose(twist, v, rtol=0, atol=1e-3 * np.linalg.norm(v))
        if out.active_constraints and q[joint] > upper[joint] - 1e-3:
            bound_periods += 1
        previous, pose_prev = out.qd, pose
    assert q[joint] > upper[joint] - 1e-4 and q[joint] <= upper[joint]  # it reached the limit
    assert bound_periods > 100


def test_redundant_pair_near_an_obstacle_keeps_the_full_twist_and_the_distance(
        arm_pair, arm_robots):
    v = np.array([0.02, -0.01, 0.015, 0.05, -0.04, 0.06])
    q0 = np.concatenate(ARM_Q)
    ur5 = arm_robots[0]
    qd_t = damped_least_squares(relative_jacobian(arm_pair, q0, 6), v)
    tip_velocity = ur5.kinematics(q0[:6]).jacobian[:3] @ qd_t[:6]
    normal = -tip_velocity / np.linalg.norm(tip_velocity)  # the plane ahead of the tip
    tip = ur5.kinematics(q0[:6]).pose[:3, 3]
    source = PlaneSource(ur5, 7, normal, float(normal @ tip) - 0.03, gain=0.02)
    lim = arm_limits()
    servo = CooperativeServo(arm_pair, lim, ServoConfig(period_s=DT, nullspace_gain=0.0),
                             collision=source)
    previous, pose_prev, damped = np.zeros(13), None, 0
    for k, (q, out) in enumerate(run(servo, q0, 500, v)):
        assert_within_limits(q, out, previous, lim)
        d = source.distance(q[:6])
        assert d >= D_SAFETY
        assert out.min_distance == pytest.approx(d, abs=1e-15)
        assert out.closest_pair == ("tool/tip", "world/plane")
        pose = relative_pose(arm_pair, q, 6)
        if k > 10:
            assert out.task_scale == 1.0 and out.state is ServoState.TRACKING
            twist = measured_twist(pose_prev, pose, DT)
            np.testing.assert_allclose(twist, v, rtol=0, atol=1e-3 * np.linalg.norm(v))
        damped += out.active_constraints > 0
        previous, pose_prev = out.qd, pose
    assert damped > 100  # the damper held the tip back while the twist stayed exact


def test_a_damper_row_on_the_task_direction_caps_the_scale_exactly(arm_pair):
    """A row that no null-space motion can satisfy (``A N = 0``): only slowing the task does;
    DAQP's set-up itself finds stage 2 infeasible, and stage 1 gives s* = 1/2."""
    v = np.array([0.01, -0.005, 0.008, 0.02, -0.03, 0.05])
    jac0 = relative_jacobian(arm_pair, np.concatenate(ARM_Q), 6)
    w = v / np.linalg.norm(v)

    class TaskCap:
        influence_distance, safety_distance, gain = D_INFLUENCE, D_SAFETY, 0.1

        def damper_rows(self, q_tool, q_part):  # -w^T J qd = -s |v| >= -|v| / 2
            row = -(relative_jacobian(arm_pair, np.concatenate((q_tool, q_part)), 6).T @ w)
            return Rows(row[None, :], np.array([-0.5 * np.linalg.norm(v)]), np.array([0.03]),
                        (("a", "b"),), 0.03, ("a", "b"))

    assert np.linalg.norm(jac0.T @ w) > 0.1
    servo = CooperativeServo(arm_pair, arm_limits(),
                             ServoConfig(period_s=DT, nullspace_gain=0.0), collision=TaskCap())
    pose_prev = None
    for k, (q, out) in enumerate(run(servo, np.concatenate(ARM_Q), 60, v)):
        pose = relative_pose(arm_pair, q, 6)
        if k > 10:
            assert out.task_scale == pytest.approx(0.5, abs=1e-9)
            assert out.state is ServoState.COLLISION_SLOWING
            twist = measured_twist(pose_prev, pose, DT)
            np.testing.assert_allclose(twist, 0.5 * v, rtol=0, atol=1e-3 * np.linalg.norm(v))
        pose_prev = pose


# ----------------------------------------------------------------------------- states


@pytest.mark.parametrize("start", [0.03, D_SAFETY])
def test_the_six_joint_pair_slows_then_halts_at_an_obstacle(seed_pair, seed_robots, start):
    v = np.array([0.02, -0.01, 0.015, 0.05, -0.04, 0.06])
    q0 = np.concatenate(SEED_Q)
    tool = seed_robots[0]
    qd_t = np.linalg.solve(relative_jacobian(seed_pair, q0, 4), v)
    tip_velocity = tool.kinematics(q0[:4]).jacobian[:3] @ qd_t[:4]
    normal = -tip_velocity / np.linalg.norm(tip_velocity)
    tip = tool.kinematics(q0[:4]).pose[:3, 3]
    source = PlaneSource(tool, 2, normal, float(normal @ tip) - start, gain=0.4)
    servo = CooperativeServo(seed_pair, SEED_LIMITS, ServoConfig(period_s=DT),
                             collision=source)
    states, previous, pose_prev, s_prev = [], np.zeros(6), None, None
    for q, out in run(servo, q0, 1500, v):
        assert_within_limits(q, out, previous, SEED_LIMITS)
        assert source.distance(q[:4]) >= D_SAFETY - 1e-15
        pose = relative_pose(seed_pair, q, 4)
        if pose_prev is not None and s_prev > 0.01:  # the direction of the motion is v's
            twist = measured_twist(pose_prev, pose, DT)
            cosine = twist @ v / (np.linalg.norm(twist) * np.linalg.norm(v))
            assert cosine > 1.0 - 1e-6
        states.append(out.state)
        previous, pose_prev, s_prev = out.qd, pose, out.task_scale
    if start == D_SAFETY:  # at d_s the damper allows no approach: s = 0 from the start
        assert set(states) == {ServoState.COLLISION_HALT}
        assert out.task_scale == 0.0 and not out.qd.any()
    else:
        assert ServoState.COLLISION_SLOWING in states
        assert states[-1] is ServoState.COLLISION_HALT
        assert out.task_scale <= 1e-9


def test_a_joint_at_its_position_limit_holding_the_scale_reads_joint_bound(seed_pair):
    lim = JointLimitSet(SEED_LIMITS.lower, [0.02, 0.5, 0.5, 3.0, 3.0, 3.0],
                        SEED_LIMITS.velocity, SEED_LIMITS.acceleration)
    servo = CooperativeServo(seed_pair, lim, ServoConfig(period_s=DT))
    v = np.array([0.0, -0.1, 0.0, 0.0, 0.0, 0.0])  # drives q1 up
    states, previous = [], np.zeros(6)
    for q, out in run(servo, np.concatenate(SEED_Q), 300, v):
        assert_within_limits(q, out, previous, lim)
        states.append(out.state)
        previous = out.qd
    assert states[-1] is ServoState.JOINT_BOUND and out.task_scale < 1e-3
    assert q[0] <= 0.02 and q[0] > 0.02 - 1e-4


# ----------------------------------------------------------------------------- safety


def linear_source(rng: np.random.Generator, q: np.ndarray, rows: int, gain: float
                  ) -> LinearSource:
    gradients = rng.normal(size=(rows, q.size)) * rng.uniform(0.01, 0.5, (rows, 1))
    start = rng.uniform(D_SAFETY, 2 * D_INFLUENCE, rows)
    return LinearSource(gradients, start - gradients @ q, gain)


@settings(max_examples=40)
@given(
    pair=st.sampled_from(["seed", "arm"]),
    seed=st.integers(0, 2**32 - 1),
    rows=st.integers(0, 40),
    speed=st.sampled_from([0.01, 0.3, 10.0]),
    pose=st.booleans(),
    commanded=st.integers(0, 30),
)
def test_fuzz_never_a_limit_exceeded_never_non_finite_dampers_always_held(
        seed_pair, arm_pair, pair, seed, rows, speed, pose, commanded):
    """Random positions (some past a limit), 0-40 damper rows, twists or pose targets for the
    first ``commanded`` periods, then none (the command expires: the stop, kept safe)."""
    rng = np.random.default_rng(seed)
    if pair == "seed":
        coop, lim, n_tool = seed_pair, SEED_LIMITS, 4
        q = rng.uniform(lim.lower * 1.05, lim.upper * 1.05)  # a few joints past a limit
    else:
        coop, lim, n_tool = arm_pair, arm_limits(), 6
        q = rng.uniform(-2.9, 2.9, 13)
    source = linear_source(rng, q, rows, gain=float(rng.uniform(0.01, 0.5)))
    servo = CooperativeServo(coop, lim, ServoConfig(period_s=DT, command_timeout_s=0.005),
                             collision=source)
    target = relative_pose(coop, q, n_tool) @ pose_matrix(list(rng.normal(size=6) * speed * 0.1))

    def command(s, now):
        if now >= T0 + commanded * PERIOD_NS:
            return
        if pose:
            s.accept(PoseCommand(now, target), now)
        else:
            v = rng.normal(size=6) * speed
            s.accept(twist_command(now, "part", v, "part", "tool"), now)

    previous, overrides = np.zeros(q.size), 0
    inside = (q >= lim.lower) & (q <= lim.upper)
    for q_now, out in run(servo, q, 40, command=command):
        assert np.isfinite(out.qd).all()
        assert np.all(np.abs(out.qd) <= lim.velocity)
        after = q_now + out.qd * DT
        assert np.all(after[inside] <= lim.upper[inside] + 1e-12)
        assert np.all(after[inside] >= lim.lower[inside] - 1e-12)
        assert np.all(out.qd[q_now > lim.upper] <= 0.0)
        assert np.all(out.qd[q_now < lim.lower] >= 0.0)
        if servo.acceleration_overrides == overrides:  # the one documented exception
            assert np.all(np.abs(out.qd - previous) <= lim.acceleration * DT * (1 + 1e-12))
        overrides = servo.acceleration_overrides
        d_now, d_next = source.distances(q_now), source.distances(after)
        assert np.all(d_next >= D_SAFETY - 1e-12)  # one period ahead, exactly linear
        near = d_now < D_INFLUENCE
        slack = source.g[near] @ out.qd - damper_b(d_now[near], source.gain)
        assert np.all(slack >= -1e-9)
        inside |= (after >= lim.lower) & (after <= lim.upper)
        previous = out.qd
    assert servo.solver_failures == 0 and servo.non_finite_results == 0


def test_a_solver_failure_gives_the_decelerating_stop_and_is_counted(arm_pair, monkeypatch):
    lim = arm_limits()
    servo = CooperativeServo(arm_pair, lim, ServoConfig(period_s=DT))
    v = np.array([0.02, -0.01, 0.015, 0.05, -0.04, 0.06])
    for q_last, out in run(servo, np.concatenate(ARM_Q), 30, v):
        q = q_last + out.qd * DT
    moving = servo.previous.copy()
    q_tool, q_part = q[:6], q[6:]
    monkeypatch.setattr(constrained.ConstrainedSolver, "_solve",
                        staticmethod(lambda model, **data: (None, -4)))  # iteration limit
    now = T0 + 31 * PERIOD_NS  # ten times the twist: beyond the acceleration limit
    servo.accept(twist_command(now, "part", 10 * v, "part", "tool"), now)
    out = servo.step(now, q_tool, q_part, True)
    beta = min(1.0, float(np.min(lim.acceleration * DT / np.abs(moving))))
    np.testing.assert_allclose(out.qd, (1.0 - beta) * moving, rtol=0, atol=1e-15)
    assert np.all(np.abs(out.qd - moving) <= lim.acceleration * DT * (1 + 1e-12))
    assert servo.solver_failures == 1 and out.task_scale == 0.0


def test_non_finite_damper_rows_are_counted_and_never_output(seed_pair):
    class Broken(LinearSource):
        def damper_rows(self, q_tool, q_part):
            rows = super().damper_rows(q_tool, q_part)
            return Rows(rows.A * np.nan, rows.b, rows.distance, rows.pairs, rows.min_distance,
                        rows.closest_pair)

    q = np.concatenate(SEED_Q)
    source = Broken(np.ones((1, 6)), np.array([0.02 - q.sum()]), gain=0.1)
    servo = CooperativeServo(seed_pair, SEED_LIMITS, ServoConfig(period_s=DT),
                             collision=source)
    for _, out in run(servo, q, 5, np.full(6, 0.01)):
        assert not out.qd.any() and out.state is ServoState.IDLE
    assert servo.non_finite_results == 5


def test_a_period_that_no_re_solve_makes_safe_is_output_as_zero_and_counted(seed_pair):
    """A source whose distances one period ahead always fall short of d_s (eq. D3): every
    period is re-solved three times, then output as zero, and counted; one whose distances are
    the exactly linear ones passes the check unchanged."""
    q = np.concatenate(SEED_Q)
    g = np.ones((1, 6)) * 0.1

    class Short(LinearSource):
        def pair_distances(self, q_tool, q_part, pairs):
            return np.full(len(pairs), D_SAFETY - 1e-3)

    class Exact(LinearSource):
        def pair_distances(self, q_tool, q_part, pairs):
            return self.distances(np.concatenate((q_tool, q_part)))

    start = np.array([D_SAFETY + 2e-3]) - g @ q  # 2 mm above d_s: within the band
    v = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
    short = CooperativeServo(seed_pair, SEED_LIMITS, ServoConfig(period_s=DT),
                             collision=Short(g, start, gain=0.1))
    for _, out in run(short, q, 5, v):
        assert not out.qd.any() and out.path is constrained.SolvePath.STOP
    assert short.lookahead_holds == 5 and short.lookahead_corrections == 0
    exact = CooperativeServo(seed_pair, SEED_LIMITS, ServoConfig(period_s=DT),
                             collision=Exact(g, start, gain=0.1))
    plain = CooperativeServo(seed_pair, SEED_LIMITS, ServoConfig(period_s=DT),
                             collision=LinearSource(g, start, gain=0.1))
    for (_, checked), (_, unchecked) in zip(run(exact, q, 20, v), run(plain, q, 20, v),
                                            strict=True):
        np.testing.assert_array_equal(checked.qd, unchecked.qd)
    assert exact.lookahead_holds == 0 and exact.lookahead_corrections == 0


def test_a_damper_that_could_pass_d_s_in_one_period_is_refused(seed_pair):
    source = LinearSource(np.zeros((0, 6)), np.zeros(0), gain=25.0)  # 25 m/s x 2 ms = 5 cm
    with pytest.raises(ValueError, match="exceeds influence_distance - safety_distance"):
        CooperativeServo(seed_pair, SEED_LIMITS, ServoConfig(period_s=DT), collision=source)


# ----------------------------------------------------------------------------- warm-up


def _kernels() -> dict[str, int]:
    """Number of compiled signatures of every numba kernel of the servo's modules."""
    found = {}
    for module in (constrained, law, limits):
        for name in dir(module):
            signatures = getattr(getattr(module, name), "signatures", None)
            if signatures is not None:
                found[f"{module.__name__}.{name}"] = len(signatures)
    return found


def test_the_constructor_takes_every_branch_and_nothing_compiles_afterwards(
        seed_pair, arm_pair, seed_robots):
    q = np.concatenate(SEED_Q)
    rng = np.random.default_rng(3)
    source = linear_source(rng, q, 40, gain=0.5)  # more rows than the solver's first capacity
    servos = [CooperativeServo(seed_pair, SEED_LIMITS, ServoConfig(period_s=DT),
                               collision=source),
              CooperativeServo(arm_pair, arm_limits(), ServoConfig(period_s=DT))]
    for servo in servos:
        assert {"direct", "ratio_test", "qp_full_task", "lp", "qp_scaled_task", "safe_stop",
                "acceleration_override", "stop", "stop_feasible"} <= set(servo.solver.branches)
        assert servo.non_finite_results == servo.solver_failures == 0
        assert not servo.previous.any() and servo.command is None
    before = _kernels()
    # the loop's own kernels (their callees compile with them); at least one signature each:
    # earlier tests in this worker process may have compiled others of their own
    if numba_enabled():
        assert all(before[f"coop_kinematics.servo.{name}"] >= 1 for name in (
            "constrained.task_rows_into", "constrained.largest_violation",
            "constrained.scale_range", "constrained.clip_and_count",
            "law.damped_solution_into", "law.mid_range_velocity", "law.pose_error",
            "law.twist_between_poses", "limits.motion_bounds_into",
            "limits.acceleration_ramp", "limits.offset_scale"))
    for q0, servo, v in ((q, servos[0], np.full(6, 0.5)),
                         (np.concatenate(ARM_Q), servos[1], np.full(6, 5.0))):
        for _ in run(servo, q0, 200, v):  # limits, dampers, slowing, halting: every branch
            pass
        for _ in run(servo, q0, 20):  # no command: the stop
            pass
    assert _kernels() == before


# ----------------------------------------------------------------------------- mesh hulls

SAG_Q = (np.array([1.52, -1.84, 2.19, -2.52, -2.06, -0.92]),
         np.array([-0.41, 1.39, 1.91, -0.64, 1.57, 1.23, 0.63]))
SAG_TWIST = np.array([-0.024, 0.026, 0.058, 0.079, 0.072, 0.101])  # in the part tip frame
HULL_DT = 0.01
HULL_LIMITS = JointLimitSet(np.full(13, -2.9), np.full(13, 2.9), np.full(13, 1.0),
                            np.full(13, 5.0))


@pytest.fixture(scope="module")
def hull_cell():
    """UR5 + Panda with their URDFs' collision meshes as convex hulls, the Panda 0.9 m ahead
    facing the UR5; the scene checks the 135 UR5 / Panda pairs that a joint moves (its self
    pairs are off)."""
    from coop_kinematics.collision import CollisionScene
    from coop_kinematics.model.urdf_collision import model_with_collision_from_urdf_file

    robots = []
    for name in ("ur5", "panda"):
        base, tip, _ = example_robot_chain(name)
        robots.append(load_robot(model_with_collision_from_urdf_file(
            example_robot_urdf(name), base, tip)))
    part_base = pose_matrix([0.9, 0.0, 0.0, 0.0, 0.0, math.pi])
    bodies = (robots[0].model.collision_bodies, robots[1].model.collision_bodies)
    everything = CollisionScene(*robots, np.eye(4), part_base, *bodies)
    own = [frozenset(pair) for pair in everything.pairs
           if pair[0].split("/")[0] == pair[1].split("/")[0]]
    scene = CollisionScene(*robots, np.eye(4), part_base, *bodies, disabled_pairs=own)
    assert len(scene.pairs) == len(bodies[0]) * len(bodies[1]) - 1  # less the two bases
    return Cooperation(*robots, np.eye(4), part_base), scene, robots, part_base


class HullDistances:
    """The smallest UR5 / Panda distance, computed here: coal's distance between coal's own
    hulls of each body's vertices, placed from the robots' frame poses (not the scene's)."""

    def __init__(self, robots, part_base: np.ndarray) -> None:
        import coal

        self.coal = coal
        self.request = coal.DistanceRequest()
        self.request.enable_signed_distance = True
        self.sides = []
        for robot, base in zip(robots, (np.eye(4), part_base), strict=True):
            shapes = []
            for body in robot.model.collision_bodies:
                if hasattr(body.shape, "size"):  # a box (full edge lengths)
                    shape = coal.Box(*(float(edge) for edge in body.shape.size))
                else:  # a convex mesh: coal's hull of its vertices
                    points = coal.StdVec_Vec3s()
                    points.extend(np.asarray(v, dtype=float) for v in body.shape.vertices)
                    shape = coal.Convex.convexHull(points, False, None)
                shapes.append((body.frame, body.origin, shape))
            self.sides.append((robot, base, shapes))

    def closest(self, q: np.ndarray, n_tool: int) -> float:
        placed = []
        for (robot, base, shapes), q_side in zip(self.sides, (q[:n_tool], q[n_tool:]),
                                                 strict=True):
            objects = []
            for frame, origin, shape in shapes:
                pose = base @ (robot.kinematics(q_side, frame=frame).pose if frame else
                               np.eye(4)) @ origin
                objects.append(self.coal.CollisionObject(
                    shape, self.coal.Transform3s(pose[:3, :3], pose[:3, 3])))
            placed.append(objects)
        return min(float(self.coal.distance(a, b, self.request, self.coal.DistanceResult()))
                   for a in placed[0] for b in placed[1])


def drive(servo: CooperativeServo, q: np.ndarray, v: np.ndarray, late: bool, periods: int):
    """Step ``servo`` with the twist ``v`` (part tip frame) for ``periods`` 10 ms periods,
    the robots moving by ``q += qd dt`` with its output (``late``: with the previous period's
    output, as a driver that applies a command at its next cycle, and as test/servo_cell.py's
    sims do); yields (q before the period, q after it, step)."""
    moving = np.zeros(q.size)
    for k in range(periods):
        now = T0 + k * round(HULL_DT * 1e9)
        servo.accept(twist_command(now, "part", v, "part", "tool"), now)
        out = servo.step(now, q[:6], q[6:], True)
        assert np.isfinite(out.qd).all() and np.all(np.abs(out.qd) <= servo.limits.velocity)
        before, q = q, q + (moving if late else out.qd) * HULL_DT
        moving = out.qd.copy()
        yield before, q, out
    assert servo.solver_failures == 0 and servo.non_finite_results == 0


def slide(hull_cell, q: np.ndarray, v: np.ndarray, gain: float, late: bool,
          periods: int = 150, share: float = 0.1) -> tuple[list[float], CooperativeServo]:
    """:func:`drive` UR5 + Panda with collision checking (``gain``, ``share``: eq. S4's pull);
    returns the distances measured here after each period, and the servo (its counters)."""
    coop, scene, robots, part_base = hull_cell
    measured = hull_distances(robots, part_base)
    config = ServoConfig(period_s=HULL_DT, nullspace_gain=gain, nullspace_speed_share=share)
    servo = CooperativeServo(coop, HULL_LIMITS, config, collision=scene)
    return [measured.closest(q_after, 6) for _, q_after, _ in drive(servo, q, v, late, periods)
            ], servo


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), gain=st.sampled_from([0.0, 1.0]), late=st.booleans(),
       share=st.sampled_from([0.1, 100.0]))
def test_fuzz_mesh_hulls_sliding_past_each_other_never_below_d_s_one_period_ahead(
        hull_cell, seed, gain, late, share):
    """The UR5's forearm driven along and into the Panda's link 5 and hand (starts and
    twists scattered about the ``sag`` scenario of test/test_ros_servo_arms.py): with the
    first-order dampers alone such slides went to 9.73 mm (d_s 10 mm); checked one period
    ahead (eqs. D3-D4), the distance measured here after every period never goes below d_s
    by more than the scene's and this distance differ (1e-6 m)."""
    robots, part_base = hull_cell[2:]
    rng = np.random.default_rng(seed)
    q = np.concatenate(SAG_Q) + rng.normal(0.0, 0.03, 13)
    v = SAG_TWIST * rng.uniform(0.5, 1.5) + rng.normal(0.0, 0.02, 6)
    assume(hull_distances(robots, part_base).closest(q, 6) >= D_SAFETY)
    distances, _ = slide(hull_cell, q, v, gain, late, share=share)
    assert min(distances) >= D_SAFETY - 1e-5


@pytest.mark.parametrize("late", [False, True])
def test_the_sag_slide_is_held_at_d_s_by_the_re_solves(hull_cell, late):
    """The ``sag`` start and twist itself, with eq. S4's pull unbounded (its joints at their
    velocity limit, the case found): the slide comes to d_s, the check one period ahead
    corrects periods there (no zero motion), and the distance stays within 0.1 mm above d_s
    and never 0.01 mm below it."""
    distances, servo = slide(hull_cell, np.concatenate(SAG_Q), SAG_TWIST, 1.0, late,
                             share=100.0)
    assert D_SAFETY - 1e-5 <= min(distances) < D_SAFETY + 1e-4
    assert servo.lookahead_corrections > 0 and servo.lookahead_holds == 0


_HULLS: dict[int, HullDistances] = {}


def hull_distances(robots, part_base) -> HullDistances:
    """One HullDistances per cell (hypothesis runs the test many times in one fixture)."""
    key = id(robots)
    if key not in _HULLS:
        _HULLS[key] = HullDistances(robots, part_base)
    return _HULLS[key]


AROUND_Q = np.array([-0.51, -1.43, 2.33, -1.71, 1.67, 1.75,
                     -1.66, 0.87, 1.26, -2.22, 1.39, 2.04, -1.55])  # far from mid-range
AROUND_TWIST = np.array([0.041, 0.036, -0.095, -0.114, 0.148, 0.157])


@pytest.mark.parametrize("late", [False, True])
def test_the_bounded_null_space_pull_keeps_the_measured_twist_from_a_far_start(arm_pair,
                                                                              late):
    """UR5 + Panda from a start far from mid-range, 1 rad/s limits, 10 ms periods, a constant
    twist: with eq. S4's pull at its defaults (1/s, bounded to 0.1 of each velocity limit)
    the relative twist measured from the motion (finite differences of the relative pose
    over each period) stays within 0.6 % of the command (``late``: the robots move by the
    previous period's output); unbounded (share 100, as before the bound), the joints run at
    their limit and it is 5.1 % (16 %) off. The bounded pull still takes the joints toward
    mid-range."""
    results = {}
    for name, config in (("bounded", ServoConfig(period_s=HULL_DT)),
                         ("unbounded", ServoConfig(period_s=HULL_DT,
                                                   nullspace_speed_share=100.0)),
                         ("no pull", ServoConfig(period_s=HULL_DT, nullspace_gain=0.0))):
        servo = CooperativeServo(arm_pair, HULL_LIMITS, config)
        errors = []
        for k, (before, q, out) in enumerate(drive(servo, AROUND_Q, AROUND_TWIST, late, 100)):
            if k >= 30:  # past the acceleration from rest
                twist = measured_twist(relative_pose(arm_pair, before, 6),
                                       relative_pose(arm_pair, q, 6), HULL_DT)
                errors.append(np.linalg.norm(twist - out.twist) / np.linalg.norm(out.twist))
        results[name] = (max(errors), float(q @ q))  # mid-range is 0 for +-2.9
    bounded, unbounded, free = results["bounded"], results["unbounded"], results["no pull"]
    assert bounded[0] < 6e-3 and unbounded[0] > 3e-2  # 1.7e-3 / 5.1e-2 measured (late:
    # 5.0e-3 / 0.16); without the pull 6e-4 (1.8e-3)
    assert bounded[1] < free[1]  # |q - q_mid|^2 at the end: the pull still pulls
