"""A small, safe evaluator for the ``{expr}`` values of scene files (docs/contract.md section 1).

Scene files are untrusted input, so expressions are read by the recursive-descent
parser below and never by :func:`eval`. The grammar, loosest binding first::

    expr    := term (("+" | "-") term)*
    term    := unary (("*" | "/") unary)*
    unary   := ("+" | "-") unary | power
    power   := atom ("^" unary)?          # right-associative
    atom    := number | name | function "(" expr ")" | "(" expr ")"

so ``^`` binds tighter than unary minus (``-2^2`` is -4) and its exponent may
carry a sign (``2^-1`` is 0.5). Names are ``t`` (time), ``dgr`` (pi/180) and
``pi``; functions are ``sqrt abs sin cos tan exp log asin acos atan``. Numbers are
C decimals such as ``.5`` or ``1.8e-15``; ``#`` comments run to the end of the line.

Arithmetic is Python float arithmetic with :mod:`math`. Every intermediate result
must be finite: a division by zero, a domain error (``sqrt(-1)``, ``log(0)``) or an
overflow is a :class:`~raytracer.core.errors.SceneError` located at the operator or
function responsible.

Examples
--------
>>> from raytracer.core.errors import Location
>>> evaluate("-2^2 + 2^-1", Location("s.scd", 1, 2))
-3.5
>>> evaluate("90*dgr - pi/2", Location("s.scd", 1, 2))
0.0
>>> evaluate("2*t", Location("s.scd", 1, 2), time=1.5)
3.0
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from raytracer.core.errors import Location, SceneError
from raytracer.scene.lexer import bad_character_message

__all__ = ["FUNCTIONS", "MAX_DEPTH", "evaluate"]

#: The functions an expression may call, by name.
FUNCTIONS: dict[str, Callable[[float], float]] = {
    "sqrt": math.sqrt,
    "abs": math.fabs,
    "sin": math.sin,
    "cos": math.cos,
    "tan": math.tan,
    "exp": math.exp,
    "log": math.log,
    "asin": math.asin,
    "acos": math.acos,
    "atan": math.atan,
}

#: How deeply parentheses, signs and powers may nest. Each level costs a few
#: Python stack frames; this keeps far below the interpreter's recursion limit.
MAX_DEPTH = 64

_SCAN = re.compile(
    r"(?P<newline>\r\n|\r|\n)"
    r"|(?P<blank>[ \t]+)"
    r"|(?P<comment>#[^\r\n]*)"
    r"|(?P<number>(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<op>[-+*/^()])"
)

_END = "end"
_BAD = "bad"  # a character that starts no token; the scan stops there


@dataclass(frozen=True, slots=True)
class _Tok:
    kind: str  # "number", "name", "op", _END or _BAD
    text: str
    where: Location


def _describe(tok: _Tok) -> str:
    if tok.kind == _END:
        return "the end of the expression"
    return repr(tok.text)


def _fmt(x: float) -> str:
    """Format a number for a message, in parentheses when negative (``(-8)^0.5``)."""
    text = f"{x:.6g}"
    return f"({text})" if x < 0 else text


def _scan(text: str, start: Location) -> Iterator[_Tok]:
    """Split expression text into tokens, lazily, ending with an end token at the brace.

    Lazy, so that an error is reported at the first problem from the left,
    whether it is a bad character or bad syntax.
    """
    file, line, col = start.file, start.line, start.col
    pos = 0
    while pos < len(text):
        match = _SCAN.match(text, pos)
        if match is None:
            # Reported only when the parser reaches it, so that an earlier syntax
            # error is reported first.
            yield _Tok(_BAD, text[pos], Location(file, line, col))
            return
        kind = match.lastgroup
        if kind == "newline":
            line, col = line + 1, 1
        else:
            if kind in ("number", "name", "op"):
                yield _Tok(kind, match.group(), Location(file, line, col))
            col += match.end() - pos
        pos = match.end()
    yield _Tok(_END, "", Location(file, line, col))


class _Evaluator:
    """Recursive-descent parser that evaluates as it goes (no tree is built)."""

    def __init__(self, tokens: Iterator[_Tok], time: float) -> None:
        self.tokens = tokens
        self.current = next(tokens)
        self.depth = 0
        self.variables = {"t": time, "dgr": math.pi / 180.0, "pi": math.pi}

    # Token helpers

    def peek(self) -> _Tok:
        return self.current

    def take(self) -> _Tok:
        tok = self.current
        if tok.kind != _END and tok.kind != _BAD:
            self.current = next(self.tokens)
        return tok

    def at_op(self, *ops: str) -> bool:
        tok = self.current
        return tok.kind == "op" and tok.text in ops

    def expect_close(self, opener: _Tok) -> None:
        tok = self.take()
        if not (tok.kind == "op" and tok.text == ")"):
            at = f"{opener.where.line}:{opener.where.col}"
            raise _unexpected(tok, f"expected ')' to close the '(' at {at}")

    # Grammar rules

    def whole(self) -> float:
        if self.peek().kind == _END:
            raise SceneError("empty expression", self.peek().where)
        value = self.expr()
        tok = self.peek()
        if tok.kind != _END:
            if tok.kind == "op" and tok.text == ")":
                raise SceneError("unexpected ')' without a matching '('", tok.where)
            raise _unexpected(tok, "expected an operator")
        return value

    def expr(self) -> float:
        value = self.term()
        while self.at_op("+", "-"):
            op = self.take()
            rhs = self.term()
            value = _checked(value + rhs if op.text == "+" else value - rhs, op)
        return value

    def term(self) -> float:
        value = self.unary()
        while self.at_op("*", "/"):
            op = self.take()
            rhs = self.unary()
            if op.text == "*":
                value = _checked(value * rhs, op)
            elif rhs == 0.0:
                raise SceneError("division by zero", op.where)
            else:
                value = _checked(value / rhs, op)
        return value

    def unary(self) -> float:
        # Every level of nesting passes through here, so this is where depth is counted.
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise SceneError(
                f"expression nested too deeply (more than {MAX_DEPTH} levels)", self.peek().where
            )
        if self.at_op("+", "-"):
            sign = self.take().text
            value = self.unary()
            value = -value if sign == "-" else value
        else:
            value = self.power()
        self.depth -= 1
        return value

    def power(self) -> float:
        base = self.atom()
        if not self.at_op("^"):
            return base
        op = self.take()
        exponent = self.unary()
        return _power(base, exponent, op)

    def atom(self) -> float:
        tok = self.take()
        if tok.kind == "number":
            value = float(tok.text)
            if not math.isfinite(value):
                raise SceneError(f"number out of range: {tok.text!r}", tok.where)
            return value
        if tok.kind == "name":
            return self.name(tok)
        if tok.kind == "op" and tok.text == "(":
            value = self.expr()
            self.expect_close(tok)
            return value
        raise _unexpected(tok, "expected a number, a name or '('")

    def name(self, tok: _Tok) -> float:
        if tok.text in self.variables:
            return self.variables[tok.text]
        function = FUNCTIONS.get(tok.text)
        if function is None:
            known = ", ".join(["t", "dgr", "pi", *FUNCTIONS])
            raise SceneError(f"unknown name {tok.text!r} (known names: {known})", tok.where)
        opener = self.take()
        if not (opener.kind == "op" and opener.text == "("):
            if opener.kind == _BAD:
                raise _unexpected(opener, "")
            usage = f"function {tok.text!r} needs its argument in parentheses, e.g. {tok.text}(x)"
            raise SceneError(usage, opener.where)
        argument = self.expr()
        self.expect_close(opener)
        return _call(tok, function, argument)


def _unexpected(tok: _Tok, expected: str) -> SceneError:
    """Build the error for a token the grammar does not allow here."""
    if tok.kind == _BAD:
        return SceneError(bad_character_message(tok.text), tok.where)
    return SceneError(f"{expected}, got {_describe(tok)}", tok.where)


def _checked(value: float, op: _Tok) -> float:
    """Return ``value`` if finite; an operation on finite numbers is otherwise an overflow."""
    if not math.isfinite(value):
        raise SceneError(f"overflow: the result of {op.text!r} is too large", op.where)
    return value


def _power(base: float, exponent: float, op: _Tok) -> float:
    if base == 0.0 and exponent < 0.0:
        raise SceneError(f"division by zero: 0^{_fmt(exponent)}", op.where)
    try:
        # math.pow is a constant-time C call for floats: huge exponents overflow, not hang.
        value = math.pow(base, exponent)
    except OverflowError:
        message = f"overflow: {_fmt(base)}^{_fmt(exponent)} is too large"
        raise SceneError(message, op.where) from None
    except ValueError:
        raise SceneError(
            f"domain error: {_fmt(base)}^{_fmt(exponent)} is undefined"
            " (a negative number to a fractional power)",
            op.where,
        ) from None
    return _checked(value, op)


def _call(tok: _Tok, function: Callable[[float], float], argument: float) -> float:
    call = f"{tok.text}({argument:.6g})"
    try:
        value = function(argument)
    except OverflowError:
        raise SceneError(f"overflow: {call} is too large", tok.where) from None
    except ValueError:
        raise SceneError(f"domain error: {call} is undefined", tok.where) from None
    if not math.isfinite(value):
        raise SceneError(f"overflow: {call} is too large", tok.where)
    return value


def evaluate(text: str, start: Location, *, time: float = 0.0) -> float:
    """Evaluate the text of a ``{...}`` expression.

    Parameters
    ----------
    text : str
        What is between the braces; may span lines and hold ``#`` comments.
    start : Location
        Where ``text`` starts in the scene file (just after the ``{``), so that
        errors point at the offending character.
    time : float
        The value of the variable ``t``.

    Returns
    -------
    float
        The value, always finite.

    Raises
    ------
    SceneError
        For a syntax error, an unknown name, a division by zero, a domain error,
        an overflow or nesting deeper than :data:`MAX_DEPTH`, located at the
        character responsible.

    Examples
    --------
    >>> evaluate("sqrt(16) * (1 + 2)", Location("s.scd", 3, 8))
    12.0
    >>> evaluate("log(0)", Location("s.scd", 3, 8))
    Traceback (most recent call last):
      ...
    raytracer.core.errors.SceneError: s.scd:3:8: domain error: log(0) is undefined
    """
    return _Evaluator(_scan(text, start), float(time)).whole()
