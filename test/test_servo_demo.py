"""``coop_servo_demo`` (``make demo-servo``): runs, prints finite errors and a summary, exits 0.

Run as a subprocess in real time, as a user runs it: it asserts what the demo prints and that
the servo tracked (or, with ``--scenario obstacle``, stopped short of the part robot), not how
small the error is on a shared machine (the lockstep tests in test/test_ros_servo.py and
test/test_servo_demo_stall.py measure that deterministically). In make test only what holds
whatever the load: the obstacle run exits 0 with a summary true to its closest distance.

The circle run is a stress test: the demo exits 1 if the servo never tracked, and on a loaded
machine its wall-clock periods come late: the robots fall behind the circle and the servo
scales the motion to its limits (state ``limited``): 120 of 300 periods in 3 s, 96 of them
limited, at load 5 to 7 on 2 cores; no period tracking in 1 run of 3 at load 15 to 17. The
same claim in lockstep, the demo's own nodes on a simulated clock, is in make test
(test_servo_demo_stall.py: every period tracking after the first second, error under 1 mm).
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from coop_kinematics import Cooperation, load_robot
from coop_kinematics.ros.cooperation_node import base_pose_matrix
from coop_kinematics.ros.servo_demo import PART_BASE, START, circle_target, parse_args
from coop_kinematics.servo.law import pose_error


def _demo_command() -> list[str]:
    script = Path(sys.executable).with_name("coop_servo_demo")
    if script.exists():
        return [str(script)]
    found = shutil.which("coop_servo_demo")
    return [found] if found else [sys.executable, "-m", "coop_kinematics.ros.servo_demo"]


@pytest.mark.stress
def test_servo_demo_runs_prints_finite_errors_and_tracks():
    result = subprocess.run([*_demo_command(), "--duration", "3"], capture_output=True,
                            text=True, timeout=180, env=dict(os.environ))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Traceback" not in result.stderr
    rows = [line.split() for line in result.stdout.splitlines()
            if len(line.split()) == 13 and line.split()[3] in
            ("idle", "tracking", "halting", "singular", "limited", "stale", "joint_bound")]
    assert len(rows) >= 6, result.stdout  # 4 lines a second
    assert all(math.isfinite(float(v)) for row in rows for v in row[:3] + row[4:5] + row[7:])
    assert all(float(row[6]) > 0.0 for row in rows)  # d_min (mm; inf: no pair within d_i)
    # scale: the task scale s* in [0, 1]; nan without a live command
    assert all(math.isnan(float(row[5])) or 0.0 <= float(row[5]) <= 1.0 for row in rows)
    summary = result.stdout[result.stdout.index("summary after"):]
    assert "relative pose error after the first second" in summary
    assert "by state: " in summary and "tracking" in summary


def _obstacle_run() -> tuple[list[float], float, str]:
    """``coop_servo_demo --scenario obstacle --duration 4``: d_min (mm) of its live lines in
    a collision state, the summary's closest distance (mm) and the summary."""
    result = subprocess.run([*_demo_command(), "--scenario", "obstacle", "--duration", "4"],
                            capture_output=True, text=True, timeout=180, env=dict(os.environ))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Traceback" not in result.stderr
    d_min = [float(line.split()[6]) for line in result.stdout.splitlines()
             if len(line.split()) == 13 and line.split()[3].startswith("collision_")]
    summary = result.stdout[result.stdout.index("summary after"):]
    assert "obstacle: closest distance" in summary
    return d_min, float(summary.split("closest distance ")[1].split()[0]), summary


# What holds whatever the load: the run exits 0 and its summary says it stopped at d_s only
# when it did (to the printed mm). How close it came is judged in lockstep
# (test_servo_demo_stall.py: d_s - 1 mm, also with the servo stalled 0.6 s).
@pytest.mark.slow
def test_servo_demo_obstacle_runs_and_its_summary_matches_its_closest_distance():
    _, closest, summary = _obstacle_run()  # inf if it never came within d_i (a slow run)
    assert "the servo stopped at d_s" in summary or closest < 9.001
    assert "closer than d_s by" in summary or closest > 8.999


# Real time, a stress test: the demo freezes its heap and its sims hold a command at most
# SIM_COMMAND_TIMEOUT, so a paused process moves the robots by at most a damper-safe
# command held that long (test_servo_demo_stall.py, in lockstep). But the servo's dampers
# take its joint states as current, and those count as live for stale_timeout (0.25 s):
# two periods late keep d_s (test_servo_demo_stall.py), but 50 ms late the spindle came to
# 4.2 mm of the table and 80 ms late 3.4 mm into it (the same lockstep cell). Joint states
# delivered that late while the servo keeps its rate (a starved transport thread) would
# break d_min > 0; a machine so slow that the spindle never enters d_i prints no collision
# line.
@pytest.mark.stress
def test_servo_demo_obstacle_stops_at_the_safety_distance():
    d_min, closest, summary = _obstacle_run()
    assert d_min and min(d_min) > 0.0, summary
    assert "tool/spindle and part/table" in summary
    assert closest > 0.0


def test_circle_target_starts_at_the_start_pose_and_keeps_its_radius():
    coop = Cooperation(load_robot("3tr"), load_robot("2r"), np.eye(4),
                       base_pose_matrix(PART_BASE))
    start = coop.evaluate(START["tool"], None, None, START["part"], None, None).pose
    np.testing.assert_array_equal(circle_target(start, 0.0), start)
    centre = start[:3, 3] + np.array([-0.05, 0.0, 0.0])
    for t in (1.0, 2.5, 7.3):
        target = circle_target(start, t)
        assert np.linalg.norm(target[:3, 3] - centre) == pytest.approx(0.05, abs=1e-15)
        tilt = pose_error(start, target)[3:]  # about the part frame's x axis only
        assert tilt[1:] == pytest.approx([0.0, 0.0], abs=1e-15)
        assert tilt[0] == pytest.approx(math.radians(5.0) * math.sin(2 * math.pi * t / 10.0),
                                        abs=1e-12)
    assert parse_args([]).radius == 0.05 and parse_args([]).lap == 10.0
