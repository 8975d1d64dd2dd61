"""Many starts of the console scripts' ``main(argv)``, in one child process, each failing alone.

A bad start (bad configuration, malformed ``--ros-args``) must print one line and exit 2.
Checking dozens of them as separate processes costs an interpreter start and the package's
imports each (about 1.5 s); here they run one after the other in one child process, each in
a fresh rclpy context, with file descriptor 2 captured per start (rcl writes there itself).
``main(argv)`` is exactly what the console script calls (setup.py's entry points); the
scripts themselves are started as processes by test_ros_robot_node_process.py and
test_reliability_config.py.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

MAINS = {
    "robot_kinematics": "coop_kinematics.ros.robot_node",
    "cooperation": "coop_kinematics.ros.cooperation_node",
    "joint_state_sim": "coop_kinematics.ros.sim_node",
    "cooperative_servo": "coop_kinematics.ros.servo_node",
}

_DRIVER = """
import faulthandler, importlib, json, os, sys, tempfile, traceback
mains, per_start, results_path = json.loads(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
# a start that hangs: every thread's stack on the real stderr (fd 2 is each start's capture),
# then exit, so that the parent names that start and goes on with the next in a new child
real_stderr = os.fdopen(os.dup(2), "w")
with open(results_path, "a") as results:
    for index, program, argv in json.load(sys.stdin):
        print("start:", index, program, *argv, file=real_stderr, flush=True)
        faulthandler.dump_traceback_later(per_start, exit=True, file=real_stderr)
        with tempfile.TemporaryFile(mode="w+") as capture:
            sys.stdout.flush(); sys.stderr.flush()
            saved = os.dup(2)
            os.dup2(capture.fileno(), 2)
            try:
                main = importlib.import_module(mains[program]).main
                code = main([program, *argv])
            except BaseException as exc:  # reported as the start's failure, not the driver's
                traceback.print_exc()
                code = f"raised {type(exc).__name__}"
            finally:
                sys.stderr.flush()
                os.dup2(saved, 2)
                os.close(saved)
            faulthandler.cancel_dump_traceback_later()
            capture.seek(0)
            results.write(json.dumps([index, code, capture.read()]) + "\\n")
            results.flush()
"""


def run_mains(starts: Sequence[tuple[str, Sequence[str]]], cwd: Path | None = None,
              per_start_timeout: float = 60.0) -> list[tuple[int | str, str]]:
    """``(exit code, stderr)`` of ``main([program, *argv])`` for each ``(program, argv)``.

    Each start fails alone: one that hangs longer than ``per_start_timeout`` (or kills the
    child) gets ``("hung or crashed: ...", <its stacks and the child's stderr>)``, and the
    starts after it run in a new child. The first start pays the package's imports (the
    first import of the first program's module is inside its timeout).
    """
    pending = [(index, program, list(argv)) for index, (program, argv) in enumerate(starts)]
    results: dict[int, tuple[int | str, str]] = {}
    with tempfile.TemporaryDirectory() as scratch:
        results_path = Path(scratch) / "results.jsonl"
        while pending:
            child = subprocess.Popen(
                [sys.executable, "-c", _DRIVER, json.dumps(MAINS), str(per_start_timeout),
                 str(results_path)],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                text=True, cwd=cwd, env=dict(os.environ, RCUTILS_COLORIZED_OUTPUT="0"),
            )
            try:
                _, child_stderr = child.communicate(
                    json.dumps(pending), timeout=per_start_timeout * len(pending) + 60.0)
            except subprocess.TimeoutExpired:  # faulthandler did not end it: kill it
                child.kill()
                _, child_stderr = child.communicate()
            if results_path.exists():
                for line in results_path.read_text().splitlines():
                    index, code, stderr = json.loads(line)
                    results[index] = (code, stderr)
            done = [start for start in pending if start[0] in results]
            pending = [start for start in pending if start[0] not in results]
            if pending and child.returncode == 0:
                raise AssertionError(f"the child ended without running {pending[0]}:\n"
                                     f"{child_stderr[-8000:]}")
            if pending:  # the first start without a result hung or killed the child
                index, program, argv = pending.pop(0)
                results[index] = (
                    f"hung or crashed: exit {child.returncode} of the child running "
                    f"{program} {' '.join(argv)} (after {len(done)} others)",
                    child_stderr[-8000:])
    return [results[index] for index in range(len(starts))]
