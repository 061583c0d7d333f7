"""Lesson 15, checking a derivation: every line of the lecture it walks through, and every claim
it makes about the two slips and the checks that catch them, computed with the engine and sympy.

The lecture's lines are typed here as printed on its slides (the seed of issue 21); the engine's
are the mobile robot's derivation. The lesson file is read directly, whitespace-insensitively.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from lagrangelab.app.service import ModelService
from lagrangelab.core.numeric.simulation import simulate, speed_state
from lagrangelab.core.symbolic.check import check_answer, resolve_target
from lesson_text import blocks, says

SLUG = "checking-a-derivation"


def _says(*phrases: str) -> None:
    says(SLUG, *phrases)


def _blocks(directive: str) -> list[dict]:
    return blocks(SLUG, directive)


def _by_id(directive: str, block_id: str) -> dict:
    (found,) = [b for b in _blocks(directive) if b.get("id") == block_id]
    return found


class Lecture:
    """The robot's symbols and the lecture's printed lines, next to the engine's results."""

    def __init__(self, service: ModelService) -> None:
        self.d = service.derive("mobile_robot")
        self.bf = self.d.extensions["planar_body"].result
        s = self.bf.symbols
        self.u, self.v, self.r = s.u, s.v, s.r
        self.ud, self.vd, self.rd = s.u_dot, s.v_dot, s.r_dot
        params = {str(p): p for p in self.d.model.parameters}
        self.m, self.I, self.x, self.y = params["m"], params["I_z"], params["x_bc"], params["y_bc"]
        self.xd, self.yd = sp.symbols("x_bc_dot y_bc_dot")  # the lecture's rates of the offset
        self.defaults = self.d.model.defaults(None)

    # the lecture's device: ẋ_bc ⇒ ẋ_C, ẏ_bc ⇒ ẏ_C
    def device(self, e: sp.Expr) -> sp.Expr:
        return sp.expand(e.subs({self.xd: self.u - self.y * self.r, self.yd: self.v + self.x * self.r}))

    def equations(self) -> list[sp.Expr]:
        return list(self.bf.equations)

    def yaw_line(self, factor: int) -> sp.Expr:
        """The slide's d/dt ∂L/∂r with ``factor`` in front of mr[2x ẋ + 2y ẏ] (printed: 2, right: 1)."""
        m, u, v, r, x, y = self.m, self.u, self.v, self.r, self.x, self.y
        return (-m * self.ud * y - m * u * self.yd + m * self.vd * x + m * v * self.xd
                + m * self.rd * (x**2 + y**2) + factor * m * r * (2 * x * self.xd + 2 * y * self.yd) + self.I * self.rd)

    def wrong_minus_right_mz(self) -> sp.Expr:
        return sp.factor(self.device(self.yaw_line(2)) - self.equations()[2])

    def kdot(self) -> sp.Expr:
        """dK/dt along a motion, by the chain rule in the speeds (K = L(u, v, r))."""
        L = self.bf.lagrangian
        return sum(sp.diff(L, a) * b for a, b in ((self.u, self.ud), (self.v, self.vd), (self.r, self.rd)))


@pytest.fixture(scope="module")
def lec(service: ModelService) -> Lecture:
    return Lecture(service)


def _zero(e: sp.Expr) -> bool:
    return sp.expand(e) == 0


def test_the_velocity_of_c_and_the_lagrangian_are_the_engines(lec: Lecture) -> None:
    m, u, v, r, x, y, I = lec.m, lec.u, lec.v, lec.r, lec.x, lec.y, lec.I
    printed = sp.Rational(1, 2) * m * (u**2 - 2 * u * r * y + v**2 + 2 * v * r * x + r**2 * (x**2 + y**2)) + I * r**2 / 2
    assert _zero(printed - lec.bf.lagrangian)
    assert not lec.bf.lagrangian.has(lec.d.model.q[2])  # the heading drops out
    # the velocity of C from step 1 gives the same K
    assert _zero(m * ((u - y * r) ** 2 + (v + x * r) ** 2) / 2 + I * r**2 / 2 - lec.bf.lagrangian)
    centred = lec.bf.lagrangian.subs({x: 0, y: 0})
    assert _zero(centred - (m * (u**2 + v**2) / 2 + I * r**2 / 2))


def test_the_partials_one_slip_a_lost_r_seen_by_its_units(lec: Lecture) -> None:
    m, u, v, r, x, y, I = lec.m, lec.u, lec.v, lec.r, lec.x, lec.y, lec.I
    p = [resolve_target(lec.d, f"body_frame_momentum:{k}") for k in (1, 2, 3)]
    assert _zero(p[0] - (m * u - m * r * y))
    assert _zero(p[2] - (-m * u * y + m * v * x + m * r * (x**2 + y**2) + I * r))
    printed_dv = m * v + m * x
    assert not _zero(printed_dv - p[1]) and _zero(p[1] - (m * v + m * x * r))
    # units: scale time by k (every rate by 1/k): a momentum's terms all scale alike
    assert _time_degrees(printed_dv, lec) == {-1, 0}
    assert _time_degrees(p[1], lec) == {-1}
    # the lecture's next line, m v̇ + m ṙ x_bc + m r ẋ_bc, is the rate of the corrected line
    rate = m * lec.vd + m * lec.rd * x + m * r * lec.xd
    assert _zero(rate - _ddt_offsets_moving(p[1], lec))
    # copying the printed line: m v̇ + m ẋ_bc ⇒ m v̇ + m (u − y_bc r), not F_y
    copied = lec.device(_ddt_offsets_moving(printed_dv, lec))
    assert _zero(copied - (m * lec.vd + m * (u - y * r)))
    missing = sp.expand(lec.equations()[1] - copied)
    assert _zero(missing - (m * x * lec.rd + m * u * r - m * u - m * y * r**2 + m * y * r))
    _says(r"\frac{\partial L}{\partial v} = mv + m\,x_{bc}", r"m\dot v + m(u - y_{bc}r)", r"m(ur - y_{bc}r^2)")


def _time_degrees(e: sp.Expr, lec: Lecture) -> set[int]:
    """How each term scales when time is stretched by 2 (rates halve, rates of rates quarter): one
    exponent for a sum whose terms have the same units, two or more when they do not."""
    halved = {lec.u: lec.u / 2, lec.v: lec.v / 2, lec.r: lec.r / 2,
              lec.ud: lec.ud / 4, lec.vd: lec.vd / 4, lec.rd: lec.rd / 4}
    return {round(float(sp.log(sp.simplify(t.subs(halved, simultaneous=True) / t), 2)))
            for t in sp.Add.make_args(sp.expand(e))}


def _ddt_offsets_moving(e: sp.Expr, lec: Lecture) -> sp.Expr:
    """The lecture's time derivative: the speeds and the offsets x_bc, y_bc all treated as moving."""
    pairs = ((lec.u, lec.ud), (lec.v, lec.vd), (lec.r, lec.rd), (lec.x, lec.xd), (lec.y, lec.yd))
    return sp.expand(sum(sp.diff(e, a) * b for a, b in pairs))


def test_the_device_gives_the_engines_surge_and_sway(lec: Lecture) -> None:
    m, x, y = lec.m, lec.x, lec.y
    p = [resolve_target(lec.d, f"body_frame_momentum:{k}") for k in (1, 2)]
    for k in range(2):
        assert _zero(lec.device(_ddt_offsets_moving(p[k], lec)) - lec.equations()[k])
    assert _zero(lec.equations()[0] - m * (lec.ud - lec.v * lec.r - x * lec.r**2 - y * lec.rd))
    assert lec.bf.checks["lecture_patch_agrees"] is True


def test_the_yaw_slip_adds_2mr_xbc_u_plus_ybc_v_and_the_final_slide_is_right(lec: Lecture) -> None:
    m, u, v, r, x, y, I = lec.m, lec.u, lec.v, lec.r, lec.x, lec.y, lec.I
    p3 = resolve_target(lec.d, "body_frame_momentum:3")
    assert _zero(_ddt_offsets_moving(p3, lec) - lec.yaw_line(1))  # one factor 2, not two
    assert _zero(lec.device(lec.yaw_line(1)) - lec.equations()[2])
    extra = lec.wrong_minus_right_mz()
    assert _zero(extra - 2 * m * r * (x * u + y * v))
    final_slide = I * lec.rd + m * (x * (lec.vd + u * r) - y * (lec.ud - v * r)) + m * lec.rd * (x**2 + y**2)
    assert _zero(final_slide - lec.equations()[2])
    _says(r"M_z^{\text{printed}} - M_z = 2mr\,(x_{bc}u + y_{bc}v)", r"2mr[2x_{bc}\dot x_{bc} + 2y_{bc}\dot y_{bc}]")


def test_units_limit_and_mirror_are_blind_to_the_yaw_slip_the_energy_balance_is_not(lec: Lecture) -> None:
    m, u, v, r, x, y = lec.m, lec.u, lec.v, lec.r, lec.x, lec.y
    extra = lec.wrong_minus_right_mz()
    eqs = lec.equations()
    # units: the extra term scales in time like every term of M_z (k⁻²)
    assert _time_degrees(extra, lec) == _time_degrees(eqs[2], lec) == {-2}
    # the limit C at B: it vanishes
    assert extra.subs({x: 0, y: 0}) == 0
    # the mirror y → −y: y_bc, v, r and their rates flip; F_y, M_z flip; so does the extra term
    mirror = {y: -y, v: -v, r: -r, lec.vd: -lec.vd, lec.rd: -lec.rd}
    for k, sign in enumerate((1, -1, -1)):
        assert _zero(eqs[k].subs(mirror, simultaneous=True) - sign * eqs[k])
    assert _zero(extra.subs(mirror, simultaneous=True) + extra)
    # the energy balance: the true wrench's power is dK/dt identically, the wrong one's is not
    power = eqs[0] * u + eqs[1] * v + eqs[2] * r
    assert _zero(power - lec.kdot())
    residual = sp.factor(power + extra * r - lec.kdot())
    assert _zero(residual - 2 * m * r**2 * (x * u + y * v)) and residual != 0
    concept = _by_id("concept", "l15-which-check")
    (right,) = [c for c in concept["choices"] if c.get("correct")]
    assert "energy balance" in right["text"]
    units = _by_id("concept", "l15-units-slip")
    (right,) = [c for c in units["choices"] if c.get("correct")]
    assert "units" in right["text"]


def test_the_free_run_keeps_its_energy_and_the_yaw_moment_adds_its_work(service: ModelService, lec: Lecture) -> None:
    (plot,) = [b for b in _blocks("plot") if b.get("title") == "A constant yaw moment spins the robot up"]
    assert plot["kind"] == "energy"
    for params in (None, {"x_bc": 0.3, "y_bc": -0.3}, {"x_bc": -0.3, "y_bc": 0.3}):
        num = service.numeric("mobile_robot", params, speeds=True)
        q0, v0 = speed_state(num, plot["pose0"], plot["nu0"])
        run = simulate(num, q0, v0, plot["inputs"], t_final=plot["t_final"], dt=plot["dt"], integrator=plot["integrator"])
        E, r = run["energy"], run["nu"][:, 2]
        work = np.concatenate([[0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) / 2 * plot["dt"])])  # ∫ M_z r dt, M_z = 0.5
        np.testing.assert_allclose(E - E[0], work, atol=2e-4)
        assert abs(E[0] - 5.0) < 1e-9
        if params is None:
            assert round(float(E[-1]), 2) == 9.0
    _says("from 5 J at the start to 9 J at 4 s")
    # the coasting robot of the concept check: u, v change, K does not
    num = service.numeric("mobile_robot", {"x_bc": 0.3}, speeds=True)
    q0, v0 = speed_state(num, [0.0, 0.0, 0.0], [1.0, 0.0, 0.8])
    run = simulate(num, q0, v0, ["0", "0", "0"], t_final=8, dt=0.01, integrator="rk4")
    assert np.ptp(run["nu"][:, 0]) > 0.1 and np.ptp(run["nu"][:, 1]) > 0.1
    assert np.ptp(run["energy"]) < 1e-6 * run["energy"][0]
    nu = sp.Matrix([lec.u, lec.v, lec.r])
    assert sp.simplify((nu.T * lec.bf.coriolis_matrix * nu)[0, 0]) == 0
    (right,) = [c for c in _by_id("concept", "l15-power-free-run")["choices"] if c.get("correct")]
    assert "stays constant" in right["text"]


def test_the_exercises_are_checked_and_the_slides_lines_are_refused(lec: Lecture) -> None:
    for ex in _blocks("exercise"):
        assert check_answer(lec.d, ex["target"], ex["answer"]).correct, ex["id"]
    assert not check_answer(lec.d, "body_frame_momentum:2", "m*v + m*x_bc").correct
    wrong_mz = str(lec.equations()[2] + 2 * lec.m * lec.r * (lec.x * lec.u + lec.y * lec.v))
    assert not check_answer(lec.d, "body_frame_equation:3", wrong_mz).correct


def test_the_inertial_momentum_at_zero_heading_is_the_corrected_line(lec: Lecture) -> None:
    X_dot, Y_dot, psi_dot = lec.d.model.qd
    psi = lec.d.model.q[2]
    py = resolve_target(lec.d, "partial_qdot:2")
    at_zero = py.subs(psi, 0).subs({X_dot: lec.u, Y_dot: lec.v, psi_dot: lec.r})
    assert _zero(at_zero - resolve_target(lec.d, "body_frame_momentum:2"))


def test_the_served_lesson_gates_what_the_exercises_ask(client) -> None:
    lesson = client.get(f"/api/lessons/{SLUG}").json()
    assert not lesson.get("errors"), lesson.get("errors")
    gates = {(b["step"], tuple(b.get("equations", []))): b.get("gate") for b in lesson["blocks"] if b.get("kind") == "derive"}
    assert gates[("quasi_velocity", ("p_x", "p_y", "pi_z"))] == "l15-dl-dv"
    assert gates[("body_frame", ("M_z",))] == "l15-mz"
    assert gates[("body_frame", ("F_x", "F_y"))] is None
    notes = [b for b in lesson["blocks"] if b.get("kind") == "note"]
    assert notes and all("2mr" not in str(n.get("text", "")) for n in notes)  # the gated note's text stays on the server


def test_the_momentum_target_for_every_planar_body_and_its_errors(service: ModelService) -> None:
    from lagrangelab.core.errors import ModelError

    d = service.derive("differential_drive")
    bf = d.extensions["planar_body"].result
    for k, speed in enumerate(bf.symbols.nu, start=1):
        assert _zero(resolve_target(d, f"body_frame_momentum:{k}") - sp.diff(bf.lagrangian, speed))
    with pytest.raises(ModelError, match=r"out of range 1\.\.3"):
        resolve_target(d, "body_frame_momentum:4")
    with pytest.raises(ModelError, match="Unknown target"):
        resolve_target(service.derive("pendulum"), "body_frame_momentum:1")
