"""``relative.mcap``: the analysis' outputs as a rosbag2 bag that ``ros2 bag play`` plays.

``RelativeBagWriter(out_dir, templates)`` writes ``out_dir/relative.mcap`` and
``out_dir/metadata.yaml``, so both ``ros2 bag play out_dir/relative.mcap`` (a single
storage file, whose own ``rosbag2`` metadata record and summary describe it) and
``ros2 bag play out_dir`` (a bag directory whose one storage file is ``relative.mcap``)
work. The file is what rosbags' own rosbag2 writer makes (``rosbags.rosbag2.Writer`` with
MCAP storage: profile ``ros2``, ``ros2msg`` schemas from the Jazzy type store, channel
metadata ``offered_qos_profiles``, summary with chunk indexes, statistics and the
metadata record), with one difference in how messages get into it: rosbags writes one
message per call (a few microseconds each, seconds for the 3.6 million messages of ten
minutes at 1 kHz), here a chunk of pairs is laid out by numpy in one go
(:meth:`RelativeBagWriter.write`): the six records of each pair, message indexes per
channel, one MCAP chunk per ``pairs_per_chunk`` pairs, uncompressed.

Topics are the node's output names in the root namespace (``/relative_pose``, ...), as
``ros2 bag record`` would have recorded the node. Each message is logged at the log time
of the input that completed its pair (when the live node would have published it);
``header.stamp`` is the newer stamp of the pair.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import ClassVar

import numpy as np
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter, write_string

from coop_kinematics.analysis.messages import OutputTemplates, message_values
from coop_kinematics.analysis.pipeline import PairChunk
from coop_kinematics.output_messages import RELATIVE_OUTPUT_MESSAGES

__all__ = ["BAG_FILE", "RelativeBagWriter", "output_qos"]

BAG_FILE = "relative.mcap"
_RECORD_HEAD = 31  # opcode, length, channel id, sequence, log time, publish time


def output_qos(depth: int = 10) -> Qos:
    """The node's output QoS (``coop_kinematics.ros.qos.output_qos``: reliable, volatile,
    keep last ``depth``) as rosbags records it in ``offered_qos_profiles``."""
    infinite = QosTime(sec=0, nsec=0)  # 0: the rmw default (infinite), as rclpy records it
    return Qos(history=QosHistory.KEEP_LAST, depth=depth,
               reliability=QosReliability.RELIABLE, durability=QosDurability.VOLATILE,
               deadline=infinite, lifespan=infinite, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=infinite, avoid_ros_namespace_conventions=False)


@dataclass
class _Block:
    """One MCAP chunk laid out: the message records of ``count`` pairs and their index."""

    records: np.ndarray
    index: dict[int, np.ndarray]
    start_ns: int
    end_ns: int
    count: int


class _BulkMcapWriter(McapWriter):
    """rosbags' MCAP storage writer plus a call that writes a whole prepared chunk."""

    def write_chunk(self, records: memoryview, index: dict[int, np.ndarray], start_ns: int,
                    end_ns: int) -> None:
        """One chunk: ``records`` (message records, uncompressed), ``index[channel]`` its
        (log time, offset in ``records``) pairs (uint64, (m, 2)); what rosbags' own
        ``close_chunk`` writes for messages it buffered one by one."""
        prefix = self.chunk.bio.getvalue()  # schemas/channels rosbags put in its chunk
        self.chunk.bio = BytesIO()
        size = len(prefix) + len(records)
        head = BytesIO()
        for value, width in ((start_ns, 8), (end_ns, 8), (size, 8), (0, 4)):
            head.write(int(value).to_bytes(width, "little"))
        write_string(head, "")
        head.write(size.to_bytes(8, "little"))
        chunk_start = self.bio.tell()
        self.bio.write(b"\x06")
        self.bio.write((head.tell() + size).to_bytes(8, "little"))
        self.bio.write(head.getbuffer())
        self.bio.write(prefix)
        self.bio.write(records)
        chunk_end = self.bio.tell()
        offsets = []
        for channel, entries in index.items():
            offsets.append((channel, self.bio.tell()))
            shifted = entries.copy()
            shifted[:, 1] += len(prefix)
            body = (int(channel).to_bytes(2, "little")
                    + (shifted.nbytes).to_bytes(4, "little") + shifted.astype("<u8").tobytes())
            self.bio.write(b"\x07")
            self.bio.write(len(body).to_bytes(8, "little"))
            self.bio.write(body)
            self.channel_stats[channel] += int(entries.shape[0])
        entry = BytesIO()
        for value in (start_ns, end_ns, chunk_start, chunk_end - chunk_start):
            entry.write(int(value).to_bytes(8, "little"))
        entry.write((len(offsets) * 10).to_bytes(4, "little"))
        for channel, offset in offsets:
            entry.write(int(channel).to_bytes(2, "little"))
            entry.write(int(offset).to_bytes(8, "little"))
        entry.write((self.bio.tell() - chunk_end).to_bytes(8, "little"))
        write_string(entry, "")
        entry.write(size.to_bytes(8, "little"))
        entry.write(size.to_bytes(8, "little"))
        self.chunks.append(entry)
        self.message_start_time = min(self.message_start_time, start_ns)
        self.message_end_time = max(self.message_end_time, end_ns)


class _BulkWriter(Writer):
    STORAGE_PLUGINS: ClassVar[dict] = {StoragePlugin.MCAP: _BulkMcapWriter}


class RelativeBagWriter:
    """Writes the six outputs of every pair (see the module docstring)."""

    def __init__(self, out_dir: Path, templates: OutputTemplates, qos_depth: int = 10,
                 pairs_per_chunk: int = 1024) -> None:
        self.out_dir = Path(out_dir)
        self.templates = templates
        self.pairs_per_chunk = int(pairs_per_chunk)
        self._staging = self.out_dir / Path(BAG_FILE).stem  # rosbags names the file after it
        self._writer = _BulkWriter(self._staging, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        qos = [output_qos(qos_depth)]
        self._connections = [
            self._writer.add_connection(f"/{name}", message.type_name,
                                        typestore=templates.store, offered_qos_profiles=qos)
            for name, message in RELATIVE_OUTPUT_MESSAGES.items()
        ]
        # one pair = the six records back to back; where each starts
        self._bases = []
        head = []
        position = 0
        for connection in self._connections:
            size = templates.size(connection.topic[1:])
            self._bases.append(position)
            record = np.zeros(_RECORD_HEAD, dtype=np.uint8)
            record[0] = 0x05
            record[1:9] = np.frombuffer((22 + size).to_bytes(8, "little"), dtype=np.uint8)
            record[9:11] = np.frombuffer(int(connection.id).to_bytes(2, "little"), np.uint8)
            head.append(record)
            position += _RECORD_HEAD + size
        self._heads = head
        self.pair_size = position
        # the six records of a pair with their templates, log times and stamps still zero
        self._pair_template = np.concatenate([
            np.concatenate((record, np.frombuffer(templates.layouts[c.topic[1:]].data,
                                                  dtype=np.uint8)))
            for record, c in zip(head, self._connections, strict=True)])
        self.messages = 0

    def write(self, chunk: PairChunk, quaternion: np.ndarray) -> None:
        """The six messages of every pair of ``chunk`` (``quaternion``: of its poses)."""
        self.commit(self.prepare(chunk, quaternion))

    def prepare(self, chunk: PairChunk, quaternion: np.ndarray) -> list[_Block]:
        """The MCAP chunks of ``chunk``'s messages, laid out but not written: no state is
        touched, so chunks may be prepared in any thread and order; :meth:`commit` writes
        them (in the pairs' order)."""
        count = len(chunk)
        if count == 0:
            return []
        rows = self._records(chunk, quaternion)
        blocks = []
        for first in range(0, count, self.pairs_per_chunk):
            last = min(count, first + self.pairs_per_chunk)
            log_ns = chunk.log_ns[first:last]
            n = last - first
            index = {}
            for connection, base in zip(self._connections, self._bases, strict=True):
                entries = np.empty((n, 2), dtype=np.uint64)
                entries[:, 0] = log_ns
                entries[:, 1] = np.arange(n, dtype=np.uint64) * self.pair_size + base
                index[connection.id] = entries
            blocks.append(_Block(rows[first:last], index, int(log_ns.min()), int(log_ns.max()),
                                 n))
        return blocks

    def _records(self, chunk: PairChunk, quaternion: np.ndarray) -> np.ndarray:
        """(K, pair_size) uint8: each pair's six message records, back to back."""
        count = len(chunk)
        block = np.empty((count, self.pair_size), dtype=np.uint8)
        block[:] = self._pair_template
        log = np.ascontiguousarray(chunk.log_ns, dtype="<u8").view(np.uint8).reshape(count, 8)
        stamp = np.empty((count, 2), dtype="<u4")
        np.floor_divide(chunk.stamp_ns, 1_000_000_000, out=stamp[:, 0], casting="unsafe")
        np.remainder(chunk.stamp_ns, 1_000_000_000, out=stamp[:, 1], casting="unsafe")
        stamp_bytes = stamp.view(np.uint8)
        for connection, base in zip(self._connections, self._bases, strict=True):
            topic = connection.topic[1:]
            layout = self.templates.layouts[topic]
            block[:, base + 15:base + 23] = log
            block[:, base + 23:base + 31] = log
            body = base + _RECORD_HEAD
            if layout.stamp_at >= 0:
                block[:, body + layout.stamp_at:body + layout.stamp_at + 8] = stamp_bytes
            values = np.ascontiguousarray(message_values(chunk, topic, quaternion),
                                          dtype="<f8")
            at = body + layout.values_at
            block[:, at:at + 8 * layout.count] = values.view(np.uint8)
        return block

    def commit(self, blocks: list[_Block]) -> None:
        """Write prepared chunks (:meth:`prepare`) into the file, in order."""
        writer = self._writer
        for item in blocks:
            writer.storage.write_chunk(memoryview(item.records).cast("B"), item.index,
                                       item.start_ns, item.end_ns)
            for connection in self._connections:
                writer.counts[connection.id] += item.count
            writer.min_timestamp = min(writer.min_timestamp, item.start_ns)
            writer.max_timestamp = max(writer.max_timestamp, item.end_ns)
            self.messages += item.count * len(self._connections)

    def close(self) -> None:
        """Finish the file (summary, footer) and put it and metadata.yaml in ``out_dir``."""
        self._writer.close()
        (self._staging / BAG_FILE).replace(self.out_dir / BAG_FILE)
        (self._staging / "metadata.yaml").replace(self.out_dir / "metadata.yaml")
        self._staging.rmdir()

    def abort(self) -> None:
        """Drop what was written."""
        self._writer.abort()
        shutil.rmtree(self._staging, ignore_errors=True)
