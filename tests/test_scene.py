"""The 3D scene's logic without a browser: dynamics, terms, virtual work, sessions, routes."""

from __future__ import annotations

import cmath
import time

import numpy as np
import pytest
import sympy as sp

from lagrangelab.app.service import ModelService
from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.builtin import builtin_ids
from lagrangelab.scene.dynamics import rk4_step
from lagrangelab.scene.geometry import Kinematics, skeleton_of
from lagrangelab.scene.hub import SceneCatalog, create_session
from lagrangelab.scene.motion import DifferentialDriveMotion, MechanismMotion, MobileRobotMotion
from shared import SLOW_BUILTINS, fast_builtin_ids, shared_service


def test_rk4_step_is_fourth_order_on_the_harmonic_oscillator():
    # q'' = -q from (1, 0): exact q = cos t; halving h divides the error by ~16
    def err(h: float) -> float:
        q, qd = np.array([1.0]), np.array([0.0])
        for _ in range(round(1.0 / h)):
            q, qd = rk4_step(lambda q, qd, t: -q, q, qd, 0.0, h)
        return abs(q[0] - np.cos(1.0))

    assert 12.0 < err(0.1) / err(0.05) < 20.0


@pytest.mark.parametrize("model_id", ["pendulum", "two_link_arm", "three_link_arm", "cart_pole"])
def test_energy_stays_bounded_without_inputs(model_id, service: ModelService):
    m = MechanismMotion(model_id, svc=service)
    m.reset(np.full(m.n, 0.6))
    K, V = m.energies()
    e0 = K + V
    scale = max(abs(K) + abs(V), 1.0)
    for _ in range(750):  # 3 s at 4 ms
        m.step()
    K, V = m.energies()
    assert abs(K + V - e0) < 1e-4 * scale


def test_pendulum_period_matches_small_angle_theory(service: ModelService):
    m = MechanismMotion("pendulum", {"l": 1.0, "g": 9.81}, svc=service)
    m.reset(np.array([0.05]))
    crossings, prev = [], m.q[0]
    while m.t < 5.0:
        m.step(0.002)
        if prev > 0 >= m.q[0]:
            crossings.append(m.t)
        prev = m.q[0]
    period = crossings[1] - crossings[0]
    assert period == pytest.approx(2 * np.pi * np.sqrt(1.0 / 9.81), rel=2e-3)


def test_a_constrained_scene_pulls_the_bob_onto_a_new_rod_length(service: ModelService):
    """pendulum_xy on the circle of l = 1; the l slider moves to 1.3: Baumgarte's terms bring
    x² + y² to 1.69 within about a second, while λ keeps the (new) tension's sign."""
    m = MechanismMotion("pendulum_xy", svc=service)
    m.reset(np.array([np.sin(1.0), -np.cos(1.0)]))
    m.set_params({"l": 1.3})
    assert np.hypot(*m.q) == pytest.approx(1.0)
    for _ in range(500):  # 2 s at 4 ms
        m.step()
    assert np.hypot(*m.q) == pytest.approx(1.3, abs=1e-3)
    assert m.multipliers[0] < 0  # the rod pulls the bob towards the pivot


def test_mobile_inputs_are_turned_into_the_inertial_frame(service: ModelService):
    # w = P(q)^T tau for the forces of the speeds, so the body-frame forces are tau rotated back
    m = MobileRobotMotion("mobile_robot", svc=service)
    q = np.array([0.3, -0.2, 0.7])
    body = np.array([2.0, -1.0, 0.4])
    u = m.generalized_input(q, body)
    names = m.model.input_names
    FX, FY, Mz = (u[names.index(k)] for k in ("F_X", "F_Y", "M_z"))
    assert complex(FX, FY) == pytest.approx(cmath.exp(1j * q[2]) * complex(body[0], body[1]))
    assert Mz == body[2]


def _run_mobile(params: dict[str, float]) -> MobileRobotMotion:
    m = MobileRobotMotion("mobile_robot", params, svc=shared_service())
    m.body_input[:] = (6.0, 1.0, 1.2)
    m.drag, m.drag_r = 4.0, 1.5
    for _ in range(500):
        m.step()
    return m


def test_mobile_terms_sum_to_the_applied_body_frame_inputs():
    # integrated in its speeds (X, Y, psi, u, v, r); the derived equations' terms, evaluated at
    # the state, must add up to the force actually applied
    m = _run_mobile({})
    applied = m.applied_body(m.nu())
    terms = m.terms()
    for k, eq in enumerate(("F_x", "F_y", "M_z")):
        total = sum(t.value for t in terms if t.equation == eq)
        assert total == pytest.approx(applied[k], rel=1e-8, abs=1e-9)


def test_mobile_terms_equal_the_derived_body_frame_equations(service: ModelService):
    bf = service.derive_json("mobile_robot")["body_frame"]
    m = _run_mobile({"x_bc": 0.25, "y_bc": -0.1})
    names = bf["velocities"] + bf["accelerations"] + ["m", "I_z", "x_bc", "y_bc"]
    syms = {n: sp.Symbol(n, real=True) for n in names}
    values = dict(zip(bf["velocities"], m.nu())) | dict(zip(bf["accelerations"], m.nu_dot()))
    values |= {k: m.params[k] for k in ("m", "I_z", "x_bc", "y_bc")}
    subs = {syms[k]: v for k, v in values.items()}
    terms = m.terms()
    for eq in bf["equations"]:
        derived = sp.sympify(eq["sympy"], locals=syms)
        mine = [t for t in terms if t.equation == eq["lhs"]]
        # the labels shown are the derived equation's terms, and their values are the shown values
        assert sp.expand(sum(sp.sympify(t.label, locals=syms) for t in mine) - derived) == 0
        for t in mine:
            assert float(sp.sympify(t.label, locals=syms).subs(subs)) == pytest.approx(t.value, abs=1e-9)
        assert float(derived.subs(subs)) == pytest.approx(sum(t.value for t in mine), abs=1e-8)


def test_moving_the_centre_of_mass_changes_the_motion():
    on_axis = _run_mobile({"x_bc": 0.0, "y_bc": 0.0})
    off_axis = _run_mobile({"x_bc": 0.3, "y_bc": 0.0})
    assert np.linalg.norm(on_axis.q - off_axis.q) > 0.05


def test_differential_drive_keeps_no_side_slip_and_reports_lambda(service: ModelService):
    m = DifferentialDriveMotion("differential_drive", svc=service)
    m.command[:] = (0.3, 0.1)
    for _ in range(500):
        m.step()
    u, v, r = m.nu()
    assert v == 0.0 and u > 0.05 and r > 0.05  # Kane's independent speeds: no side slip, exactly
    assert -np.sin(m.q[2]) * m.qd[0] + np.cos(m.q[2]) * m.qd[1] == pytest.approx(0.0, abs=1e-12)
    assert abs(m.multipliers[0]) > 1e-3


def test_virtual_work_of_gravity_sums_to_minus_grad_v(service: ModelService):
    m = MechanismMotion("two_link_arm", svc=service)
    m.reset(np.array([0.4, -0.9]))
    kin = Kinematics(m.derivation, skeleton_of(m.model))
    p = kin.param_vector(m.params)
    dq = np.array([0.2, -0.35])
    dr, dW = kin.virtual_work(m.q, p, dq)
    assert dW.sum() == pytest.approx(-(m.gravity_gradient() @ dq), rel=1e-10)
    # δr of link 1's centre (lc1 along the link) by hand: lc1 δq1 (−sin q1, cos q1)
    q1 = m.q[0]
    assert dr[0, :2] == pytest.approx(0.5 * dq[0] * np.array([-np.sin(q1), np.cos(q1)]))


def test_skeleton_points_follow_the_links(service: ModelService):
    m = MechanismMotion("two_link_arm", svc=service)
    kin = Kinematics(m.derivation, skeleton_of(m.model))
    q = np.array([0.3, 0.5])
    pts = kin.points(q, kin.param_vector(m.params))
    coms = kin.centres(q, kin.param_vector(m.params))
    assert np.allclose(0.5 * (pts["O"] + pts["J2"]), coms[0])  # lc1 = l1/2
    assert np.allclose(0.5 * (pts["J2"] + pts["tip"]), coms[1])


def test_catalog_ids_and_unknown_models(service: ModelService):
    cat = SceneCatalog(service)
    data = service.model_data("pendulum") | {"name": "my_pendulum"}
    first, again = cat.add_custom(data), cat.add_custom(dict(data))
    assert first == again and first.startswith("custom-")
    assert cat.spec(first)["name"] == "my_pendulum"
    assert set(builtin_ids()) <= set(cat.ids())
    with pytest.raises(ModelError) as e:
        cat.spec("no_such_model")
    assert e.value.code == "unknown_model"


def test_every_builtin_session_builds_steps_and_stops(service: ModelService):
    _sessions_build_step_and_stop(service, fast_builtin_ids(), custom=True)


@pytest.mark.slow
def test_the_slow_builtins_sessions_build_step_and_stop(service: ModelService):
    """The built-ins kept out of the default run (shared.SLOW_BUILTINS), derived first."""
    for mid in SLOW_BUILTINS:
        service.derive(mid)
    _sessions_build_step_and_stop(service, sorted(SLOW_BUILTINS))


HANG_S = 120.0


def _until(condition, limit_s: float = HANG_S) -> bool:
    """Whether ``condition()`` becomes true within ``limit_s`` (a hang guard, not a timing)."""
    deadline = time.monotonic() + limit_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


def _sessions_build_step_and_stop(service: ModelService, ids: list[str], custom: bool = False):
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    cat = SceneCatalog(service)
    try:
        if custom:
            ids = ids + [cat.add_custom(service.model_data("two_link_point_masses") | {"name": "custom_arm"})]
        sessions = [create_session(server, cat, i) for i in ids]
        for s in sessions:
            s.start()
            assert s.ready.wait(60), (s.model_id, s.error)
            assert s.error is None
        for s in sessions:
            if s.playing:  # it advances (waited for, with a generous guard against a hang)
                assert _until(lambda s=s: s.motion.t > 0.0), s.model_id
            s.stop(timeout_s=HANG_S)
            assert not s.alive
    finally:
        server.stop()


def test_scene_page_is_the_installed_viser_client(client):
    r = client.get("/scene/two_link_arm/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert len(r.content) > 100_000
    r = client.get("/scene/two_link_arm", follow_redirects=False)
    assert r.status_code == 307 and r.headers["location"] == "/scene/two_link_arm/"


def test_unknown_scene_is_a_404_in_the_contract_shape(client):
    r = client.get("/scene/no_such_model/")
    assert r.status_code == 404
    assert r.json()["detail"]["error"] == "unknown_model"


def test_post_a_custom_scene(client):
    model = client.get("/api/models/pendulum").json() | {"name": "posted_pendulum"}
    r = client.post("/api/scenes", json={"model": model})
    assert r.status_code == 200
    body = r.json()
    assert body["id"].startswith("custom-") and body["url"] == f"/scene/{body['id']}/"
    assert client.get(body["url"]).status_code == 200
    assert body["id"] in [s["id"] for s in client.get("/api/scenes").json()]
    bad = client.post("/api/scenes", json={"model": {"name": "x", "coordinates": ["q"], "bodies": "no"}})
    assert bad.status_code == 422 and "error" in bad.json()["detail"]


def test_idle_scenes_run_no_thread(client):
    import threading

    assert client.get("/scene/mobile_robot/").status_code == 200
    assert not [t for t in threading.enumerate() if t.name.startswith("scene:")]
    assert client.app.state.scene_host.hub.sessions == {}


def test_every_example_is_a_documented_main_for_a_builtin():
    import importlib.util
    from pathlib import Path

    folder = Path(__file__).resolve().parents[1] / "examples"
    scripts = sorted(folder.glob("[0-9][0-9]_*_scene.py"))
    shown = set()
    for path in scripts:
        spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        assert module.main.__doc__ and len(module.main.__doc__) > 80, path.name
        shown.add(path.stem[3:-len("_scene")])
    assert shown == set(builtin_ids())


def test_run_scene_starts_and_stops_a_plain_viser_server():
    import threading

    from lagrangelab.scene.standalone import run_scene

    before = threading.active_count()
    run_scene("pendulum", port=0, seconds=0.3)
    assert _until(lambda: threading.active_count() <= before + 1)


def test_the_scene_follows_the_structure_not_the_name(service: ModelService):
    from lagrangelab.core.model.builtin import builtin_data
    from lagrangelab.scene.hub import session_kind
    from lagrangelab.scene.mechanism_scene import MechanismSession
    from lagrangelab.scene.mobile_scene import DifferentialDriveSession, MobileRobotSession

    hover = builtin_data("mobile_robot") | {"name": "hovercraft"}
    assert session_kind(service.derive(hover)) is MobileRobotSession
    assert session_kind(service.derive(builtin_data("pendulum") | {"name": "mobile_robot"})) is MechanismSession
    assert session_kind(service.derive("differential_drive")) is DifferentialDriveSession
