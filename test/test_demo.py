"""``coop_demo`` (the main job, ``make demo``): runs, prints finite relative twists, exits 0,
and with ``--record DIR`` writes a recording that ``analyze_bag`` analyses (docs/analysis.md).

The demo runs once, as a user runs it (a subprocess: ``make demo DEMO_ARGS="--record
demo_bag"``), and both its table and its recording are checked; then ``analyze_bag
demo_bag ...`` as a subprocess too. The domain id reserved by the suite's conftest is
inherited through the environment. Bad arguments are refused by the same ``main(argv)``
the console script calls, in this process.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from coop_kinematics.ros.demo import main, parse_args

pytestmark = pytest.mark.slow


def _demo_command() -> list[str]:
    script = Path(sys.executable).with_name("coop_demo")
    if script.exists():
        return [str(script)]
    found = shutil.which("coop_demo")
    if found:
        return [found]
    return [sys.executable, "-m", "coop_kinematics.ros.demo"]


def _table_rows(stdout: str) -> list[list[float]]:
    """The live table's data rows: t, pairs, vx, vy, vz, wx, wy, wz, skew."""
    rows = []
    for line in stdout.splitlines():
        fields = line.split()
        if len(fields) == 9:
            try:
                rows.append([float(f) for f in fields])
            except ValueError:
                continue
    return rows


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory) -> tuple[subprocess.CompletedProcess[str], Path]:
    """``coop_demo --duration 1 --record DIR``: the finished process and DIR."""
    bag = tmp_path_factory.mktemp("demo") / "demo_bag"
    result = subprocess.run([*_demo_command(), "--duration", "1", "--record", str(bag)],
                            capture_output=True, text=True, timeout=180, env=dict(os.environ))
    return result, bag


def test_demo_runs_and_prints_finite_relative_twists(demo_run):
    """Nothing here depends on how fast the machine is: the run lasts 1 s from the first
    relative twist, and its last table line, printed at the end, has pairs (exit 0 means a
    relative twist arrived). How many lines were printed before is not counted."""
    result, _ = demo_run
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Traceback" not in result.stderr
    rows = _table_rows(result.stdout)
    assert rows and rows[-1][1] > 0, result.stdout
    with_twist = [r for r in rows if r[1] > 0]
    for row in with_twist:
        assert all(math.isfinite(v) for v in row)
        assert 0.0 <= row[8] <= 5.0  # the pair's skew, ms, within max_skew
    # the robots move: the relative twist is not identically zero
    assert max(abs(v) for r in with_twist for v in r[2:8]) > 1e-3
    summary = result.stdout[result.stdout.index("summary after"):]
    assert "/relative_twist" in summary and "largest skew of a pair" in summary
    counts = {line.split()[0]: int(line.split()[1]) for line in summary.splitlines()
              if line.strip().startswith("/")}
    assert counts["/relative_twist"] > 0 and counts["/tool/joint_states"] > 0


def test_demo_records_a_bag_that_analyze_bag_analyses(demo_run, tmp_path):
    demo, bag = demo_run
    assert demo.returncode == 0, demo.stdout + demo.stderr
    recorded = int(re.search(r"recorded (\d+) joint_states into", demo.stdout).group(1))
    assert recorded > 10  # two robots at 100 Hz for 1 s (fewer on a loaded machine)
    assert (bag / "metadata.yaml").is_file()
    out = tmp_path / "analysis"
    analysis = subprocess.run(
        [str(Path(sys.executable).with_name("analyze_bag")), str(bag), "--out", str(out),
         "--tool-robot", "3tr", "--part-robot", "2r",
         "--part-base-pose", "1.2", "0", "0", "0", "0", repr(math.pi),
         "--max-skew", "0.5", "--no-plots"],  # the plots: test_analyze_bag.py
        capture_output=True, text=True, timeout=300)
    assert analysis.returncode == 0, analysis.stdout + analysis.stderr
    summary = json.loads((out / "summary.json").read_text())
    robots = summary["robots"]
    assert robots["tool"]["messages"] + robots["part"]["messages"] == recorded
    assert robots["tool"]["rejected"] == robots["part"]["rejected"] == 0
    pairs = summary["pairs"]["made"]
    # every accepted state is in exactly one pair or left unpaired (how many pair depends on
    # the machine's load, through the simulators' stamps: not checked)
    for role in ("tool", "part"):
        assert robots[role]["accepted"] == pairs + robots[role]["unpaired"]
    assert pairs >= 1
    with (out / "relative.csv").open() as stream:
        assert sum(1 for _ in stream) == pairs + 1
    assert summary["largest_relative_speed"]["linear_m_s"]["value"] > 0.0


def test_demo_bad_arguments_exit_2_with_one_line(capsys):
    assert main(["--duration", "-1"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert "--duration" in err and "positive" in err


def test_demo_refuses_an_existing_record_directory(tmp_path, capsys):
    assert main(["--duration", "1", "--record", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip() == (
        f"coop_demo: error: --record: {tmp_path} exists already")


def test_demo_options():
    options = parse_args(["--duration", "2.5", "--part-base", "1,0,0,0,0,0.5"])
    assert options.duration == 2.5
    assert options.part_base == [1.0, 0.0, 0.0, 0.0, 0.0, 0.5]
    assert parse_args([]).duration == 5.0
