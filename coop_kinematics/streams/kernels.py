"""The per-sample arithmetic of a robot's input stream, one compiled call each.

For a robot of a handful of joints, the work per JointState is a few hundred floating point
operations; as numpy calls it would cost a dozen calls' fixed overheads. Each function here
is one call instead, compiled by numba when it is enabled
(:func:`coop_kinematics.jit.compiled`, the package's one switch); without
numba the same Python runs as it is and gives the same numbers, more slowly.

- ``estimate_step(stamp_ns, q, qd_in, has_velocity, params, state, work)``: one step of the
  qd/qdd estimator (:class:`~coop_kinematics.streams.estimator.DerivativeEstimator`, whose
  docstring says what is estimated and when it restarts).
- ``estimate_chunk(...)``: :func:`estimate_step` over the rows of a block, in order: the
  same step, so the same numbers as N single calls.
- ``all_finite(values)``: True when every value of a 1-D array is finite;
  ``first_non_finite_row(rows)`` the first row of a 2-D array that is not, ``finite_rows``
  each row's answer.
- ``prepare()``: compile (or load from numba's cache) every kernel now.

The estimator's memory is two arrays the caller owns: ``state`` (int64[6]: samples since the
restart, velocity source of the previous sample (-1 none, 0 positions, 1 message), the
newest three stamps (ns), the step (ns) of the last gap restart) and ``work`` (float64[6, n]:
rows 0-2 the newest three positions, newest first, 3 qd, 4 qdd, 5 the previous qd).
``params`` is float64[3]: 1.0 for ``acceleration_mode == "zero"`` else 0.0, the cutoff (Hz),
the longest step (ns) that does not restart.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from coop_kinematics.jit import compiled, numba_enabled

__all__ = [
    "NON_FINITE",
    "NO_RESET",
    "RESET_BACKWARDS_STAMP",
    "RESET_GAP",
    "RESET_MASK",
    "RESET_REPEATED_STAMP",
    "RESET_VELOCITY_SOURCE",
    "STATE_GAP_NS",
    "STATE_HAD_VELOCITY",
    "STATE_SAMPLES",
    "STATE_T0",
    "WORK_QD",
    "WORK_QDD",
    "all_finite",
    "estimate_chunk",
    "estimate_step",
    "finite_rows",
    "first_non_finite_row",
    "prepare",
]

# estimate_step's result: the restart code in the low bits, NON_FINITE added when the
# estimate overflowed (then the estimator has restarted after this sample)
NO_RESET, RESET_REPEATED_STAMP, RESET_BACKWARDS_STAMP, RESET_GAP, RESET_VELOCITY_SOURCE = range(5)
RESET_MASK = 7
NON_FINITE = 8
STATE_SAMPLES, STATE_HAD_VELOCITY, STATE_T0, _T1, _T2, STATE_GAP_NS = range(6)
WORK_QD, WORK_QDD, _WORK_QD_PREV = 3, 4, 5
_ZERO_ACCELERATION, _CUTOFF_HZ, _MAX_GAP_NS = range(3)


def _all_finite_loop(values):  # pragma: no cover - numba or plain
    """True when every value of the 1-D array ``values`` is finite (compiled loop)."""
    total = 0.0
    for i in range(values.shape[0]):
        total += values[i]
    if math.isfinite(total):
        return True
    for i in range(values.shape[0]):  # noqa: SIM110 - numba compiles loops, not all(...)
        if not math.isfinite(values[i]):
            return False
    return True


_all_finite_compiled = compiled(_all_finite_loop) if numba_enabled() else None


def _all_finite_numpy(values: np.ndarray) -> bool:
    return bool(np.isfinite(values).all())


#: ``all_finite(values)``: True when every value of the 1-D array ``values`` is finite (no
#: NaN, no inf), e.g. False for ``np.array([1.0, np.inf])``. With numba a compiled loop: one
#: sum first, finite for finite values unless they are so large that it overflows, and
#: only then the values one by one; without numba numpy's ``isfinite`` (the same answer; a
#: Python loop over a kinematics row costs tens of microseconds).
all_finite = _all_finite_compiled if numba_enabled() else _all_finite_numpy


def _first_non_finite_row_loop(rows):  # pragma: no cover - numba
    for k in range(rows.shape[0]):
        if not _all_finite_compiled(rows[k]):
            return k
    return -1


def _first_non_finite_row_numpy(rows: np.ndarray) -> int:
    finite = np.isfinite(rows).all(axis=1)
    return -1 if finite.all() else int(np.argmin(finite))


#: ``first_non_finite_row(rows)``: the first row (of a 2-D array) holding a NaN or inf, or
#: -1: a compiled loop of :func:`all_finite` with numba, numpy's ``isfinite`` without (the
#: same answer; a Python loop over the rows would be slow).
first_non_finite_row = (compiled(_first_non_finite_row_loop) if numba_enabled()
                        else _first_non_finite_row_numpy)


def _finite_rows_loop(rows, out):  # pragma: no cover - numba
    for k in range(rows.shape[0]):
        out[k] = _all_finite_compiled(rows[k])


def _finite_rows_numpy(rows: np.ndarray, out: np.ndarray) -> None:
    np.isfinite(rows).all(axis=1, out=out)


#: ``finite_rows(rows, out)``: ``out[k]`` (bool) True when row k of the 2-D array ``rows``
#: holds no NaN or inf: a compiled loop of :func:`all_finite` with numba, numpy's
#: ``isfinite`` without.
finite_rows = compiled(_finite_rows_loop) if numba_enabled() else _finite_rows_numpy


@compiled
def estimate_step(stamp_ns, q, qd_in, has_velocity, params, state,
                  work):  # pragma: no cover - numba or plain
    """One estimator step at ``stamp_ns`` (ns) from positions ``q`` (and ``qd_in``).

    Inputs: ``q``, ``qd_in`` float64 (n,) in model order (``qd_in`` read only when
    ``has_velocity``); ``params``, ``state``, ``work`` as in the module docstring, updated in
    place (``work[3]`` = qd, ``work[4]`` = qdd of this sample). Returns the restart code
    (``NO_RESET``, ``RESET_REPEATED_STAMP``, ``RESET_BACKWARDS_STAMP``, ``RESET_GAP``,
    ``RESET_VELOCITY_SOURCE``: why this sample restarted the estimator) plus ``NON_FINITE``
    when qd or qdd is not finite; the estimator then restarts after this sample (its next
    sample is a first one).
    """
    n = q.shape[0]
    reset = NO_RESET
    velocity_flag = 1 if has_velocity else 0
    if state[STATE_SAMPLES] > 0:
        dt_ns = stamp_ns - state[STATE_T0]
        if dt_ns <= 0:
            reset = RESET_REPEATED_STAMP if dt_ns == 0 else RESET_BACKWARDS_STAMP
        elif dt_ns > params[_MAX_GAP_NS]:
            reset = RESET_GAP
            state[STATE_GAP_NS] = dt_ns
        elif velocity_flag != state[STATE_HAD_VELOCITY]:
            reset = RESET_VELOCITY_SOURCE
        if reset != NO_RESET:
            state[STATE_SAMPLES] = 0
    state[STATE_HAD_VELOCITY] = velocity_flag
    k = state[STATE_SAMPLES]
    state[_T2] = state[_T1]
    state[_T1] = state[STATE_T0]
    state[STATE_T0] = stamp_ns
    t0, t1, t2 = state[STATE_T0], state[_T1], state[_T2]
    qd = work[WORK_QD]
    qdd = work[WORK_QDD]
    qd_prev = work[_WORK_QD_PREV]
    if has_velocity:
        for i in range(n):
            qd[i] = qd_in[i]
    else:
        for i in range(n):
            work[2, i] = work[1, i]
            work[1, i] = work[0, i]
            work[0, i] = q[i]
        if k == 0:
            for i in range(n):
                qd[i] = 0.0
        elif k == 1:  # two-point difference
            scale = 1e9 / (t0 - t1)
            for i in range(n):
                qd[i] = (work[0, i] - work[1, i]) * scale
        else:  # derivative at t0 of the quadratic through the last three samples
            h2 = (t0 - t1) * 1e-9
            h1 = (t1 - t2) * 1e-9
            c0 = (2.0 * h2 + h1) / (h2 * (h1 + h2))
            c1 = -(h1 + h2) / (h1 * h2)
            c2 = h2 / (h1 * (h1 + h2))
            for i in range(n):
                qd[i] = work[0, i] * c0 + c1 * work[1, i] + c2 * work[2, i]
    cutoff_hz = params[_CUTOFF_HZ]
    if params[_ZERO_ACCELERATION] != 0.0 or k == 0:
        for i in range(n):
            qdd[i] = 0.0
    else:
        dt = (t0 - t1) * 1e-9
        filtered = k > 1 and cutoff_hz != 0.0  # the filter starts at the first difference
        # low-pass discretised exactly for a step dt: a_k = 1 - exp(-2 pi f_c dt_k)
        alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt) if filtered else 1.0
        for i in range(n):
            raw = (qd[i] - qd_prev[i]) / dt  # r_k = (qd_k - qd_{k-1}) / dt_k
            qdd[i] = qdd[i] + (raw - qdd[i]) * alpha if filtered else raw
    total = 0.0
    for i in range(n):
        qd_prev[i] = qd[i]
        total += qd[i] + qdd[i]
    state[STATE_SAMPLES] = k + 1
    if not math.isfinite(total):  # NaN/inf, or finite values whose sum overflows
        for i in range(n):
            if not (math.isfinite(qd[i]) and math.isfinite(qdd[i])):
                state[STATE_SAMPLES] = 0  # these values must not seed the next estimate
                state[STATE_HAD_VELOCITY] = -1
                return reset + NON_FINITE
    return reset


@compiled
def estimate_chunk(stamps, q, qd_in, has_velocity, params, state, work, qd_out, qdd_out,
                   codes):  # pragma: no cover - numba or plain
    """:func:`estimate_step` on the rows of a block, in order.

    Inputs: ``stamps`` int64 (N,), ``q`` and ``qd_in`` float64 (N, n), ``has_velocity`` bool
    (N,); ``params``, ``state``, ``work`` as for :func:`estimate_step`. Writes row k's qd and
    qdd to ``qd_out[k]`` and ``qdd_out[k]`` and its result code to ``codes[k]`` (int64).
    """
    for k in range(stamps.shape[0]):
        codes[k] = estimate_step(stamps[k], q[k], qd_in[k], has_velocity[k], params, state,
                                 work)
        for i in range(q.shape[1]):
            qd_out[k, i] = work[WORK_QD, i]
            qdd_out[k, i] = work[WORK_QDD, i]


@functools.cache
def prepare() -> None:
    """Compile (or load from numba's cache) every kernel now, not at the first message.

    The signatures are those the streams use: writable and read-only float64 sources
    (``np.frombuffer`` of a message's bytes is read-only).
    """
    writable = np.zeros(1)
    read_only = np.frombuffer(bytes(8), dtype=np.float64)
    params = np.array([0.0, 1.0, 1.0])
    for source in (writable, read_only):
        estimate_step(1, source, source, True, params, np.zeros(6, dtype=np.int64),
                      np.zeros((6, 1)))
    all_finite(writable)
    first_non_finite_row(np.zeros((1, 1)))
    finite_rows(np.zeros((1, 1)), np.zeros(1, dtype=np.bool_))
    block = np.zeros((1, 1))
    estimate_chunk(np.ones(1, dtype=np.int64), block, block, np.ones(1, dtype=np.bool_),
                   params, np.zeros(6, dtype=np.int64), np.zeros((6, 1)), np.zeros((1, 1)),
                   np.zeros((1, 1)), np.zeros(1, dtype=np.int64))
