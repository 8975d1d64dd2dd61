"""Message objects <-> numbers, for the code that handles rclpy messages as objects.

The nodes' hot paths read and write serialized bytes (``joint_state_input.py``,
``outputs.py``); tests, demos and the servo use these: ``stamp_to_ns``, ``fill_pose``,
``pose_to_matrix`` (quaternions through ``coop_kinematics/rotation.py``, the conversions the
nodes and analyze_bag share), ``twist_to_array``, ``accel_to_array``, ``matrix_message``
and ``matrix_from_multiarray`` (a matrix as a ``Float64MultiArray`` and back).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from coop_kinematics.output_messages import matrix_dimensions
from coop_kinematics.rotation import quaternion_from_rotation, quaternion_to_rotation

__all__ = [
    "accel_to_array",
    "fill_pose",
    "matrix_from_multiarray",
    "matrix_message",
    "pose_to_matrix",
    "stamp_to_ns",
    "twist_to_array",
]

_NS_PER_S = 1_000_000_000


def stamp_to_ns(stamp: Any) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return stamp.sec * _NS_PER_S + stamp.nanosec


def fill_pose(msg: Any, pose: np.ndarray) -> None:
    """Write a 4x4 homogeneous transform (frame in base) into ``msg.pose`` (PoseStamped, or
    a Marker)."""
    position = msg.pose.position
    position.x, position.y, position.z = pose[:3, 3].tolist()
    orientation = msg.pose.orientation
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = pose[:3, :3].tolist()
    orientation.x, orientation.y, orientation.z, orientation.w = quaternion_from_rotation(
        r00, r01, r02, r10, r11, r12, r20, r21, r22)


def matrix_message(matrix: np.ndarray) -> Float64MultiArray:
    """A ``Float64MultiArray`` holding the 2-D ``matrix`` row-major: ``layout.dim`` is
    ``[rows (size=rows, stride=rows*cols), cols (size=cols, stride=cols)]``, ``data_offset``
    0 (``matrix_from_multiarray`` reads it back)."""
    rows, cols = matrix.shape
    msg = Float64MultiArray(data=np.asarray(matrix, dtype=np.float64).ravel().tolist())
    msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=stride)
                      for label, size, stride in matrix_dimensions(rows, cols)]
    return msg


def matrix_from_multiarray(msg: Float64MultiArray) -> np.ndarray:
    """(rows, cols) array from a two-dimensional row-major ``Float64MultiArray``."""
    if len(msg.layout.dim) != 2:
        raise ValueError(f"expected 2 layout dims, got {len(msg.layout.dim)}")
    rows, cols = msg.layout.dim[0].size, msg.layout.dim[1].size
    offset = msg.layout.data_offset
    data = np.asarray(msg.data, dtype=np.float64)[offset : offset + rows * cols]
    return data.reshape(rows, cols).copy()


def pose_to_matrix(msg: Any) -> np.ndarray:
    """4x4 homogeneous transform of ``msg.pose`` (PoseStamped)."""
    out = np.eye(4)
    o = msg.pose.orientation
    out[:3, :3] = quaternion_to_rotation(o.x, o.y, o.z, o.w)
    p = msg.pose.position
    out[:3, 3] = (p.x, p.y, p.z)
    return out


def twist_to_array(msg: Any) -> np.ndarray:
    """6-vector (linear first) of ``msg.twist`` (TwistStamped)."""
    return _linear_angular(msg.twist)


def accel_to_array(msg: Any) -> np.ndarray:
    """6-vector (linear first) of ``msg.accel`` (AccelStamped)."""
    return _linear_angular(msg.accel)


def _linear_angular(vector: Any) -> np.ndarray:
    lin, ang = vector.linear, vector.angular
    return np.array([lin.x, lin.y, lin.z, ang.x, ang.y, ang.z])
