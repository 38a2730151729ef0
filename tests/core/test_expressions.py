"""ctcgen.core.expressions: numbers written as arithmetic, by a whitelist grammar (never
``eval``). Values are checked against the same arithmetic done by Python's math module;
every refusal by its exact message."""
from __future__ import annotations

import math

import pytest

from ctcgen.core.expressions import MAX_LENGTH, ExpressionError, evaluate


@pytest.mark.parametrize(("text", "value"), [
    ("0.5*0.3**2", 0.5 * 0.3**2),
    ("pi/2", math.pi / 2),
    ("sqrt(2)/2", math.sqrt(2) / 2),
    ("-tau + e", -math.tau + math.e),
    ("+3", 3.0),
    ("atan2(1, -1)", math.atan2(1, -1)),
    ("deg2rad(90)", math.pi / 2),
    ("radians(-45)", -math.pi / 4),
    ("abs(-1.5e-3)", 1.5e-3),
    ("exp(log(7))", math.exp(math.log(7))),
    ("  2**-3 ", 0.125),
    ("(1 + 2) * (3 - 4) / 5", (1 + 2) * (3 - 4) / 5),
])
def test_values_are_the_arithmetic_written(text: str, value: float) -> None:
    """Bit for bit the float Python computes for the same expression."""
    got = evaluate(text)
    assert type(got) is float and got == value


@pytest.mark.parametrize(("text", "message"), [
    ("", "empty expression"),
    ("1 +", "cannot parse '1 +' as a number or arithmetic"),
    ("__import__('os').system('true')",
     "only the functions abs, acos, asin, atan, atan2, cos, deg2rad, exp, log, radians, sin, "
     "sqrt, tan may be called"),
    ("x + 1", "unknown name 'x'; allowed names are e, pi, tau"),
    ("math.pi", "attribute access is not allowed in a number"),
    ("(1).real", "attribute access is not allowed in a number"),
    ("[1][0]", "indexing is not allowed in a number"),
    ("1 < 2", "comparison is not allowed in a number"),
    ("1 and 2", "boolean logic is not allowed in a number"),
    ("lambda: 1", "lambda is not allowed in a number"),
    ("7 % 2", "operator % is not allowed; use + - * / **"),
    ("7 // 2", "operator // is not allowed; use + - * / **"),
    ("~1", "operator ~ is not allowed; use + - * / **"),
    ("'1.0'", "'1.0' is not a number"),
    ("True", "True is not a number"),
    ("1j", "1j is not a number"),
    ("1/0", "division by zero"),
    ("sqrt(-1)", "sqrt() is undefined for [-1.0]"),
    ("log(0)", "log() is undefined for [0.0]"),
    ("sqrt(1, 2)", "sqrt() takes 1 argument(s)"),
    ("atan2(1)", "atan2() takes 2 argument(s)"),
    ("sqrt(x=1)", "keyword arguments are not allowed"),
    ("10**2000", "exponent is out of range"),
    ("10**400", "result is too large"),
    ("1e300*1e10", "result is not finite or too large"),
    ("exp(1000)", "result is too large"),
    ("(-8)**(1/3)", "result is not a real number"),
    ("1" * (MAX_LENGTH + 1), f"expression longer than {MAX_LENGTH} characters"),
])
def test_refusals_say_what_is_not_allowed(text: str, message: str) -> None:
    with pytest.raises(ExpressionError) as info:
        evaluate(text)
    assert str(info.value) == message


def test_deep_nesting_is_refused_not_a_crash() -> None:
    """Within MAX_LENGTH, but nested deeper than Python's parser or our recursion goes."""
    text = "(" * 99 + "1" + ")" * 99
    assert len(text) <= MAX_LENGTH
    assert evaluate(text) == 1.0
    text = "-" * MAX_LENGTH
    with pytest.raises(ExpressionError):
        evaluate(text)
