"""``core/symbolic/simplify.py``: exact rewrites to textbook form, and the zero tests.

References, none of them the module itself: evaluation of input and output at random points to
50 digits (mpmath through ``evalf``), ``sympy.simplify(a - b) == 0`` on the small cases, the
product-to-sum formulas and the two-link arm's mass matrix written out by hand (Spong), and
hand-picked expressions that are, or are not, identically zero.
"""

from __future__ import annotations

import random

import pytest
import sympy as sp
from sympy.simplify.fu import TR8

from lagrangelab.core.symbolic.simplify import (
    collect_linear,
    common_factor,
    display,
    expand_poly,
    factor_groups,
    is_zero,
    numerically_zero,
    product_to_sum,
    scale,
    textbook,
    textbook_matrix,
    trig_expand,
)


def R(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


a, b, c, x, y = (R(n) for n in ("a", "b", "c", "x", "y"))
th, psi, q1, q2 = (R(n) for n in ("theta", "psi", "q1", "q2"))
q1d, q2d = R("q1_dot"), R("q2_dot")
m, m1, m2, I1, I2 = (R(n) for n in ("m", "m1", "m2", "I1", "I2"))
ell, l1, lc1, lc2 = (R(n) for n in ("l", "l1", "lc1", "lc2"))
MASSES = [m1, m2, I1, I2]


def equal_at_random_points(e1: sp.Expr, e2: sp.Expr, trials: int = 5, seed: int = 3) -> bool:
    """e1 = e2 at random real points, to 30 of 50 digits relative to the size of the values."""
    rng = random.Random(seed)
    syms = sorted((sp.sympify(e1).free_symbols | sp.sympify(e2).free_symbols), key=str)
    for _ in range(trials):
        point = {s: sp.Float(rng.uniform(-2.5, 2.5), 50) for s in syms}
        v1, v2 = sp.N(e1, 50, subs=point), sp.N(e2, 50, subs=point)
        if abs(v1 - v2) > sp.Float(10, 50) ** -30 * (1 + abs(v1) + abs(v2)):
            return False
    return True


def angle_multiples(expr: sp.Expr, angle: sp.Symbol) -> set[sp.Expr]:
    """The arguments of every sine and cosine of ``expr`` divided by ``angle``."""
    return {sp.expand(f.args[0] / angle) for f in expr.atoms(sp.sin, sp.cos)}


# trigonometric polynomials of the kinds rigid-body dynamics produces, with products of up to
# four sines and cosines, sums of angles, squares and parameters in front
CASES = [
    ell**2 * sp.sin(q1) ** 2 + ell**2 * sp.cos(q1) ** 2,
    sp.cos(q1) * sp.cos(q1 + q2) + sp.sin(q1) * sp.sin(q1 + q2),
    sp.sin(psi) ** 2 * sp.cos(psi) ** 2,
    sp.sin(psi) ** 3 * sp.cos(psi),
    sp.cos(th) ** 4 - sp.sin(th) ** 4,
    sp.sin(a) * sp.sin(b) * sp.sin(c),
    sp.sin(a) * sp.cos(b) * sp.sin(a + b) * sp.cos(c),
    m * (ell * sp.sin(q1) * q1d + lc2 * sp.sin(q1 + q2) * (q1d + q2d)) ** 2,
    m2 * l1 * lc2 * sp.cos(q2) * sp.sin(q1) ** 2 - I1 * sp.sin(2 * q1) * sp.cos(q1),
    (x + sp.sin(y)) ** 3 * sp.cos(y),
    sp.sin(x) * sp.cos(x) / (2 + sp.cos(x)),  # a trig product inside a non-polynomial factor
]


@pytest.mark.parametrize("expr", CASES, ids=[f"case{k}" for k in range(len(CASES))])
def test_rewrites_equal_their_input(expr: sp.Expr) -> None:
    rewrites = {
        "expand_poly": expand_poly(expr),
        "trig_expand": trig_expand(expr),
        "textbook": textbook(expr),
        "textbook by masses": textbook(expr, [m, m1, m2, I1, I2]),
        "display": display(trig_expand(expr), [m, m1, m2, I1, I2]),
    }
    for name, out in rewrites.items():
        assert equal_at_random_points(out, expr), f"{name}({expr}) = {out}"


@pytest.mark.parametrize("expr", CASES[:7], ids=[f"case{k}" for k in range(7)])
def test_small_rewrites_are_identities_for_sympy_simplify(expr: sp.Expr) -> None:
    assert sp.simplify(trig_expand(expr) - expr) == 0
    assert sp.simplify(textbook(expr, [m]) - expr) == 0


def test_product_to_sum_is_the_textbook_formula_for_three_sines() -> None:
    """sin a sin b sin c = ¼[sin(a+b−c) + sin(b+c−a) + sin(c+a−b) − sin(a+b+c)]."""
    hand = (sp.sin(a + b - c) + sp.sin(b + c - a) + sp.sin(c + a - b) - sp.sin(a + b + c)) / 4
    product = sp.sin(a) * sp.sin(b) * sp.sin(c)
    assert sp.expand(trig_expand(product) - hand) == 0
    assert sp.expand(product_to_sum(product) - hand) == 0
    assert sp.expand(product_to_sum(product) - sp.expand(TR8(product))) == 0  # sympy's own


def test_sin2_cos2_has_only_multiples_of_the_angle() -> None:
    """sin²ψ cos²ψ = 1/8 − cos(4ψ)/8; the product-to-sum once gave terms in sin(ψ − 1)."""
    out = trig_expand(sp.sin(psi) ** 2 * sp.cos(psi) ** 2)
    assert sp.expand(out - (sp.Rational(1, 8) - sp.cos(4 * psi) / 8)) == 0
    s, co = sp.sin(psi), sp.cos(psi)
    for expr in (s**2 * co**2, s**3 * co, co**5, s**4):
        for f in (trig_expand, textbook):
            result = f(expr)
            multiples = angle_multiples(result, psi)
            assert all(k.is_Integer for k in multiples), f"{f.__name__}({expr}) = {result}"
            assert equal_at_random_points(result, expr)


def _two_link_mass_matrix() -> sp.Matrix:
    """M = Σ m_i J_iᵀ J_i + I_i ω-Jacobians, from the centres of mass, by sympy's own jacobian."""
    q = [q1, q2]
    r1 = sp.Matrix([lc1 * sp.cos(q1), lc1 * sp.sin(q1)])
    r2 = sp.Matrix([l1 * sp.cos(q1) + lc2 * sp.cos(q1 + q2),
                    l1 * sp.sin(q1) + lc2 * sp.sin(q1 + q2)])
    J1, J2 = r1.jacobian(q), r2.jacobian(q)
    w1, w2 = sp.Matrix([[1, 0]]), sp.Matrix([[1, 1]])
    return (m1 * J1.T * J1 + m2 * J2.T * J2 + I1 * w1.T * w1 + I2 * w2.T * w2).applyfunc(sp.expand)


def test_two_link_mass_matrix_reads_like_spong() -> None:
    raw = _two_link_mass_matrix()
    assert raw[0, 0].has(sp.sin(q1))  # the raw form still carries q1
    M = textbook_matrix(raw, MASSES)
    assert M[0, 0] == I1 + I2 + m1 * lc1**2 + m2 * (l1**2 + 2 * l1 * lc2 * sp.cos(q2) + lc2**2)
    assert M[0, 1] == M[1, 0] == I2 + m2 * (l1 * lc2 * sp.cos(q2) + lc2**2)
    assert M[1, 1] == I2 + m2 * lc2**2
    for i in range(2):
        for j in range(2):
            assert sp.simplify(M[i, j] - raw[i, j]) == 0


def test_two_link_coriolis_entries_factor_like_spong() -> None:
    """C from the Christoffel symbols of the raw M; Spong: h = −m2 l1 lc2 sin q2,
    C = [[h q̇2, h (q̇1 + q̇2)], [−h q̇1, 0]]."""
    M, q, qd = _two_link_mass_matrix(), [q1, q2], [q1d, q2d]
    half = sp.Rational(1, 2)

    def christoffel(i: int, j: int, k: int) -> sp.Expr:
        return half * (sp.diff(M[k, j], q[i]) + sp.diff(M[k, i], q[j]) - sp.diff(M[i, j], q[k]))

    C = sp.Matrix(2, 2, lambda k, j: sum(christoffel(i, j, k) * qd[i] for i in range(2)))
    keep = set(MASSES) | {l1, lc1, lc2}
    out = C.applyfunc(lambda e: factor_groups(textbook(e, MASSES), keep))
    h = -m2 * l1 * lc2 * sp.sin(q2)
    assert out[0, 0] == h * q2d
    assert out[0, 1] == h * (q1d + q2d)
    assert out[1, 0] == -h * q1d
    assert out[1, 1] == 0
    # a sum of parameters only stays unfactored
    params_only = m2 * (l1 * lc2 * sp.cos(q2) + lc2**2)
    assert factor_groups(params_only, keep) == params_only


def test_double_angles_go_back_to_powers_inside_mass_groups() -> None:
    half = sp.Rational(1, 2)
    ml2 = m * ell**2
    assert display(sp.expand(ml2 * (half - sp.cos(2 * th) / 2)), [m]) == ml2 * sp.sin(th) ** 2
    assert display(sp.expand(ml2 * (half + sp.cos(2 * th) / 2)), [m]) == ml2 * sp.cos(th) ** 2
    # product-to-sum turns the square into a double angle on the way; the textbook form does not
    assert textbook(m * ell**2 * sp.sin(th) ** 2, [m]) == m * ell**2 * sp.sin(th) ** 2
    two = textbook(m1 * l1**2 * sp.sin(q1) ** 2 + m2 * lc2**2 * sp.cos(q1) ** 2, [m1, m2])
    assert two == m1 * l1**2 * sp.sin(q1) ** 2 + m2 * lc2**2 * sp.cos(q1) ** 2
    assert textbook(ell**2 * sp.sin(q1) ** 2 + ell**2 * sp.cos(q1) ** 2) == ell**2


def test_collect_linear_groups_by_the_one_mass_of_each_term() -> None:
    expr = m2 * l1**2 + 2 * m2 * l1 * lc2 * sp.cos(q2) + m1 * lc1**2 + m1 * m2 * x + m2**2 * y
    out = collect_linear(expr, [m1, m2])
    assert out == m2 * (l1**2 + 2 * l1 * lc2 * sp.cos(q2)) + m1 * lc1**2 + m1 * m2 * x + m2**2 * y
    assert sp.expand(out - expr) == 0


def test_scale_distributes_without_expanding() -> None:
    expr = sp.expand(ell * sp.sin(q1) + x * y)
    out = scale(expr, 2 * m)
    assert out.is_Add and set(out.args) == {2 * m * ell * sp.sin(q1), 2 * m * x * y}
    assert scale(expr, 0) == 0 and scale(sp.Integer(0), m) == 0


ZEROS = [
    sp.sin(x) ** 2 + sp.cos(x) ** 2 - 1,
    sp.cos(a + b) - (sp.cos(a) * sp.cos(b) - sp.sin(a) * sp.sin(b)),
    sp.sin(2 * x) - 2 * sp.sin(x) * sp.cos(x),
    (x + 1) ** 3 - x**3 - 3 * x**2 - 3 * x - 1,
    sp.tan(x) * sp.cos(x) - sp.sin(x),
    sp.exp(2 * x) - sp.exp(x) ** 2,
    sp.sin(psi) ** 2 * sp.cos(psi) ** 2 - sp.sin(2 * psi) ** 2 / 4,
]

NONZEROS = [
    sp.sin(x) ** 2 - sp.sin(x**2),
    sp.sin(x) - (x - x**3 / 6 + x**5 / 120 - x**7 / 5040),  # a Taylor polynomial: close, not equal
    x / sp.Integer(10) ** 20,  # merely tiny
    x - x * (1 + sp.Integer(10) ** -30),
    sp.cos(a + b) - (sp.cos(a) * sp.cos(b) + sp.sin(a) * sp.sin(b)),  # the wrong sign
    sp.sin(psi) ** 2 * sp.cos(psi) ** 2 - sp.sin(psi - 1) / 8,
    sp.sqrt(x**2) - x,  # |x| − x: zero only for x ≥ 0
]


@pytest.mark.parametrize("expr", ZEROS, ids=[f"zero{k}" for k in range(len(ZEROS))])
def test_identities_are_zero(expr: sp.Expr) -> None:
    assert sp.simplify(expr) == 0  # the reference says so too
    assert is_zero(expr)
    assert is_zero(expr, allow_numeric=False)
    assert numerically_zero(expr)


@pytest.mark.parametrize("expr", NONZEROS, ids=[f"nonzero{k}" for k in range(len(NONZEROS))])
def test_non_identities_are_not_zero(expr: sp.Expr) -> None:
    assert sp.simplify(expr) != 0
    assert not is_zero(expr)
    assert not numerically_zero(expr)


def test_the_two_link_mass_matrix_difference_is_zero_and_a_wrong_entry_is_not() -> None:
    raw = _two_link_mass_matrix()
    spong = I1 + I2 + m1 * lc1**2 + m2 * (l1**2 + 2 * l1 * lc2 * sp.cos(q2) + lc2**2)
    assert is_zero(raw[0, 0] - spong)
    assert not is_zero(raw[0, 0] - spong.subs(sp.cos(q2), sp.cos(q2) ** 2))
    assert not is_zero(raw[0, 0] - spong - m2 * l1 * lc2 * sp.cos(q2) / 1000)


def test_positive_symbols_are_sampled_positive() -> None:
    p = sp.Symbol("p", positive=True)
    assert is_zero(sp.sqrt(p**2) - p)
    assert numerically_zero(sp.sqrt(p**2) - p)


@pytest.mark.parametrize("expr, content", [
    (2 * x**2 * sp.sin(q1) + 4 * x * sp.sin(q1) ** 2, 2 * x * sp.sin(q1)),
    (-2 * x * sp.sin(q1) / 3 - 4 * y * sp.sin(q1), -2 * sp.sin(q1)),
    (3 * x**2 * y / 2 + 9 * x * y**2 / 4, sp.Rational(3, 4) * x * y),
    (x * sp.sin(2 * q1 + 2 * q2) + y * sp.sin(2 * q1 + 2 * q2), sp.sin(2 * q1 + 2 * q2)),
])
def test_common_factor_is_factor_terms_at_the_top_of_a_sum(expr, content) -> None:
    """The content of a flat sum as ``factor_terms`` finds it, but a function's argument is left
    as it is (``sin(2*q1 + 2*q2)``, not ``sin(2*(q1 + q2))``, which reparses as another tree)."""
    c, primitive = common_factor(expr)
    assert c == content and sp.expand(c * primitive - expr) == 0
    if not c.has(sp.sin):
        assert sp.factor_terms(expr).as_independent(sp.Add, as_Add=False)[0] == c
    assert not any(a.is_Mul for f in (c * primitive).atoms(sp.sin) for a in f.args)
