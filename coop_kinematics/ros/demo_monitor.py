"""What ``coop_demo`` watches and prints (:mod:`coop_kinematics.ros.demo` starts the nodes).

- ``Monitor(context)``: a node counting the messages of ``Monitor.TOPICS`` (the simulated
  joint states, the robots' twists, the relative twist and acceleration), keeping the latest
  relative twist (and how many were not finite) and the cooperation node's last
  diagnostics; ``rate_hz(topic)`` from the stamps.
- ``twist_row(elapsed, monitor, coop)``: one line of the table the demo prints.
- ``print_summary(elapsed, monitor, coop)``: the summary at the end: messages and rates per
  topic, pairs made, the largest stamp skew of a pair, the last diagnostics.
"""

from __future__ import annotations

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, TwistStamped
from rclpy.context import Context
from rclpy.node import Node
from sensor_msgs.msg import JointState

from coop_kinematics.ros.cooperation_node import CooperationNode
from coop_kinematics.ros.message_conversions import stamp_to_ns, twist_to_array
from coop_kinematics.ros.qos import joint_state_qos

__all__ = ["LEVEL_NAMES", "MONITOR_QOS", "Monitor", "print_summary", "twist_row"]

# best effort like the nodes' inputs, but deep enough for a simulator catching up after a
# stall of this one process (sim_node.MAX_CATCH_UP samples at once)
MONITOR_QOS = joint_state_qos("sensor_data", 100)
LEVEL_NAMES = {b"\x00": "OK", b"\x01": "WARN", b"\x02": "ERROR", b"\x03": "STALE"}


class Monitor(Node):
    """Counts messages per topic and keeps the latest relative twist and diagnostics."""

    TOPICS = (
        ("/tool/joint_states", JointState),
        ("/part/joint_states", JointState),
        ("/tool/twist", TwistStamped),
        ("/part/twist", TwistStamped),
        ("/relative_twist", TwistStamped),
        ("/relative_accel", AccelStamped),
    )

    def __init__(self, context: Context) -> None:
        super().__init__("coop_demo_monitor", context=context)
        self.counts = {topic: 0 for topic, _ in self.TOPICS}
        self.first_ns: dict[str, int] = {}  # header stamp of each topic's first message
        self.last_ns: dict[str, int] = {}  # and of its newest
        self.latest_twist: TwistStamped | None = None
        self.non_finite = 0
        self.diagnostics = None
        for topic, msg_type in self.TOPICS:
            self.create_subscription(
                msg_type,
                topic,
                lambda msg, topic=topic: self._on(topic, msg),
                MONITOR_QOS,
            )
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)

    def _on(self, topic: str, msg) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        self.counts[topic] += 1
        self.first_ns.setdefault(topic, stamp)
        self.last_ns[topic] = max(stamp, self.last_ns.get(topic, stamp))
        if topic == "/relative_twist":
            self.latest_twist = msg
            if not np.isfinite(twist_to_array(msg)).all():
                self.non_finite += 1

    def rate_hz(self, topic: str) -> float:
        """Messages per second of ``topic`` from its first message to its newest, by their
        stamps (the sources' clock: how messages bunch on arrival, e.g. after a stall of
        this process, does not change it); 0 for fewer than two."""
        count = self.counts[topic]
        if count < 2:
            return 0.0
        span = (self.last_ns[topic] - self.first_ns[topic]) * 1e-9
        return (count - 1) / span if span > 0 else 0.0

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith(": cooperation"):
                self.diagnostics = status


def twist_row(elapsed: float, monitor: Monitor, coop: CooperationNode) -> str:
    """One table line: time, pairs made, the latest relative twist, its pair's skew (ms)."""
    msg = monitor.latest_twist
    if msg is None:
        return f"{elapsed:7.2f} {coop.pairs_made:7d}   (no relative twist yet)"
    last = coop.pairing.last_skew_ns
    skew = "" if last is None else f"{last * 1e-6:8.3f}"
    values = " ".join(f"{v:+8.4f}" for v in twist_to_array(msg).tolist())
    return f"{elapsed:7.2f} {coop.pairs_made:7d} {values} {skew}"


def print_summary(elapsed: float, monitor: Monitor, coop: CooperationNode) -> None:
    """The summary printed at the end of the run (see the demo's module docstring)."""
    print(f"summary after {elapsed:.2f} s (rates from each topic's first message, by stamp):")
    for topic, count in monitor.counts.items():
        print(f"  {topic:<22} {count:7d} msgs {monitor.rate_hz(topic):8.1f} Hz")
    tool, part = coop.inputs["tool"].stream, coop.inputs["part"].stream
    unpaired = coop.pairing.unpaired
    print(
        f"  pairs made {coop.pairs_made}; unpaired states dropped: tool {unpaired[0]}, "
        f"part {unpaired[1]}; rejected: tool {tool.counter.rejected}, part "
        f"{part.counter.rejected}; lost before the node: tool {tool.counter.dropped}, part "
        f"{part.counter.dropped}"
    )
    print(
        f"  largest skew of a pair {coop.pairing.largest_skew_ns * 1e-6:.3f} ms "
        f"(max_skew {coop.pairing.max_skew_ns * 1e-6:g} ms)"
    )
    status = monitor.diagnostics
    if status is not None:
        print(
            f"  cooperation diagnostics: {LEVEL_NAMES.get(bytes(status.level), status.level)} "
            f"{status.message}"
        )
