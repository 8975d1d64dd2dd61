"""Direct geometry and kinematics of an open chain by matrix exponentials.

This is the reference implementation of seed 000, sections 2.1-2.2, vectorised
over a leading batch axis. For a state ``(q, qd, qdd)`` it sweeps the chain once:

- direct geometry (eqs. 10-13): ``T_x0 = exp(A_1 q_1) ... exp(A_x q_x) T_x0^(0)``;
- while sweeping, the current axis ``w_i = R_1 ... R_{i-1} k_i`` and the current
  point on it ``p_i(q)``, with their time derivatives (a screw axis moves with the
  body before it: ``dw_i/dt = omega_{i-1} x w_i``);
- the Jacobian of a frame origin ``o`` (eqs. 14-16): column i is
  ``[w_i x (o - p_i(q)); w_i]`` for a rotation joint and ``[w_i; 0]`` for a
  translation, zero for joints after the frame;
- its exact time derivative (differentiating each column), the twist ``J qd``
  (eqs. 29-31) and the classical acceleration ``J qdd + Jdot qd`` (seed 001, eq. 46).

The fast per-state evaluators of :mod:`coop_kinematics.kinematics.codegen` are
checked against this module.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from coop_kinematics.kinematics.screw import joint_exponential
from coop_kinematics.kinematics.state import KinematicState, KinematicStateBatch
from coop_kinematics.model.robot import Robot

ArrayLike = Sequence[float] | np.ndarray


@dataclass(frozen=True)
class _ChainSweep:
    """Everything one sweep of the chain yields, batch-first (N = number of states)."""

    axes: np.ndarray  # (N, n, 3) current axes w_i, base frame
    axis_points: np.ndarray  # (N, n, 3) current points p_i(q) on the axes
    axes_dot: np.ndarray  # (N, n, 3) dw_i/dt
    axis_points_dot: np.ndarray  # (N, n, 3) dp_i(q)/dt (p_i moves with body i-1)
    frame_poses: np.ndarray  # (N, n + 1, 4, 4) frames {1}..{n+1}


def _sweep(robot: Robot, q: np.ndarray, qd: np.ndarray) -> _ChainSweep:
    n_states, n = q.shape
    pose = np.tile(np.eye(4), (n_states, 1, 1))
    omega = np.zeros((n_states, 3))  # angular velocity of the body before joint i
    v_origin = np.zeros((n_states, 3))  # spatial linear velocity of that body (point at {0} origin)
    axes = np.empty((n_states, n, 3))
    points = np.empty((n_states, n, 3))
    axes_dot = np.empty((n_states, n, 3))
    points_dot = np.empty((n_states, n, 3))
    frames = np.empty((n_states, n + 1, 4, 4))
    for i in range(n):
        rot, trans = pose[:, :3, :3], pose[:, :3, 3]
        w = rot @ robot.axes[i]
        p = rot @ robot.points[i] + trans
        axes[:, i] = w
        points[:, i] = p
        axes_dot[:, i] = np.cross(omega, w)
        points_dot[:, i] = v_origin + np.cross(omega, p)
        rate = qd[:, i : i + 1]
        if robot.revolute[i]:
            omega = omega + w * rate
            v_origin = v_origin + np.cross(p, w) * rate
        else:
            v_origin = v_origin + w * rate
        pose = pose @ joint_exponential(
            robot.axes[i], robot.points[i], bool(robot.revolute[i]), q[:, i]
        )
        frames[:, i] = pose @ robot.frame_poses_zero[i]
    frames[:, n] = pose @ robot.tip_pose_zero
    return _ChainSweep(axes, points, axes_dot, points_dot, frames)


def _frame_state(
    robot: Robot, sweep: _ChainSweep, frame: int, qd: np.ndarray, qdd: np.ndarray
) -> KinematicStateBatch:
    """Jacobian, its derivative, twist and acceleration of frame ``frame`` (1..n+1)."""
    n = robot.n_joints
    active = min(frame, n)  # joints 1..active move the frame
    pose = sweep.frame_poses[:, frame - 1]
    origin = pose[:, :3, 3]
    rev = robot.revolute[:active]
    w = sweep.axes[:, :active]
    w_dot = sweep.axes_dot[:, :active]
    lever = origin[:, None, :] - sweep.axis_points[:, :active]
    jac = np.zeros((len(qd), 6, n))
    jac_dot = np.zeros((len(qd), 6, n))
    lin = np.where(rev[None, :, None], np.cross(w, lever), w)
    ang = np.where(rev[None, :, None], w, 0.0)
    jac[:, :3, :active] = lin.transpose(0, 2, 1)
    jac[:, 3:, :active] = ang.transpose(0, 2, 1)
    twist = np.einsum("kij,kj->ki", jac, qd)
    origin_dot = twist[:, :3]
    lever_dot = origin_dot[:, None, :] - sweep.axis_points_dot[:, :active]
    lin_dot = np.where(rev[None, :, None], np.cross(w_dot, lever) + np.cross(w, lever_dot), w_dot)
    ang_dot = np.where(rev[None, :, None], w_dot, 0.0)
    jac_dot[:, :3, :active] = lin_dot.transpose(0, 2, 1)
    jac_dot[:, 3:, :active] = ang_dot.transpose(0, 2, 1)
    accel = np.einsum("kij,kj->ki", jac, qdd) + np.einsum("kij,kj->ki", jac_dot, qd)
    rot_t = pose[:, :3, :3].transpose(0, 2, 1)
    jac_local = np.concatenate([rot_t @ jac[:, :3], rot_t @ jac[:, 3:]], axis=1)
    twist_local = _to_local(rot_t, twist)
    accel_local = _to_local(rot_t, accel)
    name = robot.tip_frame if frame == n + 1 else robot.joint_names[frame - 1]
    return KinematicStateBatch(
        frame, name, pose, jac, jac_local, jac_dot, twist, twist_local, accel, accel_local
    )


def _to_local(rot_t: np.ndarray, vec6: np.ndarray) -> np.ndarray:
    out = np.empty_like(vec6)
    out[:, :3] = np.einsum("kij,kj->ki", rot_t, vec6[:, :3])
    out[:, 3:] = np.einsum("kij,kj->ki", rot_t, vec6[:, 3:])
    return out


def joint_state_matrix(
    robot: Robot, values: ArrayLike | None, what: str, n_states: int | None
) -> np.ndarray:
    """``values`` as an (N, n) float array of joint values (a 1-D input is one row; None =
    zeros), or a ValueError naming the robot's joints; ``n_states`` = required N or None."""
    n = robot.n_joints
    if values is None:
        if n_states is None:
            raise ValueError(f"{what} is required")
        return np.zeros((n_states, n))
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != n or (n_states is not None and arr.shape[0] != n_states):
        expected = f"({n},)" if n_states == 1 else f"(N, {n})"
        raise ValueError(
            f"{what} for robot {robot.name!r} must have shape {expected} "
            f"(joints {', '.join(robot.joint_names)}); got {np.shape(values)}"
        )
    return arr


def frame_kinematics_batch(
    robot: Robot,
    q: ArrayLike,
    qd: ArrayLike | None = None,
    qdd: ArrayLike | None = None,
    frame: int | str | None = None,
) -> KinematicStateBatch:
    """N states of one frame at once (vectorised over the leading axis).

    Args:
        robot: the chain.
        q, qd, qdd: (N, n) joint positions, velocities, accelerations (rad, m; per s, s^2).
            ``qd``/``qdd`` default to zeros.
        frame: ``None`` (tip), the paper's frame number 1..n+1, or a joint/tip name.

    Returns:
        :class:`KinematicStateBatch` with pose (N, 4, 4), jacobian (N, 6, n), ... .
    """
    index = robot.frame_index(frame)
    q_arr = joint_state_matrix(robot, q, "q", None)
    n_states = q_arr.shape[0]
    qd_arr = joint_state_matrix(robot, qd, "qd", n_states)
    qdd_arr = joint_state_matrix(robot, qdd, "qdd", n_states)
    return _frame_state(robot, _sweep(robot, q_arr, qd_arr), index, qd_arr, qdd_arr)


def frame_kinematics(
    robot: Robot,
    q: ArrayLike,
    qd: ArrayLike | None = None,
    qdd: ArrayLike | None = None,
    frame: int | str | None = None,
) -> KinematicState:
    """Pose, Jacobians, twists and classical accelerations of one frame at one state.

    Args:
        robot: the chain.
        q: (n,) joint positions (rad for R joints, m for T joints), model order.
        qd, qdd: (n,) joint velocities and accelerations; zeros when omitted.
        frame: ``None`` for the tip {n+1}; the paper's frame number i (1..n+1); or
            a joint's or the tip's name.

    Returns:
        :class:`KinematicState` (base-frame and local fields, linear first).

    Example (the 3R arm of seed 000 at q = 0: tool point (l1, l2, l0 + l3), eq. 38):
        >>> from coop_kinematics import load_robot
        >>> r = load_robot("3r")
        >>> st = frame_kinematics(r, [0.0, 0.0, 0.0])
        >>> L = r.lengths
        >>> bool(np.allclose(st.position, [L["l1"], L["l2"], L["l0"] + L["l3"]]))
        True
    """
    index = robot.frame_index(frame)
    q_arr = joint_state_matrix(robot, q, "q", 1)
    qd_arr = joint_state_matrix(robot, qd, "qd", 1)
    qdd_arr = joint_state_matrix(robot, qdd, "qdd", 1)
    return _frame_state(robot, _sweep(robot, q_arr, qd_arr), index, qd_arr, qdd_arr)[0]


def all_frame_kinematics(
    robot: Robot, q: ArrayLike, qd: ArrayLike | None = None, qdd: ArrayLike | None = None
) -> tuple[KinematicState, ...]:
    """The states of frames {1}..{n} and the tip {n+1} at one joint state (seed 000, eqs. 29-31).

    Element i-1 is frame {i}; its ``twist_local`` is the paper's velocity "expressed
    in the mobile frame {i}", ``R_i0^T`` times the base-frame vector.
    """
    q_arr = joint_state_matrix(robot, q, "q", 1)
    qd_arr = joint_state_matrix(robot, qd, "qd", 1)
    qdd_arr = joint_state_matrix(robot, qdd, "qdd", 1)
    sweep = _sweep(robot, q_arr, qd_arr)
    return tuple(
        _frame_state(robot, sweep, f, qd_arr, qdd_arr)[0] for f in range(1, robot.n_joints + 2)
    )
