"""Serialized ``sensor_msgs/JointState`` (CDR) read without message objects: the one reader.

The nodes take JointState serialized (``raw=True`` subscriptions: ``coop_kinematics/ros/outputs.py``
says why, with the numbers) and analyze_bag reads the same bytes from recordings
(``coop_kinematics/analysis/pipeline.py``). Both read them here, so the two take and refuse
exactly the same bytes by construction. This module imports no ROS: the reader of other
encodings is given by the caller (rclpy's ``deserialize_message`` in the nodes, rosbags'
in analyze_bag).

- :class:`JointStateReader` (one message, general): little-endian CDR parsed field by field,
  each primitive aligned to its size counted from the end of the 4-byte encapsulation
  header; a name must be a NUL-terminated string; a float64 sequence must fit in the
  bytes. A name list equal to the previous message's is not decoded again. Any other
  encoding goes to the caller's reader. Bytes that are not a JointState raise
  :class:`MalformedJointStateError` (the streams' ``malformed`` rejection).
- :func:`read_known_joint_state` (compiled): a message whose name list is one already
  matched (``names_key``: compared string by string, not byte by byte, since the padding
  between strings is whatever the writer's buffer held), its stamp and the model joints'
  positions and velocities gathered straight into model order. Anything else returns
  ``READ_OTHER``, and the caller reads the message with :class:`JointStateReader`, whose
  validator says what is wrong with it.
- :func:`gather_known` (compiled): :func:`read_known_joint_state` over a batch of messages
  laid end to end in one buffer (a recording's chunk), for two robots.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from coop_kinematics.jit import compiled

__all__ = [
    "READ_OK",
    "READ_OTHER",
    "JointStateReader",
    "JointStateView",
    "MalformedJointStateError",
    "gather_known",
    "names_key",
    "read_known_joint_state",
]

CDR_LITTLE_ENDIAN = b"\x00\x01"  # CDR_LE, the plain XCDR1 encapsulation ROS 2 writes
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
READ_OK, READ_OTHER = 0, 1


@dataclass
class JointStateView:
    """The fields of one JointState that are read (arrays may view the input bytes)."""

    stamp_sec: int
    stamp_nanosec: int
    name: list[str]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class MalformedJointStateError(ValueError):
    """Bytes that do not parse as a serialized sensor_msgs/JointState (one line)."""


class JointStateReader:
    """One serialized JointState at a time (see the module docstring).

    ``other_encoding(data)``: the caller's reader of any encoding but little-endian CDR,
    returning a :class:`JointStateView`; its exceptions become
    :class:`MalformedJointStateError`. ``names_bytes`` after :meth:`read`: the CDR name
    sequence of that message (``b""`` if it was not little endian), a key for
    :func:`read_known_joint_state`.

    Example:
        >>> from coop_kinematics.testing.recordings import joint_state_cdr
        >>> reader = JointStateReader(lambda data: None)
        >>> view = reader.read(joint_state_cdr(1_500_000_000, ["a", "b"], [0.5, 1.0], [0.0, 2.0]))
        >>> view.stamp_sec, view.stamp_nanosec, view.name, view.position.tolist()
        (1, 500000000, ['a', 'b'], [0.5, 1.0])
        >>> reader.names_bytes == names_key(["a", "b"]).tobytes()
        True
    """

    def __init__(self, other_encoding: Callable[[bytes], JointStateView]) -> None:
        self._other_encoding = other_encoding
        self._names_bytes = b""
        self._names: list[str] = []
        self.names_bytes = b""

    def read(self, data: bytes) -> JointStateView:
        """The JointState in ``data``; raises :class:`MalformedJointStateError` if it is none."""
        self.names_bytes = b""
        try:
            if data[:2] == CDR_LITTLE_ENDIAN:
                view = self._read_little_endian(data)
                self.names_bytes = self._names_bytes
                return view
            return self._other_encoding(data)
        except MalformedJointStateError:
            raise
        except struct.error as exc:
            raise MalformedJointStateError(
                f"not a serialized JointState: its {len(data)} bytes end inside a field"
            ) from exc
        except Exception as exc:  # UnicodeDecodeError, the other reader's errors
            raise MalformedJointStateError(f"not a serialized JointState ({exc})") from exc

    def _read_little_endian(self, data: bytes) -> JointStateView:
        # offsets below are absolute; CDR alignment counts from the end of the header: (pos - 4)
        sec, nanosec = _STAMP.unpack_from(data, 4)
        (frame_len,) = _U32.unpack_from(data, 12)
        pos = 16 + frame_len
        pos += -(pos - 4) % 4
        cached = self._names_bytes
        if cached and data[pos : pos + len(cached)] == cached:
            names = self._names
            pos += len(cached)
        else:
            names, end = _read_names(data, pos)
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
                raise MalformedJointStateError(
                    f"a float64 sequence of {count} runs past the message end"
                )
            arrays.append(np.frombuffer(data, dtype="<f8", count=count, offset=pos))
            pos += 8 * count
        return JointStateView(sec, nanosec, names, arrays[0], arrays[1], arrays[2])


def _read_names(data: bytes, pos: int) -> tuple[list[str], int]:
    (count,) = _U32.unpack_from(data, pos)
    pos += 4
    if count > len(data):
        raise MalformedJointStateError(f"{count} joint names cannot fit in {len(data)} bytes")
    names = []
    for _ in range(count):
        pos += -(pos - 4) % 4
        (length,) = _U32.unpack_from(data, pos)
        pos += 4
        end = pos + length
        if length == 0 or end > len(data) or data[end - 1] != 0:
            raise MalformedJointStateError("a joint name is not a terminated string")
        names.append(data[pos : end - 1].decode("utf-8"))
        pos = end
    return names, pos


def names_key(names: Sequence[str]) -> np.ndarray:
    """A name list as CDR writes it (uint8: the count, then each string's length with its
    NUL and its bytes, 4-aligned, zero padding), the key of :func:`read_known_joint_state`.
    The key :class:`JointStateReader` leaves in ``names_bytes`` is the same list with the
    writer's padding bytes, and compares the same."""
    out = bytearray(_U32.pack(len(names)))
    for name in names:
        out += bytes(-len(out) % 4)
        encoded = name.encode("utf-8") + b"\x00"
        out += _U32.pack(len(encoded)) + encoded
    return np.frombuffer(bytes(out), dtype=np.uint8).copy()


@compiled
def _u32(data, pos):  # pragma: no cover - numba or plain
    """The little-endian uint32 at byte ``pos`` of a uint8 array, as int64."""
    return (np.int64(data[pos]) | (np.int64(data[pos + 1]) << 8)
            | (np.int64(data[pos + 2]) << 16) | (np.int64(data[pos + 3]) << 24))


@compiled
def _same_names(data, at, end, key):  # pragma: no cover - numba or plain
    """True if the string sequence at byte ``at`` (4-aligned in its message) of ``data``,
    before ``end``, is the one in ``key``: compared field by field (the count, each
    length, its characters and NUL), never the padding, which differs between messages of
    one publisher. Both start 4-aligned, so their padding sits at the same offsets."""
    size = key.shape[0]
    if size < 4 or at + size > end or _u32(data, at) != _u32(key, 0):
        return False
    k = 4
    for _ in range(_u32(key, 0)):
        k += (4 - k % 4) % 4
        length = _u32(key, k)
        for i in range(k, k + 4 + length):  # the length field, the characters, the NUL
            if data[at + i] != key[i]:
                return False
        k += 4 + length
    return True


@compiled
def _float64_sequence(data, start, pos, end):  # pragma: no cover - numba or plain
    """(count, byte offset of the values, position after) of the float64 sequence whose
    count is at the next 4-aligned ``pos`` (relative to the message at ``start``); count -1
    if it runs past ``end``."""
    size = end - start
    pos += (4 - (pos - 4) % 4) % 4
    if pos + 4 > size:
        return -1, 0, pos
    count = _u32(data, start + pos)
    pos += 4
    if count:
        pos += (8 - (pos - 4) % 8) % 8
    if count > size or pos + 8 * count > size:
        return -1, 0, pos
    return count, start + pos, pos + 8 * count


@compiled
def read_known_joint_state(data, start, end, key, index, check_values, max_sq, q_out,
                           qd_out):  # pragma: no cover - numba or plain
    """The serialized JointState ``data[start:end]`` whose name list is ``key``, into
    model order.

    ``data``: uint8 (CDR, little endian: encapsulation ``00 01``); ``key``: a name list
    (:func:`names_key`, or ``names_bytes`` of :class:`JointStateReader`) for which
    ``index`` (model joint -> message position) is known and valid; an empty key matches
    nothing. Fills ``q_out`` and ``qd_out`` (qd only if the message has velocities) and
    returns ``(READ_OK, sec, nanosec, has_velocity)`` when the message is exactly such a
    well formed JointState and, if ``check_values``, every model value is finite with
    ``sum(values**2) <= max_sq``; anything else (other encoding or names, other lengths,
    a value out of range, too few bytes) returns ``READ_OTHER``, and the caller reads the
    message the general way, which says what is wrong. Alignment counts from the end of
    the 4-byte encapsulation.
    """
    size = end - start
    if size < 16 or data[start] != 0 or data[start + 1] != 1:
        return READ_OTHER, 0, 0, False
    sec = _u32(data, start + 4)
    if sec >= 2147483648:
        sec -= 4294967296
    nanosec = _u32(data, start + 8)
    pos = 16 + _u32(data, start + 12)
    pos += (4 - (pos - 4) % 4) % 4
    if not _same_names(data, start + pos, end, key):
        return READ_OTHER, 0, 0, False
    pos += key.shape[0]
    n_names = _u32(key, 0)
    n_pos, at_pos, pos = _float64_sequence(data, start, pos, end)
    n_vel, at_vel, pos = _float64_sequence(data, start, pos, end)
    n_eff, _, pos = _float64_sequence(data, start, pos, end)
    if n_pos < 0 or n_vel < 0 or n_eff < 0:
        return READ_OTHER, 0, 0, False
    has_velocity = n_vel != 0
    if n_pos != n_names or (has_velocity and n_vel != n_names):
        return READ_OTHER, 0, 0, False
    total = 0.0
    positions = data[at_pos : at_pos + 8 * n_names].view(np.float64)
    for i in range(index.shape[0]):
        value = positions[index[i]]
        q_out[i] = value
        total += value * value
    if has_velocity:
        velocities = data[at_vel : at_vel + 8 * n_names].view(np.float64)
        total_qd = 0.0
        for i in range(index.shape[0]):
            value = velocities[index[i]]
            qd_out[i] = value
            total_qd += value * value
        if check_values and not total_qd <= max_sq:
            return READ_OTHER, 0, 0, False
    if check_values and not total <= max_sq:
        return READ_OTHER, 0, 0, False
    return READ_OK, sec, nanosec, has_velocity


@compiled
def _gather_batch(blob, starts, ends, roles, key0, key1, index0, index1, stamps, known,
                  has_velocity, q, qd):  # pragma: no cover - numba or plain
    for i in range(starts.shape[0]):
        start = starts[i]
        end = ends[i]
        if end - start >= 16:
            sec = _u32(blob, start + 4)
            if sec >= 2147483648:
                sec -= 4294967296
            stamps[i] = sec * 1000000000 + _u32(blob, start + 8)
        if roles[i] == 0:
            status, _, _, velocity = read_known_joint_state(
                blob, start, end, key0, index0, False, 0.0, q[i], qd[i])
        else:
            status, _, _, velocity = read_known_joint_state(
                blob, start, end, key1, index1, False, 0.0, q[i], qd[i])
        known[i] = status == READ_OK
        has_velocity[i] = status == READ_OK and velocity


def gather_known(blob: np.ndarray, starts: np.ndarray, ends: np.ndarray, roles: np.ndarray,
                 keys: tuple[np.ndarray, np.ndarray], indices: tuple[np.ndarray, np.ndarray],
                 n_max: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Messages ``blob[starts[i]:ends[i]]`` (uint8) of robot ``roles[i]`` (0/1) read in one
    compiled pass.

    ``keys[r]`` (:func:`names_key`; empty: none known yet) and ``indices[r]`` (model joint
    -> position in that name list) per robot. Returns ``(stamps_ns, known, has_velocity, q,
    qd)``: ``stamps_ns[i]`` the header stamp (for every message of at least 16 bytes);
    ``known[i]`` True when message i was read here (:func:`read_known_joint_state`, values
    not checked: the stream validates them), then ``q[i, :n]`` / ``qd[i, :n]``
    (``has_velocity[i]``) in model order.
    """
    count = starts.shape[0]
    stamps = np.zeros(count, dtype=np.int64)
    known = np.zeros(count, dtype=np.bool_)
    has_velocity = np.zeros(count, dtype=np.bool_)
    q = np.zeros((count, n_max))
    qd = np.zeros((count, n_max))
    _gather_batch(blob, starts, ends, roles, keys[0], keys[1], indices[0], indices[1],
                  stamps, known, has_velocity, q, qd)
    return stamps, known, has_velocity, q, qd
