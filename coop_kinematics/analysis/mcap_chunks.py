"""rosbags' MCAP message stream, a chunk at a time: the same messages in the same order.

rosbags reads an indexed MCAP file (``McapReader.messages``) by decompressing each chunk
into a ``BytesIO``, wrapping every message in a tuple, sorting each chunk's messages by
log time and merging the chunks with ``heapq.merge``: several microseconds of Python per
message, most of the time an analysis of a recording spends. :func:`storage_pieces` yields
the very same messages, in the very same order, a chunk at a time: each chunk is read and
decompressed by rosbags' own functions (``read_exact``, ``decompress``: the same checks, the
same errors), its message records are walked by one compiled loop (:func:`_walk`, numba
when enabled via ``jit.compiled``, the same loop in Python without it; no
object per message) and the payloads are cut from the chunk's bytes.

The order rosbags gives, and why a chunk at a time reproduces it: each chunk's messages
are stably sorted by log time and the chunks merged by ``heapq.merge`` on ``(log time,
chunk offset)``; a chunk is decompressed when the merge reaches its start time (a sentinel
``(message_start_time, 0)``), which is where a damaged chunk raises. Chunks are taken in
groups whose declared time ranges overlap (``start <= the group's latest end``); two groups
never interleave, since every message of a chunk lies within its declared range (rosbags
drops the others when no ``start`` is given, and a message before its chunk's start is
merged only after that start). A group of one chunk (the usual case: recorders close chunks
in time order) is that chunk's sorted messages; a group of several is merged by rosbags'
own generators (``msgsrc`` + ``heapq.merge``), message by message. A chunk whose records
do not walk cleanly is read by ``msgsrc`` too (its exact error, or its messages).

Only what rosbags reads through ``McapReader`` with chunks goes this way
(:func:`supports`: a single ``.mcap`` file or a rosbag2 directory of ``.mcap`` files without
per-message compression); anything else is rosbags' own ``messages()``.
"""

from __future__ import annotations

import functools
import heapq
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from coop_kinematics.jit import compiled, numba_enabled

__all__ = ["ChunkPiece", "Piece", "storage_pieces", "supports"]

Piece = tuple[list[int], list[int], list[bytes]]
"""Messages in order: their log times, roles (0 tool, 1 part) and payloads."""


@dataclass
class ChunkPiece:
    """A chunk's messages in order, left in the chunk's bytes: message k is
    ``data[starts[k]:ends[k]]`` of robot ``roles[k]`` logged at ``logs[k]`` (int64 arrays)."""

    logs: np.ndarray
    roles: np.ndarray
    data: bytes
    starts: np.ndarray
    ends: np.ndarray

    def __len__(self) -> int:
        return int(self.logs.shape[0])

    def select(self, keep: np.ndarray) -> ChunkPiece:
        """The messages where ``keep`` is True, in order."""
        return ChunkPiece(self.logs[keep], self.roles[keep], self.data, self.starts[keep],
                          self.ends[keep])

    def payloads(self) -> list[bytes]:
        """Each message's bytes."""
        data = self.data
        return [data[a:b] for a, b in zip(self.starts.tolist(), self.ends.tolist(),
                                          strict=True)]

    def copy_payloads(self, first: int, last: int, out: np.ndarray, at: int) -> int:
        """Messages ``first..last-1``'s bytes, back to back, into ``out[at:]`` (uint8);
        returns where they end."""
        if not numba_enabled():  # a byte loop in Python: slices instead, the same bytes
            data = np.frombuffer(self.data, dtype=np.uint8)
            for a, b in zip(self.starts[first:last].tolist(), self.ends[first:last].tolist(),
                            strict=True):
                out[at:at + b - a] = data[a:b]
                at += b - a
            return at
        return _copy_ranges(np.frombuffer(self.data, dtype=np.uint8), self.starts[first:last],
                            self.ends[first:last], out, at)


@compiled
def _copy_ranges(data, starts, ends, out, at):  # pragma: no cover - numba or plain
    """``data[starts[k]:ends[k]]`` for every k, back to back into ``out`` from ``at``."""
    for k in range(starts.shape[0]):
        for b in range(starts[k], ends[k]):
            out[at] = data[b]
            at += 1
    return at

_MESSAGE = 0x05
_INT64_MAX = 2**63 - 1


def supports(reader: Any) -> bool:
    """True when ``reader`` (a rosbags rosbag2 ``Reader``) reads its messages only through
    ``McapReader`` storages, none compressed per message."""
    from rosbags.rosbag2.reader import DirectoryReader
    from rosbags.rosbag2.storage_mcap import McapReader

    storage = getattr(reader, "storage", None)
    if isinstance(storage, McapReader):
        return True
    if isinstance(storage, DirectoryReader):
        return (storage.metadata.compression_mode != "message"
                and all(isinstance(s, McapReader) for s in storage.storages))
    return False


def _storages(reader: Any, connections: Collection[Any], roles: dict[int, int]
              ) -> list[tuple[Any, dict[int, int]]]:
    """Each storage of ``reader`` with {its channel id: role} of the wanted connections,
    matched as rosbags' ``DirectoryReader.messages`` matches them."""
    from rosbags.rosbag2.reader import DirectoryReader

    storage = reader.storage
    if not isinstance(storage, DirectoryReader):
        return [(storage, {c.id: roles[c.id] for c in connections})]
    out = []
    for inner in storage.storages:
        channel_roles = {}
        for x in inner.connections:
            conn = next((y for y in connections
                         if y.topic == x.topic and y.msgtype == x.msgtype and y.ext == x.ext
                         and (not x.digest or not y.digest or y.digest == x.digest)), None)
            if conn is not None:
                channel_roles[x.id] = roles[conn.id]
        if channel_roles:
            out.append((inner, channel_roles))
    return out


def storage_pieces(reader: Any, connections: Collection[Any], roles: dict[int, int],
                   start: int | None = None) -> Iterator[Piece | ChunkPiece]:
    """``reader.messages(connections=connections, start=start)`` as :data:`Piece` s and
    :class:`ChunkPiece` s (a chunk read here), each in log-time order, role
    ``roles[connection.id]`` for each message (see the module docstring). Raises what
    rosbags raises, after yielding what rosbags yields before it."""
    for storage, channel_roles in _storages(reader, connections, roles):
        if storage.chunks:
            yield from _chunked(storage, channel_roles, start)
        else:  # no chunk index: rosbags scans the file, message by message
            wanted = [c for c in storage.connections if c.id in channel_roles]
            for connection, log_ns, data in storage.messages(wanted, start, None):
                yield [log_ns], [channel_roles[connection.id]], [data]


def _chunked(storage: Any, channel_roles: dict[int, int], start: int | None
             ) -> Iterator[Piece | ChunkPiece]:
    chunks = [(x.message_start_time, order, x) for order, x in enumerate(
        x for x in storage.chunks
        if (start is None or start < x.message_end_time + 1)
        and any(x.channel_count.get(cid, 0) for cid in channel_roles))]
    chunks.sort(key=lambda item: item[:2])
    group: list[Any] = []
    group_end = 0
    for chunk_start, _, chunk in chunks:
        if group and chunk_start > group_end:
            yield from _group(storage, group, channel_roles, start)
            group = []
        if not group or chunk.message_end_time > group_end:
            group_end = chunk.message_end_time
        group.append(chunk)
    if group:
        yield from _group(storage, group, channel_roles, start)


def _group(storage: Any, group: list[Any], channel_roles: dict[int, int],
           start: int | None) -> Iterator[Piece | ChunkPiece]:
    if len(group) == 1:
        yield _one_chunk(storage, group[0], channel_roles, start)
        return
    from rosbags.rosbag2.storage_mcap import msgsrc

    # overlapping chunks: rosbags' own merge (Msg: timestamp, offset, connection, data)
    channel_map = {cid: cid for cid in channel_roles}
    sources = [msgsrc(x, channel_map, x.message_start_time if start is None else start,
                      x.message_end_time + 1, storage.bio) for x in group]
    for timestamp, offset, channel, data in heapq.merge(*sources):
        if offset:
            yield [timestamp], [channel_roles[channel]], [data]


def _one_chunk(storage: Any, chunk: Any, channel_roles: dict[int, int],
               start: int | None) -> Piece | ChunkPiece:
    """The messages of one chunk, sorted by log time as ``msgsrc`` sorts them."""
    from rosbags.rosbag2.storage_mcap import decompress, deserialize_uint32, read_exact

    low = chunk.message_start_time if start is None else start
    high = chunk.message_end_time + 1
    bio = storage.bio
    bio.seek(chunk.chunk_start_offset + 9 + 24)
    crc = deserialize_uint32(read_exact(bio, 4))[0]
    bio.seek(chunk.chunk_start_offset + 9 + 40 + len(chunk.compression))
    raw = decompress(read_exact(bio, chunk.compressed_size), chunk.compression,
                     chunk.uncompressed_size, crc)
    size = len(raw)
    bound = size // 31 + 1  # a message record takes at least 31 bytes
    found = np.empty((4, bound), dtype=np.int64)  # log time, role, payload start, end
    count = -1
    if low >= 0 and high <= _INT64_MAX:
        data = np.frombuffer(raw, dtype=np.uint8) if numba_enabled() else raw
        count = _walk(data, _role_table(channel_roles), low, high, found)
    if count < 0:  # records that do not walk cleanly, or log times beyond int64
        return _by_rosbags(storage, chunk, channel_roles, low, high)
    logs, roles, starts, ends = found[:, :count]
    if count > 1 and (logs[1:] < logs[:-1]).any():
        order = np.argsort(logs, kind="stable")  # as msgsrc's sorted()
        logs, roles, starts, ends = logs[order], roles[order], starts[order], ends[order]
    return ChunkPiece(logs, roles, raw, starts, ends)


@functools.cache
def _role_table_of(items: tuple[tuple[int, int], ...]) -> np.ndarray:
    table = np.full(65536, -1, dtype=np.int64)
    for channel, role in items:
        table[channel] = role
    return table


def _role_table(channel_roles: dict[int, int]) -> np.ndarray:
    """Role by channel id (-1: a channel not read)."""
    return _role_table_of(tuple(sorted(channel_roles.items())))


@compiled
def _u64(data, pos):  # pragma: no cover - numba or plain
    """The little-endian uint64 at ``data[pos:pos + 8]`` as an int64 (-1 when >= 2**63)."""
    if data[pos + 7] >= 128:
        return -1
    value = 0
    for k in range(7, -1, -1):
        value = (value << 8) | data[pos + k]
    return value


@compiled
def _walk(data, roles, low, high, found):  # pragma: no cover - numba or plain
    """The message records of a decompressed chunk ``data`` on channels with a role
    (``roles[channel] >= 0``) and log times in ``[low, high)``: ``found[:, k]`` = log time,
    role, payload start and end of the k-th, in record order; returns how many, or -1 when
    a record runs past the end, a message record is shorter than its header or a length
    or log time does not fit an int64 (rosbags then reads the chunk)."""
    size = len(data)
    pos = 0
    count = 0
    while pos < size:
        if pos + 9 > size:
            return -1
        opcode = data[pos]
        length = _u64(data, pos + 1)
        if length < 0 or length > size:
            return -1
        body = pos + 9
        pos = body + length
        if pos > size:
            return -1
        if opcode == _MESSAGE:
            if length < 22:
                return -1
            role = roles[data[body] | (data[body + 1] << 8)]
            log_ns = _u64(data, body + 6)
            if log_ns < 0:
                return -1
            if role >= 0 and low <= log_ns < high:
                found[0, count] = log_ns
                found[1, count] = role
                found[2, count] = body + 22
                found[3, count] = pos
                count += 1
    return count


def _by_rosbags(storage: Any, chunk: Any, channel_roles: dict[int, int], low: int,
                high: int) -> Piece:
    """A chunk read by rosbags' ``msgsrc``: its error, or its messages."""
    from rosbags.rosbag2.storage_mcap import msgsrc

    channel_map = {cid: cid for cid in channel_roles}
    found = [m for m in msgsrc(chunk, channel_map, low, high, storage.bio) if m.offset]
    return ([m.timestamp for m in found], [channel_roles[m.connection] for m in found],
            [m.data for m in found])
