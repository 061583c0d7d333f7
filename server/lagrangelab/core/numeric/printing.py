"""The kernel's code text: sympy expressions printed as Python source for generated loops.

Printers that group long sums (Python refuses to compile a left-nested sum thousands of terms
deep), :func:`code_lines` (cse'd ``target = <code>`` lines), the folding of parameter-only
products and sums into constants computed once per trajectory (:func:`fold_constants`), the
angle-sum recurrences for sin/cos of sums of coordinates, and the unrolled LDLᵀ factorisation
``M = L D Lᵀ`` with its two triangular solves, whose pivots :math:`D_j > \\epsilon M_{jj}`
double as the positive-definiteness check.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import sympy as sp
from sympy.printing.numpy import NumPyPrinter
from sympy.printing.pycode import PythonCodePrinter

__all__ = ["PIVOT_TOLERANCE", "SUM_CHUNK", "ChunkedPython", "ChunkedNumPy", "Printer", "code_lines", "fold_constants",
           "trig_of_sums", "ldl_lines", "ldl_solve_lines"]


#: LDLᵀ pivots at or below this fraction of the diagonal entry count as singular.
PIVOT_TOLERANCE = 1e-12


#: terms per parenthesised group when a sum is printed as code
SUM_CHUNK = 200

if TYPE_CHECKING:  # the mixin's base, for the type checker: the printers it is mixed into
    from sympy.printing.pycode import PythonCodePrinter as _CodePrinter
else:
    _CodePrinter = object


class ChunkedSums(_CodePrinter):
    """Print a long sum as (t1 + … + t200) + (t201 + …) + …: Python parses ``a + b + c …`` as a
    left-nested tree whose depth is the number of terms, and refuses to compile past a few
    thousand (a six-joint arm's expanded M entries reach that); grouped, the depth is about
    n/200 + 200."""

    def _print_Add(self, expr: Any, order: Any = None) -> str:
        terms = list(expr.args)
        if len(terms) <= SUM_CHUNK:
            return super()._print_Add(expr, order)
        groups = [sp.Add(*terms[k:k + SUM_CHUNK]) for k in range(0, len(terms), SUM_CHUNK)]
        return " + ".join(f"({super(ChunkedSums, self)._print_Add(g, order) if g.is_Add else self._print(g)})" for g in groups)


class ChunkedPython(ChunkedSums, PythonCodePrinter):
    pass


class ChunkedNumPy(ChunkedSums, NumPyPrinter):
    pass


class Printer:
    """Prints sympy expressions as Python source for the ``math`` or ``numpy`` namespace."""

    def __init__(self, backend: str) -> None:
        if backend == "math":
            self._p = ChunkedPython({"fully_qualified_modules": True})
        elif backend == "numpy":
            self._p = ChunkedNumPy({"fully_qualified_modules": True})
        else:  # pragma: no cover - programming error
            raise AssertionError(backend)

    def __call__(self, expr: Any) -> str:
        return self._p.doprint(expr)


def code_lines(
    targets: list[str], exprs: list[sp.Expr], backend: str, prefix: str
) -> list[str]:
    """``target = <code>`` lines computing ``exprs`` with shared subexpressions ``<prefix>N``."""
    printer = Printer(backend)
    reps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols(prefix))
    lines = [f"{sym} = {printer(val)}" for sym, val in reps]
    lines += [f"{tgt} = {printer(val)}" for tgt, val in zip(targets, reduced)]
    return lines


def trig_of_sums(exprs: list[sp.Expr], qs: list[sp.Symbol], module: str = "numpy") -> tuple[list[sp.Expr], list[str]]:
    """Replace sin/cos of sums of coordinates by the angle-sum recurrences (the array backend,
    and the numba batch loop, where sin and cos dominate a stage).

    .. math:: \\cos(S + q_k) = \\cos S\\cos q_k - \\sin S \\sin q_k,\\quad
              \\sin(S + q_k) = \\sin S\\cos q_k + \\cos S \\sin q_k

    so only the 2n functions of the single coordinates are evaluated (a numpy ``sin`` on a
    batch costs about ten multiplications).
    """
    index = {q: i for i, q in enumerate(qs)}
    wanted: set[tuple[int, ...]] = set()
    for e in exprs:
        for atom in e.atoms(sp.sin, sp.cos):
            terms = sp.Add.make_args(atom.args[0])
            if all(t in index for t in terms) and len(set(terms)) == len(terms):
                wanted.add(tuple(sorted(index[t] for t in terms)))
    if not wanted:
        return exprs, []
    lines: list[str] = []
    done: set[tuple[int, ...]] = set()

    def name(subset: tuple[int, ...]) -> str:
        return "_".join(map(str, subset))

    def ensure(subset: tuple[int, ...]) -> None:
        if subset in done:
            return
        if len(subset) == 1:
            i = subset[0]
            lines.extend([f"_tc{i} = {module}.cos(_sq{i})", f"_ts{i} = {module}.sin(_sq{i})"])
        else:
            head, last = subset[:-1], subset[-1:]
            ensure(head)
            ensure(last)
            a, b = name(head), name(last)
            lines.append(f"_tc{name(subset)} = _tc{a}*_tc{b} - _ts{a}*_ts{b}")
            lines.append(f"_ts{name(subset)} = _ts{a}*_tc{b} + _tc{a}*_ts{b}")
        done.add(subset)

    rep: dict[sp.Expr, sp.Symbol] = {}
    for subset in sorted(wanted, key=len):
        ensure(subset)
        arg = sp.Add(*[qs[i] for i in subset])
        rep[sp.cos(arg)] = sp.Symbol(f"_tc{name(subset)}", real=True)
        rep[sp.sin(arg)] = sp.Symbol(f"_ts{name(subset)}", real=True)
    return [e.xreplace(rep) for e in exprs], lines


def ldl_lines(n: int, M: str, L: str, D: str, backend: str) -> list[str]:
    """Unrolled M = L D Lᵀ of the symmetric n×n matrix held in ``{M}{i}_{j}`` (i ≥ j); each pivot
    must exceed PIVOT_TOLERANCE × its diagonal entry, else ``_Singular`` is raised."""
    check = (
        "if not {d} > {tol}*{m}: raise _Singular(_t, {d})"
        if backend == "math"
        else "if not numpy.all({d} > {tol}*{m}): raise _Singular(_t, {d})"
    )
    lines = []
    for j in range(n):
        terms = "".join(f" - {L}{j}_{k}*{L}{j}_{k}*{D}{k}" for k in range(j))
        lines.append(f"{D}{j} = {M}{j}_{j}{terms}")
        lines.append(check.format(d=f"{D}{j}", tol=PIVOT_TOLERANCE, m=f"{M}{j}_{j}"))
        lines.append(f"_i{D}{j} = 1.0/{D}{j}")
        for i in range(j + 1, n):
            terms = "".join(f" - {L}{i}_{k}*{L}{j}_{k}*{D}{k}" for k in range(j))
            lines.append(f"{L}{i}_{j} = ({M}{i}_{j}{terms})*_i{D}{j}")
    return lines


def ldl_solve_lines(n: int, L: str, D: str, rhs: list[str], out: list[str], tmp: str) -> list[str]:
    """x = (L D Lᵀ)⁻¹ rhs: L y = rhs, then Lᵀ x = D⁻¹ y."""
    lines = []
    for i in range(n):
        terms = "".join(f" - {L}{i}_{k}*{tmp}{k}" for k in range(i))
        lines.append(f"{tmp}{i} = {rhs[i]}{terms}")
    for i in reversed(range(n)):
        terms = "".join(f" - {L}{k}_{i}*{out[k]}" for k in range(i + 1, n))
        lines.append(f"{out[i]} = {tmp}{i}*_i{D}{i}{terms}")
    return lines


def fold_constants(exprs: list[sp.Expr], params: set[sp.Symbol], prefix: str) -> tuple[list[sp.Expr], list[tuple[sp.Symbol, sp.Expr]]]:
    """Replace every product or sum of parameters alone by a constant symbol ``<prefix>j``.

    What substituting numbers for the parameters folds by itself, done with the parameters
    kept: a product's parameter factors become one constant (``2*l1*lc2*m2*cos(q2)`` →
    ``_kc0*cos(q2)``), a constant times a sum is distributed over it, and the terms of a sum
    that differ only in their constants are gathered (``m2*l1*lc2*cos(q2) + m3*l1*l2*cos(q2)``
    → one constant times ``cos(q2)``; ``I1 + I2 + lc1**2*m1`` → one constant). Any other
    structure (the factored Coriolis terms q̇_j·(…)) is kept. The constants are computed once
    per parameter set instead of at every step. Returns the new expressions and the (symbol,
    expression) pairs, in order.
    """
    table: dict[sp.Expr, sp.Symbol] = {}
    pairs: list[tuple[sp.Symbol, sp.Expr]] = []
    memo: dict[sp.Expr, list[tuple[sp.Expr, sp.Expr]]] = {}

    def constant(e: sp.Expr) -> sp.Expr:
        if e.is_Number or e in params or (e.is_Mul and len(e.args) == 2 and e.args[0] == -1 and e.args[1] in params):
            return e
        # one symbol per value, as numbers would be: keyed by the expanded form, and a constant
        # that is minus a known one reuses it (cse then shares the terms it multiplies)
        key = sp.expand(e)
        hit = table.get(key)
        if hit is not None:
            return hit
        neg = table.get(-key)
        if neg is not None:
            return -neg
        hit = table[key] = sp.Symbol(f"{prefix}{len(table)}", real=True)
        pairs.append((hit, e))
        return hit

    def only_params(e: sp.Expr) -> bool:
        return e.free_symbols <= params

    def terms(e: sp.Expr) -> list[tuple[sp.Expr, sp.Expr]]:
        """e = Σ c·r with c of the parameters alone, gathered by r."""
        hit = memo.get(e)
        if hit is not None:
            return hit
        if only_params(e):
            out = [(e, sp.Integer(1))]
        elif e.is_Add:
            gathered: dict[sp.Expr, list[sp.Expr]] = {}
            for a in e.args:
                for c, r in terms(a):
                    gathered.setdefault(r, []).append(c)
            out = [(sp.Add(*cs), r) for r, cs in gathered.items()]
        elif e.is_Mul:
            const = [a for a in e.args if only_params(a)]
            other = [a for a in e.args if not only_params(a)]
            c = sp.Mul(*const)
            if len(other) == 1 and other[0].is_Add:  # a number times a sum distributes
                out = [(c * ci, r) for ci, r in terms(other[0])]
            else:
                out = [(c, sp.Mul(*[fold(o) for o in other]))]
        elif e.is_Atom:
            out = [(sp.Integer(1), e)]
        else:
            out = [(sp.Integer(1), e.func(*[fold(a) for a in e.args]))]
        memo[e] = out
        return out

    def fold(e: sp.Expr) -> sp.Expr:
        return sp.Add(*[constant(c) * r for c, r in terms(e) if c != 0])

    return [fold(e) for e in exprs], pairs
