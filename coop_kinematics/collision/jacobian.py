"""The point Jacobian: the velocity of a point fixed to a frame, from that frame's Jacobian.

A point p fixed to frame {i} moves as the frame does: v_p = v_o + w x (p - o), with o the
frame's origin, v_o its velocity and w its angular velocity (the velocity field of a rigid
body). With the frame Jacobian J = [J_v; J_w] (linear rows first, so that
v_o = J_v qd and w = J_w qd, as ``robot.kinematics(q, frame=i).jacobian`` gives it):

    J_p = J_v - [p - o]x J_w                                                     (D1)

where [r]x is the cross-product matrix (r x a = [r]x a). docs/collision.md, eq. D1.
"""

from __future__ import annotations

import numpy as np


def point_jacobian(frame_jacobian: np.ndarray, origin: np.ndarray, point: np.ndarray
                   ) -> np.ndarray:
    """(3, n) Jacobian of ``point`` fixed to a frame whose (6, n) Jacobian (linear rows
    first) is ``frame_jacobian`` and whose origin is ``origin``; all in one frame (eq. D1).

    Example (a point 1 m along x of a frame turning about z: it moves along y):
        >>> J = np.zeros((6, 1)); J[5, 0] = 1.0
        >>> point_jacobian(J, np.zeros(3), np.array([1.0, 0.0, 0.0])).ravel().tolist()
        [0.0, 1.0, 0.0]
    """
    x, y, z = np.asarray(point, dtype=float) - np.asarray(origin, dtype=float)
    cross = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])  # [p - o]x
    return frame_jacobian[:3] - cross @ frame_jacobian[3:]  # eq. D1
