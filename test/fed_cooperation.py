"""A cooperation node fed in-process: no executor, no DDS delivery, no thread decides anything.

``FedNode`` hands each serialized JointState to the node's subscription callback in the order
the test picks, captures what the node publishes (read back from the serialized bytes), and
runs the staleness check at node times the test picks. Its rclpy context comes from the
``rclpy_context`` fixture of test/conftest.py.
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, VelocityStamped
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray

from coop_kinematics.ros.cooperation_node import CooperationNode
from coop_kinematics.testing import joint_state

TYPES = {"relative_pose": PoseStamped, "relative_twist": TwistStamped,
         "relative_velocity": VelocityStamped, "relative_twist_part": TwistStamped,
         "relative_accel": AccelStamped, "relative_jacobian": Float64MultiArray}


class FedNode:
    """A CooperationNode that is never spun: the test calls its callbacks itself."""

    def __init__(self, context, **parameters) -> None:
        params = {"acceleration_cutoff_hz": 0.0, "stale_timeout": 0.25, **parameters}
        self.node = CooperationNode(
            context=context,
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
        )
        self.now = 1000.0  # the node's monotonic clock, moved by the test
        self.node._monotonic = lambda: self.now
        self.published: dict[str, list] = {name: [] for name in self.node.output_publishers}
        for name, publisher in self.node.output_publishers.items():
            publisher.publish = (  # the serialized bytes the node hands to DDS, read back
                lambda data, name=name: self.published[name].append(
                    deserialize_message(data, TYPES[name])))

    def feed(self, role: str, names, q, qd, stamp_ns: int) -> None:
        self.node.joint_states[role].on_message(
            serialize_message(joint_state(names, q, qd, stamp_ns=stamp_ns)))

    def check_at(self, t: float) -> None:
        """The staleness check, run at node time ``t``."""
        self.now = t
        self.node._check_stale()

    def status(self) -> tuple[bytes, str, dict[str, str]]:
        status = DiagnosticStatus()
        self.node._fill_status(status)
        return status.level, status.message, {kv.key: kv.value for kv in status.values}

    def close(self) -> None:
        self.node.destroy_node()
