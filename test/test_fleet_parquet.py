"""relative.parquet and inputs.parquet: their schema, and what they hold read back by pandas,
polars and DuckDB (as a user reads them) against relative.csv and against the recording's own plan.

The recording is test_analyze_bag's mixed one (bad inputs of every kind mixed in); the
oracle of ``inputs.parquet`` is the documented pairing rule (``PairingOracle``) run in the
test on the plan of what each message carries.
"""

from __future__ import annotations

import contextlib
import csv
import importlib.metadata
import io
import json
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from test_analyze_bag import OPTIONS, mixed_messages
from test_reliability_fuzz import PairingOracle

from coop_kinematics.analysis.analyze import csv_columns
from coop_kinematics.analysis.csv_out import format_rows
from coop_kinematics.analysis.pipeline import CooperationPipeline
from coop_kinematics.cli.analyze_bag import main
from coop_kinematics.testing.recordings import write_recording


@pytest.fixture(scope="module")
def analysis(tmp_path_factory) -> Path:
    messages, _ = mixed_messages()
    base = tmp_path_factory.mktemp("parquet")
    recording = write_recording(base / "mixed", messages)
    out = base / "out"
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main([str(recording), "--out", str(out), "--no-plots", *OPTIONS]) == 0
    return out


def _csv_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open(newline="") as stream:
        rows = list(csv.reader(stream))
    return rows[0], rows[1:]


def test_relative_parquet_schema_is_the_csvs_columns_with_real_types_and_metadata(analysis):
    header, _ = _csv_rows(analysis / "relative.csv")
    schema = pq.read_schema(analysis / "relative.parquet")
    assert schema.names == header
    ints = {"stamp_ns", "tool_stamp_ns", "part_stamp_ns", "skew_ns", "log_ns"}
    for field in schema:
        assert field.type == (pa.int64() if field.name in ints else pa.float64()), field
        assert not field.nullable
        assert field.metadata[b"description"]
    meta = json.loads(schema.metadata[b"coop_kinematics"])
    assert meta["version"] == importlib.metadata.version("coop_kinematics")
    assert meta["robots"] == {"tool": {"robot": "3tr", "joints": ["q1", "q2", "q3", "q4"]},
                              "part": {"robot": "2r", "joints": ["q5", "q6"]}}
    assert set(meta["frames"]) == {"part_frame", "tool_frame", "world_frame"}
    assert meta["recording"].endswith("mixed")
    pipeline = CooperationPipeline({})
    pipeline_ints, pipeline_floats = csv_columns(pipeline)
    assert header[:5] == pipeline_ints and len(header) == 5 + len(pipeline_floats)


def test_relative_parquet_read_by_pandas_polars_duckdb_equals_the_csv_value_for_value(analysis):
    header, rows = _csv_rows(analysis / "relative.csv")
    by_pandas = pd.read_parquet(analysis / "relative.parquet")
    by_duckdb = duckdb.sql(
        f"SELECT * FROM read_parquet('{analysis / 'relative.parquet'}')").df()
    by_polars = pl.read_parquet(analysis / "relative.parquet")
    assert by_polars.schema["stamp_ns"] == pl.Int64 and by_polars.schema["pose_x"] == pl.Float64
    by_polars = {name: by_polars[name] for name in by_polars.columns}  # polars Series
    assert len(rows) > 100 and len(by_pandas) == len(rows) == len(by_duckdb)
    for frame in (by_pandas, by_duckdb, by_polars):
        assert len(frame[header[0]]) == len(rows)
        assert list(frame.keys()) == header
        for k, name in enumerate(header):
            column = frame[name].to_numpy()
            if name.endswith("_ns"):
                assert column.dtype == np.int64
                assert column.tolist() == [int(r[k]) for r in rows], name
            else:
                assert column.dtype == np.float64
                text = np.array([float(r[k]) for r in rows])
                # the CSV's 17 digits: within a few ulp of the exact double
                assert np.all(np.abs(column - text) <= 4e-16 * np.abs(column)), name
    # and the CSV is exactly the text of the Parquet doubles
    ints = by_pandas[header[:5]].to_numpy()
    floats = by_pandas[header[5:]].to_numpy()
    csv_bytes = (analysis / "relative.csv").read_bytes()
    assert csv_bytes.split(b"\n", 1)[1] == format_rows(ints, floats)


def _expected_inputs() -> list[tuple[str, int, str, bool]]:
    """(role, stamp, status, paired) per message, from the plan and the documented
    pairing rule (max_skew 5 ms, pair_buffer 64: the defaults)."""
    _, plan = mixed_messages()
    pairing = PairingOracle(5_000_000, 64)
    paired = set()
    for index, (role, stamp, expect) in enumerate(plan):
        if isinstance(expect, str):
            continue
        partner = pairing.add(role, stamp, index)
        if partner is not None:
            paired |= {index, partner[1]}
    return [(role, None if expect == "malformed" else stamp,
             expect if isinstance(expect, str) else "accepted", index in paired)
            for index, (role, stamp, expect) in enumerate(plan)]


def test_inputs_parquet_has_one_row_per_joint_state_with_status_and_pairing(analysis):
    table = pq.read_table(analysis / "inputs.parquet")
    assert table.schema.names == ["log_ns", "stamp_ns", "role", "robot", "status", "paired"]
    for name in ("role", "robot", "status"):
        assert pa.types.is_dictionary(table.schema.field(name).type), name
    assert table.schema.field("log_ns").type == pa.int64()
    assert table.schema.field("stamp_ns").type == pa.int64()
    meta = json.loads(table.schema.metadata[b"coop_kinematics"])
    assert meta["robots"]["tool"]["robot"] == "3tr"
    frame = duckdb.sql(f"SELECT * FROM read_parquet('{analysis / 'inputs.parquet'}')").df()
    messages, _ = mixed_messages()
    assert frame["log_ns"].tolist() == [log for _, log, _ in messages]
    got = [(r.role, None if pd.isna(r.stamp_ns) else int(r.stamp_ns), r.status, bool(r.paired))
           for r in frame.itertuples()]
    expected = _expected_inputs()
    assert got == expected
    assert {"malformed", "non_finite", "missing_joint", "duplicate_name",
            "length_mismatch"} <= {status for _, _, status, _ in got}
    summary = json.loads((analysis / "summary.json").read_text())
    for role in ("tool", "part"):
        mine = frame[(frame.role == role) & (frame.status == "accepted")]
        assert int((~mine.paired).sum()) == summary["unpaired"][role]
        assert (frame.robot[frame.role == role] == summary["robots"][role]["robot"]).all()
    assert int(frame.paired.sum()) == 2 * summary["pairs"]["made"]
