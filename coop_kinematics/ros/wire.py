"""Serialized (CDR) messages on the hot path: outputs rewritten in place, JointState read in place.

Converting a message between rclpy's Python objects and C costs about as much as publishing
it, and for a JointState more than the kinematics (docs/benchmarks.md). The nodes therefore
subscribe ``joint_states`` serialized (``raw=True``) and publish serialized bytes; what
subscribers receive is the same CDR that ``rclpy.serialization.serialize_message`` makes
of the equivalent message object (test/test_wire.py checks byte equality).

What this module offers:

- ``SerializedOutputs(parts)``: fixed-size messages (PoseStamped, TwistStamped,
  AccelStamped, VelocityStamped, a Float64MultiArray of fixed shape) serialized once from
  prototypes into one buffer, with numpy views of their numbers and stamps; ``publish()``
  publishes each as ``bytes``. Where a prototype's numbers sit in its CDR is found by
  serializing it with sentinel values, not from a hand-written layout, so the offsets are
  whatever the installed type support writes.
- ``JointStateReader.read(data)``: a serialized ``sensor_msgs/JointState`` as a
  ``JointStateView`` (``stamp_sec``, ``stamp_nanosec``, ``name`` list, ``position`` /
  ``velocity`` / ``effort`` float64 arrays viewing ``data``, no copy). Little-endian CDR
  (what every ROS 2 middleware on x86 and ARM writes) is parsed here, with the name list
  decoded once and reused while the bytes repeat; any other encoding goes through
  ``rclpy.serialization.deserialize_message``. Bytes that are not a JointState raise
  ``MalformedMessageError``.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

__all__ = ["JointStateReader", "JointStateView", "MalformedMessageError", "SerializedOutputs"]

_CDR_LITTLE_ENDIAN = (b"\x00\x01",)  # CDR_LE, the plain XCDR1 encapsulation ROS 2 writes
_STAMP_SENTINEL = (0x5EC0_5EC0, 0x0BAD_F00D)  # sec, nanosec of the prototype while located
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


def _sentinels(count: int, seed: int) -> np.ndarray:
    """``count`` float64 values whose byte patterns occur nowhere else in a small message."""
    return np.pi * 1.0e5 + seed * 1.0e3 + np.arange(count) * 1.0e-3 + 2.0**-30


def _find_once(data: bytes, pattern: bytes, what: str) -> int:
    offset = data.find(pattern)
    if offset < 0 or data.find(pattern, offset + 1) >= 0:
        raise ValueError(f"cannot locate {what} in the serialized prototype")
    return offset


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
            sentinel = _sentinels(n_values, number)
            _set_values(prototype, sentinel)
            stamped = hasattr(prototype, "header")
            if stamped:
                stamp = prototype.header.stamp
                stamp.sec, stamp.nanosec = _STAMP_SENTINEL
            data = serialize_message(prototype)
            if data[:2] not in _CDR_LITTLE_ENDIAN:
                raise ValueError(f"serialized prototype is not little-endian CDR: {data[:4]!r}")
            values_at = _find_once(data, sentinel.astype("<f8").tobytes(), "the float64 values")
            start = len(buffer) + (-(len(buffer) + values_at)) % 8  # values 8-byte aligned
            buffer.extend(bytes(start - len(buffer)) + data)
            self._parts.append((publisher, start, start + len(data)))
            self._value_starts.append(((start + values_at) // 8, n_values))
            if stamped:
                stamp_at = start + _find_once(data, _STAMP.pack(*_STAMP_SENTINEL), "the stamp")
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


@dataclass
class JointStateView:
    """The fields of one JointState that the nodes read (arrays may view the input bytes)."""

    stamp_sec: int
    stamp_nanosec: int
    name: list[str]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class MalformedMessageError(ValueError):
    """Bytes that do not parse as a serialized sensor_msgs/JointState."""




class JointStateReader:
    """Parse serialized JointState messages (see the module docstring)."""

    def __init__(self) -> None:
        self._names_bytes = b""
        self._names: list[str] = []
        self.names_bytes = b""  # the CDR name sequence of the last message read (b"" if none)

    def read(self, data: bytes) -> JointStateView:
        """The JointState in ``data``; raises :class:`MalformedMessageError` if it is none."""
        self.names_bytes = b""
        try:
            if data[:2] in _CDR_LITTLE_ENDIAN:
                view = self._read_little_endian(data)
                self.names_bytes = self._names_bytes
                return view
            msg = deserialize_message(data, JointState)
        except MalformedMessageError:
            raise
        except struct.error as exc:
            raise MalformedMessageError(
                f"not a serialized JointState: its {len(data)} bytes end inside a field"
            ) from exc
        except Exception as exc:  # UnicodeDecodeError, rclpy's errors
            raise MalformedMessageError(f"not a serialized JointState ({exc})") from exc
        as_array = np.asarray
        return JointStateView(msg.header.stamp.sec, msg.header.stamp.nanosec, list(msg.name),
                              as_array(msg.position, dtype=np.float64),
                              as_array(msg.velocity, dtype=np.float64),
                              as_array(msg.effort, dtype=np.float64))

    def _read_little_endian(self, data: bytes) -> JointStateView:
        # CDR aligns each primitive to its size, counted from the end of the 4-byte
        # encapsulation header: offsets below are absolute, so alignment is (pos - 4).
        sec, nanosec = _STAMP.unpack_from(data, 4)
        (frame_len,) = _U32.unpack_from(data, 12)
        pos = 16 + frame_len
        pos += -(pos - 4) % 4
        cached = self._names_bytes
        if cached and data[pos : pos + len(cached)] == cached:
            names = self._names
            pos += len(cached)
        else:
            names, end = self._read_names(data, pos)
            self._names_bytes, self._names = data[pos:end], names
            pos = end
        arrays = []
        for _ in range(3):  # position, velocity, effort
            pos += -(pos - 4) % 4
            (count,) = _U32.unpack_from(data, pos)
            pos += 4
            if count:
                pos += -(pos - 4) % 8
            if pos + 8 * count > len(data):
                raise MalformedMessageError(
                    f"a float64 sequence of {count} runs past the message end"
                )
            arrays.append(np.frombuffer(data, dtype="<f8", count=count, offset=pos))
            pos += 8 * count
        return JointStateView(sec, nanosec, names, arrays[0], arrays[1], arrays[2])

    @staticmethod
    def _read_names(data: bytes, pos: int) -> tuple[list[str], int]:
        (count,) = _U32.unpack_from(data, pos)
        pos += 4
        if count > len(data):
            raise MalformedMessageError(f"{count} joint names cannot fit in {len(data)} bytes")
        names = []
        for _ in range(count):
            pos += -(pos - 4) % 4
            (length,) = _U32.unpack_from(data, pos)
            pos += 4
            end = pos + length
            if length == 0 or end > len(data) or data[end - 1] != 0:
                raise MalformedMessageError("a joint name is not a terminated string")
            names.append(data[pos : end - 1].decode("utf-8"))
            pos = end
        return names, pos
