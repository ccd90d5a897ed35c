"""Tests of the ``{expr}`` evaluator: values, precedence, errors and their columns."""

import builtins
import math
import re
import time as clock

import pytest
from hypothesis import given
from hypothesis import strategies as st

from raytracer.core.errors import Location, SceneError
from raytracer.scene.expressions import FUNCTIONS, MAX_DEPTH, evaluate

START = Location("f.scd", 3, 10)  # where the text starts: just after the '{'


def ev(text, time=0.0):
    return evaluate(text, START, time=time)


def ev_error(text, time=0.0):
    with pytest.raises(SceneError) as info:
        ev(text, time)
    return info.value


# --------------------------------------------------------------------------
# Values


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("1", 1.0),
        ("1+2", 3.0),
        ("7-10", -3.0),
        ("6*7", 42.0),
        ("1/4", 0.25),
        ("2^10", 1024.0),
        (".5", 0.5),
        ("3.", 3.0),
        ("1.8e-15", 1.8e-15),
        ("1E3", 1000.0),
        ("2e+2", 200.0),
        ("007", 7.0),
        ("+3", 3.0),
        ("-3", -3.0),
        ("--3", 3.0),
        ("+-+3", -3.0),
        ("  1 \t+\t2  ", 3.0),
    ],
)
def test_values(text, value):
    assert ev(text) == value


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("2+3*4", 14.0),
        ("2*3+4", 10.0),
        ("(2+3)*4", 20.0),
        ("10-4-3", 3.0),  # left-associative
        ("10-(4-3)", 9.0),
        ("8/4/2", 1.0),
        ("8/(4/2)", 4.0),
        ("2^3^2", 512.0),  # right-associative
        ("(2^3)^2", 64.0),
        ("-2^2", -4.0),  # ^ binds tighter than unary minus
        ("(-2)^2", 4.0),
        ("2^-1", 0.5),  # the exponent may carry a sign
        ("2^-2^2", 0.0625),
        ("-2^-2", -0.25),
        ("2*-3", -6.0),
        ("2--3", 5.0),
        ("-3*2", -6.0),
        ("2*3^2", 18.0),
        ("-(1+2)*2", -6.0),
        ("2^3*2", 16.0),
        ("1+2^2*3", 13.0),
    ],
)
def test_precedence_and_associativity(text, value):
    assert ev(text) == value


def test_constants_and_variables():
    assert ev("pi") == math.pi
    assert ev("dgr") == math.pi / 180
    assert ev("180*dgr") == 180 * (math.pi / 180)
    assert ev("t") == 0.0
    assert ev("t", time=2.5) == 2.5
    assert ev("2*t+1", time=-1.5) == -2.0


def test_time_variable_accepts_an_int():
    assert ev("t/2", time=3) == 1.5


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("sqrt(16)", 4.0),
        ("abs(-3)", 3.0),
        ("abs(3)", 3.0),
        ("sin(pi/2)", 1.0),
        ("cos(0)", 1.0),
        ("tan(0)", 0.0),
        ("exp(0)", 1.0),
        ("log(1)", 0.0),
        ("asin(1)", math.pi / 2),
        ("acos(1)", 0.0),
        ("atan(1)", math.pi / 4),
        ("sin(90*dgr)", 1.0),
        ("sqrt(sqrt(16))", 2.0),
        ("-sqrt(4)^2", -4.0),
        ("cos( 0 )", 1.0),
        ("cos (0)", 1.0),
    ],
)
def test_functions(text, value):
    assert ev(text) == pytest.approx(value, abs=1e-15)


def test_every_function_is_the_math_module_one():
    for name in ["sqrt", "sin", "cos", "tan", "exp", "log", "asin", "acos", "atan"]:
        assert ev(f"{name}(0.5)") == getattr(math, name)(0.5)
    assert set(FUNCTIONS) == {
        "sqrt",
        "abs",
        "sin",
        "cos",
        "tan",
        "exp",
        "log",
        "asin",
        "acos",
        "atan",
    }


def test_comments_and_line_breaks():
    assert ev("1 + # one\n 2 # two\r\n * 3") == 7.0
    assert ev("# all comment\n 4") == 4.0


def test_results_are_floats():
    assert type(ev("1")) is float
    assert type(ev("abs(-1)")) is float


def test_underflow_is_not_an_error():
    assert ev("2^-2000") == 0.0
    assert ev("exp(-1000)") == 0.0
    assert ev("1e-400") == 0.0


def test_zero_to_the_zero_is_one():
    assert ev("0^0") == 1.0


def test_negative_base_to_integer_power():
    assert ev("(-2)^3") == -8.0


def test_does_not_use_eval(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("eval, exec or compile was called")

    for name in ("eval", "exec", "compile"):
        monkeypatch.setattr(builtins, name, forbidden)
    assert ev("sqrt(2)^2 + sin(t)", time=1.0) == pytest.approx(2 + math.sin(1.0))


# --------------------------------------------------------------------------
# Errors and where they are reported (START is line 3, column 10)


@pytest.mark.parametrize(
    ("text", "message", "line", "col"),
    [
        # Names
        ("1 + x", "unknown name 'x'", 3, 14),
        ("PI", "unknown name 'PI'", 3, 10),
        ("Sin(1)", "unknown name 'Sin'", 3, 10),
        ("T", "unknown name 'T'", 3, 10),
        ("__import__('os')", "unknown name '__import__'", 3, 10),
        ("sin", "function 'sin' needs its argument in parentheses", 3, 13),
        ("sin 1", "function 'sin' needs its argument in parentheses", 3, 14),
        # Syntax
        ("", "empty expression", 3, 10),
        ("  # nothing but a comment", "empty expression", 3, 35),
        ("1 +", "expected a number, a name or '\\(', got the end of the expression", 3, 13),
        ("1 2", "expected an operator, got '2'", 3, 12),
        ("t(2)", "expected an operator, got '\\('", 3, 11),
        ("(1 + 2", "expected '\\)' to close the '\\(' at 3:10, got the end", 3, 16),
        ("sqrt(1", "expected '\\)' to close the '\\(' at 3:14", 3, 16),
        ("1 + 2)", "unexpected '\\)' without a matching '\\('", 3, 15),
        ("()", "expected a number, a name or '\\(', got '\\)'", 3, 11),
        ("().__class__", "expected a number, a name or '\\(', got '\\)'", 3, 11),
        ("2 ^ * 3", "expected a number, a name or '\\(', got '\\*'", 3, 14),
        ("1.2.3", "expected an operator, got '.3'", 3, 13),
        ("2x", "expected an operator, got 'x'", 3, 11),
        ("1 ; 2", "unexpected character ';'", 3, 12),
        ("a'", "unknown name 'a'", 3, 10),  # the first problem from the left
        ("1 + '", 'unexpected character "\'"', 3, 14),
        ("1 + {2}", "unexpected character '{'", 3, 14),
        ("1,5", "unexpected character ','", 3, 11),
        ("1 == 1", "unexpected character '='", 3, 12),
        # Arithmetic
        ("1/0", "division by zero", 3, 11),
        ("1 / (1 - 1)", "division by zero", 3, 12),
        ("0^-1", "division by zero", 3, 11),
        ("sqrt(-1)", "domain error: sqrt\\(-1\\) is undefined", 3, 10),
        ("2 * log(0)", "domain error: log\\(0\\) is undefined", 3, 14),
        ("log(-1)", "domain error", 3, 10),
        ("asin(2)", "domain error", 3, 10),
        ("acos(-1.5)", "domain error", 3, 10),
        ("(-8)^(1/3)", "domain error: \\(-8\\)\\^0.333333 is undefined", 3, 14),
        ("exp(1000)", "overflow: exp\\(1000\\) is too large", 3, 10),
        ("1e308 * 10", "overflow: the result of '\\*' is too large", 3, 16),
        ("1e308 + 1e308", "overflow: the result of '\\+' is too large", 3, 16),
        ("-1e308 - 1e308", "overflow: the result of '-' is too large", 3, 17),
        ("1e308 / 1e-308", "overflow: the result of '/' is too large", 3, 16),
        ("10^400", "overflow", 3, 12),
        ("9^9^9^9", "overflow: 9\\^3.8742e\\+08 is too large", 3, 13),  # 9^(9^9) overflows
        ("1e999", "number out of range: '1e999'", 3, 10),
        ("1 + 1e400", "number out of range", 3, 14),
    ],
)
def test_errors_are_located(text, message, line, col):
    err = ev_error(text)
    assert err.where == Location("f.scd", line, col), str(err)
    assert re.match(message, err.message), err.message


def test_error_location_across_line_breaks():
    err = ev_error("1 +\n  # comment\r\n  2 * foo")
    assert err.message.startswith("unknown name 'foo'")
    assert err.where == Location("f.scd", 5, 7)


def test_error_location_after_a_lone_cr():
    err = ev_error("1 +\r  /")
    assert err.where == Location("f.scd", 4, 3)


def test_error_string_names_file_line_and_column():
    assert str(ev_error("1/0")) == "f.scd:3:11: division by zero"


def test_unknown_name_lists_the_known_names():
    assert "t, dgr, pi, sqrt" in ev_error("x").message


def test_names_are_case_sensitive():
    for text in ("Pi", "DGR", "SQRT(4)", "Cos(0)"):
        assert ev_error(text).message.startswith("unknown name")


def test_huge_powers_fail_fast():
    begin = clock.perf_counter()
    for text in ("9^9^9^9", "9^9^9^9^9^9^9^9", "10^10^10", "(1+1e-15)^1e300", "2^1e308"):
        assert ev_error(text).message.startswith("overflow")
    assert clock.perf_counter() - begin < 1.0


# --------------------------------------------------------------------------
# Nesting


def test_moderate_nesting_is_fine():
    depth = MAX_DEPTH // 2
    assert ev("(" * depth + "1" + ")" * depth) == 1.0
    assert ev("-" * depth + "1") == 1.0
    assert ev("sqrt(" * depth + "1" + ")" * depth) == 1.0


@pytest.mark.parametrize(
    "text",
    [
        "(" * 1000 + "1" + ")" * 1000,
        "(" * 100_000,
        "-" * 10_000 + "1",
        "2^" * 10_000 + "1",
        "abs(" * 1000 + "1" + ")" * 1000,
        "(-" * 500 + "1" + ")" * 500,
    ],
)
def test_deep_nesting_is_a_clean_error(text):
    err = ev_error(text)
    assert err.message == f"expression nested too deeply (more than {MAX_DEPTH} levels)"
    assert err.where.line == 3
    assert 10 < err.where.col < 10 + 5 * MAX_DEPTH


def test_depth_is_released_after_each_parenthesis():
    # Many shallow groups in a row are fine: only nesting counts.
    assert ev("+".join(["((1))"] * 1000)) == 1000.0


# --------------------------------------------------------------------------
# Property: random expression trees evaluate as a direct evaluation of the tree

# A tree is a number (float), a name (str), ("neg", x), ("pos", x), (op, a, b)
# for op in "+-*/^", or ("call", f, x).

_PREC = {"+": 1, "-": 1, "*": 2, "/": 2, "neg": 3, "pos": 3, "^": 4}


class OracleError(Exception):
    pass


def _prec(tree):
    if isinstance(tree, tuple) and tree[0] in _PREC:
        return _PREC[tree[0]]
    return 5  # numbers, names and calls are atoms


def render(tree):
    """Write a tree with as few parentheses as the grammar allows."""
    if isinstance(tree, float):
        return repr(tree)
    if isinstance(tree, str):
        return tree
    op = tree[0]
    if op == "call":
        return f"{tree[1]}({render(tree[2])})"
    if op in ("neg", "pos"):
        inner = render(tree[1])
        if _prec(tree[1]) < 3:
            inner = f"({inner})"
        return ("-" if op == "neg" else "+") + inner
    left, right = render(tree[1]), render(tree[2])
    if op == "^":
        if _prec(tree[1]) <= 4:
            left = f"({left})"
        if _prec(tree[2]) < 3:
            right = f"({right})"
    else:
        if _prec(tree[1]) < _PREC[op]:
            left = f"({left})"
        if _prec(tree[2]) <= _PREC[op]:
            right = f"({right})"
    return f"{left} {op} {right}"


def _finite(value):
    if not math.isfinite(value):
        raise OracleError("not finite")
    return value


def oracle(tree, t):
    """Evaluate a tree directly, raising OracleError where the scene format forbids it."""
    if isinstance(tree, float):
        return tree
    if isinstance(tree, str):
        return {"t": t, "pi": math.pi, "dgr": math.pi / 180}[tree]
    op = tree[0]
    if op == "neg":
        return -oracle(tree[1], t)
    if op == "pos":
        return oracle(tree[1], t)
    if op == "call":
        x = oracle(tree[2], t)
        function = math.fabs if tree[1] == "abs" else getattr(math, tree[1])
        try:
            return _finite(function(x))
        except (ValueError, OverflowError) as error:
            raise OracleError(tree[1]) from error
    a, b = oracle(tree[1], t), oracle(tree[2], t)
    if op == "+":
        return _finite(a + b)
    if op == "-":
        return _finite(a - b)
    if op == "*":
        return _finite(a * b)
    if op == "/":
        if b == 0:
            raise OracleError("division by zero")
        return _finite(a / b)
    try:
        return _finite(math.pow(a, b))
    except (ValueError, OverflowError) as error:
        raise OracleError("pow") from error


_leaves = st.one_of(
    st.floats(min_value=0, max_value=1e6, allow_nan=False, allow_infinity=False).map(abs),
    st.sampled_from([0.0, 0.5, 1.0, 2.0, 3.0, 1e300, 1e-300]),
    st.sampled_from(["t", "pi", "dgr"]),
)


def _extend(children):
    return st.one_of(
        st.tuples(st.sampled_from(["neg", "pos"]), children),
        st.tuples(st.sampled_from(["+", "-", "*", "/", "^"]), children, children),
        st.tuples(st.just("call"), st.sampled_from(sorted(FUNCTIONS)), children),
    )


_trees = st.recursive(_leaves, _extend, max_leaves=12)


@given(_trees, st.floats(min_value=-10, max_value=10))
def test_random_trees_match_a_direct_evaluation(tree, t):
    text = render(tree)
    try:
        expected = oracle(tree, t)
    except OracleError:
        with pytest.raises(SceneError):
            evaluate(text, START, time=t)
        return
    assert evaluate(text, START, time=t) == expected, text


@given(_trees)
def test_rendering_with_full_parentheses_gives_the_same_value(tree):
    # A second rendering that spells every grouping out: checks render() itself.
    def full(node):
        if isinstance(node, float):
            return repr(node)
        if isinstance(node, str):
            return node
        if node[0] == "call":
            return f"{node[1]}({full(node[2])})"
        if node[0] in ("neg", "pos"):
            return ("-" if node[0] == "neg" else "+") + f"({full(node[1])})"
        return f"({full(node[1])}) {node[0]} ({full(node[2])})"

    try:
        expected = evaluate(full(tree), START, time=1.0)
    except SceneError:
        return
    assert evaluate(render(tree), START, time=1.0) == expected
