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

from coop_kinematics.kinematics.screw import skew

__all__ = ["Cooperation", "CooperationState", "SymbolicCooperation"]

FloatArray = NDArray[np.float64]

_STATE_FIELDS = ("pose", "twist", "twist_part", "accel", "jacobian", "jacobian_dot",
                 "twist_first_term")

BATCH_CHUNK = 1024
"""States per vectorised step of the batch evaluation (work arrays stay in cache)."""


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


def _skew_list(x: list[float]) -> FloatArray:
    """3x3 ``{x x}`` from three floats."""
    x0, x1, x2 = x
    return np.array([[0.0, -x2, x1], [x2, 0.0, -x0], [-x1, x0, 0.0]])


def _cross_list(x: list[float], y: list[float]) -> list[float]:
    """Cross product of two 3-vectors given as float lists."""
    x0, x1, x2 = x
    y0, y1, y2 = y
    return [x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0]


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
    papers' common frame {0}, seed 001). ``use_numba``: the backend of the relative
    algebra, ``"numba"`` (a compiled kernel, :mod:`coop_kinematics.cooperation_kernel`)
    or ``"numpy"``; ``None`` = numba when :func:`~coop_kinematics.kinematics.codegen.
    numba_enabled` (installed and ``COOP_KINEMATICS_NO_NUMBA`` unset). Both give the same
    numbers to rounding; ``backend`` says which one is in use.
    """

    def __init__(self, tool_robot: Any, part_robot: Any,
                 tool_base: ArrayLike | None = None,
                 part_base: ArrayLike | None = None,
                 use_numba: bool | None = None) -> None:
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
        if use_numba is None:
            from coop_kinematics.kinematics.codegen import numba_enabled

            use_numba = numba_enabled()
        self.backend = "numba" if use_numba else "numpy"
        self._kernels: tuple | None = None
        self._flat: tuple | None = None
        self._prepared = False
        self._row_buffers: tuple | None = None
        self._row_indices: dict[str, np.ndarray] = {}

    def prepare(self) -> None:
        """Build the fast paths now rather than at the first evaluation: each robot's
        generated evaluator (``robot.fast_evaluator()``, when the robot has one) and, with
        the numba backend, the compiled cooperation kernel (cached on disk by numba)."""
        if self._prepared:
            return
        for robot in (self.tool_robot, self.part_robot):
            prepare = getattr(robot, "fast_evaluator", None)
            if prepare is not None:
                prepare()
        if self.backend == "numba":
            from coop_kinematics.cooperation_kernel import compiled_kernels

            self._kernels = compiled_kernels()
            self._flat = self._flat_evaluators()
        self._prepared = True

    def _flat_evaluators(self) -> tuple | None:
        """Both robots' compiled evaluators, if they fill the documented flat layout
        (then :meth:`evaluate` skips the KinematicState objects); else None."""
        evaluators = []
        for robot in (self.tool_robot, self.part_robot):
            prepare = getattr(robot, "fast_evaluator", None)
            if prepare is None:
                return None
            ev = prepare()
            if getattr(ev, "backend", "") != "numba":
                return None
            from coop_kinematics.kinematics.codegen import field_layout, output_size

            n = robot.n_joints
            offsets = {name: offset for name, _, offset in field_layout(n)}
            expected = {"pose": 0, "jacobian": 16, "jacobian_dot": 16 + 12 * n,
                        "twist": 16 + 18 * n, "accel": 28 + 18 * n}
            if any(offsets.get(k) != v for k, v in expected.items()):
                return None
            evaluators.append((ev.evaluate_flat, output_size(n), np.zeros(n)))
        return tuple(evaluators)

    def _joint_vector(self, values: ArrayLike | None, n: int, zeros: FloatArray,
                      what: str) -> FloatArray:
        if values is None:
            return zeros
        arr = np.ascontiguousarray(values, dtype=float)
        if arr.shape != (n,):
            raise ValueError(f"{what} must have shape ({n},), got {np.shape(values)}")
        return arr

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
        if not self._prepared:
            self.prepare()
        if self._flat is not None:
            return self._evaluate_flat(q_tool, qd_tool, qdd_tool, q_part, qd_part, qdd_part)
        st_t = self.tool_robot.kinematics(q_tool, qd_tool, qdd_tool)
        st_s = self.part_robot.kinematics(q_part, qd_part, qdd_part)
        return self.combine(st_t, st_s)

    def combine(self, tool_state: Any, part_state: Any) -> CooperationState:
        """The relative quantities from each robot's KinematicState (tip, base frame).

        Use this when the per-robot states are already at hand (the ROS node computes
        them once). Inputs: ``tool_state``/``part_state`` with ``pose``,
        ``twist``, ``accel``, ``jacobian``, ``jacobian_dot`` in each robot's base.

        Method (all in the part robot's base, a fixed frame): with the shift
        ``P(d) = [[I, -{d x}], [0, I]]`` (moves a twist's reference point from the
        part's origin to the tool's), ``V_rel = V_T - P V_S`` is ``[R_S u; dw]`` and
        ``M = [J_T, -P J_S]`` its Jacobian; their derivatives are
        ``A_T - P A_S - Pdot V_S`` and ``[Jdot_T, -P Jdot_S - Pdot J_S]``;
        expressing in {S} is ``R_S^T`` per 3-block, whose derivative adds
        ``-{w_S x}`` (``d/dt (R_S^T X) = R_S^T (Xdot - {w_S x} X)``).
        """
        if self.backend == "numba":
            return self._combine_compiled(tool_state, part_state)
        nt = self.n_tool
        k = 1 + self.n_joints
        # Column layout of the 6-row work matrices (k = 1 + n):
        #   0: twist | 1..n: Jacobian | k: accel | k+1..2k-1: Jacobian derivative |
        #   2k: twist (uncorrected, for eq. 51's first term) | 2k+1: origin (rows 0-2)
        tool = np.zeros((6, 2 * k + 2))
        tool[:, 0] = tool_state.twist
        tool[:, 1:1 + nt] = tool_state.jacobian
        tool[:, k] = tool_state.accel
        tool[:, k + 1:k + 1 + nt] = tool_state.jacobian_dot
        tool[:, 2 * k] = tool_state.twist
        tool_pose = tool_state.pose
        tool[:3, 2 * k + 1] = tool_pose[:3, 3]
        rot_t = tool_pose[:3, :3]
        if not self._base_identity:
            tool = (self._base_rot @ tool.reshape(2, 3, 2 * k + 2)).reshape(6, 2 * k + 2)
            tool[:3, 2 * k + 1] += self._base_pos
            rot_t = self._base_rot @ rot_t
        part = np.zeros((6, 2 * k + 2))
        part[:, 0] = part_state.twist
        part[:, 1 + nt:k] = part_state.jacobian
        part[:, k] = part_state.accel
        part[:, k + 1 + nt:2 * k] = part_state.jacobian_dot
        part[:, 2 * k] = part_state.twist
        part_pose = part_state.pose
        part[:3, 2 * k + 1] = part_pose[:3, 3]
        rot_s_t = part_pose[:3, :3].T

        d = (tool[:3, 2 * k + 1] - part[:3, 2 * k + 1]).tolist()
        dv = (tool[:3, 0] - part[:3, 0]).tolist()
        w_s = part[3:, 0].tolist()
        w_t = tool[3:, 0].tolist()
        z = tool - part
        # -P(d) S = -S + [{d x} S_ang; 0] on the twist, Jacobian and derivative columns
        z[:3, :2 * k] += _skew_list(d) @ part[3:, :2 * k]
        # -Pdot S = [{dv x} S_ang; 0] on the derivative columns
        z[:3, k:2 * k] += _skew_list(dv) @ part[3:, :k]
        # d/dt of R_S^T X adds -{w_S x} X (per 3-block)
        z6 = z.reshape(2, 3, 2 * k + 2)
        z6[:, :, k:2 * k] -= _skew_list(w_s) @ z6[:, :, :k]
        out = (rot_s_t @ z6).reshape(6, 2 * k + 2)

        pose = np.eye(4)
        pose[:3, :3] = rot_s_t @ rot_t
        pose[:3, 3] = out[:3, 2 * k + 1]
        # the part seen from the tool, in {T} (eqs. 54-62): R_T^T [w_T x d - dv; -dw]
        wt_x_d = _cross_list(w_t, d)
        dw = z[3:, 0].tolist()
        part_in_t = rot_t.T @ np.array([[wt_x_d[0] - dv[0], -dw[0]], [wt_x_d[1] - dv[1], -dw[1]],
                                        [wt_x_d[2] - dv[2], -dw[2]]])
        twist_part = part_in_t.T.reshape(6)
        return CooperationState(pose=pose, twist=out[:, 0], twist_part=twist_part,
                                accel=out[:, k], jacobian=out[:, 1:k],
                                jacobian_dot=out[:, k + 1:2 * k],
                                twist_first_term=out[:, 2 * k])

    def _evaluate_flat(self, q_t: ArrayLike, qd_t: ArrayLike | None, qdd_t: ArrayLike | None,
                       q_p: ArrayLike, qd_p: ArrayLike | None, qdd_p: ArrayLike | None
                       ) -> CooperationState:
        """:meth:`evaluate` through the robots' compiled evaluators and the flat kernel."""
        (ev_t, size_t, zeros_t), (ev_p, size_p, zeros_p) = self._flat
        nt, npart = self.n_tool, self.n_part
        buf_t = np.empty(size_t)
        buf_p = np.empty(size_p)
        ev_t(self._joint_vector(q_t, nt, zeros_t, "q_tool"),
             self._joint_vector(qd_t, nt, zeros_t, "qd_tool"),
             self._joint_vector(qdd_t, nt, zeros_t, "qdd_tool"), buf_t)
        ev_p(self._joint_vector(q_p, npart, zeros_p, "q_part"),
             self._joint_vector(qd_p, npart, zeros_p, "qd_part"),
             self._joint_vector(qdd_p, npart, zeros_p, "qdd_part"), buf_p)
        out = np.empty((1, self._out_size))
        self._kernels[0](buf_t, buf_p, nt, npart, self._base_rot, self._base_pos, out)
        return self._first(self._state_from_rows(out))

    # ---------------------------------------------------------------- flat rows (nodes)
    def new_row(self) -> FloatArray:
        """A buffer for :meth:`evaluate_into`: one flat row of all relative quantities."""
        return np.zeros(self._out_size)

    def row_index(self, field: str) -> np.ndarray:
        """Where ``field`` of :class:`CooperationState` sits in a row, in the field's shape.

        ``row[cooperation.row_index("twist")]`` is the relative twist (6,),
        ``row[row_index("pose")]`` the 4x4 pose, and so on for every field.
        """
        if not self._row_indices:
            positions = np.arange(self._out_size, dtype=np.float64)[None, :]
            state = self._state_from_rows(positions)
            self._row_indices = {f: getattr(state, f)[0].astype(np.intp) for f in _STATE_FIELDS}
        return self._row_indices[field]

    def evaluate_into(self, q_tool: FloatArray, qd_tool: FloatArray, qdd_tool: FloatArray,
                      q_part: FloatArray, qd_part: FloatArray, qdd_part: FloatArray,
                      row: FloatArray) -> None:
        """:meth:`evaluate` written into ``row`` (from :meth:`new_row`; see :meth:`row_index`).

        For callers that evaluate at a high rate (the cooperation node): the inputs are
        float64 arrays of the robots' joint counts, not validated; nothing is allocated on
        the compiled path.
        """
        if not self._prepared:
            self.prepare()
        if self._flat is None:
            st = self.evaluate(q_tool, qd_tool, qdd_tool, q_part, qd_part, qdd_part)
            for field in _STATE_FIELDS:
                row[self.row_index(field)] = getattr(st, field)
            return
        (ev_t, size_t, _), (ev_p, size_p, _) = self._flat
        if self._row_buffers is None:
            self._row_buffers = (np.empty(size_t), np.empty(size_p))
        buf_t, buf_p = self._row_buffers
        ev_t(q_tool, qd_tool, qdd_tool, buf_t)
        ev_p(q_part, qd_part, qdd_part, buf_p)
        self._kernels[0](buf_t, buf_p, self.n_tool, self.n_part, self._base_rot,
                         self._base_pos, row.reshape(1, -1))

    @property
    def _out_size(self) -> int:
        return 28 + 12 * (self.n_joints + 1)

    def _state_from_rows(self, out: FloatArray) -> CooperationState:
        """The kernel's output rows (N, 16 + 12 (n + 1) + 12) as a batch state (views)."""
        n = self.n_joints
        nb = out.shape[0]
        res = out[:, 16:16 + 12 * (n + 1)].reshape(nb, 2, 6, n + 1)
        vecs = out[:, 16 + 12 * (n + 1):].reshape(nb, 4, 3)
        first = np.concatenate((vecs[:, 1], res[:, 0, 3:, n]), axis=1)
        return CooperationState(pose=out[:, :16].reshape(nb, 4, 4), twist=res[:, 0, :, n],
                                twist_part=vecs[:, 2:].reshape(nb, 6), accel=res[:, 1, :, n],
                                jacobian=res[:, 0, :, :n], jacobian_dot=res[:, 1, :, :n],
                                twist_first_term=first)

    @staticmethod
    def _first(batch: CooperationState) -> CooperationState:
        """State 0 of a batch state."""
        return CooperationState(*(getattr(batch, f)[0] for f in _STATE_FIELDS))

    def _combine_compiled(self, tool_state: Any, part_state: Any) -> CooperationState:
        """:meth:`combine` through the compiled kernel (:mod:`.cooperation_kernel`)."""
        if self._kernels is None:
            self.prepare()
        out = np.empty((1, self._out_size))
        fields = ("pose", "twist", "accel", "jacobian", "jacobian_dot")
        self._kernels[1](*(np.asarray(getattr(tool_state, f), dtype=float)[None]
                           for f in fields),
                         *(np.asarray(getattr(part_state, f), dtype=float)[None]
                           for f in fields),
                         self._base_rot, self._base_pos, out)
        return self._first(self._state_from_rows(out))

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
        if not self._prepared:
            self.prepare()
        bt = self.tool_robot.kinematics_batch(q_tool, _zeros_like(qd_tool, q_tool),
                                              _zeros_like(qdd_tool, q_tool))
        bs = self.part_robot.kinematics_batch(q_part, _zeros_like(qd_part, q_part),
                                              _zeros_like(qdd_part, q_part))
        return self.combine_batch(bt, bs)

    def combine_batch(self, tool_batch: Any, part_batch: Any,
                      chunk: int = BATCH_CHUNK) -> CooperationState:
        """:meth:`combine` over N states (fields with a leading N axis).

        Same method as :meth:`combine`, vectorised over the states with (N, 3, 3)
        rotations and skew matrices, ``chunk`` states at a time (so the work arrays stay
        in the processor's cache). ``twist``, ``accel``, ``jacobian`` and ``jacobian_dot``
        are views into one result array.
        """
        fields = ("pose", "twist", "accel", "jacobian", "jacobian_dot")
        tool = [np.asarray(getattr(tool_batch, f), dtype=float) for f in fields]
        part = [np.asarray(getattr(part_batch, f), dtype=float) for f in fields]
        nb = tool[0].shape[0]
        if part[0].shape[0] != nb:
            raise ValueError(f"combine_batch: {nb} tool states but {part[0].shape[0]} part states")
        n = self.n_joints
        res = np.empty((nb, 2, 6, n + 1))
        pose = np.empty((nb, 4, 4))
        pose[:, 3, :3] = 0.0
        pose[:, 3, 3] = 1.0
        vecs = np.empty((nb, 4, 3))          # rows: S p_TS, R_S^T dv, twist_part lin, ang
        if self.backend == "numba":
            if self._kernels is None:
                self.prepare()
            out = np.empty((nb, self._out_size))
            self._kernels[1](*tool, *part, self._base_rot, self._base_pos, out)
            return self._state_from_rows(out)
        for start in range(0, nb if self.backend == "numpy" else 0, max(1, int(chunk))):
            sl = slice(start, min(nb, start + chunk))
            self._combine_chunk([x[sl] for x in tool], [x[sl] for x in part], res[sl],
                                pose[sl], vecs[sl])
        return CooperationState(
            pose=pose, twist=res[:, 0, :, n], twist_part=vecs[:, 2:].reshape(nb, 6),
            accel=res[:, 1, :, n], jacobian=res[:, 0, :, :n], jacobian_dot=res[:, 1, :, :n],
            twist_first_term=np.concatenate((vecs[:, 1], res[:, 0, 3:, n]), axis=1))

    def _combine_chunk(self, tool: list[FloatArray], part: list[FloatArray], res: FloatArray,
                       pose: FloatArray, vecs: FloatArray) -> None:
        """One chunk of :meth:`combine_batch`.

        ``tool``/``part``: the chunk's pose, twist, accel, jacobian, jacobian_dot arrays.
        Writes ``res`` (N, 2, 6, n+1): half 0 = ``[J | twist]``, half 1 = ``[J_dot | accel]``
        in {S}; ``pose`` (N, 4, 4) rotation and translation; ``vecs`` (N, 4, 3): S p_TS,
        R_S^T (v_T - v_S), twist_part linear, angular.

        Work array ``w`` (N, 2, 6, k), k = 1 + n, in the part robot's base: half 0
        ``X = [J_T, -J_S, V_T - V_S]``, half 1 ``[Jdot_T, -Jdot_S, A_T - A_S]``, rows
        linear then angular; the part's columns (-J_S and the twist) get the shift terms.
        """
        nt, n = self.n_tool, self.n_joints
        k = 1 + n
        pose_t, tw_t, ac_t, jac_t, jd_t = tool
        pose_s, tw_s, ac_s, jac_s, jd_s = part
        nb = pose_t.shape[0]
        rot_t = pose_t[:, :3, :3]
        p_t = pose_t[:, :3, 3]
        if not self._base_identity:
            rb = self._base_rot
            rot_t = rb @ rot_t
            p_t = p_t @ rb.T + self._base_pos
            tw_t = (tw_t.reshape(nb, 2, 3) @ rb.T).reshape(nb, 6)
            ac_t = (ac_t.reshape(nb, 2, 3) @ rb.T).reshape(nb, 6)
            jac_t = (rb @ jac_t.reshape(nb, 2, 3, nt)).reshape(nb, 6, nt)
            jd_t = (rb @ jd_t.reshape(nb, 2, 3, nt)).reshape(nb, 6, nt)
        rot_s_t = np.swapaxes(pose_s[:, :3, :3], 1, 2)
        w = np.empty((nb, 2, 6, k))
        w[:, 0, :, :nt] = jac_t
        w[:, 1, :, :nt] = jd_t
        np.negative(jac_s, out=w[:, 0, :, nt:n])
        np.negative(jd_s, out=w[:, 1, :, nt:n])
        np.subtract(tw_t, tw_s, out=w[:, 0, :, n])
        np.subtract(ac_t, ac_s, out=w[:, 1, :, n])
        # angular rows of the part's columns: [Jw_S, w_S] and their derivatives
        s_ang = np.empty((nb, 2, 3, k - nt))
        s_ang[:, 0, :, :-1] = jac_s[:, 3:]
        s_ang[:, 1, :, :-1] = jd_s[:, 3:]
        s_ang[:, 0, :, -1] = tw_s[:, 3:]
        s_ang[:, 1, :, -1] = ac_s[:, 3:]
        d = p_t - pose_s[:, :3, 3]
        dv = w[:, 0, :3, n].copy()
        # -P(d) S adds {d x} S_ang to the linear rows of the part's columns
        w[:, :, :3, nt:] += skew(d)[:, None] @ s_ang
        # -Pdot S adds {dv x} S_ang on the derivative half
        w[:, 1, :3, nt:] += skew(dv) @ s_ang[:, 0]
        # d/dt (R_S^T X) = R_S^T (Xdot - {w_S x} X), per 3-row block
        sk_ws = skew(tw_s[:, 3:])[:, None]
        w[:, 1].reshape(nb, 2, 3, k)[...] -= sk_ws @ w[:, 0].reshape(nb, 2, 3, k)
        np.matmul(rot_s_t[:, None], w.reshape(nb, 4, 3, k), out=res.reshape(nb, 4, 3, k))
        np.matmul(rot_s_t, rot_t, out=pose[:, :3, :3])
        vecs[:, :2] = np.swapaxes(rot_s_t @ np.stack((d, dv), axis=2), 1, 2)
        pose[:, :3, 3] = vecs[:, 0]
        # the part seen from the tool, in {T} (eqs. 54-62): R_T^T [w_T x d - dv; -dw]
        world = np.empty((nb, 3, 2))
        world[:, :, 0] = np.cross(tw_t[:, 3:], d) - dv
        np.subtract(tw_s[:, 3:], tw_t[:, 3:], out=world[:, :, 1])
        vecs[:, 2:] = np.swapaxes(np.swapaxes(rot_t, 1, 2) @ world, 1, 2)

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
