"""The evaluator of a robot pair: :class:`Cooperation`, the relative algebra compiled.

:func:`~coop_kinematics.cooperation.relative.relative_motion` is traced once per pair of
robot layouts into a program whose inputs are the two robots' tip rows (their generated
evaluators' output rows, each in its own base) and the base transform (12 numbers: the tool
base's rotation, row-major, and position in the part base). The program is emitted and
compiled like a robot frame's (:mod:`coop_kinematics.kinematics.emit`,
:mod:`coop_kinematics.kinematics.cache`): one scalar function filling one relative row, one
batch loop over N rows. The reference runs the same function over floats.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from coop_kinematics.cooperation.relative import RELATIVE_FIELDS, TipMotion, relative_motion
from coop_kinematics.cooperation.state import CooperationState, FloatArray, SymbolicCooperation
from coop_kinematics.jit import default_use_numba
from coop_kinematics.kinematics.algebra import FLOATS, SympyAlgebra, Tracer
from coop_kinematics.kinematics.cache import Kernel, compile_program
from coop_kinematics.kinematics.evaluator import Evaluator, evaluator_for
from coop_kinematics.kinematics.layout import Layout, RowPool
from coop_kinematics.kinematics.method import KinematicsMethod, check_method
from coop_kinematics.kinematics.trace import Argument, Program, trace
from coop_kinematics.model.robot import RobotModel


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


def _model_of(robot: Any) -> RobotModel:
    model = getattr(robot, "model", robot)
    if not isinstance(model, RobotModel):
        raise TypeError(f"expected a Robot or RobotModel, got {type(robot).__name__}")
    return model


def _base_motion(base: Any) -> tuple[list, list]:
    """The 12 base-transform scalars (rotation row-major, then position) as matrix, vector."""
    return [list(base[0:3]), list(base[3:6]), list(base[6:9])], list(base[9:12])


def trace_relative(tool_layout: Layout, part_layout: Layout, n_tool: int, n_part: int
                   ) -> Program:
    """The program of :func:`relative_motion` for two robots' tip-row layouts."""
    arguments = (Argument("tool", "a", tool_layout.size), Argument("part", "b", part_layout.size),
                 Argument("base", "g", 12, per_state=False))

    def algorithm(tr: Tracer, inputs: dict[str, list[str]]) -> dict[str, list]:
        rotation, position = _base_motion(inputs["base"])
        return relative_motion(tr, TipMotion.from_row(inputs["tool"], tool_layout),
                               TipMotion.from_row(inputs["part"], part_layout),
                               rotation, position)

    return trace(f"cooperation of {n_tool} and {n_part} joints", arguments, None, algorithm)


_KERNELS: dict[tuple, tuple[Program, Kernel]] = {}
_KERNEL_LOCK = threading.Lock()


def _relative_kernel(tool: Evaluator, part: Evaluator, use_numba: bool) -> tuple[Program, Kernel]:
    key = (tool.layout, part.layout, tool.n_joints, part.n_joints, use_numba)
    with _KERNEL_LOCK:
        found = _KERNELS.get(key)
        if found is None:
            program = trace_relative(tool.layout, part.layout, tool.n_joints, part.n_joints)
            found = _KERNELS[key] = (program, compile_program(program, use_numba))
        return found


class Cooperation:
    """Relative kinematics of a tool robot and a part (workpiece) robot.

    Args:
        tool_robot: carries {T} at its tip; part_robot: carries {S} at its tip; each a
            :class:`coop_kinematics.Robot` (or its :class:`RobotModel`).
        tool_base, part_base: 4x4 poses of each robot's base frame in the common world
            frame (identity: the papers' common frame {0}, seed 001).
        use_numba: the backend of the generated code (robots' evaluators and the relative
            kernel): True (numba), False (plain Python / numpy); None = the process
            default (:func:`~coop_kinematics.jit.default_use_numba`: numba when
            installed and ``COOP_KINEMATICS_NO_NUMBA`` is unset). ``backend`` says which.

    Everything is built here (both tips' evaluators, the relative kernel: generated once
    per pair of joint counts, compiled code from the disk cache), so the first evaluation
    is not slower than the others.

    Example (the papers' pair, the 3TR tool robot and the 2R part robot, at rest):
        >>> from coop_kinematics import load_robot
        >>> coop = Cooperation(load_robot("3tr"), load_robot("2r"))
        >>> rel = coop.evaluate([0.1, 0.2, 0.0, 0.3], None, None, [0.2, -0.1], None, None)
        >>> rel.jacobian.shape, float(np.abs(rel.twist).max())
        ((6, 6), 0.0)
    """

    def __init__(self, tool_robot: Any, part_robot: Any,
                 tool_base: ArrayLike | None = None,
                 part_base: ArrayLike | None = None,
                 use_numba: bool | None = None) -> None:
        self.tool_robot = tool_robot
        self.part_robot = part_robot
        self._tool_model = _model_of(tool_robot)
        self._part_model = _model_of(part_robot)
        self.tool_base = _as_pose(tool_base, "tool_base")
        self.part_base = _as_pose(part_base, "part_base")
        self.n_tool = self._tool_model.n_joints
        self.n_part = self._part_model.n_joints
        # The tool's base expressed in the part's base {P}: every computation runs in
        # {P} (a fixed frame), the results are frame-invariant relative quantities.
        rel = np.linalg.inv(self.part_base) @ self.tool_base
        self._base = np.concatenate((rel[:3, :3].ravel(), rel[:3, 3]))
        backend = default_use_numba() if use_numba is None else bool(use_numba)
        self._tool_ev = evaluator_for(self._tool_model, None, use_numba=backend)
        self._part_ev = evaluator_for(self._part_model, None, use_numba=backend)
        program, self._kernel = _relative_kernel(self._tool_ev, self._part_ev, backend)
        self.backend = self._kernel.backend
        self.relative_layout: Layout = program.layout
        self.n_operations = len(program.lines)
        self._tool_row = self._tool_ev.new_row()
        self._part_row = self._part_ev.new_row()
        self.batch_memory = RowPool()  # rows of returned batches, reused once dropped

    @property
    def n_joints(self) -> int:
        """Columns of the relative Jacobian: tool joints, then part joints."""
        return self.n_tool + self.n_part

    # ---------------------------------------------------------------- rows (nodes)
    def new_relative_row(self) -> FloatArray:
        """A zeroed relative row (``relative_layout``: field -> (offset, shape))."""
        return np.zeros(self.relative_layout.size)

    def combine_into(self, tool_row: FloatArray, part_row: FloatArray,
                     out_row: FloatArray) -> None:
        """The relative row from the two robots' tip rows (each robot's ``evaluator()`` row,
        in its own base): no validation, no allocation on the compiled path.

        Example:
            >>> from coop_kinematics import load_robot
            >>> tool, part = load_robot("3tr"), load_robot("2r")
            >>> coop = Cooperation(tool, part)
            >>> out = coop.new_relative_row()
            >>> coop.combine_into(tool.kinematics([0.1, 0, 0, 0]).row,
            ...                   part.kinematics([0, 0]).row, out)
            >>> out[coop.relative_layout.indices("pose")][:3, 3].round(2).tolist()
            [0.48, 0.43, 0.3]
        """
        self._kernel.into(tool_row, part_row, self._base, out_row)

    def evaluate_into(self, q_tool: FloatArray, qd_tool: FloatArray, qdd_tool: FloatArray,
                      q_part: FloatArray, qd_part: FloatArray, qdd_part: FloatArray,
                      row: FloatArray) -> None:
        """:meth:`evaluate` written into ``row`` (from :meth:`new_relative_row`): both tips'
        evaluators into rows kept here, then :meth:`combine_into`. Inputs are float64
        arrays of the robots' joint counts, not validated (for callers at a high rate)."""
        self._tool_ev.evaluate_into(q_tool, qd_tool, qdd_tool, self._tool_row)
        self._part_ev.evaluate_into(q_part, qd_part, qdd_part, self._part_row)
        self._kernel.into(self._tool_row, self._part_row, self._base, row)

    # ---------------------------------------------------------------- one state
    def evaluate(self, q_tool: ArrayLike, qd_tool: ArrayLike | None,
                 qdd_tool: ArrayLike | None, q_part: ArrayLike,
                 qd_part: ArrayLike | None, qdd_part: ArrayLike | None,
                 method: KinematicsMethod = "fast") -> CooperationState:
        """Relative pose, twists, acceleration and Jacobians at one instant.

        Inputs: each robot's joint positions, velocities and accelerations in its
        model's joint order (``None`` velocity/acceleration = zeros). ``method``:
        ``"fast"`` (generated code) or ``"reference"`` (robots' reference sweeps and the
        relative algebra in plain floats). Output: a :class:`CooperationState` (eqs. 49-62
        and the derived quantities of :mod:`coop_kinematics.cooperation.relative`).

        Example (only the part robot's q6 turns: the tool's origin seen from the part moves
        and turns about the part's z axis at -qd6):
            >>> from coop_kinematics import load_robot
            >>> coop = Cooperation(load_robot("3tr"), load_robot("2r"))
            >>> rel = coop.evaluate([0, 0, 0, 0], None, None, [0, 0], [0.0, 1.0], None)
            >>> rel.twist[3:].round(12).tolist()
            [0.0, 0.0, -1.0]
        """
        if method == "fast":
            tool = self._tool_ev.state(q_tool, qd_tool, qdd_tool)
            part = self._part_ev.state(q_part, qd_part, qdd_part)
            return self._combine_rows(tool.row, part.row)
        check_method(method)
        from coop_kinematics.kinematics.reference import frame_kinematics

        return self.combine(frame_kinematics(self._tool_model, q_tool, qd_tool, qdd_tool),
                            frame_kinematics(self._part_model, q_part, qd_part, qdd_part),
                            method="reference")

    def combine(self, tool_state: Any, part_state: Any, method: KinematicsMethod = "fast"
                ) -> CooperationState:
        """The relative quantities from each robot's tip state (a KinematicState, or anything
        with ``pose``, ``twist``, ``accel``, ``jacobian``, ``jacobian_dot`` in its base).

        Use this when the per-robot states are already at hand. ``method`` as for
        :meth:`evaluate`.
        """
        tool_row = self._row_of(tool_state, self._tool_ev)
        part_row = self._row_of(part_state, self._part_ev)
        if method == "fast":
            return self._combine_rows(tool_row, part_row)
        check_method(method)
        rotation, position = _base_motion(self._base.tolist())
        outputs = relative_motion(
            FLOATS, TipMotion.from_row(tool_row.tolist(), self._tool_ev.layout),
            TipMotion.from_row(part_row.tolist(), self._part_ev.layout), rotation, position)
        layout, flat = Layout.flatten(outputs)
        return CooperationState.of_row(np.array(flat, dtype=float), layout)

    def _combine_rows(self, tool_row: FloatArray, part_row: FloatArray) -> CooperationState:
        out = np.empty(self.relative_layout.size)
        self._kernel.into(tool_row, part_row, self._base, out)
        return CooperationState.of_row(out, self.relative_layout)

    @staticmethod
    def _row_of(state: Any, evaluator: Evaluator) -> FloatArray:
        """A state's tip row in the evaluator's layout (its own row when it has one)."""
        row = getattr(state, "row", None)
        if (isinstance(row, np.ndarray) and getattr(state, "layout", None) == evaluator.layout
                and row.dtype == np.float64 and row.flags.c_contiguous):
            return row
        out = evaluator.new_row()
        for name in ("pose", "twist", "accel", "jacobian", "jacobian_dot"):
            evaluator.layout.view(out, name)[...] = np.asarray(getattr(state, name), float)
        return out

    # ------------------------------------------------------------------- batch
    def evaluate_batch(self, q_tool: ArrayLike, qd_tool: ArrayLike | None,
                       qdd_tool: ArrayLike | None, q_part: ArrayLike,
                       qd_part: ArrayLike | None, qdd_part: ArrayLike | None
                       ) -> CooperationState:
        """:meth:`evaluate` over N paired states.

        Inputs: (N, n_tool) and (N, n_part) arrays (``None`` = zeros). Output: a
        :class:`CooperationState` whose fields have a leading N axis (views of one
        (N, size) array).
        """
        q_tool = np.asarray(q_tool, dtype=float)
        q_part = np.asarray(q_part, dtype=float)
        if q_tool.ndim != 2 or q_part.ndim != 2 or q_tool.shape[0] != q_part.shape[0]:
            raise ValueError("evaluate_batch: q_tool (N, n_tool) and q_part (N, n_part) "
                             f"must share N, got {q_tool.shape} and {q_part.shape}")
        tool = self._tool_ev.batch(q_tool, qd_tool, qdd_tool)
        part = self._part_ev.batch(q_part, qd_part, qdd_part)
        return self.combine_batch(tool.rows, part.rows)

    def combine_batch(self, tool_rows: Any, part_rows: Any,
                      out: FloatArray | None = None) -> CooperationState:
        """:meth:`combine_into` over N states: (N, size) tip rows of each robot (or their
        KinematicStateBatch); ``out``: an (N, relative size) float64 array to fill instead
        of new memory. Returns the fields as (N, ...) views of the result."""
        tool = np.ascontiguousarray(getattr(tool_rows, "rows", tool_rows), dtype=float)
        part = np.ascontiguousarray(getattr(part_rows, "rows", part_rows), dtype=float)
        n_states = tool.shape[0]
        if part.shape[0] != n_states:
            raise ValueError(f"combine_batch: {n_states} tool states but {part.shape[0]} "
                             "part states")
        for rows, ev, who in ((tool, self._tool_ev, "tool"), (part, self._part_ev, "part")):
            if rows.shape != (n_states, ev.size):
                raise ValueError(f"combine_batch: {who} rows must have shape (N, {ev.size}), "
                                 f"got {rows.shape}")
        shape = (n_states, self.relative_layout.size)
        if out is None:
            out = self.batch_memory.take(shape)
        elif not (isinstance(out, np.ndarray) and out.shape == shape
                  and out.dtype == np.float64 and out.flags.c_contiguous
                  and out.flags.writeable):
            raise ValueError(f"out must be a writable C-contiguous float64 array of shape "
                             f"{shape}")
        self._kernel.batch_into(tool, part, self._base, out)
        return CooperationState.of_rows(out, self.relative_layout)

    # ---------------------------------------------------------------- symbolic
    def symbolic(self) -> SymbolicCooperation:
        """The same quantities as sympy expressions of both robots' joint symbols.

        :func:`relative_motion` over sympy, from both robots' tip closed forms
        (``robot.symbolic()``); base poses enter as exact matrices when they are identity,
        as floats otherwise. Not simplified.
        """
        import sympy as sp

        from coop_kinematics.kinematics.symbolic import symbolic_kinematics

        st = symbolic_kinematics(self._tool_model)
        ss = symbolic_kinematics(self._part_model)

        def tip(sym: Any) -> TipMotion:
            return TipMotion.from_fields(sym.pose.tolist(), list(sym.twist), list(sym.accel),
                                         sym.jacobian.tolist(), sym.jacobian_dot.tolist())

        rel = np.linalg.inv(self.part_base) @ self.tool_base
        if np.array_equal(rel, np.eye(4)):
            base = sp.eye(4)
        else:
            base = sp.Matrix(rel.tolist())
        rotation = [[base[r, c] for c in range(3)] for r in range(3)]
        position = [base[r, 3] for r in range(3)]
        outputs = relative_motion(SympyAlgebra(), tip(st), tip(ss), rotation, position)
        fields = {name: sp.Matrix(outputs[name]) for name in RELATIVE_FIELDS}
        return SymbolicCooperation(
            **fields,
            q_tool=tuple(st.q), qd_tool=tuple(st.qd), qdd_tool=tuple(st.qdd),
            q_part=tuple(ss.q), qd_part=tuple(ss.qd), qdd_part=tuple(ss.qdd),
            lengths={**st.lengths, **ss.lengths},
        )
