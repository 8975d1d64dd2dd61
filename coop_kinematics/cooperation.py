"""Relative motion of two cooperating chains (seed 001, sec. 2.3, eqs. 49-62).

The *tool robot* carries the tool frame {T} (its tip), the *part robot* carries the
workpiece frame {S} (its tip). Each robot's base sits at a fixed pose in a common
world frame {W}; with identity bases {W} is the papers' common fixed frame {0}.

Everything here is the motion of {T} as seen from {S} (and, for ``twist_part``, of
{S} as seen from {T}). Notation below, all vectors in one fixed frame:

- ``p_T, p_S`` frame origins, ``R_T, R_S`` orientations, ``d = p_T - p_S``;
- ``v, w`` origin velocity and angular velocity; ``a, alpha`` classical origin
  acceleration and d(w)/dt; ``dv = v_T - v_S``, ``dw = w_T - w_S`` (likewise ``da``,
  ``dalpha``).

Relations (the papers' equations where they exist, the rest derived from them):

- eq. 49: ``S p_TS = R_S^T d`` (position of the tool's origin in {S}); the
  orientation of {T} in {S} is ``R_S^T R_T``.
- eq. 51 as printed is ``R_S^T dv``: only the *first term* of d/dt of eq. 49
  (exposed as ``twist_first_term``). The full derivative, the velocity of the
  tool's origin seen from {S}, is ``R_S^T dv - Sw_S x S p_TS = R_S^T (dv - w_S x d)``
  with ``Sw_S = R_S^T w_S`` (eq. 52 gives ``{Sw_S x}``).
- eq. 53: ``Sw_T = R_S^T dw``.
- eqs. 54-62, the part seen from the tool: ``T p_ST = R_T^T (-d)`` (eq. 54), its
  derivative by the transport theorem (eq. 57) ``R_T^T (w_T x d - dv)``, and
  ``Tw_S = -R_T^T dw`` (eq. 62).
- Beyond the papers: accelerations (d/dt of both vectors of ``twist``)
  ``R_S^T (da - alpha_S x d - 2 w_S x dv + w_S x (w_S x d))`` and
  ``R_S^T (dalpha - w_S x dw)``; the relative Jacobian ``J`` with
  ``twist = J [qd_tool; qd_part]`` and its time derivative ``J_dot``, so that
  ``accel = J [qdd_tool; qdd_part] + J_dot [qd_tool; qd_part]``.

6-vectors are linear first. This module imports nothing from ROS.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Cooperation", "CooperationState", "SymbolicCooperation"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class CooperationState:
    """The tool frame {T} relative to the workpiece frame {S} at one instant.

    Fields (6-vectors linear first; a batch result has a leading N axis on each):

    - ``pose`` (4, 4): {T} in {S}; translation = ``S p_TS`` (eq. 49).
    - ``twist`` (6,): in {S}: linear = d/dt ``S p_TS`` (full derivative of eq. 49),
      angular = ``Sw_T`` (eq. 53).
    - ``twist_part`` (6,): the part relative to the tool, in {T}: linear =
      d/dt ``T p_ST`` (eqs. 54-60), angular = ``Tw_S`` (eq. 62).
    - ``accel`` (6,): time derivatives of ``twist``'s linear and angular vectors.
    - ``jacobian`` (6, n_tool + n_part): ``twist = jacobian @ [qd_tool; qd_part]``.
    - ``jacobian_dot``: d/dt of ``jacobian``.
    - ``twist_first_term`` (6,): the papers' printed eq. 51 form: linear =
      ``R_S^T (v_T - v_S)`` (first term of d/dt eq. 49 only, *not* a velocity seen
      from {S}), angular = ``Sw_T`` (eq. 53).
    """

    pose: FloatArray
    twist: FloatArray
    twist_part: FloatArray
    accel: FloatArray
    jacobian: FloatArray
    jacobian_dot: FloatArray
    twist_first_term: FloatArray


@dataclass(frozen=True, slots=True)
class SymbolicCooperation:
    """The fields of :class:`CooperationState` as sympy Matrices (unsimplified).

    ``q_tool``/``qd_tool``/``qdd_tool`` and ``q_part``/``qd_part``/``qdd_part`` are the
    two robots' joint symbol tuples (from ``robot.symbolic()``); ``lengths`` maps each
    length name of either robot to its Symbol.
    """

    pose: Any
    twist: Any
    twist_part: Any
    accel: Any
    jacobian: Any
    jacobian_dot: Any
    twist_first_term: Any
    q_tool: tuple
    qd_tool: tuple
    qdd_tool: tuple
    q_part: tuple
    qd_part: tuple
    qdd_part: tuple
    lengths: dict


def _skew(x: FloatArray) -> FloatArray:
    """3x3 matrix ``{x x}`` with ``{x x} y = x cross y``."""
    x0, x1, x2 = x.tolist()
    return np.array([[0.0, -x2, x1], [x2, 0.0, -x0], [-x1, x0, 0.0]])


def _cross(x: FloatArray, y: FloatArray) -> FloatArray:
    """Cross product of two 3-vectors (cheaper than np.cross for one vector)."""
    x0, x1, x2 = x.tolist()
    y0, y1, y2 = y.tolist()
    return np.array([x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0])


def _cross_batch(x: FloatArray, y: FloatArray) -> FloatArray:
    """Row-wise cross product of (..., 3) arrays."""
    return np.cross(x, y)


def _skew_batch(x: FloatArray) -> FloatArray:
    """(N, 3) -> (N, 3, 3) skew matrices."""
    s = np.zeros(x.shape[:-1] + (3, 3))
    s[..., 0, 1] = -x[..., 2]
    s[..., 0, 2] = x[..., 1]
    s[..., 1, 0] = x[..., 2]
    s[..., 1, 2] = -x[..., 0]
    s[..., 2, 0] = -x[..., 1]
    s[..., 2, 1] = x[..., 0]
    return s


def _as_pose(value: ArrayLike | None, name: str) -> FloatArray:
    """Validate a 4x4 homogeneous rigid transform (identity when ``None``)."""
    if value is None:
        return np.eye(4)
    pose = np.array(value, dtype=float)
    if pose.shape != (4, 4):
        raise ValueError(f"{name}: expected a 4x4 pose, got shape {pose.shape}")
    if not np.all(np.isfinite(pose)):
        raise ValueError(f"{name}: holds NaN or infinite values")
    rot = pose[:3, :3]
    if (not np.allclose(rot.T @ rot, np.eye(3), atol=1e-9)
            or abs(np.linalg.det(rot) - 1.0) > 1e-9
            or not np.allclose(pose[3], [0.0, 0.0, 0.0, 1.0])):
        raise ValueError(f"{name}: not a rigid transform (rotation must be orthonormal, "
                         "det +1, last row 0 0 0 1)")
    return pose


class Cooperation:
    """Relative kinematics of a tool robot and a part (workpiece) robot.

    ``tool_robot`` carries {T} at its tip, ``part_robot`` carries {S} at its tip; both
    are :class:`coop_kinematics.Robot` (anything with ``kinematics``,
    ``kinematics_batch``, ``n_joints``). ``tool_base`` and ``part_base`` are the 4x4
    poses of each robot's base frame in the common world frame (identity: the
    papers' common frame {0}, seed 001).
    """

    def __init__(self, tool_robot: Any, part_robot: Any,
                 tool_base: ArrayLike | None = None,
                 part_base: ArrayLike | None = None) -> None:
        self.tool_robot = tool_robot
        self.part_robot = part_robot
        self.tool_base = _as_pose(tool_base, "tool_base")
        self.part_base = _as_pose(part_base, "part_base")
        self.n_tool = int(tool_robot.n_joints)
        self.n_part = int(part_robot.n_joints)
        # The tool's base expressed in the part's base {P}: every computation runs in
        # {P} (a fixed frame), the results are frame-invariant relative quantities.
        rel = np.linalg.inv(self.part_base) @ self.tool_base
        self._base_rot = rel[:3, :3].copy()
        self._base_pos = rel[:3, 3].copy()
        self._base_identity = bool(np.allclose(rel, np.eye(4), rtol=0.0, atol=0.0))

    @property
    def n_joints(self) -> int:
        """Columns of the relative Jacobian: tool joints, then part joints."""
        return self.n_tool + self.n_part

    # ---------------------------------------------------------------- one state
    def evaluate(self, q_tool: ArrayLike, qd_tool: ArrayLike | None,
                 qdd_tool: ArrayLike | None, q_part: ArrayLike,
                 qd_part: ArrayLike | None, qdd_part: ArrayLike | None) -> CooperationState:
        """Relative pose, twists, acceleration and Jacobians at one instant.

        Inputs: each robot's joint positions, velocities and accelerations in its
        model's joint order (``None`` velocity/acceleration = zeros). Output: a
        :class:`CooperationState` (eqs. 49-62 and the derived quantities listed in
        the module docstring).
        """
        st_t = self.tool_robot.kinematics(q_tool, qd_tool, qdd_tool)
        st_s = self.part_robot.kinematics(q_part, qd_part, qdd_part)
        return self.combine(st_t, st_s)

    def combine(self, tool_state: Any, part_state: Any) -> CooperationState:
        """The relative quantities from each robot's KinematicState (tip, base frame).

        Use this when the per-robot states are already at hand (the ROS node computes
        them once). Inputs: ``tool_state``/``part_state`` with ``pose``,
        ``twist``, ``accel``, ``jacobian``, ``jacobian_dot`` in each robot's base.
        """
        nt = self.n_tool
        # Tool quantities as a 3 x (5 + 4 nt) block, columns:
        # p, v, w, a, alpha, Jv (nt), Jw (nt), Jdot_v (nt), Jdot_w (nt)
        xt = np.empty((3, 5 + 4 * nt))
        xt[:, 0] = tool_state.pose[:3, 3]
        xt[:, 1:3] = tool_state.twist.reshape(2, 3).T
        xt[:, 3:5] = tool_state.accel.reshape(2, 3).T
        xt[:, 5:5 + 2 * nt] = tool_state.jacobian.reshape(2, 3, nt).transpose(1, 0, 2) \
            .reshape(3, 2 * nt)
        xt[:, 5 + 2 * nt:] = tool_state.jacobian_dot.reshape(2, 3, nt).transpose(1, 0, 2) \
            .reshape(3, 2 * nt)
        rot_t = tool_state.pose[:3, :3]
        if not self._base_identity:
            xt = self._base_rot @ xt
            xt[:, 0] += self._base_pos
            rot_t = self._base_rot @ rot_t
        p_t = xt[:, 0]
        v_t, w_t, a_t, al_t = xt[:, 1], xt[:, 2], xt[:, 3], xt[:, 4]
        jv_t = xt[:, 5:5 + nt]
        jw_t = xt[:, 5 + nt:5 + 2 * nt]
        jdv_t = xt[:, 5 + 2 * nt:5 + 3 * nt]
        jdw_t = xt[:, 5 + 3 * nt:]

        pose_s = part_state.pose
        rot_s = pose_s[:3, :3]
        p_s = pose_s[:3, 3]
        tw_s = part_state.twist
        ac_s = part_state.accel
        v_s, w_s = tw_s[:3], tw_s[3:]
        a_s, al_s = ac_s[:3], ac_s[3:]
        jac_s = part_state.jacobian
        jdot_s = part_state.jacobian_dot
        jv_s, jw_s = jac_s[:3], jac_s[3:]
        jdv_s, jdw_s = jdot_s[:3], jdot_s[3:]

        d = p_t - p_s
        dv = v_t - v_s
        dw = w_t - w_s
        da = a_t - a_s
        dal = al_t - al_s
        ws_x_d = _cross(w_s, d)
        ws_x_dv = _cross(w_s, dv)
        u = dv - ws_x_d                                   # R_S (d/dt S p_TS)
        acc_lin = da - _cross(al_s, d) - 2.0 * ws_x_dv + _cross(w_s, ws_x_d)
        acc_ang = dal - _cross(w_s, dw)

        sk_d = _skew(d)
        sk_ws = _skew(w_s)
        n = self.n_joints
        # Jacobian in the fixed frame before the final rotation R_S^T:
        # rows 0-2 linear, 3-5 angular.
        m = np.empty((6, n))
        m[:3, :nt] = jv_t
        m[:3, nt:] = sk_d @ jw_s - jv_s
        m[3:, :nt] = jw_t
        m[3:, nt:] = -jw_s
        mdot = np.empty((6, n))
        mdot[:3, :nt] = jdv_t
        mdot[:3, nt:] = _skew(dv) @ jw_s + sk_d @ jdw_s - jdv_s
        mdot[3:, :nt] = jdw_t
        mdot[3:, nt:] = -jdw_s
        # d/dt (R_S^T X) = R_S^T (Xdot - {w_S x} X)
        mdot[:3] -= sk_ws @ m[:3]
        mdot[3:] -= sk_ws @ m[3:]

        # One rotation R_S^T for every fixed-frame vector, columns:
        # d, u, dw, acc_lin, acc_ang, dv, m (n cols x 2), mdot (n cols x 2)
        cols = np.empty((3, 6 + 4 * n))
        cols[:, 0] = d
        cols[:, 1] = u
        cols[:, 2] = dw
        cols[:, 3] = acc_lin
        cols[:, 4] = acc_ang
        cols[:, 5] = dv
        cols[:, 6:6 + n] = m[:3]
        cols[:, 6 + n:6 + 2 * n] = m[3:]
        cols[:, 6 + 2 * n:6 + 3 * n] = mdot[:3]
        cols[:, 6 + 3 * n:] = mdot[3:]
        rot_s_t = rot_s.T
        out = rot_s_t @ cols

        pose = np.eye(4)
        pose[:3, :3] = rot_s_t @ rot_t
        pose[:3, 3] = out[:, 0]
        twist = np.concatenate((out[:, 1], out[:, 2]))
        accel = np.concatenate((out[:, 3], out[:, 4]))
        first = np.concatenate((out[:, 5], out[:, 2]))
        jac = np.concatenate((out[:, 6:6 + n], out[:, 6 + n:6 + 2 * n]))
        jdot = np.concatenate((out[:, 6 + 2 * n:6 + 3 * n], out[:, 6 + 3 * n:]))
        # The part seen from the tool, in {T} (eqs. 54-62).
        part_in_t = rot_t.T @ np.stack((_cross(w_t, d) - dv, -dw), axis=1)
        twist_part = part_in_t.T.reshape(6)
        return CooperationState(pose=pose, twist=twist, twist_part=twist_part, accel=accel,
                                jacobian=jac, jacobian_dot=jdot, twist_first_term=first)

    # ------------------------------------------------------------------- batch
    def evaluate_batch(self, q_tool: ArrayLike, qd_tool: ArrayLike | None,
                       qdd_tool: ArrayLike | None, q_part: ArrayLike,
                       qd_part: ArrayLike | None, qdd_part: ArrayLike | None
                       ) -> CooperationState:
        """:meth:`evaluate` over N paired states, vectorised.

        Inputs: (N, n_tool) and (N, n_part) arrays (``None`` = zeros). Output: a
        :class:`CooperationState` whose fields have a leading N axis.
        """
        q_tool = np.asarray(q_tool, dtype=float)
        q_part = np.asarray(q_part, dtype=float)
        if q_tool.ndim != 2 or q_part.ndim != 2 or q_tool.shape[0] != q_part.shape[0]:
            raise ValueError("evaluate_batch: q_tool (N, n_tool) and q_part (N, n_part) "
                             f"must share N, got {q_tool.shape} and {q_part.shape}")
        bt = self.tool_robot.kinematics_batch(q_tool, _zeros_like(qd_tool, q_tool),
                                              _zeros_like(qdd_tool, q_tool))
        bs = self.part_robot.kinematics_batch(q_part, _zeros_like(qd_part, q_part),
                                              _zeros_like(qdd_part, q_part))
        return self.combine_batch(bt, bs)

    def combine_batch(self, tool_batch: Any, part_batch: Any) -> CooperationState:
        """:meth:`combine` over N states (fields with a leading N axis)."""
        nt = self.n_tool
        rot_t = np.asarray(tool_batch.pose)[:, :3, :3]
        p_t = np.asarray(tool_batch.pose)[:, :3, 3]
        tw_t = np.asarray(tool_batch.twist)
        ac_t = np.asarray(tool_batch.accel)
        jac_t = np.asarray(tool_batch.jacobian)
        jdot_t = np.asarray(tool_batch.jacobian_dot)
        if not self._base_identity:
            rb = self._base_rot
            rot_t = rb @ rot_t
            p_t = p_t @ rb.T + self._base_pos
            tw_t = np.concatenate((tw_t[:, :3] @ rb.T, tw_t[:, 3:] @ rb.T), axis=1)
            ac_t = np.concatenate((ac_t[:, :3] @ rb.T, ac_t[:, 3:] @ rb.T), axis=1)
            jac_t = np.concatenate((rb @ jac_t[:, :3], rb @ jac_t[:, 3:]), axis=1)
            jdot_t = np.concatenate((rb @ jdot_t[:, :3], rb @ jdot_t[:, 3:]), axis=1)
        pose_s = np.asarray(part_batch.pose)
        rot_s = pose_s[:, :3, :3]
        p_s = pose_s[:, :3, 3]
        tw_s = np.asarray(part_batch.twist)
        ac_s = np.asarray(part_batch.accel)
        jac_s = np.asarray(part_batch.jacobian)
        jdot_s = np.asarray(part_batch.jacobian_dot)
        w_s, al_s = tw_s[:, 3:], ac_s[:, 3:]

        d = p_t - p_s
        dv = tw_t[:, :3] - tw_s[:, :3]
        dw = tw_t[:, 3:] - w_s
        da = ac_t[:, :3] - ac_s[:, :3]
        dal = ac_t[:, 3:] - al_s
        ws_x_d = _cross_batch(w_s, d)
        u = dv - ws_x_d
        acc_lin = (da - _cross_batch(al_s, d) - 2.0 * _cross_batch(w_s, dv)
                   + _cross_batch(w_s, ws_x_d))
        acc_ang = dal - _cross_batch(w_s, dw)

        nb = d.shape[0]
        n = self.n_joints
        sk_d = _skew_batch(d)
        sk_ws = _skew_batch(w_s)
        jw_s = jac_s[:, 3:]
        m = np.empty((nb, 6, n))
        m[:, :3, :nt] = jac_t[:, :3]
        m[:, :3, nt:] = sk_d @ jw_s - jac_s[:, :3]
        m[:, 3:, :nt] = jac_t[:, 3:]
        m[:, 3:, nt:] = -jw_s
        mdot = np.empty((nb, 6, n))
        mdot[:, :3, :nt] = jdot_t[:, :3]
        mdot[:, :3, nt:] = _skew_batch(dv) @ jw_s + sk_d @ jdot_s[:, 3:] - jdot_s[:, :3]
        mdot[:, 3:, :nt] = jdot_t[:, 3:]
        mdot[:, 3:, nt:] = -jdot_s[:, 3:]
        mdot[:, :3] -= sk_ws @ m[:, :3]
        mdot[:, 3:] -= sk_ws @ m[:, 3:]

        rst = np.swapaxes(rot_s, 1, 2)
        # Rotate every vector by R_S^T at once: (N, 3, k) stacks.
        vecs = np.stack((d, u, dw, acc_lin, acc_ang, dv), axis=2)       # (N, 3, 6)
        vecs = rst @ vecs
        pose = np.zeros((nb, 4, 4))
        pose[:, :3, :3] = rst @ rot_t
        pose[:, :3, 3] = vecs[:, :, 0]
        pose[:, 3, 3] = 1.0
        twist = np.concatenate((vecs[:, :, 1], vecs[:, :, 2]), axis=1)
        accel = np.concatenate((vecs[:, :, 3], vecs[:, :, 4]), axis=1)
        first = np.concatenate((vecs[:, :, 5], vecs[:, :, 2]), axis=1)
        jac = np.concatenate((rst @ m[:, :3], rst @ m[:, 3:]), axis=1)
        jdot = np.concatenate((rst @ mdot[:, :3], rst @ mdot[:, 3:]), axis=1)
        rtt = np.swapaxes(rot_t, 1, 2)
        part = rtt @ np.stack((_cross_batch(tw_t[:, 3:], d) - dv, -dw), axis=2)
        twist_part = np.concatenate((part[:, :, 0], part[:, :, 1]), axis=1)
        return CooperationState(pose=pose, twist=twist, twist_part=twist_part, accel=accel,
                                jacobian=jac, jacobian_dot=jdot, twist_first_term=first)

    # ---------------------------------------------------------------- symbolic
    def symbolic(self) -> SymbolicCooperation:
        """The same quantities as sympy expressions of both robots' joint symbols.

        Built from ``tool_robot.symbolic()`` and ``part_robot.symbolic()`` with the same
        formulas as :meth:`combine` (eqs. 49-62); base poses enter as exact
        matrices when they are identity, as floats otherwise. Not simplified.
        """
        import sympy as sp

        st = self.tool_robot.symbolic()
        ss = self.part_robot.symbolic()

        def base(m: FloatArray) -> Any:
            if np.array_equal(m, np.eye(4)):
                return sp.eye(4)
            return sp.Matrix(m.tolist())

        rel = base(np.linalg.inv(self.part_base) @ self.tool_base)
        rb, pb = rel[:3, :3], rel[:3, 3]
        pose_t = sp.Matrix(st.pose)
        rot_t = rb * pose_t[:3, :3]
        p_t = rb * pose_t[:3, 3] + pb
        tw_t, ac_t = sp.Matrix(st.twist), sp.Matrix(st.accel)
        rb6 = sp.diag(rb, rb)
        jac_t = rb6 * sp.Matrix(st.jacobian)
        jdot_t = rb6 * sp.Matrix(st.jacobian_dot)
        v_t, w_t = rb * tw_t[:3, 0], rb * tw_t[3:, 0]
        a_t, al_t = rb * ac_t[:3, 0], rb * ac_t[3:, 0]

        pose_s = sp.Matrix(ss.pose)
        rot_s, p_s = pose_s[:3, :3], pose_s[:3, 3]
        tw_s, ac_s = sp.Matrix(ss.twist), sp.Matrix(ss.accel)
        v_s, w_s = tw_s[:3, 0], tw_s[3:, 0]
        a_s, al_s = ac_s[:3, 0], ac_s[3:, 0]
        jac_s, jdot_s = sp.Matrix(ss.jacobian), sp.Matrix(ss.jacobian_dot)

        def skew(x: Any) -> Any:
            return sp.Matrix([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])

        d = p_t - p_s
        dv, dw = v_t - v_s, w_t - w_s
        da, dal = a_t - a_s, al_t - al_s
        sk_ws, sk_d = skew(w_s), skew(d)
        u = dv - sk_ws * d
        acc_lin = da - skew(al_s) * d - 2 * sk_ws * dv + sk_ws * (sk_ws * d)
        acc_ang = dal - sk_ws * dw
        m_lin = jac_t[:3, :].row_join(sk_d * jac_s[3:, :] - jac_s[:3, :])
        m_ang = jac_t[3:, :].row_join(-jac_s[3:, :])
        md_lin = jdot_t[:3, :].row_join(skew(dv) * jac_s[3:, :] + sk_d * jdot_s[3:, :]
                                        - jdot_s[:3, :]) - sk_ws * m_lin
        md_ang = jdot_t[3:, :].row_join(-jdot_s[3:, :]) - sk_ws * m_ang
        rst = rot_s.T
        pose = (rst * rot_t).row_join(rst * d).col_join(sp.Matrix([[0, 0, 0, 1]]))
        twist = (rst * u).col_join(rst * dw)
        return SymbolicCooperation(
            pose=pose,
            twist=twist,
            twist_part=(rot_t.T * (skew(w_t) * d - dv)).col_join(-(rot_t.T * dw)),
            accel=(rst * acc_lin).col_join(rst * acc_ang),
            jacobian=(rst * m_lin).col_join(rst * m_ang),
            jacobian_dot=(rst * md_lin).col_join(rst * md_ang),
            twist_first_term=(rst * dv).col_join(rst * dw),
            q_tool=tuple(st.q), qd_tool=tuple(st.qd), qdd_tool=tuple(st.qdd),
            q_part=tuple(ss.q), qd_part=tuple(ss.qd), qdd_part=tuple(ss.qdd),
            lengths={**dict(getattr(st, "lengths", {})), **dict(getattr(ss, "lengths", {}))},
        )


def _zeros_like(value: ArrayLike | None, q: FloatArray) -> FloatArray:
    """``value`` as a float array, or zeros shaped like ``q`` when ``None``."""
    if value is None:
        return np.zeros_like(q)
    return np.asarray(value, dtype=float)
