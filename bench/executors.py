"""CPU per JointState of robot_kinematics under each executor (SingleThreaded vs Events).

    .venv/bin/python bench/executors.py [--messages 1000] [--rate 200] [--repeats 3]

The node runs as its own process (``python -m coop_kinematics.ros.robot_node``, robot 3r,
all six outputs, reliable input with a deep queue so nothing is dropped); this process
publishes ``--messages`` JointStates at ``--rate`` Hz and waits until every output arrived.
The node's CPU (utime + stime from /proc, its descendants included) over the publishing
window, minus its idle CPU over an equally long window without input, divided by the
number of messages, is the figure. Executors alternate within each repeat; medians are
reported, with the ratio events / single_threaded from the same run. ROS traffic stays on a
domain reserved by coop_kinematics.testing.isolation, localhost only.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

from coop_kinematics.testing.isolation import isolate_ros_environment

_RESERVATION = isolate_ros_environment()  # before rclpy reads the environment

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from coop_kinematics.ros.executors import make_executor  # noqa: E402
from coop_kinematics.ros.qos import output_qos  # noqa: E402
from coop_kinematics.testing import joint_state  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
CLOCK_TICK = os.sysconf("SC_CLK_TCK")
EXECUTORS = ("single_threaded", "events")


def cpu_seconds(pid: int) -> float:
    """utime + stime of ``pid`` and its descendants (the ROS wheels may re-exec Python)."""
    children: dict[int, list[int]] = {}
    own: dict[int, float] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        p = int(entry)
        children.setdefault(int(fields[1]), []).append(p)
        own[p] = (int(fields[11]) + int(fields[12])) / CLOCK_TICK
    total, stack = 0.0, [pid]
    while stack:
        p = stack.pop()
        total += own.get(p, 0.0)
        stack.extend(children.get(p, []))
    return total


def measure(executor: str, messages: int, rate_hz: float, namespace: str) -> float:
    """CPU microseconds per message of one node process under ``executor``."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "coop_kinematics.ros.robot_node",
            "--ros-args",
            "-r",
            f"__ns:={namespace}",
            "-p",
            "robot:=3r",
            "-p",
            f"executor:={executor}",
            "-p",
            "joint_states_qos:=reliable",
            "-p",
            "joint_states_depth:=10000",
            "-p",
            "output_depth:=10000",
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    context = Context()
    context.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("executor_bench", context=context)
    received = [0]
    done = threading.Event()

    def on_output(_msg) -> None:
        received[0] += 1

    node.create_subscription(
        Float64MultiArray, f"{namespace}/jacobian", on_output, output_qos(10000)
    )
    pub = node.create_publisher(
        type(joint_state([], [])), f"{namespace}/joint_states", output_qos(10000)
    )
    spinner = make_executor("single_threaded", context=context)
    spinner.add_node(node)
    thread = threading.Thread(
        target=lambda: [spinner.spin_once(timeout_sec=0.05) for _ in iter(done.is_set, True)],
        daemon=True,
    )
    thread.start()
    try:
        deadline = time.monotonic() + 30
        while (
            pub.get_subscription_count() == 0 or node.count_publishers(f"{namespace}/jacobian") == 0
        ):
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError(f"robot_kinematics ({executor}) did not come up")
            time.sleep(0.05)
        names = ["q1", "q2", "q3"]
        period = 1.0 / rate_hz
        stamp = [10**9]

        def publish_burst(count: int) -> None:
            start = time.monotonic()
            for k in range(count):
                t = stamp[0] * 1e-9
                pub.publish(
                    joint_state(names, [0.3 * t, 0.2, -0.1], [0.3, 0.0, 0.0], stamp_ns=stamp[0])
                )
                stamp[0] += int(period * 1e9)
                pause = start + (k + 1) * period - time.monotonic()
                if pause > 0:
                    time.sleep(pause)

        def wait_outputs(count: int) -> None:
            deadline = time.monotonic() + 60
            while received[0] < count:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"{received[0]} of {count} outputs ({executor})")
                time.sleep(0.01)

        publish_burst(100)  # warm-up: evaluator, caches, DDS buffers
        wait_outputs(100)
        window = messages / rate_hz
        idle0 = cpu_seconds(proc.pid)
        time.sleep(window)
        idle = cpu_seconds(proc.pid) - idle0
        busy0 = cpu_seconds(proc.pid)
        publish_burst(messages)
        wait_outputs(100 + messages)
        busy = cpu_seconds(proc.pid) - busy0
        return (busy - idle) / messages * 1e6
    finally:
        done.set()
        thread.join(timeout=5)
        spinner.shutdown()
        node.destroy_node()
        context.try_shutdown()
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()


def main() -> int:
    """Run the measurement and print a Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=1000)
    parser.add_argument("--rate", type=float, default=200.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    results: dict[str, list[float]] = {e: [] for e in EXECUTORS}
    for r in range(args.repeats):
        order = EXECUTORS if r % 2 == 0 else EXECUTORS[::-1]
        for executor in order:
            us = measure(executor, args.messages, args.rate, f"/bench_{executor}_{r}")
            results[executor].append(us)
            print(f"# repeat {r + 1} {executor}: {us:.0f} us CPU/message", file=sys.stderr)
    median = {e: statistics.median(v) for e, v in results.items()}
    print(
        f"robot_kinematics (3r, six outputs), {args.messages} JointState at {args.rate:g} Hz, "
        f"{args.repeats} repeats, medians (all runs in us):\n"
    )
    print("| executor | CPU per message (us) | runs | ratio to single_threaded |")
    print("|---|---|---|---|")
    for e in EXECUTORS:
        runs = ", ".join(f"{v:.0f}" for v in results[e])
        print(f"| {e} | {median[e]:.0f} | {runs} | {median[e] / median['single_threaded']:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
