"""Benchmarks of coop_kinematics: one table of figures and ratios (``make bench``).

    .venv/bin/python bench/run.py            # full run (end-to-end 60 s)
    .venv/bin/python bench/run.py --quick    # short run (end-to-end 10 s)

Sections: kernel (per-state evaluation vs Pinocchio: the front-door call, the node's call
into a buffer, without numba), start-up, cooperation, batch (100,000 states vs a Python loop
of Pinocchio calls: later calls, the first call of a fresh process, without numba), nodes
(robot_kinematics CPU per message vs a bare relay publishing the same messages), end to end
(two robots at 1 kHz through separate processes), servo (CPU per cooperative_servo period),
servo-e2e (the servo loop at 1 kHz through separate processes), analysis (analyze_bag on a
generated recording of two robots at 1 kHz, 10 minutes, against rosbags reading and
deserializing the same messages: bench/analysis.py), collision (CollisionScene.damper_rows
against every pair through coal, and the servo step with that scene against the step
without it: bench/collision_bench.py) and fleet (analyze_bag over 200 recordings of 10 s, 2
workers against 1 and against single runs; one 600 s recording in 1-minute tasks on a
2-worker LocalCluster against one task, and a worker's peak memory: bench/fleet.py). Every ratio
is against a reference measured in the same run. CPU figures are process CPU time; medians
over repeats.
"""

from __future__ import annotations

import argparse
import io
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from kernels import (
    Row,
    bench_batch,
    bench_cooperation,
    bench_kernels,
    bench_no_numba_batch,
    bench_startup,
)


def machine_description() -> str:
    """CPU model and core count (lscpu), Python and the key packages."""
    model = platform.processor() or "unknown CPU"
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True,
                                   check=False).stdout.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except OSError:
        pass
    versions = []
    for package in ("numpy", "numba", "pin", "rclpy"):
        try:
            from importlib.metadata import version

            name = "ros-jazzy-rclpy" if package == "rclpy" else package
            versions.append(f"{package} {version(name)}")
        except Exception:
            versions.append(f"{package} absent")
    load = os.getloadavg()
    return (f"{model}, {os.cpu_count()} cores; Python {platform.python_version()}; "
            f"{', '.join(versions)}; load average at start {load[0]:.2f}")


def _fmt(value: float | None, unit: str) -> str:
    if value is None:
        return "-"
    if unit in ("µs", "µs/state", "µs/msg", "ms", "s"):
        return f"{value:,.3f}" if value < 10 else f"{value:,.1f}"
    if unit == "%":
        return f"{value:.1f}"
    return f"{value:,.4g}"


def print_table(rows: list[Row], out=sys.stdout) -> None:
    """Markdown table: section | item | ours | reference | unit | ratio | target."""
    print("| section | item | ours | reference | unit | ours / ref | target |", file=out)
    print("|---|---|---:|---:|---|---:|---|", file=out)
    for row in rows:
        ratio = row.ratio
        ratio_text = "-" if ratio is None else (f"{ratio:.2f}x" if ratio >= 0.05
                                                  else f"1/{1 / ratio:,.0f}")
        if ratio_text == "1.00x" and ratio != 1.0:  # never a rounded 1.00x hiding a shortfall
            ratio_text = f"{ratio:.6g}x"
        item = row.item + (f" ({row.note})" if row.note else "")
        print(f"| {row.section} | {item} | {_fmt(row.ours, row.unit)} | "
              f"{_fmt(row.reference, row.unit)} | {row.unit} | {ratio_text} | {row.target} |",
              file=out)


BEGIN_MARK = "<!-- bench/run.py results: begin (generated, do not edit) -->"
END_MARK = "<!-- bench/run.py results: end -->"


def write_results(path: Path, machine: str, command: str, table: str, seconds: float) -> None:
    """Replace the generated block of ``path`` (between the markers) with this run's results.

    The rest of the file (prose, other sections) is kept; without markers the block is
    appended.
    """
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    block = "\n".join([
        BEGIN_MARK,
        f"Run {stamp}, {seconds:.0f} s. Machine: {machine}.",
        "",
        f"Command: `{command}`",
        "",
        table.rstrip("\n"),
        END_MARK,
    ])
    text = path.read_text() if path.exists() else "# Benchmarks\n"
    if BEGIN_MARK in text and END_MARK in text:
        head, rest = text.split(BEGIN_MARK, 1)
        _, tail = rest.split(END_MARK, 1)
        text = head + block + tail
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    path.write_text(text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter run (e2e 10 s)")
    parser.add_argument("--only", nargs="*", default=None,
                        choices=("kernel", "startup", "cooperation", "batch", "nodes", "e2e",
                                 "servo", "servo-e2e", "analysis", "collision", "fleet"),
                        help="run only these sections")
    parser.add_argument("--e2e-rates", nargs="+", type=float, default=[1000.0, 250.0],
                        metavar="HZ", help="the e2e section's input rates (default 1000 250; "
                        "`--only e2e --e2e-rates 1000`: the 60 s run at 1 kHz x 2 alone)")
    parser.add_argument("--write-doc", type=Path, default=None, metavar="PATH",
                        help="also put the machine, command and table into PATH "
                        "(the generated block of docs/benchmarks.md)")
    args = parser.parse_args(argv)
    sections = args.only or ["kernel", "startup", "cooperation", "batch", "nodes", "e2e",
                             "servo", "servo-e2e", "analysis", "collision", "fleet"]
    quick = args.quick
    started = time.time()
    machine = machine_description()
    command = " ".join([".venv/bin/python", *sys.argv])
    print(f"machine: {machine}", flush=True)
    print(f"command: {command}", flush=True)
    rows: list[Row] = []
    calls, repeats = (1000, 15) if quick else (3000, 31)
    if "kernel" in sections:
        rows += bench_kernels(calls, repeats)
    if "startup" in sections:
        rows += bench_startup()
    if "cooperation" in sections:
        rows += bench_cooperation(calls, repeats)
    if "batch" in sections:
        rows += bench_batch(100_000, 2000 if quick else 5000, 3 if quick else 7,
                            fresh_runs=1 if quick else 3)
        rows += bench_no_numba_batch(100_000, 2000 if quick else 5000, 3 if quick else 5)
    if "nodes" in sections or "e2e" in sections:
        from nodes import bench_e2e, bench_nodes  # ROS only from here on

        if "nodes" in sections:
            rows += bench_nodes(messages=1500 if quick else 5000, repeats=3 if quick else 5)
        if "e2e" in sections:
            for rate_hz in args.e2e_rates:  # 60 s at 1 kHz, 30 s at lower rates
                rows += bench_e2e(duration=10.0 if quick else 60.0 if rate_hz >= 1000.0
                                  else 30.0, rate_hz=rate_hz)
    if "servo" in sections:
        from servo_bench import bench_servo_cpu

        rows += bench_servo_cpu(calls, repeats)
    if "servo-e2e" in sections:
        from servo_bench import bench_servo_e2e  # ROS

        without = bench_servo_e2e(duration=10.0 if quick else 30.0, rate_hz=1000.0,
                                  collision=False)
        p99 = next(row.ours for row in without if row.item.endswith("latency, p99"))
        rows += without + bench_servo_e2e(duration=10.0 if quick else 30.0, rate_hz=1000.0,
                                          collision=True, reference_p99=p99)
        from servo_bench import bench_servo_first_periods  # no lazy compile

        rows += bench_servo_first_periods()
    if "collision" in sections:
        from collision_bench import bench_collision, bench_collision_step  # damper_rows, step

        rows += bench_collision(calls, repeats) + bench_collision_step(calls, repeats)
    if "analysis" in sections:
        from analysis import bench_analysis  # analyze_bag on a generated recording

        rows += bench_analysis(60.0 if quick else 600.0)
    if "fleet" in sections:
        from fleet import bench_fleet, bench_split  # analyze_bag over many recordings

        rows += bench_fleet(20 if quick else 200, 10.0)
        rows += bench_split(180.0 if quick else 600.0)  # one long recording in parts
    print(flush=True)
    buffer = io.StringIO()
    print("Headline (issue 21): the front door with its fields, and the first batch of a "
          "fresh process\n", file=buffer)
    print_table([row for row in rows if row.headline], out=buffer)
    print("\nAll rows\n", file=buffer)
    print_table(rows, out=buffer)
    print(buffer.getvalue(), end="")
    seconds = time.time() - started
    print(f"\n(total {seconds:.0f} s)")
    if args.write_doc is not None:
        write_results(args.write_doc, machine, command, buffer.getvalue(), seconds)
        print(f"results written to {args.write_doc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
