"""``cooperation`` and ``cooperative_servo`` with a robot from ``tool/`` or
``part/robot_description`` (issue 16, part 2): ``<role>_robot`` set to an empty string.

Through DDS, the descriptions latched by the test (reliable, transient local, as
robot_state_publisher offers them); the outputs checked against the core's cooperation of the
same URDFs. Every wait is for matching, a message or a counter; the servo runs in
test/servo_cell.py's lockstep cell.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from fed_cooperation import FedNode
from geometry_msgs.msg import TwistStamped
from servo_cell import SECOND, ServoCell
from std_msgs.msg import Float64MultiArray, String
from test_ros_robot_description import (
    LATCHED,
    arm_urdf,
    core_robot,
    values_of,
    wait_for_status,
)

from coop_kinematics import Cooperation, load_robot
from coop_kinematics.description_rules import DescriptionState
from coop_kinematics.model.urdf import model_to_urdf
from coop_kinematics.ros.cooperation_node import CooperationNode
from coop_kinematics.ros.message_conversions import twist_to_array
from coop_kinematics.ros.servo_demo import DEMO_LIMITS, PART_BASE, START
from coop_kinematics.ros.servo_node import CooperativeServoNode
from coop_kinematics.rotation import rotation_from_rpy
from coop_kinematics.servo import ServoState
from coop_kinematics.streams import EstimatorConfig, RobotStream
from coop_kinematics.testing import RosHarness, joint_state

# the servo demo cell: its part base, limits and start positions
LIMITS, OFFSETS = DEMO_LIMITS, START


def part_base() -> np.ndarray:
    base = np.eye(4)
    base[:3, :3] = rotation_from_rpy(*PART_BASE[3:])
    base[:3, 3] = PART_BASE[:3]
    return base


def longer_3tr(urdf: str) -> str:
    """The 3TR URDF of ``model_to_urdf``, renamed, its tool 10 cm further out (same joints)."""
    fixed = ('<joint name="tool_fixed_joint" type="fixed">\n    <parent link="q4_link"/>\n'
             '    <child link="tool"/>\n    <origin xyz="0.0 0.0 ')
    longer = urdf.replace('<robot name="3tr"', '<robot name="3tr_long"').replace(
        fixed + '0.0"', fixed + '0.1"')
    assert longer.count("3tr_long") == 1 and fixed + '0.1"' in longer
    return longer


def twist_msg(stamp_ns: int, frame: str, values) -> TwistStamped:
    msg = TwistStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, SECOND)
    msg.header.frame_id = frame
    t = msg.twist
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = map(
        float, values)
    return msg


def test_cooperation_reads_a_remapped_tool_robot_description_and_refuses_other_joints():
    tool_urdf = model_to_urdf(load_robot("3tr").model)
    other = arm_urdf("arm_other", ("a1", "a2", "a3"), (0.4, 0.3, 0.2))
    suffix = "/cooperation: cooperation"
    with RosHarness() as ros:
        diagnostics = ros.collect("/diagnostics", DiagnosticArray)
        node = ros.start_node(
            CooperationNode, namespace="/cell",
            parameters={"tool_robot": "", "outputs": ["relative_twist"], "max_skew": 0.0,
                        "part_base_pose": PART_BASE, "diagnostics_period": 0.05},
            remappings={"tool/robot_description": "/tool_arm/robot_description"})
        twist = ros.collect("/cell/relative_twist", TwistStamped)
        tool = ros.publisher("/cell/tool/joint_states")
        part = ros.publisher("/cell/part/joint_states")
        ros.wait_for_matching(tool, part, twist, diagnostics)
        waiting = wait_for_status(ros, diagnostics, suffix,
                                  lambda s: s.level == DiagnosticStatus.WARN, "waiting")
        assert waiting.message == (
            "waiting for robot_description on /tool_arm/robot_description (0 publishers)")
        assert values_of(waiting)["tool.robot_description.state"] == "waiting"
        assert "part.robot_description.state" not in values_of(waiting)  # part: parameter

        description = ros.publisher("/tool_arm/robot_description", String, LATCHED)
        description.publish(String(data=tool_urdf))
        ros.wait_until(lambda: node.cooperation is not None, 20.0, "the pair built")
        coop = Cooperation(core_robot(tool_urdf), load_robot("2r"), np.eye(4), part_base())
        rng = np.random.default_rng(3)

        def pair_and_check(count: int, stamp0: int, coop: Cooperation) -> None:
            twist.clear()
            sent = []
            for k in range(count):
                stamp = stamp0 + k * 10_000_000
                q_t, qd_t = rng.uniform(-0.4, 0.4, 4), rng.uniform(-0.2, 0.2, 4)
                q_p, qd_p = rng.uniform(-1.0, 1.0, 2), rng.uniform(-0.5, 0.5, 2)
                tool.publish(joint_state(["q1", "q2", "q3", "q4"], q_t, qd_t, stamp_ns=stamp))
                part.publish(joint_state(["q5", "q6"], q_p, qd_p, stamp_ns=stamp))
                sent.append((q_t, qd_t, q_p, qd_p))
                twist.wait_for(k + 1)
            for k, (q_t, qd_t, q_p, qd_p) in enumerate(sent):
                expected = coop.evaluate(q_t, qd_t, None, q_p, qd_p, None).twist
                np.testing.assert_allclose(twist_to_array(twist.messages[k]), expected,
                                           atol=1e-9)

        pair_and_check(3, SECOND, coop)
        description.publish(String(data=other))
        ros.wait_until(lambda: node.descriptions["tool"].counts["joint_mismatch"] == 1, 20.0,
                       "the mismatch refused")
        refused = wait_for_status(ros, diagnostics, suffix,
                                  lambda s: s.level == DiagnosticStatus.ERROR, "ERROR")
        assert (
            "robot_description on /tool_arm/robot_description refused (joint_mismatch): "
            "joint(s) 'a1', 'a2', 'a3' of robot 'arm_other' are not in the joint_states in "
            "flight (joints q1, q2, q3, q4); keeping robot '3tr' (joints q1, q2, q3, q4)"
        ) in refused.message
        pair_and_check(2, 2 * SECOND, coop)  # the old model goes on
        # the same joints, the tool 10 cm further out: the pair is rebuilt
        description.publish(String(data=longer_3tr(tool_urdf)))
        ros.wait_until(lambda: node.descriptions["tool"].models_built == 2, 20.0, "rebuild")
        assert node.tool_robot.name == "3tr_long"
        longer = Cooperation(core_robot(longer_3tr(tool_urdf)), load_robot("2r"), np.eye(4),
                             part_base())
        pair_and_check(2, 3 * SECOND, longer)
        assert node.inputs["tool"].stream.counter.accepted == 7  # its input side went on


def test_cooperation_rebuild_drops_rows_of_the_old_model_and_keeps_the_estimator(
        rclpy_context):
    """In-process, never spun. A tool state waiting for its partner when a new tool
    description (same joints, the tool 10 cm further out) arrives holds the old model's row:
    it is dropped (``tool.unpaired_dropped``), never paired. The next pair is the new
    model's, with the tool's qd estimated from positions across the rebuild (the estimator
    goes on: a restarted one has no history at the first state after it)."""
    first = model_to_urdf(load_robot("3tr").model)
    longer = longer_3tr(first)
    fed = FedNode(rclpy_context, tool_robot="", outputs=["relative_twist"], max_skew=0.0,
                  part_base_pose=PART_BASE)
    node = fed.node
    tool_names, part_names = ["q1", "q2", "q3", "q4"], ["q5", "q6"]
    rng = np.random.default_rng(5)
    tool_q = 0.2 + np.cumsum(rng.uniform(-0.004, 0.004, (4, 4)), axis=0)  # 10 ms apart
    part_q, part_qd = rng.uniform(-1.0, 1.0, (4, 2)), rng.uniform(-0.5, 0.5, (4, 2))
    stamps = [SECOND + k * 10_000_000 for k in range(4)]
    try:
        fed.feed("tool", tool_names, tool_q[0], [], stamps[0])  # no model yet: counted
        assert node.inputs_without_model == {"tool": 1, "part": 0}
        assert node.descriptions["tool"].take(first) is DescriptionState.OK
        for k in range(2):
            fed.feed("tool", tool_names, tool_q[k], [], stamps[k])
            fed.feed("part", part_names, part_q[k], part_qd[k], stamps[k])
        fed.feed("tool", tool_names, tool_q[2], [], stamps[2])  # waits, the old model's row
        assert node.descriptions["tool"].take(longer) is DescriptionState.OK
        fed.feed("part", part_names, part_q[2], part_qd[2], stamps[2])  # no partner left
        fed.feed("tool", tool_names, tool_q[3], [], stamps[3])
        fed.feed("part", part_names, part_q[3], part_qd[3], stamps[3])
        twists = fed.published["relative_twist"]
        assert len(twists) == 3
        assert fed.status()[2]["tool.unpaired_dropped"] == "1"
        assert node.inputs["tool"].stream.counter.accepted == 4
        # the tool's qd at the last state: its whole stream through one estimator
        reference = RobotStream(core_robot(longer), EstimatorConfig(cutoff_hz=0.0))
        for k in range(4):
            assert reference.take(stamps[k], tool_names, tool_q[k], []) is None
        coop = Cooperation(core_robot(longer), load_robot("2r"), np.eye(4), part_base())
        expected = coop.evaluate(tool_q[3], reference.qd, None, part_q[3], part_qd[3],
                                 None).twist
        np.testing.assert_allclose(twist_to_array(twists[2]), expected, atol=1e-9)
    finally:
        fed.close()


def test_servo_waits_for_its_descriptions_and_commands_nothing_before():
    with RosHarness() as ros:
        diagnostics = ros.collect("/diagnostics", DiagnosticArray)
        node = ros.start_node(
            functools.partial(CooperativeServoNode, start_timer=False), namespace="/wait",
            parameters={"tool_robot": "", "part_robot": "", "diagnostics_period": 0.05})
        commands = ros.collect("/wait/tool/commands", Float64MultiArray)
        command = ros.publisher("/wait/relative_twist_cmd", TwistStamped)
        ros.wait_for_matching(command, commands, diagnostics)
        status = wait_for_status(ros, diagnostics, "/wait/cooperative_servo: cooperative_servo",
                                 lambda s: s.level == DiagnosticStatus.WARN, "waiting")
        assert status.message == (
            "waiting for robot_description on /wait/tool/robot_description (0 publishers); "
            "waiting for robot_description on /wait/part/robot_description (0 publishers)")
        assert values_of(status)["state"] == "waiting"
        command.publish(twist_msg(0, "part", [0.01, 0, 0, 0, 0, 0]))
        ros.wait_until(lambda: node.commands_without_model == 1, 10.0, "the command counted")
        assert node.step() is None
        assert node.outputs.published == 0 and commands.messages == []


def test_servo_with_both_robots_from_their_descriptions_solves_the_relative_twist():
    urdfs = {"tool": model_to_urdf(load_robot("3tr").model),
             "part": model_to_urdf(load_robot("2r").model)}
    v = np.array([0.01, -0.005, 0.008, 0.02, -0.03, 0.05])
    periods = 40
    with RosHarness(executor="events") as ros:
        publishers = {role: ros.publisher(f"/{role}/robot_description", String, LATCHED)
                      for role in urdfs}
        for role, urdf in urdfs.items():
            publishers[role].publish(String(data=urdf))
        cell = ServoCell(ros, {"part_base_pose": PART_BASE, **LIMITS, "tool_robot": "",
                               "part_robot": ""}, OFFSETS)
        ros.wait_until(lambda: cell.servo.servo is not None, 30.0, "the servo built")
        for _ in range(periods):
            cell.period(command=twist_msg(cell.now_ns, "part", v))
    coop = Cooperation(core_robot(urdfs["tool"]), core_robot(urdfs["part"]), np.eye(4),
                       part_base())
    steps = [record.step for record in cell.records]
    tracking = [s for s in steps if s.state is ServoState.TRACKING]
    assert len(tracking) >= periods - 10  # after the acceleration ramp from rest
    for step in tracking:
        jac = coop.evaluate(step.q[:4], None, None, step.q[4:], None, None).jacobian
        np.testing.assert_allclose(jac @ step.qd, v, rtol=0, atol=1e-9 * np.linalg.norm(v))


def test_servo_rebuilt_by_a_new_tool_description_keeps_its_velocities_within_the_limits():
    """A new tool description with the same joints (the tool 10 cm further out) rebuilds the
    servo between two periods: the command in use goes on, the joint velocities continue from
    those commanded (no step beyond the acceleration limits), and the new model's relative
    Jacobian maps them onto the command."""
    first = model_to_urdf(load_robot("3tr").model)
    longer = longer_3tr(first)
    v = np.array([0.05, -0.025, 0.04, 0.1, -0.15, 0.25])
    acceleration = np.array(LIMITS["tool_acceleration_limits"] + 2 * LIMITS[
        "part_acceleration_limits"])
    with RosHarness(executor="events") as ros:
        description = ros.publisher("/tool/robot_description", String, LATCHED)
        description.publish(String(data=first))
        cell = ServoCell(ros, {"part_base_pose": PART_BASE, **LIMITS, "tool_robot": ""},
                         OFFSETS)
        ros.wait_until(lambda: cell.servo.servo is not None, 30.0, "the servo built")
        for _ in range(30):
            cell.period(command=twist_msg(cell.now_ns, "part", v))
        description.publish(String(data=longer))
        ros.wait_until(lambda: cell.servo.descriptions["tool"].models_built == 2, 30.0,
                       "the servo rebuilt")
        for _ in range(30):
            cell.period(command=twist_msg(cell.now_ns, "part", v))
    steps = [record.step for record in cell.records]
    assert steps[29].state is ServoState.TRACKING
    for before, after in itertools.pairwise(steps):
        assert np.all(np.abs(after.qd - before.qd) <= acceleration * 0.01 * (1 + 1e-9))
    coop = Cooperation(core_robot(longer), load_robot("2r"), np.eye(4), part_base())
    tracking = [s for s in steps[30:] if s.state is ServoState.TRACKING]
    assert len(tracking) >= 20
    for step in tracking:
        jac = coop.evaluate(step.q[:4], None, None, step.q[4:], None, None).jacobian
        np.testing.assert_allclose(jac @ step.qd, v, rtol=0, atol=1e-9 * np.linalg.norm(v))
