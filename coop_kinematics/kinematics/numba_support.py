"""Compiled helpers of the generated batch evaluators (imported only when numba is used).

What the batch loop of :mod:`.emit` spends its time on besides arithmetic: ``sin``/``cos``
of every rotation joint. The C library's ``sincos`` is a scalar call
  (about 20 ns here); :func:`sincos_into` computes both for a whole block of angles in a
  loop LLVM turns into SIMD code: Cody-Waite reduction by pi/2 (three-part pi/2, its
  products exact for ``|x| <= SINCOS_REDUCTION_LIMIT``), Taylor polynomials on
  ``|r| <= pi/4`` (truncation below 2e-19 relative), quadrant by ``n mod 4``. Angles
  beyond the limit, infinities and NaN go to ``math.sin``/``math.cos``. Agreement with the
  C library: within a few units in the last place (test/test_fast_batch.py checks it).

(A software prefetch of the output rows a few states ahead was here: 5-10 % on the Panda's
batch, 2026-12-25, which the batch target does not need, and it took numba internals.)

No ``fastmath`` beyond ``contract``: the results are ordinary IEEE arithmetic.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
from numba import njit

# pi to 64 digits: more than the 120 bits that pi/2 = P1 + P2 + P3 holds (to 2e-37).
_PI_DIGITS = "3.141592653589793238462643383279502884197169399375105820974944592"
_PI = Fraction(_PI_DIGITS)
_SPLIT_BITS = 33  # n * P1 and n * P2 are exact for integers |n| < 2**(53 - 33)


def _split_half_pi() -> tuple[float, float, float]:
    """pi/2 as P1 + P2 + P3: P1 and P2 with 33 significant bits each, P3 a double."""
    half_pi = _PI / 2
    parts = []
    rest = half_pi
    for _ in range(2):
        exponent = math.floor(math.log2(float(rest)))  # rest in [2**e, 2**(e + 1))
        scale = Fraction(2) ** (_SPLIT_BITS - 1 - exponent)
        part = Fraction(math.floor(rest * scale)) / scale
        parts.append(float(part))  # exact: 33 bits
        rest -= part
    return parts[0], parts[1], float(rest)


HALF_PI_1, HALF_PI_2, HALF_PI_3 = _split_half_pi()
TWO_OVER_PI = float(2 / _PI)
#: Beyond this |x| (rad) the C library is used: |n| < 2**19 keeps the reduction exact.
SINCOS_REDUCTION_LIMIT = 2.0**19
#: Taylor coefficients: sin r = r * sum SIN_TAYLOR[k] r^(2k), cos r = sum COS_TAYLOR[k] r^(2k).
SIN_TAYLOR = tuple(float(Fraction((-1) ** k, math.factorial(2 * k + 1))) for k in range(9))
COS_TAYLOR = tuple(float(Fraction((-1) ** k, math.factorial(2 * k))) for k in range(10))


@njit(nogil=True, inline="always", error_model="numpy", fastmath={"contract"})
def _horner(r2: float, coefficients: tuple) -> float:
    total = coefficients[len(coefficients) - 1]
    for k in range(len(coefficients) - 2, -1, -1):
        total = total * r2 + coefficients[k]
    return total


@njit(nogil=True, error_model="numpy", fastmath={"contract"})
def sincos_into(angles: np.ndarray, sines: np.ndarray, cosines: np.ndarray) -> None:
    """``sines[i], cosines[i] = sin(angles[i]), cos(angles[i])`` for every i (1-D arrays).

    ``sines`` and ``cosines`` may be longer than ``angles``; the extra entries are left.
    """
    count = angles.shape[0]
    for i in range(count):  # branch-free: vectorised
        x = angles[i]
        n = math.floor(x * TWO_OVER_PI + 0.5)  # nearest quarter turn
        r = ((x - n * HALF_PI_1) - n * HALF_PI_2) - n * HALF_PI_3  # |r| <= pi/4
        r2 = r * r
        sin_r = r * _horner(r2, SIN_TAYLOR)
        cos_r = _horner(r2, COS_TAYLOR)
        quadrant = np.int64(n) & 3  # x = n pi/2 + r
        a = cos_r if quadrant & 1 else sin_r
        b = sin_r if quadrant & 1 else cos_r
        sines[i] = -a if quadrant & 2 else a
        cosines[i] = -b if (quadrant + 1) & 2 else b
    for i in range(count):  # rare: large angles, inf, NaN
        x = angles[i]
        if not abs(x) <= SINCOS_REDUCTION_LIMIT:
            sines[i] = math.sin(x)
            cosines[i] = math.cos(x)
