"""A tree with a mimic joint on the recursive path everywhere (issue 23, h63): the 3D scene's
motion (``scene/motion.py``) and a batch simulate of at least ``batch_min`` states
(``core/numeric/driver.py``), both against the symbolic path.

The reference is the symbolic path of the same derivation: for the scene, the motion's own
``numeric.accelerations`` (the lambdified M, h and A, the KKT system by ``np.linalg.solve``, the
scene's Baumgarte terms) and K, V lambdified; for the batch, the generated Python loop on numpy
columns (its own M, h, A and LDLᵀ KKT solve). Every state, multiplier and energy equals the
reference to 1e-9; the recursive path builds no symbolic M, h, K or V (the scene) and prints no
stage code of the model (the batch), which took minutes for the Panda.
"""

from __future__ import annotations

import numpy as np
import pytest

from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.numeric.compiled import compile_numeric
from lagrangelab.core.numeric.loop_choice import native_key
from lagrangelab.core.numeric.simulation import DEFAULT_POLICY, PYTHON_LOOP, parse_inputs, simulate
from lagrangelab.core.symbolic.derivation import derive_equations
from lagrangelab.scene.motion import MechanismMotion
from urdf_published import published_arm

INPUTS = ["sin(t)", "0.1*joint_1", "-0.2*joint_2_dot", "0.5", "0"]


@pytest.fixture(scope="module")
def derived():
    """published_arm(0, 3, fingers=True): 3 joints and two fingers, the second a mimic of the
    first (q_f2 − q_f1 = 0), imported with numeric parameters."""
    data, _ = import_urdf(published_arm(0, 3, fingers=True), parameters="numeric")
    return derive_equations(load_model(data))


class _Service:
    """What a scene's motion asks of the service: the derivation and its numerics."""

    def __init__(self, d) -> None:
        self.d = d

    def derive(self, spec):
        return self.d

    def numeric(self, spec, params=None):
        return compile_numeric(self.d, self.d.model.defaults(dict(params or {})))


def _close(a, b, tol: float = 1e-9) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and float(np.abs(a - b).max(initial=0.0)) <= tol * max(float(np.abs(b).max(initial=0.0)), 1.0)


def test_the_scene_motion_of_a_mimic_arm_equals_the_symbolic_one(derived):
    """From a start off the mimic (q_f2 − q_f1 = 3 mm) under inputs, 150 physics steps of the
    scene's motion on the tree equal the symbolic KKT solve's step by step (q, q̇, λ, K, V), the
    scene's Baumgarte terms pull the fingers onto the constraint, and no symbolic M, h, K, V is
    built for it."""
    motions = [MechanismMotion("arm", svc=_Service(derived)) for _ in range(2)]
    tree, ref = motions
    assert tree.tree is not None and tree.constrained and tree.stabilization > 0
    ref.tree = None  # the symbolic path: numeric.accelerations, the lambdified K and V
    q0, qd0, u = np.array([0.3, -0.5, 0.7, 0.01, 0.013]), np.array([0.5, 0.2, -0.3, 0.02, 0.01]), np.array([0.4, -0.2, 0.1, 0.3, 0.0])
    for mo in motions:
        mo.reset(q0, qd0)
        mo.u = u.copy()
    trail = []
    for _ in range(150):
        tree.step()
        trail.append((tree.q.copy(), tree.qd.copy(), tree.multipliers.copy(), tree.energies()))
    assert not any(tree.numeric.core.built(f) for f in ("Mflat", "hflat", "K", "V"))
    for q, qd, lam, kv in trail:
        ref.step()
        assert _close(q, ref.q) and _close(qd, ref.qd) and _close(lam, ref.multipliers) and _close(kv, ref.energies())
    assert tree.multipliers.shape == (1,) and abs(tree.multipliers[0]) > 0
    assert abs(tree.q[4] - tree.q[3]) < 0.1 * abs(q0[4] - q0[3])  # the drift decays (about 1/ω)


@pytest.mark.parametrize("stab, finger", [(0.0, 0.01), (10.0, 0.013)], ids=["on-the-constraint", "stabilized-from-off-it"])
@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_a_batch_of_a_mimic_arm_takes_the_recursive_path(derived, stab, finger, integrator):
    """``batch_min`` states: the tree's compiled loop over the batch (no stage code of the model
    printed), every array of the answer equal to the generated Python loop's to 1e-9."""
    num = compile_numeric(derived, derived.model.defaults())
    B = DEFAULT_POLICY.batch_min
    rng = np.random.default_rng(7)
    Q0 = np.concatenate([rng.uniform(-0.5, 0.5, (B, 3)), np.full((B, 1), 0.01), np.full((B, 1), finger)], axis=1)
    V0 = np.concatenate([rng.uniform(-0.3, 0.3, (B, 3)), np.full((B, 2), 0.02)], axis=1)
    kw = {"t_final": 0.2, "dt": 1e-3, "samples": 11, "integrator": integrator, "stabilization": stab}
    notes: dict[str, str] = {}
    ours = simulate(num, Q0.tolist(), V0.tolist(), INPUTS, notes=notes, **kw)
    assert notes["path"] == "tree"
    assert native_key(integrator, parse_inputs(num, INPUTS), None, bool(stab)) not in num.core.sources  # (no stage code printed)
    ref = simulate(num, Q0.tolist(), V0.tolist(), INPUTS, policy=PYTHON_LOOP, notes=notes, **kw)
    assert notes["path"] == "python"
    assert set(ours) == set(ref) and {"multipliers", "constraint_residual", "constraint_rate_residual"} <= set(ours)
    for key in ref:
        assert _close(ours[key], ref[key]), key

