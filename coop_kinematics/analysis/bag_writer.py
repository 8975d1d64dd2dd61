"""``relative.mcap``: the analysis' outputs as a rosbag2 bag that ``ros2 bag play`` plays.

``RelativeBagWriter(out_dir, templates)`` writes ``out_dir/relative.mcap`` and
``out_dir/metadata.yaml``, so both ``ros2 bag play out_dir/relative.mcap`` (a single
storage file, whose own ``rosbag2`` metadata record and summary describe it) and
``ros2 bag play out_dir`` (a bag directory whose one storage file is ``relative.mcap``)
work. The file is what rosbag2's MCAP storage writes: profile ``ros2``, ``ros2msg`` schemas
from the Jazzy type store (rosbags' ``Typestore.generate_msgdef``), channel metadata
``offered_qos_profiles``, one uncompressed chunk per ``pairs_per_chunk`` pairs with its
message indexes (whatever blocks the pairs come in: the file depends on the pairs only, not
on the input's batches or files), and a summary (schemas, channels, statistics, chunk
indexes, the metadata index, summary offsets) and footer.

Every record is written by the ``mcap`` library's own record classes
(``mcap.records``, framed by ``mcap.data_stream.RecordBuilder``), with one difference in
how messages get into a chunk: the library's ``Writer.add_message`` costs about 5 µs per
message, 18 s for the 3.6 million messages of ten minutes at 1 kHz (more than the whole
analysis may take, docs/analysis.md); here the message records of a chunk of pairs are laid
out by numpy in one go (:meth:`RelativeBagWriter.prepare`), from a record of each topic
written once by ``mcap.records.Message.write`` with its template bytes, the places of the
log and publish times found by sentinel values.

Topics are the node's output names in the root namespace (``/relative_pose``, ...), as
``ros2 bag record`` would have recorded the node. Each message is logged at the log time
of the input that completed its pair (when the live node would have published it);
``header.stamp`` is the newer stamp of the pair.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import yaml

from coop_kinematics.analysis.messages import OutputTemplates
from coop_kinematics.analysis.pipeline import PairChunk
from coop_kinematics.output_messages import RELATIVE_OUTPUT_MESSAGES

__all__ = ["BAG_FILE", "PairRecords", "RelativeBagWriter"]

BAG_FILE = "relative.mcap"
_MAGIC = b"\x89MCAP0\r\n"  # the MCAP magic, before the header and after the footer
_LOG_SENTINEL, _PUBLISH_SENTINEL = 0x0123456789ABCDEF, 0x0FEDCBA987654321
# PyYAML's libyaml emitter where built with it: the same text as the Python one, 8x faster
# (0.04 s of the 0.2 s a 10 s recording's analysis takes, measured 2026-12-25)
_YAML_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def recorded_qos(depth: int = 10) -> list[dict[str, Any]]:
    """The node's output QoS (reliable, volatile, keep last ``depth``; the rmw's infinite
    durations as 0) as rosbag2 records it in ``offered_qos_profiles``."""
    infinite = {"sec": 0, "nsec": 0}
    return [{"avoid_ros_namespace_conventions": False, "deadline": infinite, "depth": depth,
             "durability": "volatile", "history": "keep_last", "lifespan": infinite,
             "liveliness": "automatic", "liveliness_lease_duration": infinite,
             "reliability": "reliable"}]


def _record(record: Any) -> bytes:
    """One MCAP record's bytes, as the mcap library writes it."""
    from mcap.data_stream import RecordBuilder

    builder = RecordBuilder()
    record.write(builder)
    return bytes(builder.end())


def _message_index(channel: int, entries: np.ndarray) -> bytes:
    """A message index record (``mcap.records.MessageIndex``: channel id, then its (log
    time, offset) entries), framed by the library's ``RecordBuilder``, the entries written
    as one array instead of two calls per entry."""
    from mcap.data_stream import RecordBuilder
    from mcap.opcode import Opcode

    builder = RecordBuilder()
    builder.start_record(Opcode.MESSAGE_INDEX)
    builder.write2(channel)
    data = np.ascontiguousarray(entries, dtype="<u8").tobytes()
    builder.write4(len(data))
    builder.write(data)
    builder.finish_record()
    return bytes(builder.end())


@dataclass
class PairRecords:
    """Pairs laid out for the file: the message records of ``count`` pairs (one row each)
    and the log time of each pair."""

    records: np.ndarray
    log_ns: np.ndarray

    @property
    def count(self) -> int:
        return int(self.log_ns.shape[0])


class RelativeBagWriter:
    """Writes the six outputs of every pair (see the module docstring)."""

    def __init__(self, out_dir: Path, templates: OutputTemplates, qos_depth: int = 10,
                 pairs_per_chunk: int = 1024) -> None:
        from mcap.records import Channel, Header, Message, Schema

        self.out_dir = Path(out_dir)
        self.templates = templates
        self.pairs_per_chunk = int(pairs_per_chunk)
        self._qos = recorded_qos(qos_depth)
        self._file: BinaryIO = (self.out_dir / BAG_FILE).open("wb")
        self._file.write(_MAGIC)
        self._file.write(_record(Header(profile="ros2", library="coop_kinematics analyze_bag")))
        store = templates.store
        self._schemas: list[Any] = []
        self._channels: list[Any] = []
        self._types: dict[str, str] = {}  # topic -> type
        schema_ids: dict[str, int] = {}
        qos_text = yaml.dump(self._qos, Dumper=_YAML_DUMPER,
                             default_flow_style=False).rstrip("\n")
        for name, spec in RELATIVE_OUTPUT_MESSAGES.items():
            if spec.type_name not in schema_ids:
                text, _ = store.generate_msgdef(spec.type_name, ros_version=2)
                encoding = "ros2idl" if text.startswith("=" * 80 + "\nIDL: ") else "ros2msg"
                schema_ids[spec.type_name] = len(schema_ids) + 1
                self._schemas.append(Schema(id=schema_ids[spec.type_name], name=spec.type_name,
                                            encoding=encoding, data=text.encode()))
            self._channels.append(Channel(id=len(self._channels) + 1, topic=f"/{name}",
                                          message_encoding="cdr",
                                          schema_id=schema_ids[spec.type_name],
                                          metadata={"offered_qos_profiles": qos_text}))
            self._types[f"/{name}"] = spec.type_name
        for record in (*self._schemas, *self._channels):
            self._file.write(_record(record))
        # one pair = the six message records back to back, each the library's record of its
        # template; where each starts, and where its times and stamp sit
        self._bases: list[int] = []
        self._times_at: list[tuple[int, int]] = []
        records = []
        position = 0
        for channel in self._channels:
            layout = templates.layouts[channel.topic[1:]]
            record = _record(Message(channel_id=channel.id, sequence=0,
                                     log_time=_LOG_SENTINEL, publish_time=_PUBLISH_SENTINEL,
                                     data=layout.data))
            self._bases.append(position)
            self._times_at.append((record.index(struct.pack("<Q", _LOG_SENTINEL)),
                                   record.index(struct.pack("<Q", _PUBLISH_SENTINEL))))
            records.append(np.frombuffer(record, dtype=np.uint8))
            position += len(record)
        self._data_at = [len(r) - len(templates.layouts[c.topic[1:]].data)
                         for r, c in zip(records, self._channels, strict=True)]
        self.pair_size = position
        self._pair_template = np.concatenate(records)
        self._chunk_indexes: list[Any] = []
        self._pending: PairRecords | None = None  # the pairs of a chunk not full yet
        self._start_ns: int | None = None
        self._end_ns = 0
        self.pairs = 0

    @property
    def messages(self) -> int:
        """Messages written so far."""
        return self.pairs * len(self._channels)

    def prepare(self, chunk: PairChunk, quaternion: np.ndarray) -> PairRecords:
        """``chunk``'s messages laid out but not written: no state is touched, so chunks
        may be prepared in any thread and order; :meth:`commit` writes them (in the pairs'
        order)."""
        return PairRecords(self._records(chunk, quaternion) if len(chunk) else
                      np.empty((0, self.pair_size), dtype=np.uint8),
                      np.ascontiguousarray(chunk.log_ns, dtype=np.int64))

    def _records(self, chunk: PairChunk, quaternion: np.ndarray) -> np.ndarray:
        """(K, pair_size) uint8: each pair's six message records, back to back."""
        count = len(chunk)
        block = np.empty((count, self.pair_size), dtype=np.uint8)
        block[:] = self._pair_template
        log = np.ascontiguousarray(chunk.log_ns, dtype="<u8").view(np.uint8).reshape(count, 8)
        for channel, base, (log_at, publish_at), data_at in zip(
                self._channels, self._bases, self._times_at, self._data_at, strict=True):
            topic = channel.topic[1:]
            block[:, base + log_at:base + log_at + 8] = log
            block[:, base + publish_at:base + publish_at + 8] = log
            self.templates.fill_into(block[:, base + data_at:base + data_at
                                           + self.templates.size(topic)],
                                     topic, chunk, quaternion)
        return block

    def commit(self, block: PairRecords) -> None:
        """Add prepared pairs (:meth:`prepare`, or the records of pairs of an earlier file
        and their log times) in order. The file gets one chunk per ``pairs_per_chunk``
        pairs whatever the blocks' sizes (the last chunk, written by :meth:`close`, may
        hold fewer): its bytes depend on the pairs only, not on how they came in."""
        records, log_ns = block.records, block.log_ns
        size = self.pairs_per_chunk
        if self._pending is not None:
            need = size - self._pending.count
            records = np.concatenate((self._pending.records, records[:need]))
            log_ns = np.concatenate((self._pending.log_ns, log_ns[:need]))
            self._pending = None
            if log_ns.shape[0] < size:
                self._pending = PairRecords(records, log_ns)
                return
            self._write_chunk(records, log_ns)
            records, log_ns = block.records[need:], block.log_ns[need:]
        full = log_ns.shape[0] // size * size
        for first in range(0, full, size):
            self._write_chunk(records[first:first + size], log_ns[first:first + size])
        if full < log_ns.shape[0]:
            self._pending = PairRecords(records[full:], log_ns[full:])

    def _write_chunk(self, records: np.ndarray, log_ns: np.ndarray) -> None:
        """One chunk of pairs and its message indexes."""
        from mcap.records import Chunk, ChunkIndex

        count = log_ns.shape[0]
        start_ns, end_ns = int(log_ns.min()), int(log_ns.max())
        data = memoryview(np.ascontiguousarray(records)).cast("B")
        start = self._file.tell()
        self._file.write(_record(Chunk(compression="", data=data,
                                       message_start_time=start_ns,
                                       message_end_time=end_ns,
                                       uncompressed_crc=0,  # (optional: 0)
                                       uncompressed_size=len(data))))
        chunk_end = self._file.tell()
        offsets = {}
        for channel, base in zip(self._channels, self._bases, strict=True):
            entries = np.empty((count, 2), dtype=np.uint64)
            entries[:, 0] = log_ns
            entries[:, 1] = np.arange(count, dtype=np.uint64) * self.pair_size + base
            offsets[channel.id] = self._file.tell()
            self._file.write(_message_index(channel.id, entries))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=start_ns, message_end_time=end_ns,
            chunk_start_offset=start, chunk_length=chunk_end - start,
            message_index_offsets=offsets, message_index_length=self._file.tell()
            - chunk_end, compression="", compressed_size=len(data),
            uncompressed_size=len(data)))
        self._start_ns = start_ns if self._start_ns is None else min(self._start_ns, start_ns)
        self._end_ns = max(self._end_ns, end_ns)
        self.pairs += count

    def _bag_information(self) -> dict[str, Any]:
        """``rosbag2_bagfile_information`` of the bag (rosbag2's metadata, version 9)."""
        start = self._start_ns or 0
        duration = {"nanoseconds": self._end_ns - start if self.pairs else 0}
        started = {"nanoseconds_since_epoch": start}
        store = self.templates.store
        return {
            "compression_format": "", "compression_mode": "", "custom_data": None,
            "duration": duration,
            "files": [{"duration": duration, "message_count": self.messages,
                       "path": BAG_FILE, "starting_time": started}],
            "message_count": self.messages, "relative_file_paths": [BAG_FILE],
            "ros_distro": "jazzy", "starting_time": started, "storage_identifier": "mcap",
            "topics_with_message_count": [
                {"message_count": self.pairs,
                 "topic_metadata": {"name": topic, "offered_qos_profiles": self._qos,
                                    "serialization_format": "cdr", "type": msgtype,
                                    "type_description_hash": store.hash_rihs01(msgtype)}}
                for topic, msgtype in self._types.items()],
            "version": 9,
        }

    def close(self) -> None:
        """Finish the file (metadata record, summary, footer) and write metadata.yaml."""
        from mcap.opcode import Opcode
        from mcap.records import (
            DataEnd,
            Footer,
            Metadata,
            MetadataIndex,
            Statistics,
            SummaryOffset,
        )

        if self._pending is not None:
            self._write_chunk(self._pending.records, self._pending.log_ns)
            self._pending = None
        information = {"rosbag2_bagfile_information": self._bag_information()}
        text = yaml.dump(information, Dumper=_YAML_DUMPER, default_flow_style=False)
        file = self._file
        metadata_at = file.tell()
        file.write(_record(Metadata(name="rosbag2",
                                    metadata={"serialized_metadata": text})))
        metadata_length = file.tell() - metadata_at
        file.write(_record(DataEnd(data_section_crc=0)))
        summary_start = file.tell()
        statistics = Statistics(
            message_count=self.messages, schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=0, metadata_count=1,
            chunk_count=len(self._chunk_indexes), message_start_time=self._start_ns or 0,
            message_end_time=self._end_ns,
            channel_message_counts={c.id: self.pairs for c in self._channels})
        groups = [(Opcode.SCHEMA, self._schemas), (Opcode.CHANNEL, self._channels),
                  (Opcode.STATISTICS, [statistics]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
                  (Opcode.METADATA_INDEX, [MetadataIndex(offset=metadata_at,
                                                         length=metadata_length,
                                                         name="rosbag2")])]
        summary = bytearray()
        offsets = []
        for opcode, records in groups:
            group_start = summary_start + len(summary)
            for record in records:
                summary += _record(record)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=group_start,
                                         group_length=summary_start + len(summary)
                                         - group_start))
        offsets_start = summary_start + len(summary)
        for offset in offsets:
            summary += _record(offset)
        file.write(summary)
        file.write(_record(Footer(summary_start=summary_start,
                                  summary_offset_start=offsets_start, summary_crc=0)))
        file.write(_MAGIC)
        file.close()
        (self.out_dir / "metadata.yaml").write_text(text)

    def abort(self) -> None:
        """Drop what was written."""
        self._file.close()
        (self.out_dir / BAG_FILE).unlink(missing_ok=True)
