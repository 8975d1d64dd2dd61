"""Serialized messages on the hot path (serialized_outputs.py, ros/joint_state_input.py).

What subscribers receive from the nodes must decode to exactly the equivalent message
objects, from as many bytes as rclpy would serialize, and a JointState read from its bytes
must have exactly the fields rclpy would deserialize: any name lengths (string alignment),
any frame_id, empty or present velocity and effort, big-endian CDR (through rclpy), and
bytes that are not a JointState refused with MalformedJointStateError, never another exception.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from coop_kinematics import load_robot
from coop_kinematics.ros.joint_state_input import deserialize_joint_state, joint_state_intake
from coop_kinematics.rotation import quaternion_from_rotation
from coop_kinematics.serialized_outputs import SerializedOutputs, pack_outputs
from coop_kinematics.streams import EstimatorConfig, Rejection, RejectReason, RobotStream
from coop_kinematics.streams.joint_state_cdr import JointStateReader, MalformedJointStateError
from coop_kinematics.testing import RosHarness, joint_state


class _Sink:
    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def publish(self, data: bytes) -> None:
        assert isinstance(data, bytes)
        self.sent.append(data)


def _jacobian_message(values: np.ndarray) -> Float64MultiArray:
    msg = Float64MultiArray()
    rows, cols = values.shape
    msg.layout.dim = [MultiArrayDimension(label="rows", size=rows, stride=rows * cols),
                      MultiArrayDimension(label="cols", size=cols, stride=cols)]
    msg.data = values.ravel().tolist()
    return msg


@pytest.mark.parametrize("frame_id", ["", "b", "base", "tool0_tip", "a_much_longer_frame_name"])
def test_serialized_outputs_are_the_bytes_rclpy_makes(frame_id):
    rng = np.random.default_rng(len(frame_id))
    sinks = [_Sink() for _ in range(4)]
    pose, twist, accel = PoseStamped(), TwistStamped(), AccelStamped()
    for msg in (pose, twist, accel):
        msg.header.frame_id = frame_id
    jacobian = _jacobian_message(np.zeros((6, 5)))
    outputs = SerializedOutputs([(sinks[0], pose, 7), (sinks[1], twist, 6), (sinks[2], accel, 6),
                                 (sinks[3], jacobian, 30)], serialize_message)
    values = [rng.normal(size=k) for k in (7, 6, 6, 30)]
    for index, v in enumerate(values):
        outputs.values(index)[:] = v
    outputs.set_stamp(1_765_000_000, 123_456_789)
    outputs.publish()

    expected_pose = PoseStamped()
    expected_pose.header.frame_id = frame_id
    expected_pose.header.stamp.sec, expected_pose.header.stamp.nanosec = 1_765_000_000, 123_456_789
    p, o = expected_pose.pose.position, expected_pose.pose.orientation
    p.x, p.y, p.z, o.x, o.y, o.z, o.w = values[0].tolist()
    expected_twist = TwistStamped(header=expected_pose.header)
    t = expected_twist.twist
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = values[1].tolist()
    expected_accel = AccelStamped(header=expected_pose.header)
    a = expected_accel.accel
    a.linear.x, a.linear.y, a.linear.z, a.angular.x, a.angular.y, a.angular.z = values[2].tolist()
    expected_jacobian = _jacobian_message(values[3].reshape(6, 5))
    for sink, expected in zip(sinks, (expected_pose, expected_twist, expected_accel,
                                      expected_jacobian), strict=True):
        # CDR padding bytes are whatever the serializer's buffer held (rclpy's too): the
        # message must decode to exactly the expected fields, from as many bytes
        (sent,) = sink.sent
        assert len(sent) == len(serialize_message(expected))
        assert deserialize_message(sent, type(expected)) == expected


def test_pack_outputs_writes_the_evaluator_buffer_and_refuses_non_finite():
    robot = load_robot("3tr")
    state = robot.kinematics([0.3, -0.4, 0.5, 0.2], [0.1, 0.2, -0.3, 0.4], [0.5, 0.1, 0.0, -0.2])
    flat = np.concatenate([state.pose.ravel(), state.twist])
    sink = _Sink()
    pose_msg, twist_msg = PoseStamped(), TwistStamped()
    outputs = SerializedOutputs([(sink, pose_msg, 7), (sink, twist_msg, 6)], serialize_message)
    p0, t0 = outputs.value_start(0), outputs.value_start(1)
    source = np.array([3, 7, 11, *range(16, 22)], dtype=np.intp)
    target = np.array([p0, p0 + 1, p0 + 2, *range(t0, t0 + 6)], dtype=np.intp)
    assert pack_outputs(flat, source, outputs.doubles, target, 0, p0 + 3, outputs.words,
                        outputs.stamp_words, -5, 999_999_999)
    outputs.publish()
    pose_back = deserialize_message(sink.sent[0], PoseStamped)
    twist_back = deserialize_message(sink.sent[1], TwistStamped)
    assert (pose_back.header.stamp.sec, pose_back.header.stamp.nanosec) == (-5, 999_999_999)
    assert (twist_back.header.stamp.sec, twist_back.header.stamp.nanosec) == (-5, 999_999_999)
    position = pose_back.pose.position
    assert [position.x, position.y, position.z] == state.pose[:3, 3].tolist()
    o = pose_back.pose.orientation
    assert (o.x, o.y, o.z, o.w) == quaternion_from_rotation(*state.pose[:3, :3].ravel())
    t = twist_back.twist
    assert [t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z] == (
        state.twist.tolist())
    before = outputs.doubles.copy()
    for bad in (np.nan, np.inf, -np.inf):
        broken = flat.copy()
        broken[20] = bad
        assert not pack_outputs(broken, source, outputs.doubles, target, 0, p0 + 3,
                                outputs.words, outputs.stamp_words, 1, 2)
    huge = np.full_like(flat, 1e308)  # finite values whose sum overflows are published
    assert pack_outputs(huge, source, outputs.doubles, target, 0, -1, outputs.words,
                        outputs.stamp_words, 1, 2)
    assert not np.array_equal(outputs.doubles, before)


def _joint_state(names, position, velocity=(), effort=(), frame_id="", stamp=(7, 8)):
    msg = JointState(name=list(names), position=list(position), velocity=list(velocity),
                     effort=list(effort))
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    return msg


def _assert_same(view, msg):
    assert (view.stamp_sec, view.stamp_nanosec) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
    assert view.name == list(msg.name)
    for field in ("position", "velocity", "effort"):
        assert getattr(view, field).dtype == np.float64
        assert getattr(view, field).tolist() == list(getattr(msg, field)), field


@pytest.mark.parametrize("frame_id", ["", "w", "world", "odd_len"])
def test_joint_state_reader_reads_what_rclpy_deserializes(frame_id):
    reader = JointStateReader(deserialize_joint_state)
    rng = np.random.default_rng(3)
    for n in range(0, 8):
        names = [f"j{'x' * k}{k}" for k in range(n)]  # every string length mod 4
        q = rng.normal(size=n).tolist()
        for velocity, effort in (((), ()), (rng.normal(size=n).tolist(), ()),
                                 (rng.normal(size=n).tolist(), rng.normal(size=n).tolist()),
                                 ((), rng.normal(size=n).tolist())):
            msg = _joint_state(names, q, velocity, effort, frame_id, stamp=(-3, n))
            data = serialize_message(msg)
            _assert_same(reader.read(data), msg)
            _assert_same(reader.read(data), msg)  # the cached name list path


def test_joint_state_reader_follows_a_name_list_that_changes():
    reader = JointStateReader(deserialize_joint_state)
    first = _joint_state(["a", "b"], [1.0, 2.0])
    second = _joint_state(["a", "c"], [3.0, 4.0])
    longer = _joint_state(["a", "b", "c"], [1.0, 2.0, 3.0])
    for msg in (first, second, first, longer, first):
        _assert_same(reader.read(serialize_message(msg)), msg)


def _big_endian_joint_state(names, position, velocity, stamp, frame_id=b"be"):
    body = struct.pack(">iI", *stamp) + struct.pack(">I", len(frame_id) + 1) + frame_id + b"\0"

    def pad(body, n):
        return body + bytes(-len(body) % n)

    body = pad(body, 4) + struct.pack(">I", len(names))
    for name in names:
        encoded = name.encode()
        body = pad(body, 4) + struct.pack(">I", len(encoded) + 1) + encoded + b"\0"
    for values in (position, velocity, ()):
        body = pad(body, 4) + struct.pack(">I", len(values))
        if values:
            body = pad(body, 8) + struct.pack(f">{len(values)}d", *values)
    return b"\x00\x00\x00\x00" + body  # CDR_BE encapsulation


def test_joint_state_reader_takes_big_endian_cdr_through_rclpy():
    data = _big_endian_joint_state(["q1", "joint_2"], [0.5, -1.25], [2.0, 3.5], (11, 12))
    expected = _joint_state(["q1", "joint_2"], [0.5, -1.25], [2.0, 3.5], stamp=(11, 12))
    _assert_same(JointStateReader(deserialize_joint_state).read(data), expected)


def test_joint_state_reader_refuses_every_truncation_and_garbage():
    data = serialize_message(_joint_state(["shoulder", "elbow", "w"], [0.1, 0.2, 0.3],
                                          [1.0, 2.0, 3.0], frame_id="base"))
    reader = JointStateReader(deserialize_joint_state)
    full = reader.read(data)
    refused = 0
    for length in range(len(data)):  # cut anywhere: refused, or only trailing padding cut
        try:
            view = reader.read(data[:length])
        except MalformedJointStateError:
            refused += 1
        else:
            assert length >= len(data) - 7, length
            assert view.name == full.name and view.position.tolist() == full.position.tolist()
            assert view.velocity.tolist() == full.velocity.tolist() and view.effort.size == 0
    assert refused >= len(data) - 7
    rng = np.random.default_rng(0)
    refused = 0
    for _ in range(300):
        size = rng.integers(0, 80)
        garbage = data[:4] + rng.integers(0, 256, size=size, dtype=np.uint8).tobytes()
        try:
            reader.read(garbage)
        except MalformedJointStateError:
            refused += 1
    assert refused > 250  # random bytes almost never form a JointState
    huge_count = bytearray(data)
    # after the encapsulation (4), stamp (8), frame_id "base" (4 + 5, padded to 4): the name count
    assert huge_count[24:28] == struct.pack("<I", 3)
    huge_count[24:28] = struct.pack("<I", 2**31)
    with pytest.raises(MalformedJointStateError):
        reader.read(bytes(huge_count))


def test_robot_node_refuses_serialized_garbage_with_a_count_and_goes_on():
    from coop_kinematics.ros.robot_node import RobotKinematicsNode

    with RosHarness() as ros:
        node = ros.start_node(RobotKinematicsNode, namespace="/wire_garbage",
                              parameters={"robot": "2r", "outputs": ["twist"]})
        out = ros.collect("/wire_garbage/twist", TwistStamped)
        pub = ros.publisher("/wire_garbage/joint_states")
        ros.wait_for_matching(pub, out)
        pub.publish(b"\x00\x01\x00\x00" + b"\xff" * 13)  # a name count beyond the end
        ros.wait_until(lambda: node.stream.counter.rejected == 1, what="the garbage refused")
        assert node.stream.counter.rejected_by_reason == {"malformed": 1}
        assert node.stream.counter.last_detail.startswith("not a serialized JointState")
        pub.publish(joint_state(load_robot("2r").joint_names, [0.1, 0.2], [0.0, 0.0],
                                stamp_ns=5_000_000_000))
        out.wait_for(1)
        assert node.stream.counter.accepted == 1
        assert out.messages[0].header.stamp.sec == 5


def test_nodes_without_numba_publish_the_core_numbers(monkeypatch):
    """COOP_KINEMATICS_NO_NUMBA=1: the kernels run as plain Python, the output is the same."""
    from reliability_ros import (
        NodeProcess,
        Probe,
        accel_vector,
        jacobian_matrix,
        pose_matrix,
        twist_vector,
    )
    from std_msgs.msg import Float64MultiArray as Matrix

    monkeypatch.setenv("COOP_KINEMATICS_NO_NUMBA", "1")
    robot = load_robot("3tr")
    ns = "/wire_plain"
    node = NodeProcess("robot_kinematics", ["-r", f"__ns:={ns}", "-p", "robot:=3tr",
                                            "-p", "acceleration_mode:=zero"])
    probe = Probe("wire_plain_probe")
    try:
        pub = probe.add_joint_state_publisher(f"{ns}/joint_states")
        topics = {"pose": PoseStamped, "twist_local": TwistStamped, "accel": AccelStamped,
                  "jacobian": Matrix}
        for name, msg_type in topics.items():
            probe.record(f"{ns}/{name}", msg_type)
        assert probe.wait_matched([pub], [f"{ns}/{t}" for t in topics], 30.0), node.output()
        q, qd = [0.3, -0.5, 0.7, 0.2], [0.4, 0.1, -0.3, 0.25]
        for k in range(200):  # best effort: repeat until the node has matched and answered
            pub.publish(joint_state(robot.joint_names, q, qd, stamp_ns=(k + 1) * 10_000_000))
            if probe.wait_for(lambda: all(probe.count(f"{ns}/{t}") for t in topics), 0.05):
                break
        assert all(probe.count(f"{ns}/{t}") for t in topics), node.output()
        expected = robot.kinematics(q, qd, np.zeros(4), method="reference")
        received = {t: probe.received[f"{ns}/{t}"][0] for t in topics}
        np.testing.assert_allclose(pose_matrix(received["pose"]), expected.pose, atol=1e-12)
        np.testing.assert_allclose(twist_vector(received["twist_local"]), expected.twist_local,
                                   atol=1e-12)
        np.testing.assert_allclose(accel_vector(received["accel"]), expected.accel, atol=1e-12)
        np.testing.assert_allclose(jacobian_matrix(received["jacobian"]), expected.jacobian,
                                   atol=1e-12)
    finally:
        probe.close()
        code = node.stop()
    assert code == 0 and "Traceback" not in node.output()


def _by_message_objects(joint_input, data, stamp_ns):
    """The message-object path: rclpy deserializes, ``take_message`` takes the object."""
    try:
        msg = deserialize_message(data, JointState)
    except Exception:  # rclpy's errors for bytes that are not a JointState
        joint_input.stream.reject(Rejection(RejectReason.MALFORMED, "not a JointState"))
        return "malformed"
    return joint_input.take_message(msg, lambda: stamp_ns)[1]


def test_serialized_input_takes_exactly_what_message_objects_take():
    """Two streams fed the same messages, one as message objects (rclpy's deserialization,
    ``take_message``), one as the nodes take them (``take_serialized``: the compiled read of
    a repeated name list, else JointStateReader): identical q, qd, qdd and kinematics row and
    the same rejection reason for every message, over name changes, permutations, extra
    joints, lengths, NaN, out-of-range values, truncation and big-endian CDR."""
    robot = load_robot("3r")
    names = robot.joint_names
    config = EstimatorConfig(cutoff_hz=15.0)
    general = joint_state_intake(RobotStream(robot, config, max_abs_value=100.0))
    serialized = joint_state_intake(RobotStream(robot, config, max_abs_value=100.0))
    rng = np.random.default_rng(11)
    a1, a2, a3 = names
    name_lists = [list(names), [a3, a1, a2], ["x", a2, a1, a3], [a1, a2], [a1, a1, a2, a3]]
    fast_taken = 0
    for k in range(600):
        stamp_ns = 1_000_000_000 + k * 1_000_000
        listed = name_lists[0] if rng.random() < 0.7 else name_lists[rng.integers(1, 5)]
        q = rng.normal(size=len(listed))
        qd = rng.normal(size=len(listed)) if rng.random() < 0.8 else np.zeros(0)
        roll = rng.random()
        if roll < 0.03:
            q[rng.integers(len(q))] = np.nan
        elif roll < 0.06:
            q[rng.integers(len(q))] = 500.0  # beyond max_abs_value
        elif roll < 0.08 and qd.size:
            qd = qd[:-1]  # lengths differ
        msg = _joint_state(listed, q.tolist(), qd.tolist(), stamp=divmod(stamp_ns, 10**9))
        data = serialize_message(msg)
        if roll > 0.97:
            data = data[: rng.integers(4, len(data) - 8)]  # truncated
        elif 0.95 < roll <= 0.97:
            data = _big_endian_joint_state(listed, q.tolist(), qd.tolist(),
                                           divmod(stamp_ns, 10**9))
        expected = _by_message_objects(general, data, stamp_ns)
        fast_before = serialized.reader.names_bytes
        serialized.reader.names_bytes = b"unread"
        stamp, got = serialized.take_serialized(data, lambda: 0)
        if serialized.reader.names_bytes == b"unread":  # the compiled read took it
            fast_taken += 1
            assert stamp == stamp_ns
        serialized.reader.names_bytes = fast_before
        reason = getattr(expected, "reason", expected)
        assert getattr(got, "reason", got) == reason, k
        for field in ("q", "qd", "qdd", "row"):
            np.testing.assert_array_equal(getattr(serialized.stream, field),
                                          getattr(general.stream, field))
        assert serialized.stream.velocity_source == general.stream.velocity_source
        assert serialized.stream.estimator.reset_count == general.stream.estimator.reset_count
        assert serialized.stream.counter.rejected_by_reason == \
            general.stream.counter.rejected_by_reason
    assert fast_taken > 200  # messages repeating the last name list: the compiled read took them


@pytest.mark.parametrize("n_joints", [1, 5, 9])
def test_cooperation_node_and_analyze_bag_serialize_the_same_relative_messages(n_joints):
    """The node's writer (rclpy prototypes) and analyze_bag's (rosbags prototypes) read one
    table (coop_kinematics/output_messages.py) and locate the numbers the same way: for the
    same pair they send the same messages, in as many bytes."""
    from coop_kinematics.analysis.messages import OutputTemplates, message_values, quaternions
    from coop_kinematics.analysis.pipeline import PairChunk
    from coop_kinematics.ros.outputs import output_specs

    rng = np.random.default_rng(n_joints)
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rotation * np.sign(np.linalg.det(rotation)), rng.normal(size=3)
    stamp = np.array([1_765_000_123_456_789_012])
    chunk = PairChunk(stamp, stamp - 7, stamp, stamp, np.array([7]), pose[None],
                      rng.normal(size=(1, 6)), rng.normal(size=(1, 6)), rng.normal(size=(1, 6)),
                      rng.normal(size=(1, 6, n_joints)))
    topics = ["relative_pose", "relative_twist", "relative_velocity", "relative_twist_part",
              "relative_accel", "relative_jacobian"]
    specs = output_specs(topics, {"part": "workpiece_tip", "tool": "tool0"}, n_joints)
    sinks = [_Sink() for _ in topics]
    counts = [7, 6, 6, 6, 6, 6 * n_joints]  # pose: position + quaternion; the 6 x n Jacobian
    node_writer = SerializedOutputs([(sink, prototype, count) for sink, (_, _, prototype, _), count
                                     in zip(sinks, specs, counts, strict=True)],
                                    serialize_message)
    quaternion = quaternions(chunk.pose)
    for index, topic in enumerate(topics):
        node_writer.values(index)[:] = message_values(chunk, topic, quaternion)[0]
    node_writer.set_stamp(*divmod(int(stamp[0]), 1_000_000_000))
    node_writer.publish()
    templates = OutputTemplates("workpiece_tip", "tool0", n_joints)
    for (topic, msg_type, _, _), sink in zip(specs, sinks, strict=True):
        (sent,) = sink.sent
        offline = templates.fill(topic, chunk, quaternion)[0].tobytes()
        assert len(sent) == len(offline), topic
        live = deserialize_message(sent, msg_type)
        assert live == deserialize_message(offline, msg_type), topic
        if topic != "relative_jacobian":
            assert (live.header.stamp.sec, live.header.stamp.nanosec) == (1_765_000_123,
                                                                          456_789_012)
            assert live.header.frame_id == ("tool0" if topic == "relative_twist_part"
                                            else "workpiece_tip")
    velocity = deserialize_message(sinks[2].sent[0], specs[2][1])
    assert (velocity.body_frame_id, velocity.reference_frame_id) == ("tool0", "workpiece_tip")
    jacobian = deserialize_message(sinks[5].sent[0], specs[5][1])
    assert [(d.label, d.size, d.stride) for d in jacobian.layout.dim] == [
        ("rows", 6, 6 * n_joints), ("cols", n_joints, n_joints)]
    assert np.array_equal(np.asarray(jacobian.data).reshape(6, n_joints), chunk.jacobian[0])
