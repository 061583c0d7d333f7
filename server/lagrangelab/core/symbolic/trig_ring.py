"""The polynomial basis of trigonometric polynomials: sin q_i, cos q_i as ring generators.

The expressions of a spatial arm are polynomials in s_i = sin q_i and c_i = cos q_i of the single
joint angles. Product-to-sum (the Fourier basis cos(Σ k_i q_i), :func:`.simplify.product_to_sum`)
turns a product of k such factors into up to 2^(k−1) terms before like terms meet, and the
entries of a six-joint arm multiply ten: there, the canonical form is the polynomial itself,
computed in a sparse polynomial ring over ℚ (dictionaries of exponent vectors, far faster than
expanding expression trees) and reduced by s_i² = 1 − c_i², so that each s_i appears at most to
the first power. Two trigonometric polynomials are equal iff their reduced forms are.

>>> import sympy as sp
>>> q1, q2, l = sp.symbols("q1 q2 l", real=True)
>>> polynomial_form(l**2*sp.sin(q1)**2 + l**2*sp.cos(q1)**2 + sp.sin(q2)**3)
-sin(q2)*cos(q2)**2 + sin(q2) + l**2
"""

from __future__ import annotations

import itertools
import math
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cmp_to_key, lru_cache
from typing import Any

import numpy as np
import sympy as sp
from sympy.polys.domains import QQ
from sympy.polys.domains.realfield import RealField
from sympy.polys.polyerrors import CoercionFailed
from sympy.polys.rings import PolyRing, ring

from lagrangelab.core.symbolic.canonical_order import canonical_sum, class_key, sort_key
from lagrangelab.core.symbolic.shown import LONG_DENOMINATOR
from lagrangelab.core.symbolic.trig_display import collected, factored

__all__ = ["polynomial_form", "single_angles", "approximate_constants", "expanded_jacobian", "expanded_product"]

#: the key Mul's flatten sorts a product's commutative factors by
_compare_key = cmp_to_key(sp.Basic.compare)

#: the sort keys of 1 and of a product's class (:func:`.canonical_order.sort_key`)
_ONE_KEY = sort_key(sp.S.One)
_MUL_KEY = class_key(sp.Mul)
#: a model constant written with more digits than this is a rational stand-in for an irrational
#: number (the cos and sin of an angle that is no multiple of pi/2, a normalised axis:
#: :func:`..model.tree._cos_sin`, ``_unit``): its exact products grow to hundreds of digits while
#: meaning no more than double precision does
APPROXIMATE_DIGITS = 30
#: floating point (:class:`TrigRing` with ``floating``): a term whose coefficient is below CHOP
#: times the largest coefficient the derivation has met is rounding residue and is dropped
CHOP = 1e-13
#: ... and an identity holds when every coefficient of the difference is below CHECK times it
CHECK = 1e-10


def approximate_constants(exprs: Iterable[sp.Expr]) -> bool:
    """Whether a rational number in ``exprs`` has a numerator or denominator of more than
    :data:`APPROXIMATE_DIGITS` digits (the constants are approximations; exact arithmetic on them
    buys nothing but digits)."""
    limit = 10 ** APPROXIMATE_DIGITS
    for e in exprs:
        for a in sp.sympify(e).atoms(sp.Rational):
            if abs(a.p) > limit or a.q > limit:
                return True
    return False


def single_angles(expr: sp.Expr) -> list[sp.Symbol] | None:
    """The angles of the sines and cosines in ``expr`` when each is a single symbol, else None."""
    args = {f.args[0] for f in expr.atoms(sp.sin, sp.cos)}
    if not all(a.is_Symbol for a in args):
        return None
    return sorted(args, key=str)


class _Doubles(RealField):
    """sympy's real field with Python floats (IEEE double) as its elements: its own elements are
    mpmath numbers of the same precision, whose arithmetic is ten times slower."""

    def __init__(self) -> None:
        super().__init__(53)
        self.dtype = float  # type: ignore[assignment]
        self.zero, self.one = 0.0, 1.0  # type: ignore[assignment]

    def new(self, x: Any) -> float:  # type: ignore[override]
        return float(x)

    __call__ = new  # type: ignore[assignment]

    def from_sympy(self, e: Any) -> float:  # type: ignore[override]
        return float(e)

    def to_sympy(self, e: Any) -> sp.Float:  # type: ignore[override]
        """A sympy Float of 17 significant digits: its text reads back as the same double."""
        return sp.Float(e, 17)

    def convert(self, e: Any, base: Any = None) -> float:  # type: ignore[override]
        return e if type(e) is float else float(e)

    def of_type(self, e: Any) -> bool:  # type: ignore[override]
        return type(e) is float

    def is_zero(self, e: Any) -> bool:  # type: ignore[override]
        return e == 0

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Doubles)

    def __hash__(self) -> int:
        return hash("_Doubles")


_DOUBLES = _Doubles()


@lru_cache(maxsize=64)
def _ring(names: tuple[str, ...], floating: bool = False) -> tuple[PolyRing, tuple]:
    R, *gens = ring(",".join(names), _DOUBLES if floating else QQ)
    return R, tuple(gens)


def _accumulate(out, terms) -> None:
    """Add the (monomial, coefficient) ``terms`` into the polynomial ``out`` in place (a zero sum
    leaves no entry)."""
    get = out.get
    for mon, c in terms:
        v = get(mon, 0) + c
        if v:
            out[mon] = v
        else:
            out.pop(mon, None)


def _reduce(p, sines: list, cosines: list):
    """s^e → s^(e mod 2) (1 − c²)^(e // 2) for every generator pair (s, c), with
    (1 − c²)^k = Σ_t C(k, t) (−1)^t c^(2t) expanded term by term into one dictionary (one pass
    over the terms, no intermediate polynomials)."""
    R = p.ring
    index = [(R.gens.index(s), R.gens.index(c)) for s, c in zip(sines, cosines)]
    if not any(mon[i] >= 2 for mon in p for i, _ in index):
        return p
    out = R.zero.copy()
    for mon, coeff in p.items():
        items = [(mon, coeff)]
        for i, j in index:
            if mon[i] < 2:
                continue
            k, r = divmod(mon[i], 2)
            expanded = []
            for exps, c in items:
                for t in range(k + 1):
                    e = list(exps)
                    e[i], e[j] = r, e[j] + 2 * t
                    b = math.comb(k, t)
                    expanded.append((tuple(e), c * b if t % 2 == 0 else -c * b))
            items = expanded
        _accumulate(out, items)
    return out


def polynomial_form(expr: sp.Expr) -> sp.Expr | None:
    """The reduced polynomial of a trigonometric polynomial in single angles (exact), or None
    when ``expr`` is not one (an angle sum, a function of the state inside a sine, a division by
    a symbol)."""
    ring = TrigRing.build([expr])
    if ring is None:
        return None
    try:
        return ring.back(ring.to(expr))
    except (ValueError, CoercionFailed):
        return None


def _expanded_rows(vec: list[sp.Expr], extra: Sequence[sp.Symbol]) -> tuple[TrigRing, list] | None:
    """The exact ring of ``vec`` (and ``extra``) and the unreduced polynomial of each entry, when
    every entry is an expanded polynomial the ring gives back as it is, else None."""
    ring = TrigRing.build(vec, list(extra))
    if ring is None:
        return None
    try:
        rows = [ring.R.from_expr(e.xreplace(ring._to)) for e in vec]
    except (ValueError, CoercionFailed):
        return None
    if any(ring.back(p) != e for p, e in zip(rows, vec)):  # not in expanded canonical form
        return None
    return ring, rows


def expanded_product(J: sp.Matrix, v: Sequence[sp.Symbol]) -> sp.Matrix | None:
    """``(J * v).applyfunc(sp.expand)``, the same tree, for symbols ``v`` not in J and entries
    of J that are expanded trigonometric polynomials (:func:`expanded_jacobian`), else None:
    Σ_k J_rk v_k distributed term by term (no two terms alike: each holds its own v_k)."""
    got = _expanded_rows(list(J), v)
    if got is None or set(v) & J.free_symbols:
        return None
    ring, rows = got
    gens = [ring.gen(s) for s in v]
    n = J.shape[1]
    return sp.Matrix([[ring.back(sum((rows[r * n + k] * gens[k] for k in range(n)), ring.R.zero))] for r in range(J.shape[0])])


def expanded_jacobian(vec: Sequence[sp.Expr], q: Sequence[sp.Symbol]) -> sp.Matrix | None:
    """J = ∂vec/∂q, the very tree ``sp.Matrix(vec).jacobian(q)`` gives, when every entry of
    ``vec`` is an expanded polynomial with rational coefficients in sines and cosines of single
    angles and other symbols (it is what the exact ring gives back for it: checked), else None.

    For such an entry sympy's ``diff`` is the chain rule term by term, like terms collected, no
    other rewriting: the unreduced derivative of its polynomial (:meth:`TrigRing._chain_rule`)
    read back (:meth:`TrigRing.back`), at a fraction of sympy's cost."""
    got = _expanded_rows([sp.sympify(e) for e in vec], q)
    if got is None:
        return None
    ring, rows = got
    return sp.Matrix([[ring.back(ring._chain_rule(p, qi)) for qi in q] for p in rows])


class TrigRing:
    """One ring for many expressions (a derivation's Jacobians, inertias, M): convert once,
    multiply, differentiate and reduce there, and come back for display.

    Generators: s_i, c_i of each single angle of ``exprs``, then every other symbol of ``exprs``
    and of ``extra`` (the rates, which the later steps multiply in). Returns None from
    :meth:`build` when an expression is not a polynomial in them. Implements :class:`.rings.Ring`.
    """

    name = "polynomial ring"
    floating = False
    #: its elements pickle (:meth:`pack`): display forms of them can wait to be made
    #: (:meth:`.algebra.ExprAlgebra.shown`)
    packs = True
    #: the products J_iᵀ m_i a_i cost as much as M here (1.2 s for the six-axis arm): identities
    #: beyond M's are checked at random states
    exact_products = False

    def __init__(self, angles: list[sp.Symbol], others: list[sp.Symbol], floating: bool = False) -> None:
        self.angles, self.others = angles, others
        #: coefficients in double precision (Python floats), rounding residue dropped (:data:`CHOP`)
        #: and identities decided to :data:`CHECK`, relative to :attr:`magnitude`
        self.floating = floating
        #: the largest |coefficient| of any element made so far (floating point only)
        self.magnitude = 0.0
        if floating:
            self.name = "floating-point polynomial ring"
        n = len(angles)
        names = tuple(f"x{k}" for k in range(2 * n + len(others)))
        self.R, gens = _ring(names, floating)
        self.sines, self.cosines = list(gens[:n]), list(gens[n:2 * n])
        self._placeholders = sp.symbols(names)
        self._to = dict(zip([*(sp.sin(a) for a in angles), *(sp.cos(a) for a in angles), *others], self._placeholders))
        self._back = dict(zip(self._placeholders, [*(sp.sin(a) for a in angles), *(sp.cos(a) for a in angles), *others]))
        self._gen_of = {s: g for s, g in zip(others, gens[2 * n:])}
        self._index = {s: 2 * n + i for i, s in enumerate(others)}
        self.zero = self.R.zero
        self._meanings = self._gens_in_order()
        self._factors: dict[tuple[int, int], sp.Expr] = {}
        self._rank: dict[tuple[int, int], int] = {}
        self._products: dict[tuple[int, ...], tuple[list[sp.Expr], tuple]] = {}
        self._factor_keys: dict[tuple[int, int], tuple] = {}
        #: every term tree made (:meth:`term_trees`), by monomial and coefficient
        self._terms: dict[tuple, tuple[sp.Expr, tuple]] = {}

    @property
    def coefficient_generators(self) -> list[sp.Symbol]:
        """The generators other than the sines and cosines: every other symbol."""
        return self.others

    @classmethod
    def build(cls, exprs: list[sp.Expr], extra: Sequence[sp.Symbol] = (), floating: bool = False) -> TrigRing | None:
        angles: set[sp.Symbol] = set()
        symbols: set[sp.Symbol] = set(extra)
        for e in exprs:
            e = sp.sympify(e)
            found = single_angles(e)
            if found is None:
                return None
            angles |= set(found)
            symbols |= e.free_symbols
        ordered = sorted(angles, key=str)
        return cls(ordered, sorted(symbols - angles, key=str) + ordered, floating)  # angles may appear bare too

    def to(self, expr: sp.Expr):
        """The reduced polynomial of ``expr`` (ValueError/CoercionFailed when it is none)."""
        return self.reduce(self.R.from_expr(sp.sympify(expr).xreplace(self._to)))

    def reduce(self, p):
        return self._clean(_reduce(p, self.sines, self.cosines))

    def _clean(self, p):
        """In floating point: raise :attr:`magnitude` to p's largest |coefficient| and drop (in
        place) the terms below CHOP times it, rounding residue of cancelled terms; exact: p."""
        if not self.floating or not p:
            return p
        top = float(max(abs(c) for c in p.values()))
        if top > self.magnitude:
            self.magnitude = top
        cut = CHOP * self.magnitude
        for mon in [mon for mon, c in p.items() if abs(c) < cut]:
            del p[mon]
        return p

    def negligible(self, p) -> bool:
        """p = 0: exactly, or in floating point every coefficient below CHECK times
        :attr:`magnitude`."""
        if not p:
            return True
        return self.floating and all(abs(c) <= CHECK * self.magnitude for c in p.values())

    def diff(self, p, q: sp.Symbol):
        """∂p/∂q: for an angle, c ∂p/∂s − s ∂p/∂c (plus a bare q's own derivative), reduced;
        for any other symbol (a prismatic joint's q), the plain partial derivative."""
        out = p.diff(self._gen_of[q]) if q in self._gen_of else self.R.zero  # a symbol not in the ring: 0
        if q in self.angles:
            k = self.angles.index(q)
            s, c = self.sines[k], self.cosines[k]
            out += c * p.diff(s) - s * p.diff(c)
        return self.reduce(out)

    def _chain_rule(self, p, q: sp.Symbol):
        """∂p/∂q as :meth:`diff` without the reduction s² → 1 − c²: the polynomial sympy's
        ``diff`` gives on p's expanded tree (c ∂p/∂s − s ∂p/∂c for an angle)."""
        out = p.diff(self._gen_of[q]) if q in self._gen_of else self.R.zero
        if q in self.angles:
            k = self.angles.index(q)
            s, c = self.sines[k], self.cosines[k]
            out += c * p.diff(s) - s * p.diff(c)
        return out

    def gen(self, symbol: sp.Symbol):
        return self._gen_of[symbol]

    def sum(self, xs: Iterable[Any]):
        """Σ xs, accumulated in place in one dictionary (p + x would copy p for every x)."""
        out = self.R.zero.copy()
        for x in xs:
            _accumulate(out, (x if isinstance(x, dict) else self.R(x)).items())
        return self._clean(out)

    def mul(self, a, b):
        """a · b, reduced."""
        return self.reduce(a * b)

    def scale(self, p, r: sp.Rational):
        """r · p for a rational r."""
        return p * self.R.domain.convert(r)

    def back(self, p) -> sp.Expr:
        """The expanded sympy sum of ``p``: Σ c · Π g^e built on the generators' sympy meanings
        directly, the same canonical tree as ``sp.Add(*(sp.Mul(c, *g^e)))``: each product's
        factors are put in the order Mul's flatten would sort them (``Basic.compare``, ranked
        once per factor, :meth:`_ranked`) and the product is made without flattening again
        (flattening a product with a float coefficient derives its assumptions: 15x slower);
        the sum's terms, already combined (one per monomial), are sorted by
        :func:`.canonical_order.sort_key` (each monomial's factors and their keys made once per
        ring, :meth:`_product`) and the sum is made without flattening
        (:func:`.canonical_order.canonical_sum`)."""
        to_sympy = self.R.domain.to_sympy
        return canonical_sum(*self.term_trees([(mon, to_sympy(coeff)) for mon, coeff in p.items()]))

    def term_trees(self, items: Iterable[tuple[tuple[int, ...], sp.Expr]]) -> tuple[list[sp.Expr], list[tuple]]:
        """The canonical trees c · Π g^e of ``(monomial, c)`` pairs (``c`` a sympy number, not
        zero) and their sort keys (:func:`.canonical_order.sort_key`), for :func:`canonical_sum`
        (:meth:`back`, and the display forms read from the terms, :mod:`.trig_display`).

        Each term is made once per ring and shared: the same term in two elements (an entry of M
        inside C, the canonical form, the regressor) is the same object, so that the printers'
        memos, keyed by the trees, find it by identity instead of comparing equal trees node by
        node (``Basic.__eq__`` was a sixth of a UR5's printing)."""
        made, terms, keys = self._terms, [], []
        for mon, c in items:
            slot = (mon, type(c), c)  # (the type: a float 2.0 and the integer 2 hash alike)
            got = made.get(slot)
            if got is None:
                got = made[slot] = self._term_tree(mon, c)
            terms.append(got[0])
            keys.append(got[1])
        return terms, keys

    def _term_tree(self, mon: tuple[int, ...], c: sp.Expr) -> tuple[sp.Expr, tuple]:
        """The tree c · Π g^e of one term and its sort key."""
        factors, fkeys = self._product(mon)
        if c is sp.S.One:
            if not factors:
                return sp.S.One, _ONE_KEY
            if len(factors) == 1:
                return factors[0], fkeys[0]
            return sp.Mul._from_args(factors, True), (_MUL_KEY, len(fkeys), fkeys)
        if not factors:
            return c, sort_key(c)
        return sp.Mul._from_args([c, *factors], True), (_MUL_KEY, len(fkeys) + 1, (sort_key(c), *fkeys))

    def _product(self, mon: tuple[int, ...]) -> tuple[list[sp.Expr], tuple]:
        """The factors g_i^e of the monomial ``mon`` in a product's canonical order and their
        keys (:func:`.canonical_order.sort_key`), made once per monomial."""
        got = self._products.get(mon)
        if got is None:
            ks = [(i, e) for i, e in enumerate(mon) if e]
            factors = self._ranked(ks)  # sorts ks
            fkeys = self._factor_keys
            for k, f in zip(ks, factors):
                if k not in fkeys:
                    fkeys[k] = sort_key(f)
            got = self._products[mon] = (factors, tuple(fkeys[k] for k in ks))
        return got

    def _ranked(self, keys: list[tuple[int, int]]) -> list[sp.Expr]:
        """The factors g_i^e of ``keys`` (i, e) in sympy's canonical order of a product."""
        factors, rank = self._factors, self._rank
        if any(k not in rank for k in keys):
            for i, e in keys:
                g = self._meanings[i]
                factors.setdefault((i, e), g if e == 1 else g ** e)
            order = sorted(factors, key=lambda k: _compare_key(factors[k]))
            rank.clear()
            rank.update((k, r) for r, k in enumerate(order))
        keys.sort(key=rank.__getitem__)
        return [factors[k] for k in keys]

    def parts(self, p, gens: Sequence[sp.Expr]) -> dict[sp.Expr, Any]:
        """p = Σ_μ μ · p_μ with μ the monomials (sympy) in ``gens`` and p_μ free of them."""
        wanted = set(gens)
        idx = [i for i, g in enumerate(self._meanings) if g in wanted]
        parts: dict[tuple, dict] = {}
        for mon, coeff in p.terms():
            mu = tuple(mon[i] for i in idx)
            rest = list(mon)
            for i in idx:
                rest[i] = 0
            parts.setdefault(mu, {})[tuple(rest)] = coeff
        names = [self._meanings[i] for i in idx]
        return {sp.Mul(*[g ** e for g, e in zip(names, mu) if e]): self.R(terms) for mu, terms in parts.items()}

    def evaluate(self, p, point: dict) -> tuple[float, float]:
        """(value, Σ |term|) of p at floats for the angles and the other symbols."""
        vals = [math.sin(point[a]) for a in self.angles] + [math.cos(point[a]) for a in self.angles]
        vals += [point[g] for g in self.others]
        value = size = 0.0
        for mon, coeff in p.terms():
            v = float(coeff)
            for x, e in zip(vals, mon):
                if e:
                    v *= x ** e
            value += v
            size += abs(v)
        return value, size

    def sampler(self, points: list[dict]) -> Any:
        """A function giving a polynomial's values at all ``points`` at once (a numpy vector),
        each monomial's values computed once and shared by every polynomial."""
        cols = [[math.sin(pt[a]) for a in self.angles] + [math.cos(pt[a]) for a in self.angles]
                + [pt[g] for g in self.others] for pt in points]
        V = np.array(cols).reshape(len(points), -1)
        monos: dict[tuple, np.ndarray] = {}

        def values(p) -> np.ndarray:
            out = np.zeros(len(points))
            for mon, coeff in p.terms():
                v = monos.get(mon)
                if v is None:
                    v = np.ones(len(points))
                    for i, e in enumerate(mon):
                        if e:
                            v = v * V[:, i] ** e
                    monos[mon] = v
                out += float(coeff) * v
            return out

        return values

    def content_key(self, p) -> frozenset:
        """The terms of p as a frozenset (p's own hash is cached on a dict that is not frozen)."""
        return frozenset(p.items())

    def display_terms(self, p, collect_by: Sequence[sp.Symbol]) -> sp.Expr:
        """Collected by the masses straight from the terms: the tree :func:`.simplify.display`
        makes of :meth:`back` (:func:`.trig_display.collected`)."""
        return collected(self, p, collect_by)

    def factored_terms(self, p, collect_by: Sequence[sp.Symbol], keep: set[sp.Symbol]) -> sp.Expr:
        """:func:`.simplify.factor_groups` of the display form, read from the terms
        (:func:`.trig_display.factored`)."""
        return factored(self, p, collect_by, keep)

    def index_of(self, symbol: sp.Symbol) -> int | None:
        """The position of ``symbol`` among the generators (None: not one of them)."""
        return self._index.get(symbol)

    def __reduce__(self) -> tuple[Any, tuple]:
        """Pickled as its generators (and :attr:`magnitude`), without its caches: the
        elements of a display form not made yet (:class:`.shown.Shown`) travel with it."""
        return (_unpickled_ring, (self.angles, self.others, self.floating, self.magnitude))

    def pack(self, p) -> tuple[tuple[int, ...], str, bytes, Any]:
        """The terms of ``p`` for a pickle (:meth:`unpack`): its exponents as one array's bytes,
        compressed (mostly zeros: a 7-joint arm's, 10 MB, become 1.3 MB in 0.05 s), its
        coefficients as the bytes of an array of doubles (floating point) or, exact, each
        fraction's own binary form (gmpy2's; pickling the objects costs six times more).
        Exponents of 0-255 are a byte each, written by ``bytes`` (2.4x numpy's ``fromiter``);
        others are 16-bit integers."""
        width = len(self._meanings)
        try:
            head = ((len(p), width), "|u1", zlib.compress(b"".join(map(bytes, p.keys())), 1))
        except ValueError:  # (an exponent past 255)
            monomials = np.fromiter(itertools.chain.from_iterable(p.keys()), dtype=np.int16, count=len(p) * width)
            head = ((len(p), width), monomials.dtype.str, zlib.compress(monomials.tobytes(), 1))
        values = list(p.values())
        if self.floating:
            return (*head, np.array(values, dtype=np.float64).tobytes())
        gmpy2 = _gmpy2()
        if gmpy2 is not None and values and all(type(c) is type(gmpy2.mpq()) for c in values):
            return (*head, ("gmpy2", [gmpy2.to_binary(c) for c in values]))
        return (*head, values)

    def unpack(self, shape: tuple[int, ...], dtype: str, monomials: bytes, coefficients: Any):
        """The element :meth:`pack` packed."""
        raw = zlib.decompress(monomials)
        if dtype == "|u1":  # (a byte each: grouped by zip, without numpy)
            keys: list = list(zip(*[iter(raw)] * shape[1])) if shape[1] else [()] * shape[0]
        else:
            keys = [tuple(m) for m in np.frombuffer(raw, dtype=np.dtype(dtype)).reshape(shape).tolist()]
        if isinstance(coefficients, bytes):
            values: Any = np.frombuffer(coefficients, dtype=np.float64).tolist()
        elif isinstance(coefficients, tuple):
            from_binary = _gmpy2().from_binary
            values = [from_binary(c) for c in coefficients[1]]
        else:
            values = coefficients
        return self.R.from_dict(dict(zip(keys, values, strict=True)))

    @property
    def meanings(self) -> list[sp.Expr]:
        """The sympy meaning of each generator in the exponents' order (sin a_i, cos a_i, then
        the other symbols): :meth:`back` writes the monomial (e_1, e_2, …) as Π meaning_i^e_i."""
        return self._meanings

    def generator_scans(self) -> list[GeneratorScan]:
        """What each generator's sympy meaning is made of (in the generators' order), made once."""
        got = self.__dict__.get("_scans")
        if got is None:
            got = self.__dict__["_scans"] = [GeneratorScan.of(g) for g in self._meanings]
        return got

    def _gens_in_order(self) -> list[sp.Expr]:
        """The sympy meaning of each generator: sin a_i, cos a_i, then the other symbols."""
        return [*(sp.sin(a) for a in self.angles), *(sp.cos(a) for a in self.angles), *self.others]


@dataclass(frozen=True)
class GeneratorScan:
    """A generator's meaning (sin a, cos a, a symbol) as a tree: its ``nodes`` (atoms 1), its
    ``symbols``, its ``functions`` (name → the symbols in their arguments) and whether it holds
    a float or a long fraction (``rounded``)."""

    nodes: int
    symbols: frozenset
    functions: dict[str, frozenset]
    rounded: bool

    @classmethod
    def of(cls, e: sp.Expr) -> GeneratorScan:
        nodes, symbols, rounded = 0, set(), False
        functions: dict[str, set] = {}
        for node in sp.preorder_traversal(e):
            nodes += 1
            if node.is_Symbol:
                symbols.add(node)
            elif node.is_Float or (node.is_Rational and node.q > LONG_DENOMINATOR):
                rounded = True
            elif isinstance(node, sp.Function):
                functions.setdefault(type(node).__name__, set()).update(node.free_symbols)
        return cls(nodes, frozenset(symbols), {k: frozenset(v) for k, v in functions.items()}, rounded)


def _gmpy2() -> Any:
    """gmpy2, whose fractions sympy's QQ holds when it is installed (None: sympy's own)."""
    try:
        import gmpy2
    except ImportError:
        return None
    return gmpy2


def _unpickled_ring(angles: list[sp.Symbol], others: list[sp.Symbol], floating: bool, magnitude: float) -> TrigRing:
    ring = TrigRing(angles, others, floating)
    ring.magnitude = magnitude
    return ring
