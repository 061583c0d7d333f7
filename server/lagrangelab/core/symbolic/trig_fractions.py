"""Rational functions of sin q_i, cos q_i: the exact normal form of the speed forms.

A map q̇ = P(q) ν whose speeds are a body's angular velocity in its own frame inverts the Euler
angle rates, and P holds 1/cos q₂ and tan q₂ (the rolling disc). Then M_ν = Pᵀ M P, Q = P⁻¹ and
the Boltzmann-Hamel coefficients are no trigonometric polynomials, and product-to-sum followed
by ``trigsimp`` (:func:`.simplify.tidy`) spends seconds per entry rewriting multiple angles of
fractions. Here every such expression is written once as

.. math:: e = \\frac{N(s, c)}{D(s, c)}, \\qquad s_i = \\sin q_i,\\ c_i = \\cos q_i,

N and D polynomials over ℚ in the sines, the cosines and the other symbols (tan = s/c), their
common polynomial factor cancelled, each reduced by s_i² = 1 − c_i² (:class:`.trig_ring.TrigRing`).
ℚ[s, c]/(s² + c² − 1) is an integral domain whose reduced forms are unique, so e ≡ 0 exactly when
the reduced N is the zero polynomial: a zero test with no simplification and no sampling.
Floating-point numbers stay outside (the field is over ℚ, and a float's digits are kept as given).

>>> import sympy as sp
>>> q2, m = sp.symbols("q2 m", real=True)
>>> F = TrigFractions([q2], [m])
>>> F.tidy(m*sp.tan(q2)**2 + m)
m/cos(q2)**2
>>> F.is_zero(sp.sin(q2)/sp.cos(q2) - sp.tan(q2))
True
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import sympy as sp
from sympy.polys.fields import field
from sympy.polys.polyerrors import CoercionFailed, PolynomialError

from lagrangelab.core.symbolic.trig_ring import TrigRing

__all__ = ["TrigFractions"]

#: what the fraction field cannot hold (a root, an absolute value, a sine of a parameter)
_NOT_RATIONAL = (ValueError, CoercionFailed, PolynomialError, TypeError, KeyError)


class TrigFractions:
    """The field of fractions N/D over one :class:`.trig_ring.TrigRing` (the angles ``angles``,
    every other symbol in ``others``). :meth:`form` returns None for an expression outside it;
    :meth:`tidy` and :meth:`is_zero` then leave it to their callers' fallbacks."""

    def __init__(self, angles: Sequence[sp.Symbol], others: Sequence[sp.Symbol]) -> None:
        self.angles = sorted(set(angles), key=str)
        others = sorted(set(others) - set(self.angles), key=str)
        self.ring = TrigRing(self.angles, others + self.angles)
        self.field, *_ = field([str(s) for s in self.ring._placeholders], self.ring.R.domain)
        self._tan = {sp.tan(a): sp.sin(a) / sp.cos(a) for a in self.angles}
        self._tan |= {sp.cot(a): sp.cos(a) / sp.sin(a) for a in self.angles}
        self._single = set(self.angles)

    def form(self, e: Any) -> tuple[Any, Any] | None:
        """(N, D) reduced, gcd cancelled, D's leading coefficient 1; None outside the field."""
        e = sp.sympify(e)
        if e.atoms(sp.Float):  # ℚ would turn 0.1 into 1/10: floats keep the trees' path
            return None
        if e.has(sp.tan, sp.cot):
            e = e.xreplace(self._tan)
        trig = e.atoms(sp.sin, sp.cos)
        if any(f.args[0] not in self._single for f in trig):
            e = sp.expand_trig(e)  # cos(q1 + q2) → single angles
            if any(f.args[0] not in self._single for f in e.atoms(sp.sin, sp.cos)):
                return None
        try:
            frac = self.field.from_expr(e.xreplace(self.ring._to))
        except _NOT_RATIONAL:
            return None
        R = self.ring.R
        num, den = self.ring.reduce(R(dict(frac.numer))), self.ring.reduce(R(dict(frac.denom)))
        if not num:
            return R.zero, R.one
        if den != R.one:
            _, num, den = num.cofactors(den)
        lc = den.LC
        if lc != 1:
            num, den = num.quo_ground(lc), den.quo_ground(lc)
        return num, den

    def is_zero(self, e: Any) -> bool | None:
        """e ≡ 0 exactly (None when e is outside the field)."""
        f = self.form(e)
        return None if f is None else not f[0]

    def tidy(self, e: Any, collect_by: Sequence[sp.Expr] = ()) -> sp.Expr | None:
        """N/D as sympy, N grouped by ``collect_by`` (the masses) when that is shorter (a D free
        of the angles divides each term, as ``expand`` writes it); None outside the field."""
        f = self.form(e)
        if f is None:
            return None
        num, den = self.ring.back(f[0]), self.ring.back(f[1])
        if not den.has(sp.sin, sp.cos):
            num, den = sp.expand(num / den), sp.Integer(1)
        present = [c for c in collect_by if num.has(c)]
        if present and num.is_Add:
            collected = sp.collect(num, present)
            if sp.count_ops(collected) <= sp.count_ops(num):
                num = collected
        return num / den
