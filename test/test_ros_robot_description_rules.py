"""The rules of ``coop_kinematics.ros.robot_description``, applied in-process to one
never-spun node (no DDS, no timing): what each description does to the model, the counters,
the status texts and the log."""

from __future__ import annotations

import os

import pytest
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
from test_ros_robot_description import arm_urdf

from coop_kinematics import load_robot
from coop_kinematics.description_rules import DescriptionState
from coop_kinematics.model.urdf import model_to_urdf
from coop_kinematics.ros.params import ConfigurationError
from coop_kinematics.ros.robot_description import RobotDescriptionSource, robot_or_description
from coop_kinematics.ros.sim_node import JointStateSimNode
from coop_kinematics.streams.input_report import ERROR, OK, WARN

FIRST = model_to_urdf(load_robot("3r").model)
SAME_JOINTS = arm_urdf("arm_long", ("q1", "q2", "q3"), (0.4, 0.3, 0.2))
TWO_JOINTS = arm_urdf("arm_two", ("q1", "q2"), (0.4, 0.3))
OTHER_JOINTS = arm_urdf("arm_other", ("a1", "a2"), (0.4, 0.3))


class LogRecorder:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, text: str, **_) -> None:
        self.lines.append(("info", text))

    def error(self, text: str, **_) -> None:
        self.lines.append(("error", text))


@pytest.fixture
def node():
    context = Context()
    context.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))  # reserved by the conftest
    node = Node("rules", namespace="/cell", context=context)
    log = LogRecorder()
    node.get_logger = lambda: log
    node.log = log
    try:
        yield node
    finally:
        node.destroy_node()
        context.try_shutdown()


class Receiver:
    """What the node would do: keep the robots it is given; refuse on demand."""

    def __init__(self) -> None:
        self.robots = []
        self.names = None
        self.raise_next: Exception | None = None

    def on_robot(self, robot) -> None:
        if self.raise_next is not None:
            error, self.raise_next = self.raise_next, None
            raise error
        self.robots.append(robot)


def make_source(node, receiver: Receiver, base_link: str = "", tip_link: str = ""):
    return RobotDescriptionSource(node, "robot_description", base_link, tip_link,
                                  receiver.on_robot, lambda: receiver.names)


def test_subscription_is_reliable_transient_local_depth_1_on_the_relative_name(node):
    source = make_source(node, Receiver())
    profile = source.subscription.qos_profile
    assert (profile.reliability, profile.durability, profile.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 1)
    assert source.topic == "/cell/robot_description"
    assert source.status() == (WARN, "waiting for robot_description on "
                                     "/cell/robot_description (0 publishers)")


def test_first_unchanged_rebuild_subset_and_remembered_names(node):
    receiver = Receiver()
    source = make_source(node, receiver)
    assert source.take(FIRST) is DescriptionState.OK
    assert [r.name for r in receiver.robots] == ["3r"] and source.robot is receiver.robots[0]
    assert source.take(FIRST) is DescriptionState.OK  # the same text: nothing rebuilt
    assert (len(receiver.robots), source.unchanged, source.models_built) == (1, 1, 1)
    receiver.names = ["q1", "q2", "q3", "gripper"]
    assert source.take(SAME_JOINTS) is DescriptionState.OK
    assert source.take(TWO_JOINTS) is DescriptionState.OK  # its joints are all in flight
    assert [r.name for r in receiver.robots] == ["3r", "arm_long", "arm_two"]
    # a node's new validator has matched nothing yet: the names seen last still count
    receiver.names = None
    assert source.take(OTHER_JOINTS) is DescriptionState.JOINT_MISMATCH
    assert source.robot.name == "arm_two"
    assert source.status() == (ERROR, (
        "robot_description on /cell/robot_description refused (joint_mismatch): joint(s) "
        "'a1', 'a2' of robot 'arm_other' are not in the joint_states in flight (joints q1, "
        "q2, q3, gripper); keeping robot 'arm_two' (joints q1, q2)"))
    assert source.take(TWO_JOINTS) is DescriptionState.OK  # the one in use again: OK
    assert source.status() == (OK, None)
    values = dict(source.key_values())
    assert values["robot_description.models_built"] == 3
    assert values["robot_description.joint_mismatch"] == 1
    assert values["robot_description.unchanged"] == 2
    assert values["robot_description.source"] == "topic /cell/robot_description"


def test_malformed_is_counted_every_time_and_logged_once_while_it_repeats(node):
    receiver = Receiver()
    source = make_source(node, receiver)
    prefix = "/cell/robot_description: description refused (malformed): /cell/robot_description: "
    for _ in range(3):
        assert source.take("<robot") is DescriptionState.MALFORMED
    assert source.take("") is DescriptionState.MALFORMED
    errors = [line for kind, line in node.log.lines if kind == "error"]
    assert source.counts["malformed"] == 4
    assert errors == [
        prefix + "xml: line 1: the tag <robot> never ends; still waiting for a usable one",
        prefix + "empty description; still waiting for a usable one",
    ]
    assert source.robot is None and receiver.robots == []
    assert source.status() == (ERROR, (
        "robot_description on /cell/robot_description refused (malformed): "
        "/cell/robot_description: empty description; still waiting for a usable one"))
    assert source.take(FIRST) is DescriptionState.OK
    assert source.status() == (OK, None)


def test_a_description_the_node_cannot_use_is_refused_and_the_model_kept(node):
    receiver = Receiver()
    source = make_source(node, receiver)
    source.take(FIRST)
    receiver.raise_next = ConfigurationError("parameter 'offsets': 2 values for 3 joints")
    assert source.take(SAME_JOINTS) is DescriptionState.UNUSABLE
    assert source.last_problem == ("parameter 'offsets': 2 values for 3 joints; keeping robot "
                                   "'3r'")
    receiver.raise_next = RuntimeError("boom")
    assert source.take(TWO_JOINTS) is DescriptionState.INTERNAL_ERROR
    assert source.robot.name == "3r" and len(receiver.robots) == 1
    assert (source.counts["unusable"], source.counts["internal_error"]) == (1, 1)


def test_base_link_and_tip_link_choose_the_chain(node):
    receiver = Receiver()
    source = make_source(node, receiver, "q1_link", "q3_link")
    source.take(SAME_JOINTS)
    assert receiver.robots[0].joint_names == ("q2", "q3")
    refused = make_source(node, Receiver(), "", "no_such_link")
    assert refused.take(SAME_JOINTS) is DescriptionState.MALFORMED


def test_parameters_naming_a_robot_take_precedence_and_bad_ones_stop_at_start(node):
    values = {"robot": "2r", "robot_description": "", "base_link": "", "tip_link": ""}
    receiver = Receiver()
    assert robot_or_description(node, values, "", "robot_description", receiver.on_robot,
                                lambda: None) is None
    assert receiver.robots[0].name == "2r"
    with pytest.raises(ConfigurationError, match=r"^parameter 'robot': "):
        robot_or_description(node, {**values, "robot": "nope"}, "", "robot_description",
                             receiver.on_robot, lambda: None)
    source = robot_or_description(node, {**values, "robot": ""}, "", "robot_description",
                                  receiver.on_robot, lambda: None)
    assert isinstance(source, RobotDescriptionSource)


def test_sim_rebuild_keeps_positions_and_held_velocities_by_joint_name(node):
    """joint_state_sim in velocity-command mode, stepped by hand: after a new description
    with the same joints the integration goes on from where it was; a description its
    offsets do not fit is refused (unusable) and the old model kept."""
    sim = JointStateSimNode(start_timer=False, context=node.context, parameter_overrides=[
        Parameter("command_topic", value="commands"),
        Parameter("offsets", value=[0.1, 0.2, 0.3])])
    try:
        sim.tick(0)
        assert sim.published == 0  # no model: nothing published
        assert sim.robot_description.take(FIRST) is DescriptionState.OK
        sim._on_command(Float64MultiArray(data=[1.0, -1.0, 0.5]))
        for k in range(3):
            sim.tick(k * 100_000_000)  # 0.1 s steps; the command is held from the first
        assert sim.published == 3
        expected = [0.1 + 0.2, 0.2 - 0.2, 0.3 + 0.1]
        assert list(sim._msg.position) == pytest.approx(expected, abs=1e-15)
        assert sim.robot_description.take(SAME_JOINTS) is DescriptionState.OK
        assert sim.robot.name == "arm_long"
        sim.tick(300_000_000)
        expected = [expected[0] + 0.1, expected[1] - 0.1, expected[2] + 0.05]
        assert list(sim._msg.position) == pytest.approx(expected, abs=1e-15)
        assert list(sim._msg.velocity) == [1.0, -1.0, 0.5]
        assert sim.robot_description.take(TWO_JOINTS) is DescriptionState.UNUSABLE
        assert sim.robot_description.last_problem == (
            "parameters 'amplitudes'/'frequencies_hz'/'offsets': offsets must have 1 or 2 "
            "values, got 3; keeping robot 'arm_long'")
        assert sim.robot.name == "arm_long"
    finally:
        sim.destroy_node()
