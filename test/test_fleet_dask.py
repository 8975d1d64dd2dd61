"""analyze_bag --scheduler: the fleet's tasks on a Dask distributed cluster (a LocalCluster of
two worker processes on loopback) give the outputs of the local process pool and of single
runs: CSV and MCAP byte for byte, Parquet value for value; a worker killed by its process id
in the middle of a task is survived with the same outputs.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from test_fleet_dataset import run_killing_a_task

from coop_kinematics.cli.analyze_bag import main
from coop_kinematics.testing.recordings import two_robot_stream, write_recording

distributed = pytest.importorskip("distributed")

TOOL = ("q1", "q2", "q3", "q4")  # 3tr
PART = ("q5", "q6")  # 2r
T0 = 1_700_000_000_000_000_000
NAMES = ["run_0", "run_1", "run_2", "run_3"]


def run(*args: object) -> tuple[int, str, str]:
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main([*map(str, args)])
    return code, stdout.getvalue(), stderr.getvalue()


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  host="127.0.0.1", dashboard_address=None, memory_limit=0,
                                  silence_logs=logging.ERROR) as local:
        yield local


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict:
    base = tmp_path_factory.mktemp("dask")
    cells = base / "cells"
    for k, name in enumerate(NAMES):  # 4 s at 250 Hz each, an hour apart
        write_recording(cells / name, two_robot_stream(4.0, 250.0, TOOL, PART,
                                                       start_ns=T0 + k * 3_600_000_000_000))
    local = base / "local"
    assert run(cells, "--out", local, "--jobs", "2")[0] == 0
    single = base / "single"
    for name in NAMES:
        assert run(cells / name, "--out", single / name, "--no-plots")[0] == 0
    return {"base": base, "cells": cells, "local": local, "single": single}


def _assert_same_outputs(got: Path, local: Path, single: Path) -> None:
    for name in NAMES:
        for file in ("relative.csv", "relative.mcap"):
            data = (got / name / file).read_bytes()
            assert data == (local / name / file).read_bytes() == (single / name / file
                                                                  ).read_bytes(), (name, file)
        for file in ("relative.parquet", "inputs.parquet"):
            table = pq.read_table(got / name / file)
            assert table.num_rows > 0
            assert table.equals(pq.read_table(local / name / file)), (name, file)
            assert table.equals(pq.read_table(single / name / file)), (name, file)
        partition = got / "fleet" / "relative" / f"recording={name}"
        assert [p.name for p in partition.iterdir()] == ["part-0.parquet"]
    assert pq.read_table(got / "fleet" / "summary.parquet").equals(
        pq.read_table(local / "fleet" / "summary.parquet"))
    assert (got / "fleet" / "summary.csv").read_bytes() == (
        local / "fleet" / "summary.csv").read_bytes()
    assert sorted(p.name for p in got.iterdir()) == sorted([*NAMES, "fleet"])  # no litter


def test_dask_cluster_gives_the_local_pools_and_single_runs_outputs(cluster, recordings):
    out = recordings["base"] / "on_dask"
    code, stdout, stderr = run(recordings["cells"], "--out", out, "--scheduler",
                               cluster.scheduler_address)
    assert code == 0, stderr
    assert "fleet: 4 recordings (0 up to date, not redone; 0 not analysed whole)" in stdout
    _assert_same_outputs(out, recordings["local"], recordings["single"])


def test_the_scheduler_address_is_taken_from_the_environment(cluster, recordings,
                                                             monkeypatch):
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", cluster.scheduler_address)
    out = recordings["base"] / "from_env"
    code, _, stderr = run(recordings["cells"] / "run_0", "--out", out, "--no-plots")
    assert code == 0, stderr
    # one recording given: still one task on the cluster, in the fleet layout
    assert sorted(p.name for p in out.iterdir()) == ["fleet", "run_0"]
    assert (out / "run_0" / "relative.csv").read_bytes() == (
        recordings["single"] / "run_0" / "relative.csv").read_bytes()


def test_a_worker_killed_mid_task_is_survived_with_the_same_outputs(cluster, recordings):
    """The test kills the worker whose staging folder (``.<name>.partial-<pid>``: it is
    in the middle of that recording's analysis) appears first."""
    out = recordings["base"] / "killed"
    client = distributed.Client(cluster.scheduler_address)
    try:
        worker_pids = set(client.run(os.getpid).values())
    finally:
        client.close()
    _, (code, _, stderr) = run_killing_a_task(
        [recordings["cells"], "--out", out, "--scheduler", cluster.scheduler_address], out,
        lambda pid: pid in worker_pids)
    assert code == 0, stderr
    _assert_same_outputs(out, recordings["local"], recordings["single"])
