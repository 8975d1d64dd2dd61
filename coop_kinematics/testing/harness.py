"""Launch-free harness: run the package's nodes in-process on an isolated ROS context.

What this module offers:

- ``RosHarness(domain_id=None, executor="single_threaded")``: a context manager that
  creates its own ``rclpy.context.Context`` (with its own domain id: the argument, else
  ``ROS_DOMAIN_ID``, else one reserved with ``isolation.reserve_domain_id()``;
  discovery is restricted to localhost unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is
  already set), a probe node and an executor spinning in a background thread.

  - ``start_node(node_class, name=None, namespace=None, parameters=None,
    remappings=None, ros_args=None)`` -> the node, spinning. ``node_class`` is any
    ``rclpy.node.Node`` subclass taking Node keyword arguments (all nodes of this
    package do); ``parameters`` is ``{name: value}``, ``remappings`` ``{from: to}``.
  - ``stop_node(node)``: remove it from the executor and destroy it.
  - ``publisher(topic, msg_type=JointState, qos=None)`` -> rclpy Publisher (reliable,
    depth 100 by default: it matches best-effort and reliable subscriptions).
  - ``collect(topic, msg_type, qos=None)`` -> ``Collector``: every message received on
    ``topic`` in arrival order (``.messages``), ``wait_for(count, timeout)``,
    ``clear()``, ``publisher_count()``.
  - ``wait_for_matching(*endpoints, timeout=10.0)``: waits until every given
    publisher has a subscription and every collector has a publisher.
  - ``wait_until(predicate, timeout, what)``: polls a condition; raises ``TimeoutError``
    naming ``what`` when it does not hold in time.
  - An exception raised by any callback in the spinning thread is re-raised by the next
    ``wait_*`` call and on exit.

- ``joint_state(names, positions, velocities=(), stamp_ns=0, efforts=())`` -> JointState.

Message timing: DDS discovery takes about a second; always wait for matching before
publishing, and wait for outputs (or a node's counters) instead of sleeping.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from coop_kinematics.ros.executors import make_executor

__all__ = ["Collector", "RosHarness", "joint_state"]


def joint_state(
    names: Sequence[str],
    positions: Sequence[float],
    velocities: Sequence[float] = (),
    stamp_ns: int = 0,
    efforts: Sequence[float] = (),
) -> JointState:
    """A ``sensor_msgs/JointState`` with the given fields and header stamp (ns)."""
    msg = JointState()
    msg.header.stamp.sec = int(stamp_ns // 1_000_000_000)
    msg.header.stamp.nanosec = int(stamp_ns % 1_000_000_000)
    msg.name = list(names)
    msg.position = [float(v) for v in positions]
    msg.velocity = [float(v) for v in velocities]
    msg.effort = [float(v) for v in efforts]
    return msg


def _default_qos() -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE
    )


class Collector:
    """Messages received on one topic by the harness's probe node."""

    def __init__(self, harness: RosHarness, topic: str, msg_type: type, qos: QoSProfile):
        self._harness = harness
        self.topic = topic
        self.messages: list[Any] = []
        self._cond = threading.Condition()
        self.subscription = harness.probe.create_subscription(msg_type, topic, self._on, qos)

    def _on(self, msg: Any) -> None:
        with self._cond:
            self.messages.append(msg)
            self._cond.notify_all()

    def publisher_count(self) -> int:
        """Publishers matched on the topic (rclpy graph count)."""
        return self._harness.probe.count_publishers(self.subscription.topic_name)

    def wait_for(self, count: int = 1, timeout: float = 10.0) -> list[Any]:
        """Wait until at least ``count`` messages arrived; return a copy of all of them."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while len(self.messages) < count:
                self._harness.raise_pending()
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise TimeoutError(
                        f"{self.topic}: {len(self.messages)} of {count} messages within {timeout} s"
                    )
                self._cond.wait(min(remaining, 0.1))
            return list(self.messages)

    def clear(self) -> None:
        """Forget the messages received so far."""
        with self._cond:
            self.messages.clear()


class RosHarness:
    """In-process ROS test bench; see the module docstring."""

    def __init__(self, domain_id: int | None = None, executor: str = "single_threaded"):
        self._requested_domain = domain_id
        self._executor_name = executor
        self._reservation = None
        self.domain_id: int | None = None
        self.context: Context | None = None
        self.probe = None
        self.nodes: list[Any] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._errors: list[BaseException] = []

    # -- life cycle ----------------------------------------------------------------------

    def _choose_domain(self) -> int:
        if self._requested_domain is not None:
            return self._requested_domain
        if os.environ.get("ROS_DOMAIN_ID", "").strip():
            return int(os.environ["ROS_DOMAIN_ID"])
        from coop_kinematics.testing.isolation import reserve_domain_id

        self._reservation = reserve_domain_id()
        return self._reservation.domain_id

    def __enter__(self) -> RosHarness:
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self.domain_id = self._choose_domain()
        self.context = Context()
        self.context.init(args=None, domain_id=self.domain_id)
        try:
            self.executor = make_executor(self._executor_name, context=self.context)
            self.probe = rclpy.create_node(
                "coop_kinematics_harness", context=self.context, start_parameter_services=False
            )
            self.executor.add_node(self.probe)
            self._thread = threading.Thread(target=self._spin, name="ros-harness", daemon=True)
            self._thread.start()
        except BaseException:
            self.context.try_shutdown()
            raise
        return self

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            with self._lock:
                try:
                    self.executor.spin_once(timeout_sec=0.02)
                except BaseException as exc:  # surfaced by raise_pending in the test thread
                    if self._stop.is_set() or not self.context.ok():
                        return
                    self._errors.append(exc)

    def __exit__(self, *exc_info) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
        for node in list(self.nodes):
            self._destroy(node)
        if self.probe is not None:
            self.executor.remove_node(self.probe)
            self.probe.destroy_node()
        self.executor.shutdown()
        self.context.try_shutdown()
        if self._reservation is not None:
            self._reservation.release()
        if exc_info[0] is None:
            self.raise_pending()

    def raise_pending(self) -> None:
        """Re-raise the first exception a callback raised in the spinning thread."""
        if self._errors:
            raise RuntimeError("a callback in the harness's executor raised") from self._errors[0]

    # -- nodes ---------------------------------------------------------------------------

    def start_node(
        self,
        node_class: Callable[..., Any],
        name: str | None = None,
        namespace: str | None = None,
        parameters: dict[str, Any] | None = None,
        remappings: dict[str, str] | None = None,
        ros_args: Iterable[str] | None = None,
    ):
        """Construct ``node_class`` on the harness context and spin it."""
        parameters = {"executor": self._executor_name, **(parameters or {})}
        kwargs: dict[str, Any] = {"context": self.context}
        if name is not None:
            kwargs["node_name"] = name
        if namespace is not None:
            kwargs["namespace"] = namespace
        if parameters:
            kwargs["parameter_overrides"] = [Parameter(k, value=v) for k, v in parameters.items()]
        cli: list[str] = []
        for src, dst in (remappings or {}).items():
            cli += ["-r", f"{src}:={dst}"]
        cli += list(ros_args or ())
        if cli:
            kwargs["cli_args"] = ["--ros-args", *cli]
        node = node_class(**kwargs)
        with self._lock:
            self.executor.add_node(node)
            self.nodes.append(node)
        return node

    def _destroy(self, node) -> None:
        self.executor.remove_node(node)
        node.destroy_node()
        self.nodes.remove(node)

    def stop_node(self, node) -> None:
        """Stop spinning ``node`` and destroy it."""
        with self._lock:
            self._destroy(node)

    # -- endpoints -----------------------------------------------------------------------

    def publisher(self, topic: str, msg_type: type = JointState, qos: QoSProfile | None = None):
        """A probe publisher (reliable, depth 100 unless ``qos`` is given)."""
        if qos is None:
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE
            )
        with self._lock:
            return self.probe.create_publisher(msg_type, topic, qos)

    def collect(self, topic: str, msg_type: type, qos: QoSProfile | None = None) -> Collector:
        """Collect every message on ``topic`` (reliable, depth 1000 unless ``qos`` is given)."""
        with self._lock:
            return Collector(self, topic, msg_type, qos or _default_qos())

    def wait_until(self, predicate: Callable[[], bool], timeout: float = 10.0, what: str = ""):
        """Poll ``predicate`` every 10 ms until it is true; TimeoutError after ``timeout``."""
        deadline = time.monotonic() + timeout
        while not predicate():
            self.raise_pending()
            if time.monotonic() > deadline:
                raise TimeoutError(f"not within {timeout} s: {what or predicate}")
            time.sleep(0.01)
        self.raise_pending()

    def wait_for_matching(self, *endpoints, timeout: float = 10.0) -> None:
        """Wait until each publisher has a subscription and each collector a publisher."""
        for endpoint in endpoints:
            if isinstance(endpoint, Collector):
                self.wait_until(
                    lambda e=endpoint: e.subscription.get_publisher_count() > 0,
                    timeout,
                    f"a publisher on {endpoint.topic}",
                )
            else:
                self.wait_until(
                    lambda e=endpoint: e.get_subscription_count() > 0,
                    timeout,
                    f"a subscription on {endpoint.topic_name}",
                )
