"""A simulation on the recursive path builds no symbolic form it does not use (issue 23).

The server unpickles a derivation made in a worker, then simulates it. On the recursive path
(``tree_path.py``: ABA over the tree's arrays) nothing symbolic is needed beyond the model, so:
the bias vector h = C q̇ + g + ∂D/∂q̇ − Q is never built (counted by wrapping
``Derivation.bias_vector``), and the derivation's steps and intermediate results
(``records.DEFERRED_FIELDS``) stay the bytes of their pickle. The consumers that do need h (the
symbolic path, inverse dynamics, LQR) build it when they ask, with the same answers as a
derivation that never went through a pickle. A 3D scene's real-time motion of such a tree runs
on the articulated-body algorithm too (no M, h or K lambdified). Counted, never timed.
"""

from __future__ import annotations

import pickle

import httpx
import numpy as np
import pytest

from lagrangelab.api.app import create_app
from lagrangelab.app import config
from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.numeric.compiled import compile_numeric
from lagrangelab.core.numeric.lqr import lqr
from lagrangelab.core.numeric.simulation import PYTHON_LOOP, inverse_dynamics, simulate
from lagrangelab.core.numeric.tree_path import kernels
from lagrangelab.core.symbolic.derivation import derive_equations
from lagrangelab.core.symbolic.records import DEFERRED_FIELDS, Derivation
from lagrangelab.scene.motion import MechanismMotion
from live_server import serve
from urdf_published import published_arm

pytestmark = pytest.mark.skipif(kernels() is None, reason="numba is not installed: no recursive path")


@pytest.fixture(scope="module")
def derived() -> Derivation:
    data, _ = import_urdf(published_arm(1, 3, prismatic=1), parameters="numeric")
    return derive_equations(load_model(data))


@pytest.fixture()
def built(monkeypatch) -> list[int]:
    """The ids of the derivations whose ``bias_vector`` was built, one entry per build."""
    calls: list[int] = []
    original = Derivation.bias_vector

    def counted(self: Derivation):
        calls.append(id(self))
        return original.fget(self)

    monkeypatch.setattr(Derivation, "bias_vector", property(counted))
    return calls


def _unpickled(d: Derivation) -> Derivation:
    """The derivation as the server has it: the worker's pickle, unpickled."""
    return pickle.loads(pickle.dumps(d, protocol=pickle.HIGHEST_PROTOCOL))


@pytest.mark.parametrize("integrator", ["rk4", "euler", "dop853"])
def test_simulating_a_numeric_tree_never_builds_the_bias_vector(derived, built, integrator):
    d = _unpickled(derived)
    num = compile_numeric(d, d.model.defaults())
    notes: dict[str, str] = {}
    q0, v0 = [0.3, -0.2, 0.05], [0.1, 0.0, -0.1]
    u = ["0.1*sin(t)", "0", "0"]
    out = simulate(num, q0, v0, u, t_final=0.5, dt=1e-3, integrator=integrator, notes=notes)
    assert notes["path"] == "tree"
    assert built == [] and not d.deferred_loaded  # neither h nor the steps were built or unpickled
    # the symbolic path (generated from M and h) of another copy: the same motion
    other = _unpickled(derived)
    slow: dict[str, str] = {}
    expected = simulate(compile_numeric(other, other.model.defaults()), q0, v0, u, t_final=0.5, dt=1e-3,
                        integrator=integrator, policy=PYTHON_LOOP, notes=slow)
    assert slow["path"] != "tree" and built == [id(other)]  # that path asks for h, once
    assert np.abs(out["q"] - expected["q"]).max() < 1e-9 and np.abs(out["qdot"] - expected["qdot"]).max() < 1e-8


def test_the_consumers_that_need_h_build_it_with_the_same_answers(derived, built):
    d = _unpickled(derived)
    num, ref = compile_numeric(d, d.model.defaults()), compile_numeric(derived, derived.model.defaults())
    q, qd = np.array([0.4, 0.1, -0.3]), np.array([0.2, -0.5, 0.3])
    assert np.array_equal(num.bias(q, qd), ref.bias(q, qd)) and id(d) in built
    assert np.array_equal(num.coriolis_matrix(q, qd), ref.coriolis_matrix(q, qd)) and d.deferred_loaded
    trajectory = ["0.2*sin(t)", "0.1*cos(2*t)", "0.05*t"]
    a = inverse_dynamics(num, trajectory, t_final=0.2, dt=0.01)
    b = inverse_dynamics(ref, trajectory, t_final=0.2, dt=0.01)
    assert np.allclose(a["tau"], b["tau"], rtol=1e-12, atol=1e-12)
    q_eq = [0.3, -0.4, 0.1]
    u_eq = ref.gravity(np.array(q_eq)).tolist()  # gravity held: an equilibrium at rest
    ka, kb = lqr(num, q_eq, 1.0, 1.0, u_eq), lqr(ref, q_eq, 1.0, 1.0, u_eq)
    assert np.allclose(ka["K"], kb["K"], rtol=1e-9, atol=1e-12)


def test_a_pickle_keeps_its_deferred_fields_as_they_came(derived):
    blob = pickle.dumps(derived, protocol=pickle.HIGHEST_PROTOCOL)
    d = pickle.loads(blob)
    assert not d.deferred_loaded and all(k not in vars(d) for k in DEFERRED_FIELDS)
    again = pickle.loads(pickle.dumps(d, protocol=pickle.HIGHEST_PROTOCOL))  # re-sent to a worker unread
    assert d.__getstate__()["_deferred"] == derived.__getstate__()["_deferred"]
    assert [s.id for s in again.steps] == [s.id for s in derived.steps] and again.deferred_loaded
    for name in DEFERRED_FIELDS:
        assert getattr(again, name) == getattr(derived, name), name
    assert again.mass_matrix == derived.mass_matrix and again.model.q == derived.model.q


class _Service:
    """What a scene's motion asks of the service: the derivation (as the server has it) and its
    numerics."""

    def __init__(self, d: Derivation) -> None:
        self.d = d

    def derive(self, spec):
        return self.d

    def numeric(self, spec, params=None):
        return compile_numeric(self.d, self.d.model.defaults({k: v for k, v in (params or {}).items()}))


def test_a_scene_of_a_numeric_tree_moves_on_the_recursive_path(derived, built):
    """The 3D scene's real-time motion (RK4 steps, the energy plot) builds no h, M or K, and
    moves as the derivation's own M q̈ + h = u says."""
    d = _unpickled(derived)
    motion = MechanismMotion("arm", svc=_Service(d))
    assert motion.tree is not None
    motion.reset(np.array([0.3, -0.2, 0.05]), np.array([0.1, 0.0, -0.1]))
    motion.u = np.array([0.2, -0.1, 0.05])
    for _ in range(5):
        motion.step()
    K, V = motion.energies()
    assert built == [] and not d.deferred_loaded and not motion.numeric.core.built("M") and not motion.numeric.core.built("K")
    ref = compile_numeric(derived, derived.model.defaults())
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, qd, u = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        expected = ref.forward(q, qd, u)
        assert np.abs(motion.tree.forward(q, qd, u) - expected).max() < 1e-10 * (1 + np.abs(expected).max())
        k, v = motion.tree.energies(q, qd)
        assert abs(k - ref.kinetic_energy(q, qd)) < 1e-12 and abs(v - ref.potential_energy(q)) < 1e-12
    assert abs(K - ref.kinetic_energy(motion.q, motion.qd)) < 1e-12 and abs(V - ref.potential_energy(motion.q)) < 1e-12


def test_a_server_simulates_a_derived_arm_without_unpickling_its_steps() -> None:
    """Through a real server and its worker pool: the derivation made in the worker comes back
    as its pickle; the first simulation (on the recursive path) unpickles the model and M, g, K, V,
    never the steps nor h, and gives the answer."""
    app = create_app(config.Settings(workers=1, derive_timeout_s=300.0, log_requests=False))
    with serve(app) as port, httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=300) as c:
        imported = c.post("/api/models/import", json={"format": "urdf", "source": published_arm(1, 3, prismatic=1),
                                                      "parameters": "numeric"})
        assert imported.status_code == 200, imported.text
        model = imported.json()["model"]
        assert c.post("/api/derive", json={"model": model, "detail": "outline"}).status_code == 200
        r = c.post("/api/simulate", json={"model": model, "q0": [0.3, -0.2, 0.05], "qdot0": [0.0, 0.0, 0.0],
                                          "t_final": 0.5, "dt": 0.01, "integrator": "rk4"})
        assert r.status_code == 200, r.text
        assert len(r.json()["t"]) == 51
        service = app.state.service
        assert service.stats["unpickled"] == 1
        d = service.derive(model)
        assert not d.deferred_loaded and "coordinates" in d.compiled and not d.compiled["coordinates"].built("h")
