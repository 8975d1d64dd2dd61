"""Node-level benchmarks: robot_kinematics vs a bare relay, and the end-to-end pipeline.

Every node runs in its own process (started like the console scripts, from this checkout);
this process drives them and listens. CPU is read from /proc (utime + stime of the process
and its children), so it is the node's own CPU, whatever else the machine runs. ROS traffic
stays on a domain reserved by coop_kinematics.testing.isolation, localhost only.
"""

from __future__ import annotations

import gc
import json
import math
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

from kernels import Row

REPO = Path(__file__).resolve().parents[1]
if "rclpy" not in sys.modules:  # isolate before rclpy reads the environment
    from coop_kinematics.testing.isolation import isolate_ros_environment

    _RESERVATION = isolate_ros_environment()

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from coop_kinematics import load_robot  # noqa: E402
from coop_kinematics.ros.executors import make_executor  # noqa: E402
from coop_kinematics.ros.qos import output_qos  # noqa: E402

CLOCK_TICK = os.sysconf("SC_CLK_TCK")
RECEIVER = "bench receiver (this process: /relative_twist, /diagnostics)"
OUTPUT_TYPES = {"pose": PoseStamped, "twist": TwistStamped, "twist_local": TwistStamped,
                "accel": AccelStamped, "accel_local": AccelStamped,
                "jacobian": Float64MultiArray}


# ----------------------------------------------------------------------------- processes


def _console(module: str, ros_args: list[str]) -> list[str]:
    """A node's console script, run from this checkout (no install needed)."""
    code = f"import sys; from {module} import main; sys.exit(main())"
    return [sys.executable, "-c", code, "--ros-args", *ros_args]


def _environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _start(command: list[str]) -> subprocess.Popen:
    return subprocess.Popen(command, env=_environment(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def _start_with_stdout(command: list[str]) -> subprocess.Popen:
    return subprocess.Popen(command, env=_environment(), stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True, start_new_session=True)


def _stop(processes: list[subprocess.Popen]) -> None:
    for p in processes:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + 5.0
    for p in processes:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def process_cpu_seconds(pid: int) -> float:
    """utime + stime of ``pid`` and all its descendants (the ROS wheels may re-exec)."""
    children: dict[int, list[int]] = {}
    times: dict[int, float] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as handle:
                fields = handle.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        child, parent = int(entry), int(fields[1])
        children.setdefault(parent, []).append(child)
        times[child] = (int(fields[11]) + int(fields[12])) / CLOCK_TICK
    total, stack = 0.0, [pid]
    while stack:
        p = stack.pop()
        total += times.get(p, 0.0)
        stack += children.get(p, [])
    return total


# ----------------------------------------------------------------------------- driver


class Driver(Node):
    """Publishes JointState into namespaces and counts what comes back."""

    def __init__(self) -> None:
        super().__init__("bench_driver")
        self.counts: dict[str, int] = {}
        self.lock = threading.Lock()
        self.executor_ = make_executor("events")
        self.executor_.add_node(self)
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._running and rclpy.ok():
            self.executor_.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=2.0)

    def counter(self, key: str):
        self.counts[key] = 0

        def count(_msg, key=key) -> None:
            with self.lock:
                self.counts[key] += 1
        return count

    def wait_for(self, condition, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise TimeoutError(f"bench: timed out waiting for {what}")
            time.sleep(0.05)


def _joint_state(robot) -> JointState:
    msg = JointState()
    msg.name = list(robot.joint_names)
    return msg


def _publish_paced(publisher, msg: JointState, n_joints: int, count: int, rate_hz: float,
                   clock) -> None:
    """``count`` messages at ``rate_hz``: smooth positions, exact velocities, now-stamps."""
    period = 1.0 / rate_hz
    start = time.perf_counter()
    for k in range(count):
        target = start + k * period
        while True:
            remaining = target - time.perf_counter()
            if remaining <= 0:
                break
            time.sleep(remaining if remaining > 0.0005 else 0)
        t = k * period
        msg.position = [0.3 * math.sin(1.1 * t + i) for i in range(n_joints)]
        msg.velocity = [0.33 * math.cos(1.1 * t + i) for i in range(n_joints)]
        msg.header.stamp = clock.now().to_msg()
        publisher.publish(msg)


# ----------------------------------------------------------------------------- nodes


def bench_nodes(messages: int, repeats: int, robot_name: str = "3tr",
                rate_hz: float = 1000.0) -> list[Row]:
    """CPU per input message: robot_kinematics vs the relay, same executor, alternating."""
    rclpy.init()
    robot = load_robot(robot_name)
    n = robot.n_joints
    targets = {
        "robot_kinematics": _console("coop_kinematics.ros.robot_node",
                                     ["-r", "__ns:=/bench_node", "-p", f"robot:={robot_name}",
                                      "-p", "executor:=events"]),
        "relay": [sys.executable, str(REPO / "bench" / "relay_node.py"), "--joints", str(n),
                  "--executor", "events", "--ros-args", "-r", "__ns:=/bench_relay"],
        "relay_serialized": [sys.executable, str(REPO / "bench" / "relay_node.py"), "--joints",
                             str(n), "--executor", "events", "--serialized", "--ros-args", "-r",
                             "__ns:=/bench_relay_serialized"],
    }
    namespaces = {"robot_kinematics": "/bench_node", "relay": "/bench_relay",
                  "relay_serialized": "/bench_relay_serialized"}
    driver = Driver()
    processes = {name: _start(cmd) for name, cmd in targets.items()}
    publishers, msgs = {}, {}
    try:
        for name, ns in namespaces.items():
            publishers[name] = driver.create_publisher(JointState, f"{ns}/joint_states",
                                                       output_qos(10))
            for topic, mtype in OUTPUT_TYPES.items():
                driver.create_subscription(mtype, f"{ns}/{topic}",
                                           driver.counter(f"{name}/{topic}"), output_qos(100))
            msgs[name] = _joint_state(robot)
        for name in namespaces:
            driver.wait_for(lambda name=name: publishers[name].get_subscription_count() > 0
                            and all(driver.count_publishers(f"{namespaces[name]}/{t}") > 0
                                    for t in OUTPUT_TYPES), 30.0, f"{name} to start")
        clock = driver.get_clock()
        per_message: dict[str, list[float]] = {name: [] for name in namespaces}
        processed: dict[str, int] = {}
        for name in namespaces:  # warm-up (first messages, numba load, DDS matching)
            _publish_paced(publishers[name], msgs[name], n, 300, rate_hz, clock)
        time.sleep(1.0)
        for _ in range(repeats):
            for name in namespaces:
                pid = processes[name].pid
                idle0, t_idle = process_cpu_seconds(pid), time.monotonic()
                time.sleep(0.5)
                idle_rate = (process_cpu_seconds(pid) - idle0) / (time.monotonic() - t_idle)
                key = f"{name}/jacobian"
                before = dict(driver.counts)
                cpu0, t0 = process_cpu_seconds(pid), time.monotonic()
                _publish_paced(publishers[name], msgs[name], n, messages, rate_hz, clock)
                last, stable_since = -1, time.monotonic()
                while time.monotonic() - stable_since < 0.3:  # until outputs stop arriving
                    now_count = driver.counts[key]
                    if now_count != last:
                        last, stable_since = now_count, time.monotonic()
                    time.sleep(0.02)
                cpu1, t1 = process_cpu_seconds(pid), time.monotonic()
                got = min(driver.counts[f"{name}/{t}"] - before[f"{name}/{t}"]
                          for t in OUTPUT_TYPES)
                processed[name] = processed.get(name, 0) + got
                if got > 0:
                    busy = (cpu1 - cpu0) - idle_rate * (t1 - t0)
                    per_message[name].append(busy / got * 1e6)
        node = statistics.median(per_message["robot_kinematics"])
        relay = statistics.median(per_message["relay"])
        relay_serialized = statistics.median(per_message["relay_serialized"])
        sent = messages * repeats
        label = (f"robot_kinematics ({robot_name}, EventsExecutor): CPU per JointState, "
                 f"6 outputs; {processed['robot_kinematics']}/{sent} processed")
        common = f"same outputs with dummy contents; {rate_hz:.0f} Hz, {messages} msgs x {repeats}"
        return [
            Row("nodes", label, node, relay, "µs/msg", "<= 1.1x",
                f"reference: bare relay with rclpy message objects in and out (built once); "
                f"{processed['relay']}/{sent} processed; {common}"),
            Row("nodes", label, node, relay_serialized, "µs/msg", "<= 1.1x",
                f"reference: bare relay serialized in and out, as the node does it; "
                f"{processed['relay_serialized']}/{sent} processed; {common}"),
        ]
    finally:
        _stop(list(processes.values()))
        driver.close()
        driver.destroy_node()
        rclpy.try_shutdown()


# ----------------------------------------------------------------------------- end to end


def _diagnostic_values(array_msg: DiagnosticArray, store: dict) -> None:
    for status in array_msg.status:
        store[status.name] = {kv.key: kv.value for kv in status.values}


def _none_lost(lost: int) -> str:
    """The target of an accepted-of-published row, saying the shortfall when there is one."""
    return "no input lost" if lost == 0 else f"no input lost: NOT MET ({lost} lost)"


def bench_e2e(duration: float, rate_hz: float = 1000.0, warmup: float = 3.0) -> list[Row]:
    """Two robot stand-ins at ``rate_hz`` -> a robot_kinematics each + the cooperation node.

    The stand-ins (bench/joint_publisher.py) start once both consumers of their topic have
    matched and report exactly how many JointStates they published; the nodes' final
    /diagnostics say how many they accepted. Latency and CPU are taken over ``duration``
    seconds after ``warmup`` seconds of steady state.
    """
    rclpy.init()
    driver = Driver()
    latencies: list[float] = []
    window = {"on": False}
    diagnostics: dict[str, dict] = {}
    rx = {"relative_twist": 0, "relative_twist_window": 0}

    def on_twist(msg: TwistStamped) -> None:
        received = time.time_ns()
        rx["relative_twist"] += 1
        if window["on"]:
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            latencies.append((received - stamp) * 1e-6)
            rx["relative_twist_window"] += 1

    driver.create_subscription(TwistStamped, "/relative_twist", on_twist, output_qos(1000))
    driver.create_subscription(DiagnosticArray, "/diagnostics",
                               lambda m: _diagnostic_values(m, diagnostics), output_qos(100))
    # the fastest configuration: the EventsExecutor (the nodes' default, single_threaded,
    # costs ~1.7x the CPU per message for its exact loss accounting); accepted-of-published
    # below comes from the publishers' own counts, exact with either executor
    fast = ["-p", "executor:=events"]
    gc.collect()
    gc.freeze()  # this process (pinocchio, numba loaded) too: full collections skip its heap
    consumers = {
        "robot_kinematics tool (3tr)": _console(
            "coop_kinematics.ros.robot_node", ["-r", "__ns:=/tool_robot", "-p", "robot:=3tr", *fast]
        ),
        "robot_kinematics part (2r)": _console(
            "coop_kinematics.ros.robot_node", ["-r", "__ns:=/part_robot", "-p", "robot:=2r", *fast]
        ),
        "cooperation": _console("coop_kinematics.ros.cooperation_node",
                                ["-r", "tool/joint_states:=/tool_robot/joint_states",
                                 "-r", "part/joint_states:=/part_robot/joint_states", *fast]),
    }
    total = warmup + duration + 2.0
    publisher_script = str(REPO / "bench" / "joint_publisher.py")
    sims = {
        f"JointState publisher {role} ({robot})": [
            sys.executable, publisher_script, "--robot", robot, "--rate", str(rate_hz),
            "--duration", str(total), "--subscribers", "2", "--ros-args", "-r",
            f"__ns:=/{role}_robot"]
        for role, robot in (("tool", "3tr"), ("part", "2r"))
    }
    processes: dict[str, subprocess.Popen] = {}
    reports: dict[str, dict] = {}
    try:
        processes.update({name: _start(cmd) for name, cmd in consumers.items()})
        driver.wait_for(lambda: driver.count_subscribers("/tool_robot/joint_states") >= 2
                        and driver.count_subscribers("/part_robot/joint_states") >= 2
                        and driver.count_publishers("/relative_twist") >= 1, 30.0,
                        "the robot_kinematics and cooperation nodes")
        for name, cmd in sims.items():
            processes[name] = _start_with_stdout(cmd)
        driver.wait_for(lambda: rx["relative_twist"] > 0, 30.0, "the first relative_twist")
        time.sleep(warmup)
        cpu0 = {name: process_cpu_seconds(p.pid) for name, p in processes.items()}
        cpu0[RECEIVER] = time.process_time()
        t0 = time.monotonic()
        window["on"] = True
        time.sleep(duration)
        window["on"] = False
        t1 = time.monotonic()
        cpu1 = {name: process_cpu_seconds(p.pid) for name, p in processes.items()}
        cpu1[RECEIVER] = time.process_time()
        for name in sims:
            out, _ = processes[name].communicate(timeout=total + 30.0)
            reports[name] = json.loads(out.strip().splitlines()[-1])
        time.sleep(2.5)  # the consumers' final diagnostics (1 Hz)
    finally:
        _stop(list(processes.values()))
        driver.close()
        driver.destroy_node()
        rclpy.try_shutdown()
    elapsed = t1 - t0
    rows = []
    lat = sorted(latencies)

    def pct(p: float) -> float:
        return lat[min(len(lat) - 1, round(p / 100.0 * (len(lat) - 1)))] if lat else math.nan

    rate = rx["relative_twist_window"] / elapsed
    label = f"{rate_hz:.0f} Hz x 2"
    rows.append(Row("e2e", f"[{label}] relative_twist rate ({duration:.0f} s window)", rate,
                    rate_hz, "Hz", "= paired rate"))
    rows.append(Row("e2e", f"[{label}] latency JointState publish -> relative_twist receipt, p50",
                    pct(50), None, "ms"))
    rows.append(Row("e2e", f"[{label}] latency JointState publish -> relative_twist receipt, p99",
                    pct(99), 2.0, "ms", "< 2 ms"))
    rows.append(Row("e2e", f"[{label}] latency, max", lat[-1] if lat else math.nan, None, "ms"))
    published = {role: reports[f"JointState publisher {role} ({robot})"]["published"]
                 for role, robot in (("tool", "3tr"), ("part", "2r"))}
    for name, report in reports.items():
        rows.append(Row("e2e", f"[{label}] {name}: rate held (late by a period: "
                        f"{report['late_by_a_period']})",
                        report["published"] / report["seconds"], rate_hz, "Hz"))
    for name, role in (("robot_kinematics tool (3tr)", "tool"),
                       ("robot_kinematics part (2r)", "part")):
        values = next((v for k, v in diagnostics.items()
                       if k.startswith(f"/{role}_robot/") and k.endswith(": kinematics")), {})
        accepted = int(values.get("accepted", 0))
        dropped, rejected = values.get("dropped", "?"), values.get("rejected", "?")
        rows.append(Row("e2e", f"[{label}] {name}: JointStates accepted, {accepted} of "
                        f"{published[role]} published (not accepted: "
                        f"{published[role] - accepted}; rejected {rejected}; the node's own "
                        f"stamp-gap estimate of lost input: {dropped})", accepted,
                        published[role], "msgs", _none_lost(published[role] - accepted)))
    coop = next((v for k, v in diagnostics.items() if k.endswith(": cooperation")), {})
    for role in ("tool", "part"):
        accepted = int(coop.get(f"{role}.accepted", 0))
        rows.append(Row("e2e", f"[{label}] cooperation: {role} JointStates accepted, {accepted} "
                        f"of {published[role]} published (not accepted: "
                        f"{published[role] - accepted}; the node's own stamp-gap estimate of "
                        f"lost input: {coop.get(f'{role}.lost', '?')}; states left unpaired: "
                        f"{coop.get(f'{role}.unpaired_dropped', '?')})",
                        accepted, published[role], "msgs",
                        _none_lost(published[role] - accepted)))
    pairs = int(coop.get("pairs_made", 0))
    smaller = min(published.values())
    paired = 100.0 * pairs / smaller if smaller else 0.0
    rows.append(Row("e2e", f"[{label}] cooperation: pairs made, {pairs} of the smaller published "
                    f"count {smaller}, {paired:.2f} % (a state from before the other stand-in's "
                    "first or after its last has no partner)", pairs, smaller, "msgs",
                    ">= 99.9 % paired" if paired >= 99.9 else
                    f">= 99.9 % paired: NOT MET ({smaller - pairs} short of all)"))
    load = os.getloadavg()[0]
    rows.append(Row("e2e", f"[{label}] machine load average (1 min) at the end", load, None,
                    "", "", "2 cores; other work shares the machine"))
    for name in [*processes, RECEIVER]:
        share = (cpu1[name] - cpu0[name]) / elapsed * 100.0
        rows.append(Row("e2e", f"[{label}] CPU share: {name}", share, None, "%", "",
                        "of one core over the window"))
    return rows
