"""The fleet's tables and plots: one row per recording.

``summary_row(name, path, exit_status, error, summary)`` takes a recording's
``summary.json`` (None when it could not be analysed); :data:`COLUMNS` lists the row's
columns with their types: the recording's name (its folder and ``fleet/relative/``
partition) and path, exit status (0, 2 or 3) and why (``error``, ``skipped``: the parts
not read), its first log time and duration, pairs made, unpaired and rejected inputs per
robot (all reasons together and each reason), the largest skew, the largest relative
speeds and the smallest singular value of the relative Jacobian with where each occurred
(seconds since the recording's first message, and the pair's stamp). Numbers of a
recording that was not analysed are null.

``write_tables(rows, directory)``: ``summary.parquet`` and ``summary.csv`` (rows in
name order; the CSV's floats are Python's shortest round-trip text, nulls empty), each
written under a temporary name then renamed. ``write_plots(rows, directory)``: the
recordings side by side, sorted, in ``plots/``.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from coop_kinematics.analysis.pipeline import REJECT_REASONS

__all__ = ["COLUMNS", "FLEET_PLOTS", "summary_row", "write_plots", "write_tables"]

_ROLES = ("tool", "part")
COLUMNS: tuple[tuple[str, str], ...] = (
    ("recording", "string"), ("path", "string"), ("exit_status", "int64"),
    ("error", "string"), ("skipped", "string"),
    ("start_ns", "int64"), ("duration_s", "float64"), ("pairs", "int64"),
    *((f"unpaired_{r}", "int64") for r in _ROLES),
    *((f"rejected_{r}", "int64") for r in _ROLES),
    *((f"rejected_{r}_{reason}", "int64") for r in _ROLES for reason in REJECT_REASONS),
    ("max_skew_s", "float64"),
    ("max_speed_linear_m_s", "float64"), ("max_speed_linear_time_s", "float64"),
    ("max_speed_linear_stamp_ns", "int64"),
    ("max_speed_angular_rad_s", "float64"), ("max_speed_angular_time_s", "float64"),
    ("max_speed_angular_stamp_ns", "int64"),
    ("sigma_min", "float64"), ("sigma_min_time_s", "float64"), ("sigma_min_stamp_ns", "int64"),
)
FLEET_PLOTS = ("sigma_min.png", "max_relative_speed.png", "rejected_inputs.png")


def summary_row(name: str, path: str, exit_status: int, error: str,
                summary: dict | None) -> dict[str, Any]:
    """One recording's row (see the module docstring)."""
    row: dict[str, Any] = {column: None for column, _ in COLUMNS}
    row.update(recording=name, path=str(path), exit_status=exit_status, error=error or None)
    if summary is None:
        return row
    log_time = summary["recording"]["log_time"]
    row.update(skipped="; ".join(summary["skipped"]) or None, start_ns=log_time["first_ns"],
               duration_s=log_time["duration_s"], pairs=summary["pairs"]["made"])
    for role in _ROLES:
        robot = summary["robots"][role]
        row[f"unpaired_{role}"] = robot["unpaired"]
        row[f"rejected_{role}"] = robot["rejected"]
        for reason in REJECT_REASONS:
            row[f"rejected_{role}_{reason}"] = robot["rejected_by_reason"].get(reason, 0)
    row["max_skew_s"] = summary["skew"].get("max_s")
    speeds = summary["largest_relative_speed"]
    for key, column in (("linear_m_s", "max_speed_linear"), ("angular_rad_s",
                                                              "max_speed_angular")):
        extreme = speeds[key]
        row[f"{column}_{key.split('_', 1)[1]}"] = extreme["value"]
        row[f"{column}_time_s"] = extreme["time_s"]
        row[f"{column}_stamp_ns"] = extreme["stamp_ns"]
    sigma = summary["smallest_singular_value"]
    row.update(sigma_min=sigma["value"], sigma_min_time_s=sigma["time_s"],
               sigma_min_stamp_ns=sigma["stamp_ns"])
    return row


def _replace(path: Path, data: bytes) -> None:
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    temporary.write_bytes(data)
    temporary.replace(path)


def write_tables(rows: Sequence[dict[str, Any]], directory: Path) -> None:
    """``summary.parquet`` and ``summary.csv`` in ``directory``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from coop_kinematics.analysis.parquet_out import package_version

    rows = sorted(rows, key=lambda r: r["recording"])
    directory.mkdir(parents=True, exist_ok=True)
    schema = pa.schema([pa.field(c, getattr(pa, t)(), nullable=c not in (
        "recording", "path", "exit_status")) for c, t in COLUMNS],
        metadata={b"coop_kinematics": f'{{"version": "{package_version()}"}}'.encode()})
    table = pa.Table.from_pylist([{c: r[c] for c, _ in COLUMNS} for r in rows], schema=schema)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    _replace(directory / "summary.parquet", sink.getvalue().to_pybytes())
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow([c for c, _ in COLUMNS])
    for row in rows:
        writer.writerow(["" if row[c] is None else repr(row[c]) if t == "float64" else row[c]
                         for c, t in COLUMNS])
    _replace(directory / "summary.csv", text.getvalue().encode())


def write_plots(rows: Sequence[dict[str, Any]], directory: Path) -> list[Path]:
    """The recordings compared (:data:`FLEET_PLOTS`): the smallest singular value per
    recording (smallest first), the largest relative linear speed (largest first), and the
    rejected inputs per robot; recordings not analysed are left out."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib import pyplot

    done = [r for r in rows if r["pairs"] is not None]
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    height = max(2.5, 0.25 * len(done) + 1.2)
    charts = (
        ("sigma_min.png", "sigma_min", False, "smallest singular value of relative_jacobian"),
        ("max_relative_speed.png", "max_speed_linear_m_s", True,
         "largest relative linear speed [m/s]"),
    )
    for file, column, descending, label in charts:
        ranked = sorted((r for r in done if r[column] is not None),
                        key=lambda r: (-r[column] if descending else r[column], r["recording"]))
        figure, axes = pyplot.subplots(figsize=(8, height))
        axes.barh([r["recording"] for r in ranked], [r[column] for r in ranked])
        axes.invert_yaxis()
        axes.set_xlabel(label)
        axes.set_title(f"{label.split(' [')[0]} per recording")
        figure.tight_layout()
        figure.savefig(directory / file, dpi=100)
        pyplot.close(figure)
        written.append(directory / file)
    ranked = sorted(done, key=lambda r: r["recording"])
    figure, axes = pyplot.subplots(figsize=(8, height))
    left = [0.0] * len(ranked)
    for role in _ROLES:
        counts = [float(r[f"rejected_{role}"]) for r in ranked]
        axes.barh([r["recording"] for r in ranked], counts, left=left, label=f"{role} robot")
        left = [a + b for a, b in zip(left, counts, strict=True)]
    axes.invert_yaxis()
    axes.set_xlabel("rejected inputs")
    axes.legend(loc="best")
    axes.set_title("rejected inputs per recording")
    figure.tight_layout()
    figure.savefig(directory / "rejected_inputs.png", dpi=100)
    pyplot.close(figure)
    written.append(directory / "rejected_inputs.png")
    return written
