"""Message input and output of the nodes: the one module that knows ROS message layouts.

One name per concept:

- **Input.** ``JointStatesIn(stream)`` feeds one ``joint_states`` subscription into a
  :class:`~coop_kinematics.streams.robot_stream.RobotStream` (validate -> estimate ->
  evaluate -> finite check), from serialized bytes (``take_serialized``, the nodes'
  ``raw=True`` subscriptions) or from message objects (``take_message``): the same stamps,
  checks, counts and numbers either way. It keeps what only a subscription knows: the
  inputs lost before the callback (publisher sequence gaps, ``count_lost_before``) and the
  stamp of the first input taken (``first_stamp_ns``).
- **Output.** ``robot_outputs(...)`` / ``relative_outputs(...)``: the message type, frame
  ids and row field of each topic of ``robot_kinematics`` / ``cooperation``, from the
  ROS-free tables of ``coop_kinematics/output_messages.py`` (which analyze_bag reads too);
  ``RowOutputs(node, qos, outputs, layout, publishers=None)``: fixed-size messages
  (PoseStamped, TwistStamped, AccelStamped, VelocityStamped, a Float64MultiArray of fixed
  shape) whose numbers come from fields of a flat kinematics row (a robot's evaluator row,
  or the cooperation's relative row); ``publish(row, stamp_ns)`` writes the numbers and the
  stamp and publishes, or returns False and publishes nothing when a value is not finite.
  ``output_publishers(node, qos, topics)`` creates the topics' publishers before the row
  exists (a node waiting for its robot_description), for ``publishers=`` of every
  ``RowOutputs`` built later (``OUTPUT_TYPES``: each topic's message type).
- **Conversions** for message objects (tests, demos, the servo): ``MatrixMessage``,
  ``stamp_to_ns``, ``pose_to_matrix``, ``twist_to_array``, ``accel_to_array``,
  ``matrix_from_multiarray``, ``fill_pose``, ``quaternion_to_rotation``, and
  ``quaternion_from_rotation`` (from ``coop_kinematics/kinematics/quaternion.py``, the one
  the nodes and analyze_bag share).
- **cooperative_servo.** ``JointStateSource`` (a robot's joint_states: a ``JointStatesIn``
  into a ``RobotStream``, positions only, and the arrival time of the latest),
  ``twist_command_from_message`` / ``pose_command_from_message`` (validated commands), and
  ``CommandOutputs`` (``<role>/commands`` Float64MultiArray or ``<role>/joint_trajectory``).

**An optimisation, documented here.** Converting a message between rclpy's Python objects
and C costs about as much as publishing it, and for a JointState more than the kinematics.
``bench/profile_nodes.py`` (in-process, no subscriber, 3tr, six outputs; docs/benchmarks.md)
measured the node's whole work per message at 15.5 us against 10.1 us for a relay that only
reads the stamp of the serialized bytes and republishes six prebuilt serialized messages,
and 40.2 us for the same relay with message objects in and out. In the node benchmark
(``make bench``, ``nodes`` rows: separate processes at 1 kHz, executor and DDS included; the
quiet re-run of 2026-12-17 in docs/benchmarks.md) ``robot_kinematics`` cost 398 us of CPU
per JointState against 632 us for the message-object relay (0.63x; target <= 1.1x) and 378
us for the serialized relay (1.05x). A node with message objects would cost the
message-object relay's conversions plus its own work, at the edge of the 1.1x target (no
row measures such a node). The nodes therefore take JointState serialized and publish
serialized bytes, with two hand-written pieces kept here:

- the JointState reader of ``coop_kinematics/streams/joint_state_cdr.py`` (ROS-free, shared
  with analyze_bag, so both take and refuse the same bytes): little-endian CDR parsed in
  place, and the compiled ``read_known_joint_state`` that reads a message repeating a name
  list already validated straight into the validator's arrays; ``joint_state_reader()``
  gives it ``rclpy.serialization.deserialize_message`` for any other encoding;
- ``SerializedOutputs``: the outputs serialized once by rclpy from prototypes, their
  numbers and stamps rewritten in place (where they sit is found by serializing sentinels,
  ``locate_fields`` of ``coop_kinematics/output_messages.py``, the same code analyze_bag
  runs over rosbags' serializer; not a hand-written layout), published as bytes.

The message-object path beside it gives the same outputs: ``take_message`` accepts and
refuses what ``take_serialized`` does, with the same numbers, and what ``SerializedOutputs``
sends decodes to exactly the equivalent message, in as many bytes as ``serialize_message``
makes (CDR's padding bytes are unspecified, rclpy's too). test/test_ros_wire.py checks both.
"""

from __future__ import annotations

import array
import functools
import math
import struct
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, VelocityStamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from coop_kinematics.jit import compiled
from coop_kinematics.kinematics.quaternion import quaternion_from_rotation
from coop_kinematics.output_messages import (
    RELATIVE_OUTPUT_MESSAGES,
    ROBOT_OUTPUT_MESSAGES,
    OutputMessage,
    locate_fields,
    matrix_dimensions,
)
from coop_kinematics.ros.qos import output_qos
from coop_kinematics.servo import (
    PoseCommand,
    Refusal,
    ServoStep,
    TwistCommand,
    pose_command,
    twist_command,
)
from coop_kinematics.streams.counting import SequenceGapCounter
from coop_kinematics.streams.estimator import EstimatorConfig
from coop_kinematics.streams.joint_state_cdr import (
    READ_OK,
    JointStateReader,
    JointStateView,
    MalformedJointStateError,
    read_known_joint_state,
)
from coop_kinematics.streams.robot_stream import RobotStream
from coop_kinematics.streams.validation import Rejection, RejectReason

__all__ = [
    "COMMAND_OUT_TYPES",
    "CommandOutputs",
    "JointStateSource",
    "JointStatesIn",
    "MatrixMessage",
    "OUTPUT_TYPES",
    "RowOutputs",
    "SerializedOutputs",
    "accel_to_array",
    "fill_pose",
    "joint_state_reader",
    "matrix_from_multiarray",
    "output_publishers",
    "pack_outputs",
    "pose_command_from_message",
    "pose_to_matrix",
    "prepare",
    "quaternion_from_rotation",
    "quaternion_to_rotation",
    "relative_outputs",
    "robot_outputs",
    "stamp_to_ns",
    "twist_command_from_message",
    "twist_to_array",
]

_NS_PER_S = 1_000_000_000


# -- input ---------------------------------------------------------------------------------


class JointStatesIn:
    """One ``joint_states`` subscription into ``stream`` (see the module docstring).

    ``take_serialized(data, now_ns)`` / ``take_message(msg, now_ns)`` -> ``(stamp_ns,
    rejection)``: ``stamp_ns`` is the header stamp, or ``now_ns()`` for a zero stamp
    (``stream.stamps``: counted in ``zero_stamps``); ``rejection`` None when the stream
    accepted the input (its ``q``, ``qd``, ``qdd``, ``row`` then describe it). The stream
    counts every input; bytes that are not a JointState are its ``malformed`` rejection
    (stamp 0).
    """

    def __init__(self, stream: RobotStream) -> None:
        self.stream = stream
        self.reader = joint_state_reader()
        self.sequence_gaps = SequenceGapCounter()
        self.first_stamp_ns: int | None = None
        self._names_key: np.ndarray | None = None  # CDR name bytes of the validated list

    @property
    def zero_stamps(self) -> int:
        """Inputs with a zero header stamp (taken at the node clock)."""
        return self.stream.stamps.zero_stamps

    @property
    def losses_from_stamps(self) -> bool:
        """Whether lost inputs are estimated from stamp gaps (no message info)."""
        return self.stream.stamps.losses_from_stamps

    def count_lost_before(self, info: Mapping[str, int | None]) -> None:
        """Count the inputs lost before this one from its publisher sequence number."""
        lost = self.sequence_gaps.lost(info)
        if lost:
            self.stream.counter.drop(lost)

    def set_single_publisher(self, single: bool) -> None:
        """Loss counting works only while one publisher feeds the topic (stamps and sequence
        numbers of several interleave); the nodes say so from their publisher count."""
        self.sequence_gaps.single_publisher = single
        self.stream.stamps.stamp_gaps.single_publisher = single

    def _stamp(self, sec: int, nanosec: int, now_ns: Callable[[], int]) -> int:
        stamp_ns = self.stream.stamps.resolve(sec * _NS_PER_S + nanosec, now_ns)
        if self.first_stamp_ns is None:
            self.first_stamp_ns = stamp_ns
        return stamp_ns

    def take_serialized(self, data: bytes,
                        now_ns: Callable[[], int]) -> tuple[int, Rejection | None]:
        """One serialized JointState (``raw=True`` subscription)."""
        stream = self.stream
        validator = stream.validator
        key = self._names_key
        if key is not None:
            status, sec, nanosec, has_velocity = read_known_joint_state(
                np.frombuffer(data, dtype=np.uint8), 0, len(data), key, validator.index,
                True, validator.range_limit_sq, validator.q, validator.qd)
            if status == READ_OK:
                stamp_ns = self._stamp(int(sec), int(nanosec), now_ns)
                return stamp_ns, stream.take_gathered(stamp_ns, bool(has_velocity))
        try:
            msg = self.reader.read(data)
        except MalformedJointStateError as exc:
            if self.first_stamp_ns is None:
                self.first_stamp_ns = 0  # counted, but it carries no stamp
            rejection = Rejection(RejectReason.MALFORMED, str(exc))
            stream.reject(rejection)
            return 0, rejection
        stamp_ns = self._stamp(msg.stamp_sec, msg.stamp_nanosec, now_ns)
        rejection = stream.take(stamp_ns, msg.name, msg.position, msg.velocity)
        names_bytes = self.reader.names_bytes
        # the compiled reader may take the next messages with these name bytes
        self._names_key = (np.frombuffer(names_bytes, dtype=np.uint8)
                           if names_bytes and validator.matched(msg.name) else None)
        return stamp_ns, rejection

    def take_message(self, msg: JointState,
                     now_ns: Callable[[], int]) -> tuple[int, Rejection | None]:
        """One JointState message object: as :meth:`take_serialized` of its bytes."""
        stamp = msg.header.stamp
        stamp_ns = self._stamp(stamp.sec, stamp.nanosec, now_ns)
        return stamp_ns, self.stream.take(stamp_ns, msg.name, msg.position, msg.velocity)


# -- output --------------------------------------------------------------------------------


class RowOutputs:
    """Messages filled from fields of a flat row; see the module docstring.

    ``outputs``: ``(topic, message type, prototype, field)`` per topic, in order: the
    prototype's other fields (frame ids, a matrix layout) stay as given; ``field`` names the
    row field whose numbers it carries (``pose``: a 4x4 -> position and quaternion; other
    fields: all their numbers, row-major). ``layout``: the row's
    :class:`~coop_kinematics.kinematics.layout.Layout` (``indices(field)``).
    ``publishers``: the topics' publishers when they exist already (``output_publishers``;
    a model rebuilt publishes on the same ones), else they are created.
    """

    def __init__(self, node: Any, qos: Any, outputs: Sequence[tuple[str, type, Any, str]],
                 layout: Any, publishers: Mapping[str, Any] | None = None) -> None:
        if publishers is None:
            publishers = output_publishers(node, qos, [topic for topic, *_ in outputs])
        self.publishers = {topic: publishers[topic] for topic, *_ in outputs}
        parts = []
        for topic, _, prototype, field in outputs:
            count = 7 if field == "pose" else int(layout.indices(field).size)
            parts.append((self.publishers[topic], prototype, count))
        self.wire = SerializedOutputs(parts)
        source: list[int] = []
        target: list[int] = []
        self.rotation_at = 0
        self.quaternion_at = -1
        for index, (_, _, _, field) in enumerate(outputs):
            first = self.wire.value_start(index)
            indices = layout.indices(field)
            if field == "pose":  # position (column 3 of the 4x4), then the quaternion
                if not np.array_equal(indices[:3, :3] - indices[0, 0],
                                      [[0, 1, 2], [4, 5, 6], [8, 9, 10]]):
                    raise RuntimeError("the row does not hold the pose row-major")
                self.rotation_at = int(indices[0, 0])
                source += indices[:3, 3].tolist()
                target += [first, first + 1, first + 2]
                self.quaternion_at = first + 3
            else:
                flat = indices.ravel().tolist()
                source += flat
                target += range(first, first + len(flat))
        self._source = np.array(source, dtype=np.intp)
        self._target = np.array(target, dtype=np.intp)
        prepare()

    def publish(self, row: np.ndarray, stamp_ns: int) -> bool:
        """Fill every message from ``row`` stamped ``stamp_ns`` and publish them; False (and
        nothing published) when a value of ``row`` is not finite."""
        sec, nanosec = divmod(stamp_ns, _NS_PER_S)
        wire = self.wire
        if not pack_outputs(row, self._source, wire.doubles, self._target, self.rotation_at,
                            self.quaternion_at, wire.words, wire.stamp_words, sec, nanosec):
            return False
        wire.publish()
        return True


_MESSAGE_CLASSES: dict[str, type] = {
    "geometry_msgs/msg/PoseStamped": PoseStamped,
    "geometry_msgs/msg/TwistStamped": TwistStamped,
    "geometry_msgs/msg/VelocityStamped": VelocityStamped,
    "geometry_msgs/msg/AccelStamped": AccelStamped,
    "std_msgs/msg/Float64MultiArray": Float64MultiArray,
}

OUTPUT_TYPES: dict[str, type] = {
    topic: _MESSAGE_CLASSES[message.type_name]
    for table in (ROBOT_OUTPUT_MESSAGES, RELATIVE_OUTPUT_MESSAGES)
    for topic, message in table.items()
}
"""Each output topic's message class (``coop_kinematics/output_messages.py``'s tables)."""


def output_publishers(node: Any, qos: Any, topics: Sequence[str]) -> dict[str, Any]:
    """A publisher of its ``OUTPUT_TYPES`` type per topic of ``topics``, on ``node``."""
    return {topic: node.create_publisher(OUTPUT_TYPES[topic], topic, qos) for topic in topics}


def robot_outputs(topics: Sequence[str], base_frame: str, tip_frame: str,
                  n_joints: int) -> list[tuple[str, type, Any, str]]:
    """``RowOutputs`` specs of ``robot_kinematics``' topics (a robot evaluator row's fields,
    ``ROBOT_OUTPUT_MESSAGES``): ``pose``, ``twist``, ``accel`` in ``base_frame``,
    ``twist_local``, ``accel_local`` in ``tip_frame``, ``jacobian`` a 6 x ``n_joints``
    Float64MultiArray."""
    frames = {"base": base_frame, "tip": tip_frame}
    return [_output_spec(ROBOT_OUTPUT_MESSAGES[topic], frames, n_joints) for topic in topics]


def relative_outputs(topics: Sequence[str], part_frame: str, tool_frame: str,
                     n_joints: int) -> list[tuple[str, type, Any, str]]:
    """``RowOutputs`` specs of ``cooperation``'s topics (the relative row's fields,
    ``RELATIVE_OUTPUT_MESSAGES``): ``relative_pose`` / ``_twist`` / ``_accel`` in
    ``part_frame``, ``relative_velocity`` the twist as VelocityStamped (body ``tool_frame``,
    reference ``part_frame``), ``relative_twist_part`` in ``tool_frame``,
    ``relative_jacobian`` 6 x ``n_joints``."""
    frames = {"part": part_frame, "tool": tool_frame}
    return [_output_spec(RELATIVE_OUTPUT_MESSAGES[topic], frames, n_joints) for topic in topics]


def _output_spec(message: OutputMessage, frames: dict[str, str],
                 n_joints: int) -> tuple[str, type, Any, str]:
    """``(topic, class, prototype, field)``: the prototype carries the frame ids (``frames``:
    role -> frame id) or, for the Jacobian, the 6 x ``n_joints`` layout."""
    msg_type = _MESSAGE_CLASSES[message.type_name]
    if msg_type is Float64MultiArray:
        prototype = MatrixMessage(6, n_joints).msg
    else:
        prototype = msg_type()
        for key, frame_id in message.frames(frames).items():
            if key == "header":
                prototype.header.frame_id = frame_id
            else:
                setattr(prototype, key, frame_id)
    return message.topic, msg_type, prototype, message.field


# -- serialized messages (the optimisation of the module docstring) ------------------------

_STAMP = struct.Struct("<iI")


def _set_values(msg: Any, values: np.ndarray) -> None:
    """Write ``values`` into the float64 fields of ``msg`` in their CDR order."""
    if hasattr(msg, "pose"):  # PoseStamped: position xyz, orientation xyzw
        p, o = msg.pose.position, msg.pose.orientation
        p.x, p.y, p.z, o.x, o.y, o.z, o.w = (float(v) for v in values)
    elif any(hasattr(msg, f) for f in ("twist", "accel", "velocity")):  # linear, angular xyz
        body = next(getattr(msg, f) for f in ("twist", "accel", "velocity") if hasattr(msg, f))
        body.linear.x, body.linear.y, body.linear.z = (float(v) for v in values[:3])
        body.angular.x, body.angular.y, body.angular.z = (float(v) for v in values[3:])
    elif hasattr(msg, "data"):  # Float64MultiArray
        if len(msg.data) != len(values):
            raise ValueError(f"data holds {len(msg.data)} values, not {len(values)}")
        msg.data = [float(v) for v in values]
    else:
        raise TypeError(f"no float64 layout known for {type(msg).__name__}")


class SerializedOutputs:
    """Fixed-size messages serialized once into one buffer; stamps and numbers rewritten there.

    ``parts``: ``(publisher, prototype, n_values)`` for each message, with ``n_values`` the
    count of its float64 numbers (7 pose, 6 twist/accel, the length of a Float64MultiArray's
    ``data``) and the prototype's other fields (frame_id, layout) as they will stay. The
    prototypes are overwritten with sentinel values while their layout is found: pass
    objects that are not used elsewhere.

    Each message's numbers start 8-byte aligned in the buffer, so ``doubles`` (float64) and
    ``words`` (uint32) view the whole buffer: ``value_start(i)`` is the index in ``doubles``
    of message i's first number, ``stamp_words`` the indices in ``words`` of each
    ``header.stamp.sec`` (``nanosec`` follows). ``publish()`` hands every message to its
    publisher as ``bytes``, which rclpy passes to the middleware unchanged
    (``publish_raw``).
    """

    def __init__(self, parts: list[tuple[Any, Any, int]]) -> None:
        buffer = bytearray()
        self._parts: list[tuple[Any, int, int]] = []  # publisher, start, end (bytes)
        self._value_starts: list[tuple[int, int]] = []  # first double, count
        stamp_words = []
        for number, (publisher, prototype, n_values) in enumerate(parts):
            stamped = hasattr(prototype, "header")

            def serialize(values, sec, nanosec, prototype=prototype, stamped=stamped):
                _set_values(prototype, values)
                if stamped:
                    prototype.header.stamp.sec, prototype.header.stamp.nanosec = sec, nanosec
                return serialize_message(prototype)

            layout = locate_fields(serialize, n_values, number, stamped,
                                   type(prototype).__name__)
            # each message's numbers 8-byte aligned in the buffer
            start = len(buffer) + (-(len(buffer) + layout.values_at)) % 8
            buffer.extend(bytes(start - len(buffer)) + layout.data)
            self._parts.append((publisher, start, start + len(layout.data)))
            self._value_starts.append(((start + layout.values_at) // 8, n_values))
            if stamped:
                stamp_at = start + layout.stamp_at
                if stamp_at % 4:
                    raise ValueError("the stamp of a serialized prototype is not 4-byte aligned")
                stamp_words.append(stamp_at // 4)
        buffer.extend(bytes(-len(buffer) % 8))
        self._buffer = buffer
        self.doubles = np.frombuffer(buffer, dtype="<f8")
        self.words = np.frombuffer(buffer, dtype="<u4")
        self.stamp_words = np.array(stamp_words, dtype=np.intp)

    def value_start(self, index: int) -> int:
        """Index in ``doubles`` of the first number of the ``index``-th message."""
        return self._value_starts[index][0]

    def values(self, index: int) -> np.ndarray:
        """The float64 numbers of the ``index``-th message (a writable view)."""
        first, count = self._value_starts[index]
        return self.doubles[first : first + count]

    def set_stamp(self, sec: int, nanosec: int) -> None:
        """Write ``header.stamp`` of every message that has a header."""
        for word in self.stamp_words.tolist():
            _STAMP.pack_into(self._buffer, 4 * word, sec, nanosec)

    def serialized(self, index: int) -> bytes:
        """The ``index``-th message as :meth:`publish` would send it now."""
        _, start, end = self._parts[index]
        return bytes(self._buffer[start:end])

    def publish(self) -> None:
        """Publish every message (serialized) on its publisher."""
        view = memoryview(self._buffer)
        for publisher, start, end in self._parts:
            publisher.publish(bytes(view[start:end]))


def _deserialized(data: bytes) -> JointStateView:
    """A JointState in any encoding but little-endian CDR, through rclpy's message object."""
    msg = deserialize_message(data, JointState)
    as_array = np.asarray
    return JointStateView(msg.header.stamp.sec, msg.header.stamp.nanosec, list(msg.name),
                          as_array(msg.position, dtype=np.float64),
                          as_array(msg.velocity, dtype=np.float64),
                          as_array(msg.effort, dtype=np.float64))


def joint_state_reader() -> JointStateReader:
    """The nodes' reader of serialized JointStates (``streams/joint_state_cdr.py``); other
    encodings than little-endian CDR go through rclpy's ``deserialize_message``."""
    return JointStateReader(_deserialized)


@compiled
def pack_outputs(flat, source_index, doubles, target_index, rotation_at, quaternion_at,
                 words, stamp_words, sec, nanosec):  # pragma: no cover - numba or plain
    """Copy the evaluator's outputs into serialized messages; False if any is not finite.

    ``flat``: the evaluator's buffer; ``doubles[target_index[i]] = flat[source_index[i]]``;
    if ``quaternion_at >= 0``, the quaternion of the 3x3 rotation whose rows start at
    ``flat[rotation_at]``, ``flat[rotation_at + 4]``, ``flat[rotation_at + 8]`` (a 4x4 pose)
    goes to ``doubles[quaternion_at : quaternion_at + 4]``; ``words[stamp_words[i]]`` and the
    next word get ``sec`` (as int32) and ``nanosec``. Nothing is written unless every value
    of ``flat`` is finite.
    """
    total = 0.0
    for i in range(flat.shape[0]):
        total += flat[i]
    if not math.isfinite(total):  # NaN/inf, or a finite set whose sum overflows
        for i in range(flat.shape[0]):
            if not math.isfinite(flat[i]):
                return False
    for i in range(source_index.shape[0]):
        doubles[target_index[i]] = flat[source_index[i]]
    if quaternion_at >= 0:
        r = rotation_at
        x, y, z, w = quaternion_from_rotation(
            flat[r], flat[r + 1], flat[r + 2], flat[r + 4], flat[r + 5], flat[r + 6],
            flat[r + 8], flat[r + 9], flat[r + 10],
        )
        doubles[quaternion_at] = x
        doubles[quaternion_at + 1] = y
        doubles[quaternion_at + 2] = z
        doubles[quaternion_at + 3] = w
    sec_word = sec & 0xFFFFFFFF
    for i in range(stamp_words.shape[0]):
        words[stamp_words[i]] = sec_word
        words[stamp_words[i] + 1] = nanosec
    return True


@functools.cache
def prepare() -> None:
    """Compile (or load from numba's cache) the I/O kernels now, not at the first message."""
    index = np.zeros(1, dtype=np.intp)
    pack_outputs(np.zeros(16), index, np.zeros(4), index, 0, 0, np.zeros(2, dtype=np.uint32),
                 index, 1, 1)
    message = np.frombuffer(bytes(16), dtype=np.uint8)
    key = np.frombuffer(bytes(4), dtype=np.uint8)  # read-only, as the nodes' keys are
    read_known_joint_state(message, 0, 16, key, index, True, 1.0, np.zeros(1), np.zeros(1))
    quaternion_from_rotation(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


# -- message objects -----------------------------------------------------------------------


def stamp_to_ns(stamp: Any) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return stamp.sec * _NS_PER_S + stamp.nanosec


def quaternion_to_rotation(x: float, y: float, z: float, w: float) -> np.ndarray:
    """3x3 rotation matrix of a unit quaternion ``(x, y, z, w)``."""
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def fill_pose(msg: Any, pose: np.ndarray) -> None:
    """Write a 4x4 homogeneous transform (frame in base) into ``msg.pose`` (PoseStamped)."""
    position = msg.pose.position
    position.x, position.y, position.z = pose[:3, 3].tolist()
    orientation = msg.pose.orientation
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = pose[:3, :3].tolist()
    orientation.x, orientation.y, orientation.z, orientation.w = quaternion_from_rotation(
        r00, r01, r02, r10, r11, r12, r20, r21, r22)


class MatrixMessage:
    """A ``Float64MultiArray`` holding one fixed-shape matrix, row-major.

    ``layout.dim`` is ``[rows (size=rows, stride=rows*cols), cols (size=cols,
    stride=cols)]``, ``data_offset`` 0. ``msg.data`` is an ``array.array('d')`` whose memory
    is shared with ``self.view`` (a (rows, cols) numpy array), so ``write(m)`` updates the
    message in place.
    """

    def __init__(self, rows: int, cols: int) -> None:
        self.rows = rows
        self.cols = cols
        self.msg = Float64MultiArray()
        self.msg.layout.dim = [
            MultiArrayDimension(label=label, size=size, stride=stride)
            for label, size, stride in matrix_dimensions(rows, cols)
        ]
        self.msg.layout.data_offset = 0
        self.msg.data = array.array("d", bytes(8 * rows * cols))
        # the setter may copy: share memory with the array the message actually holds
        self._buffer = self.msg.data
        self.view = np.frombuffer(self._buffer, dtype=np.float64).reshape(rows, cols)

    def write(self, matrix: np.ndarray) -> Float64MultiArray:
        """Copy ``matrix`` (shape (rows, cols)) into the message; returns the message."""
        self.view[...] = matrix
        return self.msg


def matrix_from_multiarray(msg: Float64MultiArray) -> np.ndarray:
    """(rows, cols) array from a two-dimensional row-major ``Float64MultiArray``."""
    if len(msg.layout.dim) != 2:
        raise ValueError(f"expected 2 layout dims, got {len(msg.layout.dim)}")
    rows, cols = msg.layout.dim[0].size, msg.layout.dim[1].size
    offset = msg.layout.data_offset
    data = np.asarray(msg.data, dtype=np.float64)[offset : offset + rows * cols]
    return data.reshape(rows, cols).copy()


def pose_to_matrix(msg: Any) -> np.ndarray:
    """4x4 homogeneous transform of ``msg.pose`` (PoseStamped)."""
    out = np.eye(4)
    o = msg.pose.orientation
    out[:3, :3] = quaternion_to_rotation(o.x, o.y, o.z, o.w)
    p = msg.pose.position
    out[:3, 3] = (p.x, p.y, p.z)
    return out


def twist_to_array(msg: Any) -> np.ndarray:
    """6-vector (linear first) of ``msg.twist`` (TwistStamped)."""
    lin, ang = msg.twist.linear, msg.twist.angular
    return np.array([lin.x, lin.y, lin.z, ang.x, ang.y, ang.z])


def accel_to_array(msg: Any) -> np.ndarray:
    """6-vector (linear first) of ``msg.accel`` (AccelStamped)."""
    lin, ang = msg.accel.linear, msg.accel.angular
    return np.array([lin.x, lin.y, lin.z, ang.x, ang.y, ang.z])


# -- cooperative_servo: joint states in, commands in, joint commands out -------------------

COMMAND_OUT_TYPES = ("velocities", "trajectory")


def twist_command_from_message(msg: TwistStamped, part_frame: str, tool_frame: str
                               ) -> TwistCommand | Refusal:
    """A TwistStamped as a validated command (header.frame_id: part or tool frame)."""
    lin, ang = msg.twist.linear, msg.twist.angular
    return twist_command(stamp_to_ns(msg.header.stamp), msg.header.frame_id,
                         (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z), part_frame, tool_frame)


def pose_command_from_message(msg: PoseStamped, part_frame: str) -> PoseCommand | Refusal:
    """A PoseStamped ({T} in {S}, header.frame_id = part frame) as a validated target."""
    p, o = msg.pose.position, msg.pose.orientation
    return pose_command(stamp_to_ns(msg.header.stamp), msg.header.frame_id, (p.x, p.y, p.z),
                        (o.x, o.y, o.z, o.w), part_frame)


class JointStateSource:
    """One robot's joint_states for ``cooperative_servo``: a :class:`JointStatesIn` into a
    ``RobotStream`` (the nodes' validation; the servo uses only positions, so the estimator
    runs with accelerations off), plus when the latest accepted state arrived.

    ``take(data, now_ns)`` reads one serialized JointState; on success ``q`` holds the
    positions (model order, a copy) and ``last_arrival_ns`` the arrival time on the node's
    clock; returns the rejection or None (the stream counts both). ``live(now_ns,
    timeout_s)``: a state arrived within ``timeout_s`` (False before the first).
    """

    def __init__(self, robot: Any, max_abs_value: float, losses_from_stamps: bool) -> None:
        config = EstimatorConfig(acceleration_mode="zero", cutoff_hz=0.0, max_gap_s=0.5)
        self.stream = RobotStream(robot, config, max_abs_value, need_qd=False,
                                  need_qdd=False, losses_from_stamps=losses_from_stamps)
        self.input = JointStatesIn(self.stream)
        self.counter = self.stream.counter
        self.validator = self.stream.validator
        self.q: np.ndarray | None = None
        self.last_arrival_ns: int | None = None
        self.stale_events = 0

    def take(self, data: bytes, now_ns: Callable[[], int]) -> Rejection | None:
        """One serialized JointState; see the class docstring."""
        _, rejection = self.input.take_serialized(data, now_ns)
        if rejection is not None:
            return rejection
        self.q = self.stream.q.copy()
        self.last_arrival_ns = now_ns()
        return None

    def silence_s(self, now_ns: int, started_ns: int) -> float:
        """Seconds since the last accepted state (since ``started_ns`` before the first)."""
        last = started_ns if self.last_arrival_ns is None else self.last_arrival_ns
        return (now_ns - last) * 1e-9

    def live(self, now_ns: int, timeout_s: float) -> bool:
        """A state was accepted within the last ``timeout_s`` seconds."""
        return self.last_arrival_ns is not None and (
            now_ns - self.last_arrival_ns) <= timeout_s * 1e9


class CommandOutputs:
    """Both robots' command publishers (see the module docstring); ``published`` counts.

    ``robots`` (role -> robot) may be empty: the publishers are created at once, the
    messages by ``set_robots(robots)`` (again when a robot's description changes)."""

    def __init__(self, node, out_type: str, robots: dict, depth: int, period_s: float,
                 roles: Sequence[str] = ("tool", "part")) -> None:
        if out_type not in COMMAND_OUT_TYPES:
            raise ValueError(f"command_out_type must be one of {COMMAND_OUT_TYPES}")
        self.trajectory = out_type == "trajectory"
        self.period_s = period_s
        self.published = 0
        qos = output_qos(depth)
        self._publishers = {}
        for role in roles:
            if self.trajectory:
                self._publishers[role] = node.create_publisher(
                    JointTrajectory, f"{role}/joint_trajectory", qos)
            else:
                self._publishers[role] = node.create_publisher(
                    Float64MultiArray, f"{role}/commands", qos)
        self._parts = []  # (publisher, message, slice of the servo's joint vector)
        if robots:
            self.set_robots(robots)

    def set_robots(self, robots: dict) -> None:
        """The messages for ``robots`` (role -> robot, in the servo's joint order)."""
        parts = []
        start = 0
        for role, robot in robots.items():
            n = robot.n_joints
            joints = slice(start, start + n)
            start += n
            if self.trajectory:
                msg = JointTrajectory()
                msg.joint_names = list(robot.joint_names)
                point = JointTrajectoryPoint()
                sec, frac = divmod(self.period_s, 1.0)
                point.time_from_start.sec = int(sec)
                point.time_from_start.nanosec = round(frac * 1e9)
                msg.points = [point]
            else:
                msg = Float64MultiArray()
            parts.append((self._publishers[role], msg, joints))
        self._parts = parts

    def publish(self, step: ServoStep) -> None:
        """Publish ``step.qd`` (and, for trajectories, ``step.q + step.qd * period``)."""
        qd = step.qd.tolist()
        for publisher, msg, joints in self._parts:
            if self.trajectory:
                point = msg.points[0]
                point.velocities = qd[joints]
                ahead = step.q[joints] + step.qd[joints] * self.period_s
                point.positions = ahead.tolist()
            else:
                msg.data = qd[joints]
            publisher.publish(msg)
        self.published += 1

