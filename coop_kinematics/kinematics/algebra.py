"""The tiny algebra the algorithms are written against, and its three instances.

The matrix-exponential sweep (:mod:`.sweep`) and the relative motion of two robots
(:mod:`coop_kinematics.cooperation.relative`) use only ``+ - *``, negation, ``sin`` and
``cos`` of joint angles, and constants. They are written once against :class:`Algebra` and
run over, as Pinocchio's code generator runs one templated algorithm over doubles and CppAD
scalars:

- :class:`NumericAlgebra`: floats (:data:`FLOATS`, one state) or numpy arrays
  (:data:`ARRAYS`, one entry per state): the reference evaluation, readable and direct;
- :class:`Tracer`: records each operation as a line of straight-line code, folding known
  numbers (products with 0 and 1 vanish), sharing repeated subexpressions (hash-consing)
  and pushing negations outwards; :mod:`.trace` turns the record into a program and
  :mod:`.emit` into Python source (compiled by numba when present);
- :class:`SympyAlgebra`: sympy expressions, the closed forms of :mod:`.symbolic`.

Vectors are lists of 3 scalars, matrices lists of rows; the helpers (:meth:`Algebra.cross`,
:meth:`Algebra.matvec`, ...) are built on the scalar operations, so every algebra inherits
them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

Scalar = Any
Vec = list
Mat = list


class Algebra:
    """Scalar operations (to be given by an instance) and vector helpers built on them.

    Subclasses define ``zero``, ``one``, :meth:`const`, :meth:`add`, :meth:`sub`,
    :meth:`mul`, :meth:`neg`, :meth:`sin`, :meth:`cos`.
    """

    zero: Scalar
    one: Scalar

    def const(self, value: float) -> Scalar:
        """A known number in this algebra."""
        raise NotImplementedError

    def add(self, a: Scalar, b: Scalar) -> Scalar:
        raise NotImplementedError

    def sub(self, a: Scalar, b: Scalar) -> Scalar:
        raise NotImplementedError

    def mul(self, a: Scalar, b: Scalar) -> Scalar:
        raise NotImplementedError

    def neg(self, a: Scalar) -> Scalar:
        raise NotImplementedError

    def sin(self, angle: Scalar) -> Scalar:
        """sin of a joint angle (an input of the algorithm)."""
        raise NotImplementedError

    def cos(self, angle: Scalar) -> Scalar:
        """cos of a joint angle (an input of the algorithm)."""
        raise NotImplementedError

    # -- vectors and matrices ----------------------------------------------------------

    def zeros(self, n: int) -> Vec:
        """A vector of n zeros."""
        return [self.zero] * n

    def identity(self) -> Mat:
        """The 3x3 identity."""
        z, o = self.zero, self.one
        return [[o, z, z], [z, o, z], [z, z, o]]

    def dot(self, a: Sequence[Scalar], b: Sequence[Scalar]) -> Scalar:
        """``a . b``."""
        total = self.mul(a[0], b[0])
        for x, y in zip(a[1:], b[1:], strict=True):
            total = self.add(total, self.mul(x, y))
        return total

    def weighted_sum(self, values: Sequence[Scalar], weights: Sequence[Scalar]) -> Scalar:
        """``sum_i values[i] weights[i]`` (zero for no terms)."""
        return self.dot(values, weights) if values else self.zero

    def cross(self, a: Sequence[Scalar], b: Sequence[Scalar]) -> Vec:
        """``a x b``: Example: ``cross([1, 0, 0], [0, 1, 0]) == [0, 0, 1]``."""
        return [
            self.sub(self.mul(a[1], b[2]), self.mul(a[2], b[1])),
            self.sub(self.mul(a[2], b[0]), self.mul(a[0], b[2])),
            self.sub(self.mul(a[0], b[1]), self.mul(a[1], b[0])),
        ]

    def skew(self, k: Sequence[Scalar]) -> Mat:
        """The cross-product matrix ``{k x}``: ``skew(k) v == cross(k, v)``."""
        z = self.zero
        return [[z, self.neg(k[2]), k[1]], [k[2], z, self.neg(k[0])],
                [self.neg(k[1]), k[0], z]]

    def vadd(self, a: Sequence[Scalar], b: Sequence[Scalar]) -> Vec:
        return [self.add(x, y) for x, y in zip(a, b, strict=True)]

    def vsub(self, a: Sequence[Scalar], b: Sequence[Scalar]) -> Vec:
        return [self.sub(x, y) for x, y in zip(a, b, strict=True)]

    def vneg(self, a: Sequence[Scalar]) -> Vec:
        return [self.neg(x) for x in a]

    def vscale(self, a: Sequence[Scalar], s: Scalar) -> Vec:
        """``a s`` (vector times scalar)."""
        return [self.mul(x, s) for x in a]

    def matvec(self, m: Sequence[Sequence[Scalar]], v: Sequence[Scalar]) -> Vec:
        """``M v``."""
        return [self.dot(row, v) for row in m]

    def matvec_t(self, m: Sequence[Sequence[Scalar]], v: Sequence[Scalar]) -> Vec:
        """``M^T v`` (for a rotation: the base-frame vector v expressed in the frame M)."""
        return [self.dot([m[0][j], m[1][j], m[2][j]], v) for j in range(3)]

    def matmul(self, a: Sequence[Sequence[Scalar]], b: Sequence[Sequence[Scalar]]) -> Mat:
        """``A B`` of 3x3 matrices."""
        return [[self.dot(a[i], [b[0][j], b[1][j], b[2][j]]) for j in range(3)]
                for i in range(3)]

    def transpose(self, m: Sequence[Sequence[Scalar]]) -> Mat:
        return [[m[j][i] for j in range(len(m))] for i in range(len(m[0]))]


class NumericAlgebra(Algebra):
    """Ordinary IEEE arithmetic on floats or numpy arrays (no folding: the reference).

    Example:
        >>> FLOATS.cross([1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        [0.0, 0.0, 1.0]
    """

    zero = 0.0
    one = 1.0

    def __init__(self, sin: Callable[[Any], Any], cos: Callable[[Any], Any]) -> None:
        self._sin = sin
        self._cos = cos

    def const(self, value: float) -> float:
        return float(value)

    def add(self, a: Scalar, b: Scalar) -> Scalar:
        return a + b

    def sub(self, a: Scalar, b: Scalar) -> Scalar:
        return a - b

    def mul(self, a: Scalar, b: Scalar) -> Scalar:
        return a * b

    def neg(self, a: Scalar) -> Scalar:
        return -a

    def sin(self, angle: Scalar) -> Scalar:
        return self._sin(angle)

    def cos(self, angle: Scalar) -> Scalar:
        return self._cos(angle)


#: Python floats: one state.
FLOATS = NumericAlgebra(math.sin, math.cos)
#: numpy arrays with one entry per state: a batch, vectorised over the states.
ARRAYS = NumericAlgebra(np.sin, np.cos)


class SympyAlgebra(NumericAlgebra):
    """sympy expressions: closed forms (see :mod:`coop_kinematics.kinematics.symbolic`).

    Python's operators and sympy's sin/cos (as :class:`NumericAlgebra` with those), with
    constants exact where they are integers."""

    def __init__(self) -> None:
        import sympy

        super().__init__(sympy.sin, sympy.cos)
        self._sympy = sympy
        self.zero = sympy.Integer(0)
        self.one = sympy.Integer(1)

    def const(self, value: float) -> Any:
        number = float(value)
        return self._sympy.Integer(int(number)) if number.is_integer() else \
            self._sympy.Float(number)


# ----------------------------------------------------------------------------- tracer

Value = float | str  # a traced scalar: a known number or the name of a generated variable


def atom(v: Value) -> str:
    """A traced scalar as source text: a variable name, or a number via ``repr(float)``."""
    if isinstance(v, str):
        return v
    text = repr(float(v))
    return f"({text})" if text.startswith("-") else text


class Tracer(Algebra):
    """Records scalar operations as assignments, folding known numbers and sharing repeats.

    Scalars are known numbers (floats) or names of input or generated variables (str).
    Negations are pushed outwards (``a + (-b)`` becomes ``a - b``, ``2 * (-x)`` becomes
    ``-2 * x``) and assignments no output needs are dropped by :meth:`live_lines`.
    ``sin``/``cos`` apply to joint-angle inputs ``q<i>`` only and give the inputs
    ``s<i>``/``c<i>``, which the generated code computes before the straight-line body.

    Example:
        >>> tr = Tracer()
        >>> y = tr.add(tr.mul(2.0, "q0"), tr.mul(0.0, "q1"))
        >>> tr.live_lines([y])
        ('t0 = 2.0 * q0',)
    """

    zero = 0.0
    one = 1.0

    def __init__(self) -> None:
        self._lines: list[tuple[str, str, tuple[str, ...]]] = []  # (name, text, operands)
        self._memo: dict[tuple, str] = {}
        self._negated: dict[str, str] = {}  # name of -x -> name of x

    def const(self, value: float) -> float:
        return float(value)

    def _emit(self, key: tuple, text: str, operands: tuple[str, ...]) -> str:
        name = self._memo.get(key)
        if name is None:
            name = f"t{len(self._lines)}"
            self._lines.append((name, text, operands))
            self._memo[key] = name
        return name

    def _binary(self, op: str, a: Value, b: Value, commutative: bool) -> str:
        x, y = atom(a), atom(b)
        if commutative and y < x:
            x, y = y, x
        operands = tuple(v for v in (a, b) if isinstance(v, str))
        return self._emit((op, x, y), f"{x} {op} {y}", operands)

    def add(self, a: Value, b: Value) -> Value:
        if isinstance(a, float) and isinstance(b, float):
            return a + b
        if a == 0.0:
            return b
        if b == 0.0:
            return a
        if isinstance(b, str) and b in self._negated:
            return self.sub(a, self._negated[b])
        if isinstance(a, str) and a in self._negated:
            return self.sub(b, self._negated[a])
        return self._binary("+", a, b, True)

    def sub(self, a: Value, b: Value) -> Value:
        if isinstance(a, float) and isinstance(b, float):
            return a - b
        if b == 0.0:
            return a
        if a == 0.0:
            return self.neg(b)
        if isinstance(b, str) and b in self._negated:
            return self.add(a, self._negated[b])
        if isinstance(a, str) and a in self._negated:
            return self.neg(self.add(self._negated[a], b))
        return self._binary("-", a, b, False)

    def mul(self, a: Value, b: Value) -> Value:
        if isinstance(a, float) and isinstance(b, float):
            return a * b
        if a == 0.0 or b == 0.0:
            return 0.0
        if a == 1.0:
            return b
        if b == 1.0:
            return a
        if a == -1.0:
            return self.neg(b)
        if b == -1.0:
            return self.neg(a)
        a_neg = isinstance(a, str) and a in self._negated
        b_neg = isinstance(b, str) and b in self._negated
        if a_neg and b_neg:
            return self.mul(self._negated[a], self._negated[b])  # type: ignore[index]
        if a_neg:
            inner = self._negated[a]  # type: ignore[index]
            return self.mul(inner, -b) if isinstance(b, float) else self.neg(self.mul(inner, b))
        if b_neg:
            inner = self._negated[b]  # type: ignore[index]
            return self.mul(-a, inner) if isinstance(a, float) else self.neg(self.mul(a, inner))
        return self._binary("*", a, b, True)

    def neg(self, a: Value) -> Value:
        if isinstance(a, float):
            return -a
        if a in self._negated:
            return self._negated[a]
        name = self._emit(("neg", a), f"-{a}", (a,))
        self._negated[name] = a
        return name

    def sin(self, angle: Value) -> Value:
        return self._trig("s", angle)

    def cos(self, angle: Value) -> Value:
        return self._trig("c", angle)

    @staticmethod
    def _trig(prefix: str, angle: Value) -> Value:
        if isinstance(angle, float):
            return math.sin(angle) if prefix == "s" else math.cos(angle)
        if not (angle.startswith("q") and angle[1:].isdigit()):
            raise ValueError(f"sin/cos are traced for joint-angle inputs q<i> only, not {angle!r}")
        return prefix + angle[1:]

    def live_lines(self, outputs: Sequence[Value]) -> tuple[str, ...]:
        """The assignments needed by ``outputs``, in order, as ``name = text`` lines."""
        live = {v for v in outputs if isinstance(v, str)}
        for name, _, operands in reversed(self._lines):
            if name in live:
                live.update(operands)
        return tuple(f"{name} = {text}" for name, text, _ in self._lines if name in live)
