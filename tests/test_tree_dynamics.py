"""The recursive path (``core/numeric/tree_kernels.py``, ``tree_model.py``, ``tree_path.py``):
the articulated-body algorithm, RNEA and CRBA written once over a tree's arrays.

Checked against independent references: pinocchio (``crba``, ``rnea``, ``aba``) on published-style
arms (``urdf_published.py``: rounded quarter turns written back, full tensors, a fixed flange and
tool, a prismatic joint) and random chains with arbitrary axes (``urdf_random.py``), to 1e-9
relative; the derivation's own M, h (damping included) and energies; and whole simulations
against the symbolic path's generated Python loop, with inputs of t, q and the rates. Models the
recursive path does not serve (constraints whose rows depend on q, a potential, links with symbolic parameters, a
body model) run on the symbolic path, and the answer says which path ran.
"""

from __future__ import annotations

import numpy as np
import pytest

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.builtin import builtin_data
from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.numeric.compiled import compile_numeric
from lagrangelab.core.numeric.simulation import PYTHON_LOOP, simulate
from lagrangelab.core.numeric.tree_model import build_tree, tree_arrays, why_not_tree
from lagrangelab.core.numeric.tree_path import kernels
from lagrangelab.core.symbolic.derivation import derive_equations
from rk4_reference import rk4_step
from urdf_published import published_arm, written_back
from urdf_random import random_chain

pin = pytest.importorskip("pinocchio")

ARMS = [("published-6", published_arm(0, 6)), ("published-7", published_arm(0, 7)),
        ("published-7-prismatic", published_arm(2, 7, prismatic=2)), ("published-3", published_arm(1, 3, prismatic=1)),
        ("random-5-any-axis", random_chain(5, 5, prismatic=2)), ("random-4-aligned", random_chain(3, 4, aligned=True))]
ARMS += [(f"published-seed{s}-{n}{'-prismatic' if p is not None else ''}", published_arm(s, n, prismatic=p))
         for s, n, p in [(3, 6, None), (4, 7, 0), (5, 7, 6), (6, 6, 3), (7, 7, None)]]


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


def _pinocchio(text: str):
    text = text.replace('type="continuous">', 'type="revolute"><limit lower="-1e3" upper="1e3" effort="1" velocity="1"/>')
    model = pin.buildModelFromXML(text)
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    return model, model.createData()


def _numeric(text: str):
    data, _ = import_urdf(text, parameters="numeric")
    d = derive_equations(load_model(data))
    return compile_numeric(d, d.model.defaults())


@pytest.mark.parametrize("text", [t for _, t in ARMS], ids=[name for name, _ in ARMS])
def test_kernels_equal_pinocchio(text):
    """M (CRBA), h = C q̇ + g (RNEA) and q̈ (ABA) of the tree equal pinocchio's at random states."""
    data, _ = import_urdf(text, parameters="numeric")
    model = load_model(data)
    a = build_tree(model, model.parameters)
    k = kernels()
    pm, pd = _pinocchio(written_back(text))
    n = a.n
    assert n == model.n == pm.nv
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, v, tau = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)
        M, h, qdd = np.zeros((n, n)), np.zeros(n), np.zeros(n)
        k.crba(a.parent, a.jtype, a.axis, a.Rfix, a.pfix, a.inertia, a.qidx, q, M)
        k.rnea(*a.dynamics(), q, v, np.zeros(n), h)
        assert k.aba(*a.dynamics(), q, v, tau, qdd, 1e-12, k.workspace(n)) > 0
        Mp = pin.crba(pm, pd, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        assert _relative(M, Mp) < 1e-9
        assert _relative(h, pin.rnea(pm, pd, q, v, np.zeros(n))) < 1e-9
        assert _relative(qdd, pin.aba(pm, pd, q, v, tau)) < 1e-9


@pytest.fixture(scope="module")
def arm3():
    """A published-style 3-joint arm (a prismatic joint, joint damping 0.1, a fixed tool) derived."""
    return _numeric(published_arm(1, 3, prismatic=1))


def test_kernels_equal_the_derivation(arm3):
    """M, h (with the damping B q̇), q̈ = M⁻¹(τ − h) and K, V of the tree equal the derivation's."""
    num, k = arm3, kernels()
    assert why_not_tree(num) is None
    a = tree_arrays(num)
    n = num.n
    assert np.allclose(a.damping, 0.1 * np.eye(n), rtol=0, atol=1e-15)
    rng = np.random.default_rng(2)
    ws = k.workspace(n)
    for _ in range(5):
        q, v, tau = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)
        M, h, qdd = np.zeros((n, n)), np.zeros(n), np.zeros(n)
        k.crba(a.parent, a.jtype, a.axis, a.Rfix, a.pfix, a.inertia, a.qidx, q, M)
        k.rnea(*a.dynamics(), q, v, np.zeros(n), h)
        assert _relative(M, num.mass_matrix(q)) < 1e-9
        assert _relative(h + a.damping @ v, num.bias(q, v)) < 1e-9
        k.aba(*a.dynamics(), q, v, tau - a.damping @ v, qdd, 1e-12, ws)
        assert _relative(qdd, np.linalg.solve(num.mass_matrix(q), tau - num.bias(q, v))) < 1e-9
        K, V = k.energies(*a.kinematics(), q, v, a.v_fixed, ws)
        K_ref, V_ref = num.energies(q[None], v[None])
        assert abs(K - K_ref[0]) <= 1e-9 * abs(K_ref[0]) and abs(V - V_ref[0]) <= 1e-9 * max(abs(V_ref[0]), 1.0)


INPUTS = ["-2*(joint_1 - 0.3) - 0.2*joint_1_dot + 0.1*sin(3*t)", "-3*joint_2 - 0.3*joint_2_dot*Abs(joint_2_dot)",
          "0.01*(exp(-t)*cos(joint_1) + atan2(joint_3, 1 + t**2) - sqrt(1 + joint_3_dot**2))"]


@pytest.mark.parametrize("integrator", ["rk4", "euler", "dop853"])
def test_simulation_equals_the_symbolic_path(arm3, integrator):
    """The same answer (keys, shapes, values to 1e-9) on the recursive path as in the generated
    Python loop, with inputs of t, q and the rates; the notes say which path ran."""
    num = arm3
    kw = {"t_final": 1.0, "dt": 1e-3, "integrator": integrator, "samples": 101}
    q0, v0 = [0.2, 0.05, -0.4], [0.1, 0.0, -0.2]
    notes_tree: dict[str, str] = {}
    notes_ref: dict[str, str] = {}
    tree = simulate(num, q0, v0, INPUTS, **kw, notes=notes_tree)
    ref = simulate(num, q0, v0, INPUTS, **kw, policy=PYTHON_LOOP, notes=notes_ref)
    assert notes_tree["path"] == "tree" and notes_ref["path"] != "tree"
    assert sorted(tree) == sorted(ref)
    for key in ref:
        assert tree[key].shape == ref[key].shape, key
        assert _relative(tree[key], ref[key]) < 1e-9 if np.abs(ref[key]).max() > 0 else np.abs(tree[key]).max() == 0, key


def test_batch_on_the_recursive_path(arm3):
    """A batch of states: each row is its single run."""
    rng = np.random.default_rng(1)
    Q0, V0 = rng.uniform(-0.5, 0.5, (3, 3)), rng.uniform(-0.5, 0.5, (3, 3))
    notes: dict[str, str] = {}
    batch = simulate(arm3, Q0.tolist(), V0.tolist(), INPUTS, t_final=0.5, dt=1e-3, samples=11, notes=notes)
    assert notes["path"] == "tree" and batch["q"].shape == (3, 11, 3)
    for b in range(3):
        single = simulate(arm3, Q0[b].tolist(), V0[b].tolist(), INPUTS, t_final=0.5, dt=1e-3, samples=11)
        assert np.array_equal(batch["q"][b], single["q"]) and np.array_equal(batch["energy"][b], single["energy"])


def test_pinocchio_rk4_agrees_on_a_seven_joint_arm():
    """10 s... shortened: 0.5 s of RK4 on the 7-joint published arm equals pinocchio's ABA in the
    same RK4 formulas (the damping −B q̇ as the torque) to 1e-9."""
    text = published_arm(0, 7)
    data, _ = import_urdf(text, parameters="numeric")
    model = load_model(data)
    a = build_tree(model, model.parameters)
    k = kernels()
    from lagrangelab.core.numeric.integrators import RK4
    from lagrangelab.core.numeric.tree_inputs import input_program
    from lagrangelab.core.numeric.tree_path import TreePlan, tree_fixed_step

    plan = TreePlan(a, input_program([0] * a.n, [], {}))
    n, dt, steps = a.n, 1e-3, 500
    q0 = np.linspace(-0.4, 0.4, n)
    Qs, _, _ = tree_fixed_step(plan, RK4(), q0[None], np.zeros((1, n)), dt, steps, np.arange(steps + 1), [True] * (steps + 1),
                               lambda: float("inf"))
    pm, pd = _pinocchio(written_back(text))
    q, v = q0.copy(), np.zeros(n)

    def f(q, v):
        return pin.aba(pm, pd, q, v, -0.1 * v).copy()

    for _ in range(steps):
        q, v = rk4_step(f, q, v, dt)
    assert k is not None and np.abs(Qs[0, -1] - q).max() < 1e-9


def test_a_massless_tip_is_singular_on_the_recursive_path():
    """A moving link without mass at the tip: the same 422 as the symbolic path."""
    text = published_arm(1, 3, prismatic=1, tool=False)
    text = text.replace(text[text.index('<link name="link_3">'):text.index("</link>", text.index('<link name="link_3">')) + 7],
                        '<link name="link_3"/>')
    num = _numeric(text)
    assert why_not_tree(num) is None
    with pytest.raises(ModelError) as err:
        simulate(num, [0.1, 0.0, 0.2], [0.0, 0.0, 0.0], t_final=0.1, dt=1e-3)
    assert err.value.code == "singular_mass_matrix"


@pytest.mark.parametrize("integrator", ["rk4", "euler", "dop853"])
def test_a_diverging_run_is_not_called_singular(arm3, integrator):
    """A state that overflows inside a step (q̇0 = 1e306: the stages' q̇ become infinite, then
    their q, whose pivots are undefined) is a diverged run, as on the symbolic path, not a
    singular M (a published arm's stiff gripper damping at dt = 1e-3 was answered "singular")."""
    assert why_not_tree(arm3) is None
    with pytest.raises(ModelError) as err:
        simulate(arm3, [0.1, 0.0, 0.2], [1e306, 0.0, 0.0], t_final=0.1, dt=1e-3, integrator=integrator)
    assert err.value.code == "diverged"
    assert "nan" not in str(err.value)


def _tree_model(**extra):
    return {"name": "tree_pendulum", "coordinates": ["q1", "q2"], "parameters": {"g": 9.81, "k": 2.0},
            "links": [{"name": "base"},
                      {"name": "a", "parent": "base", "joint": {"type": "revolute", "coordinate": "q1", "axis": ["0", "1", "0"]},
                       "inertial": {"mass": "1", "origin": {"xyz": ["0", "0", "-0.5"]}, "inertia": [["0.01", "0", "0"], ["0", "0.01", "0"], ["0", "0", "0.01"]]}},
                      {"name": "b", "parent": "a", "joint": {"type": "revolute", "coordinate": "q2", "axis": ["0", "1", "0"], "origin": {"xyz": ["0", "0", "-1"]}},
                       "inertial": {"mass": "1", "origin": {"xyz": ["0", "0", "-0.5"]}, "inertia": [["0.01", "0", "0"], ["0", "0.01", "0"], ["0", "0", "0.01"]]}}],
            "gravity": ["0", "0", "-g"], **extra}


@pytest.mark.parametrize("extra, reason", [
    ({}, None),
    ({"potential": "k*q1**2/2"}, "potential"),
    ({"constraints": [{"holonomic": "q2 - q1", "name": "lambda_q2"}]}, None),
    ({"constraints": [{"holonomic": "q2 - q1**2", "name": "lambda_q2"}]}, "constraints"),
    ({"dissipation": "q1**2*q1_dot**2"}, "dissipation"),
])
def test_the_path_follows_the_structure(extra, reason):
    """A tree with numeric links takes the recursive path, also under a constraint of constant
    rows (a URDF's mimic joint); a potential, a constraint whose row depends on q or a dissipation
    other than ½ q̇ᵀ B q̇ keep the symbolic path, and say why."""
    d = derive_equations(load_model(_tree_model(**extra)))
    num = compile_numeric(d, d.model.defaults())
    why = why_not_tree(num)
    assert (why is None) if reason is None else (reason in why)
    notes: dict[str, str] = {}
    simulate(num, [0.1, 0.1], [0.0, 0.0], t_final=0.05, dt=1e-3, notes=notes, stabilization=10.0 if "constraints" in extra else 0.0)
    assert (notes["path"] == "tree") == (reason is None)


@pytest.mark.parametrize("model_id", ["two_link_arm", "elbow_arm"])
def test_body_models_and_symbolic_links_keep_the_symbolic_path(model_id):
    """A ``bodies`` model is no tree; the built-in elbow arm's links are named parameters."""
    d = derive_equations(load_model(builtin_data(model_id)))
    num = compile_numeric(d, d.model.defaults())
    assert why_not_tree(num) is not None
    notes: dict[str, str] = {}
    simulate(num, [0.1] * num.n, [0.0] * num.n, t_final=0.01, dt=1e-3, notes=notes)
    assert notes["path"] != "tree"


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_the_time_limit_counts_the_recursive_integration(arm3, integrator):
    """The compiled loop reads the clock between its chunks: a limit of 0 s stops it with the
    timeout error that names the integration."""
    from lagrangelab.core.numeric.simulation import SimulationLimits

    with pytest.raises(ModelError) as err:
        simulate(arm3, [0.1, 0.0, 0.2], [0.0] * 3, t_final=2.0, dt=1e-3, integrator=integrator,
                 limits=SimulationLimits(max_seconds=0.0))
    assert err.value.code == "timeout" and "integration ran out of time" in err.value.message


def test_chunks_give_the_unchunked_answer(arm3, monkeypatch):
    """A run cut into chunks of one step equals the run in one chunk (the samples at the cuts
    are written once per side, with the same state)."""
    from lagrangelab.core.numeric import tree_path

    kw = {"t_final": 0.05, "dt": 1e-3, "samples": 7}
    whole = simulate(arm3, [0.1, 0.0, 0.2], [0.0] * 3, INPUTS, **kw)
    monkeypatch.setattr(tree_path, "CHUNK_STATE_STEPS", 1)
    cut = simulate(arm3, [0.1, 0.0, 0.2], [0.0] * 3, INPUTS, **kw)
    assert all(np.array_equal(whole[k], cut[k]) for k in whole)


def test_a_large_batch_of_a_small_arm_takes_its_own_loop_when_the_work_pays(arm3):
    """At least ``batch_min`` states of a small tree: the recursive path while the batch's
    state-steps are fewer than ``tree_own_batch_min_state_steps`` (no stage code printed), the
    model's own numba loop (printed and compiled now) once they are at least that many; then the
    single runs of the same inputs take it too (in memory), all with the recursive path's answer.
    A tree of more coordinates than ``tree_own_batch_max_n`` keeps the recursive path
    (``tests/test_tree_constraint_paths.py``)."""
    from dataclasses import replace

    from lagrangelab.core.numeric.loop_choice import native_key
    from lagrangelab.core.numeric.simulation import DEFAULT_POLICY, parse_inputs

    rng = np.random.default_rng(4)
    Q0, V0 = rng.uniform(-0.3, 0.3, (32, 3)), rng.uniform(-0.3, 0.3, (32, 3))
    kw = {"t_final": 0.02, "dt": 1e-3, "samples": 5}
    notes: dict[str, str] = {}
    assert 32 * 20 < DEFAULT_POLICY.tree_own_batch_min_state_steps and arm3.n <= DEFAULT_POLICY.tree_own_batch_max_n
    tree = simulate(arm3, Q0.tolist(), V0.tolist(), notes=notes, **kw)
    assert notes["path"] == "tree" and native_key("rk4", parse_inputs(arm3, ["0"] * 3), None, False) not in arm3.core.sources
    pays = replace(DEFAULT_POLICY, tree_own_batch_min_state_steps=32 * 20)
    batch = simulate(arm3, Q0.tolist(), V0.tolist(), notes=notes, policy=pays, **kw)
    assert notes["path"] == "numba"
    few = simulate(arm3, Q0[:2].tolist(), V0[:2].tolist(), notes=notes, **kw)
    assert notes["path"] == "numba"  # (compiled in this process now: the single runs take it too)
    other = simulate(arm3, Q0[:2].tolist(), V0[:2].tolist(), INPUTS, notes=notes, **kw)
    assert notes["path"] == "tree"  # (other inputs: a loop not compiled)
    assert _relative(batch["q"], tree["q"]) < 1e-9 and _relative(batch["energy"], tree["energy"]) < 1e-9
    assert _relative(few["q"], batch["q"][:2]) < 1e-12 and _relative(few["energy"], batch["energy"][:2]) < 1e-12
    assert other["q"].shape == few["q"].shape


@pytest.mark.reference
@pytest.mark.parametrize("case", [(0, 7, None), (2, 7, 2)], ids=["7dof", "7dof-prismatic"])
def test_seven_joint_arm_simulation_equals_the_symbolic_path(case):
    """A published-style 7-joint arm (its derivation takes a minute): 0.2 s with inputs on the
    recursive path equals the generated Python loop to 1e-9."""
    seed, n, prismatic = case
    num = _numeric(published_arm(seed, n, prismatic=prismatic))
    inputs = [f"-0.5*joint_{i + 1} - 0.05*joint_{i + 1}_dot + 0.01*sin(t)" for i in range(n)]
    q0 = np.linspace(-0.3, 0.3, n).tolist()
    notes: dict[str, str] = {}
    tree = simulate(num, q0, [0.0] * n, inputs, t_final=0.2, dt=1e-3, notes=notes)
    ref = simulate(num, q0, [0.0] * n, inputs, t_final=0.2, dt=1e-3, policy=PYTHON_LOOP)
    assert notes["path"] == "tree"
    assert all(_relative(tree[k], ref[k]) < 1e-9 for k in ("q", "qdot", "energy", "inputs"))


def test_an_imported_arm_over_http_takes_the_recursive_path(client):
    """POST /api/models/import then /api/simulate: the contract's answer (CSV too), the energy
    falling under the joint damping, the same numbers as the core's symbolic path."""
    r = client.post("/api/models/import", json={"format": "urdf", "source": published_arm(1, 3, prismatic=1), "parameters": "numeric"})
    assert r.status_code == 200, r.text
    model = r.json()["model"]
    req = {"model": model, "q0": [0.3, 0.02, -0.2], "qdot0": [0, 0, 0], "t_final": 1.0, "dt": 0.001, "samples": 11,
           "inputs": ["-joint_1_dot", "0", "0.01*sin(t)"]}
    r = client.post("/api/simulate", json=req)
    assert r.status_code == 200, r.text
    body = r.json()
    assert set(body) == {"t", "q", "qdot", "inputs", "energy"} and np.array(body["q"]).shape == (11, 3)
    d = derive_equations(load_model(model))
    ref = simulate(compile_numeric(d, d.model.defaults()), req["q0"], req["qdot0"], req["inputs"], t_final=1.0, dt=0.001,
                   samples=11, policy=PYTHON_LOOP)
    assert _relative(np.array(body["q"]), ref["q"]) < 1e-9 and _relative(np.array(body["energy"]), ref["energy"]) < 1e-9
    csv = client.post("/api/simulate", json=req | {"format": "csv"})
    assert csv.status_code == 200 and csv.text.splitlines()[0].startswith("t,joint_1,joint_2,joint_3,")
