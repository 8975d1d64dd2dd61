"""Every kernel compiled (or loaded) before a clock starts: the servo's branches rehearsed.

numba compiles a kernel at its first call with a given set of argument types, or loads it
from its disk cache (seconds on a machine that never ran it: an empty ``NUMBA_CACHE_DIR``
or ``COOP_KINEMATICS_CACHE_DIR``). A velocity controller holds the last command it
received, so a kernel compiled at the first period that takes a branch (the first pose
target, the first limit, the first collision damper) would hold the robots' previous
velocities for as long. ``rehearse_servo(build, ...)`` builds a throwaway servo with the
same callable the node uses and steps it through every branch a period can take, so that
each kernel is compiled with the very argument types of operation; the servo then built for
operation starts warm. ROS-free: the nodes, the demo and the benchmarks call it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from coop_kinematics.servo import (
    CommandFrame,
    CooperativeServo,
    PoseCommand,
    ServoStep,
    TwistCommand,
)

__all__ = ["rehearsal_positions", "rehearse_servo"]

_START_NS = 1_000_000_000_000  # an arbitrary clock (the rehearsal never meets a real one)


def rehearsal_positions(servo: CooperativeServo) -> np.ndarray:
    """Positions inside every limit: mid-range where both limits are finite, else the
    nearest point of the range to zero."""
    lower, upper = servo.limits.lower, servo.limits.upper
    middle = np.clip(np.zeros(servo.n_joints), lower, upper)
    both = np.isfinite(lower) & np.isfinite(upper)
    middle[both] = 0.5 * (lower[both] + upper[both])
    return middle


def rehearse_servo(build: Callable[[], CooperativeServo],
                   positions: np.ndarray | None = None,
                   before_step: Callable[[CooperativeServo, np.ndarray], Any] | None = None,
                   ) -> list[ServoStep]:
    """Build a servo with ``build()`` and step it through every branch of a period.

    At ``positions`` (default :func:`rehearsal_positions`): stale states; live states
    without a command (idle); a part-frame and a tool-frame twist (the acceleration ramp,
    tracking); two successive pose targets (eq. S6 with its feedforward); a twist a hundred
    times the velocity limits (uniform scaling); the same at positions on the upper and on
    the lower limits (the braking bounds at zero); the command's expiry (halting).
    ``before_step(servo, q)``, if given, runs before each step (a caller's own branch, such
    as a collision source placed near the robots). Returns the steps taken (the throwaway
    servo is dropped)."""
    servo = build()
    n_tool = servo.n_tool
    q = rehearsal_positions(servo) if positions is None else np.asarray(positions, float)
    dt_ns = round(servo.config.period_s * 1e9)
    now = _START_NS
    steps: list[ServoStep] = []

    def step(at: np.ndarray, live: bool = True, periods: int = 2) -> None:
        nonlocal now
        for _ in range(periods):
            if before_step is not None:
                before_step(servo, at)
            steps.append(servo.step(now, at[:n_tool], at[n_tool:], live))
            now += dt_ns

    step(q, live=False)
    step(q)
    small = np.array([1e-3, -1e-3, 1e-3, 1e-2, -1e-2, 1e-2])
    for frame in (CommandFrame.PART, CommandFrame.TOOL):
        servo.accept(TwistCommand(now, frame, small.copy()), now)
        step(q)
    pose, _ = servo.relative_state(q[:n_tool], q[n_tool:])
    for offset in (1e-3, 2e-3):
        target = np.array(pose, dtype=float)
        target[:3, 3] += offset
        servo.accept(PoseCommand(now, target), now)
        step(q, periods=1)
    fast = 100.0 * float(np.max(servo.limits.velocity[np.isfinite(servo.limits.velocity)],
                                initial=1.0)) * np.ones(6)
    servo.accept(TwistCommand(now, CommandFrame.PART, fast), now)
    step(q)
    for bound in (servo.limits.upper, servo.limits.lower):
        at_bound = np.where(np.isfinite(bound), bound, q)
        servo.accept(TwistCommand(now, CommandFrame.PART, fast), now)
        step(at_bound)
        servo.accept(TwistCommand(now, CommandFrame.PART, -fast), now)
        step(at_bound)
    now += round(2 * servo.config.command_timeout_s * 1e9)  # the command expires: halting
    step(q, periods=3)
    return steps
