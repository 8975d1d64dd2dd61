"""Exact symbolic equality for the paper-equation tests (sin/cos polynomials)."""

from __future__ import annotations

import sympy as sp


def is_identically_zero(expr: sp.Expr) -> bool:
    """True when ``expr`` is identically zero.

    Exact and fast for the polynomials in sin/cos of the joint symbols that kinematics gives:
    sin q_k, cos q_k become symbols s_k, c_k and the polynomial is reduced modulo the ideal of
    s_k^2 + c_k^2 - 1 (already a Groebner basis: the leading terms are coprime), whose
    remainder is zero exactly when the trigonometric expression is. Anything else falls back
    to ``sympy.simplify``.
    """
    expr = sp.expand(sp.expand_trig(sp.sympify(expr)))
    if expr == 0:
        return True
    funcs = expr.atoms(sp.sin, sp.cos)
    angles = {f.args[0] for f in funcs}
    if all(a.is_Symbol for a in angles):
        subs, ideal, gens = {}, [], []
        for a in sorted(angles, key=str):
            s_, c_ = sp.Dummy(f"s_{a}"), sp.Dummy(f"c_{a}")
            subs[sp.sin(a)], subs[sp.cos(a)] = s_, c_
            ideal.append(s_**2 + c_**2 - 1)
            gens += [s_, c_]
        poly = sp.expand(expr.xreplace(subs))
        if not poly.atoms(sp.Function) and poly.is_polynomial(*gens):
            if not gens:
                return poly == 0
            _, remainder = sp.reduced(poly, ideal, *gens, order="lex")
            return sp.expand(remainder) == 0
    return sp.simplify(expr) == 0


def assert_equal_elementwise(
    derived: sp.Matrix, printed: sp.Matrix, what: str, entries: list[tuple[int, int]] | None = None
) -> None:
    """Assert ``derived[r, c] == printed[r, c]`` symbolically for every (or the listed) entry."""
    derived = sp.Matrix(derived)
    printed = sp.Matrix(printed)
    if entries is None:
        assert derived.shape == printed.shape, f"{what}: shape {derived.shape} != {printed.shape}"
        entries = [(r, c) for r in range(printed.rows) for c in range(printed.cols)]
    for r, c in entries:
        assert is_identically_zero(derived[r, c] - printed[r, c]), (
            f"{what}[{r + 1},{c + 1}]: library gives {derived[r, c]}, paper {printed[r, c]}"
        )
