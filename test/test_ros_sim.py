"""joint_state_sim: the trajectory, its messages through DDS, and driving robot_kinematics."""

import itertools

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from sensor_msgs.msg import JointState

from coop_kinematics import load_robot
from coop_kinematics.ros.message_conversions import pose_to_matrix, stamp_to_ns, twist_to_array
from coop_kinematics.ros.params import ConfigurationError
from coop_kinematics.ros.robot_node import RobotKinematicsNode
from coop_kinematics.ros.sim_node import JointStateSimNode
from coop_kinematics.simulation import SineTrajectory
from coop_kinematics.testing import RosHarness


def test_trajectory_formula_and_exact_derivatives():
    traj = SineTrajectory([0.4, 0.1], [0.2, 0.7], [0.5, 0.0, -0.5], 3)
    t = 1.37
    q, qd, qdd = traj.evaluate(t)
    # the documented formula, joint 1 (i = 1), K = 2: phases 2 pi (2 + k) / 6
    phases = [2 * np.pi * 2 / 6, 2 * np.pi * 3 / 6]
    w = [2 * np.pi * 0.2, 2 * np.pi * 0.7]
    expected = 0.0 + 0.4 * np.sin(w[0] * t + phases[0]) + 0.1 * np.sin(w[1] * t + phases[1])
    assert q[1] == pytest.approx(expected, abs=1e-15)
    h = 1e-5
    (qp, qdp, _), (qm, qdm, _) = traj.evaluate(t + h), traj.evaluate(t - h)
    np.testing.assert_allclose(qd, (qp - qm) / (2 * h), atol=1e-9)
    np.testing.assert_allclose(qdd, (qdp - qdm) / (2 * h), atol=1e-9)


def test_trajectory_refuses_mismatched_lengths():
    with pytest.raises(ValueError, match="same length"):
        SineTrajectory([0.1, 0.2], [1.0], [0.0], 2)
    with pytest.raises(ValueError, match="offsets must have 1 or 2 values"):
        SineTrajectory([0.1], [1.0], [0.0, 0.0, 0.0], 2)


@pytest.mark.parametrize("publish_velocity", [True, False])
def test_published_joint_states_are_the_trajectory_at_their_stamps(publish_velocity):
    with RosHarness() as ros:
        sim = ros.start_node(
            JointStateSimNode,
            namespace="/sim",
            parameters={"robot": "3tr", "rate_hz": 200.0, "publish_velocity": publish_velocity},
        )
        states = ros.collect("/sim/joint_states", JointState)
        ros.wait_for_matching(states)
        messages = states.wait_for(20)
    for msg in messages:
        assert list(msg.name) == ["q1", "q2", "q3", "q4"]
        q, qd, _ = sim.trajectory.evaluate((stamp_to_ns(msg.header.stamp) - sim.origin_ns) * 1e-9)
        np.testing.assert_allclose(msg.position, q, rtol=0, atol=1e-12)
        if publish_velocity:
            np.testing.assert_allclose(msg.velocity, qd, rtol=0, atol=1e-12)
        else:
            assert len(msg.velocity) == 0
    stamps = [stamp_to_ns(m.header.stamp) for m in messages]
    assert all(b > a for a, b in itertools.pairwise(stamps))


def test_sim_drives_robot_kinematics_with_exact_pose_and_twist():
    robot = load_robot("2r")
    with RosHarness() as ros:
        sim = ros.start_node(JointStateSimNode, namespace="/cell", parameters={"robot": "2r"})
        kin = ros.start_node(RobotKinematicsNode, namespace="/cell", parameters={"robot": "2r"})
        poses = ros.collect("/cell/pose", PoseStamped)
        twists = ros.collect("/cell/twist", TwistStamped)
        ros.wait_for_matching(poses, twists)
        ros.wait_until(lambda: kin.stream.counter.accepted >= 10, 10.0, "10 accepted joint states")

        # the two collectors' writers match at their own moments (under load, several
        # samples apart): pair the messages by stamp, and wait for three pairs
        def pairs() -> list:
            twist_by_stamp = {stamp_to_ns(m.header.stamp): m for m in list(twists.messages)}
            return [(p, twist_by_stamp[stamp_to_ns(p.header.stamp)])
                    for p in list(poses.messages) if stamp_to_ns(p.header.stamp) in twist_by_stamp]

        ros.wait_until(lambda: len(pairs()) >= 3, 60.0, "a pose and a twist of 3 same stamps")
        matched = pairs()
    assert kin.stream.counter.rejected == 0
    assert len(matched) >= 3
    for pose_msg, twist_msg in matched:
        t = (stamp_to_ns(pose_msg.header.stamp) - sim.origin_ns) * 1e-9
        q, qd, _ = sim.trajectory.evaluate(t)
        st = robot.kinematics(q, qd, method="reference")
        np.testing.assert_allclose(pose_to_matrix(pose_msg), st.pose, rtol=0, atol=1e-9)
        np.testing.assert_allclose(twist_to_array(twist_msg), st.twist, rtol=0, atol=1e-9)


def test_bad_sim_parameters_raise_configuration_errors():
    with RosHarness() as ros:
        with pytest.raises(ConfigurationError, match=r"^parameter 'robot': "):
            ros.start_node(JointStateSimNode, parameters={"robot": "nope"})
        with pytest.raises(ConfigurationError, match="frequencies must be finite and >= 0"):
            ros.start_node(JointStateSimNode, parameters={"frequencies_hz": [-1.0, 1.0]})


def test_velocity_command_mode_integrates_the_held_command_exactly():
    """command_topic set: positions start at offsets and integrate the last valid command."""
    from functools import partial

    from std_msgs.msg import Float64MultiArray

    with RosHarness() as ros:
        sim = ros.start_node(
            partial(JointStateSimNode, start_timer=False),
            namespace="/cell",
            parameters={"robot": "3tr", "command_topic": "commands",
                        "offsets": [0.1, -0.2, 0.05, 0.3]},
        )
        states = ros.collect("/cell/joint_states", JointState)
        commands = ros.publisher("/cell/commands", Float64MultiArray)
        ros.wait_for_matching(states, commands)
        t0 = 7 * 1_000_000_000
        sim.tick(t0)  # before any command: at rest at the offsets
        commands.publish(Float64MultiArray(data=[0.1, -0.2, 0.3, 0.05]))
        ros.wait_until(lambda: sim.commands_received == 1, 10.0, "the first command")
        sim.tick(t0 + 500_000_000)  # the command is taken at this tick, held from here
        sim.tick(t0 + 750_000_000)
        for bad in ([0.1, 0.2], [0.0, float("nan"), 0.0, 0.0]):
            commands.publish(Float64MultiArray(data=bad))
        ros.wait_until(lambda: sim.commands_refused == 2, 10.0, "two refused commands")
        sim.tick(t0 + 1_000_000_000)
        messages = states.wait_for(4)
    assert [stamp_to_ns(m.header.stamp) - t0 for m in messages] == [
        0, 500_000_000, 750_000_000, 1_000_000_000]
    offsets = np.array([0.1, -0.2, 0.05, 0.3])
    command = np.array([0.1, -0.2, 0.3, 0.05])
    np.testing.assert_array_equal(messages[0].position, offsets)
    np.testing.assert_array_equal(messages[0].velocity, np.zeros(4))
    np.testing.assert_array_equal(messages[1].position, offsets)  # held zero until this tick
    np.testing.assert_array_equal(messages[1].velocity, command)
    np.testing.assert_allclose(messages[2].position, offsets + 0.25 * command, rtol=0,
                               atol=1e-16)
    np.testing.assert_allclose(messages[3].position, offsets + 0.5 * command, rtol=0, atol=1e-16)
    np.testing.assert_array_equal(messages[3].velocity, command)  # refused commands: no change
    assert sim.commands_received == 1


class _Clock:
    """A node clock the test moves (``now().nanoseconds``)."""

    def __init__(self, ns: int) -> None:
        self.ns = ns

    def now(self):
        return self

    @property
    def nanoseconds(self) -> int:
        return self.ns


def test_a_late_tick_publishes_the_samples_it_missed_on_the_grid():
    """A fixed-rate source: one sample per period of the node clock, stamped k / rate_hz; a
    tick that comes 3.5 periods late publishes the 3 missed samples (each with its own stamp
    and values), one that comes after more than MAX_CATCH_UP periods only the newest."""
    import os

    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from rclpy.serialization import deserialize_message, serialize_message

    from coop_kinematics.ros.sim_node import MAX_CATCH_UP

    context = Context()
    context.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    try:
        sim = JointStateSimNode(context=context, parameter_overrides=[
            Parameter("robot", value="2r"), Parameter("rate_hz", value=100.0)])
        period = 10_000_000
        clock = _Clock((sim.origin_ns // period + 1) * period)  # on the grid: ticks below
        # then fall 3.5 and 33.5 periods after it, whatever the origin's phase
        sim.get_clock = lambda: clock  # the test's clock, not spun: _on_timer is called below
        sent = []
        sim.publisher.publish = lambda msg: sent.append(  # a copy of what would go out
            deserialize_message(serialize_message(msg), JointState))
        sim._on_timer()
        first = stamp_to_ns(sent[0].header.stamp)
        assert first == clock.ns // period * period and len(sent) == 1
        clock.ns += 3 * period + period // 2  # 3.5 periods late
        sim._on_timer()
        clock.ns += (MAX_CATCH_UP + 5) * period  # a long stall
        sim._on_timer()
        stamps = [stamp_to_ns(m.header.stamp) for m in sent]
        assert stamps[:4] == [first + k * period for k in range(4)]
        assert stamps[4:] == [clock.ns // period * period]
        for msg, stamp in zip(sent, stamps, strict=True):
            q, qd, _ = sim.trajectory.evaluate((stamp - sim.origin_ns) * 1e-9)
            np.testing.assert_allclose(msg.position, q, rtol=0, atol=1e-15)
            np.testing.assert_allclose(msg.velocity, qd, rtol=0, atol=1e-15)
        assert sim.published == 5
        sim.destroy_node()
    finally:
        context.try_shutdown()


def test_command_timeout_holds_a_command_that_long_then_zero_even_across_a_stall():
    """command_timeout 0.05 s: a command taken at a tick moves the robot for 0.05 s at most,
    however late the next ticks come (one tick after a stall longer than MAX_CATCH_UP
    periods included); a new command restarts it. Without it (0) the held command moves the
    robot for the whole stall."""
    import os

    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64MultiArray

    context = Context()
    context.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    try:
        sims = {timeout: JointStateSimNode(
            f"sim_{k}", start_timer=False, context=context, parameter_overrides=[
                Parameter("robot", value="2r"), Parameter("command_topic", value="commands"),
                Parameter("offsets", value=[0.1, -0.2]),
                Parameter("command_timeout", value=timeout)])
            for k, timeout in enumerate((0.05, 0.0))}
        sent = []  # the watched sim's published velocities
        sims[0.05].publisher.publish = lambda msg: sent.append(np.array(msg.velocity))
        command = np.array([0.4, -1.0])
        t0 = 3_000_000_000
        for sim in sims.values():
            sim.tick(t0)
            sim.command_subscription.callback(Float64MultiArray(data=command.tolist()))
            sim.tick(t0 + 10_000_000)  # taken here
            sim.tick(t0 + 40_000_000)  # 30 ms held
            sim.tick(t0 + 2_040_000_000)  # one tick after a 2 s stall
        offsets = np.array([0.1, -0.2])
        watched, held = sims[0.05], sims[0.0]
        np.testing.assert_allclose(watched.position, offsets + 0.05 * command, rtol=0,
                                   atol=1e-15)
        np.testing.assert_array_equal(watched.held_velocity, np.zeros(2))
        np.testing.assert_array_equal(sent[3], np.zeros(2))  # published: zero after the stall
        np.testing.assert_array_equal(sent[2], command)  # and the command within it
        np.testing.assert_allclose(held.position, offsets + 2.03 * command, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(held.held_velocity, command)
        watched.command_subscription.callback(  # renewed: moves again
            Float64MultiArray(data=command.tolist()))
        watched.tick(t0 + 2_050_000_000)
        watched.tick(t0 + 2_070_000_000)
        np.testing.assert_allclose(watched.position, offsets + 0.07 * command, rtol=0,
                                   atol=1e-15)
        for sim in sims.values():
            sim.destroy_node()
    finally:
        context.try_shutdown()
