"""Checks of JointState-like input against a robot's joint names (no ROS, no I/O).

What this module offers:

- ``RejectReason``: the reason codes (``str`` enum; the value is the diagnostics key) under
  which an input is refused: ``missing_joint``, ``length_mismatch``, ``duplicate_name``,
  ``non_finite``, ``out_of_range``, ``non_finite_result``, ``malformed``.
- ``Rejection(reason, detail)``: a refused input; ``detail`` is one line saying exactly what
  was wrong (e.g. ``"joint(s) 'q2' missing"``).
- ``JointStateValidator(joint_names, max_abs_value=1e6)``: ``validate(names, positions,
  velocities)`` returns None and leaves the values in model order in ``validator.q`` (and
  ``validator.qd`` when velocities were given), or returns a ``Rejection``.

Inputs: ``names`` a list or tuple of str (other sequences are copied to a list);
``positions`` and ``velocities`` float64 numpy arrays, ``array.array('d')`` (what rclpy gives),
or lists of numbers; ``velocities`` may be empty (or None): then there are none.

Rules (like robot_state_publisher: joints matched by name in any order, names the model does
not have are ignored), checked in this order, the first that applies is the answer:

1. ``length_mismatch``: ``len(positions) != len(names)``, or velocities are given and
   ``len(velocities) != len(names)``; detail ``"3 names, 2 positions"`` or
   ``"3 names, 3 positions, 1 velocities"``. Efforts are not used and not checked.
2. ``duplicate_name``: a name occurs twice anywhere in ``names``; detail
   ``"joint name 'q2' repeated"`` (the first repeated one).
3. ``missing_joint``: model joints not in ``names``; detail ``"joint(s) 'q2', 'q3' missing"``
   (model order).
4. ``malformed``: positions or velocities that are not numbers (a list holding a string);
   detail ``"position values are not numbers: <the conversion error>"``.
5. ``non_finite``: a position or velocity of a model joint is NaN or infinite (values of
   ignored joints are not looked at); detail ``"non-finite value for joint(s) 'q2'"``
   (every such joint, model order), also when another joint is out of range.
6. ``out_of_range``: a position or velocity of a model joint is finite but larger in
   magnitude than ``max_abs_value`` (rad, m, rad/s, m/s; default 1e6; the bound itself is
   accepted): sin(1e300) is a number, but not a joint angle. Detail
   ``"joint 'q2' position -1.5e+06 beyond max_abs_joint_value 1e+06"``: the first such joint
   in model order, positions before velocities (the name of the nodes' parameter).

``non_finite_result`` and ``malformed`` serialized bytes are produced by the callers (a
computation from a valid state that overflows; bytes that are not a JointState).

Cost: the name-to-index match is cached, so an input repeating the previous input's name
list costs one list comparison; the gather and the bound are a few numpy calls per array
(``np.take``, ``abs(v) <= max_abs_value``); rules 5 and 6 look at values one by one only
when that fails. The nodes' serialized input with a known name list does not come here: the
compiled reader (``joint_state_cdr.read_known_joint_state``) gathers and bounds it with
``index`` and ``range_limit_sq``.
"""

from __future__ import annotations

import array
import enum
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["BlockCheck", "JointStateValidator", "RejectReason", "Rejection", "float_values"]

_EMPTY = np.zeros(0)
_EMPTY.flags.writeable = False


class RejectReason(enum.StrEnum):
    """Why an input was refused (the value is the diagnostics key).

    Example:
        >>> RejectReason.MISSING_JOINT.value
        'missing_joint'
    """

    MISSING_JOINT = "missing_joint"
    LENGTH_MISMATCH = "length_mismatch"
    DUPLICATE_NAME = "duplicate_name"
    NON_FINITE = "non_finite"
    OUT_OF_RANGE = "out_of_range"
    NON_FINITE_RESULT = "non_finite_result"  # the kinematics of a valid state overflowed
    MALFORMED = "malformed"  # not a JointState (bytes), or values that are not numbers


@dataclass(frozen=True, slots=True)
class Rejection:
    """A refused input: reason code and one line saying exactly what was wrong.

    Example:
        >>> Rejection(RejectReason.MISSING_JOINT, "joint(s) 'q3' missing").reason.value
        'missing_joint'
    """

    reason: RejectReason
    detail: str


def float_values(values: Any) -> np.ndarray:
    """A float64 numpy array of ``values``, without a copy where possible.

    Input: a numpy array (returned as is when float64, else converted), an
    ``array.array('d')`` (viewed, no copy), a list or tuple of numbers, or None (empty).
    Raises TypeError or ValueError when the values are not numbers.

    Example:
        >>> float_values(array.array("d", [1.0, 2.0])).tolist()
        [1.0, 2.0]
    """
    if isinstance(values, np.ndarray):
        return values if values.dtype == np.float64 else values.astype(np.float64)
    if values is None or len(values) == 0:
        return _EMPTY
    if isinstance(values, array.array) and values.typecode == "d":
        return np.frombuffer(values, dtype=np.float64)
    return np.asarray(values, dtype=np.float64)


def _numbers(values: Any, ndim: int = 1) -> np.ndarray | str:
    """``float_values(values)`` with ``ndim`` dimensions, or the text saying why not."""
    try:
        array_values = float_values(values)
    except (TypeError, ValueError) as exc:
        return f"are not numbers: {exc}"
    if array_values.ndim != ndim and not (ndim == 2 and array_values.size == 0):
        return f"have {array_values.ndim} dimensions, not {ndim}"
    return array_values


def _length_mismatch(n_names: int, n_pos: int, n_vel: int) -> Rejection:
    vel = f", {n_vel} velocities" if n_vel else ""
    return Rejection(RejectReason.LENGTH_MISMATCH, f"{n_names} names, {n_pos} positions{vel}")


@dataclass(slots=True)
class BlockCheck:
    """What :meth:`JointStateValidator.validate_block` found for N inputs.

    ``q``, ``qd`` (N, n) the values in model order (rows of refused inputs may hold anything;
    ``qd`` rows without velocities are 0), ``has_velocity`` (N,) bool, ``accepted`` (N,) bool,
    ``rejections`` the refused rows as ``(row, Rejection)`` in row order.
    """

    q: np.ndarray
    qd: np.ndarray
    has_velocity: np.ndarray
    accepted: np.ndarray
    rejections: list[tuple[int, Rejection]]


class JointStateValidator:
    """Validate JointState-like input against a model's joint names (see the module doc).

    Inputs: ``joint_names`` the model's joint names in model order (``robot.joint_names``;
    no duplicates, ValueError otherwise), ``max_abs_value`` the largest accepted magnitude
    (settable; finite, > 0).

    After ``validate`` returned None: ``q`` (n,) holds the positions in model order,
    ``has_velocity`` says whether velocities were given and then ``qd`` (n,) holds them.
    Both arrays are overwritten by the next call (also by a refused one): copy what you keep.

    For compiled readers of serialized messages (which gather and bound the values
    themselves): ``index`` is the model-joint -> input-position index of the last name list
    when that list matched (else None), ``range_limit_sq`` the bound on a sum of squares.

    Example:
        >>> v = JointStateValidator(("q1", "q2"))
        >>> v.validate(["q2", "x", "q1"], [0.2, 9.0, 0.1], []) is None
        True
        >>> v.q.tolist(), v.has_velocity
        ([0.1, 0.2], False)
        >>> v.validate(["q1"], [0.0], []).detail
        "joint(s) 'q2' missing"
    """

    def __init__(self, joint_names: Sequence[str], max_abs_value: float = 1.0e6) -> None:
        self.joint_names = tuple(joint_names)
        if len(set(self.joint_names)) != len(self.joint_names):
            raise ValueError(f"duplicate joint names in model: {self.joint_names}")
        self.n = len(self.joint_names)
        self.q = np.zeros(self.n)
        self.qd = np.zeros(self.n)
        self.has_velocity = False
        self.index: np.ndarray | None = None
        self._cached_names: list[str] | tuple[str, ...] | None = None
        self._cached_rejection: Rejection | None = None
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
        # the compiled pass compares sums of squares; capped so that an infinite sum (a
        # NaN/inf value, or squares beyond the float range) always takes the exact check
        self.range_limit_sq = min(self._max_abs * self._max_abs, sys.float_info.max)

    def match(self, names: Sequence[str]) -> Rejection | None:
        """Rules 2 and 3 for a name list (cached: a repeated list costs one comparison).

        Sets ``index`` (None when the list is refused). Returns the rejection or None.
        """
        if not isinstance(names, list | tuple):
            names = list(names)
        if names == self._cached_names:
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
        self._cached_names = names if isinstance(names, tuple) else list(names)
        self.index = index
        self._cached_rejection = rejection
        return rejection

    @property
    def last_names(self) -> list[str] | tuple[str, ...] | None:
        """The name list of the latest input checked (None before any): the joint names in
        flight, which a model rebuilt from a new robot_description must find."""
        return self._cached_names

    def matched(self, names: Sequence[str]) -> bool:
        """True when ``names`` is the name list matched last and it was valid (``index`` is
        its index): a compiled reader may then gather inputs with this list itself."""
        return self.index is not None and names == self._cached_names

    def validate(self, names: Sequence[str], positions: Any, velocities: Any) -> Rejection | None:
        """Check one input (rules 1-6); None when valid, with the values in ``q`` / ``qd``."""
        n_names = len(names)
        n_pos = 0 if positions is None else len(positions)
        n_vel = 0 if velocities is None else len(velocities)
        if n_pos != n_names or (n_vel != 0 and n_vel != n_names):
            return _length_mismatch(n_names, n_pos, n_vel)
        rejection = self.match(names)
        if rejection is not None:
            return rejection
        has_velocity = n_vel != 0
        position_values = _numbers(positions)
        if position_values.__class__ is str:
            return Rejection(RejectReason.MALFORMED, f"position values {position_values}")
        q = self.q
        np.take(position_values, self.index, out=q)
        qd = None
        if has_velocity:
            velocity_values = _numbers(velocities)
            if velocity_values.__class__ is str:
                return Rejection(RejectReason.MALFORMED, f"velocity values {velocity_values}")
            qd = self.qd
            np.take(velocity_values, self.index, out=qd)
        self.has_velocity = has_velocity
        limit = self._max_abs
        with np.errstate(invalid="ignore"):  # NaN fails <=: rules 5-6 then name it
            if not ((np.abs(q) <= limit).all() and (qd is None or (np.abs(qd) <= limit).all())):
                return self.range_rejection(q, qd)
        return None

    def validate_block(self, names: Sequence[str], positions: Any, velocities: Any = None,
                       has_velocity: Any = None) -> BlockCheck:
        """Rules 1-6 for N inputs sharing one name list: the same answers as N ``validate``.

        Inputs: ``positions`` (N, m) and ``velocities`` (N, m') or None: numbers (a block
        comes from messages' float64 arrays; anything that is not a 2-D array of numbers
        raises ValueError: check such input with ``validate``). ``has_velocity`` (N,) bool:
        which rows carry velocities (None: every row when ``velocities`` is given with
        m' > 0, else none); the other rows' velocities are ignored. Returns a
        :class:`BlockCheck` (new arrays; ``validator.q``/``qd`` are not touched).

        Example:
            >>> v = JointStateValidator(("a",))
            >>> check = v.validate_block(["a"], [[0.5], [float("nan")]])
            >>> check.accepted.tolist(), check.rejections[0][1].detail
            ([True, False], "non-finite value for joint(s) 'a'")
        """
        position_values = np.asarray(positions, dtype=np.float64)
        count = position_values.shape[0] if position_values.ndim else 0
        if position_values.ndim != 2:
            if position_values.size:
                raise ValueError(f"positions must be (N, m), got shape {position_values.shape}")
            position_values = position_values.reshape(count, 0)
        if velocities is None:
            velocity_values = np.zeros((count, 0))
        else:
            velocity_values = np.asarray(velocities, dtype=np.float64)
            if velocity_values.size == 0:
                velocity_values = velocity_values.reshape(count, 0)
            if velocity_values.ndim != 2 or velocity_values.shape[0] != count:
                raise ValueError(f"velocities must be ({count}, m'), got shape "
                                 f"{velocity_values.shape}")
        n_vel = velocity_values.shape[1]
        if has_velocity is None:
            has = np.full(count, n_vel > 0)
        else:
            has = np.asarray(has_velocity, dtype=bool) & (n_vel > 0)
            if has.shape != (count,):
                raise ValueError(f"has_velocity must be ({count},), got shape {has.shape}")
        check = BlockCheck(np.zeros((count, self.n)), np.zeros((count, self.n)), has,
                           np.zeros(count, dtype=bool), [])
        n_names = len(names)
        n_pos = position_values.shape[1]
        # rule 1, then rules 2-3 for the rows that passed it (one name list for all)
        if n_pos != n_names:
            length_bad = np.ones(count, dtype=bool)
        else:
            length_bad = has & (n_vel != n_names)
        name_rejection = self.match(names) if not length_bad.all() else None
        if length_bad.any() or name_rejection is not None:
            for k in range(count):
                if length_bad[k]:
                    rejection = _length_mismatch(n_names, n_pos, n_vel if has[k] else 0)
                else:
                    rejection = name_rejection
                if rejection is not None:
                    check.rejections.append((k, rejection))
            if name_rejection is not None or length_bad.all():
                return check
        # rules 5-6: every model value finite and within the bound (NaN fails <=)
        index = self.index
        ok = ~length_bad
        limit = self._max_abs
        np.take(position_values, index, axis=1, out=check.q)
        with np.errstate(invalid="ignore"):
            ok &= (np.abs(check.q) <= limit).all(axis=1)
            if has.all():
                np.take(velocity_values, index, axis=1, out=check.qd)
                ok &= (np.abs(check.qd) <= limit).all(axis=1)
            elif has.any():
                check.qd[has] = velocity_values[has][:, index]
                ok &= ~has | (np.abs(check.qd) <= limit).all(axis=1)
        check.accepted[:] = ok
        range_bad = ~ok & ~length_bad
        for k in np.flatnonzero(range_bad).tolist():
            rejection = self.range_rejection(check.q[k], check.qd[k] if has[k] else None)
            assert rejection is not None  # some value failed the exact test above
            check.rejections.append((k, rejection))
        if length_bad.any():
            check.rejections.sort(key=lambda item: item[0])
        return check

    def range_rejection(self, q: np.ndarray, qd: np.ndarray | None) -> Rejection | None:
        """Rules 5 and 6 on gathered values (model order): the rejection, or None if fine."""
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
        for kind, values in arrays:
            for name, v in zip(self.joint_names, values, strict=True):
                if abs(v) > limit:
                    return Rejection(
                        RejectReason.OUT_OF_RANGE,
                        f"joint {name!r} {kind} {v:g} beyond max_abs_joint_value {limit:g}",
                    )
        return None
