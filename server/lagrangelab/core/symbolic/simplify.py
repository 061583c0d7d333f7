"""Fast simplification to textbook form, and exact zero tests.

Blanket ``simplify``/``trigsimp`` take minutes on a 5-link arm. The expressions of rigid-body
dynamics are polynomials in sines and cosines of sums of coordinates, for which product-to-sum
(:func:`product_to_sum`, a hand-written pairwise rule about 10× faster than sympy's ``fu.TR8``,
which remains the fallback) followed by ``expand`` is exact and fast:
``cos q1 cos(q1+q2) + sin q1 sin(q1+q2)`` becomes ``cos q2``. Squares turn into double angles on
the way (``sin²q = (1 − cos 2q)/2``); entries that keep a double angle are turned back to powers
by direct substitution when that is shorter (``_simplify_angles``). Last, terms are collected by the masses so that the two-link arm reads
``I1 + I2 + m1*lc1**2 + m2*(l1**2 + 2*l1*lc2*cos(q2) + lc2**2)``.

>>> import sympy as sp
>>> q1, q2, l = sp.symbols("q1 q2 l", real=True)
>>> textbook(l**2*sp.sin(q1)**2 + l**2*sp.cos(q1)**2)
l**2
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import random
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

import sympy as sp
from sympy.simplify.fu import TR8

from lagrangelab.core.symbolic.content import rational_content
from lagrangelab.core.symbolic.trig_ring import polynomial_form

__all__ = ["trig_basis", "polynomial_basis_active", "polynomial_basis", "textbook", "textbook_matrix", "is_zero", "trig_expand", "collect_linear", "numerically_zero", "scale", "display", "product_to_sum", "expand_poly", "tidy", "factor_groups", "common_factor", "rational_content"]


def _has_multiple_angles(expr: sp.Expr) -> bool:
    return any(_rational_multiple(f.args[0]) for f in expr.atoms(sp.sin, sp.cos))


@functools.lru_cache(maxsize=4096)
def _rational_multiple(arg: sp.Expr) -> bool:
    """Whether a term of the expanded ``arg`` has a coefficient other than ±1 (2 q1, q1/2),
    once per argument (a derivation's entries share a few dozen)."""
    for term in sp.Add.make_args(sp.expand(arg)):
        coeff, _ = term.as_coeff_Mul()
        if coeff.is_Rational and abs(coeff) != 1:
            return True
    return False


def _needs_product_to_sum(expr: sp.Expr) -> bool:
    """True when some term multiplies two or more sines/cosines (or raises one to a power)."""
    for term in sp.Add.make_args(expr):
        count = 0
        for factor in sp.Mul.make_args(term):
            base, exp = factor.as_base_exp()
            if isinstance(base, (sp.sin, sp.cos)):
                count += int(exp) if exp.is_Integer and exp > 0 else 2
            elif factor.has(sp.sin, sp.cos) and not isinstance(factor, (sp.sin, sp.cos)):
                return True
        if count >= 2:
            return True
    return False


def _reduce_pair(f1: sp.Expr, f2: sp.Expr) -> list[tuple[sp.Expr, sp.Expr]]:
    """Product-to-sum for two sines/cosines: a list of (coefficient, function) pairs.

    sin a sin b = ½cos(a−b) − ½cos(a+b), cos a cos b = ½cos(a−b) + ½cos(a+b),
    sin a cos b = ½sin(a+b) + ½sin(a−b).
    """
    a, b = f1.args[0], f2.args[0]
    half = sp.Rational(1, 2)
    if isinstance(f1, sp.sin) and isinstance(f2, sp.sin):
        return [(half, sp.cos(a - b)), (-half, sp.cos(a + b))]
    if isinstance(f1, sp.cos) and isinstance(f2, sp.cos):
        return [(half, sp.cos(a - b)), (half, sp.cos(a + b))]
    if isinstance(f1, sp.cos):
        a, b = b, a
    return [(half, sp.sin(a + b)), (half, sp.sin(a - b))]


def _product_to_sum_term(term: sp.Expr) -> sp.Expr:
    coeff = []
    trig: list[sp.Expr] = []
    for factor in sp.Mul.make_args(term):
        base, exp = factor.as_base_exp()
        if isinstance(base, (sp.sin, sp.cos)) and exp.is_Integer and exp > 0:
            trig.extend([base] * int(exp))
        else:
            coeff.append(factor)
    if len(trig) < 2:
        return term
    # Reduce the product left to right; each partial result is a list of (c, f) with one
    # function f (or 1), so the work stays linear in the number of factors.
    partial: list[tuple[sp.Expr, sp.Expr]] = [(sp.Integer(1), trig[0])]
    for f in trig[1:]:
        nxt: list[tuple[sp.Expr, sp.Expr]] = []
        for c, g in partial:
            if g == 1 or g.is_Number:
                nxt.append((c * g, f))
                continue
            for c2, h in _reduce_pair(g, f):
                # sin(−x) evaluates to −sin(x): keep the sign in the coefficient
                k, h = h.as_coeff_Mul()
                nxt.append((c * c2 * k, h))
        partial = nxt
    rest = sp.Mul(*coeff)
    return sp.Add(*[rest * c * f for c, f in partial])


def product_to_sum(expr: sp.Expr) -> sp.Expr:
    """Rewrite every product of sines and cosines in an expanded sum as a sum (exact).

    The same result as ``expand(fu.TR8(expr))`` for polynomials in sin/cos, an order of
    magnitude faster on the Jacobian products of a robot arm.
    """
    return sp.Add(*[_product_to_sum_term(t) for t in sp.Add.make_args(expr)])


def expand_poly(expr: sp.Expr) -> sp.Expr:
    """``expand`` restricted to products and integer powers of sums (the only hints that
    matter for the polynomial expressions of rigid-body dynamics; the others cost time)."""
    return sp.expand(expr, power_exp=False, power_base=False, log=False, basic=False)


#: the canonical basis of the trigonometric polynomials in this context: "fourier" (product to
#: sum, cos(q1 + q2): the textbook form of planar chains) or "polynomial" (sin q_i, cos q_i as
#: ring generators, :mod:`.trig_ring`: spatial arms, where product-to-sum is exponential)
_BASIS: contextvars.ContextVar[str] = contextvars.ContextVar("trig_basis", default="fourier")


@contextlib.contextmanager
def trig_basis(basis: str) -> Iterator[None]:
    """Use ``basis`` ("fourier" or "polynomial") for :func:`trig_expand` inside the block."""
    token = _BASIS.set(basis)
    try:
        yield
    finally:
        _BASIS.reset(token)


#: from this many joint angles on, a model whose sines and cosines are all of single angles is
#: derived in the polynomial basis (at four, product-to-sum still took 2 s for a spatial arm and
#: gives the readable cos(q2 + q3); at five, 70 s)
POLYNOMIAL_BASIS_MIN_ANGLES = 5


def polynomial_basis(exprs: Iterable[sp.Expr]) -> bool:
    """True when every sine and cosine in ``exprs`` is of a single symbol and there are at least
    :data:`POLYNOMIAL_BASIS_MIN_ANGLES` such angles (the structure of a spatial arm's kinematics)."""
    angles: set[sp.Symbol] = set()
    for e in exprs:
        for f in sp.sympify(e).atoms(sp.sin, sp.cos):
            if not f.args[0].is_Symbol:
                return False
            angles.add(f.args[0])
    return len(angles) >= POLYNOMIAL_BASIS_MIN_ANGLES


def polynomial_basis_active() -> bool:
    """Whether :func:`trig_expand` computes in the polynomial basis here (:func:`trig_basis`)."""
    return _BASIS.get() == "polynomial"


def trig_expand(expr: sp.Expr) -> sp.Expr:
    """A canonical sum of terms, exact for trig polynomials: product-to-sum then expand (the
    Fourier basis), or the reduced polynomial in sin q_i, cos q_i (see :func:`trig_basis`)."""
    if _BASIS.get() == "polynomial":
        out = polynomial_form(sp.sympify(expr))
        if out is not None:
            return out
    expr = expand_poly(expr)
    if expr.has(sp.sin, sp.cos) and _needs_product_to_sum(expr):
        expr = product_to_sum(expr)
        if _needs_product_to_sum(expr):  # e.g. products inside non-polynomial factors
            expr = sp.expand(TR8(expr))
    return expr


def collect_linear(expr: sp.Expr, symbols: Sequence[sp.Symbol]) -> sp.Expr:
    """Group the terms of an expanded sum by the one symbol of ``symbols`` they are linear in.

    A fast, exact special case of ``sympy.collect`` for rigid-body dynamics, where almost every
    term carries exactly one mass or inertia to the first power:
    ``m2*l1**2 + 2*m2*l1*lc2*cos(q2)`` → ``m2*(l1**2 + 2*l1*lc2*cos(q2))``. Terms with none
    or several such symbols stay as they are. A group of a single term is left unfactored.
    """
    targets = set(symbols)
    groups: dict[sp.Symbol, list[sp.Expr]] = {}
    rest: list[sp.Expr] = []
    for term in sp.Add.make_args(expr):
        factors = sp.Mul.make_args(term)
        hits = [f for f in factors if f in targets]
        powered = [f for f in factors if f.is_Pow and f.base in targets]
        if len(hits) == 1 and not powered:
            sym = hits[0]
            groups.setdefault(sym, []).append(_without(term, factors, sym))
        else:
            rest.append(term)
    out = list(rest)
    for sym, terms in groups.items():
        if len(terms) == 1:
            out.append(sym * terms[0])
        else:
            out.append(sym * sp.Add(*terms))
    return sp.Add(*out)


def _without(term: sp.Expr, factors: tuple[sp.Expr, ...], sym: sp.Symbol) -> sp.Expr:
    """``term / sym`` for a product holding ``sym`` once as a factor: the other factors as they
    stand, already in canonical order (dividing flattens the product again and, with a float
    coefficient, derives the new product's assumptions: most of a floating-point derivation's
    display forms). A number times a sum is left to sympy (it distributes)."""
    rest = [f for f in factors if f != sym]
    if (len(rest) == 2 and rest[0].is_Number and rest[1].is_Add) or not term.is_Mul:
        return term / sym
    if not rest:
        return sp.S.One
    return rest[0] if len(rest) == 1 else sp.Mul._from_args(rest, True)


def textbook(expr: sp.Expr, collect_by: Sequence[sp.Symbol] = ()) -> sp.Expr:
    """Simplify ``expr`` to a compact, readable form (exactly equal to it).

    Steps: :func:`trig_expand` (product-to-sum only where a term multiplies sines and cosines,
    then expand); then :func:`display`: double angles back to powers when that is shorter, and
    the terms grouped by the masses (:func:`collect_linear`).
    """
    expr = sp.sympify(expr)
    if expr.is_Number or expr.is_Symbol:
        return expr
    return display(trig_expand(expr), collect_by)


def scale(expr: sp.Expr, factor: sp.Expr) -> sp.Expr:
    """factor · expr distributed over the terms of an expanded sum (stays expanded, no ``expand``)."""
    if expr == 0 or factor == 0:
        return sp.Integer(0)
    return sp.Add(*[t * factor for t in sp.Add.make_args(expr)])


def _half_angle(arg: sp.Expr) -> sp.Expr | None:
    """a when ``arg`` is 2a (every term's coefficient even), else None."""
    terms = sp.Add.make_args(sp.expand(arg))
    out = []
    for term in terms:
        coeff, rest = term.as_coeff_Mul()
        if not (coeff.is_Integer and coeff % 2 == 0):
            return None
        out.append(coeff / 2 * rest)
    return sp.Add(*out)


#: the largest sum whose double angles :func:`_simplify_angles` tries to read back as powers
#: (every built-in model's groups have at most 16 terms)
ANGLE_FORMS_MAX_TERMS = 40


def _simplify_angles(expr: sp.Expr) -> sp.Expr:
    """Turn double angles back into powers when that is shorter.

    Tries cos 2a → 1 − 2 sin²a and cos 2a → 2 cos²a − 1 (with sin 2a → 2 sin a cos a in both),
    expands, and keeps the shortest of the three forms: a cheap, exact stand-in for ``trigsimp``
    on the outputs of product-to-sum. A sum of more than :data:`ANGLE_FORMS_MAX_TERMS` terms is
    left in the Fourier basis: the comparison costs seconds there, and no one reads such a sum
    term by term (the pages show it collapsed, with its size).
    """
    if not expr.has(sp.sin, sp.cos) or len(sp.Add.make_args(expr)) > ANGLE_FORMS_MAX_TERMS:
        return expr
    to_sin, to_cos = {}, {}
    for f in expr.atoms(sp.sin, sp.cos):
        a = _half_angle(f.args[0])
        if a is None:
            continue
        if isinstance(f, sp.sin):
            to_sin[f] = to_cos[f] = 2 * sp.sin(a) * sp.cos(a)
        else:
            to_sin[f] = 1 - 2 * sp.sin(a) ** 2
            to_cos[f] = 2 * sp.cos(a) ** 2 - 1
    if not to_sin:
        return expr
    best, best_ops = expr, sp.count_ops(expr)
    for sub in (to_sin, to_cos):
        candidate = expand_poly(expr.xreplace(sub))
        ops = sp.count_ops(candidate)
        if ops < best_ops:
            best, best_ops = candidate, ops
    return best


def display(expr: sp.Expr, collect_by: Sequence[sp.Symbol] = ()) -> sp.Expr:
    """The readable form of an already expanded, product-to-sum'ed expression.

    Terms are grouped by the masses (and inertias); inside each group, double angles left by
    product-to-sum go back to powers when that is shorter (``m*l**2*(1/2 − cos(2θ)/2)`` →
    ``m*l**2*sin(θ)**2``, ``C*(1/2 + cos(2θ)/2)`` → ``C*cos(θ)**2``).
    """
    if not (collect_by and expr.is_Add):
        return _simplify_angles(expr)
    out = collect_linear(expr, collect_by)
    if not _has_multiple_angles(out):
        return out
    parts, loose = [], []
    for term in sp.Add.make_args(out):
        coeff, rest = term.as_independent(sp.sin, sp.cos, as_Add=False)
        if rest.is_Add:
            parts.append(coeff * _simplify_angles(rest))
        else:
            loose.append(term)
    if loose:
        rest = _simplify_angles(sp.Add(*loose))
        # Keep one angle convention in the whole entry: once the groups read in powers of
        # sin a, cos a, a lone sin 2a reads as 2 sin a cos a.
        done = sp.Add(*parts)
        powered = {b.args[0] for b in done.atoms(sp.Pow) if isinstance(b.base, (sp.sin, sp.cos)) for b in [b.base]}
        sub = {}
        for f in rest.atoms(sp.sin):
            a = _half_angle(f.args[0])
            if a is not None and a in powered:
                sub[f] = 2 * sp.sin(a) * sp.cos(a)
        parts.append(expand_poly(rest.xreplace(sub)) if sub else rest)
    return sp.Add(*parts)


def factor_groups(expr: sp.Expr, keep: set[sp.Symbol]) -> sp.Expr:
    """Pull a common factor out of each mass group when it involves the state.

    ``m2*(-l1*lc2*q1_dot*sin(q2) - l1*lc2*q2_dot*sin(q2))`` → ``-l1*lc2*m2*(q1_dot + q2_dot)*sin(q2)``
    (the textbook Coriolis entry). A factor made of parameters only (``keep``) is left inside,
    so mass-matrix-like sums such as ``m2*(l1*lc2*cos(q2) + lc2**2)`` stay as they are.
    """
    parts, changed = [], False
    for term in sp.Add.make_args(expr):
        # only a product with a sum among its factors can be a group (rest an Add below): the
        # terms of a flat expanded sum (a numeric model's entries, thousands of terms) are kept
        # as they are without splitting each one
        if term.is_Mul and any(a.is_Add for a in term.args):
            coeff, rest = term.as_independent(*[s for s in term.free_symbols if s not in keep], as_Add=False)
            if rest.is_Add:
                content, primitive = common_factor(rest)
                if content.free_symbols - keep:
                    term, changed = coeff * content * primitive, True
        parts.append(term)
    return sp.Add(*parts) if changed else expr


def common_factor(expr: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """``expr`` = content · primitive for a flat sum: the content is the terms' common number
    (:func:`rational_content`) times every factor all terms share, to its lowest power.

    What ``factor_terms`` does at the top of a sum (``2*x**2*sin(s) + 4*x*sin(s)**2`` →
    ``2*x*sin(s)``, ``x + 2*sin(s)``), without rewriting the arguments of functions (no
    ``sin(2*(a + b))``, which would not read back as the same tree).
    """
    terms = sp.Add.make_args(expr)
    coeffs, powers = [], []
    for t in terms:
        c, rest = t.as_coeff_Mul()
        coeffs.append(c)
        exps: dict[sp.Expr, int] = {}
        for f in sp.Mul.make_args(rest):
            b, e = f.as_base_exp()
            if not (e.is_Integer and e > 0):
                b, e = f, sp.Integer(1)
            exps[b] = exps.get(b, 0) + int(e)
        powers.append(exps)
    shared = set(powers[0]).intersection(*powers[1:]) if powers else set()
    low = {b: min(p[b] for p in powers) for b in shared if b != 1}
    number = rational_content(coeffs)
    content = number * sp.Mul(*[b ** e for b, e in low.items()])
    primitive = sp.Add(*[(c / number) * sp.Mul(*[b ** (e - low.get(b, 0)) for b, e in p.items()]) for c, p in zip(coeffs, powers)])
    return content, primitive


def textbook_matrix(mat: sp.Matrix, collect_by: Sequence[sp.Symbol] = ()) -> sp.Matrix:
    """:func:`textbook` applied entrywise (a symmetric matrix is simplified once per pair)."""
    rows, cols = mat.shape
    out = sp.zeros(rows, cols)
    symmetric = rows == cols and all(
        sp.expand(mat[i, j] - mat[j, i]) == 0 for i in range(rows) for j in range(i + 1, cols)
    )
    for i in range(rows):
        for j in range(cols):
            if symmetric and j < i:
                out[i, j] = out[j, i]
            else:
                out[i, j] = textbook(mat[i, j], collect_by)
    return out


def _random_point(symbols: Iterable[sp.Symbol], rng: random.Random) -> dict[sp.Symbol, sp.Float]:
    point = {}
    for s in symbols:
        value = rng.uniform(0.3, 1.7) * rng.choice([1, 1, -1]) if not s.is_positive else rng.uniform(0.3, 1.7)
        point[s] = sp.Float(value, 40)
    return point


def numerically_zero(expr: sp.Expr, trials: int = 6, seed: int = 7, rel_tol: float = 1e-24) -> bool:
    """True when ``expr`` vanishes at ``trials`` random points, to 40 significant digits.

    The test is relative to the size of the terms: a sum that cancels to 1e-24 of the
    magnitude of its terms is taken as zero, so an expression that is merely tiny (a stray
    ``10**-20``) is not.
    """
    rng = random.Random(seed)
    syms = sorted(expr.free_symbols, key=str)
    terms = sp.Add.make_args(expr)
    for _ in range(trials):
        point = _random_point(syms, rng)
        try:
            values = [sp.N(t.xreplace(point), 40) for t in terms]
        except (TypeError, ValueError, ZeroDivisionError):
            return False
        if any(v.has(sp.zoo, sp.nan, sp.oo) for v in values):
            return False
        try:
            total = abs(complex(sp.Add(*values)))
            scale = sum(abs(complex(v)) for v in values)
        except TypeError:
            return False
        if total > rel_tol * max(scale, 1e-300):
            return False
    return True


def is_zero(expr: sp.Expr, allow_numeric: bool = True) -> bool:
    """Decide ``expr ≡ 0`` identically.

    Exact first (``expand``, product-to-sum, then ``simplify`` for small expressions); when the
    symbolic tests cannot close it, a numeric identity test at random points to 40 digits, relative to the size of the terms (the
    Schwartz-Zippel argument: a non-zero analytic expression vanishes at random points with
    probability zero). A definite non-zero at any random point is a definite no.
    """
    expr = sp.sympify(expr)
    if expr == 0:
        return True
    expanded = sp.expand(expr)
    if expanded == 0:
        return True
    if not numerically_zero(expanded, trials=3):
        return False
    if trig_expand(expanded) == 0:
        return True
    if sp.count_ops(expanded) < 300:
        try:
            if sp.simplify(expanded) == 0:
                return True
        except (TypeError, ValueError, RecursionError):
            pass
    return allow_numeric and numerically_zero(expanded, trials=8, seed=11)


def tidy(e: Any, collect_by: Sequence[sp.Expr] = ()) -> sp.Expr:
    """Exact simplification of small trigonometric polynomials (the speed forms, the mobile
    robot's body frame): expand, product-to-sum (sympy's ``fu.TR8``), back to powers by
    ``trigsimp`` when multiple angles remain and that is shorter, then collect by
    ``collect_by`` (the masses) when that is shorter.

    >>> psi, m = sp.symbols("psi m")
    >>> tidy(m*sp.cos(psi)**2 + m*sp.sin(psi)**2)
    m
    """
    out = sp.expand(sp.sympify(e))
    if out.has(sp.sin, sp.cos):
        out = sp.expand(TR8(out))
        if any(_multiple_angle(f.args[0]) for f in out.atoms(sp.sin, sp.cos)):
            candidate = sp.trigsimp(out)
            if sp.count_ops(candidate) <= sp.count_ops(out):
                out = candidate
    present = [c for c in collect_by if out.has(c)]
    if present and out.is_Add:
        collected = sp.collect(out, present)
        if sp.count_ops(collected) <= sp.count_ops(out):
            out = collected
    return out


def _multiple_angle(arg: sp.Expr) -> bool:
    return any(abs(t.as_coeff_Mul()[0]) != 1 for t in sp.Add.make_args(sp.expand(arg)))
