"""Arithmetic expressions of OpenSim's expression-based elements, parsed without ``eval``.

OpenSim evaluates e.g. ``ExpressionBasedCoordinateForce.expression`` with the Lepton library.
:func:`parse_expression` reads the subset of Lepton's syntax that such files use and returns an
:class:`Expression`, a small syntax tree that evaluates numerically (floats / numpy arrays) or
on CasADi expressions (casadi is imported only for casadi arguments).

Grammar (Lepton's precedences, verified against OpenSim 4.6 in ``tests/test_moco_opensim.py``)::

    expression := operand (binary-operator operand)*
    operand    := '-' operand   (binds tighter than * and /, looser than ^: -q^2 = -(q^2))
                | number | name | name '(' expression (',' expression)* ')' | '(' expression ')'

* binary operators ``+ -`` (lowest), ``* /``, ``^`` (highest, right-associative: 2^3^2 = 2^9);
* numbers: ``12``, ``1.5``, ``.5``, ``2e-3``, ``1.5E+2``;
* names: ``[A-Za-z_][A-Za-z0-9_]*``; a name is a variable unless followed by ``(``;
* functions: ``exp log sqrt sin cos tan tanh abs square cube`` (one argument) and ``min max``
  (two arguments). Anything else (unknown functions, unknown variables, other characters)
  raises ``ValueError`` naming the offending token and its position.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

__all__ = ["Expression", "parse_expression", "FUNCTIONS"]

#: function name -> number of arguments
FUNCTIONS = {"exp": 1, "log": 1, "sqrt": 1, "sin": 1, "cos": 1, "tan": 1, "tanh": 1, "abs": 1,
             "square": 1, "cube": 1, "min": 2, "max": 2}
_BINARY = {"+": (0, True), "-": (0, True), "*": (1, True), "/": (1, True), "^": (3, False)}
_NEGATE_PRECEDENCE = 2
_TOKEN = re.compile(r"\s*(?:(?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)|(?P<name>[A-Za-z_]\w*)"
                    r"|(?P<op>[-+*/^(),]))")


def _tokens(text: str) -> list[tuple[str, str, int]]:
    """(kind, text, position) tokens; kind 'num' | 'name' | 'op' | 'end'."""
    out, pos = [], 0
    while pos < len(text):
        if text[pos:].strip() == "":
            break
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            bad = text[pos:].lstrip()[:1]
            raise ValueError(f"unexpected character {bad!r} at position {len(text) - len(text[pos:].lstrip())}")
        kind = m.lastgroup
        out.append((kind, m.group(kind), m.start(kind)))
        pos = m.end()
    out.append(("end", "", len(text)))
    return out


class _Parser:
    def __init__(self, text: str, variables: tuple[str, ...]):
        self.text = text
        self.toks = _tokens(text)
        self.i = 0
        self.variables = variables

    def peek(self):
        return self.toks[self.i]

    def take(self):
        t = self.toks[self.i]
        self.i += 1
        return t

    def expect(self, op: str):
        t = self.take()
        if t[0] != "op" or t[1] != op:
            raise ValueError(f"expected {op!r} at position {t[2]}, found {t[1] or 'the end'!r}")

    def parse(self):
        node = self.precedence(0)
        t = self.peek()
        if t[0] != "end":
            raise ValueError(f"unexpected {t[1]!r} at position {t[2]}")
        return node

    def precedence(self, minimum: int):
        self.depth = getattr(self, "depth", 0) + 1
        try:
            return self._precedence(minimum)
        finally:
            self.depth -= 1

    def _precedence(self, minimum: int):
        if self.depth > MAX_DEPTH:
            raise ValueError(f"nested more than {MAX_DEPTH} levels deep")
        t = self.peek()
        if t[0] == "op" and t[1] == "-":
            self.take()
            node = ("neg", self.precedence(_NEGATE_PRECEDENCE))
        else:
            node = self.primary()
        while True:
            t = self.peek()
            if t[0] != "op" or t[1] not in _BINARY:
                return node
            prec, left = _BINARY[t[1]]
            if prec < minimum:
                return node
            self.take()
            node = ("bin", t[1], node, self.precedence(prec + 1 if left else prec))

    def primary(self):
        kind, text, pos = self.take()
        if kind == "num":
            return ("num", float(text))
        if kind == "name":
            nxt = self.peek()
            if nxt[0] == "op" and nxt[1] == "(":
                return self.call(text, pos)
            if text not in self.variables:
                raise ValueError(f"unknown variable {text!r} at position {pos} (allowed: "
                                 f"{', '.join(self.variables) or 'none'})")
            return ("var", text)
        if kind == "op" and text == "(":
            node = self.precedence(0)
            self.expect(")")
            return node
        raise ValueError(f"expected a number, name or '(' at position {pos}, found {text or 'the end'!r}")

    def call(self, name: str, pos: int):
        if name not in FUNCTIONS:
            raise ValueError(f"unknown function {name!r} at position {pos} (allowed: {', '.join(FUNCTIONS)})")
        self.expect("(")
        args = [self.precedence(0)]
        while self.peek()[:2] == ("op", ","):
            self.take()
            args.append(self.precedence(0))
        self.expect(")")
        if len(args) != FUNCTIONS[name]:
            raise ValueError(f"function {name!r} at position {pos} takes {FUNCTIONS[name]} argument(s), "
                             f"got {len(args)}")
        return ("call", name, tuple(args))


def _backend(values) -> dict:
    """Elementary functions for numeric (numpy) or CasADi arguments."""
    if any(type(v).__module__.split(".")[0] == "casadi" for v in values):
        import casadi as ca  # noqa: PLC0415 -- lazy on purpose (bridge processes import this module)

        return {"exp": ca.exp, "log": ca.log, "sqrt": ca.sqrt, "sin": ca.sin, "cos": ca.cos, "tan": ca.tan,
                "tanh": ca.tanh, "abs": ca.fabs, "min": ca.fmin, "max": ca.fmax, "pow": lambda a, b: a ** b}
    return {"exp": np.exp, "log": np.log, "sqrt": np.sqrt, "sin": np.sin, "cos": np.cos, "tan": np.tan,
            "tanh": np.tanh, "abs": np.abs, "min": np.minimum, "max": np.maximum, "pow": np.power}


@dataclass(frozen=True)
class Expression:
    """A parsed expression: ``text`` as written, ``variables`` the names it may use, ``tree``
    its syntax tree. ``expr(q=..., qdot=...)`` evaluates it (all used variables required)."""

    text: str
    variables: tuple[str, ...]
    tree: tuple = field(repr=False)

    def used_variables(self) -> tuple[str, ...]:
        """Variable names that occur in the expression, in order of first occurrence."""
        out: list[str] = []

        def walk(n):
            if n[0] == "var" and n[1] not in out:
                out.append(n[1])
            for child in n[1:]:
                if isinstance(child, tuple) and child and isinstance(child[0], str):
                    walk(child)
                elif isinstance(child, tuple):
                    for c in child:
                        walk(c)

        walk(self.tree)
        return tuple(out)

    def __call__(self, **values):
        missing = [v for v in self.used_variables() if v not in values]
        if missing:
            raise TypeError(f"expression {self.text!r} needs values for {missing}")
        return _evaluate(self.tree, values, _backend(values.values()))


def _evaluate(node, values: Mapping, f: dict):
    kind = node[0]
    if kind == "num":
        return node[1]
    if kind == "var":
        v = values[node[1]]
        return np.asarray(v, dtype=float) if isinstance(v, (list, tuple)) else v
    if kind == "neg":
        return -_evaluate(node[1], values, f)
    if kind == "bin":
        a, b = _evaluate(node[2], values, f), _evaluate(node[3], values, f)
        op = node[1]
        if op == "+":
            return a + b
        if op == "-":
            return a - b
        if op == "*":
            return a * b
        if op == "/":
            return a / b
        return f["pow"](a, b)
    name, args = node[1], [_evaluate(a, values, f) for a in node[2]]
    if name == "square":
        return args[0] * args[0]
    if name == "cube":
        return args[0] * args[0] * args[0]
    return f[name](*args)


#: Deepest nesting of parentheses, signs and operators an expression may have.
MAX_DEPTH = 200


def parse_expression(text: str, variables: tuple[str, ...] | list[str]) -> Expression:
    """Parse ``text`` (see module doc) allowing the variable names ``variables``.

    Raises ``ValueError`` for anything outside the grammar. Numbers must be finite.
    """
    if not isinstance(text, str) or not text.strip():
        raise ValueError("empty expression")
    tree = _Parser(text, tuple(variables)).parse()

    def check(n):
        if n[0] == "num" and not math.isfinite(n[1]):
            raise ValueError(f"number {n[1]} is not finite")
        for child in n[1:]:
            if isinstance(child, tuple) and child and isinstance(child[0], str):
                check(child)
            elif isinstance(child, tuple):
                for c in child:
                    check(c)

    check(tree)
    return Expression(text.strip(), tuple(variables), tree)
