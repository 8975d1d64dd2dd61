"""analyze_bag over many recordings: one folder per recording with the bytes of its single
run, the hive-partitioned fleet/relative/ dataset, fleet/summary.*, fleet/plots/, split
rosbag2 recordings, damaged recordings in a fleet, and re-runs that skip what is up to date.

Small generated recordings (two robots at 100 Hz, a few seconds); every comparison is
against the recording's own single run of analyze_bag, or against its summary.json.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import shutil
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import yaml

from coop_kinematics.analysis.pipeline import REJECT_REASONS
from coop_kinematics.cli.analyze_bag import main
from coop_kinematics.testing.recordings import two_robot_stream, write_recording

TOOL = ("q1", "q2", "q3", "q4")  # 3tr
PART = ("q5", "q6")  # 2r
T0 = 1_700_000_000_000_000_000


def run_killing_a_task(args: list, out: Path, is_task_process) -> tuple[int, tuple]:
    """``analyze_bag args`` in a thread while this thread kills (SIGKILL) the first process
    seen in the middle of a task: one whose staging folder ``OUT/.<name>.partial-<pid>``
    exists and for which ``is_task_process(pid)``. Returns the pid and the command's
    (exit code, stdout, stderr)."""
    import re
    import signal
    import threading
    import time

    result: dict = {}
    thread = threading.Thread(target=lambda: result.update(code=run(*args)))
    thread.start()
    staging = re.compile(r"^\.(.+)\.partial-(\d+)$")
    killed = None
    while thread.is_alive() and killed is None:
        if out.is_dir():
            for entry in out.iterdir():
                match = staging.match(entry.name)
                if match and is_task_process(int(match.group(2))):
                    killed = int(match.group(2))
                    os.kill(killed, signal.SIGKILL)
                    break
        time.sleep(0.002)  # polling the folder, not waiting for a time
    thread.join()
    assert killed is not None, "no task was seen in progress"
    return killed, result["code"]


def run(*args: str) -> tuple[int, str, str]:
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main([*map(str, args)])
    return code, stdout.getvalue(), stderr.getvalue()


def _stream(seconds: float, start_ns: int) -> list:
    return list(two_robot_stream(seconds, 100.0, TOOL, PART, start_ns=start_ns))


def _split(messages: list, directory: Path, parts: int) -> Path:
    """A rosbag2 directory of ``parts`` MCAP files holding ``messages`` in order, with the
    metadata.yaml rosbag2 writes for a split recording."""
    staging = directory.parent / f".{directory.name}-parts"
    size = -(-len(messages) // parts)
    directory.mkdir()
    files = []
    for k in range(parts):
        part = write_recording(staging / f"p{k}", messages[k * size:(k + 1) * size])
        name = f"{directory.name}_{k}.mcap"
        shutil.copyfile(part / f"p{k}.mcap", directory / name)
        files.append((name, yaml.safe_load((part / "metadata.yaml").read_text())))
    info = files[0][1]["rosbag2_bagfile_information"]
    info["relative_file_paths"] = [name for name, _ in files]
    info["files"] = [{**meta["rosbag2_bagfile_information"]["files"][0], "path": name}
                     for name, meta in files]
    info["message_count"] = len(messages)
    (directory / "metadata.yaml").write_text(yaml.safe_dump(
        {"rosbag2_bagfile_information": info}))
    shutil.rmtree(staging)
    return directory


@pytest.fixture(scope="module")
def fleet(tmp_path_factory) -> dict:
    base = tmp_path_factory.mktemp("fleet")
    cells = base / "cells"
    cells.mkdir()
    write_recording(cells / "cell_a", _stream(2.0, T0))
    write_recording(cells / "cell_b", _stream(1.5, T0 + 3_600_000_000_000))
    whole = write_recording(base / "whole", _stream(2.5, T0 + 7_200_000_000_000))
    _split(_stream(2.5, T0 + 7_200_000_000_000), cells / "cell_split", 3)
    single = write_recording(base / "single", _stream(1.0, T0 + 10_800_000_000_000))
    (cells / "nested").mkdir()
    shutil.copyfile(single / "single.mcap", cells / "nested" / "cell_file.mcap")
    out = base / "out"
    code, stdout, stderr = run(cells, "--out", out, "--jobs", "2")
    singles = {}
    for name, source in (("cell_a", cells / "cell_a"), ("cell_b", cells / "cell_b"),
                         ("cell_split", whole), ("cell_file", cells / "nested" /
                                                 "cell_file.mcap")):
        target = base / "singles" / name
        assert run(source, "--out", target, "--no-plots")[0] == 0
        singles[name] = target
    return {"base": base, "cells": cells, "out": out, "code": code, "stdout": stdout,
            "stderr": stderr, "singles": singles}


NAMES = ["cell_a", "cell_b", "cell_file", "cell_split"]


def test_a_directory_of_recordings_gives_one_folder_each_and_the_fleet(fleet):
    out = fleet["out"]
    assert fleet["code"] == 0, fleet["stderr"]
    assert sorted(p.name for p in out.iterdir()) == sorted([*NAMES, "fleet"])
    assert fleet["stdout"].count("pairs made:") == 4
    assert "fleet: 4 recordings (0 up to date, not redone; 0 not analysed whole)" in \
        fleet["stdout"]
    assert sorted(p.name for p in (out / "fleet" / "plots").iterdir()) == [
        "max_relative_speed.png", "rejected_inputs.png", "sigma_min.png"]
    for png in (out / "fleet" / "plots").iterdir():
        assert png.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")


def test_each_recording_has_the_bytes_and_values_of_its_single_run(fleet):
    """Local pool (2 processes) against single runs; the split recording against the same
    messages in one file."""
    for name, single in fleet["singles"].items():
        assert (fleet["out"] / name / "relative.csv").read_bytes() == (
            single / "relative.csv").read_bytes(), name
        # the split recording too: its chunks hold 1024 pairs whatever the input files
        assert (fleet["out"] / name / "relative.mcap").read_bytes() == (
            single / "relative.mcap").read_bytes(), name
        got = pq.read_table(fleet["out"] / name / "relative.parquet")
        want = pq.read_table(single / "relative.parquet")
        assert got.num_rows > 0
        assert got.equals(want), name
        got = pq.read_table(fleet["out"] / name / "inputs.parquet")
        assert got.equals(pq.read_table(single / "inputs.parquet")), name


def test_fleet_relative_is_a_hive_dataset_of_every_recordings_rows(fleet):
    relative = fleet["out"] / "fleet" / "relative"
    assert sorted(p.name for p in relative.iterdir()) == [f"recording={n}" for n in NAMES]
    frame = duckdb.sql(
        f"SELECT * FROM read_parquet('{relative}/*/*.parquet', hive_partitioning = true) "
        "ORDER BY recording, log_ns").df()
    by_pandas = pd.read_parquet(relative)
    assert len(by_pandas) == len(frame)
    for name in NAMES:
        own = pd.read_parquet(fleet["out"] / name / "relative.parquet")
        mine = frame[frame.recording == name].drop(columns="recording").reset_index(drop=True)
        pd.testing.assert_frame_equal(mine, own, check_exact=True)
        assert (by_pandas.recording == name).sum() == len(own)


def test_summary_has_one_row_per_recording_from_its_summary_json(fleet):
    out = fleet["out"]
    table = pq.read_table(out / "fleet" / "summary.parquet").to_pylist()
    with (out / "fleet" / "summary.csv").open(newline="") as stream:
        rows = list(csv.DictReader(stream))
    assert [r["recording"] for r in table] == NAMES == [r["recording"] for r in rows]
    for row, text in zip(table, rows, strict=True):
        summary = json.loads((out / row["recording"] / "summary.json").read_text())
        assert row["exit_status"] == 0 and row["error"] is None
        assert row["pairs"] == summary["pairs"]["made"] > 90
        assert row["start_ns"] == summary["recording"]["log_time"]["first_ns"]
        assert row["duration_s"] == summary["recording"]["log_time"]["duration_s"]
        for role in ("tool", "part"):
            assert row[f"unpaired_{role}"] == summary["robots"][role]["unpaired"]
            for reason in REJECT_REASONS:
                assert row[f"rejected_{role}_{reason}"] == 0
        assert row["max_skew_s"] == summary["skew"]["max_s"]
        speed = summary["largest_relative_speed"]["linear_m_s"]
        assert (row["max_speed_linear_m_s"], row["max_speed_linear_time_s"]) == (
            speed["value"], speed["time_s"])
        sigma = summary["smallest_singular_value"]
        assert (row["sigma_min"], row["sigma_min_stamp_ns"]) == (sigma["value"],
                                                                 sigma["stamp_ns"])
        for key, value in row.items():  # the CSV holds the same values
            if value is None:
                assert text[key] == ""
            elif isinstance(value, float):
                assert float(text[key]) == value, key
            else:
                assert text[key] == str(value), key


def test_rerun_skips_up_to_date_recordings_redoes_changed_ones_and_all_with_force(fleet):
    out = fleet["base"] / "rerun"
    cells = fleet["base"] / "rerun_cells"
    shutil.copytree(fleet["cells"], cells)
    assert run(cells, "--out", out, "--no-plots")[0] == 0
    before = {n: (out / n / "relative.csv").stat().st_mtime_ns for n in NAMES}
    code, stdout, _ = run(cells, "--out", out, "--no-plots")
    assert code == 0
    assert "fleet: 4 recordings (4 up to date, not redone;" in stdout
    assert {n: (out / n / "relative.csv").stat().st_mtime_ns for n in NAMES} == before
    changed = cells / "cell_b" / "cell_b.mcap"
    os.utime(changed, ns=(changed.stat().st_atime_ns, changed.stat().st_mtime_ns + 10**9))
    code, stdout, _ = run(cells, "--out", out, "--no-plots")
    assert code == 0 and "(3 up to date, not redone;" in stdout
    after = {n: (out / n / "relative.csv").stat().st_mtime_ns for n in NAMES}
    assert [n for n in NAMES if after[n] != before[n]] == ["cell_b"]
    code, stdout, _ = run(cells, "--out", out, "--no-plots", "--force")
    assert code == 0 and "(0 up to date, not redone;" in stdout
    assert json.loads((out / "fleet" / "tasks" / "cell_a.json").read_text())["row"][
        "pairs"] == 200


def test_damaged_recordings_get_their_row_and_the_fleet_goes_on_exit_3(fleet, tmp_path):
    cells = tmp_path / "cells"
    shutil.copytree(fleet["cells"] / "cell_a", cells / "cell_a")
    # several MCAP chunks (rosbags closes one per MiB): joints the models do not have
    extra = tuple(f"spare_joint_{k}" for k in range(60))
    big = write_recording(tmp_path / "big", two_robot_stream(1.0, 1000.0, TOOL + extra,
                                                             PART + extra, start_ns=T0))
    data = (big / "big.mcap").read_bytes()
    (cells / "truncated.mcap").write_bytes(data[: int(len(data) * 0.6)])
    (cells / "unreadable.mcap").write_text("not a recording\n" * 10)
    out = tmp_path / "out"
    code, stdout, stderr = run(cells, "--out", out, "--no-plots")
    assert code == 3
    rows = {r["recording"]: r for r in pq.read_table(out / "fleet" / "summary.parquet")
            .to_pylist()}
    assert sorted(rows) == ["cell_a", "truncated", "unreadable"]
    assert rows["cell_a"]["exit_status"] == 0
    assert rows["truncated"]["exit_status"] == 3 and rows["truncated"]["skipped"]
    assert 0 < rows["truncated"]["pairs"] < 1000
    assert rows["unreadable"]["exit_status"] == 2
    assert "not a recording" in rows["unreadable"]["error"]
    assert rows["unreadable"]["pairs"] is None
    assert not (out / "unreadable").exists()
    assert sorted(p.name for p in (out / "fleet" / "relative").iterdir()) == [
        "recording=cell_a", "recording=truncated"]
    assert stderr.count("analyze_bag: error:") == 1 and "unreadable.mcap" in stderr
    assert "fleet: 3 recordings (0 up to date, not redone; 2 not analysed whole)" in stdout


def test_names_collide_into_unique_folders_and_globs_expand(fleet, tmp_path):
    for parent in ("monday", "tuesday"):
        shutil.copytree(fleet["cells"] / "cell_b", tmp_path / parent / "cell_b")
    out = tmp_path / "out"
    code, _, stderr = run(tmp_path / "monday" / "cell_b", str(tmp_path / "*day"),
                          "--out", out, "--no-plots")
    assert code == 0, stderr
    assert sorted(p.name for p in out.iterdir()) == ["cell_b", "cell_b_2", "fleet"]
    for name in ("cell_b", "cell_b_2"):
        assert (out / name / "relative.csv").read_bytes() == (
            fleet["out"] / "cell_b" / "relative.csv").read_bytes()
    code, _, stderr = run(str(tmp_path / "nothing*"), "--out", tmp_path / "o2")
    assert code == 2 and "no recording matches this pattern" in stderr
    assert not (tmp_path / "o2").exists()


def test_float_columns_of_the_dataset_are_float64(fleet):
    schema = pq.read_schema(fleet["out"] / "fleet" / "relative" / "recording=cell_a" /
                            "part-0.parquet")
    assert schema.field("sigma_min").type.bit_width == 64
    assert np.dtype(schema.field("stamp_ns").type.to_pandas_dtype()) == np.int64


def test_a_fleet_folder_is_replaced_by_a_single_run_only_with_force(fleet, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(fleet["out"], out)
    recording = fleet["cells"] / "cell_a"
    code, _, stderr = run(recording, "--out", out, "--no-plots")
    assert code == 2 and "exists already (give --force to replace it)" in stderr
    assert (out / "fleet" / "summary.csv").is_file()
    code, _, stderr = run(recording, "--out", out, "--no-plots", "--force")
    assert code == 0, stderr
    assert (out / "relative.csv").read_bytes() == (
        fleet["singles"]["cell_a"] / "relative.csv").read_bytes()
    assert not (out / "fleet").exists()


def test_a_local_worker_killed_mid_task_is_replaced_and_its_task_run_again(tmp_path):
    """The test kills the pool process whose staging folder (``.<name>.partial-<pid>``:
    it is in the middle of that recording's analysis) appears first."""
    cells = tmp_path / "cells"
    for k in range(4):  # 6 s at 250 Hz each; the plots drawn in the task (about a second)
        write_recording(cells / f"run_{k}", two_robot_stream(
            6.0, 250.0, TOOL, PART, start_ns=T0 + k * 3_600_000_000_000))
    out = tmp_path / "out"
    _, (code, _, stderr) = run_killing_a_task(  # a pool process: not this one
        [cells, "--out", out, "--jobs", "2"], out, lambda pid: pid != os.getpid())
    assert code == 0, stderr
    assert sorted(p.name for p in out.iterdir()) == ["fleet", "run_0", "run_1", "run_2",
                                                     "run_3"]
    for k in range(4):
        single = tmp_path / "single" / f"run_{k}"
        assert run(cells / f"run_{k}", "--out", single, "--no-plots")[0] == 0
        for file in ("relative.csv", "relative.mcap"):
            assert (out / f"run_{k}" / file).read_bytes() == (single / file).read_bytes()
        assert [p.name for p in (out / "fleet" / "relative" / f"recording=run_{k}").iterdir()
                ] == ["part-0.parquet"]
    rows = pq.read_table(out / "fleet" / "summary.parquet").to_pylist()
    assert [r["exit_status"] for r in rows] == [0, 0, 0, 0]
