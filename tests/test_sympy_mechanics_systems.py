"""The systems of sympy's mechanics tests the model format expresses, against sympy (issue 23).

Each fixture of ``fixtures/sympy_mechanics/`` named in ``sympy_mechanics_systems.BUILDERS`` is
derived by the engine and compared with sympy's own equations built the way sympy's test builds
them: the engine's residual r = equation − rhs (linear in q̈) gives M = ∂r/∂q̈ and F = −r(q̈ = 0),
compared with the method's ``mass_matrix`` and ``forcing`` at 3 random states (q, q̇, the inputs
and the parameters rationals k/1000, evaluated in 45-digit floats) to 1e-12 relative. For the
holonomic disc on an incline, the Cartesian pendulum and the four-bar linkage, q̈ solved from
r = 0 and the constraints' second derivatives, against ``LagrangesMethod.rhs()`` or
``KanesMethod``'s dependent-speed M u̇ = F. A system in Kane's speeds (the spherical pendulum):
M_ν and −(C_ν ν + g_ν) against ``KanesMethod``. test_linearize's rolling disc (speeds, a holonomic
height and two no-slip rows): the reduced η̇ against ``KanesMethod``'s dependent speeds. Then every
one of them over HTTP, cold, on a default server (30 s limit). The rolling discs of test_kane and
test_kane5 are in ``test_rolling_disc.py``.
"""

from __future__ import annotations

import json
import random
from functools import cache
from pathlib import Path

import httpx
import pytest
import sympy as sp

from dependent_speeds import eta_dot_disagreement, relative
from lagrangelab.core.model.model import load_model
from lagrangelab.core.symbolic.derivation import derive_equations
from mechanics_reference import R
from sympy_mechanics_systems import BUILDERS, linearize_rolling_disc

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "sympy_mechanics"


def model_data(name: str) -> dict:
    return json.loads((FIXTURES / f"{name}.json").read_text())


@cache
def derived(name: str):
    return derive_equations(load_model(model_data(name)))


def _residual(d, reference_symbols: set) -> sp.Matrix:
    """equation − rhs per coordinate; inputs sympy's system does not have (the default τ) are 0."""
    zero = {s: 0 for s in d.model.inputs if s not in reference_symbols}
    return sp.Matrix([e - r for e, r in zip(d.equations, d.equations_rhs)]).xreplace(zero)


def _random_state(symbols, rng: random.Random) -> dict:
    """Random rationals k/1000 (|k| ≤ 1900, k ≠ 0), as 45-digit floats: the trees evaluate as they
    are substituted (evalf of a rational state on sympy's unsimplified 7000-operation forcing took
    100 s, its precision loop re-evaluating every cancelling sum)."""
    return {s: sp.Float(sp.Rational(rng.randint(-1900, 1900) or 1, 1000), 45) for s in symbols}


CONSTRAINED = ["disc_on_incline", "nonminimal_pendulum", "four_bar_linkage"]
IN_SPEEDS = ["spherical_pendulum"]
UNCONSTRAINED = [n for n in BUILDERS if n not in CONSTRAINED + IN_SPEEDS]
#: every fixture of this file (the rolling discs of test_rolling_disc.py aside)
ALL = [*BUILDERS, "linearize_rolling_disc"]


def _worst(pairs, seed: int) -> float:
    """The largest relative disagreement of each (ours, sympy's) matrix pair at 3 random states."""
    free = sorted(set().union(*(a.free_symbols | b.free_symbols for a, b in pairs)), key=str)
    rng, worst = random.Random(seed), 0.0
    for _ in range(3):
        state = _random_state(free, rng)
        worst = max(worst, *(relative(a.xreplace(state).evalf(45), b.xreplace(state).evalf(45)) for a, b in pairs))
    return worst


def _in_coordinates(d, name: str) -> float:
    """M = ∂r/∂q̈ and F = −r(q̈ = 0) against the method's mass_matrix and forcing."""
    M_ref, F_ref = BUILDERS[name]()
    r = _residual(d, M_ref.free_symbols | F_ref.free_symbols)
    qdd = [R(f"{q}_ddot") for q in d.model.coordinate_names]
    return _worst([(r.jacobian(qdd), M_ref), (-r.xreplace({s: 0 for s in qdd}), F_ref)], 23)


def _constrained(d, name: str) -> float:
    """q̈ from r(q̈, λ) = 0 and A q̈ + (∂(A q̇)/∂q) q̇ = 0 against ``LagrangesMethod.rhs()``'s
    accelerations, or KanesMethod's M u̇ = F solved (its rows the constraints' derivatives and the
    dynamic rows), at random states: both the same linear system, so off the constraint too."""
    M_ref, F_ref = BUILDERS[name]()
    names = d.model.coordinate_names
    q, qd, qdd = [R(n) for n in names], sp.Matrix([R(f"{n}_dot") for n in names]), [R(f"{n}_ddot") for n in names]
    A = d.constraint_matrix
    rows = sp.Matrix([*_residual(d, set()), *(A * sp.Matrix(qdd) + (A * qd).jacobian(q) * qd)])
    free = sorted((rows.free_symbols | F_ref.free_symbols) - set(qdd) - set(d.multipliers), key=str)
    rng, worst = random.Random(5), 0.0
    for _ in range(3):
        state = _random_state(free, rng)
        K, b = sp.linear_eq_to_matrix(list(rows.xreplace(state).evalf(45)), [*qdd, *d.multipliers])
        ours = K.LUsolve(b)[: len(qdd), 0]
        ref = F_ref.xreplace(state).evalf(45) if M_ref is None else \
            M_ref.xreplace(state).evalf(45).LUsolve(F_ref.xreplace(state).evalf(45))
        worst = max(worst, relative(ours, ref))
    return worst


def _in_speeds(d, name: str) -> float:
    """M_ν and −(C_ν ν + g_ν) (the speed inputs 0) against KanesMethod's in the same speeds."""
    r = d.extensions["speeds"]
    M_ref, F_ref = BUILDERS[name]()
    return _worst([(r.mass_matrix, M_ref), (-(r.coriolis_matrix * sp.Matrix(r.nu) + r.gravity_vector), F_ref)], 7)


def _kane_dependent_speeds(d, name: str) -> float:
    """The engine's reduced η̇ (Kane's choice of dependent speeds, u4..u6 here as in sympy) against
    KanesMethod's u̇_ind = (M⁻¹ F)[:3] at random states on the configuration constraint (q6 = −r cos q2),
    the dependent speeds u_dep = A_rs u_ind."""
    M_ref, F_ref, Ars = linearize_rolling_disc()
    red = d.extensions["speeds"].reduced
    assert [str(d.extensions["speeds"].nu[k]) for k in red.dependent] == ["u4", "u5", "u6"]
    rng, worst = random.Random(11), 0.0
    for _ in range(3):
        state = _random_state([R(f"q{i}") for i in range(1, 6)] + [R("m"), R("r"), R("g")], rng)
        state[R("q6")] = -state[R("r")] * sp.cos(state[R("q2")])
        eta = _random_state([R(f"u{i}") for i in range(1, 4)], rng)
        dependent = [R(f"u{i}") for i in range(4, 7)]
        worst = max(worst, eta_dot_disagreement(d, (M_ref, F_ref, Ars), state, eta, dependent, 45))
    return worst


def disagreement(name: str, d=None) -> float:
    """The largest relative disagreement of the engine's derivation of fixture ``name`` with sympy's."""
    d = d if d is not None else derived(name)
    if name == "linearize_rolling_disc":
        return _kane_dependent_speeds(d, name)
    how = _constrained if name in CONSTRAINED else _in_speeds if name in IN_SPEEDS else _in_coordinates
    return how(d, name)


@pytest.mark.parametrize("name", UNCONSTRAINED)
def test_mass_matrix_and_forcing_equal_sympys(name):
    assert disagreement(name) < 1e-12


@pytest.mark.parametrize("name", CONSTRAINED)
def test_constrained_accelerations_equal_lagranges_method(name):
    """For the disc ÿ = 2 g sin α / 3; the four-bar linkage against KanesMethod with dependent speeds."""
    assert disagreement(name) < 1e-12


@pytest.mark.parametrize("name", IN_SPEEDS)
def test_speeds_mass_matrix_and_forcing_equal_kanes_method(name):
    assert disagreement(name) < 1e-12


def test_rolling_disc_with_a_holonomic_height_equals_kanes_dependent_speeds():
    """test_linearize's disc: speeds, a holonomic constraint and two Pfaffian rows together."""
    d = derived("linearize_rolling_disc")
    assert all(d.extensions["speeds"].checks.values()) and all(d.extensions["speeds"].reduced.checks.values())
    assert disagreement("linearize_rolling_disc") < 1e-12


def test_every_system_derives_over_http_within_the_default_limit(default_server):
    """Cold (each a new model), on a server whose limit is the default: a 200 with every step."""
    for name in ALL:
        r = httpx.post(f"{default_server}/api/derive", json={"model": model_data(name)}, timeout=120)
        assert r.status_code == 200, (name, r.text[:300])
        assert "mass_matrix" in [s["id"] for s in r.json()["steps"]], name
