"""The value of a sympy tree at floats, node by node.

``complex(expr.xreplace({s: Float(v)}))`` rebuilds the tree with floats: every product and sum
a new sympy node, flattened, every new float with its assumptions. For a check at a few random
states that costs more than the expression it checks (an arbitrary-axis arm's Jacobians: expanded
sums of hundreds of terms with exact coefficients of hundreds of digits). Here each node is
evaluated in Python's complex arithmetic, each distinct subtree once (``memo``):

.. math:: v(a + b) = v(a) + v(b), \\quad v(a\\,b) = v(a)\\,v(b), \\quad v(a^b) = v(a)^{v(b)},
          \\quad v(\\sin a) = \\sin v(a), \\ldots

an exact rational by its nearest double (``p / q``), a symbol by its value in ``point``. A node
of another kind (a function not listed, a relational) is evaluated by sympy, with the values
of its symbols set.
"""

from __future__ import annotations

import cmath
from collections.abc import Callable

import sympy as sp

__all__ = ["tree_value"]

#: sympy's functions and their complex counterparts
_FUNCTIONS: dict[type, Callable[[complex], complex]] = {
    sp.sin: cmath.sin, sp.cos: cmath.cos, sp.tan: cmath.tan, sp.exp: cmath.exp, sp.sinh: cmath.sinh,
    sp.cosh: cmath.cosh, sp.tanh: cmath.tanh, sp.asin: cmath.asin, sp.acos: cmath.acos, sp.atan: cmath.atan,
    sp.log: cmath.log,
}


def tree_value(expr: sp.Basic, point: dict[sp.Basic, float], memo: dict[sp.Basic, complex] | None = None) -> complex:
    """The value of ``expr`` with each symbol set to its float in ``point`` (KeyError: a symbol
    without one)."""
    memo = {} if memo is None else memo
    stack: list[tuple[sp.Basic, bool]] = [(expr, False)]
    while stack:
        e, ready = stack.pop()
        if e in memo:
            continue
        if e.is_Symbol:
            memo[e] = complex(point[e])
        elif e.is_Rational:
            memo[e] = complex(e.p / e.q)
        elif e.is_Float:
            memo[e] = complex(float(e))
        elif not (e.is_Add or e.is_Mul or e.is_Pow or type(e) in _FUNCTIONS):
            memo[e] = complex(e.xreplace({s: sp.Float(point[s]) for s in e.free_symbols}).evalf())
        elif ready:
            memo[e] = _combine(e, [memo[a] for a in e.args])
        else:
            stack.append((e, True))
            stack.extend((a, False) for a in e.args if a not in memo)
    return memo[expr]


def _combine(e: sp.Basic, values: list[complex]) -> complex:
    if e.is_Add:
        return sum(values, 0j)
    if e.is_Mul:
        out = 1 + 0j
        for v in values:
            out *= v
        return out
    values = [complex(v.real) if v.imag == 0 else v for v in values]  # (−0.0j would choose a branch)
    if e.is_Pow:
        base, exp = values
        if e.exp.is_Integer:
            return base ** int(e.exp)
        return base ** exp
    return _FUNCTIONS[type(e)](values[0])
