"""Fixed-size messages serialized once, their numbers and stamps rewritten in place (ROS-free).

The nodes' outputs (``coop_kinematics/ros/outputs.py`` says why they publish serialized
bytes, with the numbers):

- ``SerializedOutputs(parts, serialize)``: the messages serialized once by the caller's
  serializer (rclpy's in the nodes) from prototypes into one buffer; where their numbers and
  stamps sit is found by serializing sentinels (``locate_fields`` of
  ``coop_kinematics/output_messages.py``, the same code analyze_bag runs over rosbags'
  serializer), not written by hand; ``publish()`` hands each message's bytes to its
  publisher.
- ``pack_outputs`` (compiled): a kinematics row's numbers (a 4x4 pose as position and
  quaternion) and a stamp written into that buffer, nothing written when a value is not
  finite; ``prepare()`` compiles it (and the JointState reader's kernel) at start.
"""

from __future__ import annotations

import functools
import math
import struct
from collections.abc import Callable
from typing import Any

import numpy as np

from coop_kinematics.jit import compiled
from coop_kinematics.output_messages import locate_fields
from coop_kinematics.rotation import quaternion_from_rotation
from coop_kinematics.streams.joint_state_cdr import read_known_joint_state

__all__ = ["SerializedOutputs", "pack_outputs", "prepare"]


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

    ``serialize``: the message serializer (rclpy's ``serialize_message`` in the nodes).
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

    def __init__(self, parts: list[tuple[Any, Any, int]],
                 serialize: Callable[[Any], bytes]) -> None:
        buffer = bytearray()
        self._parts: list[tuple[Any, int, int]] = []  # publisher, start, end (bytes)
        self._value_starts: list[tuple[int, int]] = []  # first double, count
        stamp_words = []
        for number, (publisher, prototype, n_values) in enumerate(parts):
            stamped = hasattr(prototype, "header")

            def sentinel_message(values, sec, nanosec, prototype=prototype, stamped=stamped):
                _set_values(prototype, values)
                if stamped:
                    prototype.header.stamp.sec, prototype.header.stamp.nanosec = sec, nanosec
                return serialize(prototype)

            layout = locate_fields(sentinel_message, n_values, number, stamped,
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
    message = np.frombuffer(bytes(16), dtype=np.uint8)  # the intake's compiled reader too
    key = np.frombuffer(bytes(4), dtype=np.uint8)  # read-only, as the nodes' keys are
    read_known_joint_state(message, 0, 16, key, index, True, 1.0, np.zeros(1), np.zeros(1))
    quaternion_from_rotation(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
