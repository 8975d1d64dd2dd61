"""Benchmark of a fleet run of ``analyze_bag`` (issue 22), in the same run as its references.

``bench_fleet(count, seconds)`` generates ``count`` recordings of ``seconds`` s each (two
robots at 100 Hz, ``coop_kinematics.testing.recordings``; cached under the system's temp
folder) and times the commands a user types, from outside, each in a fresh output folder:

- ``analyze_bag CELLS --out DIR --jobs 2 --no-plots`` against the same with ``--jobs 1``
  (target: at least 1.7x faster, i.e. a wall-time ratio <= 0.59, on 2 cores);
- the same 2-worker run against the sum of ``count`` single runs ``analyze_bag RECORDING
  --out DIR --no-plots`` (each its own process: what a script over the recordings does).

``--no-plots``: the per-recording PNGs cost about a second each, the same in every engine,
and would make the figure measure matplotlib. On a shared machine the ratios of one run are
what counts, not the seconds.

    .venv/bin/python bench/fleet.py [COUNT [SECONDS]] [--without-single-runs]   # the rows
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from kernels import Row

TOOL = ("q1", "q2", "q3", "q4")  # 3tr
PART = ("q5", "q6")  # 2r
COMMAND = [str(Path(sys.executable).parent / "analyze_bag")]


def fleet_recordings(count: int, seconds: float) -> Path:
    """``count`` generated recordings of ``seconds`` s (made once, then reused)."""
    from coop_kinematics.testing.recordings import two_robot_stream, write_recording

    folder = Path(tempfile.gettempdir()) / f"coop_fleet_bench_{count}x{seconds:g}s"
    done = folder / ".complete"
    if done.exists():
        return folder
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    for k in range(count):
        write_recording(folder / f"cell_{k:03d}", two_robot_stream(
            seconds, 100.0, TOOL, PART, start_ns=1_700_000_000_000_000_000 + k * 10**12))
    done.write_text("")
    return folder


def _timed(args: list[str]) -> float:
    started = time.perf_counter()
    result = subprocess.run([*COMMAND, *args], capture_output=True, text=True, check=False)
    wall = time.perf_counter() - started
    if result.returncode != 0:
        raise RuntimeError(f"analyze_bag {' '.join(args)}: exit {result.returncode}: "
                           f"{result.stderr.strip()[:300]}")
    return wall


def bench_fleet(count: int = 200, seconds: float = 10.0, single_runs: bool = True
                ) -> list[Row]:
    """The rows (see the module docstring); ``single_runs`` False leaves the sum of single
    runs out (``count`` process start-ups: the longest part)."""
    cells = fleet_recordings(count, seconds)
    section = "fleet"
    label = f"{count} recordings x {seconds:g} s, 2 robots at 100 Hz"
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch)
        one = _timed([str(cells), "--out", str(out / "one"), "--jobs", "1", "--no-plots"])
        two = _timed([str(cells), "--out", str(out / "two"), "--jobs", "2", "--no-plots"])
        rows = [Row(section, f"`analyze_bag CELLS --jobs 2` vs `--jobs 1`, wall ({label})",
                    two, one, "s", "<= 0.59x (>= 1.7x faster)",
                    note=f"speed-up {one / two:.2f}x")]
        if single_runs:
            singles = sum(_timed([str(recording), "--out",
                                  str(out / "single" / recording.name), "--no-plots"])
                          for recording in sorted(cells.glob("cell_*")))
            rows.append(Row(section, f"`analyze_bag CELLS --jobs 2` vs the sum of {count} "
                            "single runs, wall", two, singles, "s",
                            note=f"speed-up {singles / two:.2f}x"))
    return rows


if __name__ == "__main__":
    from run import print_table

    arguments = [a for a in sys.argv[1:] if a != "--without-single-runs"]
    print_table(bench_fleet(int(arguments[0]) if arguments else 200,
                            float(arguments[1]) if len(arguments) > 1 else 10.0,
                            single_runs="--without-single-runs" not in sys.argv))
