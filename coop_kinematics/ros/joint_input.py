"""JointState validation, name matching and qd/qdd estimation (no node, no I/O).

What this module offers:

- ``RejectReason``: the reason codes (``str`` enum) under which a JointState is refused:
  ``missing_joint``, ``length_mismatch``, ``duplicate_name``, ``non_finite``,
  ``out_of_range``, ``non_finite_result``, ``malformed``.
- ``Rejection(reason, detail)``: what ``JointStateAdapter.update`` returns for a refused
  message; ``detail`` is one human-readable line (e.g. ``"joint 'q2' missing"``).
- ``EstimatorConfig(acceleration_mode, cutoff_hz, max_gap_s)``: estimator settings.
- ``DerivativeEstimator``: the qd/qdd estimator alone (numpy, stamps in ns).
- ``JointStateAdapter(joint_names, config, max_abs_value=1e6)``: validates a
  ``sensor_msgs/JointState`` against a robot's joint names and, if valid, fills
  ``adapter.q``, ``adapter.qd``, ``adapter.qdd`` (numpy arrays in the model's joint
  order, overwritten in place by the next ``update``: copy them if you keep them).
  For serialized messages (``raw=True`` subscriptions) ``read_serialized(data)`` then
  ``take(stamp_ns)`` do the same in one compiled call when the message repeats a name list
  already matched; otherwise the caller reads it with ``wire.JointStateReader`` and calls
  ``update`` and ``learn_serialized_names`` (the nodes' ``_process``).

Validation (like robot_state_publisher: joints matched by name in any order, names the
model does not have are ignored):

- ``duplicate_name``: a name occurs twice anywhere in ``msg.name``.
- ``length_mismatch``: ``len(position) != len(name)``, or ``velocity`` is non-empty
  and ``len(velocity) != len(name)``. ``effort`` is not used and not checked.
- ``missing_joint``: one of the model's joints is not in ``msg.name``.
- ``non_finite``: a position or velocity of one of the model's joints is NaN or
  infinite (values of ignored joints are not looked at), or the estimated qd/qdd
  overflow (then the estimator is also reset).
- ``out_of_range``: a position or velocity of one of the model's joints is finite but
  larger in magnitude than ``max_abs_value`` (rad, m, rad/s, m/s; default 1e6): sin(1e300)
  is a number, but not a joint angle.
- ``malformed``: not produced here; for nodes that take JointState serialized, when the
  bytes are not a JointState (coop_kinematics.ros.wire).
- ``non_finite_result``: not produced here; for callers whose computation from a valid
  state overflows (huge values): nodes count it under this code.
A rejected message changes nothing in the adapter (the estimator state is untouched).

Estimation (stamps are the messages' header stamps, in ns):

- Velocities: taken from the message when it has them (``velocity_source ==
  "message"``). Without them (``"positions"``), qd is the derivative at the newest
  sample of the quadratic through the last three (q, t) samples (non-uniform
  three-point backward difference, exact when the joint acceleration is constant);
  with only two samples the two-point difference; with one sample qd = 0.
- Accelerations (``acceleration_mode == "estimate"``): the finite difference of
  successive velocities ``r_k = (qd_k - qd_{k-1}) / dt_k`` passed through a first-order
  low-pass filter, discretised exactly for non-uniform steps:
  ``qdd_k = qdd_{k-1} + a_k (r_k - qdd_{k-1})``, ``a_k = 1 - exp(-2 pi f_c dt_k)``;
  ``f_c`` is ``cutoff_hz`` (``0`` = no filtering, ``a_k = 1``). The filter starts at
  the first finite difference. With constant joint accelerations the finite
  differences are exact, so the estimate converges to them (error shrinks by
  ``1 - a_k`` per step). ``acceleration_mode == "zero"``: qdd = 0 always.
- Reset: a stamp equal to or earlier than the previous one, a step longer than
  ``max_gap_s``, or a switch between messages with and without velocities restarts the
  estimator from the current sample. After a reset: first sample qdd = 0 (and qd = 0
  if estimated from positions), second sample qdd = the first finite difference, and
  so on. ``samples_since_reset`` counts them (1 = the reset sample).
"""

from __future__ import annotations

import enum
import math
import sys
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from coop_kinematics.ros import kernels
from coop_kinematics.ros.kernels import (
    NO_RESET,
    READ_OK,
    RESET_BACKWARDS_STAMP,
    RESET_GAP,
    RESET_REPEATED_STAMP,
    RESET_VELOCITY_SOURCE,
    STATE_GAP_NS,
    STATE_HAD_VELOCITY,
    STATE_SAMPLES,
    estimate_step,
    read_known_joint_state,
    take_in_range,
)

__all__ = [
    "ACCELERATION_MODES",
    "DerivativeEstimator",
    "EstimatorConfig",
    "JointStateAdapter",
    "RejectReason",
    "Rejection",
]

ACCELERATION_MODES = ("estimate", "zero")

# The range check squares the values; beyond 1.3e154 the square overflows to inf, which is
# what the check wants (the value is then looked at exactly), not a problem to report on
# stderr (numpy warns where the kernels run without numba).
warnings.filterwarnings(
    "ignore",
    message="overflow encountered",
    category=RuntimeWarning,
    module=r"coop_kinematics\.ros\.joint_input",
)


class RejectReason(enum.StrEnum):
    """Why a JointState was refused (the value is the diagnostics key)."""

    MISSING_JOINT = "missing_joint"
    LENGTH_MISMATCH = "length_mismatch"
    DUPLICATE_NAME = "duplicate_name"
    NON_FINITE = "non_finite"
    OUT_OF_RANGE = "out_of_range"
    NON_FINITE_RESULT = "non_finite_result"
    MALFORMED = "malformed"  # serialized bytes that are not a JointState


@dataclass(frozen=True)
class Rejection:
    """A refused message: reason code and one line saying exactly what was wrong."""

    reason: RejectReason
    detail: str


@dataclass(frozen=True)
class EstimatorConfig:
    """Estimator settings.

    acceleration_mode: ``"estimate"`` (filtered finite differences) or ``"zero"``.
    cutoff_hz: low-pass cutoff (Hz) of the qdd filter, ``>= 0``; ``0`` = unfiltered.
    max_gap_s: a step between stamps longer than this (s, ``> 0``) resets the estimator.
    """

    acceleration_mode: str = "estimate"
    cutoff_hz: float = 20.0
    max_gap_s: float = 0.5

    def __post_init__(self) -> None:
        if self.acceleration_mode not in ACCELERATION_MODES:
            raise ValueError(
                f"acceleration_mode must be one of {ACCELERATION_MODES}, "
                f"got {self.acceleration_mode!r}"
            )
        if not (math.isfinite(self.cutoff_hz) and self.cutoff_hz >= 0.0):
            raise ValueError(f"cutoff_hz must be finite and >= 0, got {self.cutoff_hz}")
        if not (math.isfinite(self.max_gap_s) and self.max_gap_s > 0.0):
            raise ValueError(f"max_gap_s must be finite and > 0, got {self.max_gap_s}")


class DerivativeEstimator:
    """qd (optionally) and qdd from successive stamped samples; see the module docstring.

    ``update(stamp_ns, q, qd_or_None)`` writes ``self.qd`` and ``self.qdd`` in place.
    ``reset_count`` counts resets caused by stamps or a velocity-source switch.
    """

    def __init__(self, n_joints: int, config: EstimatorConfig | None = None) -> None:
        self.n = n_joints
        self.config = config or EstimatorConfig()
        self.qd = np.zeros(n_joints)
        self.qdd = np.zeros(n_joints)
        self._q_hist = np.zeros((3, n_joints))  # rows: newest, previous, the one before
        self._state = np.zeros(6, dtype=np.int64)
        self._state[STATE_HAD_VELOCITY] = -1
        self._qd_prev = np.zeros(n_joints)
        self._no_velocity = np.zeros(n_joints)
        self.reset_count = 0
        self.last_reset_cause = ""

    @property
    def config(self) -> EstimatorConfig:
        """The settings in use."""
        return self._config

    @config.setter
    def config(self, value: EstimatorConfig) -> None:
        self._config = value
        self._zero_acceleration = value.acceleration_mode == "zero"
        self._max_gap_ns = value.max_gap_s * 1e9

    @property
    def samples_since_reset(self) -> int:
        """Samples taken since the last reset (1 = the reset sample itself)."""
        return int(self._state[STATE_SAMPLES])

    def reset(self, cause: str = "") -> None:
        """Forget the history; the next sample is treated as the first one."""
        self._state[STATE_SAMPLES] = 0
        self._state[STATE_HAD_VELOCITY] = -1
        if cause:
            self.reset_count += 1
            self.last_reset_cause = cause

    def update(self, stamp_ns: int, q: np.ndarray, qd: np.ndarray | None) -> bool:
        """Take one valid sample: positions ``q``, velocities ``qd`` or None (estimate).

        Returns False when the estimated qd or qdd is not finite (values too large).
        """
        has_velocity = qd is not None
        reset, finite = estimate_step(
            stamp_ns, np.asarray(q, dtype=np.float64),
            np.asarray(qd, dtype=np.float64) if has_velocity else self._no_velocity,
            has_velocity,
            self._zero_acceleration, self._config.cutoff_hz, self._max_gap_ns,
            self._state, self._q_hist, self.qd, self.qdd, self._qd_prev,
        )
        if reset != NO_RESET:
            self._count_reset(reset)
        return finite

    def _count_reset(self, code: int) -> None:
        if code == RESET_GAP:
            cause = f"gap of {self._state[STATE_GAP_NS] * 1e-9:.3f} s"
        else:
            cause = {RESET_REPEATED_STAMP: "repeated stamp",
                     RESET_BACKWARDS_STAMP: "backwards stamp",
                     RESET_VELOCITY_SOURCE: "velocity source changed"}[code]
        self.reset_count += 1
        self.last_reset_cause = cause


def _all_finite(values: np.ndarray) -> bool:
    return bool(np.isfinite(values).all())


def _as_float_array(values) -> np.ndarray:
    """A float64 array viewing ``values`` (numpy array or array.array('d'), no copy)."""
    if isinstance(values, np.ndarray):
        return values
    return np.frombuffer(values, dtype=np.float64) if len(values) else np.zeros(0)


class JointStateAdapter:
    """Validate JointState messages against a model's joints and estimate qd/qdd.

    joint_names: the model's joint names, in model order (``robot.joint_names``).
    ``update(msg, stamp_ns)`` returns None and fills ``q``, ``qd``, ``qdd`` when the
    message is valid, else a ``Rejection``. ``velocity_source`` is ``"message"`` or
    ``"positions"`` for the last accepted message (``""`` before the first).
    The name-to-index match is cached: messages repeating the previous message's name
    list cost one list comparison. ``max_abs_value`` (settable): the largest accepted
    magnitude of a position or velocity (``out_of_range`` beyond).
    """

    def __init__(
        self,
        joint_names: Sequence[str],
        config: EstimatorConfig | None = None,
        max_abs_value: float = 1.0e6,
    ):
        self.joint_names = tuple(joint_names)
        if len(set(self.joint_names)) != len(self.joint_names):
            raise ValueError(f"duplicate joint names in model: {self.joint_names}")
        self.n = len(self.joint_names)
        kernels.prepare()
        self.estimator = DerivativeEstimator(self.n, config)
        self.q = np.zeros(self.n)
        self._q_in = np.zeros(self.n)
        self._qd_in = np.zeros(self.n)
        self._cached_names: list[str] | None = None
        self._cached_index: np.ndarray | None = None
        self._cached_rejection: Rejection | None = None
        self._serialized_names: np.ndarray | None = None  # see read_serialized
        self._read_velocity = False
        self.velocity_source = ""
        self.max_abs_value = max_abs_value

    @property
    def max_abs_value(self) -> float:
        """Largest accepted |position| and |velocity| (``out_of_range`` beyond)."""
        return self._max_abs

    @max_abs_value.setter
    def max_abs_value(self, value: float) -> None:
        if not (value > 0.0 and math.isfinite(value)):
            raise ValueError(f"max_abs_value must be finite and > 0, got {value}")
        self._max_abs = float(value)
        # the hot path compares sums of squares; capped so that an infinite sum (a NaN/inf
        # value, or squares beyond the float range) always takes the exact check
        self._max_sq = min(self._max_abs * self._max_abs, sys.float_info.max)

    @property
    def qd(self) -> np.ndarray:
        """Joint velocities of the last accepted message (model order)."""
        return self.estimator.qd

    @property
    def qdd(self) -> np.ndarray:
        """Joint accelerations of the last accepted message (model order)."""
        return self.estimator.qdd

    @property
    def config(self) -> EstimatorConfig:
        """The estimator settings in use."""
        return self.estimator.config

    @config.setter
    def config(self, value: EstimatorConfig) -> None:
        self.estimator.config = value

    def reset(self, cause: str = "") -> None:
        """Restart the estimator (e.g. after a configuration change)."""
        self.estimator.reset(cause)

    def _match(self, names: list[str]) -> Rejection | None:
        if self._cached_names is not None and names == self._cached_names:
            return self._cached_rejection
        rejection: Rejection | None = None
        index = None
        positions: dict[str, int] = {}
        for i, name in enumerate(names):
            if name in positions:
                rejection = Rejection(RejectReason.DUPLICATE_NAME, f"joint name {name!r} repeated")
                break
            positions[name] = i
        if rejection is None:
            missing = [name for name in self.joint_names if name not in positions]
            if missing:
                listed = ", ".join(repr(m) for m in missing)
                rejection = Rejection(RejectReason.MISSING_JOINT, f"joint(s) {listed} missing")
            else:
                index = np.array([positions[name] for name in self.joint_names], dtype=np.intp)
        self._cached_names = list(names)
        self._cached_index = index
        self._cached_rejection = rejection
        return rejection

    def validate(self, msg) -> Rejection | None:
        """Check ``msg`` (a ``sensor_msgs/JointState``) without changing any state."""
        n_names = len(msg.name)
        n_pos = len(msg.position)
        n_vel = len(msg.velocity)
        if n_pos != n_names or (n_vel != 0 and n_vel != n_names):
            vel = f", {n_vel} velocities" if n_vel else ""
            return Rejection(
                RejectReason.LENGTH_MISMATCH, f"{n_names} names, {n_pos} positions{vel}"
            )
        rejection = self._match(msg.name)
        if rejection is not None:
            return rejection
        return None

    def update(self, msg, stamp_ns: int) -> Rejection | None:
        """Validate ``msg``; if valid take it as the sample at ``stamp_ns`` (ns)."""
        rejection = self.validate(msg)
        if rejection is not None:
            return rejection
        index = self._cached_index
        q = self._q_in
        qd_in = self._qd_in
        has_velocity = len(msg.velocity) != 0
        # one pass per array: sum of squares <= max^2 implies every |value| <= max, and it
        # fails for NaN/inf; only then are the values looked at one by one
        limit_sq = self._max_sq
        in_range = take_in_range(_as_float_array(msg.position), index, limit_sq, q)
        if has_velocity:
            in_range &= take_in_range(_as_float_array(msg.velocity), index, limit_sq, qd_in)
        if not in_range:
            rejection = self._range_rejection(q, qd_in if has_velocity else None)
            if rejection is not None:
                return rejection
        return self._take(stamp_ns, has_velocity)

    def _take(self, stamp_ns: int, has_velocity: bool) -> Rejection | None:
        """The estimator step on the gathered, checked ``_q_in`` (and ``_qd_in``)."""
        q = self._q_in
        estimator = self.estimator
        finite = estimator.update(stamp_ns, q, self._qd_in if has_velocity else None)
        # a finite-sum overflow is not a non-finite estimate: then look value by value
        if not (finite or (_all_finite(estimator.qd) and _all_finite(estimator.qdd))):
            estimator.reset("non-finite estimate")
            return Rejection(
                RejectReason.NON_FINITE, "estimated qd/qdd not finite (values too large)"
            )
        self.q[...] = q
        self.velocity_source = "message" if has_velocity else "positions"
        return None

    # -- serialized input: one compiled call for the common message ----------------------

    def read_serialized(self, data: bytes) -> tuple[int, int] | None:
        """Gather and check a serialized JointState with a name list seen (and valid) before.

        Returns the header stamp ``(sec, nanosec)`` and keeps the values for :meth:`take`;
        None when the message is anything else (first of its name list, other encoding,
        invalid, out of range): then read it the general way (``JointStateReader`` and
        :meth:`update`, then :meth:`learn_serialized_names`), which says what is wrong.
        Changes nothing that :meth:`update` would not.
        """
        key = self._serialized_names
        if key is None:
            return None
        status, sec, nanosec, has_velocity = read_known_joint_state(
            np.frombuffer(data, dtype=np.uint8), key, self._cached_index, self._max_sq,
            self._q_in, self._qd_in,
        )
        if status != READ_OK:
            return None
        self._read_velocity = has_velocity
        return sec, nanosec

    def take(self, stamp_ns: int) -> Rejection | None:
        """Take what :meth:`read_serialized` read as the sample at ``stamp_ns`` (ns); as the
        end of :meth:`update` (``non_finite`` if the estimate overflows)."""
        return self._take(stamp_ns, self._read_velocity)

    def learn_serialized_names(self, names_bytes: bytes, names: list[str]) -> None:
        """After :meth:`update` of a message read from bytes: if its names were the ones
        matched without a rejection, messages with these name bytes (``names_bytes``: the
        CDR name sequence, ``JointStateReader.names_bytes``) take :meth:`read_serialized`."""
        if names_bytes and self._cached_rejection is None and names == self._cached_names:
            self._serialized_names = np.frombuffer(names_bytes, dtype=np.uint8)
        else:
            self._serialized_names = None

    def _range_rejection(self, q: np.ndarray, qd: np.ndarray | None) -> Rejection | None:
        """``non_finite`` / ``out_of_range`` for the joints concerned, or None (all fine)."""
        arrays = [("position", q)] + ([("velocity", qd)] if qd is not None else [])
        bad = [
            name
            for name, *values in zip(self.joint_names, *(a for _, a in arrays), strict=True)
            if not all(math.isfinite(v) for v in values)
        ]
        if bad:
            which = ", ".join(repr(b) for b in bad)
            return Rejection(RejectReason.NON_FINITE, f"non-finite value for joint(s) {which}")
        limit = self._max_abs
        for kind, array in arrays:
            for name, v in zip(self.joint_names, array, strict=True):
                if abs(v) > limit:
                    return Rejection(
                        RejectReason.OUT_OF_RANGE,
                        f"joint {name!r} {kind} {v:g} beyond max_abs_joint_value {limit:g}",
                    )
        return None
