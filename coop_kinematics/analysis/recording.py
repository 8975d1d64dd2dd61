"""Open a recording, check it holds two robots' joint states, and stream their messages.

``open_recording(path, tool_topic, part_topic)`` -> :class:`Recording`, or
:class:`RecordingError` (one line naming the file and the problem; ``analyze_bag`` exits 2)
for: a missing path, something that is not a recording, a topic that is not in it, a topic
whose type is not ``sensor_msgs/msg/JointState``, the same topic for both robots, or a
topic without any message (only one robot recorded).

Accepted: a rosbag2 directory (``metadata.yaml``; sqlite3 or MCAP storage), a single
``.mcap`` or ``.db3`` file, a ROS 1 ``.bag`` (its messages converted to CDR by rosbags, as
the node would receive them from a ROS 2 bridge). Bags are read with ``rosbags`` (pure
Python, no ROS install; message definitions of ``Stores.ROS2_JAZZY``).

``Recording.messages()`` yields ``(role, log_ns, cdr_bytes)`` (role 0 tool, 1 part) in log
time order, the serialized JointStates exactly as recorded. Damage does not stop it:

- a chunk or page the library cannot read (checksum mismatch, bad compression, a
  malformed database page) is skipped: the reader resumes at the next readable time,
  searched forward from the last message read (1 ms, then 4x longer steps);
- an MCAP file without its summary and footer (a recorder that was killed: rosbags refuses
  to open it) is read by a linear scan of its data section up to the first incomplete
  record (:func:`_scan_mcap`), chunks checked against their CRC;
- fewer messages than the recording's index lists are reported too.

Each such event is a line in ``Recording.problems``; ``analyze_bag`` prints them, writes
them to the summary and exits 3 (a partial result).
"""

from __future__ import annotations

import functools
import sqlite3
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from coop_kinematics.analysis import mcap_chunks
from coop_kinematics.analysis.mcap_chunks import ChunkPiece, Piece
from coop_kinematics.streams.joint_state_cdr import JointStateReader, JointStateView

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = ["JOINT_STATE", "Recording", "RecordingError", "jazzy_typestore", "joint_state_cdr",
           "joint_state_reader", "open_recording"]

JOINT_STATE = "sensor_msgs/msg/JointState"
_MCAP_MAGIC = b"\x89MCAP0\r\n"
_SQLITE_MAGIC = b"SQLite format 3\x00"
_ROS1_MAGIC = b"#ROSBAG V2.0"
_FIRST_STEP_NS = 1_000_000


@functools.cache
def jazzy_typestore() -> Typestore:
    """rosbags' type store of ROS 2 Jazzy (``Stores.ROS2_JAZZY``, not ``LATEST``): the
    message definitions of the distribution the package targets."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def joint_state_reader() -> JointStateReader:
    """analyze_bag's reader of recorded JointState bytes: the nodes' reader
    (``coop_kinematics/streams/joint_state_cdr.py``), other encodings than little-endian CDR
    through rosbags' deserializer."""
    return JointStateReader(_deserialized)


def _deserialized(data: bytes) -> JointStateView:
    msg = jazzy_typestore().deserialize_cdr(bytes(data), JOINT_STATE)
    stamp = msg.header.stamp
    return JointStateView(int(stamp.sec), int(stamp.nanosec), list(msg.name),
                          np.asarray(msg.position, dtype=np.float64),
                          np.asarray(msg.velocity, dtype=np.float64),
                          np.asarray(msg.effort, dtype=np.float64))


def joint_state_cdr(stamp_ns: int, names, position, velocity=(), effort=(), store=None
                    ) -> bytes:
    """A ``sensor_msgs/JointState`` serialized by rosbags (CDR, little endian): what
    ``ros2 bag record`` stores and the node receives."""
    store = store or jazzy_typestore()
    types = store.types
    msg = types[JOINT_STATE](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](
                sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000)),
            frame_id=""),
        name=list(names),
        position=np.asarray(position, dtype=np.float64),
        velocity=np.asarray(velocity, dtype=np.float64),
        effort=np.asarray(effort, dtype=np.float64),
    )
    return bytes(store.serialize_cdr(msg, JOINT_STATE))


class RecordingError(Exception):
    """A recording that cannot be analysed; ``str(error)`` is one line naming the file."""


@dataclass
class Recording:
    """An opened, checked recording (see the module docstring)."""

    path: Path
    kind: str
    topics: dict[str, str]
    tool_topic: str
    part_topic: str
    index_counts: dict[str, int | None]
    start_ns: int | None
    end_ns: int | None
    problems: list[str] = field(default_factory=list)
    read_counts: list[int] = field(default_factory=lambda: [0, 0])
    _reader: object = None
    _connections: list = field(default_factory=list)
    _roles: dict[int, int] = field(default_factory=dict)
    _ros1: bool = False
    _scan: bool = False
    _store: object = None

    def messages(self) -> Iterator[tuple[int, int, bytes]]:
        """``(role, log_ns, cdr)`` of both robots' topics in log-time order."""
        for piece in self._pieces():
            if isinstance(piece, ChunkPiece):
                yield from zip(piece.roles.tolist(), piece.logs.tolist(), piece.payloads(),
                               strict=True)
            else:
                logs, roles, payloads = piece
                yield from zip(roles, logs, payloads, strict=True)

    def batches(self, size: int) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray, bytes]]:
        """The messages of :meth:`messages`, in the same order, ``size`` at a time (the last
        batch may hold fewer): ``(roles, log_ns, ends, blob)``, message i of a batch being
        ``blob[ends[i-1]:ends[i]]`` (``ends[-1]`` taken as 0) of robot ``roles[i]`` (uint8,
        0 tool, 1 part) logged at ``log_ns[i]`` (int64)."""
        pending: list[tuple[Any, int]] = []  # pieces not yet batched, and where in each
        waiting = 0

        def batch(count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, bytes]:
            nonlocal waiting
            logs, roles, sizes, parts = [], [], [], []
            taken = 0
            while taken < count:
                piece, at = pending[0]
                stop = min(len(piece) if isinstance(piece, ChunkPiece) else len(piece[0]),
                           at + count - taken)
                if isinstance(piece, ChunkPiece):
                    logs.append(piece.logs[at:stop])
                    roles.append(piece.roles[at:stop])
                    sizes.append(piece.ends[at:stop] - piece.starts[at:stop])
                else:
                    logs.append(np.array(piece[0][at:stop], dtype=np.int64))
                    roles.append(np.array(piece[1][at:stop], dtype=np.int64))
                    sizes.append(np.fromiter(map(len, piece[2][at:stop]), dtype=np.int64,
                                             count=stop - at))
                parts.append((piece, at, stop))
                taken += stop - at
                if stop == (len(piece) if isinstance(piece, ChunkPiece) else len(piece[0])):
                    pending.pop(0)
                else:
                    pending[0] = (piece, stop)
            waiting -= count
            ends = np.cumsum(np.concatenate(sizes))
            blob = np.empty(int(ends[-1]) if count else 0, dtype=np.uint8)
            position = 0
            for piece, at, stop in parts:
                if isinstance(piece, ChunkPiece):
                    position = piece.copy_payloads(at, stop, blob, position)
                else:
                    for payload in piece[2][at:stop]:
                        blob[position:position + len(payload)] = np.frombuffer(payload,
                                                                                np.uint8)
                        position += len(payload)
            return (np.concatenate(roles).astype(np.uint8), np.concatenate(logs), ends,
                    blob.tobytes())

        for piece in self._pieces():
            pending.append((piece, 0))
            waiting += len(piece) if isinstance(piece, ChunkPiece) else len(piece[0])
            while waiting >= size:
                yield batch(size)
        if waiting:
            yield batch(waiting)

    def _pieces(self) -> Iterator[Piece | ChunkPiece]:
        """The messages a few at a time, as ``(log times, roles, payloads)`` lists or a
        chunk's :class:`~.mcap_chunks.ChunkPiece`; the messages the index lists but that
        could not be read are noted at the end."""
        source = self._scan_pieces() if self._scan else self._library_pieces()
        yield from source
        counts = self.read_counts
        for role, topic in enumerate((self.tool_topic, self.part_topic)):
            listed = self.index_counts.get(topic)
            if listed is not None and counts[role] < listed:
                self.problems.append(
                    f"{self.path}: {listed - counts[role]} of the {listed} messages the "
                    f"recording lists for {topic} could not be read"
                )

    def close(self) -> None:
        """Close the underlying reader."""
        reader, self._reader = self._reader, None
        if reader is not None:
            reader.close()

    # -- rosbags ---------------------------------------------------------------------

    def _source(self, reader, start: int | None) -> Iterator[Piece | ChunkPiece]:
        """rosbags' ``reader.messages`` from ``start`` on, as pieces, each in log-time
        order: a chunk at a time for MCAP storage (:mod:`.mcap_chunks`, the same messages
        in the same order), otherwise message by message."""
        if not self._ros1 and mcap_chunks.supports(reader):
            yield from mcap_chunks.storage_pieces(reader, self._connections, self._roles, start)
            return
        roles = self._roles
        convert = self._ros1_to_cdr if self._ros1 else None
        for connection, log_ns, raw in reader.messages(connections=self._connections,
                                                       start=start):
            yield [log_ns], [roles[connection.id]], [convert(raw) if convert else raw]

    def _library_pieces(self) -> Iterator[Piece | ChunkPiece]:
        reader = self._reader.readers[0]
        counts = self.read_counts
        start: int | None = None
        last: int | None = None
        while True:
            try:
                for piece in self._source(reader, start):
                    if isinstance(piece, ChunkPiece):
                        if not len(piece):
                            continue
                        if last is not None and piece.logs[0] < last:
                            piece = piece.select(piece.logs >= last)  # (in log-time order)
                            if not len(piece):
                                continue
                        last = int(piece.logs[-1])
                        tool = int(np.count_nonzero(piece.roles == 0))
                        counts[0] += tool
                        counts[1] += len(piece) - tool
                        yield piece
                        continue
                    logs, roles, payloads = piece
                    if not logs:
                        continue
                    if last is not None and logs[0] < last:  # (a piece is in log-time order)
                        kept = []  # re-read after a resume: what is older than the last
                        for k, log_ns in enumerate(logs):
                            if last is None or log_ns >= last:
                                kept.append(k)
                                last = log_ns
                        logs = [logs[k] for k in kept]
                        roles = [roles[k] for k in kept]
                        payloads = [payloads[k] for k in kept]
                        if not logs:
                            continue
                    last = logs[-1]
                    tool = roles.count(0)
                    counts[0] += tool
                    counts[1] += len(roles) - tool
                    yield logs, roles, payloads
                return
            except Exception as exc:  # any reader failure is a skipped part
                problem = _one_line(exc)
            origin = last if last is not None else (self.start_ns or 0)
            resume = self._next_readable(reader, origin)
            if resume is None:
                self.problems.append(
                    f"{self.path}: unreadable from {self._when(origin)} to the end "
                    f"({problem}); analysed up to there"
                )
                return
            self.problems.append(
                f"{self.path}: unreadable from {self._when(origin)} to {self._when(resume)} "
                f"({problem}); skipped"
            )
            start = resume
            last = None

    def _ros1_to_cdr(self, raw: bytes) -> bytes:
        """A ROS 1 JointState as the CDR of the ROS 2 one (the header's seq dropped), as a
        ROS 1 -> ROS 2 bridge delivers it."""
        msg = self._reader.deserialize(raw, JOINT_STATE)
        stamp = msg.header.stamp
        return joint_state_cdr(stamp.sec * 1_000_000_000 + stamp.nanosec, msg.name,
                               msg.position, msg.velocity, msg.effort, store=self._store)

    def _when(self, log_ns: int) -> str:
        """A log time as seconds after the recording's start (and absolute)."""
        if self.start_ns is None:
            return f"log time {_seconds(log_ns)}"
        return f"{_seconds(log_ns - self.start_ns)} (log time {_seconds(log_ns)})"

    def _next_readable(self, reader, origin: int) -> int | None:
        """The first log time after ``origin`` from which messages read again, or None."""
        step = _FIRST_STEP_NS
        end = self.end_ns if self.end_ns is not None else origin
        while origin + step <= end + _FIRST_STEP_NS:
            start = origin + step
            try:
                for _, log_ns, _ in reader.messages(connections=self._connections,
                                                    start=start):
                    return max(start, log_ns)
                return None
            except Exception:  # still inside the damaged part
                step *= 4
        return None

    # -- MCAP without a summary ------------------------------------------------------

    def _scan_pieces(self) -> Iterator[Piece]:
        roles = self._roles
        counts = self.read_counts
        for channel, log_ns, data in _scan_mcap(self.path, self.problems, roles):
            role = roles[channel]
            counts[role] += 1
            yield [log_ns], [role], [data]


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _seconds(ns: int) -> str:
    return f"{ns * 1e-9:.6f} s"


def _kind_of_file(path: Path) -> str | None:
    with path.open("rb") as stream:
        head = stream.read(16)
    if head.startswith(_MCAP_MAGIC):
        return "mcap"
    if head.startswith(_SQLITE_MAGIC):
        return "sqlite3"
    if head.startswith(_ROS1_MAGIC):
        return "ros1"
    return None


def open_recording(path: Path | str, tool_topic: str, part_topic: str) -> Recording:
    """Open and check ``path`` (see the module docstring); raises :class:`RecordingError`."""
    path = Path(path)
    if not path.exists():
        raise RecordingError(f"{path}: no such file or directory")
    if tool_topic == part_topic:
        raise RecordingError(f"{path}: the tool and the part topic are both {tool_topic!r}")
    if path.is_dir():
        if not (path / "metadata.yaml").is_file():
            raise RecordingError(f"{path}: not a recording (a directory without metadata.yaml)")
        kind = "rosbag2 directory"
        ros1 = False
    else:
        file_kind = _kind_of_file(path)
        if file_kind is None:
            raise RecordingError(
                f"{path}: not a recording (neither MCAP, sqlite3 nor a ROS 1 bag)"
            )
        kind = {"mcap": "MCAP file", "sqlite3": "sqlite3 (.db3) file",
                "ros1": "ROS 1 bag"}[file_kind]
        ros1 = file_kind == "ros1"
        if ros1 and path.suffix != ".bag":
            raise RecordingError(f"{path}: a ROS 1 bag must be named *.bag to be read")
        if file_kind == "mcap" and path.suffix != ".mcap":
            raise RecordingError(f"{path}: an MCAP file must be named *.mcap to be read")
        if file_kind == "sqlite3" and path.suffix != ".db3":
            raise RecordingError(f"{path}: a sqlite3 bag file must be named *.db3 to be read")
    from rosbags.highlevel import AnyReader

    store = jazzy_typestore()
    reader = AnyReader([path], default_typestore=store)
    try:
        reader.open()
    except Exception as exc:  # rosbags' errors for files it refuses
        if kind == "MCAP file" and _has_mcap_data(path):
            return _open_scanned(path, tool_topic, part_topic, _one_line(exc))
        if isinstance(exc, sqlite3.DatabaseError) or "database" in str(exc).lower():
            raise RecordingError(f"{path}: not a readable bag database ({_one_line(exc)})") from exc
        raise RecordingError(f"{path}: not a readable recording ({_one_line(exc)})") from exc
    try:
        topics = {c.topic: c.msgtype for c in reader.connections}
        _check_topics(path, topics, tool_topic, part_topic)
        counts: dict[str, int | None] = {tool_topic: 0, part_topic: 0}
        for connection in reader.connections:
            if connection.topic in counts:
                counts[connection.topic] += connection.msgcount
        _check_counts(path, counts)
        roles = {}
        connections = []
        for connection in reader.connections:
            if connection.topic in (tool_topic, part_topic):
                roles[connection.id] = 0 if connection.topic == tool_topic else 1
                connections.append(connection)
        try:
            start, end = reader.start_time, reader.end_time
        except Exception:  # an index without times
            start = end = None
        if start is not None and start >= 2**63 - 1:
            start = end = None
    except BaseException:
        reader.close()
        raise
    return Recording(path, kind, topics, tool_topic, part_topic, counts, start, end,
                     _reader=reader, _connections=connections, _roles=roles, _ros1=ros1,
                     _store=store)


def _check_topics(path: Path, topics: dict[str, str], tool_topic: str, part_topic: str) -> None:
    for role, topic in (("tool", tool_topic), ("part", part_topic)):
        if topic not in topics:
            listed = ", ".join(sorted(topics)) or "no topics"
            raise RecordingError(f"{path}: topic {topic!r} ({role} robot) is not in the "
                                 f"recording (it has: {listed})")
        if topics[topic] != JOINT_STATE:
            raise RecordingError(f"{path}: topic {topic!r} carries {topics[topic]}, not "
                                 f"{JOINT_STATE}")


def _check_counts(path: Path, counts: dict[str, int | None]) -> None:
    empty = [topic for topic, count in counts.items() if count == 0]
    if len(empty) == 2:
        raise RecordingError(f"{path}: no message on {' nor '.join(empty)}")
    if empty:
        raise RecordingError(f"{path}: only one robot recorded: no message on {empty[0]}")


# -- MCAP data section, read linearly ---------------------------------------------------

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MESSAGE_HEAD = struct.Struct("<HIQQ")
_CHUNK_HEAD = struct.Struct("<QQQI")
_CHANNEL_HEAD = struct.Struct("<HH")


def _has_mcap_data(path: Path) -> bool:
    with path.open("rb") as stream:
        return stream.read(8) == _MCAP_MAGIC and len(stream.read(9)) == 9


def _string(body: bytes, pos: int) -> tuple[str, int]:
    (size,) = _U32.unpack_from(body, pos)
    pos += 4
    return bytes(body[pos:pos + size]).decode(), pos + size


def _records(data, pos: int, end: int) -> Iterator[tuple[int, bytes, int]]:
    """``(opcode, body, offset)`` of the records in ``data[pos:end]``, up to the data
    section's end; an incomplete record comes as opcode -1 with its offset, and ends it."""
    while pos < end:
        if pos + 9 > end:
            yield -1, b"", pos
            return
        opcode = data[pos]
        (size,) = _U64.unpack_from(data, pos + 1)
        if pos + 9 + size > end:
            yield -1, b"", pos
            return
        if opcode in (0x02, 0x0F):  # footer, data end: the data section is complete
            return
        yield opcode, data[pos + 9:pos + 9 + size], pos
        pos += 9 + size


def _chunk_records(body: bytes) -> tuple[int, int, bytes]:
    """Start and end log time of a chunk record and its records, decompressed and checked
    against the chunk's CRC (rosbags' own decompression; raises on damage)."""
    from rosbags.rosbag2.storage_mcap import decompress

    start_ns, end_ns, size, crc = _CHUNK_HEAD.unpack_from(body, 0)
    compression, pos = _string(body, 28)
    (length,) = _U64.unpack_from(body, pos)
    return start_ns, end_ns, decompress(bytes(body[pos + 8:pos + 8 + length]), compression,
                                        size, crc)


def _file_records(path: Path) -> Iterator[tuple[int, bytes, int, int]]:
    """``(opcode, body, offset, file size)`` of the top-level records of an MCAP file, read
    one record at a time (memory: one record, never the file), as :func:`_records`."""
    size = path.stat().st_size
    with path.open("rb") as stream:
        stream.seek(len(_MCAP_MAGIC))
        offset = len(_MCAP_MAGIC)
        while offset < size:
            head = stream.read(9)
            if len(head) < 9:
                yield -1, b"", offset, size
                return
            opcode = head[0]
            (length,) = _U64.unpack_from(head, 1)
            if offset + 9 + length > size:
                yield -1, b"", offset, size
                return
            if opcode in (0x02, 0x0F):  # footer, data end: the data section is complete
                return
            yield opcode, stream.read(length), offset, size
            offset += 9 + length


def _scan_mcap(path: Path, problems: list[str],
               wanted: dict[int, int]) -> Iterator[tuple[int, int, bytes]]:
    """Messages of the channels in ``wanted``, read record by record from an MCAP file:
    ``(channel id, log_ns, data)``, each chunk's in log-time order."""
    for opcode, body, offset, end in _file_records(path):
        if opcode == -1:
            problems.append(f"{path}: ends inside a record at byte {offset} of {end} "
                            "(truncated recording); analysed up to there")
            return
        if opcode == 0x05:
            channel, _, log_ns, _ = _MESSAGE_HEAD.unpack_from(body, 0)
            if channel in wanted:
                yield channel, log_ns, bytes(body[22:])
        elif opcode == 0x06:
            try:
                start_ns, end_ns, records = _chunk_records(body)
            except Exception as exc:  # damaged chunk: skip it, say so
                start_ns, end_ns, _ = _CHUNK_HEAD.unpack_from(body, 0)[:3]
                problems.append(f"{path}: chunk at byte {offset} (log times "
                                f"{_seconds(start_ns)} to {_seconds(end_ns)}) unreadable "
                                f"({_one_line(exc)}); skipped")
                continue
            found = []
            for inner, inner_body, _ in _records(records, 0, len(records)):
                if inner == 0x05:
                    channel, _, log_ns, _ = _MESSAGE_HEAD.unpack_from(inner_body, 0)
                    if channel in wanted:
                        found.append((log_ns, channel, inner_body[22:]))
            found.sort(key=lambda item: item[0])
            for log_ns, channel, payload in found:
                yield channel, log_ns, payload


def _mcap_channels(path: Path) -> tuple[dict[int, str], dict[str, str]]:
    """Channel id -> topic and topic -> schema name, from the schema and channel records
    of an MCAP data section (top level or inside readable chunks)."""
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, int]] = {}
    def take(opcode: int, body: bytes) -> None:
        if opcode == 0x03:
            (schema_id,) = _U16.unpack_from(body, 0)
            schemas[schema_id], _ = _string(body, 2)
        elif opcode == 0x04:
            channel, schema_id = _CHANNEL_HEAD.unpack_from(body, 0)
            channels[channel] = (_string(body, 4)[0], schema_id)

    for opcode, body, _, _ in _file_records(path):
        if opcode == 0x06:
            try:
                records = _chunk_records(body)[2]
            except Exception:  # reported when the messages are read
                continue
            for inner, inner_body, _ in _records(records, 0, len(records)):
                take(inner, inner_body)
        else:
            take(opcode, body)
    ids = {channel: topic for channel, (topic, _) in channels.items()}
    topics = {topic: schemas.get(schema_id, "") for topic, schema_id in channels.values()}
    return ids, topics


def _open_scanned(path: Path, tool_topic: str, part_topic: str, refusal: str) -> Recording:
    """An MCAP file rosbags refuses (no summary): topics from its channel records."""
    ids, topics = _mcap_channels(path)
    if not topics:
        raise RecordingError(f"{path}: not a readable recording ({refusal}; no channel found "
                             "in its data)")
    _check_topics(path, topics, tool_topic, part_topic)
    roles = {channel: (0 if topic == tool_topic else 1) for channel, topic in ids.items()
             if topic in (tool_topic, part_topic)}
    problems = [f"{path}: {refusal} (no summary: the recorder did not close the file); "
                "read record by record"]
    return Recording(path, "MCAP file without summary", topics, tool_topic, part_topic,
                     {tool_topic: None, part_topic: None}, None, None, problems,
                     _roles=roles, _scan=True)
