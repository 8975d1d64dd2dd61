"""``relative.csv``: one row per pair, every number under a named column, written by numpy.

Python's float formatting costs about half a microsecond per number here: 86 numbers for
each of 600,000 pairs (ten minutes at 1 kHz) would take longer than the whole analysis may.
So the text is made by one compiled loop over a whole chunk (numba when enabled:
``coop_kinematics.jit.compiled``; without numba the same loop runs as plain
Python, giving the same text, far more slowly), about 30 ns per number: the decimal
exponent from the double's exponent bits, the 17 digits as two 32-bit halves written from
a table of four-digit groups (test/test_analysis_csv_format.py holds the text byte for byte
to the earlier digit-by-digit loop):

- floats: 17 significant digits in scientific notation, fixed width,
  ``' 1.2345678901234567e-005'`` (a space or ``-``, 16 decimals, a three-digit exponent);
  the digits come from scaling by powers of ten in float64, so the last digit may differ
  from the exact decimal expansion by a unit or two: the value read back is within about
  5e-16 relative of the double written (the MCAP holds the exact doubles); ``-0.0`` is
  written as ``0``;
- integers (stamps and skews in ns): right-aligned in 20 characters, padded with spaces.

Every parser that reads numbers (Python's ``float``/``int``, ``csv`` + conversion, numpy,
pandas, spreadsheets) accepts the leading spaces.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import BinaryIO

import numpy as np

from coop_kinematics.jit import compiled

__all__ = ["FLOAT_WIDTH", "INT_WIDTH", "format_block", "format_rows", "prepare",
           "write_header"]

FLOAT_WIDTH = 24
INT_WIDTH = 20
_DIGITS = np.frombuffer("".join(f"{k:02d}" for k in range(100)).encode(), dtype=np.uint8)
_DIGITS4 = np.frombuffer("".join(f"{k:04d}" for k in range(10000)).encode(), dtype=np.uint8)
_POWERS = 10.0 ** np.arange(-300, 301)  # exact or correctly rounded: float(f"1e{k}")


@compiled
def _power10(k):  # pragma: no cover - numba or plain
    """10.0**k as the nearest double (a table for |k| <= 300, else a product of two)."""
    if -300 <= k <= 300:
        return _POWERS[k + 300]
    half = k // 2
    return _POWERS[half + 300] * _POWERS[k - half + 300]


@compiled
def _binary_exponent(a):  # pragma: no cover - numba or plain
    """``math.frexp(a)[1] - 1`` of a finite ``a > 0``, from the bits for a normal double."""
    biased = (np.float64(a).view(np.int64) >> 52) & 0x7FF
    if biased == 0:  # subnormal
        return math.frexp(a)[1] - 1
    return biased - 1023


@compiled
def _four_digits(row, at, value):  # pragma: no cover - numba or plain
    """``row[at:at + 4]`` = the four decimal digits of ``0 <= value < 10000``."""
    k = 4 * value
    row[at] = _DIGITS4[k]
    row[at + 1] = _DIGITS4[k + 1]
    row[at + 2] = _DIGITS4[k + 2]
    row[at + 3] = _DIGITS4[k + 3]


@compiled
def _format_into(ints, floats, out):  # pragma: no cover - numba or plain
    """Row i of ``out`` (uint8, ``20 + 1`` per int column then ``24 + 1`` per float column,
    commas between, ``\\n`` at the end) = the text of ``ints[i]`` then ``floats[i]``.

    The digits are written from tables of two and four digits: a float's 17 digits as
    one leading digit and four groups of four (two of them from each 32-bit half of the
    17-digit integer), an integer's four at a time."""
    zero = 48
    for i in range(out.shape[0]):
        row = out[i]
        pos = 0
        for j in range(ints.shape[1]):
            v = ints[i, j]
            a = -v if v < 0 else v
            for k in range(INT_WIDTH):
                row[pos + k] = 32
            k = INT_WIDTH - 1
            while a >= 10000:
                _four_digits(row, pos + k - 3, a % 10000)
                a //= 10000
                k -= 4
            if a >= 100:
                pair = 2 * (a % 100)
                a //= 100
                row[pos + k] = _DIGITS[pair + 1]
                row[pos + k - 1] = _DIGITS[pair]
                k -= 2
            if a >= 10:
                row[pos + k] = _DIGITS[2 * a + 1]
                row[pos + k - 1] = _DIGITS[2 * a]
                k -= 2
            else:
                row[pos + k] = zero + a
                k -= 1
            if v < 0:
                row[pos + k] = 45
            pos += INT_WIDTH
            row[pos] = 44
            pos += 1
        for j in range(floats.shape[1]):
            x = floats[i, j]
            a = abs(x)
            exponent = 0
            digits = 0
            if a != 0.0:
                # decimal exponent from the binary one, corrected by one comparison each way
                # (e * 78913) >> 18 is floor(e * 0.30102999566398120) for |e| < 1100
                exponent = (_binary_exponent(a) * 78913) >> 18
                if a >= _power10(exponent + 1):
                    exponent += 1
                elif a < _power10(exponent):
                    exponent -= 1
                first = -exponent // 2
                mantissa = a * _power10(first) * _power10(-exponent - first)  # in [1, 10)
                digits = int(np.rint(mantissa * 1e16))
                if digits >= 100000000000000000:
                    digits = int(np.rint(digits / 10.0))
                    exponent += 1
                elif digits < 10000000000000000:
                    digits *= 10
                    exponent -= 1
            out_sign = 45 if x < 0.0 else 32
            row[pos] = out_sign
            low = np.uint32(digits % 100000000)  # digits 10..17
            high = np.uint32(digits // 100000000)  # digits 1..9
            _four_digits(row, pos + 15, low % np.uint32(10000))
            _four_digits(row, pos + 11, low // np.uint32(10000))
            _four_digits(row, pos + 7, high % np.uint32(10000))
            high //= np.uint32(10000)
            _four_digits(row, pos + 3, high % np.uint32(10000))
            row[pos + 1] = zero + high // np.uint32(10000)  # the leading digit
            row[pos + 2] = 46
            row[pos + 19] = 101
            row[pos + 20] = 45 if exponent < 0 else 43
            e = -exponent if exponent < 0 else exponent
            row[pos + 21] = zero + e // 100
            row[pos + 22] = _DIGITS[2 * (e % 100)]
            row[pos + 23] = _DIGITS[2 * (e % 100) + 1]
            pos += FLOAT_WIDTH
            row[pos] = 44
            pos += 1
        row[pos - 1] = 10


def format_block(ints: np.ndarray, floats: np.ndarray) -> np.ndarray:
    """:func:`format_rows` as a (N, line length) uint8 array (what a file's ``write``
    takes as it is, without a copy into ``bytes``)."""
    ints = np.ascontiguousarray(ints, dtype=np.int64)
    floats = np.ascontiguousarray(floats, dtype=np.float64)
    count = ints.shape[0]
    line = (INT_WIDTH + 1) * ints.shape[1] + (FLOAT_WIDTH + 1) * floats.shape[1]
    out = np.empty((count, line), dtype=np.uint8)
    if line:
        _format_into(ints, floats, out)
    return out


def format_rows(ints: np.ndarray, floats: np.ndarray) -> bytes:
    """CSV text of N rows (lines ending in ``\\n``): the int64 columns ``ints`` (N, Ci),
    then the float64 columns ``floats`` (N, Cf), all finite."""
    return format_block(ints, floats).tobytes()


def prepare() -> None:
    """Compile (or load from numba's cache) the formatting kernel now."""
    _format_into(np.zeros((1, 1), dtype=np.int64), np.ones((1, 1)),
                 np.empty((1, INT_WIDTH + FLOAT_WIDTH + 2), dtype=np.uint8))


def write_header(stream: BinaryIO, names: Sequence[str]) -> None:
    """The header line."""
    stream.write((",".join(names) + "\n").encode())
