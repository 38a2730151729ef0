"""Numbers written as simple arithmetic, parsed by a restricted grammar.

``"0.5*0.3**2"``, ``"pi/2"``, ``"sqrt(2)/2"`` become floats. The text is parsed
with :func:`ast.parse` and only a whitelist of node types is evaluated; user
text is never passed to ``eval``, ``exec`` or ``sympify``.

Grammar: numbers (int or float literals), ``+ - * / **``, unary ``+ -``,
parentheses, the names ``pi``, ``tau`` and ``e``, and calls of ``sqrt sin cos
tan asin acos atan atan2 exp log abs deg2rad radians``.
"""
from __future__ import annotations

import ast
import math
from collections.abc import Callable

MAX_LENGTH = 200
MAX_MAGNITUDE = 1e300

_NAMES = {"pi": math.pi, "tau": math.tau, "e": math.e}
_FUNCTIONS: dict[str, tuple[int, Callable[..., float]]] = {
    "sqrt": (1, math.sqrt),
    "sin": (1, math.sin),
    "cos": (1, math.cos),
    "tan": (1, math.tan),
    "asin": (1, math.asin),
    "acos": (1, math.acos),
    "atan": (1, math.atan),
    "atan2": (2, math.atan2),
    "exp": (1, math.exp),
    "log": (1, math.log),
    "abs": (1, abs),
    "deg2rad": (1, math.radians),
    "radians": (1, math.radians),
}
_BINARY: dict[type, Callable[[float, float], float]] = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}


_OPERATOR_NAMES: dict[type, str] = {
    ast.Mod: "%", ast.FloorDiv: "//", ast.MatMult: "@", ast.BitAnd: "&", ast.BitOr: "|",
    ast.BitXor: "^", ast.LShift: "<<", ast.RShift: ">>", ast.Invert: "~", ast.Not: "not",
}


class ExpressionError(ValueError):
    """The text is not a number or an allowed arithmetic expression."""


def evaluate(text: str) -> float:
    """Evaluate ``text`` as a restricted arithmetic expression.

    Parameters
    ----------
    text : str
        For example ``"0.5*0.3**2"`` or ``"pi/2"``.

    Returns
    -------
    float
        A finite value.

    Raises
    ------
    ExpressionError
        With a message that says what is not allowed.
    """
    text = text.strip()
    if not text:
        raise ExpressionError("empty expression")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters")
    try:
        tree = ast.parse(text, mode="eval")
    except (SyntaxError, ValueError):
        raise ExpressionError(f"cannot parse {text!r} as a number or arithmetic") from None
    try:
        value = _eval(tree.body)
    except (OverflowError, RecursionError):
        raise ExpressionError("result is too large") from None
    except ZeroDivisionError:
        raise ExpressionError("division by zero") from None
    except TypeError:
        raise ExpressionError("result is not a real number") from None
    if isinstance(value, complex) or not math.isfinite(value):
        raise ExpressionError("result is not a finite real number")
    return float(value)


def _check(value: float) -> float:
    if isinstance(value, complex):
        raise ExpressionError("result is not a real number")
    if not math.isfinite(value) or abs(value) > MAX_MAGNITUDE:
        raise ExpressionError("result is not finite or too large")
    return value


def _eval(node: ast.AST) -> float:
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise ExpressionError(f"{node.value!r} is not a number")
        return _check(float(node.value))
    if isinstance(node, ast.Name):
        if node.id not in _NAMES:
            raise ExpressionError(
                f"unknown name {node.id!r}; allowed names are {', '.join(sorted(_NAMES))}"
            )
        return _NAMES[node.id]
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
        value = _eval(node.operand)
        return value if isinstance(node.op, ast.UAdd) else -value
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        left, right = _eval(node.left), _eval(node.right)
        if isinstance(node.op, ast.Pow) and abs(right) > 1024 and abs(left) > 1:
            raise ExpressionError("exponent is out of range")
        return _check(_BINARY[type(node.op)](left, right))
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in _FUNCTIONS:
            raise ExpressionError(
                f"only the functions {', '.join(sorted(_FUNCTIONS))} may be called"
            )
        if node.keywords:
            raise ExpressionError("keyword arguments are not allowed")
        arity, fn = _FUNCTIONS[node.func.id]
        if len(node.args) != arity:
            raise ExpressionError(f"{node.func.id}() takes {arity} argument(s)")
        args = [_eval(a) for a in node.args]
        try:
            return _check(fn(*args))
        except ValueError:
            raise ExpressionError(f"{node.func.id}() is undefined for {args}") from None
    if isinstance(node, (ast.BinOp, ast.UnaryOp)):
        symbol = _OPERATOR_NAMES.get(type(node.op), type(node.op).__name__)
        raise ExpressionError(f"operator {symbol} is not allowed; use + - * / **")
    kind = {ast.Attribute: "attribute access", ast.Lambda: "lambda", ast.Subscript: "indexing",
            ast.Compare: "comparison", ast.BoolOp: "boolean logic"}.get(type(node),
                                                                        type(node).__name__)
    raise ExpressionError(f"{kind} is not allowed in a number")
