"""The unit quaternion of a rotation matrix, one compiled call (numba when enabled).

``quaternion_from_rotation(r00, ..., r22) -> (x, y, z, w)`` with ``w >= 0`` (Shepperd's
method): the conversion every output ``geometry_msgs/Pose`` of the package goes through, in
the nodes and in ``analyze_bag`` alike, so that the two publish the same bits.
"""

from __future__ import annotations

import math

from coop_kinematics.jit import compiled

__all__ = ["quaternion_from_rotation"]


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
