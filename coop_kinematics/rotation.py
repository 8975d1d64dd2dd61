"""Every rotation conversion of the package, once (ROS-free, at the ground floor: jit only).

- :func:`rotation_from_rpy`: URDF fixed-axis roll-pitch-yaw -> 3x3 (``Rz Ry Rx``); with
  ``exact_right_angles`` (the URDF reader), multiples of pi/2 give exact 0 and +-1;
  :func:`rpy_from_rotation` its inverse (the URDF writer).
- :func:`quaternion_to_rotation`: unit quaternion ``(x, y, z, w)`` -> 3x3.
- :func:`quaternion_from_rotation` (compiled): 3x3 -> unit quaternion, ``w >= 0``
  (Shepperd's method): the conversion every output ``geometry_msgs/Pose`` of the package goes
  through, in the nodes and in ``analyze_bag`` alike, so that the two publish the same bits.
- :func:`rotation_vector` (compiled): 3x3 -> axis times angle, through that quaternion.

The model (``model/``) builds its frames with :func:`rotation_from_rpy`; the kinematics, the
servo, the ROS messages and the analysis use the others.
"""

from __future__ import annotations

import math

import numpy as np

from coop_kinematics.jit import compiled

__all__ = ["quaternion_from_rotation", "quaternion_to_rotation", "rotation_from_rpy",
           "rotation_vector", "rpy_from_rotation"]

_SNAP = 1e-15


def _cos_sin_exact(angle: float) -> tuple[float, float]:
    """cos and sin of an angle, with cos(pi/2) = 6e-17 and sin(pi) = 1e-16 made exact.

    Only values below 1e-15 are snapped (the rounding of cos/sin near a multiple of pi/2);
    sin(3.14159265359) = -2e-13 stays, as it is geometry the URDF wrote.
    """
    c, s = math.cos(angle), math.sin(angle)
    if abs(c) < _SNAP:
        return 0.0, math.copysign(1.0, s)
    if abs(s) < _SNAP:
        return math.copysign(1.0, c), 0.0
    return c, s


def rotation_from_rpy(roll: float, pitch: float, yaw: float,
                      exact_right_angles: bool = False) -> np.ndarray:
    """Rotation matrix of URDF fixed-axis roll-pitch-yaw: ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``.

    ``exact_right_angles``: cos/sin below 1e-15 snapped to exact 0 and +-1 (and no -0.0), so
    that rpy written as multiples of pi/2 give exactly axis-aligned frames and no 1e-17 noise
    reaches axes, points and closed forms (the same matrix up to rounding).

    Example:
        >>> np.round(rotation_from_rpy(0.0, 0.0, math.pi / 2), 12)[:, 0] + 0.0  # no -0.0
        array([0., 1., 0.])
        >>> rotation_from_rpy(0.0, 0.0, math.pi / 2, exact_right_angles=True)[:, 0]
        array([0., 1., 0.])
    """
    if exact_right_angles:
        (cr, sr), (cp, sp), (cy, sy) = (_cos_sin_exact(a) for a in (roll, pitch, yaw))
    else:
        cr, sr = math.cos(roll), math.sin(roll)
        cp, sp = math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
    rotation = np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
    return rotation + 0.0 if exact_right_angles else rotation


def rpy_from_rotation(rotation: np.ndarray) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw of a rotation matrix: R = Rz(yaw) Ry(pitch) Rx(roll).

    pitch is in [-pi/2, pi/2]; at pitch = +-pi/2 (gimbal lock) roll absorbs the whole
    rotation about x and yaw is 0.
    """
    r = np.asarray(rotation, dtype=float)
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if math.hypot(r[0, 0], r[1, 0]) > 1e-12:
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    else:
        roll = math.atan2(-r[1, 2], r[1, 1])
        yaw = 0.0
    return roll, pitch, yaw


def quaternion_to_rotation(x: float, y: float, z: float, w: float) -> np.ndarray:
    """3x3 rotation matrix of a unit quaternion ``(x, y, z, w)``.

    Example:
        >>> quaternion_to_rotation(0.0, 0.0, 0.0, 1.0).tolist()
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    """
    return np.array([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
        [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
        [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
    ])


@compiled
def quaternion_from_rotation(r00, r01, r02, r10, r11, r12, r20, r21, r22):
    """Unit quaternion ``(x, y, z, w)``, ``w >= 0``, of a rotation matrix (Shepperd).

    The largest of the four squared components is computed from the trace, the others from
    off-diagonal sums, so no division is by a small number.

    Example:
        >>> [round(v, 12) for v in quaternion_from_rotation(0.0, -1.0, 0.0, 1.0, 0.0, 0.0,
        ...                                                  0.0, 0.0, 1.0)]
        [0.0, 0.0, 0.707106781187, 0.707106781187]
    """
    trace = r00 + r11 + r22
    if trace >= r00 and trace >= r11 and trace >= r22:
        s = 2.0 * math.sqrt(max(1.0 + trace, 0.0))
        w = 0.25 * s
        x = (r21 - r12) / s
        y = (r02 - r20) / s
        z = (r10 - r01) / s
    elif r00 >= r11 and r00 >= r22:
        s = 2.0 * math.sqrt(max(1.0 + r00 - r11 - r22, 0.0))
        w = (r21 - r12) / s
        x = 0.25 * s
        y = (r01 + r10) / s
        z = (r02 + r20) / s
    elif r11 >= r22:
        s = 2.0 * math.sqrt(max(1.0 + r11 - r00 - r22, 0.0))
        w = (r02 - r20) / s
        x = (r01 + r10) / s
        y = 0.25 * s
        z = (r12 + r21) / s
    else:
        s = 2.0 * math.sqrt(max(1.0 + r22 - r00 - r11, 0.0))
        w = (r10 - r01) / s
        x = (r02 + r20) / s
        y = (r12 + r21) / s
        z = 0.25 * s
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if w < 0.0:
        norm = -norm
    return x / norm, y / norm, z / norm, w / norm


@compiled
def rotation_vector(rotation: np.ndarray) -> np.ndarray:  # pragma: no cover - numba or plain
    """Axis times angle (angle in [0, pi]) of a rotation matrix: the inverse of exp([r x]).

    Through the unit quaternion of :func:`quaternion_from_rotation` (``w >= 0``):
    ``r = 2 atan2(|v|, w) v / |v|``, which stays accurate near 0 (``r ~ 2 v / w``) and near pi.
    """
    r = rotation
    x, y, z, w = quaternion_from_rotation(r[0, 0], r[0, 1], r[0, 2], r[1, 0], r[1, 1], r[1, 2],
                                          r[2, 0], r[2, 1], r[2, 2])
    v = np.empty(3)
    v[0], v[1], v[2] = x, y, z
    norm = math.sqrt(x * x + y * y + z * z)
    if norm < 1e-12:
        return 2.0 * v / w
    return (2.0 * math.atan2(norm, w) / norm) * v
