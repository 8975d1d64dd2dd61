"""``relative.parquet`` and ``inputs.parquet``: the analysis' tables with their types (pyarrow).

- ``relative.parquet``: the rows and columns of ``relative.csv`` (``analyze.csv_columns``),
  the stamps, skews and log times as int64 nanoseconds, every other number float64 (the
  exact doubles of ``relative.mcap``, where the CSV's text is within a few ulp of them);
  written chunk by chunk (:class:`RelativeParquetWriter`), a row group per
  ``ROW_GROUP`` pairs;
- ``inputs.parquet`` (:func:`write_inputs`): one row per input JointState, in the order
  recorded: ``log_ns``, ``stamp_ns`` (the stamp the node uses: the header stamp, or the
  log time for a zero stamp; null when the message could not be read), ``role``
  (tool/part) and ``robot`` (its model's name), ``status`` (``accepted`` or the rejection
  reason of :data:`~coop_kinematics.analysis.pipeline.REJECT_REASONS`) and ``paired``
  (the pairing matched it; a pair whose relative result is not finite is matched but
  not published). The strings are dictionary-encoded.

Both carry the schema metadata ``coop_kinematics`` (JSON: package version, robots with
their joints, frames, recording path) and a ``description`` per field.
"""

from __future__ import annotations

import importlib.metadata
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

__all__ = ["INPUTS_FILE", "RELATIVE_FILE", "ROW_GROUP", "RelativeParquetWriter",
           "package_version", "relative_schema", "table_metadata", "write_inputs"]

RELATIVE_FILE = "relative.parquet"
INPUTS_FILE = "inputs.parquet"
ROW_GROUP = 65_536
METADATA_KEY = b"coop_kinematics"

_INT_DESCRIPTIONS = {
    "stamp_ns": "the pair's stamp: the newer header stamp of the two states [ns]",
    "tool_stamp_ns": "the tool robot's state's stamp [ns]",
    "part_stamp_ns": "the part robot's state's stamp [ns]",
    "skew_ns": "|tool_stamp_ns - part_stamp_ns| [ns]",
    "log_ns": "log time of the message that completed the pair (when the node publishes) [ns]",
}


def package_version() -> str:
    """This package's installed version (package.xml's, through setup.py)."""
    try:
        return importlib.metadata.version("coop_kinematics")
    except importlib.metadata.PackageNotFoundError:  # run from a source tree, not installed
        return "unknown"


def table_metadata(version: str, robots: dict[str, dict[str, Any]], frames: dict[str, str],
                   recording: str) -> dict[str, Any]:
    """What the schema metadata ``coop_kinematics`` holds (see the module docstring)."""
    return {"version": version, "robots": robots, "frames": frames, "recording": recording}


def _float_description(name: str) -> str:
    if name == "time_s":
        return "log_ns - the recording's first log time [s]"
    if name.startswith("jacobian_"):
        return "relative Jacobian element (row, joint), part frame"
    return f"{name} (relative motion of the tool in the part frame, SI units)"


def relative_schema(int_names: Sequence[str], float_names: Sequence[str],
                    metadata: dict[str, Any]) -> pa.Schema:
    """The schema of ``relative.parquet``: ``int_names`` int64, ``float_names`` float64."""
    fields = [pa.field(n, pa.int64(), nullable=False,
                       metadata={"description": _INT_DESCRIPTIONS.get(n, n)})
              for n in int_names]
    fields += [pa.field(n, pa.float64(), nullable=False,
                        metadata={"description": _float_description(n)})
               for n in float_names]
    return pa.schema(fields, metadata={METADATA_KEY: json.dumps(metadata).encode()})


class RelativeParquetWriter:
    """``relative.parquet`` written a chunk at a time (:meth:`write` in the chunks' order,
    then :meth:`close`)."""

    def __init__(self, path: Path | str, int_names: Sequence[str],
                 float_names: Sequence[str], metadata: dict[str, Any]) -> None:
        self.schema = relative_schema(int_names, float_names, metadata)
        self._ints = len(int_names)
        # no dictionary encoding: the stamps and doubles are nearly all distinct, and trying
        # a dictionary per column first cost 4 times the plain encoding's time
        self._writer = pq.ParquetWriter(str(path), self.schema, compression="zstd",
                                        use_dictionary=False)
        self._pending: list[tuple[np.ndarray, np.ndarray]] = []
        self._rows = 0

    def write(self, ints: np.ndarray, floats: np.ndarray) -> None:
        """One chunk's rows: ``ints`` (K, int columns), ``floats`` (K, float columns)."""
        if ints.shape[0] == 0:
            return
        self._pending.append((ints, floats))
        self._rows += ints.shape[0]
        if self._rows >= ROW_GROUP:
            self._flush()

    def _flush(self) -> None:
        if not self._pending:
            return
        ints = np.concatenate([p[0] for p in self._pending])
        floats = np.concatenate([p[1] for p in self._pending])
        columns = [pa.array(ints[:, k]) for k in range(self._ints)]
        columns += [pa.array(floats[:, k]) for k in range(floats.shape[1])]
        self._writer.write_table(pa.Table.from_arrays(columns, schema=self.schema))
        self._pending.clear()
        self._rows = 0

    def close(self) -> None:
        self._flush()
        self._writer.close()


def write_inputs(path: Path | str, columns: dict[str, np.ndarray], robot_names: Sequence[str],
                 reasons: Sequence[str], metadata: dict[str, Any]) -> None:
    """``inputs.parquet`` from :meth:`~coop_kinematics.analysis.pipeline.InputLog.columns`;
    ``robot_names``: per role (tool, part); ``reasons``: the status codes' names."""
    role = columns["role"].astype(np.int32)
    status = columns["status"].astype(np.int32) + 1  # -1 (accepted) -> 0
    stamps = columns["stamp_ns"]
    table = pa.table({
        "log_ns": pa.array(columns["log_ns"], pa.int64()),
        "stamp_ns": pa.array(stamps, pa.int64(), mask=stamps == 0),
        "role": pa.DictionaryArray.from_arrays(pa.array(role), pa.array(["tool", "part"])),
        "robot": pa.DictionaryArray.from_arrays(pa.array(role), pa.array(list(robot_names))),
        "status": pa.DictionaryArray.from_arrays(pa.array(status),
                                                 pa.array(["accepted", *reasons])),
        "paired": pa.array(columns["paired"], pa.bool_()),
    })
    descriptions = {
        "log_ns": "when the recorder received the message [ns]",
        "stamp_ns": "the stamp the node uses (header, or log time for a zero stamp) [ns]; "
                    "null: not readable",
        "role": "tool or part", "robot": "the robot model of that role",
        "status": "accepted, or the rejection reason",
        "paired": "matched by the pairing (unpaired: dropped, stale or left waiting)",
    }
    schema = pa.schema([table.schema.field(n).with_metadata({"description": d})
                        .with_nullable(n == "stamp_ns") for n, d in descriptions.items()],
                       metadata={METADATA_KEY: json.dumps(metadata).encode()})
    pq.write_table(table.cast(schema), str(path), compression="zstd")
