"""cooperative_servo through ROS: the closed loop with simulated robots, stepped in lockstep.

Every numerical claim is measured in test/servo_cell.py's deterministic cell: the sims, the
servo and the clock advance one period at a time, messages go through DDS, and every wait is
for a message (no wall-clock window). Robots: 3TR (tool) + 2R (part), part base 1.2 m along
x turned to face the tool robot, period 10 ms.
"""

from __future__ import annotations

import functools
import math
import subprocess
import sys

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from servo_cell import SECOND, ServoCell
from trajectory_msgs.msg import JointTrajectory

from coop_kinematics import Cooperation, load_robot
from coop_kinematics.ros.message_conversions import fill_pose
from coop_kinematics.ros.servo_demo import DEMO_LIMITS, START, circle_target
from coop_kinematics.ros.servo_node import CooperativeServoNode
from coop_kinematics.rotation import rotation_from_rpy
from coop_kinematics.servo import ServoState
from coop_kinematics.servo.law import pose_error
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
EXECUTOR = "events"  # the cheaper executor: a lockstep period costs a few callbacks each way


def cooperation() -> Cooperation:
    base = np.eye(4)
    base[:3, :3] = rotation_from_rpy(*PART_BASE[3:])
    base[:3, 3] = PART_BASE[:3]
    return Cooperation(load_robot("3tr"), load_robot("2r"), np.eye(4), base)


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


def relative_state(coop: Cooperation, tool_msg, part_msg):
    """The relative pose and twist of the sims' published states (positions, velocities)."""
    return coop.evaluate(np.array(tool_msg.position), np.array(tool_msg.velocity), None,
                         np.array(part_msg.position), np.array(part_msg.velocity), None)


def test_constant_relative_twist_exact_at_its_state_and_measured_within_1e_3_for_10_s():
    coop = cooperation()
    v = np.array([0.01, -0.005, 0.008, 0.02, -0.03, 0.05])
    periods = 1000
    with RosHarness(executor=EXECUTOR) as ros:
        cell = ServoCell(ros, SERVO, OFFSETS)
        for _ in range(periods):
            cell.period(command=twist_msg(cell.now_ns, "part", v))
        cell.publish_states()
        tool_states = cell.states["tool"].wait_for(periods + 1)
        part_states = cell.states["part"].wait_for(periods + 1)
        tool_commands = cell.commands["tool"].wait_for(periods)
        part_commands = cell.commands["part"].wait_for(periods)
    steps = [record.step for record in cell.records]
    tracking = [k for k, s in enumerate(steps) if s.state is ServoState.TRACKING]
    assert len(tracking) >= periods - 10  # after the acceleration ramp from rest
    assert set(tracking) == set(range(tracking[0], periods))
    worst = 0.0
    for k, step in enumerate(steps):
        # the command was computed from the state the sims published in the same period
        np.testing.assert_array_equal(step.q, tool_states[k].position.tolist()
                                      + part_states[k].position.tolist())
        np.testing.assert_array_equal(tool_commands[k].data, step.qd_tool)
        np.testing.assert_array_equal(part_commands[k].data, step.qd_part)
        if k not in tracking:
            continue
        jac = coop.evaluate(step.q[:4], None, None, step.q[4:], None, None).jacobian
        np.testing.assert_allclose(jac @ step.qd, v, rtol=0, atol=1e-9 * np.linalg.norm(v))
        # measured: the next published state moves with the command it holds
        measured = relative_state(coop, tool_states[k + 1], part_states[k + 1]).twist
        worst = max(worst, np.linalg.norm(measured - v) / np.linalg.norm(v))
    assert worst < 1e-3
    q_moved = np.abs(steps[-1].q - steps[0].q)
    assert q_moved[4] > 0.01  # the part robot moved too (q5)


def test_pose_target_2cm_and_10deg_away_converges_below_0p1mm_and_0p01deg():
    coop = cooperation()
    start = coop.evaluate(OFFSETS["tool"], None, None, OFFSETS["part"], None, None).pose
    target = start.copy()
    offset = np.array([0.3, -0.8, 0.5])
    target[:3, 3] += 0.02 * offset / np.linalg.norm(offset)
    axis = np.array([0.6, -0.8, 0.0])  # unit
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    angle = math.radians(10.0)
    turn = np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * k @ k  # Rodrigues
    target[:3, :3] = turn @ start[:3, :3]
    initial = pose_error(start, target)
    assert np.linalg.norm(initial[:3]) == pytest.approx(0.02, rel=1e-12)
    assert math.degrees(np.linalg.norm(initial[3:])) == pytest.approx(10.0, rel=1e-12)
    with RosHarness(executor=EXECUTOR) as ros:
        cell = ServoCell(ros, {**SERVO, "pose_gain": 10.0}, OFFSETS)
        for _ in range(300):
            cell.period(command=pose_msg(cell.now_ns, "part", target))
        cell.publish_states()
        tool_states = cell.states["tool"].wait_for(301)
        part_states = cell.states["part"].wait_for(301)
    final = relative_state(coop, tool_states[-1], part_states[-1]).pose
    err = pose_error(final, target)
    assert np.linalg.norm(err[:3]) < 1e-4
    assert math.degrees(np.linalg.norm(err[3:])) < 0.01


def test_circle_in_the_part_frame_is_tracked_within_1mm_after_the_first_second():
    """The demo's circle (coop_servo_demo): 5 cm radius, 10 s a lap, +-5 deg tilt."""
    assert DEMO_LIMITS == LIMITS and START == OFFSETS
    coop = cooperation()
    start = coop.evaluate(OFFSETS["tool"], None, None, OFFSETS["part"], None, None).pose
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
    for k in range(100, periods):
        pose = relative_state(coop, tool_states[k], part_states[k]).pose
        err = pose_error(pose, circle_target(start, k * DT))
        errors.append((np.linalg.norm(err[:3]), np.linalg.norm(err[3:])))
    position, rotation = np.max(errors, axis=0)
    assert position < 1e-3
    assert math.degrees(rotation) < 0.1
    part_q = np.array([m.position.tolist() for m in part_states])
    assert np.ptp(part_q[:, 0]) > 0.02 and np.ptp(part_q[:, 1]) > 0.02  # the part moves too


def test_stale_command_brings_both_robots_to_zero_within_timeout_deceleration_and_a_period():
    v = np.array([0.02, 0.0, 0.01, 0.0, 0.05, 0.1])
    accel = np.array(LIMITS["tool_acceleration_limits"] + [5.0, 5.0])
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
    v = np.array([0.02, 0.0, 0.01, 0.0, 0.05, 0.1])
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
    accel = np.array(LIMITS["tool_acceleration_limits"] + [5.0, 5.0])
    zero = next(r.now_ns for r in records if not r.step.qd.any())
    assert zero - first_stale <= (float(np.max(np.abs(moving) / accel)) + DT) * SECOND
    assert records[-1].step.state is ServoState.STALE
    values = {kv.key: kv.value for kv in status.values}
    assert status.level == b"\x02" and values["state"] == "stale"
    assert values["part.stale"] == "True" and values["tool.stale"] == "False"
    assert values["part.stale_events"] == "1"
    assert "part robot stale" in status.message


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
    pose = cooperation().evaluate(step.q[:4], None, None, step.q[4:], None, None).pose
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
])
def test_bad_configuration_stops_at_start_with_one_line_and_exit_2(arguments, message):
    code = "import sys; from coop_kinematics.ros.servo_node import main; sys.exit(main())"
    result = subprocess.run([sys.executable, "-c", code, "--ros-args", *arguments],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and message in lines[0], result.stderr

