"""Screw-axis building blocks of the matrix-exponential algorithm (seed 000, eqs. 2-9).

All functions accept a leading batch axis: ``q`` of shape (N,) gives results of
shape (N, 3, 3) or (N, 4, 4).
"""

from __future__ import annotations

import numpy as np


def skew(k: np.ndarray) -> np.ndarray:
    """The cross-product matrix ``{k x}``: ``skew(k) @ v == np.cross(k, v)``.

    Args:
        k: (3,) or (N, 3).
    Returns:
        (3, 3) or (N, 3, 3).

    Example:
        >>> skew(np.array([0.0, 0.0, 1.0])) @ np.array([1.0, 0.0, 0.0])
        array([0., 1., 0.])
    """
    k = np.asarray(k, dtype=float)
    out = np.zeros((*k.shape[:-1], 3, 3))
    out[..., 0, 1] = -k[..., 2]
    out[..., 0, 2] = k[..., 1]
    out[..., 1, 0] = k[..., 2]
    out[..., 1, 2] = -k[..., 0]
    out[..., 2, 0] = -k[..., 1]
    out[..., 2, 1] = k[..., 0]
    return out


def screw_linear_part(axis: np.ndarray, point: np.ndarray, revolute: bool) -> np.ndarray:
    """The screw parameter ``v_i`` (seed 000, eq. 2).

    ``v_i = {p_i x} k_i`` for a rotation joint, ``v_i = k_i`` for a translation.

    Example:
        >>> screw_linear_part(np.array([0., 0., 1.]), np.array([1., 0., 0.]), True)
        array([ 0., -1.,  0.])
    """
    return np.cross(point, axis) if revolute else np.asarray(axis, dtype=float).copy()


def twist_matrix(axis: np.ndarray, point: np.ndarray, revolute: bool) -> np.ndarray:
    """The 4x4 differential matrix ``A_i = [[{k_i x} Delta_i, v_i], [0, 0]]`` (seed 000, eq. 3)."""
    a = np.zeros((4, 4))
    if revolute:
        a[:3, :3] = skew(axis)
    a[:3, 3] = screw_linear_part(axis, point, revolute)
    return a


def rotation_about_axis(axis: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    """Rodrigues' formula ``exp({k x} q) = I + sin q {k x} + (1 - cos q) {k x}^2``.

    Args:
        axis: (3,) unit axis k.
        angle: scalar or (N,) angles q.
    Returns:
        (3, 3) or (N, 3, 3).

    Example:
        >>> np.round(rotation_about_axis(np.array([0., 0., 1.]), np.pi / 2) @ [1., 0., 0.], 12)
        array([0., 1., 0.])
    """
    k = skew(axis)
    k2 = k @ k
    q = np.asarray(angle, dtype=float)
    s = np.sin(q)[..., None, None]
    c = np.cos(q)[..., None, None]
    return np.eye(3) + s * k + (1.0 - c) * k2


def joint_exponential(
    axis: np.ndarray, point: np.ndarray, revolute: bool, q: np.ndarray | float
) -> np.ndarray:
    """``exp(A_i q_i) = [[R_i, b_i], [0, 1]]`` (seed 000, eqs. 5-6, 29-36).

    ``b_i = (I - R_i) p_i`` for a rotation joint (the axis through p_i stays fixed),
    ``b_i = k_i q_i`` for a translation joint (``R_i = I``).

    Args:
        q: scalar or (N,) joint values (rad or m).
    Returns:
        (4, 4) or (N, 4, 4).
    """
    qa = np.asarray(q, dtype=float)
    out = np.zeros((*qa.shape, 4, 4))
    out[..., 3, 3] = 1.0
    if revolute:
        r = rotation_about_axis(axis, qa)
        out[..., :3, :3] = r
        out[..., :3, 3] = point - r @ point
    else:
        out[..., :3, :3] = np.eye(3)
        out[..., :3, 3] = qa[..., None] * axis
    return out
