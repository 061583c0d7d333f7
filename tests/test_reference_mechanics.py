"""The engine's derivations of the built-in models against independent references.

Two references for every built-in: ``sympy.physics.mechanics.LagrangesMethod`` over systems
rebuilt by hand in ``mechanics_reference.py`` (gravity, springs and dampers as applied forces, so
the engine's potential and Rayleigh routes are checked against plain virtual work), and the
closed forms of the textbooks (pendulum, mass-spring-damper, Spong's two-link arm, the slides'
point-mass arm, the cart-pole, the mobile robot's body). Comparisons are exact zero tests
(``simplify(expand(TR8(diff))) == 0``, with a 30-digit random-point fallback for big entries).

The built-in robots read from URDF files (``robots/index.json``) have pinocchio as their
reference instead: ``pin.buildModelFromXML`` of the same file, with the gravity the index
declares; ``crba`` against M, ``rnea`` against the bias, g and inverse dynamics, ``aba`` against
forward dynamics, and pinocchio's kinetic and potential energy, at random states to 1e-9. The
double pendulum also against its closed form by hand.
"""

from __future__ import annotations

from functools import cache
from importlib import resources

import numpy as np
import pytest
import sympy as sp
from fastapi.testclient import TestClient

from lagrangelab.app.service import ModelService
from lagrangelab.core.model.builtin import builtin_data, builtin_ids, builtin_robots
from lagrangelab.core.model.expressions import parse_expression
from mechanics_reference import (
    REFERENCES,
    R,
    assert_identically_zero,
    plain_symbols,
    spong_two_link,
)
from shared import builtin_params, shared_service

KNOWN = [mid for mid in REFERENCES if mid in builtin_ids()]
#: the same, with the costly three-link arm marked slow and a reference (for the entry-by-entry
#: comparisons; `pytest -m reference` runs it)
KNOWN_SLOW_3 = [pytest.param(mid, marks=[pytest.mark.slow, pytest.mark.reference]) if mid == "three_link_arm" else mid
                for mid in KNOWN]


@cache
def reference(model_id: str):
    return REFERENCES[model_id]()


def derived(model_id: str):
    return shared_service().derive(model_id)


def _eom_in_engine_convention(model_id: str) -> sp.Matrix:
    """LM's eom with LM's multiplier λ_LM = −λ (LM writes +Aᵀλ_LM on the left, the engine −Aᵀλ)."""
    ref = reference(model_id)
    eom = ref.eom
    if "lam" in ref.extra:
        names = [c.name for c in derived(model_id).model.constraints]
        eom = eom.xreplace({lam: -R(name) for lam, name in zip(ref.extra["lam"], names)})
    return eom


#: the built-ins read from URDF files; the trees among them are checked against pinocchio on the
#: same file here, the planar bases (a wheeled robot as one floating planar body) in test_urdf_planar.py
URDF_BUILTINS = list(builtin_robots())
URDF_TREES = [mid for mid in URDF_BUILTINS if "links" in builtin_data(mid)]


def test_every_builtin_has_a_reference() -> None:
    unknown = sorted(set(builtin_ids()) - set(REFERENCES) - set(URDF_BUILTINS))
    assert not unknown, f"no hand-built reference in mechanics_reference.py (nor a URDF for pinocchio) for {unknown}"


@pytest.mark.parametrize("model_id", KNOWN)
def test_mass_matrix_matches_lagranges_method(model_id: str) -> None:
    d, ref = derived(model_id), reference(model_id)
    n = d.model.n
    assert d.mass_matrix.shape == (n, n)
    for i in range(n):
        for j in range(n):
            assert_identically_zero(d.mass_matrix[i, j] - ref.mass_matrix[i, j], f"{model_id} M[{i + 1},{j + 1}]")


@pytest.mark.parametrize("model_id", KNOWN)
def test_equations_match_lagranges_method(model_id: str) -> None:
    """equations[k] is what equals the k-th input; LM's eom carries every applied force."""
    d = derived(model_id)
    eom = _eom_in_engine_convention(model_id)
    for k in range(d.model.n):
        assert_identically_zero(d.equations[k] - eom[k], f"{model_id} equation {k + 1}")


@pytest.mark.parametrize("model_id", KNOWN)
def test_forcing_matches_lagranges_method(model_id: str) -> None:
    """The bias h = C q̇ + g + ∂D/∂q̇ − Q equals LM's eom at q̈ = 0 (and λ = 0)."""
    d = derived(model_id)
    _, _, qdd = plain_symbols(d.model.coordinate_names)
    zero = {s: 0 for s in qdd} | {s: 0 for s in d.multipliers}
    eom = _eom_in_engine_convention(model_id).xreplace(zero)
    h = d.bias_vector
    for k in range(d.model.n):
        assert_identically_zero(h[k] - eom[k], f"{model_id} bias {k + 1}")
        # and M q̈ + h is the whole left side
    qddv = sp.Matrix(qdd)
    whole = d.mass_matrix * qddv + h - (d.constraint_matrix.T * sp.Matrix(d.multipliers) if d.multipliers else sp.zeros(d.model.n, 1))
    for k in range(d.model.n):
        assert_identically_zero(whole[k] - d.equations[k], f"{model_id} M q̈ + h vs equation {k + 1}")


@pytest.mark.parametrize("model_id", KNOWN)
def test_kinetic_energy_matches_reference(model_id: str) -> None:
    assert_identically_zero(derived(model_id).kinetic_energy - reference(model_id).kinetic_energy, f"{model_id} K")


# ---- closed forms by hand -------------------------------------------------------------------------


def test_pendulum_closed_form() -> None:
    d = derived("pendulum")
    m, l, g, th, thdd = R("m"), R("l"), R("g"), R("theta"), R("theta_ddot")
    assert_identically_zero(d.equations[0] - (m * l**2 * thdd + m * g * l * sp.sin(th)))
    assert_identically_zero(d.mass_matrix[0, 0] - m * l**2)
    assert_identically_zero(d.gravity_vector[0] - m * g * l * sp.sin(th))
    assert d.coriolis_matrix[0, 0] == 0
    assert_identically_zero(d.potential_energy - (-m * g * l * sp.cos(th)))


def test_mass_spring_damper_closed_form() -> None:
    d = derived("mass_spring_damper")
    m, b, k, x, xd, xdd = (R(s) for s in ("m", "b", "k", "x", "x_dot", "x_ddot"))
    assert_identically_zero(d.equations[0] - (m * xdd + b * xd + k * x))
    assert d.mass_matrix == sp.Matrix([[m]])
    assert_identically_zero(d.gravity_vector[0] - k * x)  # g(q) = ∂V/∂q includes the spring
    assert_identically_zero(d.damping_vector[0] - b * xd)


def test_two_link_arm_matches_spong() -> None:
    d, s = derived("two_link_arm"), spong_two_link()
    for i in range(2):
        assert_identically_zero(d.gravity_vector[i] - s["g"][i], f"g{i + 1}")
        assert_identically_zero(d.equations[i] - s["equations"][i], f"equation {i + 1}")
        for j in range(2):
            assert_identically_zero(d.mass_matrix[i, j] - s["M"][i, j], f"M{i + 1}{j + 1}")
            assert_identically_zero(d.coriolis_matrix[i, j] - s["C"][i, j], f"C{i + 1}{j + 1}")
            for k in range(2):
                assert_identically_zero(d.christoffel[i][j][k] - s["christoffel"][i][j][k], f"c_{i + 1}{j + 1}{k + 1}")
    assert_identically_zero(d.kinetic_energy - s["K"], "K")
    assert_identically_zero(d.potential_energy - s["V"], "V")


def test_two_link_point_masses_matches_the_slides() -> None:
    """Point masses at the elbow and the tip: M11 = (m1 + m2) l1² + m2 l2² + 2 m2 l1 l2 cos q2, ..."""
    d = derived("two_link_point_masses")
    m1, m2, l1, l2, g = (R(n) for n in ("m1", "m2", "l1", "l2", "g"))
    (q1, q2), (qd1, qd2), _ = plain_symbols(["q1", "q2"])
    M = sp.Matrix([
        [(m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * sp.cos(q2), m2 * l2**2 + m2 * l1 * l2 * sp.cos(q2)],
        [m2 * l2**2 + m2 * l1 * l2 * sp.cos(q2), m2 * l2**2],
    ])
    h = -m2 * l1 * l2 * sp.sin(q2)
    C = sp.Matrix([[h * qd2, h * (qd1 + qd2)], [-h * qd1, 0]])
    gv = sp.Matrix([(m1 + m2) * g * l1 * sp.cos(q1) + m2 * g * l2 * sp.cos(q1 + q2), m2 * g * l2 * sp.cos(q1 + q2)])
    for i in range(2):
        assert_identically_zero(d.gravity_vector[i] - gv[i])
        for j in range(2):
            assert_identically_zero(d.mass_matrix[i, j] - M[i, j])
            assert_identically_zero(d.coriolis_matrix[i, j] - C[i, j])


def test_cart_pole_textbook_equations() -> None:
    """θ from the upward vertical, pole centre at (x − lp sin θ, lp cos θ):

    (mc + mp) ẍ − mp lp cos θ θ̈ + mp lp sin θ θ̇² = F,
    (Ip + mp lp²) θ̈ − mp lp cos θ ẍ − mp g lp sin θ = τ.
    """
    d = derived("cart_pole")
    mc, mp, lp, Ip, g = (R(n) for n in ("mc", "mp", "lp", "Ip", "g"))
    (_x, th), (_xd, thd), (xdd, thdd) = plain_symbols(["x", "theta"])
    e1 = (mc + mp) * xdd - mp * lp * sp.cos(th) * thdd + mp * lp * sp.sin(th) * thd**2
    e2 = (Ip + mp * lp**2) * thdd - mp * lp * sp.cos(th) * xdd - mp * g * lp * sp.sin(th)
    assert_identically_zero(d.equations[0] - e1, "cart equation")
    assert_identically_zero(d.equations[1] - e2, "pole equation")
    assert [str(u) for u in d.model.inputs] == ["F", "tau"]


def test_mobile_robot_mass_matrix_closed_form() -> None:
    d = derived("mobile_robot")
    m, Iz, xb, yb, psi = R("m"), R("I_z"), R("x_bc"), R("y_bc"), R("psi")
    a = -m * (xb * sp.sin(psi) + yb * sp.cos(psi))
    b = m * (xb * sp.cos(psi) - yb * sp.sin(psi))
    M = sp.Matrix([[m, 0, a], [0, m, b], [a, b, Iz + m * (xb**2 + yb**2)]])
    for i in range(3):
        for j in range(3):
            assert_identically_zero(d.mass_matrix[i, j] - M[i, j])


# ---- "reads like a textbook" ----------------------------------------------------------------------


def test_two_link_m11_reads_like_the_textbook(client: TestClient, service: ModelService) -> None:
    body = client.post("/api/derive", json={"model": "two_link_arm"}).json()
    model = service.load("two_link_arm")[1]
    text = body["mass_matrix"]["sympy"][0][0]
    m11 = parse_expression(text, model.symbols)
    m1, m2, l1, lc1, lc2, I1, I2, q2 = (R(n) for n in ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2", "q2"))
    compact = I1 + I2 + m1 * lc1**2 + m2 * (l1**2 + 2 * l1 * lc2 * sp.cos(q2) + lc2**2)
    assert m11 == compact, f"M11 is not in the collected textbook form: {text}"
    assert "cos(q2)" in text
    assert "sin(q1)" not in text and "cos(q1)" not in text
    m12 = parse_expression(body["mass_matrix"]["sympy"][0][1], model.symbols)
    assert m12 == I2 + m2 * (l1 * lc2 * sp.cos(q2) + lc2**2)


@pytest.mark.parametrize("model_id", KNOWN)
def test_mass_matrix_no_larger_than_lagranges_method(model_id: str) -> None:
    d, ref = derived(model_id), reference(model_id)
    raw = ref.extra["raw_mass_matrix"]
    assert sp.count_ops(d.mass_matrix) <= sp.count_ops(raw), (
        f"{model_id}: engine M has {sp.count_ops(d.mass_matrix)} operations, LM's raw M {sp.count_ops(raw)}"
    )
    # no absolute angle survives in a planar arm's M (only relative angles matter)
    if model_id in ("two_link_arm", "three_link_arm", "two_link_point_masses"):
        assert not d.mass_matrix.has(sp.sin(R("q1")), sp.cos(R("q1")))


def test_the_zero_test_can_fail() -> None:
    """The references are only worth something if a near miss is refuted."""
    from mechanics_reference import is_identically_zero

    q2, m2, l1, lc2 = R("q2"), R("m2"), R("l1"), R("lc2")
    assert not is_identically_zero(m2 * l1 * lc2 * (sp.cos(q2) - sp.cos(q2) ** 2))
    assert not is_identically_zero(sp.sin(q2) ** 2 - sp.sin(2 * q2) / 2)
    assert is_identically_zero(sp.sin(q2) ** 2 + sp.cos(q2) ** 2 - 1)
    assert is_identically_zero(sp.cos(R("q1")) * sp.cos(R("q1") + q2) + sp.sin(R("q1")) * sp.sin(R("q1") + q2) - sp.cos(q2))


@pytest.mark.slow
@pytest.mark.reference
def test_planar_arm_generator_matches_lagranges_method(service: ModelService) -> None:
    """``planar_arm(4)`` (the benchmark family) against the hand-built 4-link arm."""
    from lagrangelab.core.model.builtin import planar_arm
    from mechanics_reference import _arm

    d = service.derive(planar_arm(4))
    ref = _arm(4)
    for i in range(4):
        assert_identically_zero(d.equations[i] - ref.eom[i], f"equation {i + 1}")
        for j in range(i, 4):
            assert_identically_zero(d.mass_matrix[i, j] - ref.mass_matrix[i, j], f"M{i + 1}{j + 1}")


@pytest.mark.parametrize("model_id", KNOWN_SLOW_3)
def test_coriolis_matrix_from_christoffel_symbols_of_the_reference(model_id: str) -> None:
    """C_kj = Σ_i ½(∂M_kj/∂q_i + ∂M_ki/∂q_j − ∂M_ij/∂q_k) q̇_i from LM's M, entry by entry,
    and the engine's symbols are symmetric in their first two indices."""
    d, ref = derived(model_id), reference(model_id)
    n = d.model.n
    q, qd, _ = plain_symbols(d.model.coordinate_names)
    M = ref.mass_matrix
    for k in range(n):
        for j in range(n):
            c = [(M[k, j].diff(q[i]) + M[k, i].diff(q[j]) - M[i, j].diff(q[k])) / 2 for i in range(n)]
            assert_identically_zero(d.coriolis_matrix[k, j] - sum(ci * qd[i] for i, ci in enumerate(c)), f"{model_id} C[{k + 1},{j + 1}]")
            for i in range(n):
                assert_identically_zero(d.christoffel[i][j][k] - c[i], f"{model_id} c_{i + 1}{j + 1}{k + 1}")


@pytest.mark.parametrize("model_id", KNOWN_SLOW_3)
def test_lagrangian_parts_match_the_reference(model_id: str) -> None:
    """V, L, ∂L/∂q̇, d/dt ∂L/∂q̇ and ∂L/∂q (the check targets) from the reference's K − V."""
    from sympy.physics.mechanics import dynamicsymbols

    from mechanics_reference import to_plain

    d, ref = derived(model_id), reference(model_id)
    names = d.model.coordinate_names
    dyn = [ref.extra["dyn"][c] for c in names]
    Ld = ref.extra["lagrangian_dyn"]
    t = dynamicsymbols._t
    assert_identically_zero(d.potential_energy - ref.potential_energy, f"{model_id} V")
    assert_identically_zero(d.lagrangian - to_plain(Ld, dyn, names), f"{model_id} L")
    for k, qk in enumerate(dyn):
        p = Ld.diff(qk.diff(t))
        assert_identically_zero(d.partial_qdot[k] - to_plain(p, dyn, names), f"{model_id} dL/dq{k + 1}_dot")
        assert_identically_zero(d.time_derivative[k] - to_plain(p.diff(t), dyn, names), f"{model_id} d/dt dL/dq{k + 1}_dot")
        assert_identically_zero(d.partial_q[k] - to_plain(Ld.diff(qk), dyn, names), f"{model_id} dL/dq{k + 1}")


# ---- the URDF robots against pinocchio -------------------------------------------------------------

GRAVITY_AXES = {"-z": np.array([0.0, 0.0, -1.0]), "-y": np.array([0.0, -1.0, 0.0])}


def _pinocchio(model_id: str):
    """pinocchio's model of the robot's own URDF file, with the gravity its index entry declares,
    and the map from the engine's q to pinocchio's configuration (a continuous joint is
    (cos q, sin q) there)."""
    import pinocchio as pin

    entry = builtin_robots()[model_id]
    text = (resources.files("lagrangelab.core.model") / "robots" / entry["file"]).read_text()
    pm = pin.buildModelFromXML(text)
    pm.gravity.linear = GRAVITY_AXES[entry["gravity"]] * builtin_data(model_id)["parameters"]["g"]
    joints = list(pm.joints)[1:]
    assert [pm.names[k + 1] for k in range(len(joints))] == builtin_data(model_id)["coordinates"]
    assert all(j.nv == 1 for j in joints)

    def config(q: np.ndarray) -> np.ndarray:
        return np.concatenate([[np.cos(x), np.sin(x)] if j.nq == 2 else [x] for j, x in zip(joints, q)])

    return pin, pm, pm.createData(), config


@pytest.mark.parametrize("model_id", builtin_params(URDF_TREES))
def test_urdf_builtin_matches_pinocchio(model_id: str) -> None:
    pin, pm, data, config = _pinocchio(model_id)
    num = shared_service().numeric(model_id)
    n = pm.nv
    rng = np.random.default_rng(2024)
    for _ in range(5):
        q, v, a, tau = (rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n),
                        rng.uniform(-5, 5, n))
        qp, zero = config(q), np.zeros(n)
        Mp = pin.crba(pm, data, qp)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        np.testing.assert_allclose(num.mass_matrix(q), Mp, rtol=1e-9, atol=1e-10, err_msg=f"{model_id} M")
        np.testing.assert_allclose(num.gravity(q), pin.rnea(pm, data, qp, zero, zero), rtol=1e-9, atol=1e-10,
                                   err_msg=f"{model_id} g")
        np.testing.assert_allclose(num.bias(q, v), pin.rnea(pm, data, qp, v, zero), rtol=1e-9, atol=1e-10,
                                   err_msg=f"{model_id} C q̇ + g")
        np.testing.assert_allclose(num.inverse(q, v, a), pin.rnea(pm, data, qp, v, a), rtol=1e-9, atol=1e-10,
                                   err_msg=f"{model_id} inverse dynamics")
        np.testing.assert_allclose(num.forward(q, v, tau), pin.aba(pm, data, qp, v, tau), rtol=1e-9, atol=1e-9,
                                   err_msg=f"{model_id} forward dynamics")
        assert num.kinetic_energy(q, v) == pytest.approx(pin.computeKineticEnergy(pm, data, qp, v), rel=1e-9, abs=1e-12)
        assert num.potential_energy(q) == pytest.approx(pin.computePotentialEnergy(pm, data, qp), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("model_id", builtin_params(URDF_TREES))
def test_urdf_builtin_inverse_dynamics_endpoint_is_rnea(client: TestClient, model_id: str) -> None:
    """``POST /api/inverse-dynamics`` by id (the route a lesson uses) gives pinocchio's τ."""
    pin, pm, data, config = _pinocchio(model_id)
    n = pm.nv
    traj = [f"{0.3 * (k + 1)}*sin({1 + 0.5 * k}*t)" for k in range(n)]
    r = client.post("/api/inverse-dynamics", json={"model": model_id, "trajectory": traj, "t_final": 0.5, "dt": 0.25})
    assert r.status_code == 200, r.text
    body = r.json()
    for q, v, a, tau in zip(body["q"], body["qdot"], body["qddot"], body["tau"]):
        np.testing.assert_allclose(tau, pin.rnea(pm, data, config(np.array(q)), np.array(v), np.array(a)), rtol=1e-9, atol=1e-9)


def test_double_pendulum_closed_form() -> None:
    """Link i turns about y by the absolute angle q1 (+ q2); its mass m_i sits at c_i along the
    link's z axis (negative: hanging), the elbow at d = q2_z along link 1's z axis. With the
    positions (c sin θ, 0, c cos θ),

        M11 = I1 + I2 + m1 c1² + m2 (d² + c2² + 2 d c2 cos q2),
        M12 = I2 + m2 (c2² + d c2 cos q2),   M22 = I2 + m2 c2²,
        g1 = −(m1 c1 + m2 d) g sin q1 − m2 c2 g sin(q1 + q2),   g2 = −m2 c2 g sin(q1 + q2),

    I_i the inertia about the y axis through the centre (V = Σ m_i g z_i)."""
    d = derived("double_pendulum")
    m1, m2, c1, c2, l1, I1, I2, g = (R(n) for n in ("m_link1", "m_link2", "cz_link1", "cz_link2", "q2_z", "Iyy_link1",
                                                    "Iyy_link2", "g"))
    q1, q2 = R("q1"), R("q2")
    M = sp.Matrix([
        [I1 + I2 + m1 * c1**2 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * sp.cos(q2)), I2 + m2 * (c2**2 + l1 * c2 * sp.cos(q2))],
        [I2 + m2 * (c2**2 + l1 * c2 * sp.cos(q2)), I2 + m2 * c2**2],
    ])
    gv = sp.Matrix([-(m1 * c1 + m2 * l1) * g * sp.sin(q1) - m2 * c2 * g * sp.sin(q1 + q2), -m2 * c2 * g * sp.sin(q1 + q2)])
    for i in range(2):
        assert_identically_zero(d.gravity_vector[i] - gv[i], f"g{i + 1}")
        for j in range(2):
            assert_identically_zero(d.mass_matrix[i, j] - M[i, j], f"M{i + 1}{j + 1}")
    V = m1 * g * c1 * sp.cos(q1) + m2 * g * (l1 * sp.cos(q1) + c2 * sp.cos(q1 + q2))
    assert_identically_zero(d.potential_energy - V, "V")
