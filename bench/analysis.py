"""Benchmark of ``analyze_bag`` (issue 15 targets), in the same run as its references.

``bench_analysis(duration_s)`` uses the cached recording of ``bench/make_recording.py``
(two robots at 1 kHz, ``duration_s`` seconds) and measures, each in a fresh subprocess:

- reference: rosbags reading every JointState of the two topics and deserializing it
  (``AnyReader.messages`` + ``AnyReader.deserialize``): what the bag library needs just to
  get the messages;
- ours: the whole analysis (``coop_kinematics.analysis.analyze.analyze_recording``: the
  recording opened and read, node input code, pairing, batch evaluation, relative.mcap,
  CSV, summary, plots drawn in this process) into a temporary folder, timed inside the
  process after the imports (as the reference is), with its CPU time, plus the peak RSS
  growth over the process's baseline (``resource.getrusage`` max RSS after the imports and
  the one-time preparation, against the peak at the end); the same at half the
  recording's length shows whether memory grows with the length;
- the per-pair serialization of the six outputs: the numpy template path against rosbags'
  own message objects and serializer (the same bytes, test/test_analyze_bag.py).

- the command a user types, ``analyze_bag RECORDING --out DIR``, timed from outside (its
  start-up, imports and loading of compiled code included): the real-time ratio, and its
  wall time against the reference's.

Targets (issue 21): the command >= 40x faster than real time and <= 1x the reference's
wall time; peak memory growth < 300 MB however long the recording.

    .venv/bin/python bench/analysis.py [DURATION_S]     # the rows alone
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from kernels import Row
from make_recording import benchmark_recording

TOPICS = ("/tool/joint_states", "/part/joint_states")

_REFERENCE = """
import json, resource, sys, time
from pathlib import Path
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
store = get_typestore(Stores.ROS2_JAZZY)
wall, cpu = time.perf_counter(), time.process_time()
count = 0
with AnyReader([Path(sys.argv[1])], default_typestore=store) as reader:
    connections = [c for c in reader.connections if c.topic in sys.argv[2:]]
    for connection, _, raw in reader.messages(connections=connections):
        reader.deserialize(raw, connection.msgtype)
        count += 1
print(json.dumps({"wall": time.perf_counter() - wall, "cpu": time.process_time() - cpu,
                  "messages": count}))
"""

_OURS = """
import json, resource, sys, time
from pathlib import Path
from coop_kinematics.analysis.analyze import analyze_recording
from coop_kinematics.analysis.pipeline import CooperationPipeline
from coop_kinematics.analysis.recording import open_recording
from coop_kinematics.analysis import csv_out, plots
from coop_kinematics.analysis.messages import OutputTemplates
values = {"tool_robot": "3tr", "part_robot": "2r"}
pipeline = CooperationPipeline(values)  # compiled kernels loaded, as the analysis uses them
OutputTemplates(pipeline.part_frame, pipeline.tool_frame, pipeline.n_joints)
csv_out.prepare()
plots._pyplot()
baseline = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
wall, cpu = time.perf_counter(), time.process_time()
recording = open_recording(sys.argv[1], "/tool/joint_states", "/part/joint_states")
result = analyze_recording(recording, pipeline, Path(sys.argv[2]), progress=False)
seconds = time.perf_counter() - wall
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"wall": seconds, "cpu": time.process_time() - cpu,
                  "exit": result.exit_code, "pairs": result.summary["pairs"]["made"],
                  "baseline_mb": baseline / 1024, "growth_mb": (peak - baseline) / 1024}))
"""

_SERIALIZE = """
import json, sys, time
import numpy as np
from coop_kinematics.analysis.messages import OutputTemplates, quaternions, serialize_with_rosbags
from coop_kinematics.analysis.pipeline import PairChunk
from coop_kinematics.cooperation import Cooperation
from coop_kinematics import load_robot
tool, part = load_robot("3tr"), load_robot("2r")
coop = Cooperation(tool, part)
k = 4096
rng = np.random.default_rng(1)
state = coop.evaluate_batch(rng.uniform(-1, 1, (k, 4)), rng.uniform(-1, 1, (k, 4)), None,
                            rng.uniform(-1, 1, (k, 2)), rng.uniform(-1, 1, (k, 2)), None)
stamps = 1_700_000_000_000_000_000 + np.arange(k, dtype=np.int64) * 1_000_000
chunk = PairChunk(stamps, stamps, stamps, stamps, np.zeros(k, dtype=np.int64), state.pose,
                  state.twist, state.twist_part, state.accel, state.jacobian)
templates = OutputTemplates("part", "tool", 6)
def fast():
    q = quaternions(chunk.pose)
    for topic in ("relative_pose", "relative_twist", "relative_velocity",
                  "relative_twist_part", "relative_accel", "relative_jacobian"):
        templates.fill(topic, chunk, q)
fast()
times = []
for _ in range(7):
    start = time.process_time(); fast(); times.append(time.process_time() - start)
fast_us = sorted(times)[3] / k * 1e6
start = time.process_time()
for i in range(300):
    serialize_with_rosbags(templates, chunk, i)
slow_us = (time.process_time() - start) / 300 * 1e6
print(json.dumps({"fast_us": fast_us, "rosbags_us": slow_us}))
"""


def _command_line(recording: Path, out: Path) -> dict:
    """``analyze_bag RECORDING --out DIR`` as a user types it (the console script in this
    interpreter's bin/), timed from outside: start-up, imports, compiled-code loading, the
    analysis, plots and writing; CPU of the whole process tree."""
    script = Path(sys.executable).with_name("analyze_bag")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = time.perf_counter()
    result = subprocess.run([str(script), str(recording), "--out", str(out)],
                            capture_output=True, text=True, check=False)
    wall = time.perf_counter() - wall
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode != 0:
        raise RuntimeError(f"analyze_bag failed:\n{result.stderr[-3000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall": wall, "cpu": cpu}


def _python(code: str, *args: str) -> dict:
    result = subprocess.run([sys.executable, "-c", code, *args], capture_output=True,
                            text=True, check=False)
    if result.returncode != 0:
        raise RuntimeError(f"benchmark subprocess failed:\n{result.stderr[-3000:]}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def bench_analysis(duration_s: float = 600.0) -> list[Row]:
    """The rows of the analysis section (see the module docstring)."""
    recording = benchmark_recording(duration_s)
    half = benchmark_recording(duration_s / 2)
    section = "analysis"
    with tempfile.TemporaryDirectory(prefix="bench-analysis-") as tmp:
        reference = _python(_REFERENCE, str(recording), *TOPICS)
        ours = _python(_OURS, str(recording), str(Path(tmp) / "full"))
        ours_half = _python(_OURS, str(half), str(Path(tmp) / "half"))
        command = _command_line(recording, Path(tmp) / "command")
    serialize = _python(_SERIALIZE)
    messages = reference["messages"]
    label = f"{messages:,} JointStates ({duration_s:g} s at 1 kHz x 2), {ours['pairs']:,} pairs"
    return [
        Row(section, f"`analyze_bag RECORDING --out DIR` vs rosbags read + deserialize, wall "
            f"({label})", command["wall"], reference["wall"], "s", "<= 1x",
            note=f"CPU {command['cpu']:.1f} s (all processes) vs {reference['cpu']:.1f} s"),
        Row(section, "real time / `analyze_bag RECORDING --out DIR` wall time (start-up "
            "included)", duration_s / command["wall"], None, "x", ">= 40x",
            note=f"{command['wall']:.1f} s wall, {command['cpu']:.1f} s CPU (all processes)"),
        Row(section, f"whole analysis in-process vs rosbags read + deserialize, wall "
            f"({label})", ours["wall"], reference["wall"], "s",
            note=f"CPU {ours['cpu']:.1f} s vs {reference['cpu']:.1f} s"),
        Row(section, "real time / analysis wall time (in-process, after the imports)",
            duration_s / ours["wall"], None, "x"),
        Row(section, f"peak RSS growth over the baseline, {duration_s:g} s recording",
            ours["growth_mb"], None, "MB", "< 300",
            note=f"baseline {ours['baseline_mb']:.0f} MB"),
        Row(section, f"peak RSS growth over the baseline, {duration_s / 2:g} s recording",
            ours_half["growth_mb"], None, "MB", "< 300 (no growth with length)"),
        Row(section, "serialize the six outputs of a pair: numpy templates vs rosbags objects",
            serialize["fast_us"], serialize["rosbags_us"], "µs"),
    ]


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    duration = float(args[0]) if args else 600.0
    from run import print_table

    started = time.time()
    print_table(bench_analysis(duration))
    print(f"\n(total {time.time() - started:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
