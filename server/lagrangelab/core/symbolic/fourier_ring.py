"""The Fourier basis of trigonometric polynomials as a sparse ring: cos(k·q), sin(k·q) times monomials.

A planar chain's kinematics, energies and equations are sums of terms

    c · θ^a q̇^b q̈^e · cos(k·q)   or   c · θ^a q̇^b q̈^e · sin(k·q)

with c rational, θ the parameters and k an integer vector (cos(q2 + q3) is k = (0, 1, 1)). Written
with k's first non-zero entry positive (cos(−x) = cos x, sin(−x) = −sin x) and sin(0·q) dropped,
the cos(k·q), sin(k·q) are linearly independent, so a sum of such terms is canonical: two
trigonometric polynomials are equal iff their term dictionaries are. Products follow the
product-to-sum rules

    cos a cos b = ½[cos(a−b) + cos(a+b)],   sin a sin b = ½[cos(a−b) − cos(a+b)],
    sin a cos b = ½[sin(a+b) + sin(a−b)],   cos a sin b = ½[sin(a+b) − sin(a−b)],

and ∂cos(k·q)/∂q_j = −k_j sin(k·q), ∂sin(k·q)/∂q_j = k_j cos(k·q). This is what
:func:`.simplify.trig_expand` computes on expression trees, done on dictionaries: an element is
{(k, kind): {monomial: c}}, a monomial one integer of packed exponents (a product of monomials
is a sum of integers), c a ``gmpy2.mpq``.

>>> import sympy as sp
>>> q1, q2, l = sp.symbols("q1 q2 l")
>>> R = FourierRing.build([sp.cos(q1)*sp.cos(q1 + q2)], state=[q1, q2])
>>> a, b = R.to(sp.cos(q1)), R.to(sp.cos(q1 + q2))
>>> R.back(R.mul(a, b) + R.mul(R.to(sp.sin(q1)), R.to(sp.sin(q1 + q2))))
cos(q2)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
import sympy as sp
from sympy.polys.domains import QQ

from lagrangelab.core.symbolic.simplify import rational_content

__all__ = ["FourierRing", "FourierPoly", "NotInRing"]

#: bits per exponent in a packed monomial, and the bias that lets exponents be negative (1/l)
_BITS = 16
_BIAS = 1 << 14
_MASK = (1 << _BITS) - 1
_HALF = QQ(1, 2)

#: entries up to this many terms have their double angles read back as powers where shorter
#: (:func:`.simplify.display`); the largest such entry of a built-in model has 37 terms
ENTRY_ANGLE_FORMS_MAX_TERMS = 200


class NotInRing(ValueError):
    """The expression is not a trigonometric polynomial of the ring's angles and generators."""


class FourierPoly:
    """An element: ``terms`` maps (k, kind) (kind 0 cos, 1 sin) to {packed monomial: coefficient}."""

    __slots__ = ("ring", "terms")

    def __init__(self, ring: FourierRing, terms: dict) -> None:
        self.ring, self.terms = ring, terms

    def __bool__(self) -> bool:
        return bool(self.terms)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, FourierPoly):
            return self.terms == other.terms
        if other == 0:
            return not self.terms
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __add__(self, other: Any) -> FourierPoly:
        other = self.ring.coerce(other)
        return FourierPoly(self.ring, _combine(self.terms, other.terms, 1))

    __radd__ = __add__

    def __sub__(self, other: Any) -> FourierPoly:
        return FourierPoly(self.ring, _combine(self.terms, self.ring.coerce(other).terms, -1))

    def __rsub__(self, other: Any) -> FourierPoly:
        return self.ring.coerce(other) - self

    def __neg__(self) -> FourierPoly:
        return FourierPoly(self.ring, {key: {m: -c for m, c in p.items()} for key, p in self.terms.items()})

    def __mul__(self, other: Any) -> FourierPoly:
        if isinstance(other, FourierPoly):
            return self.ring.mul(self, other)
        c = _rational(other)
        if not c:
            return self.ring.zero
        return FourierPoly(self.ring, {key: {m: v * c for m, v in p.items()} for key, p in self.terms.items()})

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> FourierPoly:
        return self * (1 / _rational(other))

    def __len__(self) -> int:
        """The number of terms."""
        return sum(len(p) for p in self.terms.values())


def _rational(x: Any) -> Any:
    if isinstance(x, (int, type(QQ(1)))):
        return QQ(x)
    x = sp.sympify(x)
    if not x.is_Rational:
        raise NotInRing(f"not a rational number: {x}")
    return QQ(int(x.p), int(x.q))


def _combine(a: dict, b: dict, sign: int) -> dict:
    """a + sign·b, term by term (zero coefficients and empty keys dropped)."""
    out = {key: dict(p) for key, p in a.items()}
    for key, p in b.items():
        _accumulate(out, key, p, sign)
        if not out[key]:
            del out[key]
    return out


def _accumulate(out: dict, key: tuple, poly: dict, factor: Any) -> None:
    """out[key] += factor · poly, in place (zero coefficients dropped, an empty key left)."""
    target = out.setdefault(key, {})
    for m, c in poly.items():
        v = target.get(m, 0) + c * factor
        if v:
            target[m] = v
        else:
            target.pop(m, None)


class FourierRing:
    """The ring of one derivation: the angles (coordinates inside sines and cosines) and the
    generators (parameters, rates, bare coordinates, and any state-free atom such as sqrt(2)).

    :meth:`build` returns None when some expression is not a polynomial in them with rational
    coefficients (a sine of q/2, a division by a coordinate, a float): the caller then works on
    expression trees instead. Implements :class:`.rings.Ring`.
    """

    name = "fourier ring"
    #: products of many elements stay small in this basis (D'Alembert's balance of the planar
    #: six-link arm, M of 721 terms, is checked identically in 0.03 s)
    exact_products = True
    #: exact rational coefficients
    floating = False
    #: its display forms are made at once (:meth:`.algebra.RingAlgebra.shown`)
    packs = False

    def __init__(self, angles: Sequence[sp.Symbol], gens: Sequence[sp.Expr]) -> None:
        self.angles, self.gens = list(angles), list(gens)
        self._angle = {a: i for i, a in enumerate(self.angles)}
        self._gen = {g: i for i, g in enumerate(self.gens)}
        self._inside_atoms = set().union(*[g.free_symbols for g in self.gens if not g.is_Symbol])
        self.one_mono = sum(_BIAS << (_BITS * i) for i in range(len(self.gens)))
        self.zero_freq = (0,) * len(self.angles)
        self._pairs: dict[tuple, tuple] = {}
        self._mono_expr: dict[int, sp.Expr] = {}
        self._trig_expr: dict[tuple, sp.Expr] = {}
        self._memo: dict[sp.Expr, FourierPoly] = {}
        self.zero = FourierPoly(self, {})
        self.one = self.const(1)

    # ---- building -------------------------------------------------------------------------

    @classmethod
    def build(cls, exprs: Iterable[sp.Expr], state: Iterable[sp.Symbol], extra: Iterable[sp.Symbol] = ()) -> FourierRing | None:
        """The ring of ``exprs`` (``state``: the coordinates and rates; ``extra``: symbols the
        later steps multiply in), or None when one of them is not in it."""
        state = set(state)
        exprs = [sp.sympify(e) for e in exprs]
        angles: set[sp.Symbol] = set()
        gens: set[sp.Expr] = set(extra)
        try:
            for e in exprs:
                _scan(e, state, angles, gens)
        except NotInRing:
            return None
        ring = cls(sorted(angles, key=str), sorted(gens, key=sp.default_sort_key))
        try:
            for e in exprs:
                ring.to(e)
        except NotInRing:
            return None
        return ring

    def const(self, c: Any) -> FourierPoly:
        c = _rational(c)
        return FourierPoly(self, {(self.zero_freq, 0): {self.one_mono: c}}) if c else self.zero

    def gen(self, symbol: sp.Expr) -> FourierPoly:
        i = self._gen.get(symbol)
        if i is None:
            raise NotInRing(f"{symbol} is not a generator of the ring")
        return FourierPoly(self, {(self.zero_freq, 0): {self.one_mono + (1 << (_BITS * i)): QQ(1)}})

    def coerce(self, x: Any) -> FourierPoly:
        return x if isinstance(x, FourierPoly) else self.const(x)

    def to(self, expr: Any) -> FourierPoly:
        """The canonical element equal to ``expr`` (NotInRing when there is none)."""
        expr = sp.sympify(expr)
        hit = self._memo.get(expr)
        if hit is None:
            hit = self._memo[expr] = self._to(expr)
        return hit

    def _to(self, e: sp.Expr) -> FourierPoly:
        if e in self._gen:
            return self.gen(e)
        if e.is_Rational:
            return self.const(e)
        if e.is_Add:
            out = self.zero
            for a in e.args:
                out = out + self.to(a)
            return out
        if e.is_Mul:
            out = self.one
            for a in e.args:
                out = self.mul(out, self.to(a))
            return out
        if e.is_Pow and e.exp.is_Integer:
            if e.exp > 0:
                return self.power(self.to(e.base), int(e.exp))
            if e.base in self._gen:
                i = self._gen[e.base]
                return FourierPoly(self, {(self.zero_freq, 0): {self.one_mono + int(e.exp) * (1 << (_BITS * i)): QQ(1)}})
        if isinstance(e, (sp.sin, sp.cos)):
            freq = self._frequency(e.args[0])
            if freq is not None:
                f, s = _canonical(freq)
                if isinstance(e, sp.cos):
                    return FourierPoly(self, {(f, 0): {self.one_mono: QQ(1)}})
                return FourierPoly(self, {(f, 1): {self.one_mono: QQ(s)}}) if s else self.zero
        raise NotInRing(f"not a trigonometric polynomial of the ring: {e}")

    def _frequency(self, arg: sp.Expr) -> tuple[int, ...] | None:
        k = [0] * len(self.angles)
        for sym, c in arg.as_coefficients_dict().items():
            if sym not in self._angle or not c.is_Integer:
                return None
            k[self._angle[sym]] = int(c)
        return tuple(k)

    # ---- arithmetic -----------------------------------------------------------------------

    def _poly_mul(self, a: dict, b: dict) -> dict:
        one = self.one_mono
        out: dict = {}
        for ma, ca in a.items():
            for mb, cb in b.items():
                m = ma + mb - one
                v = out.get(m, 0) + ca * cb
                if v:
                    out[m] = v
                else:
                    out.pop(m, None)
        return out

    def _pair(self, fa: tuple, fb: tuple) -> tuple:
        """(canonical a+b, its sign, canonical a−b, its sign) for two frequency vectors."""
        hit = self._pairs.get((fa, fb))
        if hit is None:
            s = _canonical(tuple(x + y for x, y in zip(fa, fb)))
            d = _canonical(tuple(x - y for x, y in zip(fa, fb)))
            hit = self._pairs[(fa, fb)] = (*s, *d)
        return hit

    def mul(self, a: FourierPoly, b: FourierPoly) -> FourierPoly:
        """a·b by the product-to-sum rules (module docstring)."""
        out: dict = {}
        zero = self.zero_freq
        for (fa, ka), pa in a.terms.items():
            for (fb, kb), pb in b.terms.items():
                prod = self._poly_mul(pa, pb)
                if not prod:
                    continue
                if fb == zero:
                    _accumulate(out, (fa, ka), prod, 1)
                    continue
                if fa == zero:
                    _accumulate(out, (fb, kb), prod, 1)
                    continue
                fs, ss, fd, sd = self._pair(fa, fb)
                if ka == kb:  # cos cos, sin sin: ½cos(a−b) ± ½cos(a+b)
                    _accumulate(out, (fd, 0), prod, _HALF)
                    _accumulate(out, (fs, 0), prod, _HALF if ka == 0 else -_HALF)
                else:  # sin a cos b = ½sin(a+b) + ½sin(a−b); cos a sin b = ½sin(a+b) − ½sin(a−b)
                    if ss:
                        _accumulate(out, (fs, 1), prod, _HALF * ss)
                    if sd:
                        _accumulate(out, (fd, 1), prod, (_HALF if ka == 1 else -_HALF) * sd)
        return FourierPoly(self, {key: p for key, p in out.items() if p})

    def sum(self, xs: Iterable[FourierPoly]) -> FourierPoly:
        """Σ xs, accumulated in one dictionary (a chain of ``+`` would copy the growing sum)."""
        out: dict = {}
        for x in xs:
            for key, p in x.terms.items():
                _accumulate(out, key, p, 1)
        return FourierPoly(self, {key: p for key, p in out.items() if p})

    def power(self, a: FourierPoly, k: int) -> FourierPoly:
        out = self.one
        for _ in range(k):
            out = self.mul(out, a)
        return out

    def diff(self, a: FourierPoly, symbol: sp.Symbol) -> FourierPoly:
        """∂a/∂symbol: through the sines and cosines for an angle, and through the monomials for
        a generator (a coordinate may be both, as in q·cos q)."""
        if symbol in self._inside_atoms:
            raise NotInRing(f"{symbol} appears inside an atom of the ring")
        out: dict = {}
        j = self._angle.get(symbol)
        if j is not None:
            for (f, kind), p in a.terms.items():
                k = f[j]
                if k:
                    _accumulate(out, (f, 1 - kind), p, -k if kind == 0 else k)
        i = self._gen.get(symbol)
        if i is not None:
            shift = 1 << (_BITS * i)
            for key, p in a.terms.items():
                dp = {}
                for m, c in p.items():
                    e = ((m >> (_BITS * i)) & _MASK) - _BIAS
                    if e:
                        dp[m - shift] = c * e
                if dp:
                    _accumulate(out, key, dp, 1)
        return FourierPoly(self, {key: p for key, p in out.items() if p})

    def time_derivative(self, a: FourierPoly, q: Sequence[sp.Symbol], qd: Sequence[sp.Symbol], qdd: Sequence[sp.Symbol]) -> FourierPoly:
        """da/dt = Σ_i ∂a/∂q_i q̇_i + ∂a/∂q̇_i q̈_i."""
        out = self.zero
        for qi, qdi in zip(q, qd):
            out = out + self.mul(self.diff(a, qi), self.gen(qdi))
        for qdi, qddi in zip(qd, qdd):
            if qddi in self._gen:
                out = out + self.mul(self.diff(a, qdi), self.gen(qddi))
        return out

    # ---- reading the terms ----------------------------------------------------------------

    def exponents(self, mono: int) -> list[int]:
        return [((mono >> (_BITS * i)) & _MASK) - _BIAS for i in range(len(self.gens))]

    def split(self, a: FourierPoly, gens: Iterable[sp.Expr]) -> dict[int, FourierPoly]:
        """a = Σ_μ μ · a_μ with μ the monomials in ``gens`` (packed) and a_μ free of them."""
        idx = [self._gen[g] for g in gens if g in self._gen]
        out: dict[int, dict] = {}
        for key, p in a.terms.items():
            for m, c in p.items():
                part = self.one_mono
                for i in idx:
                    e = ((m >> (_BITS * i)) & _MASK) - _BIAS
                    if e:
                        part += e << (_BITS * i)
                rest = m - part + self.one_mono
                out.setdefault(part, {}).setdefault(key, {})[rest] = c
        return {mu: FourierPoly(self, terms) for mu, terms in out.items()}

    def monomial(self, mono: int) -> sp.Expr:
        hit = self._mono_expr.get(mono)
        if hit is None:
            hit = self._mono_expr[mono] = sp.Mul(*[g ** e for g, e in zip(self.gens, self.exponents(mono)) if e])
        return hit

    def trig(self, key: tuple) -> sp.Expr:
        hit = self._trig_expr.get(key)
        if hit is None:
            f, kind = key
            if not any(f):
                hit = sp.Integer(1)
            else:
                arg = sp.Add(*[k * a for k, a in zip(f, self.angles) if k])
                hit = sp.cos(arg) if kind == 0 else sp.sin(arg)
            self._trig_expr[key] = hit
        return hit

    def term_exprs(self, a: FourierPoly) -> list[sp.Expr]:
        return [sp.Mul(sp.Rational(int(c.numerator), int(c.denominator)), self.monomial(m), self.trig(key))
                for key, p in a.terms.items() for m, c in p.items()]

    def back(self, a: FourierPoly) -> sp.Expr:
        """The sympy expression of ``a``: an expanded sum of c · monomial · cos/sin(k·q)."""
        return sp.Add(*self.term_exprs(a))

    def common_factor(self, a: FourierPoly, keep: set[sp.Expr]) -> sp.Expr:
        """``a`` as content · (primitive sum) when the content (the numbers' common factor, the
        monomials' greatest common divisor and a sine or cosine all terms share) involves a
        generator outside ``keep``; else the plain sum (what ``factor_terms`` does to the sum)."""
        terms = [(key, m, c) for key, p in a.terms.items() for m, c in p.items()]
        if len(terms) < 2:
            return self.back(a)
        keys = {key for key, _, _ in terms}
        trig = next(iter(keys)) if len(keys) == 1 and any(next(iter(keys))[0]) else None
        exps = [self.exponents(m) for _, m, _ in terms]
        low = [max(0, min(col)) for col in zip(*exps)]
        state = trig is not None or any(e and g not in keep for g, e in zip(self.gens, low))
        if not state:
            return self.back(a)
        number = rational_content([sp.Rational(int(c.numerator), int(c.denominator)) for _, _, c in terms])
        content = QQ(int(number.p), int(number.q))
        g = self.one_mono + sum(e << (_BITS * i) for i, e in enumerate(low) if e)
        unit = (self.zero_freq, 0)
        prim = FourierPoly(self, {})
        for key, m, c in terms:
            prim.terms.setdefault(unit if trig else key, {})[m - g + self.one_mono] = c / content
        outside = sp.Mul(sp.Rational(int(content.numerator), int(content.denominator)), self.monomial(g), self.trig(trig) if trig else 1)
        return outside * self.back(prim)

    def evaluate(self, a: FourierPoly, point: dict[sp.Expr, float]) -> tuple[float, float]:
        """(value, Σ |term|) of ``a`` with each generator and angle set to a float of ``point``."""
        vals = [point[g] for g in self.gens]
        qs = [point[q] for q in self.angles]
        value = size = 0.0
        for (f, kind), p in a.terms.items():
            phase = sum(k * x for k, x in zip(f, qs))
            t = math.cos(phase) if kind == 0 else math.sin(phase)
            for m, c in p.items():
                v = float(c) * t
                for g, e in zip(vals, self.exponents(m)):
                    if e:
                        v *= g ** e
                value += v
                size += abs(v)
        return value, size

    def sampler(self, points: Sequence[dict[sp.Expr, float]]) -> Any:
        """A function giving an element's values at all ``points`` at once (a numpy vector), its
        monomials' and sines' values computed once and shared by every element."""
        G = np.array([[pt[g] for g in self.gens] for pt in points]).reshape(len(points), len(self.gens))
        Q = np.array([[pt[q] for q in self.angles] for pt in points]).reshape(len(points), len(self.angles))
        monos: dict[int, np.ndarray] = {}
        trigs: dict[tuple, np.ndarray] = {}

        def mono(m: int) -> np.ndarray:
            v = monos.get(m)
            if v is None:
                v = np.ones(len(points))
                for i, e in enumerate(self.exponents(m)):
                    if e:
                        v = v * G[:, i] ** e
                monos[m] = v
            return v

        def values(a: FourierPoly) -> np.ndarray:
            out = np.zeros(len(points))
            for key, p in a.terms.items():
                t = trigs.get(key)
                if t is None:
                    phase = Q @ np.array(key[0], dtype=float)
                    t = trigs[key] = np.cos(phase) if key[1] == 0 else np.sin(phase)
                poly = sum((float(c) * mono(m) for m, c in p.items()), np.zeros(len(points)))
                out += poly * t
            return out

        return values

    def multiple_angles(self, a: FourierPoly) -> bool:
        """True when some cos/sin(k·q) of ``a`` has a |k_j| ≥ 2 (a double angle to read back as powers)."""
        return any(abs(k) >= 2 for f, _ in a.terms for k in f)

    # ---- the rest of :class:`.rings.Ring` ---------------------------------------------------

    @property
    def coefficient_generators(self) -> list[sp.Expr]:
        """The generators: parameters, rates, bare coordinates and state-free atoms."""
        return self.gens

    def scale(self, a: FourierPoly, r: sp.Rational) -> FourierPoly:
        """r · a for a rational r."""
        return a * r

    def negligible(self, a: FourierPoly) -> bool:
        """a = 0 (exact rationals: no term)."""
        return not a

    def parts(self, a: FourierPoly, gens: Sequence[sp.Expr]) -> dict[sp.Expr, FourierPoly]:
        """:meth:`split` with the monomials as sympy expressions."""
        return {self.monomial(mu): part for mu, part in self.split(a, gens).items()}

    def _on_trees(self, a: FourierPoly, collect_by: Sequence[sp.Symbol]) -> bool:
        """Whether the display form is made on the expression tree: with nothing to collect by,
        and for an entry with double angles to read back as powers (an entry of more than
        ENTRY_ANGLE_FORMS_MAX_TERMS terms stays in the Fourier basis)."""
        return not collect_by or (self.multiple_angles(a) and len(a) <= ENTRY_ANGLE_FORMS_MAX_TERMS)

    def _by_masses(self, a: FourierPoly, collect_by: Sequence[sp.Symbol], group: Callable[[FourierPoly], sp.Expr]) -> sp.Expr:
        """Σ over the monomials μ of the masses: μ · group(a_μ) for one mass to the first power,
        else μ times each term of a_μ as it is."""
        parts: list[sp.Expr] = []
        for mu, rest in self.split(a, collect_by).items():
            mass = self.monomial(mu)
            if mass.is_Symbol:
                parts.append(mass * group(rest))
            else:
                parts += [mass * t for t in self.term_exprs(rest)]
        return sp.Add(*parts)

    def content_key(self, a: FourierPoly) -> frozenset:
        """The terms of a, each harmonic's monomials and coefficients, as nested frozensets."""
        return frozenset((k, frozenset(v.items())) for k, v in a.terms.items())

    def display_terms(self, a: FourierPoly, collect_by: Sequence[sp.Symbol]) -> sp.Expr | None:
        """Collected by the masses straight from the terms (what :func:`.simplify.collect_linear`
        gives), or None where the tree makes it (:meth:`_on_trees`)."""
        return None if self._on_trees(a, collect_by) else self._by_masses(a, collect_by, self.back)

    def factored_terms(self, a: FourierPoly, collect_by: Sequence[sp.Symbol], keep: set[sp.Symbol]) -> sp.Expr | None:
        """:func:`.simplify.factor_groups` of the display form, read from the terms: each mass
        group's common factor (number, monomial, one sine or cosine) pulled out when it involves
        the state, ``-l1*lc2*m2*(q1_dot + q2_dot)*sin(q2)``; None where the tree makes it."""
        if self._on_trees(a, collect_by):
            return None
        return self._by_masses(a, collect_by, lambda rest: self.common_factor(rest, keep))


def _canonical(f: tuple[int, ...]) -> tuple[tuple[int, ...], int]:
    """(k, s) with k = s·f and k's first non-zero entry positive; s = 0 for the zero vector."""
    for x in f:
        if x:
            return (f, 1) if x > 0 else (tuple(-y for y in f), -1)
    return f, 0


def _scan(e: sp.Expr, state: set, angles: set, gens: set) -> None:
    """Collect the angles (state symbols inside sines and cosines) and the generators of ``e``:
    its symbols, and each state-free atom that is not a polynomial (sqrt(2), cos(alpha))."""
    if e.is_Rational:
        return
    if e.is_Symbol:
        gens.add(e)
        return
    if e.is_Float:
        raise NotInRing(f"a floating-point number: {e}")
    if e.is_Add or e.is_Mul:
        for a in e.args:
            _scan(a, state, angles, gens)
        return
    if e.is_Pow and e.exp.is_Integer and e.exp > 0:
        _scan(e.base, state, angles, gens)
        return
    if e.is_Pow and e.base.is_Symbol and e.exp.is_Integer:
        if e.base in state:
            raise NotInRing(f"a division by a coordinate or rate: {e}")
        gens.add(e.base)  # l**-1: a negative exponent of the generator l
        return
    if isinstance(e, (sp.sin, sp.cos)) and e.args[0].free_symbols & state:
        for sym, c in e.args[0].as_coefficients_dict().items():
            if not (sym.is_Symbol and sym in state and c.is_Integer):
                raise NotInRing(f"not an integer combination of coordinates: {e.args[0]}")
            angles.add(sym)
        return
    if e.free_symbols & state or e.has(sp.Float):
        raise NotInRing(f"not a trigonometric polynomial: {e}")
    gens.add(e)  # a state-free atom: sqrt(2), cos(alpha), 1/(m1 + m2)
