"""ROS side of the reliability tests and scripts: node subprocesses and a DDS probe.

- ``NodeProcess(script, args)``: runs a console script (``.venv/bin/robot_kinematics``,
  ``.venv/bin/cooperation``) as a subprocess with ``--ros-args ...``; stdout and stderr go
  to files (``output()`` reads them); ``rss_kib()`` reads VmRSS from /proc; ``stop()``
  sends SIGINT and returns the exit code.
- ``Probe(name)``: an rclpy node on its own Context, spun by a SingleThreadedExecutor
  in a background thread: JointState publishers
  (``add_joint_state_publisher``), recording subscriptions (``record``: every message of a
  topic, in arrival order, in ``probe.received[topic]``), and the newest diagnostics status
  per status name (``probe.diagnostics``, with the stamp of its array in
  ``probe.diagnostics_stamp_ns``; every status in arrival order in
  ``probe.diagnostics_history``). ``wait_for(predicate, timeout)`` polls.
  ``diagnostic_values_after(name, t_ns, timeout)``: the values of the first status the node
  built after ``t_ns`` (wall clock, ns): once an output of a message has been received, a
  status built later counts that message (a node's callbacks run one at a time), so counts
  taken this way are settled without waiting for them to stop changing.
- ``joint_state(case, stamp)``: a ``sensor_msgs/JointState`` from a generator case.
- Independent message readers (``pose_matrix``, ``twist_vector``, ``accel_vector``,
  ``jacobian_matrix``): they do not use the package's converters, so a converter bug
  cannot hide itself.

The environment (ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE) is inherited: under pytest
the suite's conftest has set it; scripts set it themselves.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.exceptions import InvalidHandle
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = REPO / ".venv" / "bin"


def reliable_qos(depth: int = 1000) -> QoSProfile:
    """Reliable, volatile, keep last ``depth``."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def best_effort_qos(depth: int = 10) -> QoSProfile:
    """Best effort, volatile, keep last ``depth`` (what a sensor driver uses)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.VOLATILE,
    )


# Matching waits for another process's start (imports, first compilation): on this project's
# 2-core machine with a cold cache and competing load it was seen to exceed 30 s.
MATCH_TIMEOUT_S = 120.0

class NodeProcess:
    """One console-script node running as a subprocess."""

    def __init__(self, script: str, ros_args: list[str], log_dir: str | None = None) -> None:
        self.script = script
        self.argv = [str(VENV_BIN / script), "--ros-args", *ros_args]
        self._own_dir = log_dir is None  # removed by stop(); the text stays in output()
        self._dir = Path(log_dir or tempfile.mkdtemp(prefix=f"reliability-{script}-"))
        self._final_output: str | None = None
        self.stdout_path = self._dir / f"{script}-{os.getpid()}-{id(self)}.out"
        self.stderr_path = self._dir / f"{script}-{os.getpid()}-{id(self)}.err"
        self._out = open(self.stdout_path, "wb")  # noqa: SIM115 (closed in stop)
        self._err = open(self.stderr_path, "wb")  # noqa: SIM115
        env = dict(os.environ, PYTHONUNBUFFERED="1", RCUTILS_COLORIZED_OUTPUT="0")
        self.proc = subprocess.Popen(self.argv, stdout=self._out, stderr=self._err, env=env)
        self.pid = self.proc.pid

    def alive(self) -> bool:
        """True while the process runs."""
        return self.proc.poll() is None

    def rss_kib(self) -> int:
        """Resident set size (KiB) from /proc/<pid>/status; -1 if the process is gone."""
        try:
            for line in Path(f"/proc/{self.pid}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
        except (FileNotFoundError, ProcessLookupError):
            pass
        return -1

    def cpu_seconds(self) -> float:
        """User + system CPU time of the process so far (s); -1 if gone."""
        try:
            fields = Path(f"/proc/{self.pid}/stat").read_text().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError):
            return -1.0
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def stop(self, timeout: float = 60.0) -> int:
        """SIGINT, wait; returns the exit code (kills after ``timeout`` and returns -9).

        A node interrupted while it is still being built exits once built: on a loaded
        machine with a cold compilation cache that takes more than 15 s."""
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self._final_output is None:
            self._out.close()
            self._err.close()
            self._final_output = self.output()
            if self._own_dir:
                shutil.rmtree(self._dir, ignore_errors=True)
        return self.proc.returncode

    def output(self) -> str:
        """stdout and stderr so far (the ROS logger writes to stderr)."""
        if self._final_output is not None:
            return self._final_output
        if not self._out.closed:
            self._out.flush()
            self._err.flush()
        return self.stdout_path.read_text(errors="replace") + self.stderr_path.read_text(
            errors="replace"
        )


class Probe:
    """A test-side ROS node on its own context, spun in a background thread."""

    def __init__(self, name: str = "reliability_probe") -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.received: dict[str, list] = {}
        self.diagnostics: dict[str, object] = {}
        self.diagnostics_stamp_ns: dict[str, int] = {}
        self.diagnostics_history: list[tuple[int, object]] = []  # (array stamp ns, status)
        self.diagnostics_count = 0
        self._subscriptions = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except InvalidHandle:
                # the test thread destroyed an entity (unrecord) while this wait set was
                # being built; the executor builds a new one at the next call
                continue
            except Exception:  # context shut down under us at the end
                if self._stop.is_set():
                    return
                raise

    def add_joint_state_publisher(self, topic: str, qos: QoSProfile | None = None):
        """A JointState publisher on ``topic`` (reliable depth 1000 by default)."""
        return self.node.create_publisher(JointState, topic, qos or reliable_qos())

    def record(self, topic: str, msg_type, qos: QoSProfile | None = None) -> None:
        """Keep every message of ``topic`` in ``self.received[topic]``."""
        self.received.setdefault(topic, [])

        def callback(msg, topic=topic):
            with self.lock:
                self.received[topic].append(msg)

        self._subscriptions[topic] = self.node.create_subscription(
            msg_type, topic, callback, qos or reliable_qos()
        )

    def unrecord(self, topic: str) -> None:
        """Destroy the recording subscription of ``topic``."""
        sub = self._subscriptions.pop(topic)
        self.node.destroy_subscription(sub)

    def record_diagnostics(self) -> None:
        """Keep the newest DiagnosticStatus per status name in ``self.diagnostics`` (once:
        a second call keeps the first subscription)."""
        if "/diagnostics" in self._subscriptions:
            return

        def callback(msg: DiagnosticArray):
            stamp = stamp_ns_of(msg)
            with self.lock:
                for status in msg.status:
                    self.diagnostics[status.name] = status
                    self.diagnostics_stamp_ns[status.name] = stamp
                    self.diagnostics_history.append((stamp, status))
                self.diagnostics_count += 1

        self._subscriptions["/diagnostics"] = self.node.create_subscription(
            DiagnosticArray, "/diagnostics", callback, reliable_qos(100)
        )

    def wait_heard(self, node_name: str, timeout: float = MATCH_TIMEOUT_S) -> bool:
        """Wait until the node's /diagnostics say that every output topic has a subscriber
        (``output_subscribers`` >= 1; needs :meth:`record_diagnostics`).

        The probe seeing the node's writers (:meth:`wait_matched`) does not mean that those
        writers have matched the probe's readers: matching is two discoveries, and a
        volatile writer drops what it publishes before it matches. A node slow to start (a
        fresh clone compiles its kernels) lost its first output that way.
        """
        since_ns = time.time_ns()  # a status of the node running now, not of one before it

        def heard() -> bool:
            with self.lock:
                return any(stamp > since_ns and node_name in status.name and any(
                    kv.key == "output_subscribers" and int(kv.value) >= 1
                    for kv in status.values) for stamp, status in self.diagnostics_history)

        return self.wait_for(heard, timeout)

    def count(self, topic: str) -> int:
        """Messages received so far on ``topic``."""
        with self.lock:
            return len(self.received[topic])

    def clear(self, topic: str) -> None:
        """Forget the messages received on ``topic``."""
        with self.lock:
            self.received[topic] = []

    def wait_for(self, predicate: Callable[[], bool], timeout: float, poll: float = 0.01) -> bool:
        """Poll ``predicate`` until it holds (True) or ``timeout`` s pass (False)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(poll)
        return predicate()

    def wait_matched(self, publishers=(), subscribed_topics=(), timeout: float = 20.0) -> bool:
        """Wait until each publisher has a subscriber and each recorded topic a publisher.

        At least MATCH_TIMEOUT_S, whatever ``timeout`` says: the node process on the other
        side may still be importing and compiling (a fresh clone, a loaded machine), and a
        longer wait costs nothing when matching works.
        """
        timeout = max(timeout, MATCH_TIMEOUT_S)

        def matched() -> bool:
            return all(p.get_subscription_count() > 0 for p in publishers) and all(
                self._subscriptions[t].get_publisher_count() > 0 for t in subscribed_topics
            )

        return self.wait_for(matched, timeout, poll=0.05)

    def diagnostic_values(self, name_contains: str) -> dict[str, str] | None:
        """Key/values of the newest status whose name contains ``name_contains``."""
        with self.lock:
            for name, status in self.diagnostics.items():
                if name_contains in name:
                    return {kv.key: kv.value for kv in status.values}
        return None

    def diagnostic_values_after(self, name_contains: str, t_ns: int,
                                timeout: float = 30.0) -> dict[str, str]:
        """Key/values of the first status (name containing ``name_contains``) stamped after
        ``t_ns`` (``time.time_ns()`` taken after the event it must include). The node stamps
        a status after building it with its clock (the system clock, as ``time.time_ns``)."""

        def first_after():
            with self.lock:
                for stamp, status in self.diagnostics_history:
                    if stamp > t_ns and name_contains in status.name:
                        return {kv.key: kv.value for kv in status.values}
            return None

        assert self.wait_for(lambda: first_after() is not None, timeout), (
            f"no diagnostics of {name_contains!r} after {t_ns}",
            self.diagnostic_values(name_contains))
        return first_after()

    def diagnostic_status(self, name_contains: str):
        """The newest DiagnosticStatus whose name contains ``name_contains`` (or None)."""
        with self.lock:
            for name, status in self.diagnostics.items():
                if name_contains in name:
                    return status
        return None

    def close(self) -> None:
        """Stop spinning and shut the context down."""
        self._stop.set()
        self._thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def set_stamp_ns(msg, stamp_ns: int) -> None:
    """Write an integer-ns stamp into ``msg.header.stamp``."""
    msg.header.stamp.sec = stamp_ns // 1_000_000_000
    msg.header.stamp.nanosec = stamp_ns % 1_000_000_000


def joint_state(case, stamp_ns: int | None = None) -> JointState:
    """A JointState carrying a generator case (``stamp_ns`` overrides its stamp)."""
    msg = JointState()
    set_stamp_ns(msg, case.stamp_ns if stamp_ns is None else stamp_ns)
    msg.name = list(case.names)
    msg.position = [float(v) for v in case.position]
    msg.velocity = [float(v) for v in case.velocity]
    msg.effort = [float(v) for v in case.effort]
    return msg


def stamp_ns_of(msg) -> int:
    """Integer ns of ``msg.header.stamp``."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def pose_matrix(msg) -> np.ndarray:
    """4x4 homogeneous matrix of a PoseStamped (unit quaternion assumed; not normalised)."""
    p, o = msg.pose.position, msg.pose.orientation
    x, y, z, w = o.x, o.y, o.z, o.w
    T = np.eye(4)
    T[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    T[:3, 3] = [p.x, p.y, p.z]
    return T


def pose_values(msg) -> np.ndarray:
    """All seven numbers of a PoseStamped (position, quaternion x y z w)."""
    p, o = msg.pose.position, msg.pose.orientation
    return np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w])


def twist_vector(msg) -> np.ndarray:
    """[vx vy vz wx wy wz] of a TwistStamped."""
    t = msg.twist
    return np.array([t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z])


def accel_vector(msg) -> np.ndarray:
    """[ax ay az alphax alphay alphaz] of an AccelStamped."""
    a = msg.accel
    return np.array([a.linear.x, a.linear.y, a.linear.z, a.angular.x, a.angular.y, a.angular.z])


def jacobian_matrix(msg) -> np.ndarray:
    """The matrix of a Float64MultiArray with dims (rows, cols), row-major."""
    dims = msg.layout.dim
    assert [d.label for d in dims] == ["rows", "cols"], dims
    rows, cols = dims[0].size, dims[1].size
    data = np.array(msg.data, dtype=float)
    assert data.size == rows * cols, (data.size, rows, cols)
    return data[msg.layout.data_offset : msg.layout.data_offset + rows * cols].reshape(rows, cols)


def values_of(topic_kind: str, msg) -> np.ndarray:
    """Every number a published output message carries, flattened (finiteness checks)."""
    if topic_kind == "pose":
        return pose_values(msg)
    if topic_kind == "twist":
        return twist_vector(msg)
    if topic_kind == "accel":
        return accel_vector(msg)
    if topic_kind == "jacobian":
        return np.asarray(msg.data, dtype=float)
    if topic_kind == "velocity":
        return np.array([msg.velocity.linear.x, msg.velocity.linear.y, msg.velocity.linear.z,
                         msg.velocity.angular.x, msg.velocity.angular.y,
                         msg.velocity.angular.z])
    raise ValueError(topic_kind)


def trajectory(n_joints: int, t_s: float) -> tuple[list[float], list[float]]:
    """Smooth joint positions and their exact velocities at time ``t_s`` (s): joint i moves
    as 0.5 sin((1 + 0.3 i) t + 0.7 i)."""
    q, qd = [], []
    for i in range(n_joints):
        w = 1.0 + 0.3 * i
        q.append(0.5 * np.sin(w * t_s + 0.7 * i))
        qd.append(0.5 * w * np.cos(w * t_s + 0.7 * i))
    return q, qd


class Feeder:
    """Publishes JointState for several robots from a background thread at ``rate_hz``.

    roles: ``{role: (publisher, joint_names)}``. Every tick publishes one message per
    *active* role (``active`` set, changeable while running), all stamped with the same
    time: the wall clock plus ``offset_ns[role]`` (to make a source jump in time). Values
    follow ``trajectory`` at the stamp. ``sent[role]`` counts messages, ``last_stamp_ns``
    the newest stamp per role.
    """

    def __init__(self, roles: dict, rate_hz: float = 100.0) -> None:
        self.roles = roles
        self.period = 1.0 / rate_hz
        self.active = set(roles)
        self.offset_ns = {role: 0 for role in roles}
        self.sent = {role: 0 for role in roles}
        self.last_stamp_ns = {role: 0 for role in roles}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> Feeder:
        """Start the thread; returns self."""
        self._thread.start()
        return self

    def _run(self) -> None:
        msg = JointState()
        next_t = time.monotonic()
        while not self._stop.is_set():
            now_ns = time.time_ns()
            for role in list(self.active):
                publisher, names = self.roles[role]
                stamp = now_ns + self.offset_ns[role]
                q, qd = trajectory(len(names), stamp * 1e-9 - 1.7e9)
                set_stamp_ns(msg, stamp)
                msg.name = list(names)
                msg.position = q
                msg.velocity = qd
                publisher.publish(msg)
                self.sent[role] += 1
                self.last_stamp_ns[role] = stamp
            next_t += self.period
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.monotonic()

    def stop(self) -> None:
        """Stop the thread."""
        self._stop.set()
        self._thread.join(timeout=5)
