"""One period ahead: the true distances after the constrained solve, and a re-solve where the
first-order damper was wrong (docs/collision.md, "One period ahead").

ROS-free. The damper rows of eq. D2 predict a pair's distance one period ahead to first order,
``d + dt A_k qd``. Between polytopes (convex hulls of meshes) the nearest features change
from one period to the next, and a driver that applies a command at its next cycle first
moves the robots one more period with the previous one. So, after the solve, the pairs within
``band`` of their safety distance are measured again by the collision source itself where the
robots will be, ``q + dt qd`` (the command applied at once) and ``q + dt (qd_prev + qd)``
(applied one period late), and each must reach its target there:

    d_k(ahead)  >=  t_k = min(d_s,k, d_k)                                            (eq. D3)

(d_s; a pair already below it, whose damper row asks it to separate, must not come closer).
A pair that falls short has its row tightened by the error just observed, a secant step on
the true distance (slope ``sigma_k = dt`` to first order, or the one the last re-solve showed):

    b_k  <-  max(b_k, A_k qd + (t_k + LOOKAHEAD_AIM - d_k(ahead)) / sigma_k)         (eq. D4)

and the period is solved again (at most ``LOOKAHEAD_RESOLVES`` times). If a pair still falls
short, the output is the zero motion (``LookaheadOutcome.HELD``), which meets eq. D3 when
applied at once: no pair moves. Outside the band no coal query is added, and away from every
obstacle (no damper row) nothing changes.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from coop_kinematics.servo.constrained import ConstrainedSolution, SolvePath

__all__ = ["LOOKAHEAD_BAND", "LOOKAHEAD_RESOLVES", "LookaheadOutcome", "PairDistances",
           "one_period_ahead"]

FloatArray = NDArray[np.float64]

LOOKAHEAD_BAND = 0.005  # m above d_s: pairs closer than d_s + this are measured ahead
LOOKAHEAD_RESOLVES = 3  # re-solves with tightened rows before the zero motion
LOOKAHEAD_AIM = 1e-5  # m: eq. D4 aims this far above t_k, so that one re-solve usually does


class LookaheadOutcome(enum.IntEnum):
    """What the check did in a period."""

    KEPT = 0  # every measured pair reached its target: the solve's output
    CORRECTED = 1  # a re-solve with tightened rows (eq. D4) reached every target
    HELD = 2  # no re-solve did: the zero motion


@runtime_checkable
class PairDistances(Protocol):
    """A collision source that can measure some of its pairs at other positions (e.g.
    ``coop_kinematics.collision.CollisionScene.pair_distances``)."""

    def pair_distances(self, q_tool: FloatArray, q_part: FloatArray,
                       pairs: Sequence[tuple[str, str]]) -> FloatArray:
        """The signed distances of ``pairs`` at these positions."""
        ...


def one_period_ahead(solution: ConstrainedSolution, resolve: Callable[[FloatArray],
                     ConstrainedSolution], source: PairDistances, q: FloatArray,
                     qd_previous: FloatArray, n_tool: int, dt: float, a: FloatArray,
                     b: FloatArray, distance: FloatArray, pairs: Sequence[tuple[str, str]],
                     margin_ratio: float, band: float = LOOKAHEAD_BAND
                     ) -> tuple[ConstrainedSolution, LookaheadOutcome]:
    """Eqs. D3-D4 on ``solution`` (module docstring), at both ends of the command's latency.

    ``resolve(b)`` solves the period again with the rows' bounds ``b``; ``a``, ``b``,
    ``distance``, ``pairs`` are the period's damper rows; ``margin_ratio`` is
    ``(d_i - d_s) / xi`` of the source, from which each row gives its own safety distance
    ``d_s,k = d_k + b_k (d_i - d_s) / xi`` (eq. D2 solved for d_s: the tool / workpiece pair
    keeps its margin). ``qd_previous``: the previous output, still held for up to one period
    by a driver that applies a command at its next cycle.
    """
    safety = distance + b * margin_ratio  # eq. D2 solved for d_s,k
    near = np.flatnonzero(distance < safety + band)
    if near.size == 0:
        return solution, LookaheadOutcome.KEPT
    names = [pairs[k] for k in near]
    target = np.minimum(safety[near], distance[near])  # eq. D3
    latency = dt * np.asarray(qd_previous, dtype=float)
    tightened = b.copy()
    rate, reached = np.zeros(near.size), np.zeros(near.size)  # the last A_k qd and distance
    for attempt in range(LOOKAHEAD_RESOLVES + 1):
        worst = np.full(near.size, np.inf)
        for start in (q, q + latency):  # the command applied at once, or one period late
            q_next = start + dt * solution.qd
            worst = np.minimum(worst, source.pair_distances(q_next[:n_tool], q_next[n_tool:],
                                                            names))
        short = worst < target
        if not short.any():
            outcome = LookaheadOutcome.CORRECTED if attempt else LookaheadOutcome.KEPT
            return solution, outcome
        if attempt == LOOKAHEAD_RESOLVES:
            break
        now_rate = a[near] @ solution.qd
        slope = np.full(near.size, dt)  # d(distance ahead) / d(A_k qd): dt to first order
        if attempt:  # the slope the last re-solve showed, where it is a sane one
            seen = (worst - reached) / np.where(now_rate != rate, now_rate - rate, np.inf)
            slope = np.where((seen > 0.2 * dt) & (seen < 5.0 * dt), seen, slope)
        rate, reached = now_rate, worst
        rows = near[short]
        tightened[rows] = np.maximum(tightened[rows], now_rate[short] + (
            target[short] + LOOKAHEAD_AIM - worst[short]) / slope[short])  # eq. D4
        solution = resolve(tightened)
    held = ConstrainedSolution(np.zeros_like(solution.qd), 0.0, SolvePath.STOP,
                               solution.active_constraints, solution.position_bound_active,
                               True, solution.solver_failed)
    return held, LookaheadOutcome.HELD
