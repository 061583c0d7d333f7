"""A simulation's inputs u(t, q, q̇) as a postfix program that one compiled interpreter runs.

The recursive path (:mod:`.tree_kernels`) is compiled once for every model, so the inputs
cannot be pasted into it as code; instead each input expression, at the model's parameter
values, becomes a list of operations on a stack (:func:`input_program`), which
:func:`.tree_kernels.eval_inputs` interprets at every stage:

* ``0 k``: push the constant k; ``1 i``: push q_i (i < n), q̇_{i−n} (i < 2n) or t (i = 2n);
* ``2 m`` / ``3 m``: replace the top m entries by their sum / product; ``4``: the power b**e;
* ``10``–``22``: sin, cos, tan, exp, log, Abs, tanh, sinh, cosh, asin, acos, atan, sign of the
  top; ``30``: atan2(y, x); ``40 j``: pop into u_j.

Every function the expression parser allows has an operation; anything else gives None (the
symbolic path then runs).
"""

from __future__ import annotations

import numpy as np
import sympy as sp

__all__ = ["InputProgram", "input_program", "STACK_SIZE"]

#: the interpreter's stack (an input deeper than this takes the symbolic path)
STACK_SIZE = 64

_UNARY = {sp.sin: 10, sp.cos: 11, sp.tan: 12, sp.exp: 13, sp.log: 14, sp.Abs: 15, sp.tanh: 16, sp.sinh: 17,
          sp.cosh: 18, sp.asin: 19, sp.acos: 20, sp.atan: 21, sp.sign: 22}

InputProgram = tuple[np.ndarray, np.ndarray, np.ndarray]


class _Unsupported(Exception):
    pass


def input_program(exprs: list[sp.Expr], variables: list[sp.Symbol], values: dict[sp.Symbol, float]) -> InputProgram | None:
    """(operations, arguments, constants) computing u_j = ``exprs[j]`` of ``variables`` (q, q̇, t
    in that order) at the parameter ``values``; None when an expression has a node without an
    operation or needs more than :data:`STACK_SIZE` entries."""
    index = {s: i for i, s in enumerate(variables)}
    subs = {p: sp.Float(v, 17) for p, v in values.items()}
    ops: list[int] = []
    args: list[int] = []
    consts: list[float] = []
    depth = [0, 0]  # current, deepest

    def emit(op: int, arg: int, change: int) -> None:
        ops.append(op)
        args.append(arg)
        depth[0] += change
        depth[1] = max(depth[1], depth[0])

    def walk(e: sp.Expr) -> None:
        if e.is_number:
            value = complex(e.evalf(17))
            if value.imag:
                raise _Unsupported
            consts.append(value.real)
            emit(0, len(consts) - 1, 1)
        elif e in index:
            emit(1, index[e], 1)
        elif isinstance(e, (sp.Add, sp.Mul)):
            for a in e.args:
                walk(a)
            emit(2 if isinstance(e, sp.Add) else 3, len(e.args), 1 - len(e.args))
        elif isinstance(e, sp.Pow):
            walk(e.base)
            walk(e.exp)
            emit(4, 0, -1)
        elif isinstance(e, sp.atan2):
            walk(e.args[0])
            walk(e.args[1])
            emit(30, 0, -1)
        elif e.func in _UNARY and len(e.args) == 1:
            walk(e.args[0])
            emit(_UNARY[e.func], 0, 0)
        else:
            raise _Unsupported

    try:
        for j, e in enumerate(exprs):
            walk(sp.sympify(e).xreplace(subs))
            emit(40, j, -1)
    except _Unsupported:
        return None
    if depth[1] > STACK_SIZE:
        return None
    return (np.array(ops, dtype=np.int64), np.array(args, dtype=np.int64),
            np.array(consts if consts else [0.0], dtype=np.float64))
