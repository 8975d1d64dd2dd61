"""The point Jacobian: the velocity of a point fixed to a frame, from that frame's Jacobian;
and the velocity dampers built from it (eq. D2, docs/collision.md).

A point p fixed to frame {i} moves as the frame does: v_p = v_o + w x (p - o), with o the
frame's origin, v_o its velocity and w its angular velocity (the velocity field of a rigid
body). With the frame Jacobian J = [J_v; J_w] (linear rows first, so that
v_o = J_v qd and w = J_w qd, as ``robot.kinematics(q, frame=i).jacobian`` gives it):

    J_p = J_v - [p - o]x J_w                                                     (D1)

where [r]x is the cross-product matrix (r x a = [r]x a). docs/collision.md, eq. D1.

:func:`point_jacobian` is written as loops so that :func:`damper_rows_into`, the scene's row
kernel (compiled by ``coop_kinematics.jit.compiled``), calls it as it is.
"""

from __future__ import annotations

import numpy as np

from coop_kinematics.jit import compiled, numba_enabled


def point_jacobian(frame_jacobian: np.ndarray, origin: np.ndarray, point: np.ndarray
                   ) -> np.ndarray:
    """(3, n) Jacobian of ``point`` fixed to a frame whose (6, n) Jacobian (linear rows
    first) is ``frame_jacobian`` and whose origin is ``origin``; all in one frame (eq. D1).

    Example (a point 1 m along x of a frame turning about z: it moves along y):
        >>> J = np.zeros((6, 1)); J[5, 0] = 1.0
        >>> point_jacobian(J, np.zeros(3), np.array([1.0, 0.0, 0.0])).ravel().tolist()
        [0.0, 1.0, 0.0]
    """
    x, y, z = point[0] - origin[0], point[1] - origin[1], point[2] - origin[2]
    out = np.empty((3, frame_jacobian.shape[1]))
    for j in range(frame_jacobian.shape[1]):
        wx, wy, wz = frame_jacobian[3, j], frame_jacobian[4, j], frame_jacobian[5, j]
        # eq. D1, column j: J_v - [p - o]x J_w = J_v - (p - o) x w
        out[0, j] = frame_jacobian[0, j] - (y * wz - z * wy)
        out[1, j] = frame_jacobian[1, j] - (z * wx - x * wz)
        out[2, j] = frame_jacobian[2, j] - (x * wy - y * wx)
    return out


point_jacobian_compiled = compiled(point_jacobian) if numba_enabled() else point_jacobian


def _damper_rows_loop(rows: np.ndarray, bounds: np.ndarray, witness: np.ndarray,
                      distances: np.ndarray, count: int, rows_pair: np.ndarray,
                      safety: np.ndarray, influence: np.ndarray, gain: float,
                      pair_a: np.ndarray, pair_b: np.ndarray, body_frame_row: np.ndarray,
                      frame_robot: np.ndarray, frame_local: np.ndarray,
                      base_inverses: np.ndarray, tool_poses: np.ndarray,
                      tool_jacobians: np.ndarray, part_poses: np.ndarray,
                      part_jacobians: np.ndarray, n_tool: int) -> int:
    """The velocity dampers ``rows[r] @ qd >= bounds[r]`` (eq. D2) of the first ``count``
    kept pairs, qd = (qd_tool, qd_part); returns the index r of the closest (the first of
    equals), -1 when ``count`` is 0.

    Row r is pair ``rows_pair[r]`` (bodies a, b) at distance ``distances[r]``;
    ``witness[r]`` holds p_a, p_b and coal's unit normal from a to b, -n (world). The row is
    n^T (J_pa - J_pb), J_p by eq. D1 in the body's robot base frame, where that robot's frame
    ``poses`` and ``jacobians`` are (n^T R_B J_p = (R_B^T n)^T J_p, ``base_inverses[side]`` =
    R_B^-1); a static body (frame row with ``frame_robot`` -1) adds nothing."""
    closest = -1
    for r in range(count):
        k = rows_pair[r]
        d_s, d_i = safety[k], influence[k]
        bounds[r] = -gain * (distances[r] - d_s) / (d_i - d_s)  # eq. D2, right-hand side
        if closest < 0 or distances[r] < distances[closest]:
            closest = r
        rows[r, :] = 0.0
        for end in range(2):
            body = pair_a[k] if end == 0 else pair_b[k]
            frame_row = body_frame_row[body]
            side = frame_robot[frame_row]
            if side < 0:
                continue
            poses = tool_poses if side == 0 else part_poses
            jacobians = tool_jacobians if side == 0 else part_jacobians
            start = 0 if side == 0 else n_tool
            local = frame_local[frame_row]
            inverse = base_inverses[side]
            point, normal = np.empty(3), np.empty(3)
            for i in range(3):
                point[i] = inverse[i, 3]
                normal[i] = 0.0
                for j in range(3):
                    point[i] += inverse[i, j] * witness[r, end, j]
                    normal[i] -= inverse[i, j] * witness[r, 2, j]  # n = -coal's
            jacobian = point_jacobian_compiled(jacobians[local], poses[local, :3, 3], point)
            sign = 1.0 if end == 0 else -1.0
            for c in range(jacobian.shape[1]):  # eq. D2, left-hand side: n^T (J_pa - J_pb)
                rate = normal[0] * jacobian[0, c] + normal[1] * jacobian[1, c]
                rows[r, start + c] += sign * (rate + normal[2] * jacobian[2, c])
    return closest


damper_rows_into = compiled(_damper_rows_loop)
