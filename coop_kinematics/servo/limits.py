"""Joint limits of the servo: velocity and position bounds, uniform scaling, acceleration ramp.

ROS-free. ``JointLimitSet`` holds per-joint arrays (``lower``, ``upper`` positions; ``velocity``,
``acceleration`` magnitudes; +-inf = no limit). The servo applies them in this order each period
``dt`` (see :mod:`coop_kinematics.servo.controller`):

1. **Bounds** (:func:`velocity_bounds`): joint i may move at ``lo_i <= qd_i <= hi_i`` with
   ``hi_i = min(v_max,i, b_i(upper_i - q_i))``, ``lo_i = -min(v_max,i, b_i(q_i - lower_i))`` and
   the braking speed

       b(d) = max(0, sqrt(2 a d) - a dt / 2)      (d > 0; b = 0 for d <= 0)          (eq. L1)

   the largest speed from which commands that fall by ``a dt`` per period (each held for one
   period) stop within the distance ``d``: the travel of ``v, v - a dt, ...`` is at most
   ``v^2 / (2a) + v dt / 2 + a dt^2 / 8``, which is ``<= d`` exactly when ``v <= b(d)``. It is
   consistent from one period to the next (``b(d) - a dt <= b(d - b(d) dt)``), so a joint
   moving toward a limit decelerates to zero at the limit within its acceleration limit, and
   ``b(d) <= d / dt``: one period at ``b(d)`` never passes the limit. With ``a = inf``,
   ``b(d) = d / dt`` (full speed up to the limit, then a stop). A joint past a limit may
   only move back.
2. **Motion bounds** (:func:`motion_bounds`): those bounds intersected with the acceleration
   limit, ``|qd_i - qd_prev,i| <= a_i dt``: eq. C1 of :mod:`coop_kinematics.servo.constrained`,
   which holds them, with the collision dampers, as the constraints of one solve per period.
3. **Uniform scaling** (:func:`uniform_scale`) and the **acceleration ramp**
   (:func:`acceleration_ramp`: the output moves from the previous output toward a target by
   the largest ``beta`` in [0, 1] with ``|qd_i - qd_prev,i| <= a_i dt``, all joints arriving
   together) make the decelerating stop of a servo without a live command: the ramp toward
   zero, scaled into the bounds of step 1 (position limits win over the acceleration limit;
   by eq. L1's consistency that only happens when a measured position jumps).

``limits_from_model(robot)`` reads a robot description's limits (see its docstring).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coop_kinematics.jit import compiled

__all__ = [
    "JointLimitSet",
    "MotionBounds",
    "acceleration_ramp",
    "limits_from_model",
    "motion_bounds",
    "stop_within",
    "uniform_scale",
    "velocity_bounds",
]

NO_BOUND = 1e30  # what the QP solver reads as no bound (an infinite limit becomes this)

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class JointLimitSet:
    """Per-joint limits (arrays of one length; +-inf = none).

    ``lower < upper`` (positions, rad or m), ``velocity > 0`` and ``acceleration > 0``
    (magnitudes, rad/s or m/s, rad/s^2 or m/s^2). NaN is refused.
    """

    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray
    acceleration: FloatArray

    def __post_init__(self) -> None:
        arrays = {}
        for name in ("lower", "upper", "velocity", "acceleration"):
            value = np.array(getattr(self, name), dtype=float).reshape(-1)
            value.setflags(write=False)
            arrays[name] = value
            object.__setattr__(self, name, value)
        sizes = {a.size for a in arrays.values()}
        if len(sizes) != 1:
            raise ValueError(f"joint limits of different lengths: "
                             f"{ {k: v.size for k, v in arrays.items()} }")
        for name, value in arrays.items():
            if np.isnan(value).any():
                raise ValueError(f"{name} limits hold NaN: {value.tolist()}")
        for name in ("velocity", "acceleration"):
            if (arrays[name] <= 0.0).any():
                raise ValueError(f"{name} limits must be > 0, got {arrays[name].tolist()}")
        if (arrays["lower"] >= arrays["upper"]).any():
            raise ValueError(f"lower limits must be below upper limits, got "
                             f"{arrays['lower'].tolist()} and {arrays['upper'].tolist()}")

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self.lower.size)

    @classmethod
    def unlimited(cls, n_joints: int) -> JointLimitSet:
        """No limit on any joint."""
        inf = np.full(n_joints, math.inf)
        return cls(-inf, inf, inf, inf)

    @classmethod
    def concatenate(cls, first: JointLimitSet, second: JointLimitSet) -> JointLimitSet:
        """The limits of ``first``'s joints followed by ``second``'s (tool, then part)."""
        return cls(*(np.concatenate((getattr(first, f), getattr(second, f)))
                     for f in ("lower", "upper", "velocity", "acceleration")))


def limits_from_model(robot: object) -> JointLimitSet:
    """The limits a robot description gives (+-inf where it gives none): the model's
    ``lower_limits``, ``upper_limits``, ``velocity_limits`` and ``acceleration_limits``
    (from URDF ``<limit>``, YAML ``limits`` blocks and the built-in robots' values); the one
    place the servo reads them. ``robot``: a ``Robot`` or a ``RobotModel``.
    """
    model = getattr(robot, "model", robot)
    lower, upper, velocity, acceleration = (
        np.asarray(getattr(model, name), dtype=float)
        for name in ("lower_limits", "upper_limits", "velocity_limits", "acceleration_limits"))
    return JointLimitSet(lower, upper, velocity, acceleration)


@compiled
def braking_speed(distance: float, acceleration: float, period: float
                  ) -> float:  # pragma: no cover - numba or plain
    """``b(d)`` of eq. L1 for one joint (inf for an infinite distance)."""
    if not distance > 0.0:
        return 0.0
    if distance == math.inf:
        return math.inf
    if acceleration == math.inf:
        return distance / period
    braking = math.sqrt(2.0 * acceleration * distance) - 0.5 * acceleration * period  # eq. L1
    return max(0.0, braking)


@compiled
def velocity_bounds_into(q, lower, upper, velocity, acceleration, period, lo,
                         hi):  # pragma: no cover - numba or plain
    """``lo``, ``hi`` of step 1 (eq. L1) for every joint, written in place."""
    for i in range(q.size):
        hi[i] = min(velocity[i], braking_speed(upper[i] - q[i], acceleration[i], period))
        lo[i] = -min(velocity[i], braking_speed(q[i] - lower[i], acceleration[i], period))


def velocity_bounds(q: ArrayLike, limits: JointLimitSet, period: float
                    ) -> tuple[FloatArray, FloatArray]:
    """``(lo, hi)`` per joint at positions ``q`` for a command held ``period`` s (eq. L1)."""
    q = np.ascontiguousarray(q, dtype=float)
    lo, hi = np.empty(q.size), np.empty(q.size)
    velocity_bounds_into(q, limits.lower, limits.upper, limits.velocity, limits.acceleration,
                         period, lo, hi)
    return lo, hi


@dataclass(frozen=True, slots=True)
class MotionBounds:
    """Eq. C1 of :mod:`coop_kinematics.servo.constrained` for one period.

    ``lo <= qd <= hi``: the bounds of eq. L1 (position and velocity) intersected with the
    acceleration bound ``|qd_i - qd_prev,i| <= a_i dt``; ``lo_pv``/``hi_pv``: eq. L1 alone;
    ``position_low``/``position_high``: per joint, whether the position (braking) bound is the
    binding one on that side. ``acceleration_yielded``: joints whose acceleration bound
    excluded every velocity of eq. L1 (the joint is past a bound it was not commanded past:
    a jump of the measured position, or new limits); there the position bound wins and
    ``lo = hi`` is the eq. L1 bound nearest to ``qd_prev``. Infinite bounds are stored as
    +-``NO_BOUND``.
    """

    lo: FloatArray
    hi: FloatArray
    lo_pv: FloatArray
    hi_pv: FloatArray
    position_low: NDArray[np.bool_]
    position_high: NDArray[np.bool_]
    acceleration_yielded: int = 0


@compiled
def motion_bounds_into(q, previous, lower, upper, velocity, acceleration, period, lo, hi,
                       lo_pv, hi_pv, position_low, position_high
                       ):  # pragma: no cover - numba or plain
    """:class:`MotionBounds` arrays for every joint, in place; returns the joints whose
    acceleration bound yielded."""
    yielded = 0
    for i in range(q.size):
        up = braking_speed(upper[i] - q[i], acceleration[i], period)  # eq. L1
        down = braking_speed(q[i] - lower[i], acceleration[i], period)  # eq. L1
        h_pv = min(velocity[i], up, NO_BOUND)
        l_pv = -min(velocity[i], down, NO_BOUND)
        step = acceleration[i] * period
        h = min(h_pv, previous[i] + step)  # eq. C1
        low = max(l_pv, previous[i] - step)  # eq. C1
        position_high[i] = up < velocity[i] and up <= previous[i] + step
        position_low[i] = down < velocity[i] and -down >= previous[i] - step
        if low > h:
            yielded += 1
            low = l_pv if previous[i] < l_pv else h_pv
            h = low
        lo[i], hi[i], lo_pv[i], hi_pv[i] = low, h, l_pv, h_pv
    return yielded


def motion_bounds(q: FloatArray, previous: FloatArray, limits: JointLimitSet,
                  period: float) -> MotionBounds:
    """:class:`MotionBounds` at positions ``q`` after the output ``previous``."""
    n = q.size
    lo, hi, lo_pv, hi_pv = (np.empty(n) for _ in range(4))
    position_low, position_high = np.empty(n, dtype=np.bool_), np.empty(n, dtype=np.bool_)
    yielded = motion_bounds_into(q, previous, limits.lower, limits.upper, limits.velocity,
                                 limits.acceleration, period, lo, hi, lo_pv, hi_pv,
                                 position_low, position_high)
    return MotionBounds(lo, hi, lo_pv, hi_pv, position_low, position_high, int(yielded))


@compiled
def offset_scale(qd, lo, hi, base):  # pragma: no cover - numba or plain
    """The largest ``k`` in [0, 1] with ``lo <= base + k qd <= hi`` (``base`` in the bounds)."""
    k = 1.0
    for i in range(qd.size):
        v = qd[i]
        if v > 0.0:
            room = hi[i] - base[i]
            if v * k > room:
                k = room / v
        elif v < 0.0:
            room = lo[i] - base[i]
            if v * k < room:
                k = room / v
    return max(0.0, k)


def uniform_scale(qd: FloatArray, lo: FloatArray, hi: FloatArray,
                  base: FloatArray | None = None) -> float:
    """The largest ``k`` in [0, 1] with ``lo <= base + k qd <= hi``.

    ``base`` (default zeros) must itself be inside the bounds (``lo <= 0 <= hi`` without it),
    so ``k = 0`` is always feasible.
    """
    return offset_scale(qd, lo, hi, np.zeros(qd.size) if base is None else base)


def stop_within(stop: FloatArray, bounds: MotionBounds) -> FloatArray:
    """The decelerating stop ``stop`` (a ramp toward zero) scaled, then clipped, into the
    position bounds of eq. L1 (position limits win over the acceleration limit); a new
    array."""
    out = stop.copy()
    k = uniform_scale(out, bounds.lo_pv, bounds.hi_pv)
    if k < 1.0:
        out *= k
    np.clip(out, bounds.lo_pv, bounds.hi_pv, out=out)
    return out


@compiled
def acceleration_ramp(previous: FloatArray, target: FloatArray, acceleration: FloatArray,
                      period: float) -> tuple[FloatArray, float]:  # pragma: no cover
    """``(previous + beta (target - previous), beta)``: the largest ``beta`` in [0, 1] with
    every joint's change at most ``acceleration * period`` (step 3 of the module docstring)."""
    step = target - previous
    beta = 1.0
    for i in range(step.size):
        allowed = acceleration[i] * period
        magnitude = abs(step[i])
        if magnitude * beta > allowed:
            beta = allowed / magnitude
    if beta >= 1.0:
        return target.copy(), 1.0
    return previous + beta * step, beta
