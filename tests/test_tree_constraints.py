"""The recursive path with holonomic constraints of constant rows (a URDF's mimic joint: the Panda's
fingers), ``core/numeric/tree_loops.py``: M by CRBA, h by RNEA and the KKT solve of the symbolic path.

Checked against independent references: the symbolic path's generated Python loop (its own M, h,
A and LDLᵀ KKT solve), state by state, multipliers and residuals included, with and without
Baumgarte's stabilization; and pinocchio (which reads the mimic joint as a joint of its own) with
the constraint eliminated by hand, q = G q_i + c: M_r = Gᵀ M G, h_r = Gᵀ h, τ_r = Gᵀ τ,
q̈ = G M_r⁻¹(τ_r − h_r), λ = (A Aᵀ)⁻¹ A (M q̈ + h − τ). The path follows the structure: a
constraint whose row depends on q keeps the symbolic path.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import sympy as sp

from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.numeric.compiled import compile_numeric
from lagrangelab.core.numeric.simulation import PYTHON_LOOP, parse_inputs, simulate
from lagrangelab.core.numeric.tree_model import tree_arrays, why_not_tree
from lagrangelab.core.numeric.tree_path import tree_plan
from lagrangelab.core.symbolic.derivation import derive_equations
from rk4_reference import rk4_step
from urdf_published import published_arm, written_back

INPUTS = ["sin(t)", "0.1*joint_1", "-0.2*joint_2_dot", "0.5", "0"]


@pytest.fixture(scope="module")
def mimic3():
    """A 3-joint published-style arm with two fingers, the second a mimic of the first."""
    text = published_arm(0, 3, fingers=True)
    data, _ = import_urdf(text, parameters="numeric")
    d = derive_equations(load_model(data))
    return text, compile_numeric(d, d.model.defaults())


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


def test_a_mimic_joint_takes_the_recursive_path(mimic3):
    """The mimic's constraint q_f2 − q_f1 = 0 is one constant row: A = (0 0 0 −1 1), c₀ = 0."""
    _, num = mimic3
    assert why_not_tree(num) is None
    a = tree_arrays(num)
    assert a is not None
    assert a.crow.tolist() == [[0.0, 0.0, 0.0, -1.0, 1.0]] and a.c0.tolist() == [0.0]


@pytest.mark.parametrize("stab, q0", [(0.0, [0.3, -0.5, 0.7, 0.01, 0.01]), (10.0, [0.3, -0.5, 0.7, 0.01, 0.013])],
                         ids=["on-the-constraint", "stabilized-from-off-it"])
@pytest.mark.parametrize("integrator", ["rk4", "euler", "dop853"])
def test_the_recursive_path_equals_the_symbolic_one(mimic3, stab, q0, integrator):
    """Every array of the answer (states, inputs, energy, multipliers, both residuals) equals the
    symbolic path's to 1e-9 at every sample; without stabilization the drift stays at rounding
    (a constant row's c(q) and A q̇ are linear invariants of every Runge-Kutta step)."""
    _, num = mimic3
    v0 = [0.5, 0.2, -0.3, 0.02, 0.02]
    runs = []
    for policy in (None, PYTHON_LOOP):
        notes: dict[str, str] = {}
        kw = {"policy": policy} if policy is not None else {}
        runs.append((simulate(num, q0, v0, INPUTS, t_final=0.5, dt=1e-3, samples=11, integrator=integrator, notes=notes,
                              stabilization=stab, **kw), notes["path"]))
    (tree, p_tree), (ref, p_ref) = runs
    assert p_tree == "tree" and p_ref != "tree"
    assert set(tree) == set(ref)
    for key in ref:
        scale = max(float(np.abs(ref[key]).max()), 1.0)
        assert float(np.abs(tree[key] - ref[key]).max()) <= 1e-9 * scale, key
    if not stab:
        assert np.abs(tree["constraint_residual"]).max() < 1e-12 and np.abs(tree["constraint_rate_residual"]).max() < 1e-12
    else:  # the start off the constraint is pulled onto it
        assert abs(tree["constraint_residual"][-1, 0]) < 0.1 * abs(tree["constraint_residual"][0, 0])


@pytest.mark.parametrize("stab, q0", [(0.0, [0.3, -0.5, 0.7, 0.01, 0.01]), (10.0, [0.3, -0.5, 0.7, 0.01, 0.013])],
                         ids=["on-the-constraint", "stabilized-from-off-it"])
def test_the_rk4_loops_multipliers_are_those_of_the_samples(mimic3, stab, q0):
    """Under RK4 the compiled loop keeps λ of its first stage at each kept state (no second
    evaluation): the same numbers, bit for bit, as evaluating the answer's states again, at every
    sample (a batch of two, every step kept across the loop's chunks, the last sample included)."""
    _, num = mimic3
    Q0 = np.array([q0, [-x for x in q0]])
    notes: dict = {}
    out = simulate(num, Q0.tolist(), np.zeros_like(Q0).tolist(), INPUTS, t_final=12.0, dt=1e-3, samples=12001,
                   stabilization=stab, notes=notes)
    assert notes["path"] == "tree"
    plan = tree_plan(num, parse_inputs(num, INPUTS), None, stab)
    B, S, n = out["q"].shape
    T = np.tile(out["t"][0], B)
    _, lam = plan.accel_and_multipliers(T, out["q"].reshape(-1, n), out["qdot"].reshape(-1, n))
    assert np.array_equal(out["multipliers"].reshape(B * S, -1), lam)


def test_the_constrained_kernels_equal_pinocchio_reduced_by_hand(mimic3):
    """q̈ and λ of the tree's KKT solve equal pinocchio's crba and rnea with the mimic eliminated
    by hand (q = G q_i), at random states on the constraint, to 1e-9."""
    pin = pytest.importorskip("pinocchio")
    text, num = mimic3
    pm = pin.buildModelFromXML(re.sub(r"<mimic[^>]*/>", "", written_back(text)))
    pm.gravity.linear = np.array([0.0, 0.0, -9.81])
    pd = pm.createData()
    n = num.n
    A = np.array([[0.0, 0.0, 0.0, -1.0, 1.0]])
    G = np.zeros((n, n - 1))
    G[:n - 1, :n - 1] = np.eye(n - 1)
    G[n - 1, n - 2] = 1.0  # q_f2 = q_f1
    assert pm.nv == n
    B = np.diag([pm.damping[j] for j in range(n)])  # pinocchio reads <dynamics damping> too
    assert np.abs(B).max() > 0
    rng = np.random.default_rng(11)
    for _ in range(5):
        qi, vi, tau = rng.uniform(-2, 2, n - 1), rng.uniform(-2, 2, n - 1), rng.uniform(-5, 5, n)
        qi[-1], vi[-1] = rng.uniform(0, 0.04), rng.uniform(-0.1, 0.1)
        q, v = G @ qi, G @ vi
        M = pin.crba(pm, pd, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.rnea(pm, pd, q, v, np.zeros(n)) + B @ v  # (the file's joint damping: −B q̇)
        qdd = G @ np.linalg.solve(G.T @ M @ G, G.T @ (tau - h))
        lam = np.linalg.solve(A @ A.T, A @ (M @ qdd + h - tau))
        plan_u = tree_plan(num, [sp.Float(float(x)) for x in tau], None)
        assert plan_u is not None
        got, got_lam = plan_u.accel_and_multipliers(0.0, q[None], v[None])
        assert _relative(got[0], qdd) < 1e-9 and _relative(got_lam[0], lam) < 1e-9


@pytest.mark.parametrize("constraint, tree", [("q2 - q1", True), ("q2 - 2*q1 - 0.1", True), ("q2 - q1**2", False)])
def test_only_constant_rows_take_the_recursive_path(constraint, tree):
    """A holonomic constraint affine in q (any multiplier and offset) is served; one whose row
    depends on q keeps the symbolic path, and says why."""
    model = {"name": "tree_pendulum", "coordinates": ["q1", "q2"], "parameters": {"g": 9.81},
             "links": [{"name": "base"},
                       {"name": "a", "parent": "base", "joint": {"type": "revolute", "coordinate": "q1", "axis": ["0", "1", "0"]},
                        "inertial": {"mass": "1", "origin": {"xyz": ["0", "0", "-0.5"]}, "inertia": [["0.01", "0", "0"], ["0", "0.01", "0"], ["0", "0", "0.01"]]}},
                       {"name": "b", "parent": "a", "joint": {"type": "revolute", "coordinate": "q2", "axis": ["0", "1", "0"], "origin": {"xyz": ["0", "0", "-1"]}},
                        "inertial": {"mass": "1", "origin": {"xyz": ["0", "0", "-0.5"]}, "inertia": [["0.01", "0", "0"], ["0", "0.01", "0"], ["0", "0", "0.01"]]}}],
             "gravity": ["0", "0", "-g"], "constraints": [{"holonomic": constraint, "name": "lambda_c"}]}
    d = derive_equations(load_model(model))
    num = compile_numeric(d, d.model.defaults())
    why = why_not_tree(num)
    assert (why is None) if tree else ("constraints" in why)
    notes: dict[str, str] = {}
    out = simulate(num, [0.1, 0.1], [0.0, 0.0], t_final=0.05, dt=1e-3, notes=notes, stabilization=10.0)
    assert (notes["path"] == "tree") == tree
    ref = simulate(num, [0.1, 0.1], [0.0, 0.0], t_final=0.05, dt=1e-3, stabilization=10.0, policy=PYTHON_LOOP)
    for key in ("q", "qdot", "multipliers", "constraint_residual"):
        assert np.abs(out[key] - ref[key]).max() <= 1e-9 * max(1.0, float(np.abs(ref[key]).max())), key


def test_a_mimic_run_evaluates_no_symbolic_dynamics(monkeypatch):
    """On the recursive path the constrained answer (multipliers, residuals, energy) comes from
    the tree: the bias vector h is never built and M, h, K, V are never lambdified (what made the
    Panda's first simulate wait minutes for its generated code)."""
    from lagrangelab.core.symbolic.records import Derivation

    calls: list[int] = []
    original = Derivation.bias_vector
    monkeypatch.setattr(Derivation, "bias_vector", property(lambda self: calls.append(1) or original.fget(self)))
    data, _ = import_urdf(published_arm(1, 3, fingers=True), parameters="numeric")
    d = derive_equations(load_model(data))
    num = compile_numeric(d, d.model.defaults())
    notes: dict[str, str] = {}
    out = simulate(num, [0.2, -0.3, 0.4, 0.02, 0.02], [0.0] * 5, t_final=0.2, dt=1e-3, notes=notes)
    assert notes["path"] == "tree" and {"multipliers", "constraint_residual", "constraint_rate_residual"} <= set(out)
    assert calls == [] and not any(num.core.built(f) for f in ("Mflat", "hflat", "K", "V"))


def test_a_start_off_the_mimic_is_refused_as_on_the_symbolic_path(mimic3):
    """The start's check reads the constant rows from the tree: h(q0) ≠ 0 or A q̇0 ≠ 0 without
    stabilization is the same bad_shape error, naming the constraint and the field."""
    from lagrangelab.core.errors import ModelError

    _, num = mimic3
    for q0, v0, where in (([0.3, -0.5, 0.7, 0.01, 0.02], [0.0] * 5, "q0"), ([0.3, -0.5, 0.7, 0.01, 0.01], [0, 0, 0, 0.1, 0], "qdot0")):
        with pytest.raises(ModelError) as err:
            simulate(num, q0, v0, t_final=0.01, dt=1e-3)
        assert err.value.code == "bad_shape" and err.value.where == where and "lambda_finger_joint2" in str(err.value)


@pytest.mark.reference
def test_a_panda_size_mimic_arm_follows_pinocchios_mimic_model():
    """A 7-joint arm with the Panda's gripper (9 coordinates, one mimic): 0.5 s of RK4 on the
    recursive path equals pinocchio's own model of the mimic (``mimic=True``: 8 coordinates,
    q̈ = M⁻¹(τ − h) from its crba and rnea) in the same RK4 formulas, step by step, to 1e-9."""
    pin = pytest.importorskip("pinocchio")
    text = re.sub(r"<dynamics[^>]*/>", "", published_arm(0, 7, fingers=True))
    data, _ = import_urdf(text, parameters="numeric")
    d = derive_equations(load_model(data))
    num = compile_numeric(d, d.model.defaults())
    n, dt, steps = num.n, 1e-3, 500
    q0 = np.array([0.2, -0.3, 0.4, -0.5, 0.3, 0.2, -0.1, 0.01, 0.01])
    notes: dict[str, str] = {}
    ours = simulate(num, q0, np.zeros(n), t_final=steps * dt, dt=dt, notes=notes)["q"]
    assert notes["path"] == "tree"
    pm = pin.buildModelFromXML(written_back(text), mimic=True)
    pm.gravity.linear = np.array([0.0, 0.0, -9.81])
    pd = pm.createData()
    assert pm.nq == n - 1
    zero = np.zeros(pm.nv)

    def acc(q, v):
        return np.linalg.solve(pin.crba(pm, pd, q), -pin.rnea(pm, pd, q, v, zero))

    q, v = q0[:n - 1].copy(), np.zeros(n - 1)
    for k in range(steps):
        q, v = rk4_step(acc, q, v, dt)
        assert np.abs(ours[k + 1, :n - 1] - q).max() < 1e-9 and abs(ours[k + 1, n - 1] - ours[k + 1, n - 2]) < 1e-12
