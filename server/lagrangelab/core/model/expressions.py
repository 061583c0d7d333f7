"""Safe parsing of expression strings into sympy, and printing them back.

Clients send expressions in sympy's Python syntax with plain symbols (``m2*l1*lc2*sin(q2)``,
``q1_dot``). The text is parsed by Python's :mod:`ast` and every node is checked against a
whitelist before a sympy object is built from it by hand; the text never reaches ``eval``,
``sympify`` or ``parse_expr``. Allowed: numbers, names the caller declares, ``+ - * / **``,
unary minus and plus, parentheses, ``pi``, ``E`` and calls of :data:`FUNCTIONS`.

Limits keep hostile input cheap to refuse: the length of the text, plain ASCII only (no
look-alike letters such as the fullwidth ``ｓｉｎ``, which Python would silently read as ``sin``),
the nesting depth, the number of nodes, the size of exponents and of every number a power
would produce (``9**9**9**9`` and ``((10**6)**8)**8...`` are refused before sympy computes
anything). A result that is not a finite real expression (``tan(pi/2)``, ``sqrt(-1)``) is refused.

>>> import sympy as sp
>>> x = sp.Symbol("x", real=True)
>>> parse_expression("2*sin(x)**2 + 0.5", {"x": x})
2*sin(x)**2 + 1/2
"""

from __future__ import annotations

import ast
import keyword
import re
from collections.abc import Mapping

import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.limits import DEFAULT_LIMITS, ExpressionLimits

__all__ = [
    "FUNCTIONS",
    "CONSTANTS",
    "RESERVED_NAMES",
    "ExpressionLimits",
    "parse_expression",
    "to_sympy_string",
    "latex_name",
    "is_valid_name",
]

#: The functions a client may call, by the name it uses.
FUNCTIONS: dict[str, object] = {
    "sin": sp.sin,
    "cos": sp.cos,
    "tan": sp.tan,
    "asin": sp.asin,
    "acos": sp.acos,
    "atan": sp.atan,
    "atan2": sp.atan2,
    "sinh": sp.sinh,
    "cosh": sp.cosh,
    "tanh": sp.tanh,
    "exp": sp.exp,
    "log": sp.log,
    "sqrt": sp.sqrt,
    "Abs": sp.Abs,
    "sign": sp.sign,
}
_ARITY = {name: 1 for name in FUNCTIONS} | {"atan2": 2}

CONSTANTS: dict[str, sp.Expr] = {"pi": sp.pi, "E": sp.E}

#: Names a model may not give to a coordinate, parameter or input.
RESERVED_NAMES = frozenset(FUNCTIONS) | frozenset(CONSTANTS) | {"t"} | frozenset(keyword.kwlist)

_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,31}$")


def is_valid_name(name: object) -> bool:
    """True for a plain identifier usable as a symbol name (letters, digits, ``_``)."""
    return isinstance(name, str) and bool(_NAME_RE.match(name)) and not name.endswith("_")



_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_CHAINS = {ast.Add: (ast.Add, ast.Sub), ast.Sub: (ast.Add, ast.Sub), ast.Mult: (ast.Mult, ast.Div), ast.Div: (ast.Mult, ast.Div)}


def _describe(node: ast.AST, text: str) -> str:
    segment = ast.get_source_segment(text, node)
    return segment if segment else type(node).__name__


def parse_expression(
    text: object,
    symbols: Mapping[str, sp.Symbol],
    where: str = "",
    limits: ExpressionLimits = DEFAULT_LIMITS,
) -> sp.Expr:
    """Parse ``text`` into a sympy expression using only ``symbols`` as free names.

    Numbers may also be given as JSON numbers (int or float). Decimal literals become exact
    rationals (``0.5`` is ``1/2``), so ``0.5*m*v**2`` and ``m*v**2/2`` are the same expression.

    Raises :class:`ModelError` with code ``parse_error`` (bad syntax or a forbidden construct,
    naming the token), ``unknown_symbol`` (a name that is not declared) or ``too_large``.
    """
    if isinstance(text, bool):
        raise ModelError("parse_error", "Expected an expression, got a boolean.", where)
    if isinstance(text, int):
        text = str(text)
    elif isinstance(text, float):
        if text != text or text in (float("inf"), float("-inf")):
            raise ModelError("parse_error", "Numbers must be finite.", where)
        text = repr(text)
    if not isinstance(text, str):
        raise ModelError(
            "parse_error", f"Expected an expression string, got {type(text).__name__}.", where
        )
    if len(text) > limits.max_length:
        raise ModelError(
            "too_large",
            f"The expression is {len(text)} characters long; the limit is {limits.max_length}.",
            where,
        )
    if not text.strip():
        raise ModelError("parse_error", "The expression is empty.", where)
    if "\x00" in text:
        raise ModelError("parse_error", "The expression contains a NUL character.", where)
    _require_ascii(text, where)
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        col = f" at column {exc.offset}" if exc.offset else ""
        raise ModelError(
            "parse_error", f"The expression is not valid syntax{col}: {exc.msg}.", where
        ) from None
    except (ValueError, RecursionError, MemoryError):
        raise ModelError("too_large", "The expression is too large or nested too deeply to read.", where) from None
    count = sum(isinstance(n, ast.expr) for n in ast.walk(tree.body))  # iterative, unlike the builder
    if count > limits.max_nodes:
        raise ModelError("too_large", f"The expression has more than {limits.max_nodes} parts.", where)
    builder = _Builder(text.strip(), symbols, where, limits)
    try:
        result = builder.build(tree.body, 0)
    except RecursionError:
        raise ModelError("too_large", "The expression is nested too deeply.", where) from None
    _require_finite_real(result, text.strip(), where)
    return result


def _require_ascii(text: str, where: str) -> None:
    for i, ch in enumerate(text):
        if ord(ch) > 126 or (ord(ch) < 32 and ch not in " \t\n\r"):
            raise ModelError(
                "parse_error",
                f"The character {ch!r} (U+{ord(ch):04X}) at column {i + 1} is not allowed; "
                "expressions use plain ASCII letters, digits and + - * / ** ( ).",
                where,
            )


def _require_finite_real(expr: sp.Expr, text: str, where: str) -> None:
    if expr.has(sp.zoo, sp.oo, -sp.oo, sp.nan):
        raise ModelError("parse_error", f"'{text[:80]}' is infinite or undefined; use a finite expression.", where)
    if expr.has(sp.I):
        raise ModelError("parse_error", f"'{text[:80]}' is not a real number; use a real expression.", where)


class _Builder:
    def __init__(
        self, text: str, symbols: Mapping[str, sp.Symbol], where: str, limits: ExpressionLimits
    ) -> None:
        self.text = text
        self.symbols = symbols
        self.where = where
        self.limits = limits
        self.nodes = 0

    def fail(self, code: str, message: str) -> ModelError:
        return ModelError(code, message, self.where)

    def build(self, node: ast.AST, depth: int) -> sp.Expr:
        self.nodes += 1
        if self.nodes > self.limits.max_nodes:
            raise self.fail(
                "too_large", f"The expression has more than {self.limits.max_nodes} parts."
            )
        if depth > self.limits.max_depth:
            raise self.fail(
                "too_large", f"The expression is nested more than {self.limits.max_depth} deep."
            )
        if isinstance(node, ast.Constant):
            return self.number(node)
        if isinstance(node, ast.Name):
            return self.name(node)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            operand = self.build(node.operand, depth + 1)
            return -operand if isinstance(node.op, ast.USub) else operand
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            return self.binop(node, depth)
        if isinstance(node, ast.Call):
            return self.call(node, depth)
        token = _describe(node, self.text)
        kind = {
            ast.Attribute: "attribute access",
            ast.Subscript: "subscripts",
            ast.Lambda: "lambdas",
            ast.Compare: "comparisons",
            ast.BoolOp: "boolean operators",
            ast.IfExp: "conditional expressions",
            ast.List: "lists",
            ast.Tuple: "tuples",
            ast.Dict: "dictionaries",
            ast.Starred: "starred arguments",
            ast.JoinedStr: "strings",
        }.get(type(node))
        if isinstance(node, ast.BinOp):
            kind = f"the operator {type(node.op).__name__}"
        if isinstance(node, ast.UnaryOp):
            kind = f"the operator {type(node.op).__name__}"
        plural = kind is not None and not kind.startswith("the") and kind != "attribute access"
        reason = f" ({kind} are not allowed)" if plural else (f" ({kind} is not allowed)" if kind else "")
        raise self.fail("parse_error", f"'{token}' is not allowed in an expression{reason}.")

    def number(self, node: ast.Constant) -> sp.Expr:
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(
                "parse_error",
                f"'{_describe(node, self.text)}' is not allowed in an expression "
                "(only numbers, names, + - * / ** and the listed functions are).",
            )
        if isinstance(value, int):
            if len(str(abs(value))) > self.limits.max_integer_digits:
                raise self.fail("too_large", "An integer in the expression has too many digits.")
            return sp.Integer(value)
        segment = ast.get_source_segment(self.text, node) or repr(value)
        if value != value or value in (float("inf"), float("-inf")):
            raise self.fail("too_large", f"The number '{segment[:40]}' is too large (it is not finite).")
        digits = self.limits.max_integer_digits
        exponent = segment.lower().replace("_", "").partition("e")[2]
        try:
            if exponent and abs(int(exponent)) > digits:
                raise ValueError
            number = sp.Rational(segment.replace("_", ""))
        except (TypeError, ValueError):
            raise self.fail("too_large", f"The number '{segment[:40]}' is too large or too small; write it with at most {digits} digits.") from None
        return number

    def name(self, node: ast.Name) -> sp.Expr:
        ident = node.id
        if ident in self.symbols:
            return self.symbols[ident]
        if ident in CONSTANTS:
            return CONSTANTS[ident]
        if ident in FUNCTIONS:
            raise self.fail("parse_error", f"'{ident}' is a function; call it as {ident}(...).")
        raise self.fail("unknown_symbol", f"Unknown symbol '{ident}'.")

    def binop(self, node: ast.BinOp, depth: int) -> sp.Expr:
        # a + b + c + ... parses as ((a + b) + c) + ...: a long sum is not deep nesting
        chain = _CHAINS.get(type(node.op))
        same = chain is not None and isinstance(node.left, ast.BinOp) and type(node.left.op) in chain
        left = self.build(node.left, depth if same else depth + 1)
        right = self.build(node.right, depth + 1)
        op = type(node.op)
        if op is ast.Add:
            return left + right
        if op is ast.Sub:
            return left - right
        if op is ast.Mult:
            return left * right
        if op is ast.Div:
            if right == 0:
                raise self.fail("parse_error", f"Division by zero in '{_describe(node, self.text)}'.")
            return left / right
        # Power: refuse large numeric exponents before sympy evaluates anything.
        if right.is_Number:
            if abs(right) > self.limits.max_exponent:
                raise self.fail(
                    "too_large",
                    f"The exponent in '{_describe(node, self.text)}' is larger than "
                    f"{self.limits.max_exponent}.",
                )
        elif not right.free_symbols and right.has(sp.pi, sp.E):
            pass
        if left.is_Rational and right.is_Rational and left not in (0, 1, -1):
            digits = max(len(str(abs(left.p))), len(str(left.q))) * abs(right)
            if digits > self.limits.max_power_digits:
                raise self.fail(
                    "too_large", f"The power '{_describe(node, self.text)}' is too large to compute."
                )
        if left == 0 and right.is_Number and right < 0:
            raise self.fail("parse_error", f"Division by zero in '{_describe(node, self.text)}'.")
        return sp.Pow(left, right)

    def call(self, node: ast.Call, depth: int) -> sp.Expr:
        func = node.func
        if not isinstance(func, ast.Name):
            raise self.fail(
                "parse_error",
                f"'{_describe(func, self.text)}' is not allowed in an expression "
                "(only the listed functions can be called).",
            )
        if func.id not in FUNCTIONS:
            raise self.fail(
                "parse_error",
                f"'{func.id}' is not an allowed function; use one of "
                + ", ".join(FUNCTIONS)
                + ".",
            )
        if node.keywords:
            raise self.fail(
                "parse_error", f"Keyword arguments are not allowed (in a call of '{func.id}')."
            )
        if len(node.args) != _ARITY[func.id]:
            raise self.fail(
                "parse_error",
                f"'{func.id}' takes {_ARITY[func.id]} argument(s), got {len(node.args)}.",
            )
        args = [self.build(arg, depth + 1) for arg in node.args]
        if func.id == "log" and args[0] == 0:
            raise self.fail("parse_error", "log(0) is not defined.")
        return FUNCTIONS[func.id](*args)  # type: ignore[operator]


def to_sympy_string(expr: sp.Basic) -> str:
    """Print ``expr`` in sympy's Python syntax with plain symbols (round-trips the parser)."""
    return sp.sstr(expr, order="none")


_GREEK = {
    "alpha", "beta", "gamma", "delta", "epsilon", "zeta", "eta", "theta", "iota", "kappa",
    "lambda", "lam", "mu", "nu", "xi", "pi", "rho", "sigma", "tau", "upsilon", "phi", "chi",
    "psi", "omega", "Gamma", "Delta", "Theta", "Lambda", "Xi", "Pi", "Sigma", "Phi", "Psi",
    "Omega", "th",
}


#: Short names that stand for a Greek letter: ``lam1`` is λ₁, ``th1`` is θ₁ (not t_{h1}).
_ALIASES = {"lam": r"\lambda", "th": r"\theta"}


def _greek(base: str) -> str:
    if base in _ALIASES:
        return _ALIASES[base]
    return "\\" + base if base in _GREEK else base


def latex_name(name: str) -> str:
    r"""The textbook LaTeX for a symbol name.

    ``q1`` → ``q_{1}``, ``q1_dot`` → ``\dot{q}_{1}``, ``lc2`` → ``l_{c2}``, ``x_bc`` →
    ``x_{bc}``, ``psi`` → ``\psi``, ``tau1`` → ``\tau_{1}``, ``I_z`` → ``I_{z}``.

    >>> latex_name("lc2"), latex_name("q1_ddot"), latex_name("psi_dot")
    ('l_{c2}', '\\ddot{q}_{1}', '\\dot{\\psi}')
    >>> latex_name("th3_ddot"), latex_name("lam2")
    ('\\ddot{\\theta}_{3}', '\\lambda_{2}')
    """
    for suffix, accent in (("_ddot", r"\ddot"), ("_dot", r"\dot")):
        if name.endswith(suffix) and len(name) > len(suffix):
            inner = latex_name(name[: -len(suffix)])
            base, sep, sub = inner.partition("_")
            return f"{accent}{{{base}}}{sep}{sub}"
    if "_" in name:
        base, _, sub = name.partition("_")
        sub_tex = sub.replace("_", ",")
        return f"{_greek(base)}_{{{sub_tex}}}"
    match = re.match(r"^([A-Za-z]+?)(\d+)$", name)
    if match:
        letters, digits = match.groups()
        if letters in _GREEK:
            return f"{_greek(letters)}_{{{digits}}}"
        if len(letters) > 1:
            return f"{letters[0]}_{{{letters[1:]}{digits}}}"
        return f"{letters}_{{{digits}}}"
    if name in _GREEK:
        return _greek(name)
    if len(name) > 1 and name[0].isupper() and name[1:].islower() and len(name) <= 3:
        return name
    if len(name) >= 3 and name.isalpha():  # a word (a joint's name from a URDF): upright, not a subscript
        return rf"\mathrm{{{name}}}"
    if len(name) > 1:
        return f"{name[0]}_{{{name[1:]}}}"
    return name
