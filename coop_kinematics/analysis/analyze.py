"""One recording in, the analysis' files out:
``analyze_recording(recording, pipeline, out_dir)``.

Order of work, so that a bad input leaves nothing behind: the caller (``analyze_bag``) has
opened and checked the recording (:func:`~coop_kinematics.analysis.recording.open_recording`),
checked the configuration by building the pipeline and decided that ``out_dir`` may be
written; everything is written into a staging directory beside ``out_dir``
(``.<name>.partial-<pid>``), which becomes ``out_dir`` only when the analysis has finished.
A recording in which no message could be read, or only one robot's, leaves nothing.

Files: ``relative.mcap`` + ``metadata.yaml`` (:mod:`.bag_writer`), ``relative.csv``
(:mod:`.csv_out`, columns in :func:`csv_columns`), ``summary.json`` (:func:`summary_text`
prints the same on stdout) and ``plots/*.png`` (:mod:`.plots`).

Exit codes: 0 complete, 2 nothing analysed (``RecordingError``, bad configuration), 3
analysed as far as the recording could be read (``summary["skipped"]`` says what was not).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coop_kinematics.analysis import csv_out, parquet_out
from coop_kinematics.analysis.bag_writer import BAG_FILE, RelativeBagWriter
from coop_kinematics.analysis.messages import OutputTemplates, quaternions
from coop_kinematics.analysis.pipeline import (
    REJECT_REASONS,
    CooperationPipeline,
    InputLog,
    PairChunk,
    PipelineState,
    pipeline_parameters,
)
from coop_kinematics.analysis.plots import write_plots
from coop_kinematics.analysis.recording import MessageBatch, Recording, RecordingError
from coop_kinematics.analysis.report import SERIES, Statistics, pair_series

__all__ = ["EXIT_BAD_INPUT", "EXIT_OK", "EXIT_PARTIAL", "AnalysisResult", "Segment",
           "analyze_recording", "csv_columns", "summary_text"]

EXIT_OK, EXIT_BAD_INPUT, EXIT_PARTIAL = 0, 2, 3
CSV_FILE = "relative.csv"
SUMMARY_FILE = "summary.json"

_INT_COLUMNS = ("stamp_ns", "tool_stamp_ns", "part_stamp_ns", "skew_ns", "log_ns")


@dataclass
class AnalysisResult:
    """What ``analyse`` did: exit code, the summary (None if nothing was written), the
    one-line error (exit 2), the lines about skipped parts (exit 3)."""

    exit_code: int
    out_dir: Path
    summary: dict | None = None
    error: str = ""
    problems: tuple[str, ...] = ()


@dataclass(frozen=True)
class Segment:
    """A recording analysed in parts (``fleet/split.py``): what this analysis of it does.

    ``batches``: applied to the recording's batches (the part's messages, or the whole
    recording cut where the parts begin); ``state``: the pipeline resumed from it first
    (:meth:`~coop_kinematics.analysis.pipeline.CooperationPipeline.resume`); ``origin_ns``:
    the recording's first log time (``time_s``; None: the first message's); ``tables``:
    ``relative.csv``, ``relative.parquet`` and ``relative.mcap`` written; ``summary``:
    ``summary.json``, ``inputs.parquet`` and the plots written."""

    batches: Callable[[Iterator[MessageBatch]], Iterator[MessageBatch]] | None = None
    state: PipelineState | None = None
    origin_ns: int | None = None
    tables: bool = True
    summary: bool = True


WHOLE = Segment()


def csv_columns(pipeline: CooperationPipeline) -> tuple[list[str], list[str]]:
    """(integer column names, float column names) of ``relative.csv``, in file order."""
    floats = ["time_s"]
    floats += [f"pose_{a}" for a in ("x", "y", "z", "qx", "qy", "qz", "qw")]
    for name in ("twist", "twist_part"):
        floats += [f"{name}_{a}" for a in ("vx", "vy", "vz", "wx", "wy", "wz")]
    floats += [f"accel_{a}" for a in ("ax", "ay", "az", "alpha_x", "alpha_y", "alpha_z")]
    floats += ["speed_linear", "speed_angular", "sigma_min"]
    joints = [f"tool_{j}" for j in pipeline.tool_robot.joint_names]
    joints += [f"part_{j}" for j in pipeline.part_robot.joint_names]
    for row in ("vx", "vy", "vz", "wx", "wy", "wz"):
        floats += [f"jacobian_{row}_{joint}" for joint in joints]
    return list(_INT_COLUMNS), floats


def _table_block(chunk: PairChunk, quaternion: np.ndarray, series: np.ndarray,
                 origin_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """A chunk's rows of ``relative.csv`` / ``relative.parquet``: (int64 columns, float64
    columns), in ``csv_columns`` order."""
    count = len(chunk)
    ints = np.stack((chunk.stamp_ns, chunk.tool_stamp_ns, chunk.part_stamp_ns, chunk.skew_ns,
                     chunk.log_ns), axis=1)
    floats = np.concatenate((
        ((chunk.log_ns - origin_ns) * 1e-9)[:, None],
        chunk.pose[:, :3, 3], quaternion, chunk.twist, chunk.twist_part, chunk.accel,
        series[:, 6:9], chunk.jacobian.reshape(count, -1)), axis=1)
    return ints, floats


class _Progress:
    """tqdm on a terminal, nothing otherwise (stdout piped or redirected)."""

    def __init__(self, total: int | None, label: str, enabled: bool) -> None:
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=label, unit=" msgs", unit_scale=True,
                            leave=False, dynamic_ncols=True)

    def update(self, count: int) -> None:
        if self.bar is not None:
            self.bar.update(count)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def analyze_recording(recording: Recording, pipeline: CooperationPipeline,
                      out_dir: Path | str, progress: bool | None = None,
                      label: str | None = None, plots: bool = True,
                      segment: Segment = WHOLE) -> AnalysisResult:
    """Analyse the opened, checked ``recording`` with ``pipeline`` (built from the checked
    parameters) into ``out_dir``, replacing it if it exists (the caller decided that; see
    the module docstring).

    ``plots``: False leaves ``plots/`` out (the PNGs cost about a second to draw, whatever
    the recording's length). ``segment``: the part of a recording analysed in parts
    (:class:`Segment`), else the whole.
    """
    started = time.perf_counter()
    out_dir = Path(out_dir)
    staging = out_dir.parent / f".{out_dir.name}.partial-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    try:
        summary = _analyze_into(recording, pipeline, staging, progress, label, started,
                                plots and segment.summary, segment)
    except RecordingError as exc:
        shutil.rmtree(staging, ignore_errors=True)
        return AnalysisResult(EXIT_BAD_INPUT, out_dir, error=str(exc))
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    if out_dir.exists():
        shutil.rmtree(out_dir)
    staging.replace(out_dir)
    problems = tuple(recording.problems)
    return AnalysisResult(EXIT_PARTIAL if problems else EXIT_OK, out_dir, summary,
                          problems=problems)


def _no_message(recording: Recording) -> RecordingError:
    return RecordingError(f"{recording.path}: no readable message on {recording.tool_topic} "
                          f"or {recording.part_topic}"
                          + (f": {recording.problems[0]}" if recording.problems else ""))


def _analyze_into(recording: Recording, pipeline: CooperationPipeline, staging: Path,
                  progress: bool | None, label: str | None, started: float,
                  with_plots: bool, segment: Segment) -> dict:
    listed = [c for c in recording.index_counts.values() if c is not None]
    total = sum(listed) if len(listed) == 2 else None
    span = None
    if recording.start_ns is not None and recording.end_ns is not None:
        span = (recording.end_ns - recording.start_ns) * 1e-9
    templates = OutputTemplates(pipeline.part_frame, pipeline.tool_frame, pipeline.n_joints)
    tables = segment.tables
    bag = RelativeBagWriter(staging, templates) if tables else None
    csv_out.prepare()
    ints, floats = csv_columns(pipeline)
    metadata = parquet_out.table_metadata(
        parquet_out.package_version(),
        {role: {"robot": r.name, "joints": list(r.joint_names)}
         for role, r in pipeline.robots.items()},
        {"part_frame": pipeline.part_frame, "tool_frame": pipeline.tool_frame,
         "world_frame": pipeline.world_frame}, str(recording.path))
    pipeline.input_log = InputLog() if segment.summary else None
    if segment.state is not None:
        pipeline.resume(segment.state)
    batches = recording.batches(pipeline.batch_size)
    if segment.batches is not None:
        batches = segment.batches(batches)

    def abort() -> None:
        if bag is not None:
            bag.abort()

    first = next(batches, None)
    if first is None:
        abort()
        raise _no_message(recording)
    table = parquet_out.RelativeParquetWriter(staging / parquet_out.RELATIVE_FILE, ints, floats,
                                              metadata) if tables else None
    origin_ns = int(first.log_ns[0]) if segment.origin_ns is None else segment.origin_ns
    stats = Statistics(pipeline.max_skew_ns * 1e-9, origin_ns, span)
    enabled = sys.stdout.isatty() if progress is None else progress
    bar = _Progress(total, label or recording.path.name, enabled)
    counted = 0

    def all_batches() -> Iterator[MessageBatch]:
        yield first
        yield from batches

    try:
        with (staging / CSV_FILE).open("wb") if tables else contextlib.nullcontext() as csv_file:
            if tables:
                csv_out.write_header(csv_file, ints + floats)
            for chunk in pipeline.run(all_batches()):
                if len(chunk):
                    series = pair_series(chunk)
                    stats.add_pairs(chunk, series)
                    if tables:
                        quaternion = quaternions(chunk.pose)
                        block = _table_block(chunk, quaternion, series, origin_ns)
                        bag.commit(bag.prepare(chunk, quaternion))
                        csv_file.write(csv_out.format_block(*block))
                        table.write(*block)
                stats.add_rejections(*pipeline.rejections.drain())
                done = sum(pipeline.messages)
                bar.update(done - counted)
                counted = done
    except BaseException:
        bar.close()
        abort()
        raise
    bar.close()
    if table is not None:
        table.close()
    stats.add_rejections(*pipeline.rejections.drain())
    read = recording.read_counts
    if min(read) == 0:
        abort()
        if max(read) == 0:
            raise _no_message(recording)
        missing = recording.tool_topic if read[0] == 0 else recording.part_topic
        raise RecordingError(f"{recording.path}: only one robot recorded: no readable message "
                             f"on {missing}")
    stale = [(role, (log_ns - origin_ns) * 1e-9) for role, log_ns in
             pipeline.stale_events_log_ns]
    title = f"{recording.path.name}: {pipeline.tool_robot.name} (tool) + " \
            f"{pipeline.part_robot.name} (part)"
    if bag is not None:
        bag.close()
    if pipeline.input_log is not None:
        parquet_out.write_inputs(staging / parquet_out.INPUTS_FILE,
                                 pipeline.input_log.columns(),
                                 [pipeline.tool_robot.name, pipeline.part_robot.name],
                                 REJECT_REASONS, metadata)
    plots = [] if not with_plots else write_plots(
        staging / "plots", stats, pipeline.part_frame, pipeline.tool_frame, title, stale,
        (pipeline.last_log_ns - origin_ns) * 1e-9)
    summary = _summary(recording, pipeline, stats, stale, [p.name for p in plots],
                       time.perf_counter() - started)
    if segment.summary:
        (staging / SUMMARY_FILE).write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _summary(recording: Recording, pipeline: CooperationPipeline, stats: Statistics,
             stale: list[tuple[str, float]], plots: list[str], seconds: float) -> dict:
    counts = pipeline.counts()
    values = {spec.name: pipeline.values[spec.name] for spec in pipeline_parameters()}
    robots = counts["robots"]
    for role, topic in (("tool", recording.tool_topic), ("part", recording.part_topic)):
        robots[role]["topic"] = topic
        robots[role]["stale_at_s"] = [t for r, t in stale if r == role]
    sigma = stats.smallest_sigma.as_dict()
    sigma["value"] = stats.sigma_min_exact()
    first, last = stats.first_stamp_ns, stats.last_stamp_ns
    log_first = stats.origin_ns
    log_last = pipeline.last_log_ns
    return {
        "recording": {
            "path": str(recording.path),
            "kind": recording.kind,
            "log_time": {"first_ns": log_first, "last_ns": log_last,
                         "duration_s": (log_last - log_first) * 1e-9},
            "complete": not recording.problems,
        },
        "skipped": list(recording.problems),
        "parameters": values,
        "frames": {"part_frame": pipeline.part_frame, "tool_frame": pipeline.tool_frame,
                   "world_frame": pipeline.world_frame},
        "robots": robots,
        "pairs": {
            "made": counts["pairs_made"],
            "stamps": {"first_ns": first, "last_ns": last,
                       "span_s": None if first is None else (last - first) * 1e-9},
            "non_finite_results": counts["non_finite_results"],
            "non_finite_at_stamps_ns": pipeline.non_finite_stamps_ns[:100],
            "closest_unpaired_skew_s": (None if counts["closest_unpaired_skew_ns"] is None
                                        else counts["closest_unpaired_skew_ns"] * 1e-9),
        },
        "unpaired": {role: robots[role]["unpaired"] for role in robots},
        "rejected": {role: {"total": robots[role]["rejected"],
                            **{r: n for r, n in robots[role]["rejected_by_reason"].items()
                               if n}}
                     for role in robots},
        "rejection_examples": {f"{role}.{reason}": detail for (role, reason), detail
                               in pipeline.rejections.first_detail.items()},
        "internal_errors": counts["internal_errors"],
        "skew": stats.skew_summary(),
        "largest_relative_speed": {
            "linear_m_s": stats.largest_linear_speed.as_dict(),
            "angular_rad_s": stats.largest_angular_speed.as_dict(),
        },
        "smallest_singular_value": {**sigma,
                                    "of": "relative_jacobian (6 x n_tool+n_part, part frame)"},
        "outputs": {"bag": BAG_FILE, "csv": CSV_FILE, "parquet": parquet_out.RELATIVE_FILE,
                    "inputs": parquet_out.INPUTS_FILE, "plots": [f"plots/{p}" for p in plots],
                    "messages_per_topic": counts["pairs_made"]},
        "analysis_seconds": round(seconds, 3),
        "reasons": list(REJECT_REASONS),
        "series": list(SERIES),
    }


def summary_text(summary: dict, out_dir: Path | None = None) -> str:
    """The summary as readable lines (what ``analyze_bag`` prints)."""
    rec = summary["recording"]
    lines = [f"{rec['path']} ({rec['kind']}): {rec['log_time']['duration_s']:.3f} s recorded"
             + ("" if rec["complete"] else " -- PARTIAL, see 'skipped'")]
    for role, robot in summary["robots"].items():
        rejected = ", ".join(f"{r} {n}" for r, n in robot["rejected_by_reason"].items() if n)
        lines.append(
            f"  {role} robot '{robot['robot']}' on {robot['topic']}: {robot['messages']} "
            f"messages, {robot['accepted']} accepted, {robot['rejected']} rejected"
            + (f" ({rejected})" if rejected else "")
            + f", {robot['unpaired']} left unpaired"
            + (f", ~{robot['lost_estimated_from_stamp_gaps']} missing (stamp gaps)"
               if robot["lost_estimated_from_stamp_gaps"] else "")
            + (f", {robot['zero_stamps']} zero stamps" if robot["zero_stamps"] else "")
            + (f", stale {robot['stale_events']}x" if robot["stale_events"] else "")
            + (f"; messages over {robot['log_time']['span_s']:.3f} s"
               if robot["log_time"]["span_s"] is not None else ""))
    pairs = summary["pairs"]
    span = pairs["stamps"]["span_s"]
    lines.append(f"  pairs made: {pairs['made']}"
                 + (f" over {span:.3f} s of stamps" if span is not None else "")
                 + (f"; {pairs['non_finite_results']} not finite (dropped)"
                    if pairs["non_finite_results"] else ""))
    skew = summary["skew"]
    if skew["count"]:
        lines.append(f"  skew [ms]: mean {skew['mean_s'] * 1e3:.3f}, p50 "
                     f"{skew['p50_s'] * 1e3:.3f}, p95 {skew['p95_s'] * 1e3:.3f}, p99 "
                     f"{skew['p99_s'] * 1e3:.3f}, max {skew['max_s'] * 1e3:.3f} "
                     f"(max_skew {skew['max_skew_s'] * 1e3:g})")
    speed = summary["largest_relative_speed"]
    for key, unit in (("linear_m_s", "m/s"), ("angular_rad_s", "rad/s")):
        extreme = speed[key]
        if extreme["value"] is not None:
            lines.append(f"  largest relative speed ({key.split('_')[0]}): "
                         f"{extreme['value']:.6g} {unit} at t = {extreme['time_s']:.3f} s "
                         f"(stamp {extreme['stamp_ns']})")
    sigma = summary["smallest_singular_value"]
    if sigma["value"] is not None:
        lines.append(f"  smallest singular value of relative_jacobian: {sigma['value']:.6g} at "
                     f"t = {sigma['time_s']:.3f} s (stamp {sigma['stamp_ns']})")
    for line in summary["skipped"]:
        lines.append(f"  skipped: {line}")
    if out_dir is not None:
        plots = [p.removeprefix("plots/") for p in summary["outputs"]["plots"]]
        lines.append(f"  written: {out_dir}/ ({BAG_FILE}, metadata.yaml, {CSV_FILE}, "
                     f"{parquet_out.RELATIVE_FILE}, {parquet_out.INPUTS_FILE}, {SUMMARY_FILE}"
                     + (f", plots/: {', '.join(plots)})" if plots else ")"))
    return "\n".join(lines)
