"""The messaging floor for the node benchmark: a bare relay shaped like robot_kinematics.

Subscribes ``joint_states`` with the robot node's input QoS and, for every message, publishes
the same set of outputs as ``robot_kinematics`` (pose, twist, twist_local, accel,
accel_local, jacobian 6 x n) with the input's stamp and fixed dummy contents, on the same
executor (``--executor``). No validation, no kinematics. Two ways:

- default: the JointState as an rclpy message object, outputs from message objects built
  once (what a node wired by hand with rclpy does at the least);
- ``--serialized``: as robot_kinematics does it, the JointState taken serialized
  (``raw=True``, only the stamp read from its bytes) and the outputs published as
  serialized bytes built once (``coop_kinematics.serialized_outputs.SerializedOutputs``).

    python bench/relay_node.py --joints 4 --executor events [--serialized] \
        --ros-args -r __ns:=/relay
"""

from __future__ import annotations

import argparse
import struct
import sys

import numpy as np
import rclpy
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from coop_kinematics.parameters import joint_state_input_specs
from coop_kinematics.ros.executors import make_executor, spin_until_shutdown
from coop_kinematics.ros.message_conversions import matrix_message
from coop_kinematics.ros.qos import joint_state_qos, output_qos
from coop_kinematics.serialized_outputs import SerializedOutputs

_STAMP = struct.Struct("<iI")  # header.stamp right after the 4-byte CDR encapsulation
# the robot node's input QoS defaults, from its own parameter declarations
INPUT = {spec.name: spec.default for spec in joint_state_input_specs()}


class RelayNode(Node):
    """joint_states in; six dummy outputs out, stamped like robot_kinematics' outputs."""

    def __init__(self, n_joints: int, serialized: bool = False) -> None:
        super().__init__("relay")
        qos = output_qos(10)
        self._pose = PoseStamped()
        self._pose.pose.orientation.w = 1.0
        self._twist, self._twist_local = TwistStamped(), TwistStamped()
        self._accel, self._accel_local = AccelStamped(), AccelStamped()
        self._jacobian = matrix_message(np.zeros((6, n_joints)))
        self._outputs = [
            (self.create_publisher(PoseStamped, "pose", qos), self._pose),
            (self.create_publisher(TwistStamped, "twist", qos), self._twist),
            (self.create_publisher(TwistStamped, "twist_local", qos), self._twist_local),
            (self.create_publisher(AccelStamped, "accel", qos), self._accel),
            (self.create_publisher(AccelStamped, "accel_local", qos), self._accel_local),
        ]
        self._pub_jacobian = self.create_publisher(Float64MultiArray, "jacobian", qos)
        counts = (7, 6, 6, 6, 6)
        self._wire = SerializedOutputs(
            [(p, type(m)(), count) for (p, m), count in zip(self._outputs, counts, strict=True)]
            + [(self._pub_jacobian, matrix_message(np.zeros((6, n_joints))), 6 * n_joints)],
            serialize_message,
        )
        self.create_subscription(
            JointState, "joint_states",
            self._on_serialized if serialized else self._on_joint_state,
            joint_state_qos(INPUT["joint_states_qos"], INPUT["joint_states_depth"]),
            raw=serialized,
        )

    def _on_joint_state(self, msg: JointState) -> None:
        stamp = msg.header.stamp
        for publisher, out in self._outputs:
            out.header.stamp = stamp
            publisher.publish(out)
        self._pub_jacobian.publish(self._jacobian)

    def _on_serialized(self, data: bytes) -> None:
        sec, nanosec = _STAMP.unpack_from(data, 4)
        self._wire.set_stamp(sec, nanosec)
        self._wire.publish()


def main() -> int:
    args = rclpy.utilities.remove_ros_args(sys.argv)
    parser = argparse.ArgumentParser()
    parser.add_argument("--joints", type=int, required=True)
    parser.add_argument("--executor", default="events")
    parser.add_argument("--serialized", action="store_true")
    options = parser.parse_args(args[1:])
    rclpy.init(args=sys.argv)
    try:
        node = RelayNode(options.joints, options.serialized)
        executor = make_executor(options.executor)
        executor.add_node(node)
        spin_until_shutdown(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
