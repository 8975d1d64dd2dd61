"""One robot's input side, the same in every node and offline: validate, estimate, evaluate.

``RobotStream(robot, config, max_abs_value, need_qd=, need_qdd=, frame=, method=,
losses_from_stamps=)`` takes the robot's JointState-like inputs one by one (``take``) or N
at a time (``take_block``, for recordings) and, for each accepted input, leaves:

- ``q``, ``qd``, ``qdd``: the joint state in model order (positions as given, velocities as
  given or estimated, accelerations estimated: :mod:`coop_kinematics.streams.estimator`);
- ``row``: the robot's kinematics at that state, one flat float64 row (field name ->
  ``(offset, shape)`` in ``layout``: pose, jacobian, jacobian_local, jacobian_dot, twist,
  twist_local, accel, accel_local of ``frame``, default the tip, in the robot's base frame
  unless ``_local``);
- ``stamp_ns``: the stamp it was taken at.

The steps, and what each refusal does (``take`` returns the :class:`Rejection`, None when
the input was accepted; every input is counted in ``counter``):

1. validate (:mod:`coop_kinematics.streams.validation`): a refused input changes nothing;
2. estimate qd/qdd: an overflowing estimate is ``non_finite`` ("estimated qd/qdd not finite
   (values too large)") and the estimator restarts after it;
3. evaluate the row, with qd = 0 unless ``need_qd`` and qdd = 0 unless ``need_qdd`` (a node
   that publishes no twist or acceleration does not let their values matter; the estimator
   runs either way, so its restarts and refusals are the same);
4. check the row: a non-finite value is THIS robot's ``non_finite_result`` ("kinematics of
   this joint state is not finite (values too large)") and restarts THIS robot's estimator
   only (``non-finite result``): its qd/qdd must not seed the next estimate.

Velocities and accelerations are therefore a function of this robot's own stream (its
inputs, in their order) and of nothing else: not of another robot's stream, nor of how two
streams interleave. ``q`` holds the last accepted positions (a refused input leaves it; the
attribute is rebound to another array at each acceptance, so read it after each ``take``);
``qd``, ``qdd``, ``row`` are those of the last input that reached steps 2-4, valid when
``take`` returned None, and are overwritten in place by the next input (copy what you keep).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from coop_kinematics.kinematics.method import check_method
from coop_kinematics.streams import kernels
from coop_kinematics.streams.counting import InputCounter, InputStamps
from coop_kinematics.streams.estimator import DerivativeEstimator, EstimatorConfig, ResetCause
from coop_kinematics.streams.validation import (
    BlockCheck,
    JointStateValidator,
    Rejection,
    RejectReason,
)

if TYPE_CHECKING:
    from coop_kinematics import Robot

__all__ = ["NON_FINITE_ESTIMATE", "NON_FINITE_RESULT", "RobotStream", "StreamBlock"]

NON_FINITE_ESTIMATE = Rejection(
    RejectReason.NON_FINITE, "estimated qd/qdd not finite (values too large)"
)
NON_FINITE_RESULT = Rejection(
    RejectReason.NON_FINITE_RESULT,
    "kinematics of this joint state is not finite (values too large)",
)


class RowEvaluator(Protocol):
    """What the stream needs of a robot's evaluator (the core's ``Evaluator``)."""

    layout: Mapping[str, tuple[int, tuple[int, ...]]]
    size: int

    def evaluate_into(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                      out: np.ndarray) -> None:
        """Fill the flat row ``out`` (float64 (size,)) at one state; no checks."""

    def batch(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, *,
              out: np.ndarray) -> Any:
        """Fill ``out`` (N, size), row k at state k."""


class _ReferenceRows:
    """The reference sweep (``method="reference"``) filling the same flat rows."""

    def __init__(self, robot: Robot, frame: int | str | None) -> None:
        self._robot = robot
        self._frame = frame
        fast = robot.evaluator(frame)
        self.layout = fast.layout
        self.size = fast.size

    def evaluate_into(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                      out: np.ndarray) -> None:
        state = self._robot.kinematics(q, qd, qdd, frame=self._frame, method="reference")
        for name, (offset, shape) in self.layout.items():
            out[offset : offset + math.prod(shape)] = getattr(state, name).ravel()

    def batch(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, *,
              out: np.ndarray) -> Any:
        for k in range(q.shape[0]):
            self.evaluate_into(q[k], qd[k], qdd[k], out[k])
        return out


@dataclass(frozen=True, slots=True)
class StreamBlock:
    """What :meth:`RobotStream.take_block` did with N inputs.

    ``accepted`` (N,) bool; ``rejections`` the refused rows as ``(row, Rejection)`` in row
    order; for accepted rows k: ``q[k]``, ``qd[k]``, ``qdd[k]`` (N, n) the joint state and
    ``rows[k]`` (N, size) its kinematics row, as ``take`` would have left them (other rows
    hold anything).
    """

    accepted: np.ndarray
    rejections: list[tuple[int, Rejection]]
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    rows: np.ndarray


class RobotStream:
    """One robot's inputs: validate -> estimate -> evaluate -> check (module docstring).

    Inputs: ``robot`` (a :class:`~coop_kinematics.model.robot.Robot`); ``config`` the
    estimator settings; ``max_abs_value`` the validator's bound; ``need_qd`` / ``need_qdd``
    whether the row uses the velocities / accelerations (else zeros); ``frame`` the evaluated
    frame (default the tip); ``method`` ``"fast"`` (generated evaluator) or ``"reference"``
    (the reference sweep, slow, for comparison); ``losses_from_stamps`` whether
    ``stamps.resolve`` estimates lost inputs from stamp gaps.

    Example:
        >>> from coop_kinematics import load_robot
        >>> stream = RobotStream(load_robot("2r"))  # joints q5, q6
        >>> stream.take(10**9, ["q6", "q5"], [0.0, 0.0], []) is None
        True
        >>> offset, shape = stream.layout["pose"]
        >>> stream.row[offset : offset + 16].reshape(shape)[:3, 3].round(3).tolist()
        [0.12, -0.08, 0.6]
        >>> stream.take(2 * 10**9, ["q5"], [0.0], []).detail
        "joint(s) 'q6' missing"
    """

    def __init__(self, robot: Robot, config: EstimatorConfig | None = None,
                 max_abs_value: float = 1.0e6, *, need_qd: bool = True,
                 need_qdd: bool = True, frame: int | str | None = None,
                 method: str = "fast", losses_from_stamps: bool = False) -> None:
        check_method(method)
        self.robot = robot
        self.n = robot.n_joints
        self.validator = JointStateValidator(robot.joint_names, max_abs_value)
        self.estimator = DerivativeEstimator(self.n, config)
        self.counter = InputCounter()
        self.stamps = InputStamps(self.counter, losses_from_stamps,
                                  self.estimator.config.max_gap_s)
        self.need_qd = need_qd
        self.need_qdd = need_qdd
        evaluator = (robot.evaluator(frame) if method == "fast"
                     else _ReferenceRows(robot, frame))
        self.evaluator: RowEvaluator = evaluator
        self.layout = evaluator.layout
        self.size = evaluator.size
        self._evaluate_into = evaluator.evaluate_into
        self.row = np.zeros(self.size)
        self.q = np.zeros(self.n)
        self.stamp_ns = 0
        self.velocity_source = ""
        self._zeros = np.zeros(self.n)
        kernels.prepare()

    # -- settings ----------------------------------------------------------------------

    @property
    def config(self) -> EstimatorConfig:
        """The estimator settings. Setting new ones restarts the estimator
        (``parameters changed``) and sets the stamp-gap counter's ``max_gap_s``."""
        return self.estimator.config

    @config.setter
    def config(self, value: EstimatorConfig) -> None:
        if value == self.estimator.config:
            return
        self.estimator.config = value
        self.estimator.reset(ResetCause.PARAMETERS_CHANGED)
        self.stamps.stamp_gaps.max_gap_ns = value.max_gap_s * 1e9

    @property
    def max_abs_value(self) -> float:
        """Largest accepted |position| and |velocity| (the validator's, settable)."""
        return self.validator.max_abs_value

    @max_abs_value.setter
    def max_abs_value(self, value: float) -> None:
        self.validator.max_abs_value = value

    @property
    def qd(self) -> np.ndarray:
        """Joint velocities of the last input estimated (model order)."""
        return self.estimator.qd

    @property
    def qdd(self) -> np.ndarray:
        """Joint accelerations of the last input estimated (model order)."""
        return self.estimator.qdd

    # -- one input ---------------------------------------------------------------------

    def take(self, stamp_ns: int, names: Sequence[str], positions: Any,
             velocities: Any) -> Rejection | None:
        """One input at ``stamp_ns`` (ns; see ``stamps.resolve`` for zero stamps).

        ``names``, ``positions``, ``velocities`` as for
        :meth:`JointStateValidator.validate`. Returns None when accepted (then ``q``, ``qd``,
        ``qdd``, ``row``, ``stamp_ns`` describe it), else the rejection.
        """
        rejection = self.validator.validate(names, positions, velocities)
        if rejection is not None:
            self.counter.reject(rejection.reason, rejection.detail)
            return rejection
        return self.take_gathered(stamp_ns, self.validator.has_velocity)

    def take_gathered(self, stamp_ns: int, has_velocity: bool) -> Rejection | None:
        """Steps 2-4 for values already gathered and checked in ``validator.q`` (and
        ``validator.qd`` when ``has_velocity``), as a compiled reader of serialized messages
        does with ``validator.index`` and ``validator.range_limit_sq``; as :meth:`take`."""
        validator = self.validator
        q = validator.q
        estimator = self.estimator
        if not estimator.update_arrays(stamp_ns, q, validator.qd if has_velocity else None):
            self.counter.reject(RejectReason.NON_FINITE, NON_FINITE_ESTIMATE.detail)
            return NON_FINITE_ESTIMATE
        row = self.row
        self._evaluate_into(q, estimator.qd if self.need_qd else self._zeros,
                            estimator.qdd if self.need_qdd else self._zeros, row)
        if not kernels.all_finite(row):
            estimator.reset(ResetCause.NON_FINITE_RESULT)
            self.counter.reject(RejectReason.NON_FINITE_RESULT, NON_FINITE_RESULT.detail)
            return NON_FINITE_RESULT
        # the gathered positions become the accepted ones; the validator gathers the next
        # input into the array that held the previous (no copy)
        self.q, validator.q = q, self.q
        self.stamp_ns = stamp_ns
        self.velocity_source = "message" if has_velocity else "positions"
        self.counter.accepted += 1
        return None

    def reject(self, rejection: Rejection) -> None:
        """Count an input refused before it reached the stream (e.g. ``malformed`` bytes)."""
        self.counter.reject(rejection.reason, rejection.detail)

    def reset(self, cause: str = "") -> None:
        """Restart the estimator (counted under ``cause`` when given)."""
        self.estimator.reset(cause)

    # -- N inputs ----------------------------------------------------------------------

    def take_block(self, stamps_ns: Any, names: Sequence[str], positions: Any,
                   velocities: Any = None, has_velocity: Any = None) -> StreamBlock:
        """N inputs sharing one name list, in order: the same as N :meth:`take` calls.

        Inputs: ``stamps_ns`` (N,) int; ``names``; ``positions`` (N, m), ``velocities``
        (N, m') or None, ``has_velocity`` as for
        :meth:`JointStateValidator.validate_block`. The estimates are those of N ``take``
        calls to the bit; the rows come from the batch evaluator, equal to ``take``'s to
        rounding (the compiled batch computes sin/cos its own way, within a few ulp). The
        counts, and ``q``, ``qd``, ``qdd``, ``row``, ``stamp_ns`` afterwards, are as after the
        N calls. Returns a :class:`StreamBlock` (new arrays).
        """
        stamps = np.ascontiguousarray(stamps_ns, dtype=np.int64)
        check = self.validator.validate_block(names, positions, velocities, has_velocity)
        count = stamps.shape[0]
        if check.q.shape[0] != count:
            raise ValueError(f"{count} stamps for {check.q.shape[0]} inputs")
        block = StreamBlock(check.accepted.copy(), list(check.rejections), check.q,
                            np.empty((count, self.n)), np.empty((count, self.n)),
                            np.empty((count, self.size)))
        remaining = np.flatnonzero(check.accepted)
        while remaining.size:
            remaining = self._estimate_and_evaluate(block, check, stamps, remaining)
        block.rejections.sort(key=lambda item: item[0])
        for _, rejection in block.rejections:
            self.counter.reject(rejection.reason, rejection.detail)
        accepted = np.flatnonzero(block.accepted)
        self.counter.accepted += int(accepted.size)
        if accepted.size:
            last = int(accepted[-1])
            self.q[:] = block.q[last]
            self.row[:] = block.rows[last]
            self.stamp_ns = int(stamps[last])
            self.velocity_source = "message" if check.has_velocity[last] else "positions"
        return block

    def _estimate_and_evaluate(self, block: StreamBlock, check: BlockCheck,
                               stamps: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Steps 2-4 for the valid ``rows`` (block row numbers, in order) up to the first
        non-finite result; returns the rows after it (to do from the restart), or none.

        A contiguous run of rows (the common case: no refusal) is worked on in place, as
        views of the block's arrays; other rows through copies.
        """
        estimator = self.estimator
        before = estimator.snapshot()
        run = _as_run(rows)
        in_place = isinstance(run, slice)
        has = check.has_velocity[run]
        velocities = check.qd[run] if has.any() else None
        chunk = estimator.update_chunk(
            stamps[run], check.q[run], velocities, has,
            out=(block.qd[run], block.qdd[run]) if in_place else None)
        if not in_place:
            block.qd[rows] = chunk.qd
            block.qdd[rows] = chunk.qdd
        all_estimated = bool(chunk.finite.all())
        good = rows if all_estimated else rows[chunk.finite]
        evaluated = run if all_estimated else _as_run(good)
        n_good = good.size
        out = block.rows[evaluated] if isinstance(evaluated, slice) else np.empty(
            (n_good, self.size))
        zeros = np.zeros((n_good, self.n))
        with np.errstate(all="ignore"):  # overflow is looked for right below
            self.evaluator.batch(check.q[evaluated],
                                 block.qd[evaluated] if self.need_qd else zeros,
                                 block.qdd[evaluated] if self.need_qdd else zeros, out=out)
        first_bad = kernels.first_non_finite_row(out)
        bad_row = -1 if first_bad < 0 else int(good[first_bad])
        end = rows.size if bad_row < 0 else int(np.searchsorted(rows, bad_row)) + 1
        if not isinstance(evaluated, slice):
            last = n_good if first_bad < 0 else first_bad + 1
            block.rows[good[:last]] = out[:last]
        if not all_estimated:
            for k in rows[:end][~chunk.finite[:end]].tolist():
                block.accepted[k] = False
                block.rejections.append((k, NON_FINITE_ESTIMATE))
        if bad_row < 0:
            return rows[:0]
        block.accepted[bad_row] = False
        block.rejections.append((bad_row, NON_FINITE_RESULT))
        # as take: the estimator restarts right after the bad row, the rows after it are
        # estimated again from that restart (and their values above overwritten)
        estimator.restore(before)
        done = _as_run(rows[:end])
        estimator.update_chunk(stamps[done], check.q[done],
                               check.qd[done] if has[:end].any() else None, has[:end])
        estimator.reset(ResetCause.NON_FINITE_RESULT)
        return rows[end:]


def _as_run(rows: np.ndarray) -> slice | np.ndarray:
    """Increasing row numbers as a slice when they are consecutive (views, no copies)."""
    if rows.size and int(rows[-1]) - int(rows[0]) + 1 == rows.size:
        return slice(int(rows[0]), int(rows[-1]) + 1)
    return rows
