"""numpy <-> ROS message conversion with reused message objects.

What this module offers (hot path: no message construction per input):

- ``set_stamp(header, sec, nanosec)`` / ``stamp_to_ns(stamp)`` / ``ns_to_seconds``.
- ``rotation_to_quaternion(R)`` -> ``(x, y, z, w)`` (Shepperd's method, w >= 0).
- Fillers that write numpy values into an existing message, field by field:
  ``fill_pose(msg: PoseStamped, pose_4x4)``, ``fill_twist(msg: TwistStamped, v6)``,
  ``fill_accel(msg: AccelStamped, a6)``. 6-vectors are linear first.
- ``MatrixMessage``: a ``Float64MultiArray`` built once for a fixed (rows, cols)
  shape with layout dims labelled ``rows`` and ``cols`` (row-major); its data
  buffer is an ``array.array('d')`` shared with a numpy view, so ``write(matrix)``
  copies the numbers in place without allocating.
- Readers for the other direction (tests, the cooperation node):
  ``pose_to_matrix``, ``twist_to_array``, ``accel_to_array``, ``matrix_from_multiarray``.

None of the fillers validates its input: callers pass finite arrays of the right shape.
"""

from __future__ import annotations

import array

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension

from coop_kinematics.ros.kernels import quaternion_from_rotation

__all__ = [
    "MatrixMessage",
    "accel_to_array",
    "fill_accel",
    "fill_pose",
    "fill_twist",
    "matrix_from_multiarray",
    "ns_to_seconds",
    "pose_to_matrix",
    "rotation_to_quaternion",
    "quaternion_to_rotation",
    "set_stamp",
    "stamp_to_ns",
    "twist_to_array",
]

_NS_PER_S = 1_000_000_000


def stamp_to_ns(stamp: Time) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return stamp.sec * _NS_PER_S + stamp.nanosec


def ns_to_seconds(ns: int) -> float:
    """Seconds (float) of an integer nanosecond count."""
    return ns * 1e-9


def set_stamp(header: Header, sec: int, nanosec: int) -> None:
    """Write ``sec``/``nanosec`` into ``header.stamp`` in place."""
    stamp = header.stamp
    stamp.sec = sec
    stamp.nanosec = nanosec


def rotation_to_quaternion(rotation: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` of a 3x3 rotation matrix, with ``w >= 0``.

    Shepperd's method: the largest of the four squared components is computed
    from the trace, the others from off-diagonal sums, so the result is accurate
    for every rotation (no division by a small number).
    """
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation[:3, :3].tolist()
    return quaternion_from_rotation(r00, r01, r02, r10, r11, r12, r20, r21, r22)


def quaternion_to_rotation(x: float, y: float, z: float, w: float) -> np.ndarray:
    """3x3 rotation matrix of a unit quaternion ``(x, y, z, w)``."""
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def fill_pose(msg: PoseStamped, pose: np.ndarray) -> None:
    """Write a 4x4 homogeneous transform (frame in base) into ``msg.pose`` in place."""
    position = msg.pose.position
    position.x, position.y, position.z = pose[:3, 3].tolist()
    orientation = msg.pose.orientation
    orientation.x, orientation.y, orientation.z, orientation.w = rotation_to_quaternion(pose)


def fill_twist(msg: TwistStamped, twist: np.ndarray) -> None:
    """Write a 6-vector ``[vx vy vz wx wy wz]`` (linear first) into ``msg.twist`` in place."""
    vx, vy, vz, wx, wy, wz = twist.tolist()
    linear = msg.twist.linear
    linear.x, linear.y, linear.z = vx, vy, vz
    angular = msg.twist.angular
    angular.x, angular.y, angular.z = wx, wy, wz


def fill_accel(msg: AccelStamped, accel: np.ndarray) -> None:
    """Write a 6-vector ``[ax ay az alx aly alz]`` (linear first) into ``msg.accel`` in place."""
    ax, ay, az, bx, by, bz = accel.tolist()
    linear = msg.accel.linear
    linear.x, linear.y, linear.z = ax, ay, az
    angular = msg.accel.angular
    angular.x, angular.y, angular.z = bx, by, bz


class MatrixMessage:
    """A reusable ``Float64MultiArray`` holding one fixed-shape matrix, row-major.

    ``layout.dim`` is ``[rows (size=rows, stride=rows*cols), cols (size=cols,
    stride=cols)]``, ``data_offset`` 0. ``msg.data`` is an ``array.array('d')``
    whose memory is shared with ``self.view`` (a (rows, cols) numpy array), so
    ``write(m)`` updates the message in place.
    """

    def __init__(self, rows: int, cols: int) -> None:
        self.rows = rows
        self.cols = cols
        self.msg = Float64MultiArray()
        self.msg.layout.dim = [
            MultiArrayDimension(label="rows", size=rows, stride=rows * cols),
            MultiArrayDimension(label="cols", size=cols, stride=cols),
        ]
        self.msg.layout.data_offset = 0
        self.msg.data = array.array("d", bytes(8 * rows * cols))
        # the setter may copy: share memory with the array the message actually holds
        self._buffer = self.msg.data
        self.view = np.frombuffer(self._buffer, dtype=np.float64).reshape(rows, cols)

    def write(self, matrix: np.ndarray) -> Float64MultiArray:
        """Copy ``matrix`` (shape (rows, cols)) into the message; returns the message."""
        self.view[...] = matrix
        return self.msg


def matrix_from_multiarray(msg: Float64MultiArray) -> np.ndarray:
    """(rows, cols) array from a two-dimensional row-major ``Float64MultiArray``."""
    if len(msg.layout.dim) != 2:
        raise ValueError(f"expected 2 layout dims, got {len(msg.layout.dim)}")
    rows, cols = msg.layout.dim[0].size, msg.layout.dim[1].size
    offset = msg.layout.data_offset
    data = np.asarray(msg.data, dtype=np.float64)[offset : offset + rows * cols]
    return data.reshape(rows, cols).copy()


def pose_to_matrix(msg: PoseStamped) -> np.ndarray:
    """4x4 homogeneous transform of ``msg.pose``."""
    out = np.eye(4)
    o = msg.pose.orientation
    out[:3, :3] = quaternion_to_rotation(o.x, o.y, o.z, o.w)
    p = msg.pose.position
    out[:3, 3] = (p.x, p.y, p.z)
    return out


def twist_to_array(msg: TwistStamped) -> np.ndarray:
    """6-vector (linear first) of ``msg.twist``."""
    lin, ang = msg.twist.linear, msg.twist.angular
    return np.array([lin.x, lin.y, lin.z, ang.x, ang.y, ang.z])


def accel_to_array(msg: AccelStamped) -> np.ndarray:
    """6-vector (linear first) of ``msg.accel``."""
    lin, ang = msg.accel.linear, msg.accel.angular
    return np.array([lin.x, lin.y, lin.z, ang.x, ang.y, ang.z])
