"""analyze_bag --split-minutes: a recording longer than N minutes analysed as several tasks
gives the outputs of one task (CSV, MCAP and metadata.yaml byte for byte, Parquet value for
value, summary.json but its timing, the fleet's partition and summary row), on the local
pool and on a Dask LocalCluster of two worker processes; the pipeline's state snapshot
carries every count and estimate across a cut.

The recording: 150 s of two robots at 20 Hz (three 1-minute parts), disturbed where state
matters at a cut: rejected inputs (NaN, a wrong name list) before the first cut, the part
robot silent from 59.2 s to 60.9 s (the tool's states wait and are dropped across the cut,
the part robot turns stale, its estimator restarts after the gap), zero stamps.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import pickle
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from coop_kinematics.analysis.pipeline import CooperationPipeline
from coop_kinematics.analysis.recording import batched, joint_state_cdr, open_recording
from coop_kinematics.cli.analyze_bag import main
from coop_kinematics.testing.recordings import two_robot_stream, write_recording

TOOL = ("q1", "q2", "q3", "q4")  # 3tr
PART = ("q5", "q6")  # 2r
T0 = 1_700_000_000_000_000_000
ROBOTS = ("--tool-robot", "3tr", "--part-robot", "2r")
TOOL_TOPIC, PART_TOPIC = "/tool/joint_states", "/part/joint_states"


def run(*args: object) -> tuple[int, str, str]:
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main([*map(str, args)])
    return code, stdout.getvalue(), stderr.getvalue()


def disturbed_stream() -> list[tuple[str, int, bytes]]:
    """The recording's messages (module docstring), in log-time order."""
    messages = []
    for topic, log_ns, data in two_robot_stream(150.0, 20.0, TOOL, PART, start_ns=T0):
        t = (log_ns - T0) * 1e-9
        stamp_ns = log_ns - 300_000
        if topic == PART_TOPIC and 59.2 <= t < 60.9:
            continue
        if topic == TOOL_TOPIC and round(t * 20) % 97 == 13:
            data = joint_state_cdr(stamp_ns, TOOL, [np.nan, 0.0, 0.0, 0.0])
        elif topic == TOOL_TOPIC and round(t * 20) == 1150:
            data = joint_state_cdr(stamp_ns, ("q1", "q2", "q3", "qx"), [0.0] * 4)
        elif topic == PART_TOPIC and round(t * 20) % 211 == 5:
            data = joint_state_cdr(0, PART, [0.1, 0.2])
        messages.append((topic, log_ns, data))
    return messages


@pytest.fixture(scope="module")
def outputs(tmp_path_factory) -> dict:
    base = tmp_path_factory.mktemp("split")
    recording = write_recording(base / "cells" / "long", disturbed_stream())
    whole = base / "whole"  # one task: the recording as a fleet of one, not split
    assert run(base / "cells", "--out", whole, "--jobs", "1", *ROBOTS)[0] == 0
    split = base / "split"
    code, stdout, stderr = run(recording, "--out", split, "--jobs", "2", "--split-minutes", "1",
                               *ROBOTS)
    assert code == 0, stderr
    return {"base": base, "recording": recording, "whole": whole, "split": split,
            "stdout": stdout}


def assert_same_outputs(got: Path, want: Path) -> None:
    """``got`` (an OUT of a split run) holds the outputs of ``want`` (an OUT of one task)."""
    for name in ("relative.csv", "relative.mcap", "metadata.yaml"):
        assert (got / "long" / name).read_bytes() == (want / "long" / name).read_bytes(), name
    for name in ("relative.parquet", "inputs.parquet"):
        assert pq.read_table(got / "long" / name).equals(pq.read_table(want / "long" / name))
    summaries = [json.loads((d / "long" / "summary.json").read_text()) for d in (got, want)]
    for summary in summaries:
        summary.pop("analysis_seconds")
    assert summaries[0] == summaries[1]
    partition = Path("fleet", "relative", "recording=long", "part-0.parquet")
    assert pq.read_table(got / partition).equals(pq.read_table(want / partition))
    assert (got / "fleet" / "summary.csv").read_text() == (
        want / "fleet" / "summary.csv").read_text().replace(str(want), str(got))
    assert pq.read_table(got / "fleet" / "summary.parquet").drop(["path"]).equals(
        pq.read_table(want / "fleet" / "summary.parquet").drop(["path"]))
    assert [p.name for p in got.iterdir() if p.name.startswith(".")] == []


def test_the_recording_exercises_state_at_the_cuts(outputs):
    summary = json.loads((outputs["whole"] / "long" / "summary.json").read_text())
    robots = summary["robots"]
    assert summary["recording"]["log_time"]["duration_s"] > 120.0  # three parts of 1 min
    assert robots["tool"]["rejected_by_reason"]["non_finite"] >= 30
    assert robots["tool"]["rejected_by_reason"]["missing_joint"] == 1
    assert robots["part"]["stale_events"] == 1 and robots["part"]["estimator_resets"] >= 1
    assert robots["part"]["zero_stamps"] >= 10
    assert robots["tool"]["unpaired"] >= 30  # the states waiting while the part was silent


def test_split_into_minute_tasks_on_the_local_pool_gives_the_outputs_of_one(outputs):
    assert_same_outputs(outputs["split"], outputs["whole"])
    assert "fleet: 1 recordings (0 up to date, not redone; 0 not analysed whole; 1 split " \
        "into 3 tasks)" in outputs["stdout"]


def test_a_split_run_over_its_outputs_skips_the_recording(outputs):
    code, stdout, _ = run(outputs["recording"], "--out", outputs["split"], "--jobs", "2",
                          "--split-minutes", "1", *ROBOTS)
    assert code == 0
    assert "fleet: 1 recordings (1 up to date, not redone;" in stdout
    assert_same_outputs(outputs["split"], outputs["whole"])


def test_split_minutes_must_be_positive(outputs, tmp_path):
    code, _, stderr = run(outputs["recording"], "--out", tmp_path / "x", "--split-minutes", "0")
    assert code == 2
    assert "--split-minutes: must be more than 0" in stderr


def test_a_pipeline_resumed_from_a_pickled_snapshot_continues_to_the_bit(outputs):
    recording = open_recording(outputs["recording"], TOOL_TOPIC, PART_TOPIC)
    messages = list(recording.messages())
    recording.close()
    values = {"tool_robot": "3tr", "part_robot": "2r"}
    whole = CooperationPipeline(values, batch_size=256)
    want = list(whole.run(batched(messages, 256)))
    cut = next(i for i, (_, log_ns, _) in enumerate(messages) if log_ns - T0 >= 60_000_000_000)
    first = CooperationPipeline(values, batch_size=256)
    got = list(first.run(batched(messages[:cut], 256)))
    then = CooperationPipeline(values, batch_size=256)
    then.resume(pickle.loads(pickle.dumps(first.snapshot())))
    got += list(then.run(batched(messages[cut:], 256)))
    for name in ("stamp_ns", "log_ns", "pose", "twist", "twist_part", "accel", "jacobian"):
        np.testing.assert_array_equal(np.concatenate([getattr(c, name) for c in got]),
                                      np.concatenate([getattr(c, name) for c in want]))
    assert then.counts() == whole.counts()
    assert then.stale_events_log_ns == whole.stale_events_log_ns


def test_split_into_minute_tasks_on_a_dask_cluster_gives_the_outputs_of_one(outputs):
    distributed = pytest.importorskip("distributed")
    got = outputs["base"] / "dask"
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  host="127.0.0.1", dashboard_address=":0", memory_limit=0,
                                  silence_logs=logging.ERROR) as cluster:
        code, stdout, stderr = run(outputs["recording"], "--out", got, "--split-minutes", "1",
                                   "--scheduler", cluster.scheduler_address, *ROBOTS)
    assert code == 0, stderr
    assert "1 split into 3 tasks" in stdout
    assert_same_outputs(got, outputs["whole"])
