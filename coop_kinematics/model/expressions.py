"""Length expressions in robot files, read by Python's parser and a whitelist of node types.

A robot file may write a coordinate as an expression of its declared length
symbols, for instance ``l0 + l3`` or ``-(a8 + b8) / 2``. The grammar is

    expr   := term (('+' | '-') term)*
    term   := unary (('*' | '/') unary)*
    unary  := '-' unary | '+' unary | atom
    atom   := NUMBER | NAME | '(' expr ')'

where NAME is a declared length symbol or the constant ``pi``. ``ast.parse(mode="eval")``
reads the text (after a check that it holds only letters, digits, ``_ . + - * / ( )`` and
spaces); the tree it gives is walked, never compiled, and every node that is not one of
the grammar's (a number written in decimal, a name, unary +/-, binary + - * /) is refused:
no calls, no attributes, no indexing, no strings, no other operators. File contents never
reach ``eval``, ``sympify`` or ``parse_expr``; the accepted tree is evaluated by the two
small walkers below, to a float or to a sympy expression.
"""

from __future__ import annotations

import ast
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # sympy is imported lazily: numeric users never pay for it
    import sympy

MAX_EXPRESSION_LENGTH = 200
MAX_NESTING_DEPTH = 32

_CHARACTERS = re.compile(r"[A-Za-z0-9_.+\-*/()\s]*")
_DECIMAL = re.compile(r"(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")  # no 0x, 1_0, 1j
_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}


class ExpressionError(ValueError):
    """An expression that the restricted grammar does not accept."""


@dataclass(frozen=True)
class Number:
    text: str  # as written, so that the symbolic value is exact (0.1 -> 1/10)
    value: float
    exact: bool = True  # False: a measured float (URDF), kept as a sympy Float


@dataclass(frozen=True)
class Name:
    name: str


@dataclass(frozen=True)
class Negate:
    operand: Node


@dataclass(frozen=True)
class Binary:
    op: str
    left: Node
    right: Node


Node = Number | Name | Negate | Binary


@dataclass(frozen=True)
class Expression:
    """A parsed coordinate: evaluate it numerically or symbolically.

    Example:
        >>> e = parse_expression("l0 + l3", {"l0", "l3"})
        >>> e.evaluate({"l0": 0.4, "l3": 0.2})
        0.6000000000000001
    """

    tree: Node
    text: str

    @staticmethod
    def constant(value: float, exact: bool = False) -> Expression:
        """An expression that is a plain number.

        ``exact=True`` (numbers written in robot files) makes its symbolic value the
        exact decimal (``0.45 -> 9/20``); otherwise (URDF, arrays) it is a sympy
        Float, which keeps closed forms of measured geometry short.
        """
        v = float(value)
        return Expression(Number(repr(v), v, exact), repr(v))

    def symbols(self) -> frozenset[str]:
        """The length symbols the expression uses."""
        found: set[str] = set()
        _collect_names(self.tree, found)
        found.discard("pi")
        return frozenset(found)

    def evaluate(self, values: Mapping[str, float]) -> float:
        """The expression's value with ``values`` for the length symbols."""
        return _evaluate(self.tree, values)

    def to_sympy(self, symbols: Mapping[str, sympy.Symbol]) -> sympy.Expr:
        """The expression over sympy symbols, with exact rationals for decimal literals."""
        return _to_sympy(self.tree, symbols)


def parse_expression(text: str, declared: set[str] | frozenset[str]) -> Expression:
    """Parse ``text`` with the restricted grammar; names must be in ``declared`` or be ``pi``.

    Raises:
        ExpressionError: one-line reason (unknown name, stray character, unbalanced
            parentheses, too long or too deeply nested).
    """
    if not isinstance(text, str):
        raise ExpressionError(
            f"expected a number or an expression string, got {type(text).__name__}"
        )
    if len(text) > MAX_EXPRESSION_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_EXPRESSION_LENGTH} characters")
    allowed = _CHARACTERS.match(text)
    if allowed is not None and allowed.end() < len(text):
        raise ExpressionError(f"character {text[allowed.end()]!r} is not allowed in {text!r}")
    source = " ".join(text.split())  # any whitespace between tokens, as a space
    if not source:
        raise ExpressionError("empty expression")
    depth = deepest = 0
    for character in source:
        depth += (character == "(") - (character == ")")
        deepest = max(deepest, depth)
    try:
        body = ast.parse(source, mode="eval").body
    except SyntaxError as exc:
        raise ExpressionError(f"cannot read {text!r}: {exc.msg}") from None
    tree = _Reader(source, frozenset(declared), text).node(body, deepest)
    return Expression(tree, text.strip())


class _Reader:
    """The whitelist: ``ast`` nodes of the grammar -> the expression tree, anything else
    refused with one line naming it."""

    def __init__(self, source: str, declared: frozenset[str], text: str) -> None:
        self.source = source
        self.declared = declared
        self.text = text

    def node(self, node: ast.expr, depth: int) -> Node:
        if depth > MAX_NESTING_DEPTH:  # parentheses, then each unary sign, counted
            raise ExpressionError(f"expression nested deeper than {MAX_NESTING_DEPTH}")
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            return Binary(_BINARY[type(node.op)], self.node(node.left, depth),
                          self.node(node.right, depth))
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            operand = self.node(node.operand, depth + 1)
            return Negate(operand) if isinstance(node.op, ast.USub) else operand
        if isinstance(node, ast.Name):
            if node.id != "pi" and node.id not in self.declared:
                known = ", ".join(sorted(self.declared)) or "none"
                raise ExpressionError(
                    f"unknown symbol {node.id!r} in {self.text!r} (declared lengths: {known})"
                )
            return Name(node.id)
        if isinstance(node, ast.Constant):
            written = ast.get_source_segment(self.source, node) or ""
            if _DECIMAL.fullmatch(written) and type(node.value) in (int, float):
                return Number(written, float(written))
            raise ExpressionError(f"{written!r} is not a decimal number: {self.text!r}")
        if isinstance(node, ast.Call):
            raise ExpressionError(f"function calls are not allowed: {self.text!r}")
        raise ExpressionError(
            f"{ast.get_source_segment(self.source, node)!r} is not allowed in {self.text!r} "
            "(only numbers, lengths, pi, + - * / and parentheses)")


def _collect_names(node: Node, out: set[str]) -> None:
    if isinstance(node, Name):
        out.add(node.name)
    elif isinstance(node, Negate):
        _collect_names(node.operand, out)
    elif isinstance(node, Binary):
        _collect_names(node.left, out)
        _collect_names(node.right, out)


def _fold(node: Node, leaf: Callable[[Number | Name], Any]) -> Any:
    """Evaluate the tree with ``leaf`` for numbers and names; + - * / and unary minus as in
    Python (so the same walk gives floats or sympy expressions)."""
    if isinstance(node, (Number, Name)):
        return leaf(node)
    if isinstance(node, Negate):
        return -_fold(node.operand, leaf)
    a = _fold(node.left, leaf)
    b = _fold(node.right, leaf)
    if node.op == "+":
        return a + b
    if node.op == "-":
        return a - b
    if node.op == "*":
        return a * b
    if b == 0:  # a float 0.0 or sympy's exact 0
        raise ExpressionError("division by zero")
    return a / b


def _evaluate(node: Node, values: Mapping[str, float]) -> float:
    def leaf(x: Number | Name) -> float:
        if isinstance(x, Number):
            return x.value
        return math.pi if x.name == "pi" else float(values[x.name])

    return _fold(node, leaf)


def _to_sympy(node: Node, symbols: Mapping[str, sympy.Symbol]) -> sympy.Expr:
    import sympy

    def leaf(x: Number | Name) -> sympy.Expr:
        if isinstance(x, Name):
            return sympy.pi if x.name == "pi" else symbols[x.name]
        if x.exact:
            return sympy.Rational(x.text)
        return sympy.Integer(int(x.value)) if x.value.is_integer() else sympy.Float(x.value)

    return _fold(node, leaf)
