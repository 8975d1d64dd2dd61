"""A recording longer than ``--split-minutes``: several tasks that give the outputs of one.

The estimator, the stamp counters, the pairing and the staleness judge carry state from
each message to the next, so a part of a recording cannot start from nothing. Three steps:

1. ``plan_parts(task, minutes)`` (one task per recording): the analysis without its tables
   (``analysis.analyze.Segment(tables=False)``: the pipeline, the statistics, ``summary.json``,
   ``inputs.parquet`` and the plots, exactly those of the whole run), its batches cut at
   the first message logged ``minutes``, ``2 * minutes``, ... after the first one, and the
   pipeline's state (``CooperationPipeline.snapshot``) taken at each cut and written
   beside the parts (``OUT/.<name>.split/state-<k>.pickle``). This pass costs all but the
   formatting and writing of the tables (80 % of one task: docs/analysis.md, "Long
   recordings in parts"). A recording that is not longer than ``minutes``, is up to date,
   could not be read whole (exit 2 or 3: its problems are reported by the one task it
   becomes) or has a single part gives None: it is one task as before.
2. ``run_part(part)`` (the parts, in parallel with every other task): messages
   ``[first, end)`` of the reading order, the pipeline resumed from the state at ``first``,
   the tables only (``Segment(summary=False)``), into ``OUT/.<name>.split/part-<k>/``.
3. ``join_parts(plan, results)`` (one task per recording): the parts' tables joined in
   order into the recording's folder, renamed into place as a single task's: ``relative.csv``
   their rows after one header (rows are formatted one by one: the same bytes),
   ``relative.parquet`` their rows (the same values), ``relative.mcap`` their pairs' message
   records, read back from the parts' chunks, written again by ``RelativeBagWriter``, which
   cuts chunks every 1024 pairs whatever blocks the pairs come in: the same bytes as one
   task's file; then the partition and the record, as ``task.run_task``. A part that failed
   (a worker's bug, a file system error) makes the recording one task again.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from coop_kinematics.fleet.task import Task, fingerprint, finish_task, run_task, up_to_date

if TYPE_CHECKING:
    from coop_kinematics.analysis.recording import MessageBatch

__all__ = ["Part", "join_parts", "plan_parts", "run_part"]


@dataclass(frozen=True)
class Part:
    """One part of a recording (plain data: sent to a process or a worker): messages
    ``first`` to ``end`` (None: the last) in reading order, the file holding the pipeline's
    state after the messages before it (pickled; None for the first part), the
    recording's first log time."""

    task: Task
    index: int
    first: int
    end: int | None
    origin_ns: int
    state_file: str | None


def split_dir(task: Task) -> Path:
    """``OUT/.<name>.split/``: the parts' folders and the summary pass's."""
    return Path(task.out) / f".{task.name}.split"


def _cut_every(step_ns: int, directory: Path, cuts: list[tuple[int, str]], pipeline: Any
               ) -> Callable[[Iterator[MessageBatch]], Iterator[MessageBatch]]:
    """Batches cut before the first message logged ``step_ns``, ``2 * step_ns``, ... after the
    first one (the next cut after the first message at or past the last), the pipeline's
    state written at each into ``directory/state-<k>.pickle`` and (position, file) appended
    to ``cuts``: when the pipeline asks for what follows a cut, it has taken everything
    before it. (A few MB each, mostly the waiting states' rows: in files, not in memory or
    in the tasks.)"""

    def cut(batches: Iterator[MessageBatch]) -> Iterator[MessageBatch]:
        position = 0  # messages yielded
        next_ns: int | None = None
        for batch in batches:
            if next_ns is None:
                next_ns = int(batch.log_ns[0]) + step_ns
            while True:
                k = int(np.searchsorted(batch.log_ns, next_ns, side="left"))
                if k >= len(batch):
                    break
                if k:
                    yield batch.part(0, k)
                    position += k
                    batch = batch.part(k, len(batch))
                path = directory / f"state-{len(cuts) + 1}.pickle"
                path.write_bytes(pickle.dumps(pipeline.snapshot(),
                                              protocol=pickle.HIGHEST_PROTOCOL))
                cuts.append((position, str(path)))
                first_ns = int(batch.log_ns[0])
                next_ns += step_ns * (1 + (first_ns - next_ns) // step_ns)
            yield batch
            position += len(batch)

    return cut


def plan_parts(task: Task, minutes: float) -> list[Part] | None:
    """Step 1 (module docstring): the recording's parts, or None for one task."""
    from coop_kinematics.analysis.analyze import EXIT_OK, Segment, analyze_recording
    from coop_kinematics.analysis.pipeline import CooperationPipeline
    from coop_kinematics.analysis.recording import RecordingError, open_recording

    if not task.force and up_to_date(task, fingerprint(task)) is not None:
        return None
    step_ns = round(minutes * 60e9)
    try:
        recording = open_recording(task.recording, task.tool_topic, task.part_topic)
    except RecordingError:
        return None
    directory = split_dir(task)
    try:
        if recording.start_ns is None or recording.end_ns - recording.start_ns <= step_ns:
            return None
        pipeline = CooperationPipeline(task.values)
        cuts: list[tuple[int, str]] = []
        shutil.rmtree(directory, ignore_errors=True)
        directory.mkdir(parents=True)
        result = analyze_recording(recording, pipeline, directory / "summary", progress=False,
                                   plots=task.plots,
                                   segment=Segment(_cut_every(step_ns, directory, cuts,
                                                              pipeline), tables=False))
    except Exception:  # whatever fails: the one task says it
        result = None
    finally:
        recording.close()
    if result is None or result.exit_code != EXIT_OK or not cuts:
        shutil.rmtree(directory, ignore_errors=True)
        return None
    origin_ns = result.summary["recording"]["log_time"]["first_ns"]
    starts: list[tuple[int, str | None]] = [(0, None), *cuts]
    ends = [position for position, _ in cuts] + [None]
    return [Part(task, k, first, end, origin_ns, state)
            for k, ((first, state), end) in enumerate(zip(starts, ends, strict=True))]


def _messages(first: int, end: int | None
              ) -> Callable[[Iterator[MessageBatch]], Iterator[MessageBatch]]:
    """Batches of messages ``first`` to ``end`` (in reading order) only; reading stops
    after ``end``."""

    def take(batches: Iterator[MessageBatch]) -> Iterator[MessageBatch]:
        position = 0
        for batch in batches:
            count = len(batch)
            low = max(first - position, 0)
            high = count if end is None else min(end - position, count)
            if low < high:
                yield batch if (low, high) == (0, count) else batch.part(low, high)
            position += count
            if end is not None and position >= end:
                return

    return take


def _part_dir(part: Part) -> Path:
    return split_dir(part.task) / f"part-{part.index}"


def run_part(part: Part) -> dict[str, Any]:
    """Step 2: the part's tables; ``exit_status`` and ``error`` of its analysis."""
    from coop_kinematics.analysis.analyze import EXIT_BAD_INPUT, Segment, analyze_recording
    from coop_kinematics.analysis.pipeline import CooperationPipeline
    from coop_kinematics.analysis.recording import open_recording

    task = part.task
    try:
        state = (None if part.state_file is None
                 else pickle.loads(Path(part.state_file).read_bytes()))
        recording = open_recording(task.recording, task.tool_topic, task.part_topic)
        try:
            result = analyze_recording(
                recording, CooperationPipeline(task.values), _part_dir(part), progress=False,
                plots=False, segment=Segment(_messages(part.first, part.end), state,
                                             part.origin_ns, summary=False))
        finally:
            recording.close()
    except Exception as exc:  # whatever fails: the recording becomes one task
        return {"exit_status": EXIT_BAD_INPUT, "error": f"{type(exc).__name__}: {exc}"}
    return {"exit_status": result.exit_code, "error": result.error}


def _join_csv(parts: Sequence[Path], path: Path) -> None:
    from coop_kinematics.analysis.analyze import CSV_FILE

    with path.open("wb") as out:
        for k, part in enumerate(parts):
            with (part / CSV_FILE).open("rb") as stream:
                if k:
                    stream.readline()  # the header, once
                shutil.copyfileobj(stream, out, 1 << 20)


def _join_parquet(parts: Sequence[Path], path: Path) -> None:
    import pyarrow.parquet as pq

    from coop_kinematics.analysis.parquet_out import (
        RELATIVE_FILE,
        RELATIVE_WRITE_OPTIONS,
        ROW_GROUP,
    )

    schema = pq.read_schema(parts[0] / RELATIVE_FILE)
    with pq.ParquetWriter(str(path), schema, **RELATIVE_WRITE_OPTIONS) as writer:
        for part in parts:
            writer.write_table(pq.read_table(part / RELATIVE_FILE, schema=schema),
                               row_group_size=ROW_GROUP)


def _join_mcap(parts: Sequence[Path], directory: Path, values: dict[str, Any]) -> None:
    """The parts' pairs, in order, through one ``RelativeBagWriter`` (relative.mcap and
    metadata.yaml in ``directory``)."""
    import pyarrow.parquet as pq
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader

    from coop_kinematics.analysis.bag_writer import BAG_FILE, PairRecords, RelativeBagWriter
    from coop_kinematics.analysis.messages import OutputTemplates
    from coop_kinematics.analysis.parquet_out import RELATIVE_FILE
    from coop_kinematics.analysis.pipeline import CooperationPipeline

    pipeline = CooperationPipeline(values)
    bag = RelativeBagWriter(directory, OutputTemplates(pipeline.part_frame, pipeline.tool_frame,
                                                       pipeline.n_joints))
    try:
        for part in parts:
            log_ns = pq.read_table(part / RELATIVE_FILE, columns=["log_ns"]).column(0)
            log_ns = log_ns.to_numpy()
            done = 0
            with (part / BAG_FILE).open("rb") as stream:
                indexes = make_reader(stream).get_summary().chunk_indexes
                for index in sorted(indexes, key=lambda x: x.chunk_start_offset):
                    # the chunk record alone (its message indexes are not read: written again)
                    stream.seek(index.chunk_start_offset)
                    chunk = next(iter(StreamReader(stream, skip_magic=True,
                                                   emit_chunks=True).records))
                    pairs = np.frombuffer(chunk.data, dtype=np.uint8).reshape(-1, bag.pair_size)
                    bag.commit(PairRecords(pairs, log_ns[done:done + pairs.shape[0]]))
                    done += pairs.shape[0]
            if done != log_ns.shape[0]:
                raise RuntimeError(f"{part}: {done} pairs in {BAG_FILE}, {log_ns.shape[0]} "
                                   f"in {RELATIVE_FILE}")
    except BaseException:
        bag.abort()
        raise
    bag.close()


def join_parts(plan: list[Part], results: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Step 3: the recording's outputs from its parts' (module docstring); the same result
    as ``task.run_task``, with ``parts``: how many."""
    from coop_kinematics.analysis.analyze import CSV_FILE, EXIT_OK, SUMMARY_FILE
    from coop_kinematics.analysis.parquet_out import RELATIVE_FILE

    task = plan[0].task
    directory = split_dir(task)
    if any(result["exit_status"] != EXIT_OK for result in results):
        shutil.rmtree(directory, ignore_errors=True)
        return run_task(task)
    out = Path(task.out)
    staging = out / f".{task.name}.partial-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    shutil.copytree(directory / "summary", staging)
    parts = [_part_dir(part) for part in plan]
    try:
        _join_csv(parts, staging / CSV_FILE)
        _join_parquet(parts, staging / RELATIVE_FILE)
        _join_mcap(parts, staging, task.values)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    target = out / task.name
    if target.exists():
        shutil.rmtree(target)
    staging.replace(target)
    shutil.rmtree(directory, ignore_errors=True)
    summary = json.loads((target / SUMMARY_FILE).read_text())
    return {**finish_task(task, fingerprint(task), EXIT_OK, "", summary, []),
            "parts": len(plan)}
