"""One recording of a fleet: ``run_task(task)`` analyses it into ``OUT/<name>/`` and adds it
to the dataset, or skips it when what it wrote before is complete and up to date.

Up to date: ``fleet/tasks/<name>.json`` (written last, so present only when everything
before it was written) holds the same fingerprint: the recording's files (name, size,
modification time), the parameters, topics, plot choice and package version. A task's
outputs are each written under a temporary name and renamed (the analysis folder by
``analyze_recording``, the partition and the record here), so a task killed at any point
leaves either its earlier outputs or its new ones, never a part.

A recording that cannot be analysed (exit 2) or only in part (exit 3) is a row that says
so; a failed one's earlier outputs are removed, so that the dataset never holds numbers
of another version of it.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from coop_kinematics.fleet.inputs import FLEET_DIR

__all__ = ["Task", "finish_task", "fingerprint", "partition_dir", "run_task", "up_to_date"]


@dataclass(frozen=True)
class Task:
    """What one recording's analysis needs (plain data: sent to a process or a worker)."""

    recording: str
    name: str
    out: str
    values: dict[str, Any]
    tool_topic: str
    part_topic: str
    plots: bool
    force: bool


def partition_dir(out: Path, name: str) -> Path:
    """The recording's partition of the hive-partitioned ``fleet/relative/``."""
    return out / FLEET_DIR / "relative" / f"recording={name}"


def _record_path(out: Path, name: str) -> Path:
    return out / FLEET_DIR / "tasks" / f"{name}.json"


def fingerprint(task: Task) -> dict[str, Any]:
    """What the outputs of ``task`` depend on (see the module docstring)."""
    from coop_kinematics.analysis.parquet_out import package_version

    path = Path(task.recording)
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    listed = []
    for file in files:
        try:
            stat = file.stat()
        except OSError:
            continue
        listed.append([file.relative_to(path).as_posix() if path.is_dir() else file.name,
                       stat.st_size, stat.st_mtime_ns])
    return {"recording": str(path), "files": listed, "values": task.values,
            "topics": [task.tool_topic, task.part_topic], "plots": task.plots,
            "version": package_version()}


def _write_atomically(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    temporary.write_text(text)
    temporary.replace(path)


def up_to_date(task: Task, stamp: dict[str, Any]) -> dict[str, Any] | None:
    """The recorded row when the task's outputs are complete and up to date, else None."""
    out = Path(task.out)
    try:
        record = json.loads(_record_path(out, task.name).read_text())
    except (OSError, ValueError):
        return None
    if record.get("fingerprint") != stamp:
        return None
    row = record["row"]
    if row["exit_status"] != 2:
        from coop_kinematics.analysis.parquet_out import RELATIVE_FILE

        if not (out / task.name / "summary.json").is_file():
            return None
        if not (partition_dir(out, task.name) / "part-0.parquet").is_file():
            return None
        if not (out / task.name / RELATIVE_FILE).is_file():
            return None
    return row


def _remove_outputs(out: Path, name: str) -> None:
    for directory in (out / name, partition_dir(out, name)):
        if directory.exists():
            shutil.rmtree(directory)


def _publish_partition(out: Path, name: str) -> None:
    """``OUT/<name>/relative.parquet`` as ``fleet/relative/recording=<name>/part-0.parquet``
    (a hard link where the file system allows, else a copy; renamed into place)."""
    from coop_kinematics.analysis.parquet_out import RELATIVE_FILE

    target = partition_dir(out, name)
    target.mkdir(parents=True, exist_ok=True)
    temporary = target / f".part-0.parquet.tmp-{os.getpid()}"
    temporary.unlink(missing_ok=True)
    try:
        os.link(out / name / RELATIVE_FILE, temporary)
    except OSError:
        shutil.copyfile(out / name / RELATIVE_FILE, temporary)
    temporary.replace(target / "part-0.parquet")


def run_task(task: Task) -> dict[str, Any]:
    """The recording's summary row (``fleet.summary.summary_row``) plus ``text`` (what
    ``analyze_bag`` prints for it), ``problems`` and ``up_to_date`` (not redone)."""
    from coop_kinematics.analysis.analyze import EXIT_BAD_INPUT, analyze_recording
    from coop_kinematics.analysis.pipeline import CooperationPipeline
    from coop_kinematics.analysis.recording import RecordingError, open_recording

    out = Path(task.out)
    stamp = fingerprint(task)
    if not task.force:
        row = up_to_date(task, stamp)
        if row is not None:
            return {**row, "text": "", "problems": [], "up_to_date": True}
    summary, error, problems = None, "", []
    try:
        recording = open_recording(task.recording, task.tool_topic, task.part_topic)
    except RecordingError as exc:
        code, error = EXIT_BAD_INPUT, str(exc)
    else:
        try:
            result = analyze_recording(recording, CooperationPipeline(task.values),
                                       out / task.name, progress=False, plots=task.plots)
            code, summary, error = result.exit_code, result.summary, result.error
            problems = list(result.problems)
        except Exception as exc:  # whatever fails: this recording's row says it, exit 2
            text = str(exc).strip().splitlines()
            code = EXIT_BAD_INPUT
            error = (f"{task.recording}: analysis failed ({type(exc).__name__}"
                     + (f": {text[0]})" if text else ")"))
        finally:
            recording.close()
    return finish_task(task, stamp, code, error, summary, problems)


def finish_task(task: Task, stamp: dict[str, Any], code: int, error: str,
                summary: dict | None, problems: list[str]) -> dict[str, Any]:
    """The recording analysed into ``OUT/<name>/`` (or not: exit 2) added to the dataset:
    its partition published (or its outputs removed), its record written last; returns
    ``run_task``'s result."""
    from coop_kinematics.analysis.analyze import EXIT_BAD_INPUT, summary_text
    from coop_kinematics.fleet.summary import summary_row

    out = Path(task.out)
    if code == EXIT_BAD_INPUT:
        _remove_outputs(out, task.name)
    else:
        _publish_partition(out, task.name)
    row = summary_row(task.name, task.recording, code, error, summary)
    _write_atomically(_record_path(out, task.name),
                      json.dumps({"fingerprint": stamp, "row": row}, indent=1) + "\n")
    text = summary_text(summary, out / task.name) if summary else ""
    return {**row, "text": text, "problems": problems, "up_to_date": False}
