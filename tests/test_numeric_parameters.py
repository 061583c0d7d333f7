"""Parameter values are arguments of the compiled code, not constants baked into it.

One derivation compiles once (``numeric_core``); every parameter set reuses its functions and
generated loops. Checked against models whose *defaults* carry the same values (a separate
derivation and compile, so an independent reference), and the constant folding against the
expressions it came from.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest
import sympy as sp

from lagrangelab.app.service import ModelService
from lagrangelab.core.model.builtin import builtin_data
from lagrangelab.core.numeric.compiled import fold_constants, numeric_core
from lagrangelab.core.numeric.simulation import simulate

NEW = {"m1": 2.5, "l1": 0.7, "lc2": 0.3, "I2": 0.05, "g": 3.7}


def _with_defaults(model_id: str, values: dict[str, float]) -> dict:
    data = copy.deepcopy(builtin_data(model_id))
    data["name"] = model_id + "_moved"
    data["parameters"].update(values)
    return data


@pytest.mark.parametrize("integrator", ["rk4", "semi_implicit_euler", "dop853"])
def test_new_parameter_values_match_a_model_with_those_defaults(integrator: str, service: ModelService) -> None:
    base = service.numeric("two_link_arm")
    moved = service.numeric("two_link_arm", NEW)
    assert moved.core is base.core and moved._compiled is base._compiled  # nothing recompiled
    reference = service.numeric(_with_defaults("two_link_arm", NEW))
    assert reference.core is not base.core
    kw = dict(t_final=1.0, dt=0.002, integrator=integrator, samples=26)
    inputs = ["-3*(q1 - 0.2) - q1_dot", "sin(2*t)"]
    a = simulate(moved, [0.4, -0.3], [0.1, 0.0], inputs, **kw)
    b = simulate(reference, [0.4, -0.3], [0.1, 0.0], inputs, **kw)
    assert np.allclose(a["q"], b["q"], rtol=0, atol=1e-11)
    assert np.allclose(a["energy"], b["energy"], rtol=1e-11, atol=1e-11)
    base_run = simulate(base, [0.4, -0.3], [0.1, 0.0], inputs, **kw)  # the shared loop, defaults again
    assert np.max(np.abs(base_run["q"] - a["q"])) > 1e-3


def test_batches_and_evaluations_take_the_new_values(service: ModelService) -> None:
    moved = service.numeric("cart_pole", {"mp": 0.9, "lp": 0.8})
    reference = service.numeric(_with_defaults("cart_pole", {"mp": 0.9, "lp": 0.8}))
    rng = np.random.default_rng(4)
    Q0, V0 = (0.3 * rng.standard_normal((40, 2))).tolist(), (0.2 * rng.standard_normal((40, 2))).tolist()
    a = simulate(moved, Q0, V0, t_final=0.3, dt=0.001, samples=7)  # a large batch: the numba loop
    b = simulate(reference, Q0, V0, t_final=0.3, dt=0.001, samples=7)
    assert np.allclose(a["q"], b["q"], rtol=0, atol=1e-11)
    q, qd = np.array([0.3, -0.7]), np.array([0.5, 1.1])
    assert np.allclose(moved.mass_matrix(q), reference.mass_matrix(q), rtol=1e-13)
    assert np.allclose(moved.bias(q, qd), reference.bias(q, qd), rtol=1e-13)
    assert np.isclose(moved.kinetic_energy(q, qd), reference.kinetic_energy(q, qd), rtol=1e-13)


def test_fold_constants_folds_parameter_products_and_sums() -> None:
    m1, m2, l1, lc1, lc2, I1, q2 = sp.symbols("m1 m2 l1 lc1 lc2 I1 q2")
    params = {m1, m2, l1, lc1, lc2, I1}
    e1 = 2 * l1 * lc2 * m2 * sp.cos(q2)
    e2 = I1 + lc1**2 * m1 + m2 * l1**2 + 2 * l1 * lc2 * m2 * sp.cos(q2) + sp.sin(q2)
    out, pairs = fold_constants([e1, e2], params, "_kc")
    assert out[0] == sp.Symbol("_kc0", real=True) * sp.cos(q2)
    back = {s: v for s, v in pairs}
    for new, old in zip(out, [e1, e2]):
        assert sp.expand(new.xreplace(back) - old) == 0
    terms = sp.Add.make_args(out[1])
    assert sum(1 for t in terms if t.free_symbols <= {s for s, _ in pairs}) == 1  # I1 + lc1²m1 + m2l1² is one constant


def test_a_derivation_pickles_without_its_compiled_core(service: ModelService) -> None:
    d = service.derive("pendulum")
    core = numeric_core(d)
    assert d.compiled["coordinates"] is core
    clone = pickle.loads(pickle.dumps(d))
    assert clone.compiled == {}
    assert clone.mass_matrix == d.mass_matrix


ODD = {
    "name": "odd_parameters", "title": "parameters in odd places", "coordinates": ["q1", "q2"],
    "parameters": {"m": 1.3, "l": 0.8, "alpha": 0.4, "k": 2.0, "g": 9.81, "c": 0.7},
    "bodies": [
        {"name": "a", "mass": "m", "com": ["l*cos(q1 + alpha)", "l*sin(q1 + alpha)", "0"]},
        {"name": "b", "mass": "m/(1 + c**2)", "com": ["l*cos(q1) + c*l*cos(q1 + q2)/sqrt(k)", "l*sin(q1) + (l/k)*sin(q1 + q2)", "0"]},
    ],
    "gravity": ["0", "-g", "0"],
    "potential": "k*(q2 - alpha)**2/2 + exp(-c)*q1**2",
    "dissipation": "c*q1_dot**2/2 + (c/k)*q2_dot**2/2",
}


@pytest.mark.parametrize("integrator", ["rk4", "semi_implicit_euler"])
def test_parameters_inside_functions_powers_and_quotients(integrator: str, service: ModelService) -> None:
    """The generated code (constants folded) against the straightforward lambdified path, at
    parameter values other than the defaults, single and batched."""
    num = service.numeric(ODD, {"alpha": -0.3, "c": 1.9, "k": 5.5, "l": 1.1})
    kw = dict(t_final=0.5, dt=0.001, integrator=integrator, samples=11)
    inputs = ["0.5*sin(3*t)", "-q2_dot"]
    fast = simulate(num, [0.3, -0.2], [0.5, 0.1], inputs, **kw)
    plain = simulate(num, [0.3, -0.2], [0.5, 0.1], inputs, fast=False, **kw)
    assert np.allclose(fast["q"], plain["q"], rtol=0, atol=1e-10)
    rng = np.random.default_rng(9)
    Q0, V0 = (0.5 * rng.standard_normal((40, 2))).tolist(), (0.5 * rng.standard_normal((40, 2))).tolist()
    batch = simulate(num, Q0, V0, inputs, **kw)
    plain_batch = simulate(num, Q0, V0, inputs, fast=False, **kw)
    assert np.allclose(batch["q"], plain_batch["q"], rtol=0, atol=1e-10)


def test_inputs_that_name_parameters_reuse_the_compiled_loops(service: ModelService) -> None:
    """A gravity-compensating input m*g*l*sin(theta) at two parameter sets: one compiled loop,
    and each run uses its own values (against the closed form: the pendulum then stays put)."""
    inputs = ["m*g*l*sin(theta)"]
    a = service.numeric("pendulum", {"m": 2.0, "l": 0.7})
    b = service.numeric("pendulum", {"m": 0.5, "l": 1.9})
    before = len(a._compiled)
    for num in (a, b):
        r = simulate(num, [0.9], [0.0], inputs, t_final=1.0, dt=0.001, samples=5)
        assert np.allclose(r["q"][:, 0], 0.9, atol=1e-12)  # compensated exactly: no motion
        p = {str(k): v for k, v in num.params.items()}
        assert np.allclose(r["inputs"][:, 0], p["m"] * p["g"] * p["l"] * np.sin(0.9), rtol=1e-12)
    assert len(a._compiled) - before == 1  # one loop for both parameter sets
    half = simulate(b, [0.9], [0.0], ["0.5*m*g*l*sin(theta)"], t_final=0.5, dt=0.001, samples=3)
    assert half["q"][-1, 0] < 0.9  # half the compensation: it falls


def test_equal_constants_share_one_symbol_whatever_their_form() -> None:
    a, b, c, x, y, z = sp.symbols("a b c x y z")
    params = {a, b, c}
    exprs = [c * (a + b) * sp.cos(x), a * c * sp.sin(y) + b * c * sp.sin(y), -(a * c + b * c) * sp.cos(z)]
    out, pairs = fold_constants(exprs, params, "_kc")
    assert len(pairs) == 1  # c*(a + b), a*c + b*c and its negative are one value
    k = pairs[0][0]
    assert out == [k * sp.cos(x), k * sp.sin(y), -k * sp.cos(z)]
    back = dict(pairs)
    for new, old in zip(out, exprs):
        assert sp.expand(new.xreplace(back) - old) == 0
