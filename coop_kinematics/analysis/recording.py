"""Open a recording, check it holds two robots' joint states, and read their messages.

``open_recording(path, tool_topic, part_topic)`` -> :class:`Recording`, or
:class:`RecordingError` (one line naming the file and the problem; ``analyze_bag`` exits 2)
for: a missing path, something that is not a recording, a topic that is not in it, a topic
whose type is not ``sensor_msgs/msg/JointState``, the same topic for both robots, or a
topic without any message (only one robot recorded).

Accepted: a rosbag2 directory (``metadata.yaml``; sqlite3 or MCAP storage), a single
``.mcap`` or ``.db3`` file, a ROS 1 ``.bag`` (its messages converted to CDR, as the node
would receive them from a ROS 2 bridge).

- MCAP (a file, or the files of a rosbag2 directory) is read with the ``mcap`` library's
  public reader: its summary (``SeekingReader.get_summary``: channels, schemas, statistics,
  chunk indexes), each chunk record read by its ``StreamReader`` at the offset the index
  gives, decompressed with the chunk's own codec library (``zstandard``, ``lz4``) and
  checked against the chunk's CRC. The chunk's message records are then walked by one
  compiled loop (:func:`_walk`; the record layout is taken from ``mcap.records.Message``'s
  own writer, :func:`message_record_layout`): the library's record objects cost about 6 µs
  per message, 7 s for the 1.2 million of the benchmark recording, half the time the whole
  analysis may take (docs/analysis.md). A file without a summary (a recorder that was
  killed) is read record by record by the same ``StreamReader`` up to where it ends.
- sqlite3 storage and ROS 1 bags (and rosbag2 directories compressed per message) are read
  with rosbags' public ``AnyReader`` (message definitions of ``Stores.ROS2_JAZZY``).

``Recording.batches(size)`` yields the JointStates as :class:`MessageBatch` es, the
serialized bytes exactly as recorded, in log-time order (ties in the order of the file).
Damage does not stop it:

- an MCAP chunk that cannot be read (checksum mismatch, bad compression) is skipped; with
  rosbags, a part that cannot be read (a malformed database page) is skipped and reading
  resumes at the next readable time, searched forward from the last message read (1 ms,
  then 4x longer steps);
- an MCAP file that ends inside a record is read up to there;
- fewer messages than the recording's index lists are reported too.

Each such event is a line in ``Recording.problems``; ``analyze_bag`` prints them, writes
them to the summary and exits 3 (a partial result).
"""

from __future__ import annotations

import functools
import io
import sqlite3
import struct
import zlib
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from coop_kinematics.jit import compiled
from coop_kinematics.streams.joint_state_cdr import JointStateReader, JointStateView

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = ["JOINT_STATE", "MessageBatch", "Recording", "RecordingError", "batched",
           "jazzy_typestore", "joint_state_cdr", "joint_state_reader", "open_recording"]

JOINT_STATE = "sensor_msgs/msg/JointState"
_MCAP_MAGIC = b"\x89MCAP0\r\n"
_SQLITE_MAGIC = b"SQLite format 3\x00"
_ROS1_MAGIC = b"#ROSBAG V2.0"
_FIRST_STEP_NS = 1_000_000
_PER_MESSAGE_BATCH = 4096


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


# -- messages in order: the one shape --------------------------------------------------------


@dataclass
class MessageBatch:
    """Recorded messages in log-time order: message i is ``blob[ends[i-1]:ends[i]]``
    (``ends[-1]`` taken as 0), of robot ``roles[i]`` (0 tool, 1 part), logged at
    ``log_ns[i]``."""

    roles: np.ndarray  # (N,) uint8
    log_ns: np.ndarray  # (N,) int64
    ends: np.ndarray  # (N,) int64
    blob: bytes

    def __len__(self) -> int:
        return int(self.roles.shape[0])

    def starts(self) -> np.ndarray:
        """Where each message's bytes begin in ``blob``."""
        starts = np.empty_like(self.ends)
        if starts.shape[0]:
            starts[0] = 0
            starts[1:] = self.ends[:-1]
        return starts

    def message(self, i: int) -> bytes:
        """The bytes of message ``i``."""
        start = int(self.ends[i - 1]) if i else 0
        return self.blob[start:int(self.ends[i])]

    def messages(self) -> Iterator[tuple[int, int, bytes]]:
        """``(role, log_ns, bytes)`` of each message, in order."""
        for i, (role, log_ns) in enumerate(zip(self.roles.tolist(), self.log_ns.tolist(),
                                               strict=True)):
            yield role, log_ns, self.message(i)

    def part(self, first: int, last: int) -> MessageBatch:
        """Messages ``first .. last - 1`` as a batch of their own."""
        base = int(self.ends[first - 1]) if first else 0
        end = int(self.ends[last - 1]) if last > first else base
        return MessageBatch(self.roles[first:last], self.log_ns[first:last],
                            self.ends[first:last] - base, self.blob[base:end])

    @classmethod
    def of(cls, messages: Sequence[tuple[int, int, bytes]]) -> MessageBatch:
        """A batch of ``(role, log_ns, bytes)`` messages, in the given order."""
        return cls(np.fromiter((m[0] for m in messages), dtype=np.uint8, count=len(messages)),
                   np.fromiter((m[1] for m in messages), dtype=np.int64, count=len(messages)),
                   np.cumsum(np.fromiter((len(m[2]) for m in messages), dtype=np.int64,
                                         count=len(messages))),
                   b"".join(m[2] for m in messages))


def batched(messages: Iterable[tuple[int, int, bytes]], size: int) -> Iterator[MessageBatch]:
    """``(role, log_ns, bytes)`` messages as :class:`MessageBatch` es of ``size`` (the last
    may hold fewer): the one batcher."""
    pending: list[tuple[int, int, bytes]] = []
    for message in messages:
        pending.append(message)
        if len(pending) >= size:
            yield MessageBatch.of(pending)
            pending = []
    if pending:
        yield MessageBatch.of(pending)


# -- the recording ---------------------------------------------------------------------------


@dataclass
class _McapFile:
    """One MCAP file of a recording: its stream, its summary (None: none written), and its
    channel ids that carry a robot's topic -> role."""

    path: Path
    stream: IO[bytes]
    summary: Any
    roles: dict[int, int]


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
    _mcap: list[_McapFile] = field(default_factory=list)
    _reader: Any = None  # rosbags' AnyReader, for what is not MCAP
    _connections: list = field(default_factory=list)
    _roles: dict[int, int] = field(default_factory=dict)
    _ros1: bool = False

    def batches(self, size: int = _PER_MESSAGE_BATCH) -> Iterator[MessageBatch]:
        """The two robots' messages in log-time order, as batches (an MCAP chunk's messages
        come as one batch, whatever ``size``; messages read one by one, ``size`` at a
        time). The messages the index lists but that could not be read are noted at the
        end."""
        source = self._mcap_batches() if self._mcap else batched(self._library_messages(),
                                                                   size)
        counts = self.read_counts
        for batch in source:
            if len(batch):
                tool = int(np.count_nonzero(batch.roles == 0))
                counts[0] += tool
                counts[1] += len(batch) - tool
                yield batch
        for role, topic in enumerate((self.tool_topic, self.part_topic)):
            listed = self.index_counts.get(topic)
            if listed is not None and counts[role] < listed:
                self.problems.append(
                    f"{self.path}: {listed - counts[role]} of the {listed} messages the "
                    f"recording lists for {topic} could not be read"
                )

    def messages(self) -> Iterator[tuple[int, int, bytes]]:
        """``(role, log_ns, bytes)`` of both robots' topics in log-time order."""
        for batch in self.batches():
            yield from batch.messages()

    def close(self) -> None:
        """Close the files."""
        for file in self._mcap:
            file.stream.close()
        self._mcap = []
        reader, self._reader = self._reader, None
        if reader is not None:
            reader.close()

    # -- MCAP, with the mcap library -------------------------------------------------------

    def _mcap_batches(self) -> Iterator[MessageBatch]:
        for file in self._mcap:
            if file.summary is not None and file.summary.chunk_indexes:
                yield from _indexed_batches(file, self.problems)
            else:
                yield from _unindexed_batches(file, self.problems)

    # -- rosbags ---------------------------------------------------------------------------

    def _library_messages(self) -> Iterator[tuple[int, int, bytes]]:
        """rosbags' ``AnyReader.messages`` of the two topics, resuming after damage."""
        reader = self._reader
        roles = self._roles
        convert = self._ros1_to_cdr if self._ros1 else None
        start: int | None = None
        last: int | None = None
        while True:
            try:
                for connection, log_ns, raw in reader.messages(connections=self._connections,
                                                               start=start):
                    if last is not None and log_ns < last:  # re-read after a resume
                        continue
                    last = log_ns
                    yield roles[connection.id], log_ns, convert(raw) if convert else raw
                return
            except Exception as exc:  # any reader failure is a skipped part
                problem = _one_line(exc)
            origin = last if last is not None else (self.start_ns or 0)
            resume = self._next_readable(origin)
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
                               msg.position, msg.velocity, msg.effort)

    def _when(self, log_ns: int) -> str:
        """A log time as seconds after the recording's start (and absolute)."""
        if self.start_ns is None:
            return f"log time {_seconds(log_ns)}"
        return f"{_seconds(log_ns - self.start_ns)} (log time {_seconds(log_ns)})"

    def _next_readable(self, origin: int) -> int | None:
        """The first log time after ``origin`` from which messages read again, or None."""
        step = _FIRST_STEP_NS
        end = self.end_ns if self.end_ns is not None else origin
        while origin + step <= end + _FIRST_STEP_NS:
            start = origin + step
            try:
                for _, log_ns, _ in self._reader.messages(connections=self._connections,
                                                          start=start):
                    return max(start, log_ns)
                return None
            except Exception:  # still inside the damaged part
                step *= 4
        return None


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _seconds(ns: int) -> str:
    return f"{ns * 1e-9:.6f} s"


# -- MCAP chunks -----------------------------------------------------------------------------


@functools.cache
def message_record_layout() -> tuple[int, int, int, int]:
    """(opcode, bytes before the data, offset of the channel id, offset of the log time) of
    an MCAP message record, as ``mcap.records.Message.write`` lays it out (found from a
    record written with sentinel values: no offsets written here by hand)."""
    from mcap.data_stream import RecordBuilder
    from mcap.records import Message

    channel, log_ns = 0xA1B2, 0x0123456789ABCDEF
    builder = RecordBuilder()
    Message(channel_id=channel, log_time=log_ns, data=b"", publish_time=0,
            sequence=0).write(builder)
    record = bytes(builder.end())
    return (record[0], len(record), record.index(struct.pack("<H", channel)),
            record.index(struct.pack("<Q", log_ns)))


def chunk_data(chunk: Any) -> bytes:
    """The records of an ``mcap.records.Chunk``, decompressed by its codec's library and
    checked against the chunk's size and CRC (raises ``ValueError`` on damage)."""
    compression = chunk.compression
    if compression == "":
        data = chunk.data
    elif compression == "zstd":
        import zstandard

        data = zstandard.ZstdDecompressor().decompress(chunk.data,
                                                       max_output_size=chunk.uncompressed_size)
    elif compression == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(chunk.data)
    else:
        raise ValueError(f"unknown chunk compression {compression!r}")
    if len(data) != chunk.uncompressed_size:
        raise ValueError(f"chunk holds {len(data)} bytes, its header says "
                         f"{chunk.uncompressed_size}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("chunk checksum mismatch")
    return data


@functools.cache
def _role_table_of(items: tuple[tuple[int, int], ...]) -> np.ndarray:
    table = np.full(65536, -1, dtype=np.int64)
    for channel, role in items:
        table[channel] = role
    return table


@compiled
def _u64(data, pos):  # pragma: no cover - numba or plain
    """The little-endian uint64 at ``data[pos:pos + 8]`` as an int64 (-1 when >= 2**63)."""
    if data[pos + 7] >= 128:
        return -1
    value = 0
    for k in range(7, -1, -1):
        value = (value << 8) | int(data[pos + k])
    return value


@compiled
def _walk(data, roles, layout, found, out):  # pragma: no cover - numba or plain
    """The message records of decompressed chunk records ``data`` on channels with a role
    (``roles[channel] >= 0``): ``found[:, k]`` = log time, role and payload end of the k-th
    (in record order), its payload copied to ``out`` back to back; returns how many, or -1
    when a record runs past the end, a message record is shorter than its header or a
    length or log time does not fit an int64. ``layout``: :func:`message_record_layout`."""
    opcode, head, channel_at, log_at = layout[0], layout[1], layout[2], layout[3]
    size = len(data)
    pos = 0
    count = 0
    written = 0
    while pos < size:
        if pos + 9 > size:
            return -1
        length = _u64(data, pos + 1)
        if length < 0 or length > size:
            return -1
        end = pos + 9 + length
        if end > size:
            return -1
        if data[pos] == opcode:
            if 9 + length < head:
                return -1
            role = roles[int(data[pos + channel_at]) | (int(data[pos + channel_at + 1]) << 8)]
            log_ns = _u64(data, pos + log_at)
            if log_ns < 0:
                return -1
            if role >= 0:
                for b in range(pos + head, end):
                    out[written] = data[b]
                    written += 1
                found[0, count] = log_ns
                found[1, count] = role
                found[2, count] = written
                count += 1
        pos = end
    return count


def _chunk_batch(data: bytes, roles: dict[int, int]) -> MessageBatch:
    """The messages of one chunk's records in log-time order (stable: ties in record
    order)."""
    raw = np.frombuffer(data, dtype=np.uint8)
    found = np.empty((3, len(data) // message_record_layout()[1] + 1), dtype=np.int64)
    out = np.empty(len(data), dtype=np.uint8)
    count = _walk(raw, _role_table_of(tuple(sorted(roles.items()))),
                  np.array(message_record_layout(), dtype=np.int64), found, out)
    if count < 0:
        raise ValueError("a record of the chunk runs past its end or is malformed")
    logs, role, ends = found[:, :count]
    batch = MessageBatch(role.astype(np.uint8), logs.copy(), ends.copy(),
                         out[:int(ends[-1]) if count else 0].tobytes())
    return _in_log_order([batch])


def _in_log_order(batches: list[MessageBatch]) -> MessageBatch:
    """Batches (each from one chunk, in chunk order) as one, stably sorted by log time."""
    if len(batches) == 1 and not (batches[0].log_ns[1:] < batches[0].log_ns[:-1]).any():
        return batches[0]
    logs = np.concatenate([b.log_ns for b in batches])
    roles = np.concatenate([b.roles for b in batches])
    blob = b"".join(b.blob for b in batches)
    offset = np.cumsum([0] + [len(b.blob) for b in batches[:-1]])
    ends = np.concatenate([b.ends + o for b, o in zip(batches, offset, strict=True)])
    starts = np.concatenate([b.starts() + o for b, o in zip(batches, offset, strict=True)])
    order = np.argsort(logs, kind="stable")
    data = np.frombuffer(blob, dtype=np.uint8)
    pieces = [data[a:b] for a, b in zip(starts[order].tolist(), ends[order].tolist(),
                                        strict=True)]
    sizes = (ends - starts)[order]
    return MessageBatch(roles[order], logs[order], np.cumsum(sizes),
                        np.concatenate(pieces).tobytes() if pieces else b"")


def _read_chunk(stream: IO[bytes], offset: int) -> Any:
    """The chunk record at ``offset``, read by the mcap library's ``StreamReader``."""
    from mcap.stream_reader import StreamReader

    stream.seek(offset)
    return next(iter(StreamReader(stream, skip_magic=True, emit_chunks=True).records))


def _skipped_chunk(file: _McapFile, offset: int, chunk: Any, exc: Exception) -> str:
    """The note on a chunk (or chunk index) at ``offset`` that could not be read."""
    return (f"{file.path}: chunk at byte {offset} (log times "
            f"{_seconds(chunk.message_start_time)} to {_seconds(chunk.message_end_time)}) "
            f"unreadable ({_one_line(exc)}); skipped")


def _indexed_batches(file: _McapFile, problems: list[str]) -> Iterator[MessageBatch]:
    """The messages of an MCAP file with a summary, chunk by chunk in time order; chunks
    whose time ranges overlap are merged stably by log time, ties in file order (as the
    mcap library's ``iter_messages(log_time_order=True)`` orders them)."""
    wanted = set(file.roles)
    indexes = sorted((x for x in file.summary.chunk_indexes
                      if not x.message_index_offsets or wanted & set(x.message_index_offsets)),
                     key=lambda x: (x.message_start_time, x.chunk_start_offset))
    group: list[tuple[int, MessageBatch]] = []  # (file offset, its messages)
    group_end = -1
    for index in indexes:
        if group and index.message_start_time > group_end:
            yield _in_log_order([batch for _, batch in sorted(group, key=lambda g: g[0])])
            group = []
        try:
            batch = _chunk_batch(chunk_data(_read_chunk(file.stream, index.chunk_start_offset)),
                                 file.roles)
        except Exception as exc:  # a damaged chunk: skipped, said
            problems.append(_skipped_chunk(file, index.chunk_start_offset, index, exc))
            continue
        group.append((index.chunk_start_offset, batch))
        group_end = max(group_end, index.message_end_time)
    if group:
        yield _in_log_order([batch for _, batch in sorted(group, key=lambda g: g[0])])


def _chunk_records(data: bytes) -> list[Any]:
    """The records in a chunk's (decompressed) ``data``, read by the mcap library's
    ``StreamReader`` up to the end of the data."""
    from mcap.exceptions import EndOfFile
    from mcap.stream_reader import StreamReader

    stream = io.BytesIO(data)
    records = iter(StreamReader(stream, skip_magic=True).records)
    out = []
    while stream.tell() < len(data):
        try:
            out.append(next(records))
        except EndOfFile:
            if stream.tell() < len(data):
                raise
            break  # (a record the library skips was the last)
    return out


def _unindexed_records(file: _McapFile, problems: list[str]) -> Iterator[list[Any]]:
    """The records of an MCAP file without a summary, in file order, a chunk's together (a
    damaged chunk skipped and said), up to where the file ends."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    file.stream.seek(0)
    records = iter(StreamReader(file.stream, emit_chunks=True).records)
    while True:
        offset = file.stream.tell()
        try:
            record = next(records)
        except StopIteration:
            return
        except Exception:  # the file ends inside a record
            size = file.path.stat().st_size
            problems.append(f"{file.path}: ends inside a record at byte {offset} of {size} "
                            f"(truncated recording); analysed up to there")
            return
        if not isinstance(record, Chunk):
            yield [record]
            continue
        try:
            inner = _chunk_records(chunk_data(record))
        except Exception as exc:  # a damaged chunk: skipped, said
            problems.append(_skipped_chunk(file, offset, record, exc))
            continue
        yield inner


def _unindexed_batches(file: _McapFile, problems: list[str]) -> Iterator[MessageBatch]:
    """The messages of a file without a summary: each chunk's in log-time order."""
    from mcap.records import Message

    for records in _unindexed_records(file, problems):
        messages = [(file.roles[r.channel_id], r.log_time, r.data) for r in records
                    if isinstance(r, Message) and r.channel_id in file.roles]
        if messages:
            yield _in_log_order([MessageBatch.of(messages)])


def _unindexed_channels(file: _McapFile) -> tuple[dict[int, str], dict[str, str]]:
    """Channel id -> topic and topic -> schema name, from the schema and channel records of
    a file without a summary."""
    from mcap.records import Channel, Schema

    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, int]] = {}
    for record in (r for records in _unindexed_records(file, []) for r in records):
        if isinstance(record, Schema):
            schemas[record.id] = record.name
        elif isinstance(record, Channel):
            channels[record.id] = (record.topic, record.schema_id)
    ids = {channel: topic for channel, (topic, _) in channels.items()}
    return ids, {topic: schemas.get(schema, "") for topic, schema in channels.values()}


# -- opening -------------------------------------------------------------------------------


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


def _mcap_paths(path: Path) -> list[Path] | None:
    """The MCAP files of a rosbag2 directory to read with the mcap library (None: read it
    with rosbags: sqlite3 storage, or compressed per message)."""
    import yaml

    try:
        info = yaml.load((path / "metadata.yaml").read_text(),  # libyaml's parser if built
                         Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))[
            "rosbag2_bagfile_information"]
        files = [path / name for name in info["relative_file_paths"]]
    except Exception:  # rosbags says what is wrong with it
        return None
    if info.get("storage_identifier") != "mcap" or info.get("compression_mode") == "message":
        return None
    if info.get("compression_mode") == "file":
        return None
    return files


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
        files = _mcap_paths(path)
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
        suffix = {"mcap": ".mcap", "sqlite3": ".db3", "ros1": ".bag"}[file_kind]
        if path.suffix != suffix:
            what = {"mcap": "an MCAP file", "sqlite3": "a sqlite3 bag file",
                    "ros1": "a ROS 1 bag"}[file_kind]
            raise RecordingError(f"{path}: {what} must be named *{suffix} to be read")
        files = [path] if file_kind == "mcap" else None
    if files is not None:
        return _open_mcap(path, kind, files, tool_topic, part_topic)
    return _open_rosbags(path, kind, ros1, tool_topic, part_topic)


def _open_mcap(path: Path, kind: str, files: list[Path], tool_topic: str, part_topic: str
               ) -> Recording:
    from mcap.reader import make_reader

    opened: list[_McapFile] = []
    try:
        topics: dict[str, str] = {}
        ids: list[dict[int, str]] = []
        counts: dict[str, int | None] = {tool_topic: 0, part_topic: 0}
        start = end = None
        problems = []
        for name in files:
            try:
                stream = name.open("rb")
            except OSError as exc:
                raise RecordingError(f"{path}: cannot read {name.name} ({_one_line(exc)})"
                                     ) from exc
            file = _McapFile(name, stream, None, {})
            opened.append(file)
            try:
                file.summary = make_reader(stream).get_summary()
            except Exception as exc:  # no footer: the recorder did not close the file
                problems.append(f"{name}: no summary or footer (the recorder did not close "
                                f"the file; {_one_line(exc)}); read record by record")
            if file.summary is None:
                channel_topics, schema_names = _unindexed_channels(file)
                if not channel_topics:
                    raise RecordingError(f"{path}: not a readable recording (no channel found "
                                         "in its data)")
                topics.update(schema_names)
                ids.append(channel_topics)
                counts = {topic: None for topic in counts}
                continue
            summary = file.summary
            schemas = {i: s.name for i, s in summary.schemas.items()}
            ids.append({i: c.topic for i, c in summary.channels.items()})
            topics.update({c.topic: schemas.get(c.schema_id, "")
                           for c in summary.channels.values()})
            statistics = summary.statistics
            for channel_id, channel in summary.channels.items():
                if channel.topic in counts and counts[channel.topic] is not None:
                    counts[channel.topic] = (None if statistics is None else counts[
                        channel.topic] + statistics.channel_message_counts.get(channel_id, 0))
            if statistics is not None and statistics.message_count:
                start = min(start or statistics.message_start_time,
                            statistics.message_start_time)
                end = max(end or 0, statistics.message_end_time)
        _check_topics(path, topics, tool_topic, part_topic)
        _check_counts(path, counts)
        for file, channel_topics in zip(opened, ids, strict=True):
            file.roles = {i: (0 if topic == tool_topic else 1)
                          for i, topic in channel_topics.items()
                          if topic in (tool_topic, part_topic)}
    except BaseException:
        for file in opened:
            file.stream.close()
        raise
    if any(file.summary is None for file in opened):
        kind += " without summary" if kind == "MCAP file" else " (a file without summary)"
    return Recording(path, kind, topics, tool_topic, part_topic, counts, start, end,
                     problems, _mcap=opened)


def _open_rosbags(path: Path, kind: str, ros1: bool, tool_topic: str, part_topic: str
                  ) -> Recording:
    from rosbags.highlevel import AnyReader

    reader = AnyReader([path], default_typestore=jazzy_typestore())
    try:
        reader.open()
    except Exception as exc:  # rosbags' errors for files it refuses
        if isinstance(exc, sqlite3.DatabaseError) or "database" in str(exc).lower():
            raise RecordingError(f"{path}: not a readable bag database ({_one_line(exc)})"
                                 ) from exc
        raise RecordingError(f"{path}: not a readable recording ({_one_line(exc)})") from exc
    try:
        topics = {c.topic: c.msgtype for c in reader.connections}
        _check_topics(path, topics, tool_topic, part_topic)
        counts: dict[str, int | None] = {tool_topic: 0, part_topic: 0}
        roles = {}
        connections = []
        for connection in reader.connections:
            if connection.topic in counts:
                counts[connection.topic] += connection.msgcount
                roles[connection.id] = 0 if connection.topic == tool_topic else 1
                connections.append(connection)
        _check_counts(path, counts)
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
                     _reader=reader, _connections=connections, _roles=roles, _ros1=ros1)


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
