#!/usr/bin/env python3
"""Reliability figures that are measurements, not tests: load bursts and recovery times.

Usage (from the repository root, after `make setup`)::

    .venv/bin/python scripts/reliability.py load [--node robot|cooperation|all]
        [--rate 5000] [--seconds 10] [--bursts 3] [--executor events|single_threaded]
        [--stamps nominal|wall]
    .venv/bin/python scripts/reliability.py recovery [--trials 5]
    .venv/bin/python scripts/reliability.py mix [--cases 10000] [--seed 20260613]

``load``: starts the node as a console-script subprocess with the default input QoS (sensor-
data best effort) and a keep-last-5 queue (``joint_states_depth:=5``, the default when
docs/reliability.md's figures were made; now 50), publishes JointState as fast as ``--rate``
allows for ``--seconds`` (the cooperation node gets ``--rate`` on each of its two inputs),
``--bursts`` times with a 3 s pause, and reports per burst: messages sent and the rate
achieved, outputs received, the node's diagnostics (accepted, dropped, its dropped text),
its RSS before and after each burst (VmRSS from /proc), CPU seconds, whether the newest
input of the burst came out (keep-last drops the *oldest*), the latency of single messages
sent after the burst (does it keep up again, or has it fallen behind?), and whether the
process is still alive and exits 0 without a traceback.

``mix``: the kinds and expected rejection reasons of the fuzz cases for a count and seed.

``recovery``: the cooperation node with stale_timeout 0.25 s fed at 100 Hz on both inputs;
per trial the tool's source stops (time from its last message until diagnostics ERROR naming
it) and restarts (time until the first new relative_pose and until diagnostics leave ERROR);
and a robot_kinematics process (re)start with a 100 Hz source: time from starting the
process to its first output.

Environment: ROS_DOMAIN_ID (default 71 here) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
are set if absent. Output: one JSON object per measurement on stdout, a summary table last.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("ROS_DOMAIN_ID", "71")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from reliability_ros import (
    Feeder,
    NodeProcess,
    Probe,
    best_effort_qos,
    reliable_qos,
    set_stamp_ns,
    stamp_ns_of,
    trajectory,
)
from sensor_msgs.msg import JointState

import coop_kinematics

NODES = {
    "robot": ("robot_kinematics", ["-p", "robot:=3tr"], {"joint_states": "3tr"}, "pose",
              "robot_kinematics"),
    "cooperation": ("cooperation", [], {"tool/joint_states": "3tr", "part/joint_states": "2r"},
                    "relative_pose", "cooperation"),
}


def _diag(probe: Probe, ns: str, status_name: str) -> dict:
    return probe.diagnostic_values(f"{ns}/{status_name}") or {}


def _burst(probe, pubs, msgs, rate_hz, seconds, stamps="nominal"):
    """Publish round-robin over ``pubs`` at ``rate_hz`` per publisher for ``seconds``.

    stamps: ``"nominal"`` = start + k / rate (a driver stamping by its sample clock: a
    steady stream, whatever the publishing jitter), ``"wall"`` = the wall clock at publish
    (this script's loop jitter shows in the stamps). Returns (sent, seconds, last stamp).
    """
    period = 1.0 / rate_hz
    start = time.monotonic()
    next_t = start
    sent = 0
    k = 0
    base_ns = time.time_ns()
    period_ns = round(1e9 / rate_hz)
    while True:
        now = time.monotonic()
        if now - start >= seconds:
            break
        stamp = (base_ns + k * period_ns if stamps == "nominal"
                 else base_ns + int((now - start) * 1e9))
        for (pub, names), msg in zip(pubs, msgs, strict=True):
            q, qd = trajectory(len(names), stamp * 1e-9 - 1.7e9)
            set_stamp_ns(msg, stamp)
            msg.position = q
            msg.velocity = qd
            pub.publish(msg)
            sent += 1
        k += 1
        next_t += period
        delay = next_t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    return sent, time.monotonic() - start, stamp


def measure_load(which: str, rate_hz: float, seconds: float, bursts: int,
                 executor: str, stamps: str = "nominal") -> dict:
    script, extra, inputs, out_topic, status_name = NODES[which]
    ns = f"/load_{which}_{executor}"
    node = NodeProcess(script, ["-r", f"__ns:={ns}", "-p", f"executor:={executor}",
                                "-p", "diagnostics_period:=0.5", "-p", "joint_states_depth:=5",
                                *extra])
    probe = Probe(f"load_probe_{which}")
    result = {"node": script, "executor": executor, "rate_hz_requested": rate_hz,
              "seconds": seconds, "qos": "sensor_data, keep last 5",
              "stamps": stamps, "bursts": []}
    try:
        pubs, msgs = [], []
        for topic, robot_name in inputs.items():
            robot = coop_kinematics.load_robot(robot_name)
            pub = probe.node.create_publisher(JointState, f"{ns}/{topic}", best_effort_qos(10))
            pubs.append((pub, robot.joint_names))
            msgs.append(JointState(name=list(robot.joint_names)))
        probe.record(f"{ns}/{out_topic}", PoseStamped, reliable_qos(100))
        probe.record_diagnostics()
        if not probe.wait_matched([p for p, _ in pubs], [f"{ns}/{out_topic}"], 30.0):
            raise RuntimeError(f"{script} did not match: {node.output()}")
        # warm-up: 1 s at 100 Hz so that first-use allocations are not counted as growth
        _burst(probe, pubs, msgs, 100.0, 1.0)
        time.sleep(1.0)
        rss_start = node.rss_kib()
        result["rss_kib_after_warmup"] = rss_start
        for b in range(bursts):
            out_before = probe.count(f"{ns}/{out_topic}")
            cpu_before = node.cpu_seconds()
            rss_before = node.rss_kib()
            rss_peak = rss_before
            sent, elapsed, last_stamp = _burst(probe, pubs, msgs, rate_hz, seconds, stamps)
            rss_peak = max(rss_peak, node.rss_kib())
            # the newest input of the burst must come out (keep-last drops the oldest)
            outs = probe.received[f"{ns}/{out_topic}"]
            newest_out = probe.wait_for(
                lambda outs=outs, s=last_stamp: bool(outs) and stamp_ns_of(outs[-1]) == s, 10.0)
            time.sleep(1.0)  # let a diagnostics period pass
            diag = _diag(probe, ns, status_name)
            # single messages after the burst: latency until their output arrives
            latencies = []
            for _ in range(10):
                stamp = time.time_ns()
                for (pub, names), msg in zip(pubs, msgs, strict=True):
                    q, qd = trajectory(len(names), stamp * 1e-9 - 1.7e9)
                    set_stamp_ns(msg, stamp)
                    msg.position, msg.velocity = q, qd
                    pub.publish(msg)
                t0 = time.monotonic()
                ok = probe.wait_for(
                    lambda outs=outs, s=stamp: bool(outs) and stamp_ns_of(outs[-1]) == s, 5.0,
                    poll=0.0005)
                latencies.append((time.monotonic() - t0) * 1e3 if ok else None)
                time.sleep(0.1)
            burst = {
                "burst": b + 1,
                "inputs_sent": sent,
                "input_rate_hz_achieved": round(sent / elapsed / len(pubs), 1),
                "outputs_received": probe.count(f"{ns}/{out_topic}") - out_before - 10,
                "node_cpu_s": round(node.cpu_seconds() - cpu_before, 2),
                "newest_input_came_out": newest_out,
                "rss_kib_before": rss_before,
                "rss_kib_peak_sampled": rss_peak,
                "rss_kib_after": node.rss_kib(),
                "post_burst_latency_ms": [round(x, 2) if x is not None else None
                                          for x in latencies],
                "diagnostics": {k: v for k, v in diag.items() if any(
                    w in k for w in ("accepted", "rejected", "dropped", "lost", "loss", "rate",
                                     "pairs_made", "unpaired"))
                    and "rejected." not in k},
                "alive": node.alive(),
            }
            result["bursts"].append(burst)
            print(json.dumps(burst), flush=True)
            time.sleep(2.0)
        result["rss_growth_kib_first_to_last_burst"] = (
            result["bursts"][-1]["rss_kib_after"] - result["bursts"][0]["rss_kib_after"])
        result["rss_growth_kib_over_warmup"] = result["bursts"][-1]["rss_kib_after"] - rss_start
    finally:
        probe.close()
        code = node.stop()
        log = node.output()
        result["exit_code"] = code
        result["traceback_in_log"] = "Traceback" in log
    return result


def measure_recovery(trials: int) -> dict:
    ns = "/recovery_coop"
    node = NodeProcess("cooperation", ["-r", f"__ns:={ns}", "-p", "stale_timeout:=0.25",
                                       "-p", "diagnostics_period:=1.0"])
    probe = Probe("recovery_probe")
    tool = coop_kinematics.load_robot("3tr")
    part = coop_kinematics.load_robot("2r")
    out = {"stale_timeout_s": 0.25, "trials": []}
    try:
        pubs = {r: probe.add_joint_state_publisher(f"{ns}/{r}/joint_states") for r in
                ("tool", "part")}
        probe.record(f"{ns}/relative_pose", PoseStamped)
        probe.record_diagnostics()
        probe.wait_matched(list(pubs.values()), [f"{ns}/relative_pose"], 30.0)
        feeder = Feeder({"tool": (pubs["tool"], tool.joint_names),
                         "part": (pubs["part"], part.joint_names)}, 100.0).start()
        poses = probe.received[f"{ns}/relative_pose"]

        def status():
            return probe.diagnostic_status(f"{ns}/cooperation")

        probe.wait_for(lambda: len(poses) > 10, 20.0)
        for _ in range(trials):
            time.sleep(1.0)
            feeder.active.discard("tool")
            time.sleep(0.02)  # a tick that started before the discard has finished by now
            t_stop = time.monotonic()
            probe.wait_for(lambda: (s := status()) is not None and s.level ==
                           DiagnosticStatus.ERROR and "tool robot" in s.message, 10.0,
                           poll=0.001)
            t_error = time.monotonic()
            # silence measured from the tool's last message (its stamp is the wall clock)
            silence_to_error = (time.time_ns() - feeder.last_stamp_ns["tool"]) * 1e-9
            time.sleep(0.5)
            last = stamp_ns_of(poses[-1])
            feeder.active.add("tool")
            t_start = time.monotonic()
            probe.wait_for(lambda last=last: stamp_ns_of(poses[-1]) > last, 10.0, poll=0.001)
            t_pose = time.monotonic()
            probe.wait_for(lambda: (s := status()) is not None and s.level !=
                           DiagnosticStatus.ERROR, 10.0, poll=0.001)
            t_clear = time.monotonic()
            trial = {"last_tool_message_to_error_s": round(silence_to_error, 3),
                     "stop_to_error_s": round(t_error - t_stop, 3),
                     "restart_to_first_output_s": round(t_pose - t_start, 3),
                     "restart_to_diagnostics_not_error_s": round(t_clear - t_start, 3)}
            out["trials"].append(trial)
            print(json.dumps(trial), flush=True)
        feeder.stop()
    finally:
        probe.close()
        code = node.stop()
        out["exit_code"] = code
        out["traceback_in_log"] = "Traceback" in node.output()
    # robot_kinematics process restart: start to first output
    restarts = []
    probe = Probe("restart_probe")
    try:
        ns = "/recovery_robot"
        pub = probe.add_joint_state_publisher(f"{ns}/joint_states", reliable_qos(10))
        probe.record(f"{ns}/pose", PoseStamped)
        for _ in range(trials):
            t0 = time.monotonic()
            proc = NodeProcess("robot_kinematics", ["-r", f"__ns:={ns}", "-p", "robot:=3tr"])
            count = probe.count(f"{ns}/pose")
            msg = JointState(name=list(tool.joint_names), position=[0.1] * 4,
                             velocity=[0.0] * 4)
            # a source publishing at 100 Hz all along (a message sent before the new
            # process has subscribed is not delivered: volatile durability)
            while probe.count(f"{ns}/pose") == count and time.monotonic() - t0 < 30.0:
                set_stamp_ns(msg, time.time_ns())
                pub.publish(msg)
                time.sleep(0.01)
            restarts.append(round(time.monotonic() - t0, 3))
            code = proc.stop()
            assert code == 0, proc.output()
            probe.wait_for(lambda: probe._subscriptions[f"{ns}/pose"].get_publisher_count()
                           == 0, 10.0)
    finally:
        probe.close()
    out["robot_node_start_to_first_output_s"] = restarts
    return out


def case_mix(count: int, seed: int) -> dict:
    """Kinds and expected reasons of the fuzz cases (test/test_reliability_fuzz.py seeds)."""
    from collections import Counter

    from reliability_generators import generate_cases

    out = {}
    for label, robot_name, s in (("robot_kinematics 3tr", "3tr", seed),
                                 ("cooperation tool (3tr)", "3tr", seed + 1),
                                 ("cooperation part (2r)", "2r", seed + 2)):
        robot = coop_kinematics.load_robot(robot_name)
        cases = list(generate_cases(robot.joint_names, count, seed=s))
        out[label] = {
            "cases": len(cases),
            "valid_kinds": sum(c.reason is None for c in cases),
            "malformed": sum(c.reason is not None for c in cases),
            "by_reason": dict(Counter(c.reason for c in cases if c.reason)),
            "by_kind": dict(sorted(Counter(c.kind for c in cases).items())),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    load = sub.add_parser("load")
    load.add_argument("--node", choices=("robot", "cooperation", "all"), default="all")
    load.add_argument("--rate", type=float, default=5000.0)
    load.add_argument("--seconds", type=float, default=10.0)
    load.add_argument("--bursts", type=int, default=3)
    load.add_argument("--executor", choices=("events", "single_threaded"), default="events")
    load.add_argument("--stamps", choices=("nominal", "wall"), default="nominal",
                      help="burst stamps: k / rate (steady, default) or the wall clock")
    rec = sub.add_parser("recovery")
    rec.add_argument("--trials", type=int, default=5)
    mix = sub.add_parser("mix")
    mix.add_argument("--cases", type=int, default=10_000)
    mix.add_argument("--seed", type=int, default=20260613)
    args = parser.parse_args(argv)
    if args.command == "mix":
        print(json.dumps(case_mix(args.cases, args.seed), indent=1))
        return 0
    if args.command == "load":
        which = ("robot", "cooperation") if args.node == "all" else (args.node,)
        results = [measure_load(w, args.rate, args.seconds, args.bursts, args.executor,
                                args.stamps) for w in which]
        print(json.dumps(results, indent=1))
        ok = all(r["exit_code"] == 0 and not r["traceback_in_log"] and
                 all(b["alive"] for b in r["bursts"]) for r in results)
        return 0 if ok else 1
    result = measure_recovery(args.trials)
    for key in ("last_tool_message_to_error_s", "restart_to_first_output_s",
                "restart_to_diagnostics_not_error_s"):
        values = [t[key] for t in result["trials"]]
        result[f"{key}_median"] = statistics.median(values)
        result[f"{key}_max"] = max(values)
    print(json.dumps(result, indent=1))
    return 0 if result["exit_code"] == 0 and not result["traceback_in_log"] else 1


if __name__ == "__main__":
    sys.exit(main())
