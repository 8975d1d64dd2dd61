"""cooperative_servo through ROS: the closed loop with simulated robots, stepped in lockstep.

Every numerical claim is measured in test/servo_cell.py's deterministic cell: the sims, the
servo and the clock advance one period at a time, messages go through DDS, and every wait is
for a message (no wall-clock window). The effect is measured from the motion, independently
of the servo: relative poses from the sims' published joint states by Pinocchio
(``servo_cell.MeasuredPair``), errors as ``|p - p*|`` and ``arccos((tr(R^T R*) - 1) / 2)``,
twists as finite differences of consecutive poses. Robots: 3TR (tool) + 2R (part), part
base 1.2 m along x turned to face the tool robot, period 10 ms.
"""

from __future__ import annotations

import functools
import math
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from servo_cell import (
    SECOND,
    MeasuredDistance,
    MeasuredPair,
    ServoCell,
    base_pose,
    position_error,
    rotation_error,
    twist_by_difference,
)
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from coop_kinematics import load_robot
from coop_kinematics.ros.message_conversions import fill_pose
from coop_kinematics.ros.servo_demo import DEMO_LIMITS, START, circle_target
from coop_kinematics.ros.servo_node import CooperativeServoNode
from coop_kinematics.servo import ServoState
from coop_kinematics.servo.status import STATE_CODES, StatusCode
from coop_kinematics.testing import RosHarness, joint_state

PART_BASE = [1.2, 0.0, 0.0, 0.0, 0.0, math.pi]
LIMITS = {
    "tool_lower_limits": [-0.5, -0.5, -0.5, -3.0],
    "tool_upper_limits": [0.5, 0.5, 0.5, 3.0],
    "tool_velocity_limits": [0.25, 0.25, 0.25, 1.0],
    "tool_acceleration_limits": [2.0, 2.0, 2.0, 5.0],
    "part_lower_limits": [-3.0],
    "part_upper_limits": [3.0],
    "part_velocity_limits": [1.0],
    "part_acceleration_limits": [5.0],
}
SERVO = {"part_base_pose": PART_BASE, **LIMITS}
OFFSETS = {"tool": [0.0, 0.0, 0.0, 0.1], "part": [0.6, 0.2]}
DT = 0.01
MOVING_TWIST = np.array([0.02, 0.0, 0.01, 0.0, 0.05, 0.1])  # the stop and pause tests
ACCELERATION = np.array(LIMITS["tool_acceleration_limits"] + LIMITS["part_acceleration_limits"]
                        * 2)
EXECUTOR = "events"  # the cheaper executor: a lockstep period costs a few callbacks each way


def measured_pair() -> MeasuredPair:
    """The relative pose from joint states by Pinocchio (servo_cell.MeasuredPair)."""
    return MeasuredPair(load_robot("3tr"), load_robot("2r"), np.eye(4), base_pose(PART_BASE))


START_NAMES = {"tool": ["q1", "q2", "q3", "q4"], "part": ["q5", "q6"]}


def start_pose(pair: MeasuredPair) -> np.ndarray:
    """The relative pose at OFFSETS (the sims' start), measured."""
    return pair.pose_at(START_NAMES["tool"], OFFSETS["tool"], START_NAMES["part"],
                        OFFSETS["part"])


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * SECOND + msg.header.stamp.nanosec


def twist_msg(stamp_ns: int, frame: str, values) -> TwistStamped:
    msg = TwistStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, SECOND)
    msg.header.frame_id = frame
    t = msg.twist
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = map(float,
                                                                                       values)
    return msg


def pose_msg(stamp_ns: int, frame: str, pose: np.ndarray) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, SECOND)
    msg.header.frame_id = frame
    fill_pose(msg, pose)
    return msg


def test_constant_relative_twist_measured_from_the_motion_within_1e_3_for_10_s():
    """The relative twist as the finite difference of the relative pose between consecutive
    joint states (Pinocchio's poses), not the velocities the sims echo back."""
    pair = measured_pair()
    v = np.array([0.01, -0.005, 0.008, 0.02, -0.03, 0.05])
    periods = 1000
    with RosHarness(executor=EXECUTOR) as ros:
        cell = ServoCell(ros, SERVO, OFFSETS)
        tool_states, part_states = cell.run(periods, lambda now: twist_msg(now, "part", v))
        tool_commands = cell.commands["tool"].wait_for(periods)
        part_commands = cell.commands["part"].wait_for(periods)
    steps = [record.step for record in cell.records]
    tracking = [k for k, s in enumerate(steps) if s.state is ServoState.TRACKING]
    assert len(tracking) >= periods - 10  # after the acceleration ramp from rest
    assert set(tracking) == set(range(tracking[0], periods))
    poses = [pair.pose(t, p) for t, p in zip(tool_states, part_states, strict=True)]
    stamps = [stamp_ns(m) for m in tool_states]
    assert stamps == [stamp_ns(m) for m in part_states]
    worst = 0.0
    for k, step in enumerate(steps):
        # wiring: the command was computed from the state the sims published in the same
        # period, and the messages carry it
        np.testing.assert_array_equal(step.q, tool_states[k].position.tolist()
                                      + part_states[k].position.tolist())
        np.testing.assert_array_equal(tool_commands[k].data, step.qd_tool)
        np.testing.assert_array_equal(part_commands[k].data, step.qd_part)
        # a sim applies the command it receives from its next tick on (like a velocity
        # controller): command k moves the robots from state k + 1 to state k + 2
        if k in tracking and k + 2 < len(poses):
            dt = (stamps[k + 2] - stamps[k + 1]) * 1e-9
            measured = twist_by_difference(poses[k + 1], poses[k + 2], dt)
            worst = max(worst, np.linalg.norm(measured - v) / np.linalg.norm(v))
    print(f"constant twist, measured from the motion: worst {worst:.3g} relative")
    assert worst < 1e-3
    q_moved = np.abs(np.array(part_states[-1].position) - np.array(part_states[0].position))
    assert q_moved[0] > 0.01  # the part robot moved too (q5)


def test_pose_target_2cm_and_10deg_away_converges_below_0p1mm_and_0p01deg():
    pair = measured_pair()
    start = start_pose(pair)
    target = start.copy()
    offset = np.array([0.3, -0.8, 0.5])
    target[:3, 3] += 0.02 * offset / np.linalg.norm(offset)
    axis = np.array([0.6, -0.8, 0.0])  # unit
    target[:3, :3] = pin.exp3(math.radians(10.0) * axis) @ start[:3, :3]
    assert position_error(start, target) == pytest.approx(0.02, rel=1e-12)
    assert math.degrees(rotation_error(start, target)) == pytest.approx(10.0, rel=1e-9)
    with RosHarness(executor=EXECUTOR) as ros:
        cell = ServoCell(ros, {**SERVO, "pose_gain": 10.0}, OFFSETS)
        tool_states, part_states = cell.run(300, lambda now: pose_msg(now, "part", target))
    final = pair.pose(tool_states[-1], part_states[-1])
    print(f"pose target after 3 s: {position_error(final, target) * 1e3:.3g} mm, "
          f"{math.degrees(rotation_error(final, target)):.3g} deg")
    assert position_error(final, target) < 1e-4
    assert math.degrees(rotation_error(final, target)) < 0.01
    # it moved there: the first state was the start, 2 cm and 10 deg away
    first = pair.pose(tool_states[0], part_states[0])
    assert position_error(first, target) == pytest.approx(0.02, rel=1e-9)


def test_circle_in_the_part_frame_is_tracked_within_1mm_after_the_first_second():
    """The demo's circle (coop_servo_demo): 5 cm radius, 10 s a lap, +-5 deg tilt; the error
    of each published joint state's relative pose (Pinocchio) to the target at its stamp."""
    assert DEMO_LIMITS == LIMITS and START == OFFSETS
    pair = measured_pair()
    start = start_pose(pair)
    periods = 1100  # one lap (10 s) and a tenth
    with RosHarness(executor=EXECUTOR) as ros:
        cell = ServoCell(ros, {**SERVO, "pose_gain": 20.0}, OFFSETS)
        t0 = cell.now_ns
        for _ in range(periods):
            t = (cell.now_ns - t0) * 1e-9
            cell.period(command=pose_msg(cell.now_ns, "part", circle_target(start, t)))
        tool_states = cell.states["tool"].wait_for(periods)
        part_states = cell.states["part"].wait_for(periods)
    errors = []
    for tool_state, part_state in zip(tool_states, part_states, strict=True):
        t = (stamp_ns(tool_state) - t0) * 1e-9
        if t >= 1.0:
            target = circle_target(start, t)
            pose = pair.pose(tool_state, part_state)
            errors.append((position_error(pose, target), rotation_error(pose, target)))
    assert len(errors) == periods - 100
    position, rotation = np.max(errors, axis=0)
    print(f"circle after the first second: max {position * 1e3:.3g} mm, RMS "
          f"{math.sqrt(np.mean(np.square(errors)[:, 0])) * 1e3:.3g} mm, rotation max "
          f"{math.degrees(rotation):.3g} deg")
    assert position < 1e-3
    assert math.degrees(rotation) < 0.1
    part_q = np.array([m.position.tolist() for m in part_states])
    assert np.ptp(part_q[:, 0]) > 0.02 and np.ptp(part_q[:, 1]) > 0.02  # the part moves too


def test_stale_command_brings_both_robots_to_zero_within_timeout_deceleration_and_a_period():
    v, accel = MOVING_TWIST, ACCELERATION
    with RosHarness(executor=EXECUTOR) as ros:
        cell = ServoCell(ros, SERVO, OFFSETS)
        for _ in range(50):
            cell.period(command=twist_msg(cell.now_ns, "part", v))
        last_stamp = cell.records[-1].now_ns
        moving = cell.records[-1].step.qd
        for _ in range(60):
            cell.period()
        published = cell.servo.outputs.published
        tool_commands = cell.commands["tool"].wait_for(published)
        part_commands = cell.commands["part"].wait_for(published)
    assert published < len(cell.records)  # at rest it went quiet
    decel_s = float(np.max(np.abs(moving) / accel))
    # the k-th command message is period k's (lockstep, reliable, in order)
    zero = next(k for k in range(50, published)
                if not any(tool_commands[k].data) and not any(part_commands[k].data))
    assert cell.records[zero].now_ns <= last_stamp + (0.1 + decel_s + DT) * SECOND
    assert published - zero == 4  # halt_message_count zero commands, then none
    states = [r.step.state for r in cell.records[50:zero + 1]]
    assert ServoState.HALTING in states and states[-1] is ServoState.IDLE
    # while the command is still live (its stamp within 0.1 s) the robots keep tracking
    assert all(r.step.qd.any() for r in cell.records[50:59])


def test_stale_joint_states_bring_both_robots_to_zero_and_read_stale():
    v = MOVING_TWIST
    with RosHarness(executor=EXECUTOR) as ros:
        cell = ServoCell(ros, SERVO, OFFSETS)
        for _ in range(50):
            cell.period(command=twist_msg(cell.now_ns, "part", v))
        last_part_state = cell.records[-1].now_ns
        for _ in range(60):  # the part robot falls silent; commands keep coming
            cell.period(roles=("tool",), command=twist_msg(cell.now_ns, "part", v))
        diagnostics = ros.collect("/diagnostics", DiagnosticArray)
        ros.wait_for_matching(diagnostics)
        cell.servo.diagnostics.publish_now()
        (status,) = diagnostics.wait_for(1)[-1].status
    records = cell.records[50:]
    stale = [r for r in records if r.step.state is ServoState.STALE]
    first_stale = stale[0].now_ns
    assert first_stale - last_part_state == pytest.approx(0.26 * SECOND, abs=1)  # > 0.25 s
    moving = cell.records[49].step.qd
    accel = ACCELERATION
    zero = next(r.now_ns for r in records if not r.step.qd.any())
    assert zero - first_stale <= (float(np.max(np.abs(moving) / accel)) + DT) * SECOND
    assert records[-1].step.state is ServoState.STALE
    values = {kv.key: kv.value for kv in status.values}
    assert status.level == b"\x02" and values["state"] == "stale"
    assert values["part.stale"] == "True" and values["tool.stale"] == "False"
    assert values["part.stale_events"] == "1"
    assert "part robot stale" in status.message


COLLISION_START = {"tool": [0.0, 0.45, 0.30, 0.1], "part": [0.6, 0.2]}
TOWARD_THE_TABLE = [0.0, 0.07, -0.07, 0.0, 0.0, 0.0]  # part frame: the spindle into the table


@pytest.mark.parametrize("collision_check", [True, False])
def test_a_twist_into_the_part_robot_stops_at_the_safety_distance_measured_independently(
        collision_check):
    """3TR + 2R: a relative twist that drives the tool robot's spindle (link 4) into the part
    robot's table (6 cm deep within 2.5 s without collision checking). The distance is
    measured in the test (coal on the test's own shapes placed from Pinocchio's frame poses
    of the published joint states), never by the servo's scene. Without collision checking
    the same command goes through the table (the measurement sees it)."""
    pair = measured_pair()
    meter = MeasuredDistance(pair)
    d_s = 0.01
    periods = 260
    parameters = {**SERVO, "collision_check": collision_check,
                  "tool_lower_limits": [-1.0, -1.0, -1.0, -3.0],
                  "tool_upper_limits": [1.0, 1.0, 1.0, 3.0]}
    with RosHarness(executor=EXECUTOR) as ros:
        cell = ServoCell(ros, parameters, COLLISION_START)
        tool_states, part_states = cell.run(
            periods, lambda now: twist_msg(now, "part", TOWARD_THE_TABLE))
        codes = [m.data for m in cell.status.wait_for(periods)]
        markers = None
        if collision_check:  # ~/collision_markers at the final state (stepped: no timer)
            collector = ros.collect("/cooperative_servo/collision_markers", MarkerArray)
            # both sides: the servo publishes markers only to a subscription it has seen
            ros.wait_for_matching(collector, cell.servo.markers.publisher)
            cell.servo.publish_markers()
            markers = collector.wait_for(1)[-1]
    measured = [meter.between_robots(t, p)
                for t, p in zip(tool_states, part_states, strict=True)]
    closest, where = min(measured)
    print(f"collision_check {collision_check}: closest {closest * 1e3:.3f} mm ({where})")
    states = [record.step.state for record in cell.records]
    if not collision_check:
        assert cell.servo.servo.collision is None
        assert closest < d_s - 1e-3  # it would go through
        return
    assert closest >= d_s - 1e-3
    assert closest < d_s + 1e-3  # it came up to d_s: the command did drive it there
    slowed = [k for k, s in enumerate(states)
              if s in (ServoState.COLLISION_SLOWING, ServoState.COLLISION_HALT)]
    assert slowed and set(slowed) == set(range(slowed[0], periods))  # from then on
    assert states[-1] in (ServoState.COLLISION_SLOWING, ServoState.COLLISION_HALT)
    assert all(codes[k] in (StatusCode.DECELERATE_FOR_COLLISION,
                            StatusCode.HALT_FOR_COLLISION) for k in slowed)
    last = cell.records[-1].step
    assert last.closest_pair == ("tool/spindle", "part/table") and last.active_constraints >= 1
    assert last.min_distance == pytest.approx(measured[-2][0], abs=1e-5)
    # the markers: every body in world_frame, the closest pair's segment red at d_s
    bodies = [m for m in markers.markers if m.ns == "bodies" and m.id < 1000]
    assert len(bodies) == len(cell.servo.servo.collision.names)
    assert all(m.header.frame_id == "world" for m in markers.markers)
    (lines,) = [m for m in markers.markers if m.ns == "pairs"]
    segments = [(np.array([a.x, a.y, a.z]), np.array([b.x, b.y, b.z]), c)
                for a, b, c in zip(lines.points[::2], lines.points[1::2], lines.colors[::2],
                                   strict=True)]
    shortest = min(segments, key=lambda seg: np.linalg.norm(seg[0] - seg[1]))
    assert np.linalg.norm(shortest[0] - shortest[1]) == pytest.approx(measured[-1][0],
                                                                       abs=1e-5)
    assert (shortest[2].r, shortest[2].g) == pytest.approx((1.0, 0.0), abs=1e-3)
    spindle = bodies[cell.servo.servo.collision.names.index("tool/spindle")]
    frames = pair.frame_poses("tool", list(tool_states[-1].name), list(tool_states[-1].position))
    expected = frames[4] @ load_robot("3tr").model.collision_bodies[3].origin
    p = spindle.pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], expected[:3, 3], rtol=0, atol=1e-9)
    # it stops along the commanded direction: the last periods barely move
    motion = twist_by_difference(pair.pose(tool_states[-2], part_states[-2]),
                                 pair.pose(tool_states[-1], part_states[-1]), DT)
    assert np.linalg.norm(motion) < 0.05 * np.linalg.norm(TOWARD_THE_TABLE)


def test_status_codes_are_moveit_servos_where_the_meaning_is_the_same():
    """Jazzy's moveit_servo::StatusCode (utils/datatypes.hpp); every state has a code."""
    assert {c.name: c.value for c in StatusCode if c.value < 100} == {
        "INVALID": -1, "NO_WARNING": 0, "DECELERATE_FOR_APPROACHING_SINGULARITY": 1,
        "DECELERATE_FOR_COLLISION": 4, "HALT_FOR_COLLISION": 5, "JOINT_BOUND": 6}
    assert set(STATE_CODES) == set(ServoState)
    assert STATE_CODES[ServoState.COLLISION_HALT] == 5
    assert STATE_CODES[ServoState.COLLISION_SLOWING] == 4
    assert STATE_CODES[ServoState.JOINT_BOUND] == 6
    assert all(-128 <= c.value <= 127 for c in StatusCode)  # std_msgs/Int8


def test_pause_decelerates_to_zero_and_stays_counts_commands_and_resume_applies_the_next():
    pair = measured_pair()
    v, accel = MOVING_TWIST, ACCELERATION
    with RosHarness(executor=EXECUTOR) as ros:
        cell = ServoCell(ros, SERVO, OFFSETS)
        for _ in range(50):
            cell.period(command=twist_msg(cell.now_ns, "part", v))
        moving = cell.records[-1].step.qd
        paused = cell.set_paused(True)
        paused_at, accepted = len(cell.records), cell.servo.commands_accepted
        for _ in range(60):
            cell.period(command=twist_msg(cell.now_ns, "part", v))
        again = cell.set_paused(True)
        diagnostics = ros.collect("/diagnostics", DiagnosticArray)
        ros.wait_for_matching(diagnostics)
        cell.servo.diagnostics.publish_now()
        (status,) = diagnostics.wait_for(1)[-1].status
        resumed = cell.set_paused(False)
        for _ in range(40):
            cell.period(command=twist_msg(cell.now_ns, "part", v))
        cell.publish_states()
        n = len(cell.records)
        tool_states = cell.states["tool"].wait_for(n + 1)
        part_states = cell.states["part"].wait_for(n + 1)
        codes = [m.data for m in cell.status.wait_for(n)]
    assert paused.success and paused.message.startswith("paused")
    assert again.success and again.message == "already paused"
    assert resumed.success and resumed.message.startswith("resumed")
    assert cell.servo.pause.commands_while_paused == 60
    assert cell.servo.commands_accepted == accepted + 40
    poses = [pair.pose(t, p) for t, p in zip(tool_states, part_states, strict=True)]
    speeds = [np.linalg.norm(twist_by_difference(poses[k], poses[k + 1], DT))
              for k in range(n)]
    # measured: stopped within the deceleration time (+ the sims' one-period hold), then
    # exactly still while paused
    decel = math.ceil(float(np.max(np.abs(moving) / (accel * DT))) - 1e-9)
    assert speeds[paused_at] > 0.0
    still = range(paused_at + decel + 1, paused_at + 61)
    assert all(speeds[k] < 1e-12 for k in still)  # rounding of log3 at identity only
    assert all(tool_states[k].position.tolist() == tool_states[k + 1].position.tolist()
               and part_states[k].position.tolist() == part_states[k + 1].position.tolist()
               for k in still)
    q = np.array([t.position.tolist() + p.position.tolist()
                  for t, p in zip(tool_states, part_states, strict=True)])
    qd = np.diff(q, axis=0) / DT
    assert np.all(np.abs(np.diff(qd, axis=0)) <= accel * DT * (1 + 1e-9) + 1e-12)
    # resumed: the commanded twist again (command n - 2 moves state n - 1 to n)
    measured = twist_by_difference(poses[n - 1], poses[n], DT)
    assert np.linalg.norm(measured - v) / np.linalg.norm(v) < 1e-3
    values = {kv.key: kv.value for kv in status.values}
    assert status.level == b"\x01" and "paused (~/pause_servo)" in status.message
    assert values["paused"] == "True" and values["commands_while_paused"] == "60"
    assert values["status_code"] == "103" and values["state"] == "idle"
    assert values["min_distance"] == "inf" and values["closest_pair"] == ""  # no collision
    assert values["active_constraints"] == "0" and values["task_scale"] == "nan"
    assert codes[paused_at - 1] == StatusCode.NO_WARNING
    assert codes[paused_at:paused_at + 60] == [StatusCode.PAUSED] * 60
    assert codes[-1] == StatusCode.NO_WARNING


def test_refused_commands_are_counted_by_reason_and_change_nothing():
    with RosHarness(executor=EXECUTOR) as ros:
        cell = ServoCell(ros, SERVO, OFFSETS)
        good = twist_msg(cell.now_ns, "tool", [0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
        cell.period(command=good)
        for msg in (twist_msg(cell.now_ns, "world", [0.0] * 6),
                    twist_msg(cell.now_ns, "part", [math.nan] + [0.0] * 5),
                    twist_msg(cell.now_ns, "part", [0.0] * 5 + [1e12]),
                    twist_msg(cell.now_ns - SECOND, "part", [0.0] * 6),
                    pose_msg(cell.now_ns, "tool", np.eye(4))):
            cell.send(msg)
        bad_quaternion = pose_msg(cell.now_ns, "part", np.eye(4))
        bad_quaternion.pose.orientation.w = 2.0
        cell.send(bad_quaternion)
        step = cell.period()
    assert cell.servo.refused == {"wrong_frame": 2, "non_finite": 1, "out_of_range": 1,
                                  "bad_quaternion": 1, "expired": 1, "future_stamp": 0}
    assert cell.servo.commands_accepted == 1
    assert step.twist is not None  # still the tool-frame twist, rotated into the part frame
    pose = measured_pair().pose_at(START_NAMES["tool"], step.q[:4], START_NAMES["part"],
                                   step.q[4:])
    np.testing.assert_allclose(step.twist[:3], pose[:3, :3] @ [0.01, 0.0, 0.0], rtol=0,
                               atol=1e-15)


def test_trajectory_output_holds_joint_names_and_one_point_a_period_ahead():
    q_tool, q_part = [0.01, -0.02, 0.03, 0.1], [0.6, 0.2]
    now = 50 * SECOND
    with RosHarness() as ros:
        servo = ros.start_node(
            functools.partial(CooperativeServoNode, start_timer=False, clock_ns=lambda: now),
            parameters={**SERVO, "command_out_type": "trajectory", "command_qos": "reliable",
                        "joint_states_qos": "reliable", "tool_acceleration_limits": [math.inf],
                        "part_acceleration_limits": [math.inf]})
        trajectories = {r: ros.collect(f"/{r}/joint_trajectory", JointTrajectory)
                        for r in ("tool", "part")}
        states = {r: ros.publisher(f"/{r}/joint_states") for r in ("tool", "part")}
        twist = ros.publisher("/relative_twist_cmd", TwistStamped)
        ros.wait_for_matching(*trajectories.values(), *states.values(), twist)
        states["tool"].publish(joint_state(["q1", "q2", "q3", "q4"], q_tool, stamp_ns=now))
        states["part"].publish(joint_state(["q6", "q5"], q_part[::-1], stamp_ns=now))
        twist.publish(twist_msg(now, "part", [0.01, 0.0, 0.0, 0.0, 0.0, 0.02]))
        ros.wait_until(lambda: servo.commands_accepted == 1
                       and all(s.q is not None for s in servo.sources.values()), 10.0,
                       "the states and the command")
        step = servo.step()
        messages = {r: c.wait_for(1)[0] for r, c in trajectories.items()}
    assert step.state is ServoState.TRACKING
    for role, joints, q, qd in (("tool", ["q1", "q2", "q3", "q4"], q_tool, step.qd_tool),
                                ("part", ["q5", "q6"], q_part, step.qd_part)):
        msg = messages[role]
        assert list(msg.joint_names) == joints
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (0, 0)  # start now
        (point,) = msg.points
        assert (point.time_from_start.sec, point.time_from_start.nanosec) == (0, 10_000_000)
        np.testing.assert_array_equal(point.velocities, qd)
        np.testing.assert_allclose(point.positions, np.array(q) + qd * DT, rtol=0, atol=1e-16)


@pytest.mark.parametrize("arguments, message", [
    (["-p", "tool_velocity_limits:=[0.5, 0.5]"],
     "parameter 'tool_velocity_limits': expected 1 or 4 values"),
    (["-p", "tool_velocity_limits:=[.inf]", "-p", "part_velocity_limits:=[1.0]"],
     "parameter 'tool_velocity_limits': joint 'q1' has no finite velocity limit"),
    (["-p", "tool_velocity_limits:=[1.0]", "-p", "part_velocity_limits:=[1.0]", "-p",
      "pose_gain:=200.0"], "pose_gain x period_s = 2 must be in [0, 1]"),
    (["-p", "cell:=/nonexistent/cell.yaml"], "/nonexistent/cell.yaml: no such file"),
    (["-p", 'tool_shapes:="[{name: tool, shape: cone, radius: 0.02}]"'],
     "parameter 'tool_shapes'"),
    (["-p", "srdf:=/nonexistent/pair.srdf"], "/nonexistent/pair.srdf"),
    (["-p", "disabled_collision_pairs:=['tool/arm']"],
     "parameter 'disabled_collision_pairs': 'tool/arm' is not two different names"),
    (["-p", "disabled_collision_pairs:=['tool/arm part/nothing']"], "part/nothing"),
    (["-p", "collision_gain:=5.0"], "parameters 'collision_gain' / 'publish_period'"),
])
def test_bad_configuration_stops_at_start_with_one_line_and_exit_2(arguments, message):
    code = "import sys; from coop_kinematics.ros.servo_node import main; sys.exit(main())"
    result = subprocess.run([sys.executable, "-c", code, "--ros-args", *arguments],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and message in lines[0], result.stderr

