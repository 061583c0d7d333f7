"""Constant angles inside sines and cosines, written out by the addition formulas.

A model may hold a joint angle with a constant offset, sin(α + q), or a multiple of a constant
angle, cos(2α) (sympy's Whipple bicycle: the head angle α in the frame's pitch α + q4 and in its
inertia tensor). In the Fourier basis the products of such sines over six or more angles blow
up term by term; written by

.. math:: \\sin(\\alpha + q) = \\sin\\alpha\\cos q + \\cos\\alpha\\sin q, \\qquad
          \\cos(\\alpha + q) = \\cos\\alpha\\cos q - \\sin\\alpha\\sin q

(and sympy's ``expand_trig`` for sums of more angles and integer multiples), every sine and
cosine is of a single symbol, the structure of the polynomial basis (:func:`.simplify.polynomial_basis`,
sin²α reduced to 1 − cos²α like a joint's). Exactly the same functions of q: only their written
form changes, and the derivation says so in its kinematics step.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable

import sympy as sp

from lagrangelab.core.model.model import Model
from lagrangelab.core.symbolic.simplify import polynomial_basis

__all__ = ["offsets_expanded", "offset_note"]


def _constant_angle(arg: sp.Expr, state: set[sp.Symbol]) -> bool:
    """An integer combination of symbols (α + q4, α + q3 + q4, 2α) holding a symbol that is no
    coordinate: a constant angle, alone or as an offset."""
    terms = [t.as_coeff_Mul() for t in sp.Add.make_args(arg)]
    if not all(k.is_Integer and x.is_Symbol for k, x in terms) or not arg.free_symbols - state:
        return False  # angles of coordinates alone stay as written (a planar chain's cos(q1 + q2))
    return len(terms) > 1 or terms[0][0] != 1  # a sum or a multiple; a lone constant angle is single


def _exprs(model: Model) -> Iterable[sp.Expr]:
    for b in model.bodies:
        yield from b.com
        for mat in (b.rotation, b.inertia):
            if mat is not None:
                yield from mat
    for c in model.constraints:
        yield from ([c.expr] if c.kind == "holonomic" else list(c.row if c.row is not None else []))


def offsets_expanded(model: Model) -> tuple[Model, list[sp.Expr]] | None:
    """(the model with its constant angles written by the addition formulas, the sines and
    cosines rewritten) when that puts its kinematics in the polynomial basis; else None (the
    model derives as written). Only bodies given by com and rotation (no tree: a tree's ω comes
    from its joint axes), no speeds, forces or torques are rewritten."""
    if model.tree or model.speeds is not None or model.forces or model.torques or not model.bodies:
        return None
    state = set(model.q)
    found = {f for e in _exprs(model) for f in sp.sympify(e).atoms(sp.sin, sp.cos) if _constant_angle(f.args[0], state)}
    if not found:
        return None
    sub = {f: sp.expand_trig(f) for f in found}

    def mat(x: sp.Matrix | None) -> sp.Matrix | None:
        return None if x is None else x.xreplace(sub)

    bodies = [dataclasses.replace(b, com=b.com.xreplace(sub), rotation=mat(b.rotation), inertia=mat(b.inertia))
              for b in model.bodies]
    kinematics = [e for b in bodies for e in [*b.com, *(b.rotation if b.rotation is not None else [])]]
    inertias = [e for b in bodies if b.inertia is not None for e in b.inertia]
    if not polynomial_basis(kinematics) or not all(a.args[0].is_Symbol for e in inertias for a in sp.sympify(e).atoms(sp.sin, sp.cos)):
        return None
    constraints = [dataclasses.replace(c, expr=c.expr.xreplace(sub) if c.expr is not None else None,
                                       row=mat(c.row)) for c in model.constraints]
    return dataclasses.replace(model, bodies=bodies, constraints=constraints), sorted(found, key=sp.default_sort_key)


def offset_note(rewritten: list[sp.Expr]) -> str:
    """What the kinematics step says about the rewriting."""
    shown = ", ".join(f"${sp.latex(f)}$" for f in rewritten[:6]) + (", ..." if len(rewritten) > 6 else "")
    return (" The sines and cosines of constant angles (" + shown + ") are written by the addition formulas, "
            r"$\sin(\alpha + q) = \sin\alpha\cos q + \cos\alpha\sin q$, so that every sine and cosine is of a "
            r"single symbol and the steps compute with polynomials in $\sin$ and $\cos$ of single angles "
            r"($\sin^2$ reduced to $1 - \cos^2$): the same functions, written differently.")
