"""robot_kinematics through real DDS (in-process, coop_kinematics.testing harness)."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

from coop_kinematics import load_robot
from coop_kinematics.ros.message_conversions import (
    accel_to_array,
    matrix_from_multiarray,
    pose_to_matrix,
    twist_to_array,
)
from coop_kinematics.ros.params import ConfigurationError
from coop_kinematics.ros.robot_node import OUTPUTS, RobotKinematicsNode
from coop_kinematics.streams import DerivativeEstimator, EstimatorConfig
from coop_kinematics.streams.input_report import (
    ERROR,
    LOSS_COUNTING_STAMPS,
    WARN,
    acceleration_source_text,
    velocity_source_text,
)
from coop_kinematics.testing import RosHarness, joint_state

S = 1_000_000_000
TYPES = {
    "pose": PoseStamped,
    "twist": TwistStamped,
    "twist_local": TwistStamped,
    "accel": AccelStamped,
    "accel_local": AccelStamped,
    "jacobian": Float64MultiArray,
}


@pytest.fixture(scope="module")
def ros():
    with RosHarness() as harness:
        yield harness


class Rig:
    """A robot node in its own namespace, its input publisher and output collectors."""

    def __init__(self, ros, namespace, parameters=None, outputs=OUTPUTS, **kwargs):
        self.ros = ros
        self.node = ros.start_node(
            RobotKinematicsNode, namespace=namespace, parameters=parameters, **kwargs
        )
        self.ns = namespace
        self.out = {name: ros.collect(f"{namespace}/{name}", TYPES[name]) for name in outputs}
        self.pub = ros.publisher(f"{namespace}/joint_states")
        ros.wait_for_matching(self.pub, *self.out.values())

    def send(self, msg, expect_output=True):
        """Publish one JointState and wait until the node has taken it."""
        counter = self.node.stream.counter
        before = counter.accepted + counter.rejected
        counts = {k: len(c.messages) for k, c in self.out.items()}
        self.pub.publish(msg)
        self.ros.wait_until(
            lambda: counter.accepted + counter.rejected > before, what="node took the message"
        )
        if expect_output:
            for name, collector in self.out.items():
                collector.wait_for(counts[name] + 1)

    def last(self, name):
        return self.out[name].messages[-1]

    def close(self):
        self.ros.stop_node(self.node)


def assert_outputs_match(rig, robot, q, qd, qdd, stamp_ns, tol=1e-9):
    st = robot.kinematics(q, qd, qdd, method="reference")
    sec, nanosec = divmod(stamp_ns, S)
    for name in ("pose", "twist", "twist_local", "accel", "accel_local"):
        header = rig.last(name).header
        assert (header.stamp.sec, header.stamp.nanosec) == (sec, nanosec), name
        expected_frame = robot.tip_frame if name.endswith("_local") else robot.base_frame
        assert header.frame_id == expected_frame, name
    np.testing.assert_allclose(pose_to_matrix(rig.last("pose")), st.pose, rtol=0, atol=tol)
    np.testing.assert_allclose(twist_to_array(rig.last("twist")), st.twist, rtol=0, atol=tol)
    np.testing.assert_allclose(
        twist_to_array(rig.last("twist_local")), st.twist_local, rtol=0, atol=tol
    )
    np.testing.assert_allclose(accel_to_array(rig.last("accel")), st.accel, rtol=0, atol=tol)
    np.testing.assert_allclose(
        accel_to_array(rig.last("accel_local")), st.accel_local, rtol=0, atol=tol
    )
    jac_msg = rig.last("jacobian")
    assert [(d.label, d.size, d.stride) for d in jac_msg.layout.dim] == [
        ("rows", 6, 6 * robot.n_joints),
        ("cols", robot.n_joints, robot.n_joints),
    ]
    np.testing.assert_allclose(matrix_from_multiarray(jac_msg), st.jacobian, rtol=0, atol=tol)


@pytest.mark.parametrize("robot_name", ["3r", "3tr", "2r"])
def test_outputs_equal_the_core_for_each_builtin_robot(ros, robot_name):
    robot = load_robot(robot_name)
    rig = Rig(ros, f"/core_{robot_name}", {"robot": robot_name, "acceleration_cutoff_hz": 15.0})
    reference = DerivativeEstimator(robot.n_joints, EstimatorConfig(cutoff_hz=15.0))
    rng = np.random.default_rng(4)
    names = list(reversed(robot.joint_names)) + ["not_a_model_joint"]  # any order, extras
    stamp = 1234 * S + 5
    try:
        for _ in range(5):
            q = rng.uniform(-1.5, 1.5, robot.n_joints)
            qd = rng.uniform(-1.0, 1.0, robot.n_joints)
            msg = joint_state(names, [*q[::-1], 7.0], [*qd[::-1], 7.0], stamp_ns=stamp)
            rig.send(msg)
            reference.update(stamp, q, qd)
            assert np.any(reference.qdd != 0) or reference.samples_since_reset == 1
            assert_outputs_match(rig, robot, q, qd, reference.qdd, stamp)
            stamp += 10_000_000 + int(rng.integers(0, 3_000_000))
    finally:
        rig.close()


@pytest.mark.parametrize("with_velocity", [True, False], ids=["velocity", "positions_only"])
def test_constant_joint_accelerations_give_exact_accelerations(ros, with_velocity):
    robot = load_robot("3r")
    rig = Rig(ros, f"/const_acc_{int(with_velocity)}", {"robot": "3r"})
    q0, v0, a = np.array([0.2, -0.4, 0.1]), np.array([0.3, 0.2, -0.5]), np.array([1.5, -2.0, 0.7])
    stamp0 = 500 * S
    try:
        for k in range(40):
            t = k * 0.01
            q, qd = q0 + v0 * t + 0.5 * a * t * t, v0 + a * t
            velocity = qd if with_velocity else []
            rig.send(joint_state(robot.joint_names, q, velocity, stamp_ns=stamp0 + k * 10_000_000))
        assert_outputs_match(rig, robot, q, qd, a, stamp0 + 39 * 10_000_000)
        expected = "from JointState.velocity" if with_velocity else "estimated from positions"
        assert velocity_source_text(rig.node.stream).startswith(expected)
    finally:
        rig.close()


BAD_INPUTS = [
    ("missing_joint", joint_state(["q1", "q2"], [0.0, 0.0], [0.0, 0.0])),
    ("length_mismatch", joint_state(["q1", "q2", "q3"], [0.0, 0.0], [])),
    ("length_mismatch", joint_state(["q1", "q2", "q3"], [0.0, 0.0, 0.0], [0.0, 0.0])),
    ("non_finite", joint_state(["q1", "q2", "q3"], [0.0, math.nan, 0.0], [0.0, 0.0, 0.0])),
    ("non_finite", joint_state(["q1", "q2", "q3"], [0.0, 0.0, 0.0], [math.inf, 0.0, 0.0])),
    ("duplicate_name", joint_state(["q1", "q2", "q3", "q1"], [0.0] * 4, [0.0] * 4)),
    ("out_of_range", joint_state(["q1", "q2", "q3"], [0.0, 0.0, 0.0], [0.0, 2e6, 0.0])),
]


def test_bad_inputs_are_rejected_counted_and_valid_ones_around_them_come_out_right(ros):
    robot = load_robot("3r")
    diagnostics = ros.collect("/diagnostics", DiagnosticArray)
    rig = Rig(ros, "/bad", {"robot": "3r", "diagnostics_period": 0.2})
    fqn = rig.node.get_fully_qualified_name()
    rng = np.random.default_rng(7)
    stamp = 42 * S
    reference = DerivativeEstimator(3, EstimatorConfig())
    try:
        for reason, bad in BAD_INPUTS:
            q, qd = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
            rig.send(joint_state(robot.joint_names, q, qd, stamp_ns=stamp))
            reference.update(stamp, q, qd)
            assert_outputs_match(rig, robot, q, qd, reference.qdd, stamp)
            outputs_before = {k: len(c.messages) for k, c in rig.out.items()}
            before = rig.node.stream.counter.rejected_by_reason.get(reason, 0)
            bad.header.stamp.sec = stamp // S + 1
            rig.send(bad, expect_output=False)
            assert rig.node.stream.counter.rejected_by_reason[reason] == before + 1
            assert rig.node.stream.counter.last_reason == reason
            stamp += 10_000_000
            q, qd = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
            rig.send(joint_state(robot.joint_names, q, qd, stamp_ns=stamp))
            reference.update(stamp, q, qd)
            # exactly one new output per topic: nothing came from the bad message
            assert {k: len(c.messages) for k, c in rig.out.items()} == {
                k: n + 1 for k, n in outputs_before.items()
            }
            assert_outputs_match(rig, robot, q, qd, reference.qdd, stamp)
            stamp += 10_000_000
        assert rig.node.stream.counter.accepted == 2 * len(BAD_INPUTS)
        assert rig.node.stream.counter.rejected_by_reason == {
            "missing_joint": 1,
            "length_mismatch": 2,
            "non_finite": 2,
            "duplicate_name": 1,
            "out_of_range": 1,
        }

        # /diagnostics says the same, by reason; all-rejected periods are ERROR
        def ours():
            return [
                s for m in diagnostics.messages for s in m.status if s.name == f"{fqn}: kinematics"
            ]

        def final(status):
            accepted = {kv.key: kv.value for kv in status.values}.get("accepted")
            return accepted == str(2 * len(BAD_INPUTS))

        ros.wait_until(lambda: any(final(s) for s in ours()), 5.0, "diagnostics, final counts")
        status = [s for s in ours() if final(s)][-1]
        values = {kv.key: kv.value for kv in status.values}
        assert status.hardware_id == "3r"
        assert values["accepted"] == str(2 * len(BAD_INPUTS))
        assert values["rejected"] == str(len(BAD_INPUTS))
        assert values["rejected.missing_joint"] == "1"
        assert values["rejected.non_finite"] == "2"
        assert values["rejected.duplicate_name"] == "1"
        assert values["rejected.out_of_range"] == "1"
        assert values["velocity_source"] == "from JointState.velocity"
        assert isinstance(status.level, bytes)

        n_seen = len(ours())
        for _ in range(3):
            rig.send(BAD_INPUTS[0][1], expect_output=False)
        ros.wait_until(
            lambda: any(s.level == ERROR for s in ours()[n_seen:]), 5.0, "an ERROR status"
        )
        error = next(s for s in ours()[n_seen:] if s.level == ERROR)
        assert "rejected" in error.message and "missing_joint" in error.message
    finally:
        rig.close()


@pytest.mark.parametrize("method", ["fast", "reference"])
def test_huge_but_finite_input_whose_kinematics_overflows_publishes_nothing(ros, method):
    robot = load_robot("3r")
    parameters = {"robot": "3r", "kinematics_method": method, "max_abs_joint_value": 1e308}
    rig = Rig(ros, f"/huge_{method}", parameters)
    try:
        # Jdot qd grows like qd^2: 1e200 rad/s overflows the accelerations to inf
        rig.send(
            joint_state(robot.joint_names, [0.1, 0.2, 0.3], [1e200, 0, 0], stamp_ns=S),
            expect_output=False,
        )
        assert rig.node.stream.counter.rejected_by_reason == {"non_finite_result": 1}
        # 10 ms later: the estimator was reset, so qdd = 0, not (1 - 1e200) / 0.01
        later = S + 10_000_000
        rig.send(joint_state(robot.joint_names, [0.1, 0.2, 0.3], [1.0, 0, 0], stamp_ns=later))
        assert all(len(c.messages) == 1 for c in rig.out.values())
        assert_outputs_match(rig, robot, [0.1, 0.2, 0.3], [1.0, 0, 0], [0, 0, 0], later)
        assert rig.node.stream.estimator.last_reset_cause == "non-finite result"
    finally:
        rig.close()


@pytest.mark.parametrize("method", ["fast", "reference"])
def test_finite_kinematics_whose_sum_overflows_is_published(ros, method):
    robot = load_robot("3r")
    parameters = {"robot": "3r", "kinematics_method": method, "max_abs_joint_value": 1e308}
    rig = Rig(ros, f"/finite_sum_overflow_{method}", parameters)
    try:
        q, qd = [0.1, 0.2, 0.3], [5.36e153] * 3  # accelerations ~ qd^2: finite, their sum not
        st = robot.kinematics(q, qd, None, method="reference")
        fields = (st.pose, st.twist, st.twist_local, st.accel, st.accel_local, st.jacobian)
        assert all(np.isfinite(a).all() for a in fields)
        with np.errstate(over="ignore"):
            assert not np.isfinite(sum(a.sum() for a in fields))
        rig.send(joint_state(robot.joint_names, q, qd, stamp_ns=S))
        assert rig.node.stream.counter.rejected == 0 and rig.node.stream.counter.accepted == 1
        accel = accel_to_array(rig.last("accel"))
        assert np.isfinite(accel).all()
        np.testing.assert_allclose(accel, st.accel, rtol=1e-9, atol=0)
        np.testing.assert_allclose(pose_to_matrix(rig.last("pose")), st.pose, rtol=0, atol=1e-12)
    finally:
        rig.close()


def test_max_abs_joint_value_is_a_runtime_parameter(ros):
    rig = Rig(ros, "/max_abs", {"robot": "3r", "max_abs_joint_value": 10.0}, outputs=("pose",))
    try:
        names = ["q1", "q2", "q3"]
        rig.send(joint_state(names, [0.0, 11.0, 0.0], stamp_ns=S), expect_output=False)
        assert rig.node.stream.counter.rejected_by_reason == {"out_of_range": 1}
        results = rig.node.set_parameters([Parameter("max_abs_joint_value", value=20.0)])
        assert results[0].successful
        rig.send(joint_state(names, [0.0, 11.0, 0.0], stamp_ns=S + 1))
        results = rig.node.set_parameters([Parameter("max_abs_joint_value", value=-1.0)])
        assert not results[0].successful
        assert rig.node.stream.max_abs_value == 20.0
    finally:
        rig.close()


def _until_two_in_a_row_came_out(rig, names, first_stamp_ns, step_ns) -> int:
    """After a flood: send the stream's next messages until the last two sent have both come
    out on ``pose`` (best effort may lose one; then the next goes). Every input before them
    has then been taken or counted lost (a stamp-gap count is reported one message late).
    Returns how many were sent."""
    poses = rig.out["pose"].messages
    came_out = []
    for k in range(20):
        stamp = first_stamp_ns + k * step_ns
        rig.pub.publish(joint_state(names, [0.0, 0.1, 0.2], stamp_ns=stamp))
        try:
            rig.ros.wait_until(lambda s=stamp: poses and _stamp_ns(poses[-1]) == s, 10.0,
                               "the output of the message just sent")
            came_out.append(k)
        except TimeoutError:
            continue
        if len(came_out) >= 2 and came_out[-2] == k - 1:
            return k + 1
    raise AssertionError("no two messages in a row came out after the flood")


@pytest.mark.parametrize("must_fall_behind", [False, pytest.param(True, marks=pytest.mark.stress)],
                         ids=["counted", "falls_behind"])
def test_overload_drops_the_oldest_input_and_counts_it(ros, must_fall_behind):
    """A flood into a keep-last-1 queue: every input from the first one taken to the last is
    either taken or counted lost, and the newest comes out. That the node falls behind (drops
    something) depends on scheduling: asserted only in the stress variant; the counting
    itself is pinned without timing in test_ros_cooperation_determinism.py."""
    # a namespace of its own per variant: the other variant's publisher stays in the harness,
    # and with two publishers on a topic the node (rightly) counts no losses
    ns = f"/overload_{'behind' if must_fall_behind else 'counted'}"
    rig = Rig(ros, ns, {"robot": "3r", "joint_states_depth": 1}, outputs=("pose",))
    try:
        n = 2000
        names = ["q1", "q2", "q3"]
        for k in range(n):  # far faster than the node takes them: the queue keeps the newest
            rig.pub.publish(joint_state(names, [0.0, 0.1, 0.2], stamp_ns=S + k))
        # the probe publisher's sequence numbers run 1..sent
        sent = n + _until_two_in_a_row_came_out(rig, names, S + n, 1)
        gaps = rig.node.joint_input.sequence_gaps
        counter = rig.node.stream.counter
        assert gaps.last == sent
        taken = counter.accepted + counter.rejected
        assert counter.rejected == 0
        # every input from the first one taken to the last is either taken or counted lost
        assert taken + counter.dropped == sent - gaps.first + 1
        if must_fall_behind:
            assert counter.dropped > 0
    finally:
        rig.close()


@pytest.fixture(scope="module")
def ros_events():
    with RosHarness(executor="events") as harness:
        yield harness


def _stamp_ns(msg):
    return msg.header.stamp.sec * S + msg.header.stamp.nanosec


def _statuses(diagnostics, name, text):
    return [
        s for m in diagnostics.messages for s in m.status if s.name == name and text in s.message
    ]


@pytest.mark.parametrize("must_fall_behind", [False, pytest.param(True, marks=pytest.mark.stress)],
                         ids=["counted", "falls_behind"])
def test_under_the_events_executor_overload_losses_are_estimated_from_stamps(ros_events,
                                                                              must_fall_behind):
    """Exact stamp steps: every message is either taken or estimated lost. That the node falls
    behind (and reports it) depends on scheduling: the stress variant asserts it."""
    ros = ros_events
    diagnostics = ros.collect("/diagnostics", DiagnosticArray)
    rig = Rig(
        ros,
        f"/overload_events_{'behind' if must_fall_behind else 'counted'}",
        {"robot": "3r", "joint_states_depth": 1, "diagnostics_period": 0.2},
        outputs=("pose",),
    )
    try:
        assert rig.node.loss_counting == LOSS_COUNTING_STAMPS
        # stamps 0.1 ms apart: the whole flood spans less than estimator_max_gap (a longer
        # gap is a pause that restarts the estimate, not a loss)
        names, step = ["q1", "q2", "q3"], 100_000
        warm_up, n = 30, 2000
        for k in range(warm_up):  # a regular stream the node keeps up with
            rig.send(joint_state(names, [0.0, 0.1, 0.2], stamp_ns=S + k * step))
        for k in range(warm_up, warm_up + n):  # far faster than the node takes them
            rig.pub.publish(joint_state(names, [0.0, 0.1, 0.2], stamp_ns=S + k * step))
        sent = warm_up + n + _until_two_in_a_row_came_out(rig, names, S + (warm_up + n) * step,
                                                          step)
        counter = rig.node.stream.counter
        assert counter.rejected == 0
        # exact stamp steps: every message is either taken or estimated lost
        assert counter.accepted + counter.dropped == sent
        if not must_fall_behind:
            return
        assert counter.accepted < warm_up + n  # the oldest were dropped, not queued
        fqn = rig.node.get_fully_qualified_name()
        text = "joint_states lost (queue overflow or transport; estimated from stamp gaps)"
        ros.wait_until(
            lambda: _statuses(diagnostics, f"{fqn}: kinematics", text), 5.0, "a loss warning"
        )
        status = _statuses(diagnostics, f"{fqn}: kinematics", text)[0]
        assert status.level == WARN
        values = {kv.key: kv.value for kv in status.values}
        assert values["dropped_counting"] == "estimated from header-stamp gaps"
        assert int(values["dropped"]) > 0
    finally:
        rig.close()


def test_stamp_gaps_of_a_regular_stream_are_reported_as_lost_input(ros_events):
    ros = ros_events
    diagnostics = ros.collect("/diagnostics", DiagnosticArray)
    rig = Rig(ros, "/holes_events", {"robot": "3r", "diagnostics_period": 0.2}, outputs=("pose",))
    fqn = rig.node.get_fully_qualified_name()
    try:
        names, step = ["q1", "q2", "q3"], 10_000_000  # 100 Hz stamps
        stamps = [S + k * step for k in range(40) if k not in (20, 21, 22, 31)]
        for stamp in stamps:
            if stamp == S + 10 * step:  # a rejected message was received, not lost
                rig.send(joint_state(names[:2], [0.0, 0.1], stamp_ns=stamp), expect_output=False)
            else:
                rig.send(joint_state(names, [0.0, 0.1, 0.2], stamp_ns=stamp))
        assert rig.node.stream.counter.dropped == 4
        assert rig.node.stream.counter.rejected_by_reason == {"missing_joint": 1}
        # a zero stamp restarts the estimate: the node-clock stamp is no step of the stream
        rig.send(joint_state(names, [0.0, 0.1, 0.2], stamp_ns=0))
        for k in (41, 42, 44, 45):
            rig.send(joint_state(names, [0.0, 0.1, 0.2], stamp_ns=S + k * step))
        assert rig.node.stream.counter.dropped == 4  # 42 -> 44 is the restarted stream's 2nd step

        def reported():
            return [
                s
                for s in _statuses(diagnostics, f"{fqn}: kinematics", "joint_states lost")
                if {kv.key: kv.value for kv in s.values}["dropped"] == "4"
            ]

        ros.wait_until(reported, 5.0, "the loss in diagnostics")
        assert reported()[0].level == WARN
    finally:
        rig.close()


def test_singular_configuration_is_a_warning_in_diagnostics(ros):
    diagnostics = ros.collect("/diagnostics", DiagnosticArray)
    rig = Rig(ros, "/singular", {"robot": "3r", "diagnostics_period": 0.2}, outputs=("pose",))
    fqn = rig.node.get_fully_qualified_name()
    try:
        # 3r at q = 0: the tip point cannot move along y0 (linear rows have rank 2)
        robot = load_robot("3r")
        st = robot.kinematics([0.0, 0.0, 0.0], method="reference")
        assert np.linalg.svd(st.jacobian[:3], compute_uv=False)[-1] < 1e-12
        for k in range(3):
            rig.send(joint_state(robot.joint_names, [0.0, 0.0, 0.0], stamp_ns=S + k))

        def warned():
            return [
                s
                for m in diagnostics.messages
                for s in m.status
                if s.name == f"{fqn}: kinematics" and "singular" in s.message
            ]

        ros.wait_until(lambda: warned(), 5.0, "a singularity warning")
        assert warned()[0].level == WARN
    finally:
        rig.close()


def test_outputs_parameter_creates_only_the_listed_topics(ros):
    rig = Rig(
        ros,
        "/only_pose",
        {"robot": "2r", "outputs": ["pose", "jacobian"]},
        outputs=("pose", "jacobian"),
    )
    try:
        assert set(rig.node.output_publishers) == {"pose", "jacobian"}
        published = {
            name
            for name, _ in rig.node.get_publisher_names_and_types_by_node(
                rig.node.get_name(), rig.node.get_namespace()
            )
        }
        assert "/only_pose/pose" in published and "/only_pose/jacobian" in published
        for name in ("twist", "twist_local", "accel", "accel_local"):
            assert f"/only_pose/{name}" not in published
        rig.send(joint_state(["q5", "q6"], [0.3, -0.2], [1.0, 2.0], stamp_ns=3 * S))
        robot = load_robot("2r")
        st = robot.kinematics([0.3, -0.2], method="reference")
        np.testing.assert_allclose(pose_to_matrix(rig.last("pose")), st.pose, atol=1e-9)
        np.testing.assert_allclose(
            matrix_from_multiarray(rig.last("jacobian")), st.jacobian, atol=1e-9
        )
    finally:
        rig.close()


def test_namespace_remapping_and_frame_overrides(ros):
    node = ros.start_node(
        RobotKinematicsNode,
        namespace="/tool_robot",
        parameters={"robot": "3tr", "base_frame": "gantry", "tip_frame": "tool_tip"},
        remappings={"pose": "tip_pose", "joint_states": "/driver/joint_states"},
    )
    try:
        poses = ros.collect("/tool_robot/tip_pose", PoseStamped)
        twists = ros.collect("/tool_robot/twist_local", TwistStamped)
        pub = ros.publisher("/driver/joint_states")
        ros.wait_for_matching(pub, poses, twists)
        assert ros.probe.count_publishers("/tool_robot/pose") == 0
        pub.publish(
            joint_state(
                ["q1", "q2", "q3", "q4"], [0.1, 0.2, 0.3, 0.4], [1, 2, 3, 4], stamp_ns=9 * S
            )
        )
        (pose,) = poses.wait_for(1)
        (twist,) = twists.wait_for(1)
        assert pose.header.frame_id == "gantry"
        assert twist.header.frame_id == "tool_tip"
        # 3tr: base-frame tip velocity (qd3, qd1, -qd2), omega_z = qd4 (seed 001, eqs. 20-21)
        robot = load_robot("3tr")
        st = robot.kinematics([0.1, 0.2, 0.3, 0.4], [1, 2, 3, 4], method="reference")
        np.testing.assert_allclose(st.twist, [3, 1, -2, 0, 0, 4], atol=1e-12)
        np.testing.assert_allclose(twist_to_array(twist), st.twist_local, atol=1e-9)
        assert node.get_fully_qualified_name() == "/tool_robot/robot_kinematics"
    finally:
        ros.stop_node(node)


def test_zero_stamp_is_replaced_by_the_node_clock(ros):
    rig = Rig(ros, "/zero_stamp", {"robot": "3r"}, outputs=("pose",))
    try:
        for _ in range(2):
            rig.send(joint_state(["q1", "q2", "q3"], [0.0, 0.0, 0.0], stamp_ns=0))
        stamp = rig.last("pose").header.stamp
        now = rig.node.get_clock().now().nanoseconds
        assert 0 < stamp.sec * S + stamp.nanosec <= now
        assert rig.node.joint_input.zero_stamps == 2
    finally:
        rig.close()


def test_best_effort_publisher_matches_the_default_sensor_data_qos(ros):
    node = ros.start_node(RobotKinematicsNode, namespace="/be", parameters={"robot": "2r"})
    try:
        poses = ros.collect("/be/pose", PoseStamped)
        pub = ros.publisher(
            "/be/joint_states", qos=QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        )
        ros.wait_for_matching(pub, poses)
        # best effort may lose a sample during start-up; publish until one comes through
        msg = joint_state(["q5", "q6"], [0.0, 0.0], stamp_ns=S)
        ros.wait_until(lambda: pub.publish(msg) or len(poses.messages) > 0, 5.0, "a pose")
    finally:
        ros.stop_node(node)


@pytest.mark.parametrize(
    ("parameters", "message"),
    [
        ({"robot": "9x"}, "parameter 'robot': "),
        ({"acceleration_mode": "fast"}, "parameter 'acceleration_mode': 'fast' is not one of"),
        ({"acceleration_cutoff_hz": -1.0}, "parameter 'acceleration_cutoff_hz': -1.0 is below"),
        ({"acceleration_cutoff_hz": 5}, "parameter 'acceleration_cutoff_hz': expected double"),
        ({"outputs": ["pose", "velocity"]}, "parameter 'outputs': 'velocity' is not one of"),
        ({"outputs": ["pose", "pose"]}, "parameter 'outputs': ['pose', 'pose'] lists a topic"),
        ({"joint_states_qos": "fast"}, "parameter 'joint_states_qos': 'fast' is not one of"),
        ({"joint_states_depth": 0}, "parameter 'joint_states_depth': 0 is below the minimum"),
        ({"executor": "multi"}, "parameter 'executor': 'multi' is not one of"),
    ],
)
def test_invalid_parameters_at_start_raise_one_line_configuration_errors(ros, parameters, message):
    with pytest.raises(ConfigurationError) as info:
        ros.start_node(RobotKinematicsNode, namespace="/bad_config", parameters=parameters)
    text = str(info.value)
    assert text.startswith(message)
    assert "\n" not in text


def test_runtime_parameter_changes_through_the_parameter_service(ros):
    node = ros.start_node(RobotKinematicsNode, namespace="/runtime", parameters={"robot": "3r"})
    try:
        client = AsyncParameterClient(ros.probe, "/runtime/robot_kinematics")
        ros.wait_until(lambda: client.services_are_ready(), 10.0, "parameter services")

        def set_one(name, value):
            future = client.set_parameters([Parameter(name, value=value)])
            ros.wait_until(future.done, 10.0, f"set {name}")
            return future.result().results[0]

        result = set_one("acceleration_mode", "fast")
        assert not result.successful
        assert "'fast' is not one of: estimate, zero" in result.reason
        result = set_one("acceleration_cutoff_hz", -3.0)
        assert not result.successful
        result = set_one("robot", "2r")
        assert not result.successful  # read-only: structural
        assert node.robot.name == "3r"
        result = set_one("acceleration_cutoff_hz", 3.5)
        assert result.successful
        assert node.stream.config.cutoff_hz == 3.5
        assert set_one("acceleration_mode", "zero").successful
        assert node.stream.config.acceleration_mode == "zero"
        assert node.stream.estimator.last_reset_cause == "parameters changed"
        future = client.describe_parameters(["acceleration_cutoff_hz"])
        ros.wait_until(future.done, 10.0, "describe")
        (descriptor,) = future.result().descriptors
        assert "low-pass" in descriptor.description
        assert (
            descriptor.floating_point_range[0].from_value,
            descriptor.floating_point_range[0].to_value,
        ) == (0.0, 1.0e6)
    finally:
        ros.stop_node(node)


def test_zero_acceleration_mode_publishes_jdot_qd_only(ros):
    robot = load_robot("3r")
    rig = Rig(ros, "/zero_mode", {"robot": "3r", "acceleration_mode": "zero"})
    try:
        q, qd = [0.3, -0.5, 0.2], [1.0, -2.0, 0.5]
        for k, speed in enumerate((1.0, 3.0)):  # velocities change: an estimate would not be 0
            rig.send(joint_state(robot.joint_names, q, [v * speed for v in qd], stamp_ns=S + k))
        assert_outputs_match(rig, robot, q, [3.0 * v for v in qd], [0.0, 0.0, 0.0], S + 1)
        assert acceleration_source_text(rig.node.stream.config) == "zero (acceleration_mode=zero)"
    finally:
        rig.close()


def test_reliable_input_qos_is_selectable(ros):
    rig = Rig(
        ros,
        "/reliable_in",
        {"robot": "2r", "joint_states_qos": "reliable", "joint_states_depth": 50},
        outputs=("pose",),
    )
    try:
        profile = rig.node.subscription.qos_profile
        assert profile.reliability == ReliabilityPolicy.RELIABLE
        assert profile.depth == 50
        rig.send(joint_state(["q5", "q6"], [0.1, 0.2], stamp_ns=S))
    finally:
        rig.close()
    default = ros.start_node(RobotKinematicsNode, namespace="/default_in")
    try:
        assert default.subscription.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    finally:
        ros.stop_node(default)
