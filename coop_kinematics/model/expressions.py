"""Length expressions in robot files, read by a small restricted parser.

A robot file may write a coordinate as an expression of its declared length
symbols, for instance ``l0 + l3`` or ``-(a8 + b8) / 2``. The grammar is

    expr   := term (('+' | '-') term)*
    term   := unary (('*' | '/') unary)*
    unary  := '-' unary | '+' unary | atom
    atom   := NUMBER | NAME | '(' expr ')'

where NAME is a declared length symbol or the constant ``pi``. Nothing else is
accepted: no calls, no attributes, no indexing, no strings. File contents never
reach ``eval``, ``sympify`` or ``parse_expr``; the parsed tree is evaluated by
the two small walkers below, to a float or to a sympy expression.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # sympy is imported lazily: numeric users never pay for it
    import sympy

MAX_EXPRESSION_LENGTH = 200
MAX_NESTING_DEPTH = 32

_TOKEN = re.compile(
    r"\s*(?:(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)|(?P<op>[-+*/()]))"
)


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
    tokens = _tokenize(text)
    parser = _Parser(tokens, frozenset(declared), text)
    tree = parser.expr(0)
    if parser.pos != len(tokens):
        raise ExpressionError(f"unexpected {tokens[parser.pos][1]!r} in {text!r}")
    return Expression(tree, text.strip())


def _tokenize(text: str) -> list[tuple[str, str]]:
    tokens: list[tuple[str, str]] = []
    pos = 0
    stripped_end = len(text.rstrip())
    while pos < stripped_end:
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            bad = text[pos:].lstrip()[:1]
            raise ExpressionError(f"character {bad!r} is not allowed in {text!r}")
        kind = m.lastgroup
        assert kind is not None
        tokens.append((kind, m.group(kind)))
        pos = m.end()
    if not tokens:
        raise ExpressionError("empty expression")
    return tokens


class _Parser:
    def __init__(self, tokens: list[tuple[str, str]], declared: frozenset[str], text: str) -> None:
        self.tokens = tokens
        self.pos = 0
        self.declared = declared
        self.text = text

    def _peek(self) -> tuple[str, str] | None:
        return self.tokens[self.pos] if self.pos < len(self.tokens) else None

    def _take(self) -> tuple[str, str]:
        tok = self._peek()
        if tok is None:
            raise ExpressionError(f"expression ends too early: {self.text!r}")
        self.pos += 1
        return tok

    def _check_depth(self, depth: int) -> None:
        if depth > MAX_NESTING_DEPTH:
            raise ExpressionError(f"expression nested deeper than {MAX_NESTING_DEPTH}")

    def expr(self, depth: int) -> Node:
        self._check_depth(depth)
        node = self.term(depth)
        while (tok := self._peek()) is not None and tok[1] in "+-" and tok[0] == "op":
            self.pos += 1
            node = Binary(tok[1], node, self.term(depth))
        return node

    def term(self, depth: int) -> Node:
        node = self.unary(depth)
        while (tok := self._peek()) is not None and tok[1] in "*/" and tok[0] == "op":
            self.pos += 1
            node = Binary(tok[1], node, self.unary(depth))
        return node

    def unary(self, depth: int) -> Node:
        self._check_depth(depth)
        tok = self._peek()
        if tok is not None and tok == ("op", "-"):
            self.pos += 1
            return Negate(self.unary(depth + 1))
        if tok is not None and tok == ("op", "+"):
            self.pos += 1
            return self.unary(depth + 1)
        return self.atom(depth)

    def atom(self, depth: int) -> Node:
        kind, value = self._take()
        if kind == "number":
            return Number(value, float(value))
        if kind == "name":
            if value != "pi" and value not in self.declared:
                known = ", ".join(sorted(self.declared)) or "none"
                raise ExpressionError(
                    f"unknown symbol {value!r} in {self.text!r} (declared lengths: {known})"
                )
            nxt = self._peek()
            if nxt is not None and nxt == ("op", "("):
                raise ExpressionError(f"function calls are not allowed: {self.text!r}")
            return Name(value)
        if value == "(":
            node = self.expr(depth + 1)
            if self._take() != ("op", ")"):
                raise ExpressionError(f"missing ')' in {self.text!r}")
            return node
        raise ExpressionError(f"unexpected {value!r} in {self.text!r}")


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
