"""A traced :class:`~.trace.Program` as Python source: scalar-into and batch-into, one body.

The same straight-line body (the program's ``lines``) is written into each function; only
how inputs are read and outputs written differs:

- numba backend (compiled with ``cache=True`` from a file in the cache directory):
  ``evaluate_into(q, qd, qdd, out)`` -- 1-D float64 arrays in, the flat row ``out`` filled;
  ``evaluate_batch_into(Q, QD, QDD, OUT)`` -- a loop over the N rows, ``BATCH_BLOCK`` states
  at a time: sin/cos of the block's angles in one vectorised pass
  (:func:`~.numba_support.sincos_into`);
- plain Python backend (no numba, or ``COOP_KINEMATICS_NO_NUMBA=1``):
  ``evaluate_lists_into(q, qd, qdd, out)`` -- lists of floats in, the row packed with one
  ``struct.pack_into``; each variable used once is written into the expression that uses
  it (:func:`nested_body`: the same operations in the same order, without the interpreter
  storing and reloading it); ``evaluate_columns_into(Q, QD, QDD, OUT)`` -- the
  assignments over numpy columns.

The functions take the program's arguments in order (a robot frame: q, qd, qdd; the
cooperation kernel: the two robots' rows and the base transform) and the output row last.
Both backends do the same operations in the same order (numba may fuse a multiply and an
add, ``fastmath={'contract'}``, and its batch loop takes sin/cos from the vectorised
helper, within a few units in the last place of the C library's).

Security: the generated text contains only this module's own identifiers (``q[0]``,
``t17``, ``out[5]``) and numbers written with ``repr(float)``; nothing from a robot file
(names, expressions) ever reaches it, and :func:`check_generated` refuses any line outside
that grammar before the text is compiled.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Sequence

from coop_kinematics.kinematics.algebra import atom
from coop_kinematics.kinematics.trace import Program

EMIT_VERSION = "4"
#: States per block of the compiled batch loop (its work arrays stay in the L1/L2 cache).
BATCH_BLOCK = 64

_NUMBER = r"\(?-?[\d.e+-]+\)?"
_TITLE = re.compile(r"[A-Za-z0-9 ,+]*")
_PREFIX = re.compile(r"[a-z]+")


def _grammar(program: Program) -> tuple[re.Pattern[str], re.Pattern[str]]:
    """The accepted assignment lines and variable names of ``program``'s generated text."""
    prefixes = [arg.prefix for arg in program.arguments]
    if program.angles is not None:
        prefixes += ["s", "c"]
    for prefix in prefixes:
        if not _PREFIX.fullmatch(prefix) or prefix == "t":
            raise RuntimeError(f"unexpected argument prefix {prefix!r}")
    names = r"(?:t\d+|(?:" + "|".join(sorted(set(prefixes))) + r")\d+)"
    operand = f"(?:{_NUMBER}|{names})"
    line = re.compile(rf"t\d+ = (?:-{names}|{operand} [-+*] {operand})")
    return line, re.compile(rf"{operand}")


def check_generated(program: Program) -> None:
    """Refuse generated assignments or outputs outside the expected grammar (defence in
    depth: the tracer only writes its own names and ``repr(float)`` numbers)."""
    line_grammar, atom_grammar = _grammar(program)
    for line in program.lines:
        if not line_grammar.fullmatch(line):
            raise RuntimeError(f"codegen produced an unexpected line: {line[:80]!r}")
    for value in program.outputs:
        text = atom(value)
        if not atom_grammar.fullmatch(text):
            raise RuntimeError(f"codegen produced an unexpected output: {text[:80]!r}")
    if not _TITLE.fullmatch(program.title):
        raise RuntimeError(f"unexpected program title {program.title[:80]!r}")


def _used_names(program: Program) -> set[str]:
    used = {v for v in program.outputs if isinstance(v, str)}
    for line in program.lines:
        used.update(re.findall(r"[a-z]+\d+", line.split(" = ", 1)[1]))
    return used


def _read_inputs(program: Program, indent: str, row: str | None, block_trig: bool = False
                 ) -> list[str]:
    """Reading the used inputs: ``q0 = q[0]`` (``Q[k, 0]`` / ``Q[:, 0]`` in batches), then
    ``s0 = sin(q[0])`` for the used angles (``sines[n r + 0]`` in the numba block loop)."""
    used = _used_names(program)
    out = []
    for arg in program.arguments:
        for k in range(arg.length):
            name = f"{arg.prefix}{k}"
            if name not in used:
                continue
            if row is None or not arg.per_state:
                source = f"{arg.name}[{k}]"
            else:
                source = f"{arg.name.upper()}[{row}, {k}]"
            out.append(f"{indent}{name} = {source}")
    if program.angles is not None:
        angles = next(arg for arg in program.arguments if arg.name == program.angles)
        for k in range(angles.length):
            for prefix, function, block in (("s", "sin", "sines"), ("c", "cos", "cosines")):
                if f"{prefix}{k}" not in used:
                    continue
                if block_trig:
                    source = f"{block}[{angles.length} * r + {k}]"
                elif row is None:
                    source = f"{function}({angles.name}[{k}])"
                else:
                    source = f"{function}({angles.name.upper()}[{row}, {k}])"
                out.append(f"{indent}{prefix}{k} = {source}")
    return out


def _body(program: Program, indent: str) -> list[str]:
    return [indent + line for line in program.lines]


def nested_body(program: Program) -> tuple[list[str], list[str]]:
    """The body with every variable that is used once, and is not an output, written into
    its one use (parenthesised: the same operations in the same order), and the outputs'
    text. For the interpreter: a temporary is a store and a load; numba's LLVM does this
    itself. Input: the checked lines of :func:`check_generated` only.

    Example:
        >>> from coop_kinematics.kinematics.layout import Layout
        >>> p = Program("x", (), None, ("t0 = q0 * q1", "t1 = t0 + q2", "t2 = -t1"),
        ...             ("t2", "t1"), Layout([("y", (2,))]))
        >>> nested_body(p)
        (['t1 = (q0 * q1) + q2'], ['(-t1)', 't1'])
    """
    uses: dict[str, int] = {}
    for line in program.lines:
        for name in re.findall(r"\bt\d+\b", line.split(" = ", 1)[1]):
            uses[name] = uses.get(name, 0) + 1
    output_count = Counter(v for v in program.outputs if isinstance(v, str))
    text: dict[str, str] = {}  # variables written into their use: name -> expression
    kept = []
    for line in program.lines:
        name, expression = line.split(" = ", 1)
        expression = re.sub(r"\bt\d+\b", lambda m: text.pop(m.group(0), m.group(0)),
                            expression)
        used = uses.get(name, 0)
        if (used == 1 and name not in output_count) or (used == 0 and
                                                           output_count[name] == 1):
            text[name] = f"({expression})"
        else:
            kept.append(f"{name} = {expression}")
    return kept, [text.pop(v, v) if isinstance(v, str) else atom(v) for v in program.outputs]


def _parameters(program: Program, batch: bool) -> str:
    names = [arg.name.upper() if batch and arg.per_state else arg.name
             for arg in program.arguments]
    return ", ".join([*names, "OUT" if batch else "out"])


def generate_source(program: Program, use_numba: bool, support_fingerprint: str = "") -> str:
    """Python module text with the evaluators of ``program`` (see the module docstring)."""
    check_generated(program)
    outputs = [atom(v) for v in program.outputs]
    src = [
        f'"""Generated by coop_kinematics.kinematics.emit {EMIT_VERSION}: {program.title}. '
        'Do not edit."""',
        "from math import cos, sin",
        "from struct import Struct",
        "",
        "import numpy as np",
        "",
    ]
    if not use_numba:
        src += [f"_pack_into = Struct('{len(outputs)}d').pack_into", ""]
        src.append(f"def evaluate_lists_into({_parameters(program, False)}):")
        src += _read_inputs(program, "    ", None)
        lines, nested_outputs = nested_body(program)
        src += ["    " + line for line in lines]
        src.append("    _pack_into(out, 0,")
        src += [f"        {o}," for o in nested_outputs]
        src += ["    )", ""]
        src.append(f"def evaluate_columns_into({_parameters(program, True)}):")
        src.append("    sin, cos = np.sin, np.cos")
        src += _read_inputs(program, "    ", ":")
        src += _body(program, "    ")
        src += [f"    OUT[:, {j}] = {o}" for j, o in enumerate(outputs)]
        src.append("")
        return "\n".join(src) + "\n"

    src += [
        "from numba import njit",
        "",
        "from coop_kinematics.kinematics.numba_support import sincos_into",
        "",
        f"# numba_support {support_fingerprint}",
        "",
    ]
    # fastmath 'contract' only: fused multiply-adds, no reassociation, NaN/inf kept
    decorator = "@njit(cache=True, nogil=True, error_model='numpy', fastmath={'contract'})"
    src += [decorator, f"def evaluate_into({_parameters(program, False)}):"]
    src += _read_inputs(program, "    ", None)
    src += _body(program, "    ")
    src += [f"    out[{j}] = {o}" for j, o in enumerate(outputs)]
    src += ["", decorator, f"def evaluate_batch_into({_parameters(program, True)}):"]
    src += _batch_loop(program, outputs)
    src.append("")
    return "\n".join(src) + "\n"


def _batch_loop(program: Program, outputs: Sequence[str]) -> list[str]:
    """The compiled batch loop (see the module docstring)."""
    src = ["    n_states = OUT.shape[0]"]
    if program.angles is not None:
        angles = next(arg for arg in program.arguments if arg.name == program.angles)
        n = angles.length
        src += [
            f"    angles = {angles.name.upper()}.reshape(-1)",
            f"    sines = np.empty({BATCH_BLOCK * n})",
            f"    cosines = np.empty({BATCH_BLOCK * n})",
        ]
    src += [
        f"    for first in range(0, n_states, {BATCH_BLOCK}):",
        f"        count = min({BATCH_BLOCK}, n_states - first)",
    ]
    if program.angles is not None:
        src.append(f"        sincos_into(angles[{n} * first:{n} * (first + count)], sines, "
                   "cosines)")
    src += [
        "        for r in range(count):",
        "            k = first + r",
    ]
    src += _read_inputs(program, "            ", "k", block_trig=program.angles is not None)
    src += _body(program, "            ")
    src += [f"            OUT[k, {j}] = {o}" for j, o in enumerate(outputs)]
    return src
