"""Benchmark of a fleet run of ``analyze_bag`` (issue 22), in the same run as its references.

``bench_fleet(count, seconds)`` generates ``count`` recordings of ``seconds`` s each (two
robots at 100 Hz, ``coop_kinematics.testing.recordings``; cached under the system's temp
folder) and times the commands a user types, from outside, each in a fresh output folder:

- ``analyze_bag CELLS --out DIR --jobs 2 --no-plots`` against the same with ``--jobs 1``
  (target: at least 1.7x faster, i.e. a wall-time ratio <= 0.59, on 2 cores);
- the same 2-worker run against the sum of ``count`` single runs ``analyze_bag RECORDING
  --out DIR --no-plots`` (each its own process: what a script over the recordings does).

- the CPU time (user + system, of the command and its processes) of the 2-worker run
  against the 1-worker run: what running in parallel costs, whatever the machine's load.

``bench_split(seconds, rate_hz)``: one recording of ``seconds`` s (two robots at
``rate_hz``) on a ``distributed.LocalCluster`` of 2 worker processes, ``analyze_bag REC
--scheduler ADDR --split-minutes 1`` against the same without ``--split-minutes`` (one
task), wall time; and the peak resident memory of a worker (``ru_maxrss``, each run on a
fresh cluster) for that recording in 1-minute tasks against a recording of 60 s.

``--no-plots``: the per-recording PNGs cost about a second each, the same in every engine,
and would make the figure measure matplotlib. On a shared machine the ratios of one run are
what counts, not the seconds; the rows' notes give the load average. Under load the wall
ratios say little: Linux's autogroup scheduler gives each session (each helper, terminal or
job) an equal share of the cores, however many processes it runs, so a second worker gets
no more CPU while other sessions keep the cores busy; the CPU-time row does not depend on
that.

    .venv/bin/python bench/fleet.py [COUNT [SECONDS]] [--without-single-runs]   # the rows
    .venv/bin/python bench/fleet.py --split [SECONDS [RATE_HZ]]                 # split rows
"""

from __future__ import annotations

import logging
import os
import resource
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


def _cpu_of_children() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _timed_cpu(args: list[str]) -> tuple[float, float]:
    """Wall time and CPU time (the command and every process it waited for)."""
    cpu = _cpu_of_children()
    started = time.perf_counter()
    result = subprocess.run([*COMMAND, *args], capture_output=True, text=True, check=False)
    wall = time.perf_counter() - started
    if result.returncode != 0:
        raise RuntimeError(f"analyze_bag {' '.join(args)}: exit {result.returncode}: "
                           f"{result.stderr.strip()[:300]}")
    return wall, _cpu_of_children() - cpu


def _timed(args: list[str]) -> float:
    return _timed_cpu(args)[0]


def _load() -> str:
    return f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"


def bench_fleet(count: int = 200, seconds: float = 10.0, single_runs: bool = True
                ) -> list[Row]:
    """The rows (see the module docstring); ``single_runs`` False leaves the sum of single
    runs out (``count`` process start-ups: the longest part)."""
    cells = fleet_recordings(count, seconds)
    section = "fleet"
    label = f"{count} recordings x {seconds:g} s, 2 robots at 100 Hz"
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch)
        load = _load()
        one, one_cpu = _timed_cpu([str(cells), "--out", str(out / "one"), "--jobs", "1",
                                   "--no-plots"])
        two, two_cpu = _timed_cpu([str(cells), "--out", str(out / "two"), "--jobs", "2",
                                   "--no-plots"])
        rows = [Row(section, f"`analyze_bag CELLS --jobs 2` vs `--jobs 1`, wall ({label})",
                    two, one, "s", "<= 0.59x (>= 1.7x faster)",
                    note=f"speed-up {one / two:.2f}x; {load} before, {_load()} after"),
                Row(section, "`analyze_bag CELLS --jobs 2` vs `--jobs 1`, CPU time of the "
                    "command and its workers", two_cpu, one_cpu, "s",
                    "~1.0x (parallel runs cost no extra work)",
                    note=f"{one_cpu / count * 1e3:.0f} ms CPU per recording with 1 worker")]
        if single_runs:
            singles = sum(_timed([str(recording), "--out",
                                  str(out / "single" / recording.name), "--no-plots"])
                          for recording in sorted(cells.glob("cell_*")))
            rows.append(Row(section, f"`analyze_bag CELLS --jobs 2` vs the sum of {count} "
                            "single runs, wall", two, singles, "s",
                            note=f"speed-up {singles / two:.2f}x"))
    return rows


def _cluster_run(recording: Path, out: Path, split: bool) -> tuple[float, int]:
    """``analyze_bag RECORDING`` on a fresh 2-worker LocalCluster: wall time and the largest
    peak resident memory of its workers (bytes)."""
    import distributed

    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  host="127.0.0.1", dashboard_address=":0", memory_limit=0,
                                  silence_logs=logging.ERROR) as cluster, \
            distributed.Client(cluster) as client:
        wall = _timed([str(recording), "--out", str(out), "--no-plots", "--scheduler",
                       cluster.scheduler_address, *(["--split-minutes", "1"] if split else [])])
        peaks = client.run(lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    return wall, max(peaks.values()) * 1024  # (ru_maxrss is in KiB on Linux)


def bench_split(seconds: float = 600.0, rate_hz: float = 1000.0) -> list[Row]:
    """The split rows (see the module docstring)."""
    from coop_kinematics.testing.recordings import two_robot_stream, write_recording

    section = "fleet"
    folder = Path(tempfile.gettempdir()) / "coop_fleet_bench_split"
    recordings = {}
    for length in (60.0, seconds):
        path = folder / f"rec_{length:g}s_{rate_hz:g}hz"
        if not (path / ".complete").exists():
            shutil.rmtree(path, ignore_errors=True)
            write_recording(path, two_robot_stream(length, rate_hz, TOOL, PART))
            (path / ".complete").write_text("")
        recordings[length] = path
    label = f"{seconds:g} s, 2 robots at {rate_hz:g} Hz, LocalCluster of 2 workers"
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch)
        load = _load()
        whole, _ = _cluster_run(recordings[seconds], out / "whole", split=False)
        split, split_peak = _cluster_run(recordings[seconds], out / "split", split=True)
        _, short_peak = _cluster_run(recordings[60.0], out / "short", split=True)
        same = all((out / "whole" / recordings[seconds].name / name).read_bytes()
                   == (out / "split" / recordings[seconds].name / name).read_bytes()
                   for name in ("relative.csv", "relative.mcap"))
    if not same:
        raise RuntimeError("the split run's relative.csv or relative.mcap differs from one "
                           "task's")
    return [Row(section, f"`analyze_bag REC --split-minutes 1` vs one task, wall ({label})",
                split, whole, "s", "< 1x (faster)",
                note=f"speed-up {whole / split:.2f}x; outputs identical; {load} before, "
                     f"{_load()} after"),
            Row(section, f"peak RSS of a worker: {seconds:g} s recording in 1-minute tasks "
                "vs a 60 s recording", split_peak / 2**20, short_peak / 2**20, "MiB",
                "~1x (flat in recording length)")]


if __name__ == "__main__":
    from run import print_table

    if "--split" in sys.argv:
        numbers = [float(a) for a in sys.argv[1:] if a != "--split"]
        print_table(bench_split(*numbers))
        sys.exit(0)
    arguments = [a for a in sys.argv[1:] if a != "--without-single-runs"]
    print_table(bench_fleet(int(arguments[0]) if arguments else 200,
                            float(arguments[1]) if len(arguments) > 1 else 10.0,
                            single_runs="--without-single-runs" not in sys.argv))
