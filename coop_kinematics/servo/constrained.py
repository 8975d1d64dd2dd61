"""One constrained solve per period: every limit and every collision damper as a constraint.

ROS-free. The unknown is the joint-velocity vector ``qd`` (n = n_tool + n_part, tool first).
Every period holds

    lo_i <= qd_i <= hi_i        position (eq. L1), velocity and acceleration bounds   (eq. C1)
    A qd >= b                   collision dampers (Faverjon and Tournassoud 1987)      (eq. C2)

``lo``/``hi`` intersect the braking bounds of eq. L1 (:mod:`coop_kinematics.servo.limits`,
which include the velocity limit) with ``|qd_i - qd_prev,i| <= a_i dt``; the rows ``A, b`` come
from a :class:`CollisionSource` (one row per pair closer than its influence distance).

**Task scaling.** The damped solve of eqs. S2-S3 gives ``qd_t`` with ``J qd_t = v_f``, the
damped twist (``v_f = v`` outside the singular region, where every ``lambda_i = 0``). Every
joint velocity that produces ``s v_f`` is ``qd = s qd_t + N z`` with ``N = D V_perp`` (the
right singular vectors of ``J D`` beyond its rank, scaled by eq. S1's ``D``: ``J N = 0``), so
in these coordinates the task holds exactly and only ``s`` and ``z`` are free:

    stage 1:  s* = max s  over (s, z)  s.t. eqs. C1-C2 at qd = s qd_t + N z, 0 <= s <= 1   (eq. C3)
    stage 2:  z* = argmin |z - z_0|^2  s.t. eqs. C1-C2 at qd = s* qd_t + N z                (eq. C4)

with ``z_0 = N^T qd_0`` the null-space pull of eq. S4 (``z_0 = 0`` without it). Eq. C4 is
eqs. S4-S5 as a constrained problem: in the scaled coordinates ``y = D^-1 qd`` it is the
solution closest to ``y_0 = D qd_0`` among those with ``J qd = s* v_f``, which is exactly
``qd_t + qd_null`` of eq. S5 where no constraint is active. ``s*`` is the largest fraction of
the commanded (damped) twist that every limit allows (task scaling: Flacco, De Luca and Khatib,
"Control of redundant robots under hard joint constraints: saturation in the null space",
IEEE T-RO 31(3), 2015); the direction of the relative motion never changes, and a redundant
pair keeps ``s* = 1`` whenever some ``z`` satisfies every constraint (its spare joints carry
the task). The solver runs only as far as needed:

1. ``qd_t + qd_null`` (eqs. S2, S5) satisfies eqs. C1-C2: that is the output, no solver call;
2. no null space (``k = n - rank = 0``, e.g. the 6-joint seed pair): ``s*`` by a ratio test;
3. else eq. C4 at ``s = 1`` (a QP); only if it is infeasible, eq. C3 (an LP), then eq. C4 at
   ``s*`` (if that QP fails because ``s*`` is exact only to the LP's tolerance, at ``s*``
   less 1e-9, then 1e-6; failing those, stage 1's own ``z`` is used);
4. no ``s`` in [0, 1] is feasible (a damper or the acceleration limit forbids even ``s = 0``):
   the task is dropped for the period and the output is the motion closest to the
   decelerating stop ``ramp(qd_prev, 0)`` within eqs. C1-C2 (``safe_stop``); if none exists,
   the same without the acceleration bound (``acceleration_override``: the dampers and the
   position bounds win over the acceleration limit); if none again, the decelerating stop
   itself, clipped into the position bounds (``stop``). Any solver failure also ends in
   ``stop``. Each is counted by the controller.

The QP and LP are solved by DAQP (Arnström, Bemporad and Axehill, "A dual active-set solver
for embedded quadratic programming using recursive LDL^T updates", IEEE TAC 67(8), 2022; the
``daqp`` package), each in a ``daqp.Model`` set up once with room for ``capacity`` damper rows
(unused rows are zero with infinite bounds; the capacity doubles if a period brings more) and
warm-started from the previous period's active set. Why DAQP: docs/ros-interface-servo.md,
"The constrained solve".
"""

from __future__ import annotations

import enum
import math
from collections import Counter
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import daqp
import numpy as np
from numpy.typing import NDArray

from coop_kinematics.jit import compiled
from coop_kinematics.servo.limits import MotionBounds, stop_within

__all__ = [
    "CollisionSource",
    "ConstrainedSolution",
    "ConstrainedSolver",
    "DamperRows",
    "SolvePath",
    "no_dampers",
]

FloatArray = NDArray[np.float64]

INFINITY = 1e30  # DAQP's "no bound"
FEASIBILITY_TOLERANCE = 1e-10  # m/s or rad/s: DAQP's primal tolerance, and "active" below it
SCALE_BACK_OFF = (1e-9, 1e-6)  # stage 2 again at s* less these when it failed at s*
_OPTIMAL = (1, 2)  # DAQP exit flags: optimal, soft optimal
_INFEASIBLE = -1


@runtime_checkable
class DamperRows(Protocol):
    """What a collision source returns for one period (docs: collision-contract).

    ``A`` (m, n) and ``b`` (m,): the velocity dampers ``A qd >= b`` (eq. C2); ``distance``
    (m,) their pairs' distances, ``pairs`` their body names; ``min_distance`` over every
    checked pair (inf if none) and ``closest_pair`` (None if none).
    """

    A: FloatArray
    b: FloatArray
    distance: FloatArray
    pairs: tuple[tuple[str, str], ...]
    min_distance: float
    closest_pair: tuple[str, str] | None


@runtime_checkable
class CollisionSource(Protocol):
    """Anything that gives the damper rows at the joint positions of both robots (e.g.
    ``coop_kinematics.collision.CollisionScene``), with the damper's distances ``d_i``
    (``influence_distance``), ``d_s`` (``safety_distance``), m, and gain ``xi`` (m/s)."""

    influence_distance: float
    safety_distance: float
    gain: float

    def damper_rows(self, q_tool: FloatArray, q_part: FloatArray) -> DamperRows:
        """The damper rows at these positions."""
        ...


@dataclass(frozen=True, slots=True)
class _NoDampers:
    A: FloatArray
    b: FloatArray
    distance: FloatArray
    pairs: tuple[tuple[str, str], ...] = ()
    min_distance: float = math.inf
    closest_pair: tuple[str, str] | None = None


def no_dampers(n_joints: int) -> DamperRows:
    """Zero damper rows for ``n_joints`` joints (no collision source)."""
    return _NoDampers(np.zeros((0, n_joints)), np.zeros(0), np.zeros(0))


class SolvePath(enum.StrEnum):
    """Which branch of the module docstring gave the output."""

    DIRECT = "direct"  # 1: the damped solve plus the null-space pull, no constraint active
    SCALED = "scaled"  # 2 or 3: task scaling (s* may still be 1 with active constraints)
    SAFE_STOP = "safe_stop"  # 4: no s feasible; the safe motion closest to the stop
    ACCELERATION_OVERRIDE = "acceleration_override"  # 4, without the acceleration bound
    STOP = "stop"  # 4, or a solver failure: the decelerating stop


@dataclass(frozen=True, slots=True)
class ConstrainedSolution:
    """The output of one solve: ``qd``, the task scale ``s`` (0 when the task was dropped),
    the ``path``, the number of active constraints (bound sides and damper rows within
    ``FEASIBILITY_TOLERANCE``), whether a position bound (eq. L1's braking bound, tighter
    than the velocity and acceleration bounds) and whether a damper row is among them, and
    whether a solver failed."""

    qd: FloatArray
    task_scale: float
    path: SolvePath
    active_constraints: int
    position_bound_active: bool
    damper_active: bool
    solver_failed: bool = False


@compiled
def task_rows_into(null_basis, qd_task, a, m, lp_rows, qp_rows, task_rows
                   ):  # pragma: no cover - numba or plain
    """The rows of eqs. C3-C4: ``G = [I; A]`` (n + m rows) applied to ``N`` and ``qd_t``.

    ``qp_rows[:, :n] = G N`` (columns beyond ``k`` zero), ``task_rows = G qd_t``,
    ``lp_rows = [G qd_t | G N]`` (s first); rows past ``n + m`` are left as they are (zero).
    """
    n, k = null_basis.shape
    for i in range(n + m):
        acc_t = 0.0
        if i < n:
            acc_t = qd_task[i]
        else:
            for c in range(n):
                acc_t += a[i - n, c] * qd_task[c]
        task_rows[i] = acc_t
        lp_rows[i, 0] = acc_t
        for j in range(n):
            acc = 0.0
            if j < k:
                if i < n:
                    acc = null_basis[i, j]
                else:
                    for c in range(n):
                        acc += a[i - n, c] * null_basis[c, j]
            qp_rows[i, j] = acc
            lp_rows[i, j + 1] = acc


@compiled
def largest_violation(qd, lo, hi, a, b, m):  # pragma: no cover - numba or plain
    """How far ``qd`` is outside ``lo <= qd <= hi`` and ``A qd >= b`` (0 inside)."""
    worst = 0.0
    for i in range(qd.size):
        worst = max(worst, lo[i] - qd[i], qd[i] - hi[i])
    for r in range(m):
        acc = 0.0
        for c in range(qd.size):
            acc += a[r, c] * qd[c]
        worst = max(worst, b[r] - acc)
    return worst


@compiled
def scale_range(task_rows, lo, hi, rows):  # pragma: no cover - numba or plain
    """``(s_low, s_high)``: the s in [0, 1] with ``lo_i <= s task_rows_i <= hi_i`` for the
    first ``rows`` rows (eq. C3 without a null space; empty when ``s_low > s_high``)."""
    s_low, s_high = 0.0, 1.0
    for i in range(rows):
        c = task_rows[i]
        if c > 0.0:
            s_high = min(s_high, hi[i] / c)
            s_low = max(s_low, lo[i] / c)
        elif c < 0.0:
            s_high = min(s_high, lo[i] / c)
            s_low = max(s_low, hi[i] / c)
        elif lo[i] > 0.0 or hi[i] < 0.0:
            return 1.0, 0.0
    return s_low, s_high


@compiled
def clip_and_count(qd, lo, hi, position_low, position_high, a, b, m, tolerance
                   ):  # pragma: no cover - numba or plain
    """Clip ``qd`` into ``[lo, hi]`` in place (rounding of the solver); return ``(active
    sides and rows, a position bound active, a damper row active)`` at the clipped ``qd``."""
    count = 0
    position = False
    for i in range(qd.size):
        qd[i] = min(max(qd[i], lo[i]), hi[i])
        if qd[i] >= hi[i] - tolerance:
            count += 1
            position = position or position_high[i]
        if qd[i] <= lo[i] + tolerance:
            count += 1
            position = position or position_low[i]
    damper = False
    for r in range(m):
        acc = 0.0
        for c in range(qd.size):
            acc += a[r, c] * qd[c]
        if acc - b[r] <= tolerance:
            count += 1
            damper = True
    return count, position, damper


def _model(hessian: FloatArray, cost: FloatArray, rows: FloatArray, upper: FloatArray,
           lower: FloatArray) -> daqp.Model:
    model = daqp.Model()
    model.settings = {"primal_tol": FEASIBILITY_TOLERANCE}
    flag, _ = model.setup(hessian, cost, rows, upper, lower)
    if flag < 0:
        raise RuntimeError(f"DAQP setup failed (exit flag {flag})")
    return model


class ConstrainedSolver:
    """The solves of the module docstring for ``n_joints`` joints, with preallocated rows
    and DAQP models (``capacity`` damper rows to start with)."""

    def __init__(self, n_joints: int, capacity: int = 32) -> None:
        self.n = int(n_joints)
        self.branches: Counter[str] = Counter()  # how often each branch ran (tests, warm-up)
        self.capacity = 0
        self._allocate(max(1, int(capacity)))

    def _allocate(self, capacity: int) -> None:
        n, rows = self.n, self.n + capacity
        self.capacity = capacity
        self.qp_rows = np.zeros((rows, n))
        self.lp_rows = np.zeros((rows, n + 1))
        self.task_rows = np.zeros(rows)
        self.row_lo = np.full(rows, -INFINITY)  # eq. C1-C2 bounds on G qd
        self.row_hi = np.full(rows, INFINITY)
        self.qp_lo = np.full(rows, -INFINITY)
        self.qp_hi = np.full(rows, INFINITY)
        self.lp_lo = np.concatenate(([0.0], np.full(n, -INFINITY), self.row_lo))
        self.lp_hi = np.concatenate(([1.0], np.full(n, INFINITY), self.row_hi))
        self.qp_cost = np.zeros(n)
        self.lp_cost = np.zeros(n + 1)
        self.lp_cost[0] = -1.0  # eq. C3: max s
        self.stop_rows = np.zeros((capacity, n))
        self.stop_lo = np.full(n + capacity, -INFINITY)
        self.stop_hi = np.full(n + capacity, INFINITY)
        self.stop_cost = np.zeros(n)
        self.qp = _model(np.eye(n), self.qp_cost, self.qp_rows, self.qp_hi, self.qp_lo)
        self.lp = _model(np.zeros((n + 1, n + 1)), self.lp_cost, self.lp_rows, self.lp_hi,
                         self.lp_lo)
        self.stop_qp = _model(np.eye(n), self.stop_cost, self.stop_rows, self.stop_hi,
                              self.stop_lo)

    # -- DAQP calls --------------------------------------------------------------------

    @staticmethod
    def _solve(model: daqp.Model, **data: FloatArray) -> tuple[FloatArray | None, int]:
        """Update and solve; on a failure other than infeasibility, once more from an empty
        working set (a warm start from a very different period can stall). DAQP's update
        rejects a problem whose rows already contradict their bounds (e.g. a damper row on
        the task direction alone, ``0 >= b - s A qd_t > 0``): that is infeasibility too."""
        flag = model.update(**data)  # < 0: its setup already proves the problem infeasible
        if flag >= 0:
            x, _, flag, _ = model.solve()
        if (flag not in _OPTIMAL and flag != _INFEASIBLE
                and model.update(sense=np.zeros(data["bupper"].size, dtype=np.intc)) >= 0):
            x, _, flag, _ = model.solve()
        return (np.array(x) if flag in _OPTIMAL else None), flag

    # -- the period's solve ------------------------------------------------------------

    def solve(self, qd_task: FloatArray, qd_direct: FloatArray, null_basis: FloatArray,
              qd_pull: FloatArray | None, bounds: MotionBounds, a: FloatArray,
              b: FloatArray, stop: FloatArray) -> ConstrainedSolution:
        """Eqs. C1-C4 (the module docstring's branches 1-4).

        ``qd_task`` = ``qd_t`` (eqs. S2-S3), ``qd_direct`` = ``qd_t + qd_null`` (eq. S5),
        ``null_basis`` = ``N`` (n, k), ``qd_pull`` = ``qd_0`` of eq. S4 or None; ``bounds``
        the period's :class:`MotionBounds`; ``a``, ``b`` the damper rows; ``stop`` the
        decelerating stop ``ramp(qd_prev, 0)`` for branch 4 (scaled into the position bounds
        there).
        """
        m = b.size
        if largest_violation(qd_direct, bounds.lo, bounds.hi, a, b, m) <= 0.0:
            self.branches["direct"] += 1
            return self._finish(qd_direct.copy(), 1.0, SolvePath.DIRECT, bounds, a, b)
        if m > self.capacity:
            self._allocate(max(m, 2 * self.capacity))
        n, k = self.n, null_basis.shape[1]
        rows = n + m
        task_rows_into(null_basis, qd_task, a, m, self.lp_rows, self.qp_rows, self.task_rows)
        self.row_lo[:n], self.row_hi[:n] = bounds.lo, bounds.hi  # eq. C1
        self.row_lo[n:rows], self.row_hi[n:rows] = b, INFINITY  # eq. C2
        self.row_lo[rows:], self.row_hi[rows:] = -INFINITY, INFINITY
        self.qp_rows[rows:] = 0.0
        self.lp_rows[rows:] = 0.0
        if k == 0:
            self.branches["ratio_test"] += 1
            s_low, s_high = scale_range(self.task_rows, self.row_lo, self.row_hi,
                                        rows)  # eq. C3 without z
            if s_low > s_high:
                return self.safe_stop(stop, bounds, a, b, infeasible_task=True)
            return self._finish(s_high * qd_task, s_high, SolvePath.SCALED, bounds, a, b)
        z0 = self.qp_cost
        z0[:] = 0.0
        if qd_pull is not None:
            z0[:k] = null_basis.T @ qd_pull  # eq. C4: z_0 = N^T qd_0
        self.branches["qp_full_task"] += 1
        z, flag = self._stage_two(1.0, z0)
        scale = 1.0
        if z is None and flag == _INFEASIBLE:
            self.branches["lp"] += 1
            self.lp_lo[n + 1:], self.lp_hi[n + 1:] = self.row_lo, self.row_hi
            x, flag = self._solve(self.lp, A=self.lp_rows, bupper=self.lp_hi,
                                  blower=self.lp_lo)  # eq. C3: max s
            if x is None and flag == _INFEASIBLE:
                return self.safe_stop(stop, bounds, a, b, infeasible_task=True)
            if x is not None:
                scale = stage_one = min(1.0, max(0.0, float(x[0])))
                self.branches["qp_scaled_task"] += 1
                z, _ = self._stage_two(scale, z0)
                for back_off in SCALE_BACK_OFF:  # s* is exact only to the LP's tolerance
                    if z is not None:
                        break
                    self.branches["qp_backed_off"] += 1
                    scale = max(0.0, scale - back_off)
                    z, _ = self._stage_two(scale, z0)
                if z is None:  # stage 1's own z is feasible (to its tolerance)
                    self.branches["lp_solution"] += 1
                    scale, z = stage_one, x[1:]
        if z is None:
            return self._failed(stop, bounds, a, b)
        qd = scale * qd_task + null_basis @ z[:k]  # eqs. C3-C4: qd = s* qd_t + N z*
        return self._finish(qd, scale, SolvePath.SCALED, bounds, a, b)

    def _stage_two(self, scale: float, z0: FloatArray) -> tuple[FloatArray | None, int]:
        """Eq. C4 at ``s = scale``: ``min 1/2 |z|^2 - z_0^T z`` on ``G N z`` within the
        bounds less ``s G qd_t``."""
        np.subtract(self.row_lo, scale * self.task_rows, out=self.qp_lo)
        np.subtract(self.row_hi, scale * self.task_rows, out=self.qp_hi)
        np.maximum(self.qp_lo, -INFINITY, out=self.qp_lo)
        np.minimum(self.qp_hi, INFINITY, out=self.qp_hi)
        return self._solve(self.qp, f=-z0, A=self.qp_rows, bupper=self.qp_hi,
                           blower=self.qp_lo)  # eq. C4

    def safe_stop(self, stop: FloatArray, bounds: MotionBounds, a: FloatArray, b: FloatArray,
                  infeasible_task: bool = False) -> ConstrainedSolution:
        """``stop`` (the ramp toward zero, scaled into the position bounds here) if it
        satisfies eqs. C1-C2, else branch 4 of the module docstring."""
        stop = stop_within(stop, bounds)
        m = b.size
        if not infeasible_task and largest_violation(stop, bounds.lo, bounds.hi, a, b, m) <= 0:
            self.branches["stop_feasible"] += 1
            return self._finish(stop, 0.0, SolvePath.STOP, bounds, a, b)
        if m > self.capacity:
            self._allocate(max(m, 2 * self.capacity))
        n = self.n
        self.stop_rows[:m] = a
        self.stop_rows[m:] = 0.0
        self.stop_lo[n:n + m], self.stop_hi[n:n + m] = b, INFINITY
        self.stop_lo[n + m:], self.stop_hi[n + m:] = -INFINITY, INFINITY
        np.negative(stop, out=self.stop_cost)
        for path, lo, hi in ((SolvePath.SAFE_STOP, bounds.lo, bounds.hi),
                             (SolvePath.ACCELERATION_OVERRIDE, bounds.lo_pv, bounds.hi_pv)):
            self.stop_lo[:n], self.stop_hi[:n] = lo, hi
            qd, flag = self._solve(self.stop_qp, f=self.stop_cost, A=self.stop_rows,
                                   bupper=self.stop_hi, blower=self.stop_lo)
            self.branches[path.value] += 1
            if qd is not None:
                return self._finish(qd, 0.0, path, bounds, a, b, lo, hi)
            if flag != _INFEASIBLE:
                return self._failed(stop, bounds, a, b)
        self.branches["stop"] += 1
        return self._finish(stop, 0.0, SolvePath.STOP, bounds, a, b, bounds.lo_pv,
                            bounds.hi_pv)

    def _failed(self, stop: FloatArray, bounds: MotionBounds, a: FloatArray,
                b: FloatArray) -> ConstrainedSolution:
        qd = np.clip(stop, bounds.lo_pv, bounds.hi_pv)
        out = self._finish(qd, 0.0, SolvePath.STOP, bounds, a, b, bounds.lo_pv, bounds.hi_pv)
        return ConstrainedSolution(out.qd, 0.0, SolvePath.STOP, out.active_constraints,
                                   out.position_bound_active, out.damper_active, True)

    def _finish(self, qd: FloatArray, scale: float, path: SolvePath, bounds: MotionBounds,
                a: FloatArray, b: FloatArray, lo: FloatArray | None = None,
                hi: FloatArray | None = None) -> ConstrainedSolution:
        """Clip against rounding into the box the solution was computed in, count what is
        active."""
        lo = bounds.lo if lo is None else lo
        hi = bounds.hi if hi is None else hi
        count, position, damper = clip_and_count(
            qd, lo, hi, bounds.position_low, bounds.position_high, a, b, b.size,
            FEASIBILITY_TOLERANCE)
        return ConstrainedSolution(qd, scale, path, int(count), bool(position), bool(damper))


def warm_up_solver(solver: ConstrainedSolver) -> list[SolvePath]:
    """Drive every branch of :meth:`ConstrainedSolver.solve` and
    :meth:`ConstrainedSolver.safe_stop` once with problems of the solver's size, so that
    no kernel compiles and no DAQP model first runs mid-operation; returns the paths taken
    (for tests). The solver's warm starts are reset after it."""
    n = solver.n
    rng = np.random.default_rng(0)
    wide = np.full(n, 10.0)
    box = _bounds(-wide, wide, -wide, wide)
    task = rng.uniform(-1.0, 1.0, n)
    basis = np.ascontiguousarray(np.linalg.qr(rng.normal(size=(n, n)))[0][:, 1:])
    no_rows, no_b = np.zeros((0, n)), np.zeros(0)
    rows = np.ascontiguousarray(np.eye(n)[:1])
    stop = np.zeros(n)
    tight = _bounds(-0.5 * np.abs(task), 0.5 * np.abs(task), -wide, wide)
    pinned = _bounds(np.full(n, 0.1), np.full(n, 0.2), -wide, wide)
    far = 20.0 * task
    paths = [
        solver.solve(task, task, basis[:, :0], None, box, no_rows, no_b, stop),
        solver.solve(task, task, basis[:, :0], None, tight, no_rows, no_b, stop),
        solver.solve(task, task, basis[:, :0], None, pinned, no_rows, no_b, stop),
        solver.solve(task, far, basis, task, box, rows, np.array([-20.0]), stop),
        solver.solve(task, far, np.ascontiguousarray(basis[:, :2]), None, tight, rows,
                     np.array([-20.0]), stop),
        solver.solve(task, far, basis, None, pinned, rows, np.array([0.3]), stop),
        solver.safe_stop(stop, box, rows, np.array([-5.0])),
        solver.safe_stop(stop, pinned, rows, np.array([5.0])),
        solver.safe_stop(stop, pinned, rows, np.array([50.0])),
    ]
    for model, bound in ((solver.qp, solver.qp_hi), (solver.lp, solver.lp_hi),
                         (solver.stop_qp, solver.stop_hi)):
        model.update(sense=np.zeros(bound.size, dtype=np.intc))
    return [p.path for p in paths]


def _bounds(lo: FloatArray, hi: FloatArray, lo_pv: FloatArray, hi_pv: FloatArray
            ) -> MotionBounds:
    flags = np.zeros(lo.size, dtype=np.bool_)
    return MotionBounds(lo, hi, lo_pv, hi_pv, flags, flags)
