"""Straight-line evaluators generated per robot: the fast path of :mod:`.chain`.

The reference (:mod:`coop_kinematics.kinematics.chain`) sweeps the chain with generic
numpy arrays. Here the same sweep (seed 000 eqs. 10-16 and 29-31, seed 001 eq. 46) is
run once, at generation time, over *traced* scalars: every joint axis, point and
zero-configuration frame is a known number, so products with 0 and 1 disappear
(axis-aligned joints cost almost nothing), equal subexpressions are computed once
(hash-consing), and what remains is a list of scalar assignments in ``sin(q_i)``,
``cos(q_i)``, ``q_i``, ``qd_i`` and ``qdd_i``. That list becomes Python source:

- ``evaluate_python(q, qd, qdd)`` -- floats in (lists), a tuple of every output out;
- ``evaluate_python_into(q, qd, qdd, out)`` -- the same, packed into a float64 buffer;
- ``evaluate_into(q, qd, qdd, out)`` -- numpy arrays in, fills the flat ``out``;
- ``evaluate_batch_into(Q, QD, QDD, OUT)`` -- a loop over N rows (numba, blocks of
  ``BATCH_BLOCK`` states: see :func:`_numba_batch`), or the same assignments over numpy
  columns (``evaluate_numpy_batch``).

Under numba (optional, ``pip install numba``) the ``_into`` functions are compiled with
``cache=True`` from a module file written to a per-user cache directory and named by
a hash of the generated source (the source is a function of the model's numbers only).
Without numba, or with ``COOP_KINEMATICS_NO_NUMBA=1``, the same source runs as plain
Python / numpy: the same operations in the same order (numba may fuse a multiply and an
add, ``fastmath={'contract'}``; its batch loop takes sin/cos from the vectorised
:func:`~coop_kinematics.kinematics.numba_support.sincos_into`, within a few units in the last
place of the C library's), so the two agree to a few units in the last place, and both
agree with the reference to 1e-12 (test/test_fast_path.py, test/test_fast_batch.py).

Security: the generated text contains only this module's own identifiers (``q[0]``,
``t17``, ``out[5]``) and numbers written with ``repr(float)``; nothing from a robot
file (names, expressions) ever reaches it, and :func:`_check_generated` refuses any
line outside that grammar before the text is compiled.

Output layout (flat, length ``40 + 18 n``), see :data:`FIELDS`: pose (4x4 row-major),
jacobian, jacobian_local, jacobian_dot (6xn row-major each), twist, twist_local, accel,
accel_local (6 each). Frames and conventions as in
:class:`~coop_kinematics.kinematics.state.KinematicState`.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import platform
import re
import sys
import tempfile
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from coop_kinematics.kinematics.chain import joint_state_matrix
from coop_kinematics.kinematics.state import KinematicState, KinematicStateBatch
from coop_kinematics.model.robot import Robot

CODEGEN_VERSION = "2"
NO_NUMBA_ENV = "COOP_KINEMATICS_NO_NUMBA"
CACHE_DIR_ENV = "COOP_KINEMATICS_CACHE_DIR"
#: States per block of the compiled batch loop (its work arrays stay in the L1/L2 cache).
BATCH_BLOCK = 64
#: The compiled batch loop asks for the output row this many states ahead of writing it.
PREFETCH_AHEAD = 6

Value = float | str  # a traced scalar: a known number or the name of a generated variable


def field_layout(n_joints: int) -> tuple[tuple[str, tuple[int, ...], int], ...]:
    """``(name, shape, offset)`` of each output field in the flat buffer of an n-joint robot."""
    shapes = (
        ("pose", (4, 4)),
        ("jacobian", (6, n_joints)),
        ("jacobian_local", (6, n_joints)),
        ("jacobian_dot", (6, n_joints)),
        ("twist", (6,)),
        ("twist_local", (6,)),
        ("accel", (6,)),
        ("accel_local", (6,)),
    )
    layout = []
    offset = 0
    for name, shape in shapes:
        layout.append((name, shape, offset))
        offset += int(np.prod(shape))
    return tuple(layout)


FIELDS = tuple(name for name, _, _ in field_layout(1))


def output_size(n_joints: int) -> int:
    """Length of the flat output buffer: ``40 + 18 n``."""
    return 40 + 18 * n_joints


# ----------------------------------------------------------------------------- tracing


class _Tracer:
    """Records scalar operations as assignments, folding known numbers and sharing repeats.

    Negations are pushed outwards (``a + (-b)`` becomes ``a - b``, ``2 * (-x)`` becomes
    ``-2 * x``) and assignments no output needs are dropped by :meth:`live_lines`.
    """

    def __init__(self) -> None:
        self._lines: list[tuple[str, str, tuple[str, ...]]] = []  # (name, text, operands)
        self._memo: dict[tuple, str] = {}
        self._negated: dict[str, str] = {}  # name of -x -> name of x

    def _emit(self, key: tuple, text: str, operands: tuple[str, ...]) -> str:
        name = self._memo.get(key)
        if name is None:
            name = f"t{len(self._lines)}"
            self._lines.append((name, text, operands))
            self._memo[key] = name
        return name

    def _binary(self, op: str, a: Value, b: Value, commutative: bool) -> str:
        x, y = _atom(a), _atom(b)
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

    def live_lines(self, outputs: Sequence[Value]) -> tuple[str, ...]:
        """The assignments needed by ``outputs``, in order, as ``name = text`` lines."""
        live = {v for v in outputs if isinstance(v, str)}
        for name, _, operands in reversed(self._lines):
            if name in live:
                live.update(operands)
        return tuple(f"{name} = {text}" for name, text, _ in self._lines if name in live)

    # 3-vectors as lists of traced scalars

    def dot(self, a: Sequence[Value], b: Sequence[Value]) -> Value:
        total: Value = 0.0
        for x, y in zip(a, b, strict=True):
            total = self.add(total, self.mul(x, y))
        return total

    def cross(self, a: Sequence[Value], b: Sequence[Value]) -> list[Value]:
        return [
            self.sub(self.mul(a[1], b[2]), self.mul(a[2], b[1])),
            self.sub(self.mul(a[2], b[0]), self.mul(a[0], b[2])),
            self.sub(self.mul(a[0], b[1]), self.mul(a[1], b[0])),
        ]

    def vadd(self, a: Sequence[Value], b: Sequence[Value]) -> list[Value]:
        return [self.add(x, y) for x, y in zip(a, b, strict=True)]

    def vsub(self, a: Sequence[Value], b: Sequence[Value]) -> list[Value]:
        return [self.sub(x, y) for x, y in zip(a, b, strict=True)]

    def vscale(self, a: Sequence[Value], s: Value) -> list[Value]:
        return [self.mul(x, s) for x in a]

    def matvec(self, m: Sequence[Sequence[Value]], v: Sequence[Value]) -> list[Value]:
        return [self.dot(row, v) for row in m]

    def matvec_t(self, m: Sequence[Sequence[Value]], v: Sequence[Value]) -> list[Value]:
        return [self.dot([m[0][j], m[1][j], m[2][j]], v) for j in range(3)]

    def matmul(
        self, a: Sequence[Sequence[Value]], b: Sequence[Sequence[Value]]
    ) -> list[list[Value]]:
        return [[self.dot(a[i], [b[0][j], b[1][j], b[2][j]]) for j in range(3)] for i in range(3)]


def _atom(v: Value) -> str:
    """A traced scalar as source text: a variable name, or a number via ``repr(float)``."""
    if isinstance(v, str):
        return v
    text = repr(float(v))
    return f"({text})" if text.startswith("-") else text


SNAP_TOLERANCE = 1e-14


def _numbers(values: np.ndarray) -> list:
    """A numeric array as nested lists of Python floats (known numbers for the tracer).

    Entries within ``SNAP_TOLERANCE`` of 0 or +-1 become exactly that (``cos(pi/2)`` is
    6.1e-17 in floating point): the products they would cost are folded away, and the
    results move by at most about 1e-14 times the robot's lengths (the fast path is
    checked against the reference to 1e-12).
    """
    arr = np.array(values, dtype=float)
    for target in (0.0, 1.0, -1.0):
        arr[np.abs(arr - target) < SNAP_TOLERANCE] = target
    return arr.tolist()


@dataclass(frozen=True)
class TracedKinematics:
    """The generated assignments of one frame: ``lines`` then ``outputs`` (flat layout)."""

    n_joints: int
    frame: int
    lines: tuple[str, ...]
    outputs: tuple[Value, ...]
    revolute: tuple[bool, ...]


def trace_frame_kinematics(robot: Robot, frame: int | str | None = None) -> TracedKinematics:
    """Run the reference sweep of :mod:`.chain` over traced scalars for one frame.

    Inputs (named by the generated code): ``q<i>``, ``qd<i>``, ``qdd<i>`` and, for
    rotation joints, ``s<i>``/``c<i>`` = sin/cos of ``q<i>`` (i = 0..n-1, model order).
    The quantities are those of ``chain._sweep`` / ``chain._frame_state``: current axis
    ``w_i = R k_i`` and point ``p_i(q)`` (reached from the previous axis point, which the
    joint exponential of eqs. 5-6 leaves in place), the frame pose (eq. 10), Jacobian
    columns (eqs. 14-16) and their exact time derivatives (in the operation-saving form
    given in the code), twist ``J qd``, classical acceleration ``J qdd + Jdot qd`` (seed
    001, eq. 46) and the local versions ``R^T x``.
    """
    index = robot.frame_index(frame)
    n = robot.n_joints
    active = min(index, n)
    tr = _Tracer()
    q = [f"q{i}" for i in range(n)]
    qd = [f"qd{i}" for i in range(n)]
    qdd = [f"qdd{i}" for i in range(n)]
    revolute = tuple(bool(r) for r in robot.revolute)

    rot: list[list[Value]] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    # A point fixed on the current body: where it is now and where it was at q = 0. Points
    # further down are reached from it, p = anchor + R (p0 - anchor0), so the body's full
    # translation is never formed (fewer operations, no cancellation).
    anchor: list[Value] = [0.0, 0.0, 0.0]
    anchor_zero = np.zeros(3)
    omega: list[Value] = [0.0, 0.0, 0.0]  # angular velocity of the body before joint i
    axes, points, omegas_before = [], [], []
    for i in range(active):
        k = _numbers(robot.axes[i])
        p0 = np.array(_numbers(robot.points[i]))
        w = tr.matvec(rot, k)
        p = tr.vadd(anchor, tr.matvec(rot, _numbers(p0 - anchor_zero)))
        axes.append(w)
        points.append(p)
        omegas_before.append(omega)
        if revolute[i]:
            omega = tr.vadd(omega, tr.vscale(w, qd[i]))
            # Rodrigues: exp({k x} q) = (I + K^2) + sin(q) K - cos(q) K^2
            kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
            k2 = kx @ kx
            fixed, sin_part, cos_part = np.eye(3) + k2, kx, -k2
            s, c = f"s{i}", f"c{i}"
            joint_rot = [
                [
                    tr.add(
                        tr.add(float(fixed[a, b]), tr.mul(float(sin_part[a, b]), s)),
                        tr.mul(float(cos_part[a, b]), c),
                    )
                    for b in range(3)
                ]
                for a in range(3)
            ]
            rot = tr.matmul(rot, joint_rot)
            anchor = p  # the axis point stays where it is (eqs. 5-6: b_i = (I - R_i) p_i)
        else:
            anchor = tr.vadd(p, tr.vscale(w, q[i]))  # the body slides by w_i q_i
        anchor_zero = p0

    zero = robot.tip_pose_zero if index == n + 1 else robot.frame_poses_zero[index - 1]
    frame_rot = tr.matmul(rot, _numbers(zero[:3, :3]))
    origin = tr.vadd(anchor, tr.matvec(rot, _numbers(np.asarray(zero[:3, 3]) - anchor_zero)))

    zeros3: list[Value] = [0.0, 0.0, 0.0]
    jac_cols: list[list[Value]] = []
    for i in range(n):
        if i >= active:
            jac_cols.append(zeros3 + zeros3)
        elif revolute[i]:
            lever = tr.vsub(origin, points[i])
            jac_cols.append(tr.cross(axes[i], lever) + axes[i])
        else:
            jac_cols.append(list(axes[i]) + zeros3)
    # Jacobian derivative, column i (the body before joint i turns at omega_{i-1}):
    #   angular / slide direction: dw_i/dt = omega_{i-1} x w_i;
    #   rotation joint, linear: d/dt (w_i x (o - p_i)) = omega_{i-1} x J_lin,i + w_i x u_i,
    #   with u_i = sum_{j >= i} J_lin,j qd_j, the velocity of o relative to body i-1
    #   (Jacobi's identity turns the chain's derivative of eq. 14-16 into this form).
    tail: list[Value] = [0.0, 0.0, 0.0]
    tails: list[list[Value]] = [zeros3] * n
    for i in reversed(range(active)):
        tail = tr.vadd(tail, tr.vscale(jac_cols[i][:3], qd[i]))
        tails[i] = tail
    angular = [_weighted_sum(tr, [col[r] for col in jac_cols], qd) for r in range(3, 6)]
    twist = list(tail) + angular
    jac_dot_cols: list[list[Value]] = []
    for i in range(n):
        if i >= active:
            jac_dot_cols.append(zeros3 + zeros3)
            continue
        w_dot = tr.cross(omegas_before[i], axes[i])
        if revolute[i]:
            lin = tr.vadd(tr.cross(omegas_before[i], jac_cols[i][:3]),
                          tr.cross(axes[i], tails[i]))
            jac_dot_cols.append(lin + w_dot)
        else:
            jac_dot_cols.append(w_dot + zeros3)
    accel = [
        tr.add(
            _weighted_sum(tr, [col[r] for col in jac_cols], qdd),
            _weighted_sum(tr, [col[r] for col in jac_dot_cols], qd),
        )
        for r in range(6)
    ]

    def local(vec6: Sequence[Value]) -> list[Value]:
        return tr.matvec_t(frame_rot, vec6[:3]) + tr.matvec_t(frame_rot, vec6[3:])

    jac_local_cols = [local(col) for col in jac_cols]
    pose = [frame_rot[r][:] + [origin[r]] for r in range(3)] + [[0.0, 0.0, 0.0, 1.0]]
    outputs: list[Value] = [x for row in pose for x in row]
    for cols in (jac_cols, jac_local_cols, jac_dot_cols):
        outputs += [cols[c][r] for r in range(6) for c in range(n)]
    outputs += twist + local(twist) + accel + local(accel)
    assert len(outputs) == output_size(n)
    return TracedKinematics(n, index, tr.live_lines(outputs), tuple(outputs), revolute)


def _weighted_sum(tr: _Tracer, values: Sequence[Value], weights: Sequence[str]) -> Value:
    total: Value = 0.0
    for v, w in zip(values, weights, strict=True):
        total = tr.add(total, tr.mul(v, w))
    return total


# ----------------------------------------------------------------------------- source


@functools.cache
def _support_fingerprint() -> str:
    """Hash of numba_support's source and the machine type, written into numba modules.

    Compiled code of the helpers is cached inside each generated module's cache, so a
    change to them (or another architecture sharing the cache directory) must change the
    generated text, hence its name.
    """
    spec = importlib.util.find_spec("coop_kinematics.kinematics.numba_support")
    assert spec is not None and spec.origin is not None
    text = Path(spec.origin).read_bytes() + platform.machine().encode()
    return hashlib.sha256(text).hexdigest()[:16]


_LINE = re.compile(
    r"(?:t\d+ = (?:-?[A-Za-z_]\w*|(?:\(?-?[\d.e+-]+\)?|[A-Za-z_]\w*) [-+*] "
    r"(?:\(?-?[\d.e+-]+\)?|[A-Za-z_]\w*)|(?:sin|cos)\(q\d+\)))"
)
_ALLOWED_NAMES = re.compile(r"^(?:t\d+|s\d+|c\d+|q\d+|qd\d+|qdd\d+|sin|cos|e)$")


def _check_generated(lines: Sequence[str]) -> None:
    """Refuse generated assignments outside the expected grammar (defence in depth)."""
    for line in lines:
        if not _LINE.fullmatch(line):
            raise RuntimeError(f"codegen produced an unexpected line: {line[:80]!r}")
        for name in re.findall(r"[A-Za-z_]\w*", line):
            if not _ALLOWED_NAMES.fullmatch(name):
                raise RuntimeError(f"codegen produced an unexpected name {name!r}")


def _prologue(traced: TracedKinematics, indent: str, row: str | None,
              block_trig: bool = False) -> list[str]:
    """Reading the inputs: ``q0 = q[0]`` (or ``Q[k, 0]`` / ``Q[:, 0]`` for batches).

    ``block_trig``: sin/cos come from the block arrays ``sines``/``cosines`` (index
    ``n r + i``) that the numba batch loop fills, instead of ``sin(q_i)``/``cos(q_i)``.
    """
    n = traced.n_joints
    out = []
    for i in range(n):
        for name, arr in (("q", "q"), ("qd", "qd"), ("qdd", "qdd")):
            src = f"{arr}[{i}]" if row is None else f"{arr.upper()}[{row}, {i}]"
            out.append(f"{indent}{name}{i} = {src}")
        if traced.revolute[i] and block_trig:
            out.append(f"{indent}s{i} = sines[{n} * r + {i}]")
            out.append(f"{indent}c{i} = cosines[{n} * r + {i}]")
        elif traced.revolute[i]:
            out.append(f"{indent}s{i} = sin(q{i})")
            out.append(f"{indent}c{i} = cos(q{i})")
    return out


def _body(traced: TracedKinematics, indent: str) -> list[str]:
    return [indent + line for line in traced.lines]


def generate_source(traced: TracedKinematics, use_numba: bool) -> str:
    """Python module text with the evaluators of one traced frame (see the module docstring)."""
    n = traced.n_joints
    _check_generated(traced.lines)
    outputs = [_atom(v) for v in traced.outputs]
    head = [
        f'"""Generated by coop_kinematics.kinematics.codegen {CODEGEN_VERSION}: {n} joints, '
        f'frame {traced.frame}. Do not edit."""',
        "from math import cos, sin",
        "from struct import Struct",
        "",
        "import numpy as np",
        "",
        f"_pack_into = Struct('{len(outputs)}d').pack_into",
        "",
    ]
    if use_numba:
        head += [
            "from numba import njit",
            "",
            "from coop_kinematics.kinematics.numba_support import (",
            "    prefetch_row,",
            "    sincos_into,",
            ")",
            "",
            f"# numba_support {_support_fingerprint()}",
            "",
        ]
    src = list(head)

    # plain Python: lists of floats in, tuple out
    src.append("def evaluate_python(q, qd, qdd):")
    src += _prologue(traced, "    ", None)
    src += _body(traced, "    ")
    src.append("    return (")
    src += [f"        {o}," for o in outputs]
    src += ["    )", ""]

    # plain Python: lists of floats in, written into a float64 buffer (struct, no tuple)
    src.append("def evaluate_python_into(q, qd, qdd, out):")
    src += _prologue(traced, "    ", None)
    src += _body(traced, "    ")
    src.append("    _pack_into(out, 0,")
    src += [f"        {o}," for o in outputs]
    src += ["    )", ""]

    # numpy columns: (N, n) arrays in, (N, size) array filled
    src.append("def evaluate_numpy_batch(Q, QD, QDD, OUT):")
    src.append("    sin, cos = np.sin, np.cos")
    src += _prologue(traced, "    ", ":")
    src += _body(traced, "    ")
    src += [f"    OUT[:, {j}] = {o}" for j, o in enumerate(outputs)]
    src.append("")

    # fastmath 'contract' only: fused multiply-adds, no reassociation, NaN/inf kept
    decorator = ("@njit(cache=True, nogil=True, error_model='numpy', fastmath={'contract'})"
                 if use_numba else "")
    if decorator:
        src.append(decorator)
    src.append("def evaluate_into(q, qd, qdd, out):")
    src += _prologue(traced, "    ", None)
    src += _body(traced, "    ")
    src += [f"    out[{j}] = {o}" for j, o in enumerate(outputs)]
    src.append("")

    if use_numba:
        src += _numba_batch(traced, decorator, outputs)
    else:
        src.append("def evaluate_batch_into(Q, QD, QDD, OUT):")
        src.append("    for k in range(Q.shape[0]):")
        src += _prologue(traced, "        ", "k")
        src += _body(traced, "        ")
        src += [f"        OUT[k, {j}] = {o}" for j, o in enumerate(outputs)]
        src.append("")
    return "\n".join(src) + "\n"


def _numba_batch(traced: TracedKinematics, decorator: str, outputs: Sequence[str]
                 ) -> list[str]:
    """The compiled batch loop, ``BATCH_BLOCK`` states at a time.

    Per block: sin/cos of all its angles in one vectorised pass
    (:func:`~.numba_support.sincos_into`), then the straight-line code state by state,
    each state's row of ``OUT`` asked for ``PREFETCH_AHEAD`` states before it is written
    (:func:`~.numba_support.prefetch_row`).
    """
    n = traced.n_joints
    src = [
        decorator,
        "def evaluate_batch_into(Q, QD, QDD, OUT):",
        "    n_states = Q.shape[0]",
        "    angles = Q.reshape(-1)",
        f"    sines = np.empty({BATCH_BLOCK * n})",
        f"    cosines = np.empty({BATCH_BLOCK * n})",
        f"    for first in range(0, n_states, {BATCH_BLOCK}):",
        f"        count = min({BATCH_BLOCK}, n_states - first)",
        f"        sincos_into(angles[{n} * first:{n} * (first + count)], sines, cosines)",
        "        for r in range(count):",
        "            k = first + r",
        f"            if k + {PREFETCH_AHEAD} < n_states:",
        f"                prefetch_row(OUT, k + {PREFETCH_AHEAD})",
    ]
    src += _prologue(traced, "            ", "k", block_trig=True)
    src += _body(traced, "            ")
    src += [f"            OUT[k, {j}] = {o}" for j, o in enumerate(outputs)]
    src.append("")
    return src


# ----------------------------------------------------------------------------- loading


def numba_enabled() -> bool:
    """True when numba is importable and ``COOP_KINEMATICS_NO_NUMBA`` is not set to 1/true."""
    if os.environ.get(NO_NUMBA_ENV, "").strip().lower() in ("1", "true", "yes", "on"):
        return False
    return importlib.util.find_spec("numba") is not None


def cache_directory() -> Path:
    """Where generated modules (and numba's compiled code beside them) are kept.

    ``$COOP_KINEMATICS_CACHE_DIR``, else ``$XDG_CACHE_HOME/coop_kinematics``, else
    ``~/.cache/coop_kinematics``; one sub-directory per codegen version.
    """
    base = os.environ.get(CACHE_DIR_ENV)
    if base:
        root = Path(base)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        root = (Path(xdg) if xdg else Path.home() / ".cache") / "coop_kinematics"
    return root / f"codegen-v{CODEGEN_VERSION}"


_LOAD_LOCK = threading.Lock()
_MODULES: dict[str, ModuleType] = {}


def _write_module(directory: Path, name: str, source: str) -> Path | None:
    """Write ``source`` to ``directory/name.py`` atomically; None when not writable."""
    path = directory / f"{name}.py"
    try:
        if path.is_file() and path.read_text() == source:
            return path
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{name}.", suffix=".tmp")
        with os.fdopen(fd, "w") as handle:
            handle.write(source)
        os.replace(tmp, path)
        return path
    except OSError:
        return None


def load_generated_module(source: str) -> ModuleType:
    """Import generated source as a module (file-backed in the cache dir, so numba can cache).

    Modules are shared by source hash within the process. When the cache directory cannot
    be written, the source is compiled from memory (numba then recompiles each process).
    """
    digest = hashlib.sha256(source.encode()).hexdigest()[:32]
    name = f"coop_kinematics_generated_{digest}"
    with _LOAD_LOCK:
        module = _MODULES.get(name)
        if module is not None:
            return module
        path = _write_module(cache_directory(), name, source)
        if path is not None:
            spec = importlib.util.spec_from_file_location(name, path)
            assert spec is not None and spec.loader is not None
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            spec.loader.exec_module(module)
        else:
            module = ModuleType(name)
            memory_source = source.replace("cache=True", "cache=False")
            exec(compile(memory_source, f"<{name}>", "exec"), module.__dict__)
        _MODULES[name] = module
        return module


# ----------------------------------------------------------------------------- evaluator


class KinematicBuffers:
    """Preallocated outputs of a :class:`FastEvaluator`: one flat array and named views.

    Attributes: ``buffer`` (40 + 18 n,) and the views ``pose`` (4, 4), ``jacobian``,
    ``jacobian_local``, ``jacobian_dot`` (6, n), ``twist``, ``twist_local``, ``accel``,
    ``accel_local`` (6,), with the meanings and frames of
    :class:`~coop_kinematics.kinematics.state.KinematicState`. Every evaluation
    overwrites them in place (copy what you keep).
    """

    __slots__ = ("buffer",) + FIELDS

    def __init__(self, n_joints: int) -> None:
        self.buffer = np.zeros(output_size(n_joints))
        for name, shape, offset in field_layout(n_joints):
            size = int(np.prod(shape))
            setattr(self, name, self.buffer[offset : offset + size].reshape(shape))


class FastEvaluator:
    """Generated evaluator of one frame of one robot (build with ``robot.fast_evaluator``).

    Calls:
        ``evaluator(q, qd, qdd, out)``: q, qd, qdd float64 numpy arrays of shape (n,)
        (model order; rad / m and their rates), ``out`` a :class:`KinematicBuffers` from
        :meth:`new_buffers`; fills it, allocates nothing. No validation: the node has
        checked its input already.
        :meth:`state` (validated, returns a new KinematicState) and :meth:`batch`.

    Attributes:
        backend: ``"numba"`` or ``"python"``.
        frame, frame_name: the paper's frame number (n+1 = tip) and its name.
    """

    def __init__(self, robot: Robot, frame: int | str | None = None,
                 use_numba: bool | None = None) -> None:
        self.robot = robot
        self.frame = robot.frame_index(frame)
        n = robot.n_joints
        self.n_joints = n
        is_tip = self.frame == n + 1
        self.frame_name = robot.tip_frame if is_tip else robot.joint_names[self.frame - 1]
        if use_numba is None:
            use_numba = numba_enabled()
        self.backend = "numba" if use_numba else "python"
        traced = trace_frame_kinematics(robot, self.frame)
        self.n_operations = len(traced.lines)
        self.module = load_generated_module(generate_source(traced, use_numba))
        self._layout = tuple((offset, offset + int(np.prod(shape)), shape)
                             for _, shape, offset in field_layout(n))
        self._zeros = np.zeros(n)  # writable: a read-only array is another numba signature
        self._python_into = self.module.evaluate_python_into
        self._into = self.module.evaluate_into
        # evaluate_flat(q, qd, qdd, buffer): the kernel itself under numba
        self.evaluate_flat = self._into if use_numba else self._flat_python
        # compile (or load from the cache) now, not at the first message
        self.evaluate_flat(self._zeros, self._zeros, self._zeros, np.empty(output_size(n)))

    def new_buffers(self) -> KinematicBuffers:
        """Output arrays for :meth:`__call__` (allocate once, reuse for every state)."""
        return KinematicBuffers(self.n_joints)

    def __call__(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                 out: KinematicBuffers) -> None:
        """Fill ``out`` with the frame's pose, Jacobians, twists, accelerations at (q, qd, qdd)."""
        self.evaluate_flat(q, qd, qdd, out.buffer)

    def _flat_python(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                     buffer: np.ndarray) -> None:
        self._python_into(q.tolist(), qd.tolist(), qdd.tolist(), buffer)

    def state(self, q: Any, qd: Any = None, qdd: Any = None) -> KinematicState:
        """A new :class:`KinematicState` at one joint state (inputs validated; None = zeros)."""
        q_arr, qd_arr, qdd_arr = (self._vector(v, what) for v, what in
                                  ((q, "q"), (qd, "qd"), (qdd, "qdd")))
        buffer = np.empty(output_size(self.n_joints))
        self.evaluate_flat(q_arr, qd_arr, qdd_arr, buffer)
        fields = [buffer[start:stop].reshape(shape) for start, stop, shape in self._layout]
        return KinematicState(self.frame, self.frame_name, *fields)

    def batch(self, q: Any, qd: Any = None, qdd: Any = None, chunk: int = 2048,
              out: KinematicStateBatch | np.ndarray | None = None) -> KinematicStateBatch:
        """N states at once: (N, n) inputs (None = zeros) -> :class:`KinematicStateBatch`.

        numba: one compiled loop (see :func:`_numba_batch`). Without numba: the generated
        assignments over numpy columns, ``chunk`` rows at a time (so the temporaries stay
        in cache).

        ``out``: where to write, instead of a new (N, 40 + 18 n) array: a batch returned by
        an earlier call of this evaluator with the same N (it is overwritten and returned),
        or such a flat float64 array (row k = state k, :func:`field_layout`). Planners that
        evaluate in a loop save the allocation and first touch of the memory. A wrong shape,
        dtype, layout or frame, or memory shared with the inputs, raises ValueError.
        """
        q_arr = self._matrix(q, "q", None)
        n_states = q_arr.shape[0]
        qd_arr = self._matrix(qd, "qd", n_states)
        qdd_arr = self._matrix(qdd, "qdd", n_states)
        if out is None:
            rows = np.empty((n_states, output_size(self.n_joints)))
        else:
            rows = self._output_rows(out, n_states)
            if any(np.may_share_memory(rows, arr) for arr in (q_arr, qd_arr, qdd_arr)):
                raise ValueError("out shares memory with q, qd or qdd")
        if self.backend == "numba":
            self.module.evaluate_batch_into(q_arr, qd_arr, qdd_arr, rows)
        else:
            for start in range(0, n_states, chunk):
                part = slice(start, start + chunk)
                self.module.evaluate_numpy_batch(q_arr[part], qd_arr[part], qdd_arr[part],
                                                 rows[part])
        if isinstance(out, KinematicStateBatch):
            return out
        return self._batch_views(rows)

    def _batch_views(self, rows: np.ndarray) -> KinematicStateBatch:
        """The fields of a batch as views of the flat (N, 40 + 18 n) rows."""
        n_states = rows.shape[0]
        fields = [rows[:, start:stop].reshape((n_states, *shape))
                  for start, stop, shape in self._layout]
        return KinematicStateBatch(self.frame, self.frame_name, *fields)

    def _output_rows(self, out: Any, n_states: int) -> np.ndarray:
        """The flat (N, 40 + 18 n) array behind ``out`` (see :meth:`batch`), checked."""
        shape = (n_states, output_size(self.n_joints))
        if isinstance(out, KinematicStateBatch):
            if (out.frame, out.frame_name) != (self.frame, self.frame_name):
                raise ValueError(f"out holds frame {out.frame} ({out.frame_name!r}); this "
                                 f"evaluator computes frame {self.frame} ({self.frame_name!r})")
            if len(out) != n_states:
                raise ValueError(f"out holds {len(out)} states; q has {n_states}")
            rows = out.pose.base
            if not (self._is_rows(rows, shape) and all(
                    _same_view(getattr(out, name), getattr(self._batch_views(rows), name))
                    for name in FIELDS)):
                raise ValueError("out is not a batch returned by batch() of the generated "
                                 "evaluator (its fields must be views of one writable "
                                 f"C-contiguous float64 array of shape {shape})")
            return rows
        if not self._is_rows(out, shape):
            got = (f"a {out.dtype} array of shape {out.shape}"
                   + ("" if out.flags.c_contiguous else ", not C-contiguous")
                   + ("" if out.flags.writeable else ", read-only")
                   if isinstance(out, np.ndarray) else type(out).__name__)
            raise ValueError("out must be a KinematicStateBatch from an earlier batch() or a "
                             f"writable C-contiguous float64 array of shape {shape}; got {got}")
        return out

    @staticmethod
    def _is_rows(rows: Any, shape: tuple[int, int]) -> bool:
        return (isinstance(rows, np.ndarray) and rows.shape == shape
                and rows.dtype == np.float64 and rows.flags.c_contiguous
                and rows.flags.writeable)

    def _vector(self, values: Any, what: str) -> np.ndarray:
        if values is None:
            return self._zeros
        arr = np.ascontiguousarray(values, dtype=float)
        if arr.shape != (self.n_joints,):
            raise ValueError(
                f"{what} for robot {self.robot.name!r} must have shape ({self.n_joints},) "
                f"(joints {', '.join(self.robot.joint_names)}); got {np.shape(values)}"
            )
        return arr

    def _matrix(self, values: Any, what: str, n_states: int | None) -> np.ndarray:
        return np.ascontiguousarray(joint_state_matrix(self.robot, values, what, n_states))


def _same_view(a: np.ndarray, b: np.ndarray) -> bool:
    """True when two arrays are the same window on the same memory."""
    return (a.shape == b.shape and a.strides == b.strides and a.dtype == b.dtype
            and a.__array_interface__["data"][0] == b.__array_interface__["data"][0])


def fast_evaluator(robot: Robot, frame: int | str | None = None,
                   use_numba: bool | None = None) -> FastEvaluator:
    """A :class:`FastEvaluator` for ``robot``'s frame (default the tip).

    ``use_numba=None`` follows :func:`numba_enabled`. Evaluators are kept on the (immutable)
    robot, so asking again is free.
    """
    index = robot.frame_index(frame)
    backend = numba_enabled() if use_numba is None else bool(use_numba)
    key = ("fast_evaluator", index, backend)
    cached = robot._derived.get(key)
    if cached is None:
        cached = FastEvaluator(robot, index, use_numba=backend)
        robot._derived[key] = cached
    return cached
