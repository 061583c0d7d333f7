"""Issue 21's errata: each claim the lessons now make is computed here with the engine.

Every test derives or simulates the quantity a corrected sentence talks about and checks that the
lesson states the computed fact (and no longer the old, wrong one). The helpers read the lesson
files directly, whitespace-insensitively, so a test and its sentence stay together.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
import yaml

from lagrangelab.app.service import ModelService
from lagrangelab.core.numeric.simulation import inverse_dynamics, simulate, speed_state
from lesson_text import FENCE, LESSONS
from lesson_text import blocks as _blocks
from lesson_text import flat as _flat
from lesson_text import lesson_path as _path
from lesson_text import says as _says


def _text(slug: str) -> str:
    return _flat(_path(slug).read_text(encoding="utf-8"))


def _plot(slug: str, title: str) -> dict:
    (found,) = [b for b in _blocks(slug, "plot") if b.get("title") == title]
    return found


def _concept(concept_id: str) -> dict:
    for path in LESSONS.glob("*.md"):
        for m in FENCE.finditer(path.read_text(encoding="utf-8")):
            if m.group(1) == "concept":
                body = yaml.safe_load(m.group(2))
                if body.get("id") == concept_id:
                    return body
    raise AssertionError(f"no concept check {concept_id!r}")


def _explanations(body: dict) -> list[str]:
    if "choices" in body:
        return [c["explain"] for c in body["choices"]]
    return [body["explain_true"], body["explain_false"]]


def _symbol(d, name: str) -> sp.Symbol:
    everything = list(d.model.q) + list(d.model.qd) + list(d.model.parameters)
    (found,) = [s for s in everything if str(s) == name]
    return found


# ---- (1) the power of C q̇ -----------------------------------------------------------------------

#: Phrases that teach "C q̇ does no work" (the misconception of issue 21).
NO_WORK = re.compile(
    r"(do(es)? no net work|zero net power|net power is zero|power is zero in total|"
    r"redistribute energy between the joints|only moves kinetic energy between|"
    r"forces \$C\\dot q\$ do no|never add or remove energy)",
    re.I,
)


def _coriolis_power(service: ModelService, model: str) -> tuple[sp.Expr, sp.Expr, sp.Matrix]:
    d = service.derive(model)
    qd = sp.Matrix(d.model.qd)
    M = d.mass_matrix
    Mdot = sum((M.diff(q) * v for q, v in zip(d.model.q, d.model.qd)), sp.zeros(*M.shape))
    power = sp.expand(sp.expand_trig((qd.T * d.coriolis_matrix * qd)[0, 0]))
    half = sp.expand(sp.expand_trig((qd.T * Mdot * qd)[0, 0] / 2))
    return power, half, qd


def test_coriolis_power_is_half_qdot_mdot_qdot_and_not_zero(service: ModelService) -> None:
    """q̇ᵀC q̇ − ½ q̇ᵀṀ q̇ ≡ 0 but q̇ᵀC q̇ ≢ 0; for the two-link arm it is −m₂ l₁ l_c2 sin q₂ q̇₁ q̇₂ (q̇₁ + q̇₂)."""
    for model in ("two_link_arm", "three_link_arm", "cart_pole"):
        power, half, _ = _coriolis_power(service, model)
        assert sp.simplify(power - half) == 0, model
        assert sp.simplify(power) != 0, model
    d = service.derive("two_link_arm")
    power, _, _ = _coriolis_power(service, "two_link_arm")
    q2, q1d, q2d = (_symbol(d, n) for n in ("q2", "q1_dot", "q2_dot"))
    m2, l1, lc2 = (_symbol(d, n) for n in ("m2", "l1", "lc2"))
    assert sp.simplify(power - (-m2 * l1 * lc2 * sp.sin(q2) * q1d * q2d * (q1d + q2d))) == 0
    formula = r"$-m_2 l_1 l_{c2}\sin q_2\,\dot q_1\dot q_2(\dot q_1 + \dot q_2)$"
    _says("notation", formula, r"$\dot q^\top C\dot q = \tfrac12\dot q^\top\dot M\dot q$")
    _says("canonical-form", r"two-link arm $-m_2 l_1 l_{c2}\sin q_2\,\dot q_1\dot q_2(\dot q_1 + \dot q_2)$")
    _says("canonical-form", r"\dot E = \dot q^\top\tau")


def test_coriolis_power_changes_sign_along_a_free_motion(service: ModelService) -> None:
    """Along the energy plot's motion q̇ᵀC q̇ takes both signs and equals ½ q̇ᵀṀ q̇ sample by sample,
    while E stays constant: the velocity terms have power, and it cancels in Ė."""
    (plot,) = [b for b in _blocks("canonical-form", "plot") if b.get("kind") == "energy"]
    run = simulate(service.numeric("two_link_arm"), plot["q0"], plot["qdot0"], t_final=plot["t_final"],
                   dt=plot["dt"], integrator=plot["integrator"])
    d = service.derive("two_link_arm")
    power, half, _ = _coriolis_power(service, "two_link_arm")
    args = list(d.model.q) + list(d.model.qd)
    values = d.model.defaults(None)
    f_power = sp.lambdify(args, power.subs(values), "numpy")
    f_half = sp.lambdify(args, half.subs(values), "numpy")
    P = np.array([f_power(*q, *v) for q, v in zip(run["q"], run["qdot"])], dtype=float)
    H = np.array([f_half(*q, *v) for q, v in zip(run["q"], run["qdot"])], dtype=float)
    np.testing.assert_allclose(P, H, atol=1e-9)
    assert P.min() < -0.1 and P.max() > 0.1  # not zero: both signs, of a visible size
    assert np.ptp(run["energy"]) < 1e-4 * np.max(np.abs(run["energy"]))


def test_l11_power_plot_draws_both_sides_and_they_change_sign(service: ModelService) -> None:
    """The lesson-11 plot itself: its two quantities, evaluated by the engine along its own motion, are
    the same curve (q̇ᵀC q̇ = ½ q̇ᵀṀ q̇) and take both signs, as its text says."""
    from lagrangelab.core.numeric.state_names import evaluate_quantities

    plot = _plot("canonical-form", "The power of the velocity terms against half the quadratic form of Ṁ, free swing")
    num = service.numeric(plot["model"])
    run = simulate(num, plot["q0"], plot["qdot0"], t_final=plot["t_final"], dt=plot["dt"], integrator=plot["integrator"])
    out = evaluate_quantities(num, plot["quantities"], run)
    a, b = (np.asarray(out[name]) for name in plot["series"])
    np.testing.assert_allclose(a, b, atol=1e-9)
    assert a.min() < -0.1 and a.max() > 0.1
    _says("canonical-form", "The two curves lie on top of each other", "and they change sign")


def test_no_lesson_or_step_text_says_c_qdot_does_no_work(service: ModelService) -> None:
    for path in sorted(LESSONS.glob("*.md")):
        found = NO_WORK.search(_flat(path.read_text(encoding="utf-8")))
        assert found is None, f"{path.name}: {found.group(0)!r}"
    for model in (m["id"] for m in service.list_models()):  # every step text of every built-in
        for step in service.derive_json(model)["steps"]:
            found = NO_WORK.search(_flat(step["text"]))
            assert found is None, f"{model} {step['id']}: {found.group(0)!r}"
    for model in ("two_link_arm", "cart_pole", "pendulum"):
        (step,) = [s for s in service.derive_json(model)["steps"] if s["id"] == "skew_symmetry"]
        assert NO_WORK.search(step["text"]) is None, model
        assert r"\dot q^\top C\dot q = \tfrac12\dot q^\top\dot M\dot q" in step["text"]
        assert r"\dot E = \dot q^\top\tau" in step["text"]
    for concept in ("l01-coriolis-energy", "l11-energy-without-input"):
        for text in _explanations(_concept(concept)):
            assert NO_WORK.search(_flat(text)) is None, concept
    wrong = next(c for c in _concept("l01-coriolis-energy")["choices"] if c.get("claim") == "depends")
    assert r"is not zero" in _flat(wrong["explain"])
    decays = next(c for c in _concept("l11-energy-without-input")["choices"] if c.get("claim") == "decays")
    assert "changes sign along a motion" in _flat(decays["explain"])


# ---- (2) lesson 6: the links' force on the elbow mass ------------------------------------------


def test_l06_the_links_push_the_elbow_mass_with_m1_a_minus_m1_g(service: ModelService) -> None:
    d = service.derive("two_link_point_masses")
    values = d.model.defaults(None)
    at = {d.model.q[0]: 0.4, d.model.q[1]: 1.1}
    M = d.mass_matrix.subs(at).subs(values)
    qdd = M.LUsolve(-d.gravity_vector.subs(at).subs(values))  # released from rest, τ = 0
    a_A = (d.jacobians[0].subs(at).subs(values) * qdd)[:2, 0]
    m1, g = float(values[_symbol(d, "m1")]), float(values[_symbol(d, "g")])
    links = m1 * a_A - m1 * sp.Matrix([0, -g])  # Newton for the elbow mass: m1 a = m1 g + F_links
    assert links.norm() > 1.0
    (right,) = [c for c in _concept("l06-each-term")["choices"] if c.get("correct")]
    text = _flat(right["explain"])
    assert r"$F_{\text{links}} = m_1 a_A - m_1\mathbf g$" in text
    assert r"$m_1\mathbf g - m_1 a_A$ is the force the links exert" not in text
    assert len(_concept("l06-each-term")["choices"]) >= 3


# ---- (3) lesson 14: the Acrobot's energy is not monotone -----------------------------------------


def test_l14_acrobot_energy_peaks_near_7_4_s_and_ends_lower(service: ModelService) -> None:
    (plot,) = [b for b in _blocks("acrobot", "plot") if b.get("kind") == "energy"]
    run = simulate(service.numeric("two_link_arm"), plot["q0"], plot["qdot0"], plot["inputs"],
                   t_final=plot["t_final"], dt=plot["dt"], integrator=plot["integrator"])
    gain = run["energy"] - run["energy"][0]
    peak = int(np.argmax(gain))
    assert gain[peak] == pytest.approx(28.3, abs=0.15) and run["t"][peak] == pytest.approx(7.4, abs=0.1)
    assert gain[-1] == pytest.approx(25.6, abs=0.15)
    assert np.max(np.maximum.accumulate(gain) - gain) > 2.0  # it falls back by joules: not monotone
    _says("acrobot", "It is not monotone.", "It peaks about 28.3 J above its start near $t = 7.4$ s",
          "ends about 25.6 J above it at 10 s")
    assert "rises by more than 25 J" not in _text("acrobot")
    assert "climbs by more than 25 J" not in _text("acrobot")


# ---- (4) lesson 1: the light pendulum is flung over the top below about 0.78 kg ------------------


def test_l01_light_pendulum_flung_over_below_about_0_78_kg(service: ModelService) -> None:
    (plot,) = [b for b in _blocks("what-dynamics-adds", "plot") if b.get("kind") == "inverse"]
    model = service.numeric(plot["model"])

    def reach(m: float) -> float:
        """The largest |θ| (in turns of π) of the robot with bob m driven by the 1 kg torques."""
        out = inverse_dynamics(model, plot["trajectory"], t_final=plot["t_final"], dt=plot["dt"], round_trip=True,
                               plant=service.numeric(plot["model"], {"m": m}))
        return float(np.max(np.abs(np.asarray(out["round_trip"]["q"])[:, 0]))) / np.pi

    masses = np.round(np.arange(0.50, 1.0001, 0.01), 2)
    reached = {float(m): reach(float(m)) for m in masses}
    over = max(m for m, r in reached.items() if r > 1.0)  # the heaviest bob that passes the top
    spins = max(m for m, r in reached.items() if r > 2.0)  # ... that makes a whole turn
    assert over == pytest.approx(0.78, abs=0.005) and spins == pytest.approx(0.73, abs=0.005)
    assert all(r < 1.0 for m, r in reached.items() if m > over)  # heavier ones stay below the top
    assert all(r > 2.0 for m, r in reached.items() if m <= spins)  # lighter ones keep spinning
    _says("what-dynamics-adds", "Down to about 0.79 kg it only swings too wide; below about 0.78 kg it is flung over the top",
          "below about 0.73 kg it keeps spinning in whole turns")


# ---- (5) stale sentences about the engine's text -------------------------------------------------


def test_l04_the_engine_writes_q_k_and_l12_the_engine_says_coriolis_centripetal(service: ModelService) -> None:
    (step,) = [s for s in service.derive_json("two_link_point_masses")["steps"] if s["id"] == "generalized_forces"]
    assert "$Q_k" in step["text"] and "Q_gravity" in [e["lhs"] for e in step["equations"]]
    _says("generalized-forces", "its text writes the generalized force on coordinate $k$ as $Q_k$")
    assert "still write the sum as $\\tau$" not in _text("generalized-forces")
    (form,) = [s for s in service.derive_json("mobile_robot")["steps"] if s["id"] == "matrix_form"]
    fx = _flat(form["text"]).split("$F_{x}$:")[1].split("$F_{y}$:")[0]
    assert "$- m r v$ — Coriolis-centripetal, the transport term" in fx
    assert "$- m r^{2} x_{bc}$ — Coriolis-centripetal, the centripetal part" in fx
    _says("mobile-robot", "| $-m\\,x_{bc} r^2$ | Coriolis-centripetal, its centripetal part |")
    assert "still label" not in _text("mobile-robot")


# ---- (6) lesson 13: where the wheel forces act, and the stability of the steady turn -------------


def test_l13_wheel_forces_act_at_points_on_the_axle_line_along_x_b(service: ModelService) -> None:
    d = service.derive("differential_drive")
    red = d.extensions["planar_body"].reduced
    b, rho = _symbol(d, "b"), _symbol(d, "rho")
    tau_R, tau_L = d.model.inputs
    # forces τ/ρ along x_b at (0, ∓b) from B: their sum along x_b and their moment about B
    wheels = [((0, -b), tau_R / rho), ((0, b), tau_L / rho)]
    F_x = sum(f for _, f in wheels)
    M_z = sum(-p[1] * f for p, f in wheels)  # (p × (f, 0))_z = −p_y f
    assert [sp.simplify(e) for e in red.driving] == [sp.simplify(F_x), sp.simplify(M_z)]
    _says("mobile-robot-matrix-form", "The wheel forces act at points on the axle line",
          "act at the two wheels, points on the axle line, and both point along $x_b$")
    assert "act along the axle line" not in _text("mobile-robot-matrix-form")


def _turn_jacobian(service: ModelService, y_bc: float) -> np.ndarray:
    d = service.derive("differential_drive")
    red = d.extensions["planar_body"].reduced
    names = {str(s): s for s in red.mass_matrix.free_symbols | red.bias.free_symbols | sp.Matrix(red.driving).free_symbols}
    params = service.model_data("differential_drive")["parameters"]
    values = {names[k]: v for k, v in params.items() if k in names} | {names["y_bc"]: y_bc}
    (plot,) = [b for b in _blocks("mobile-robot-matrix-form", "plot") if b.get("title", "").startswith("A steady turn")]
    values |= {names["tau_R"]: float(plot["inputs"][0]), names["tau_L"]: float(plot["inputs"][1])}
    u, r = names["u"], names["r"]
    rates = red.mass_matrix.subs(values).inv() * (sp.Matrix(red.driving) - red.bias).subs(values)
    turn = {u: plot["nu0"][0], r: plot["nu0"][2]}
    assert all(abs(float(e.subs(turn))) < 1e-12 for e in rates)  # an equilibrium, whatever y_bc
    return np.array(rates.jacobian([u, r]).subs(turn), dtype=float)


def test_l13_the_steady_turn_is_unstable_above_y_bc_u_over_r(service: ModelService) -> None:
    expected = {0.0: -0.11 + 0.94j, 0.1: 0.94j, 0.3: 0.22 + 0.92j}
    for y_bc, want in expected.items():
        eig = np.linalg.eigvals(_turn_jacobian(service, y_bc))
        top = eig[np.argmax(eig.imag)]
        assert abs(top - want) < 0.006, (y_bc, eig)
    assert all(np.linalg.eigvals(_turn_jacobian(service, y)).real.max() < 0 for y in (-0.2, 0.05))
    assert all(np.linalg.eigvals(_turn_jacobian(service, y)).real.min() > 0 for y in (0.15, 0.2))
    _says("mobile-robot-matrix-form", "$-0.11 \\pm 0.94i$ at $y_{bc} = 0$", "$\\pm 0.94i$ at the default",
          "$+0.22 \\pm 0.92i$ at $y_{bc} = 0.3$ m",
          "the steady turn is stable when $y_{bc} < u/r$ and unstable when $y_{bc} > u/r$")
    plot = _plot("mobile-robot-matrix-form", "Off the steady turn, r(0) = 1.1 rad/s")
    assert plot["nu0"][2] != 1.0 and plot["params"]["y_bc"][0] <= 0.0 and plot["params"]["y_bc"][1] >= 0.3

    def deviation(y_bc: float) -> np.ndarray:
        num = service.numeric("differential_drive", {"y_bc": y_bc}, speeds=True)
        q0, v0 = speed_state(num, plot["pose0"], plot["nu0"])
        run = simulate(num, q0, v0, plot["inputs"], t_final=plot["t_final"], dt=plot["dt"], integrator=plot["integrator"])
        return np.abs(run["nu"][:, 0] - 0.1) + np.abs(run["nu"][:, 2] - 1.0)

    stable, marginal, unstable = deviation(0.0), deviation(0.1), deviation(0.3)
    tail = int(2.0 / plot["dt"])
    assert stable[-tail:].max() < 0.3 * stable[:tail].max()  # spirals back
    assert 0.5 < marginal[-tail:].max() / marginal[:tail].max() < 2.0  # keeps oscillating
    assert unstable.max() > 5 * unstable[:tail].max()  # grows and leaves the turn


# ---- (7) lesson 8: the cross term is zero for every motion only about C or a fixed point --------


def test_l08_cross_term_vanishes_at_instants_but_not_for_every_motion(service: ModelService) -> None:
    cp = service.derive("cart_pole")
    xd, thd, th, mp, lp = (_symbol(cp, n) for n in ("x_dot", "theta_dot", "theta", "mp", "lp"))
    cross = sp.expand(cp.kinetic_energy).coeff(xd).coeff(thd)
    assert sp.simplify(cross + mp * lp * sp.cos(th)) == 0  # −m_p l_p ẋ θ̇ cos θ about the moving pivot
    assert (cross * xd * thd).subs(thd, 0) == 0 and cross.subs(th, sp.pi / 2) == 0  # zero at some instants
    body = _concept("l08-cross-term")
    assert "zero for every motion" in _flat(body["prompt"])
    (right,) = [c for c in body["choices"] if c.get("correct")]
    assert "make it zero for every motion" in _flat(right["explain"])


# ---- (8) notation: gravity of the mobile robot and the letters with two meanings ----------------


def test_notation_names_the_letters_the_engine_reuses(service: ModelService) -> None:
    robot = service.derive("mobile_robot")
    assert robot.potential_energy == 0 and robot.gravity_vector.is_zero_matrix  # gravity ⟂ the plane
    _says("notation", "their gravity points along $-Z$, perpendicular to the motion: it does no work and $V = 0$")
    assert "the letter $S$ means nothing else" not in _text("notation")
    drive = {s["id"]: s for s in service.derive_json("differential_drive")["steps"]}
    assert "S" in [e["lhs"] for e in drive["reduced_equations"]["equations"]] and "S(q)" in drive["reduced_equations"]["text"]
    assert "A" in [e["lhs"] for e in drive["body_frame"]["equations"]] and "A" in [e["lhs"] for e in drive["constraint"]["equations"]]
    _says("notation", "| $S$ | $S(a)$, the cross-product matrix of a vector", "$S(q)$, the null-space matrix",
          "| $A$ | $A(q)$, the constraint matrix", "$A(\\psi)$, the map from the body-frame wrench",
          "the API and the contract call that wrench $w$")
    assert "b" in service.model_data("mass_spring_damper")["parameters"] and "b" in service.model_data("differential_drive")["parameters"]
    _says("notation", "| $b$ | the damper's coefficient", "the half-track of the differential drive")
    red = service.derive("differential_drive").extensions["planar_body"].reduced
    m, I_z, x_bc, y_bc = (next(s for s in red.mass_matrix.free_symbols if str(s) == n) for n in ("m", "I_z", "x_bc", "y_bc"))
    assert sp.simplify(red.mass_matrix[1, 1] - (I_z + m * (x_bc**2 + y_bc**2))) == 0  # yaw inertia about B
    _says("notation", "which is $I_z + m(x_{bc}^2 + y_{bc}^2)$ in this course's letters", "| $C$ | the Coriolis matrix")


# ---- (9) citations -------------------------------------------------------------------------------


def test_citations_state_the_books_conventions(service: ModelService) -> None:
    d = service.derive("two_link_arm")
    M, q, c = d.mass_matrix, d.model.q, d.christoffel
    n = len(q)

    def lynch_park(k: int, i: int, j: int) -> sp.Expr:  # Γ_kij, the equation's index first
        return (M[k, i].diff(q[j]) + M[k, j].diff(q[i]) - M[i, j].diff(q[k])) / 2

    idx = [(i, j, k) for i in range(n) for j in range(n) for k in range(n)]
    assert all(sp.simplify(c[i][j][k] - lynch_park(k, i, j)) == 0 for i, j, k in idx)
    assert any(sp.simplify(c[i][j][k] - lynch_park(i, j, k)) != 0 for i, j, k in idx)  # the order matters
    _says("christoffel-coriolis", "Lynch and Park put the equation's index first", "which is this course's $c_{ijk}$")
    assert "in the same notation as here" not in _text("christoffel-coriolis")
    for slug, chapter in (("configuration-space", "chapter 2, *Configuration Space*"), ("rigid-body-kinetic-energy", "chapter 3, *Rigid-Body Motions*")):
        reading = _text(slug).split("## Further reading", 1)[1]
        assert "chapter 8, *Dynamics of Open Chains*, chapter" not in reading and chapter in reading
    values = d.model.defaults(None)
    hang = {q[0]: -sp.pi / 2, q[1]: 0}
    assert all(sp.simplify(e.subs(hang).subs(values)) == 0 for e in d.gravity_vector)  # hanging is q1 = −π/2 here
    assert float(d.potential_energy.subs(hang).subs(values)) < float(d.potential_energy.subs({q[0]: 0, q[1]: 0}).subs(values))
    cp = service.derive("cart_pole")
    th = _symbol(cp, "theta")
    V = cp.potential_energy.subs(cp.model.defaults(None))
    assert float(V.subs(th, 0)) > float(V.subs(th, sp.pi))  # the built-in's θ = 0 is upright
    _says("acrobot", "Tedrake measures $\\theta_1$ from the downward vertical", "takes the inertias $I_1, I_2$ about the joints")
    _says("canonical-form", "the cart-pole's $\\theta$ is measured from the downward vertical",
          "where the built-in `cart_pole` measures $\\theta$ from the upward vertical")


# ---- (10) figures --------------------------------------------------------------------------------

FIGURES = Path(__file__).resolve().parents[1] / "web" / "figures"


def _svg(name: str) -> str:
    return (FIGURES / name).read_text(encoding="utf-8")


def _segment_distance(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    pa, ba = np.subtract(p, a), np.subtract(b, a)
    s = np.clip(np.dot(pa, ba) / np.dot(ba, ba), 0.0, 1.0)
    return float(np.linalg.norm(pa - s * ba))


def _label(svg: str, text: str) -> tuple[float, float]:
    """The anchor of the one <text> whose content is ``text`` (tags inside removed)."""
    found = [(float(m.group(1)), float(m.group(2))) for m in re.finditer(r'<text x="([\d.]+)" y="([\d.]+)"[^>]*>(.*?)</text>', svg)
             if re.sub(r"<[^>]+>", "", m.group(3)) == text]
    assert len(found) == 1, (text, found)
    return found[0]


def test_mobile_robot_figure_shows_the_wrench_and_psi_spares_x_b() -> None:
    svg = _svg("mobile-robot.svg")
    plain = re.sub(r"<[^>]+>", "", svg)
    for name in ("Fx", "Fy", "Mz"):
        assert name in plain.replace(" ", ""), name
    (arc_end,) = [tuple(map(float, m.groups())) for m in re.finditer(r'A232\.0,232\.0 0 0,0 ([\d.]+),([\d.]+)"', svg)]
    assert np.linalg.norm(np.subtract(arc_end, _label(svg, "xb"))) > 20  # the ψ arrowhead no longer covers x_b


def test_cart_pole_figure_puts_the_pivot_at_rail_height(service: ModelService) -> None:
    cp = service.derive("cart_pole")
    x, th = cp.model.q
    pole = cp.model.bodies[-1]
    at_rest = {th: 0, x: 0}
    pivot_height = sp.simplify(pole.com[1].subs(at_rest) - _symbol(cp, "lp"))
    assert pivot_height == 0  # the model's pivot moves along y = 0, the rail
    svg = _svg("cart-pole.svg")
    (pivot_y,) = {float(m.group(1)) for m in re.finditer(r'<circle cx="290\.0" cy="([\d.]+)" r="6"', svg)}
    (axis_y,) = {float(m.group(1)) for m in re.finditer(r'<line x1="70\.0" y1="([\d.]+)" x2="130\.0"', svg)}
    assert pivot_y == axis_y  # drawn on the line y = 0, not on top of the cart
    assert "at the height of the rail" in svg and "pinned on top" not in _text("notation")


def test_labels_clear_of_lines_in_the_two_figures() -> None:
    dd = _svg("differential-drive.svg")
    assert _label(dd, "yb")[1] < 80 - 3  # above the body's top edge (y = 80), not on it
    assert np.linalg.norm(np.subtract(_label(dd, "τ"), (490.0, 234.5))) > 15  # off the side view's torque arc
    vd = _svg("virtual-displacements.svg")
    assert _segment_distance(_label(vd, "δrA"), (80.0, 285.0), (188.3, 127.5)) > 12  # off the dashed O–B line
    assert abs(_label(vd, "δq2")[0] - 506.0) > 20  # off the dashed copy of link 2


def test_the_acrobot_has_its_own_hanging_figure() -> None:
    (figure,) = _blocks("acrobot", "figure")
    assert figure["src"] == "acrobot.svg" and "hanging" in figure["alt"]
    svg = _svg("acrobot.svg")
    assert "<title" in svg and "<desc" in svg
    links = [tuple(map(float, m.groups())) for m in re.finditer(r'<line x1="([\d.]+)" y1="([\d.]+)" x2="([\d.]+)" y2="([\d.]+)" class="link"', svg)]
    (_, o_y, _, a_y), (_, _, _, b_y) = links
    assert a_y > o_y + 100 and b_y > a_y  # both links below the shoulder: hanging, SVG's y points down


def test_l13_says_fossens_i_z_is_about_the_origin(service: ModelService) -> None:
    red = service.derive("differential_drive").extensions["planar_body"].reduced
    names = {str(s): s for s in red.mass_matrix.free_symbols}
    yaw_about_b = red.mass_matrix[1, 1]
    assert sp.simplify(yaw_about_b - (names["I_z"] + names["m"] * (names["x_bc"] ** 2 + names["y_bc"] ** 2))) == 0
    _says("mobile-robot-matrix-form", "so his $I_z$ is our $I_z + m(x_{bc}^2 + y_{bc}^2)$")
