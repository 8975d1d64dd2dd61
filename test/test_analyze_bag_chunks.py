"""MCAP recordings read a chunk at a time (analysis/recording.py) give exactly what the mcap
library's own per-message reader gives (``McapReader.iter_messages(log_time_order=True)``,
an independent reading of the same file): the same messages in the same order; a chunk that
cannot be read is skipped, and exactly its messages are missing (found from its own message
index in the file), with a note; rosbags' reader agrees on the intact recordings.

Recordings: chunks in time order with a third topic interleaved, chunks whose time ranges
overlap (with ties in log time across and within chunks), messages out of log-time order
within a chunk, zstd-compressed chunks, per-message compression (read by rosbags), a single
``.mcap`` file, a chunk failing its checksum, every chunk failing it, and a chunk whose
records do not walk.
"""

from __future__ import annotations

import itertools
import struct
from pathlib import Path

import numpy as np
import pytest

from coop_kinematics.analysis.recording import open_recording
from coop_kinematics.testing.recordings import joint_state_cdr, typestore

TOPICS = ("/tool/joint_states", "/part/joint_states")
T0 = 1_700_000_000_000_000_000
NAMES = {TOPICS[0]: [f"j{k}" for k in range(40)], TOPICS[1]: ["q5", "q6"]}


def _write(path: Path, messages, compression=None) -> Path:
    """A rosbag2 directory (MCAP) of ``(topic, log_ns, data)`` in write order; rosbags
    closes a chunk per MiB, in write order, so log times that go back make chunks overlap."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typestore()
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    if compression is not None:
        writer.set_compression(*compression)
    with writer:
        connections: dict[str, object] = {}
        for topic, log_ns, data in messages:
            if topic not in connections:
                msgtype = ("std_msgs/msg/String" if topic == "/other"
                           else "sensor_msgs/msg/JointState")
                connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(connections[topic], int(log_ns), data)
    return path


def _joint_state(topic: str, k: int) -> bytes:
    names = NAMES[topic]
    return joint_state_cdr(T0 + k * 1_000_000, names, np.full(len(names), k * 1e-3))


def _stream(count: int, offset_ns: int = 0, step_ns: int = 1_000_000, part_lag_ns: int = 0):
    for k in range(count):
        for topic, lag in zip(TOPICS, (0, part_lag_ns), strict=True):
            yield topic, T0 + offset_ns + k * step_ns + lag, _joint_state(topic, k)


def _other() -> bytes:
    store = typestore()
    return bytes(store.serialize_cdr(store.types["std_msgs/msg/String"](data="x" * 50),
                                     "std_msgs/msg/String"))


def _chunk_offsets(data: bytes) -> list[int]:
    pos, chunks = 8, []
    while pos < len(data):
        opcode = data[pos]
        (size,) = struct.unpack_from("<Q", data, pos + 1)
        if opcode == 0x06:
            chunks.append(pos)
        if opcode == 0x0F:
            break
        pos += 9 + size
    return chunks


def _mcap(path: Path) -> Path:
    return next(path.glob("*.mcap"))


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict[str, Path]:
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

    base = tmp_path_factory.mktemp("chunks")
    paths = {}

    def in_order():  # no two messages at the same log time
        for item in _stream(3000, part_lag_ns=300_000):
            yield item
            if item[0] == TOPICS[1] and item[1] % 7 == 0:
                yield "/other", item[1], _other()

    paths["in_order"] = _write(base / "in_order", in_order())
    paths["ties"] = _write(base / "ties", _stream(3000))  # chunks may end and start at a tie

    def overlapping():  # two passes over the same time span, one shifted by 0.5 ms, ties
        yield from _stream(1500, 0, 2_000_000)
        yield from _stream(1500, 1_000_000, 2_000_000)
        yield from _stream(300, 0, 2_000_000)

    paths["overlapping"] = _write(base / "overlapping", overlapping())

    def shuffled():  # log times out of order within a chunk, with repeats
        rng = np.random.default_rng(5)
        items = list(_stream(300))
        logs = [T0 + int(v) * 1_000_000 for v in rng.integers(0, 200, len(items))]
        for (topic, _, data), log_ns in zip(items, logs, strict=True):
            yield topic, log_ns, data

    paths["shuffled"] = _write(base / "shuffled", shuffled())
    paths["zstd_chunks"] = _write(base / "zstd_chunks", _stream(3000),
                                  (CompressionMode.STORAGE, CompressionFormat.ZSTD))
    paths["zstd_messages"] = _write(base / "zstd_messages", _stream(1500),
                                    (CompressionMode.MESSAGE, CompressionFormat.ZSTD))
    paths["single_file"] = _mcap(paths["in_order"])
    # damaged where chunks end and start at a tie: rosbags raises before the tied messages
    data = _mcap(paths["ties"]).read_bytes()
    chunks = _chunk_offsets(data)
    assert len(chunks) >= 3
    for name, which in (("checksum", [chunks[1]]), ("all_checksums", chunks)):
        damaged = bytearray(data)
        for offset in which:
            struct.pack_into("<I", damaged, offset + 9 + 24, 0xDEADBEEF)
        (base / f"{name}.mcap").write_bytes(bytes(damaged))
        paths[name] = base / f"{name}.mcap"
    # a chunk whose CRC is off (0) and one of its records claims to run past the chunk
    data = _mcap(paths["in_order"]).read_bytes()
    chunks = _chunk_offsets(data)
    broken = bytearray(data)
    offset = chunks[2]
    struct.pack_into("<I", broken, offset + 9 + 24, 0)
    (compression_len,) = struct.unpack_from("<I", broken, offset + 9 + 28)
    records = offset + 9 + 32 + compression_len + 8
    struct.pack_into("<Q", broken, records + 1, 10**9)
    (base / "broken_record.mcap").write_bytes(bytes(broken))
    paths["broken_record"] = base / "broken_record.mcap"
    return paths


def _read(path: Path, size: int = 1000) -> tuple:
    recording = open_recording(path, *TOPICS)
    try:
        batches = list(recording.batches(size))
    finally:
        recording.close()
    messages = [m for batch in batches for m in batch.messages()]
    return messages, recording.problems, recording.read_counts


def _lost(path: Path, damaged: list[int]) -> set[tuple[int, int]]:
    """(channel id, log time) of the messages in the chunks at byte offsets ``damaged``,
    from their message index records (read by the mcap library)."""
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader

    lost = set()
    with path.open("rb") as stream:
        indexes = make_reader(stream).get_summary().chunk_indexes
        for index in indexes:
            if index.chunk_start_offset not in damaged:
                continue
            for channel, offset in index.message_index_offsets.items():
                stream.seek(offset)
                record = next(iter(StreamReader(stream, skip_magic=True).records))
                lost |= {(channel, log_ns) for log_ns, _ in record.records}
    return lost


def _library(path: Path, intact: Path | None = None, damaged: list[int] = ()) -> list:
    """The robots' messages as the mcap library reads them (from ``intact``, the file before
    it was damaged), without those of the chunks at ``damaged``."""
    from mcap.reader import make_reader

    source = intact or path
    files = sorted(source.glob("*.mcap")) if source.is_dir() else [source]
    roles = {TOPICS[0]: 0, TOPICS[1]: 1}
    lost = _lost(files[0], list(damaged)) if damaged else set()
    out = []
    for file in files:
        with file.open("rb") as stream:
            out += [(roles[c.topic], m.log_time, bytes(m.data))
                    for _, c, m in make_reader(stream).iter_messages(log_time_order=True)
                    if c.topic in roles and (c.id, m.log_time) not in lost]
    return out


def _rosbags(path: Path) -> list:
    from rosbags.highlevel import AnyReader

    roles = {TOPICS[0]: 0, TOPICS[1]: 1}
    with AnyReader([path], default_typestore=typestore()) as reader:
        wanted = [c for c in reader.connections if c.topic in roles]
        return [(roles[c.topic], log_ns, bytes(raw))
                for c, log_ns, raw in reader.messages(connections=wanted)]


DAMAGED = {"checksum": ("ties", [1]), "all_checksums": ("ties", None),
           "broken_record": ("in_order", [2])}
CASES = ["in_order", "ties", "overlapping", "shuffled", "zstd_chunks", "zstd_messages",
         "single_file", *DAMAGED]


@pytest.mark.parametrize("case", CASES)
def test_chunks_give_the_mcap_librarys_messages_in_its_order(recordings, case):
    messages, problems, counts = _read(recordings[case])
    if case in DAMAGED:
        source, which = DAMAGED[case]
        intact = _mcap(recordings[source])
        chunks = _chunk_offsets(intact.read_bytes())
        damaged = chunks if which is None else [chunks[k] for k in which]
        expected = _library(recordings[case], intact, damaged)
        assert len(problems) >= len(damaged), problems
        assert all("unreadable" in p or "could not be read" in p for p in problems), problems
    elif case == "zstd_messages":  # compressed per message: rosbags reads it
        expected = _rosbags(recordings[case])
        assert problems == []
    else:
        expected = _library(recordings[case])
        assert expected == _rosbags(recordings[case])
        assert problems == []
    assert messages == expected
    assert counts == [sum(1 for r, _, _ in expected if r == role) for role in (0, 1)]
    assert (case == "all_checksums") == (not expected)


def test_batches_of_any_size_hold_the_same_messages(recordings):
    reference, _, _ = _read(recordings["overlapping"])
    for size in (1, 7, 1000, 10**6):
        assert _read(recordings["overlapping"], size)[0] == reference


def test_overlapping_recording_really_has_overlapping_chunks(recordings):
    from mcap.reader import make_reader

    with _mcap(recordings["overlapping"]).open("rb") as stream:
        chunks = sorted(make_reader(stream).get_summary().chunk_indexes,
                        key=lambda c: c.message_start_time)
    assert any(b.message_start_time <= a.message_end_time
               for a, b in itertools.pairwise(chunks))


def test_without_numba_the_chunks_give_the_same_messages(recordings):
    """The plain-Python walk of a chunk (COOP_KINEMATICS_NO_NUMBA=1) reads what the compiled
    one reads (bytes indexed as numpy uint8: no shift may overflow)."""
    import hashlib
    import os
    import subprocess
    import sys

    path = recordings["overlapping"]
    code = ("import hashlib, sys; from coop_kinematics.analysis.recording import "
            "open_recording; r = open_recording(sys.argv[1], *sys.argv[2:]); "
            "print(hashlib.sha256(repr(list(r.messages())).encode()).hexdigest())")
    result = subprocess.run([sys.executable, "-c", code, str(path), *TOPICS],
                            capture_output=True, text=True, check=False, timeout=300,
                            env={**os.environ, "COOP_KINEMATICS_NO_NUMBA": "1"})
    assert result.returncode == 0, result.stderr
    expected = hashlib.sha256(repr(_read(path)[0]).encode()).hexdigest()
    assert result.stdout.strip() == expected
