"""The nodes' JointState input: the ROS-free intake with rclpy for the rare encodings.

``joint_state_intake(stream)``: a ``coop_kinematics.streams.joint_state_intake.JointStateIntake``
(the one intake, shared with analyze_bag) whose reader parses little-endian CDR in place
(``coop_kinematics/streams/joint_state_cdr.py``) and hands any other encoding to
``deserialize_joint_state``: rclpy's ``deserialize_message`` into a ``JointStateView``.
Why the nodes read JointState serialized at all: ``coop_kinematics/ros/outputs.py``.
"""

from __future__ import annotations

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from coop_kinematics.streams.joint_state_cdr import JointStateView
from coop_kinematics.streams.joint_state_intake import JointStateIntake
from coop_kinematics.streams.robot_stream import RobotStream

__all__ = ["deserialize_joint_state", "joint_state_intake"]


def deserialize_joint_state(data: bytes) -> JointStateView:
    """A JointState in any encoding but little-endian CDR, through rclpy's message object."""
    msg = deserialize_message(data, JointState)
    as_array = np.asarray
    return JointStateView(msg.header.stamp.sec, msg.header.stamp.nanosec, list(msg.name),
                          as_array(msg.position, dtype=np.float64),
                          as_array(msg.velocity, dtype=np.float64),
                          as_array(msg.effort, dtype=np.float64))


def joint_state_intake(stream: RobotStream) -> JointStateIntake:
    """A node's ``joint_states`` subscription into ``stream`` (see the module docstring)."""
    return JointStateIntake(stream, deserialize_joint_state)
