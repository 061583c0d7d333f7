"""Kinematic trees and URDF import, against independent references.

* pinocchio (``buildModelFromXML``, ``crba``, ``rnea``, ``aba``) on URDFs generated at random
  (``urdf_random.py``: mixed joint axes, quarter-turn joint rpy, random inertial rpy, full
  inertia tensors, a prismatic joint and a fixed one): M, the bias forces, inverse and forward
  dynamics and a simulation, to 1e-9;
* the same robot written as ``bodies`` with the composed positions and rotations derives to the
  same equations;
* hostile URDFs (entities, DTDs, huge and deep trees, floating joints, loops) are refused with
  their error code and ``where``, and nothing a URDF names is opened.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.output.serialize import Printers
from lagrangelab.core.symbolic.derivation import derive_equations
from lagrangelab.core.symbolic.simplify import is_zero
from shared import shared_service
from urdf_hostile import EXTERNAL, HOSTILE_IDS, HOSTILE_URDFS
from urdf_random import random_chain

ROBOTS = Path(__file__).resolve().parents[1] / "server" / "lagrangelab" / "core" / "model" / "robots"
#: (seed, joints, aligned, prismatic joint): axes along ±x/±y/±z with quarter-turn rpy, and arbitrary
#: axes and rpy; five revolute joints are derived in the polynomial basis
CASES = [(1, 2, True, 1), (2, 3, True, 1), (3, 3, True, 1), (4, 3, False, 1), (5, 4, False, 1), (6, 5, True, None)]
#: the five-joint chain, a big arm against pinocchio, is in the reference set (`pytest -m reference`)
REFERENCE_CASES = {(6, 5, True, None)}


def _pinocchio(text: str):
    model = pin.buildModelFromXML(text)
    return model, model.createData()


@pytest.fixture(scope="module", params=[pytest.param(c, marks=[pytest.mark.reference] if c in REFERENCE_CASES else [],
                                                     id=f"seed{c[0]}-{c[1]}dof-{'aligned' if c[2] else 'any'}") for c in CASES])
def robot(request):
    seed, n, aligned, prismatic = request.param
    text = random_chain(seed, n, aligned=aligned, prismatic=prismatic)
    model, _ = import_urdf(text, "numeric")
    return text, model, n


def test_mass_matrix_and_bias_equal_pinocchio(robot):
    text, model, n = robot
    num = shared_service().numeric(model)
    pm, data = _pinocchio(text)
    rng = np.random.default_rng(5)
    for _ in range(3):
        q, v, a = rng.uniform(-1.5, 1.5, n), rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
        Mp = pin.crba(pm, data, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        np.testing.assert_allclose(num.mass_matrix(q), Mp, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(num.bias(q, v), pin.rnea(pm, data, q, v, np.zeros(n)), rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(num.inverse(q, v, a), pin.rnea(pm, data, q, v, a), rtol=1e-9, atol=1e-10)
        tau = rng.uniform(-3, 3, n)
        np.testing.assert_allclose(num.forward(q, v, tau), pin.aba(pm, data, q, v, tau), rtol=1e-9, atol=1e-9)


def test_simulation_equals_pinocchio_rk4(client, robot):
    text, model, n = robot
    q0, v0, dt, steps = [0.3] * n, [0.1] * n, 0.001, 200
    r = client.post("/api/simulate", json={"model": model, "q0": q0, "qdot0": v0, "t_final": dt * steps, "dt": dt,
                                           "integrator": "rk4", "samples": 2})
    assert r.status_code == 200, r.text
    pm, data = _pinocchio(text)
    q, v = np.array(q0), np.array(v0)
    zero = np.zeros(n)

    def f(q, v):
        return v, pin.aba(pm, data, q, v, zero)

    for _ in range(steps):  # the same classical RK4, with pinocchio's forward dynamics
        k1 = f(q, v)
        k2 = f(q + dt / 2 * k1[0], v + dt / 2 * k1[1])
        k3 = f(q + dt / 2 * k2[0], v + dt / 2 * k2[1])
        k4 = f(q + dt * k3[0], v + dt * k3[1])
        q, v = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]), v + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    np.testing.assert_allclose(r.json()["q"][-1], q, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(r.json()["qdot"][-1], v, rtol=1e-9, atol=1e-10)


def test_evaluate_over_http_is_rnea(client, robot):
    text, model, n = robot
    q, v, a = [0.2 * (k + 1) for k in range(n)], [-0.3] * n, [0.5] * n
    r = client.post("/api/evaluate", json={"model": model, "q": q, "qdot": v, "qddot": a})
    assert r.status_code == 200, r.text
    pm, data = _pinocchio(text)
    np.testing.assert_allclose(r.json()["tau"], pin.rnea(pm, data, np.array(q), np.array(v), np.array(a)), rtol=1e-9, atol=1e-10)


# ---- the tree and the bodies it stands for ------------------------------------------------------------

def test_a_tree_derives_like_the_bodies_it_composes():
    tree, _ = import_urdf((ROBOTS / "pan_tilt.urdf").read_text(), "symbolic")
    m = load_model(tree)
    p = Printers({}).sympy
    bodies = [{"name": b.name, "mass": p(b.mass), "com": [p(e) for e in b.com],
               "rotation": [[p(b.rotation[i, j]) for j in range(3)] for i in range(3)],
               "inertia": [[p(b.inertia[i, j]) for j in range(3)] for i in range(3)]} for b in m.bodies]
    flat = {k: v for k, v in tree.items() if k != "links"} | {"bodies": bodies, "name": "pan_tilt_bodies"}
    d_tree, d_flat = derive_equations(m), derive_equations(load_model(flat))
    for a, b in zip(d_tree.equations, d_flat.equations):
        assert is_zero(a - b)
    assert all(is_zero(x) for x in d_tree.mass_matrix - d_flat.mass_matrix)
    ids = [e.lhs for e in d_tree.step("kinematics").equations]
    assert ids[:2] == ["T_yaw_link", "T_pitch_link"]  # the homogeneous transforms come first


def test_the_pan_tilt_head_by_hand():
    """The head's tilt link (0.6 kg after the camera is merged, C 0.2167 m along its x axis) hangs
    from the tilt axis: g_tilt = −m c g cos(tilt), M_tilt,tilt = I_yy + m c²."""
    model, warnings = import_urdf((ROBOTS / "pan_tilt.urdf").read_text(), "numeric")
    assert any("merged" in w for w in warnings)
    d = derive_equations(load_model(model))
    tilt = d.model.symbols["tilt"]
    m, c = 0.6, (0.5 * 0.2 + 0.1 * 0.3) / 0.6  # the camera (0.1 kg at 0.3 m) merged into the pitch link
    Iyy = 0.004 + 0.5 * (0.2 - c) ** 2 + 1e-4 + 0.1 * (0.3 - c) ** 2
    assert float(d.gravity_vector[1].subs({tilt: 0.4, d.model.symbols["g"]: 9.81})) == pytest.approx(-m * c * 9.81 * np.cos(0.4), rel=1e-9)
    assert float(d.mass_matrix[1, 1]) == pytest.approx(Iyy + m * c * c, rel=1e-9)


# ---- the importer -----------------------------------------------------------------------------------

def test_quarter_turns_snap_and_parameters_are_named():
    model, _ = import_urdf((ROBOTS / "elbow_arm.urdf").read_text().replace(
        '<origin xyz="0.4 0 0"/>', '<origin xyz="0.4 0 0" rpy="1.5708 0 -3.14159"/>'), "symbolic")
    joints = {lk["name"]: lk.get("joint") for lk in model["links"]}
    assert joints["forearm"]["origin"]["rpy"] == ["pi/2", "0", "-pi"]
    assert model["coordinates"] == ["yaw", "shoulder", "elbow"]
    assert model["parameters"]["m_upper_arm"] == 1.5 and model["parameters"]["elbow_x"] == 0.4
    assert joints["upper_arm"]["limit"] == {"lower": -2.0, "upper": 2.0, "effort": 40.0, "velocity": 3.0}
    shared_service().load(model)


def test_links_without_inertia_are_reported_and_meshes_only_named():
    text = """<robot name="r"><link name="a"/><link name="b"><visual><geometry><mesh filename="file:///etc/shadow"/></geometry></visual></link>
      <link name="c"><inertial><mass value="1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>
      <joint name="j2" type="prismatic"><parent link="b"/><child link="c"/><axis xyz="1 0 0"/></joint></robot>"""
    model, warnings = import_urdf(text, "numeric")
    assert any("'b' has no inertial" in w for w in warnings) and any("'c' has a zero inertia" in w for w in warnings)
    assert model["links"][1]["visual"][0] == {"origin": {"xyz": [0.0, 0.0, 0.0], "rpy": [0.0, 0.0, 0.0]},
                                              "type": "mesh", "filename": "file:///etc/shadow"}


@pytest.mark.parametrize(("source", "code", "where"), HOSTILE_URDFS, ids=HOSTILE_IDS)
def test_hostile_urdfs_are_refused(client, source, code, where):
    r = client.post("/api/models/import", json={"format": "urdf", "source": source})
    assert r.status_code == 422, r.text
    assert r.json()["detail"]["error"] == code and r.json()["detail"]["where"] == where, r.json()
    assert client.get("/api/health").status_code == 200


def test_import_over_http_then_derive_and_simulate(client):
    r = client.post("/api/models/import", json={"format": "urdf", "source": (ROBOTS / "elbow_arm.urdf").read_text(),
                                                "parameters": "numeric"})
    assert r.status_code == 200, r.text
    model = r.json()["model"]
    d = client.post("/api/derive", json={"model": model}).json()
    assert d["steps"][0]["equations"][0]["lhs"] == "T_turret"
    s = client.post("/api/simulate", json={"model": model, "q0": [0, 0.3, -0.5], "qdot0": [0.2, 0, 0], "t_final": 0.5,
                                           "dt": 0.005, "samples": 3})
    assert s.status_code == 200 and len(s.json()["q"]) == 3


def test_cli_prints_the_model(tmp_path):
    exe = Path(sys.executable).with_name("lagrangelab")
    if not exe.exists():
        pytest.skip("the lagrangelab entry point is not installed next to this interpreter")
    out = subprocess.run([str(exe), "import-urdf", str(ROBOTS / "pan_tilt.urdf"), "--numeric"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["coordinates"] == ["pan", "tilt"] and "merged" in out.stderr
    bad = tmp_path / "bad.urdf"
    bad.write_text(EXTERNAL)
    out = subprocess.run([str(exe), "import-urdf", str(bad)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 1 and "bad_urdf" in out.stderr


def test_errors_are_model_errors():
    with pytest.raises(ModelError) as err:
        import_urdf("<robot/>", "numeric")
    assert err.value.code == "bad_urdf"
    assert sp.Symbol  # the module imports cleanly without the web layer (see test_layers)


def test_the_reading_agrees_with_yourdfpy(tmp_path):
    """yourdfpy, an independent URDF parser, reads the same joint origins, axes and inertials
    (checked on a chain with arbitrary axes and rpy, without the fixed link that is merged)."""
    import yourdfpy

    from lagrangelab.core.model.tree import axis_rotation, rpy_matrix  # noqa: F401  (the engine's own)

    text = random_chain(11, 3, fixed=False)
    path = tmp_path / "r.urdf"
    path.write_text(text)
    ref = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False)
    model, _ = import_urdf(text, "numeric")
    ours = {lk["name"]: lk for lk in model["links"]}
    for joint in ref.robot.joints:
        lk = ours[joint.child]
        R = np.array(rpy_matrix(sp.Matrix([sp.sympify(a) for a in lk["joint"]["origin"]["rpy"]])).evalf(), dtype=float)
        xyz = np.array([float(sp.sympify(x)) for x in lk["joint"]["origin"]["xyz"]])
        np.testing.assert_allclose(R, joint.origin[:3, :3], atol=1e-12)
        np.testing.assert_allclose(xyz, joint.origin[:3, 3], atol=1e-12)
        np.testing.assert_allclose([float(sp.sympify(a)) for a in lk["joint"]["axis"]], joint.axis / np.linalg.norm(joint.axis), atol=1e-12)
    for link in ref.robot.links:
        if link.inertial is None:
            continue
        ine = ours[link.name]["inertial"]
        assert float(ine["mass"]) == pytest.approx(link.inertial.mass)
        Rc = link.inertial.origin[:3, :3]
        I_link = np.array([[float(x) for x in row] for row in ine["inertia"]])
        np.testing.assert_allclose(I_link, Rc @ link.inertial.inertia @ Rc.T, atol=1e-9)


def test_constant_rotations_and_axes_are_exact():
    """A URDF's rpy of 0.3 rad and an axis (1, 1, 1)/√3 become rationals with c² + s² = 1 and
    |a| = 1 exactly (so R Rᵀ = I exactly and nothing is left over that no simplification
    removes), within 1e-11 of the floats (far below a URDF's own precision)."""
    import math

    import sympy as sp

    from lagrangelab.core.model.tree import _cos_sin, _unit, rpy_matrix

    for angle in (sp.Rational(3, 10), -sp.Rational(11144, 10000), sp.Rational(314159, 100000), -sp.Rational(31415, 10000)):
        c, s = _cos_sin(angle)
        assert c.is_Rational and s.is_Rational and c**2 + s**2 == 1
        assert abs(float(c) - math.cos(float(angle))) < 1e-11 and abs(float(s) - math.sin(float(angle))) < 1e-11
    R = rpy_matrix(sp.Matrix([sp.Rational(3, 10), -sp.Rational(7, 5), sp.Rational(2, 3)]))
    assert R * R.T == sp.eye(3)
    for axis in ([1, 1, 1], [0.2, -0.5, -0.84], [-1e-3, 0, -1]):
        a = _unit(sp.Matrix([sp.Rational(x) for x in axis]), "axis")
        assert (a.T * a)[0, 0] == 1
        assert np.allclose(np.array(a, dtype=float).ravel(), np.array(axis) / np.linalg.norm(axis), atol=1e-11)
    assert _cos_sin(sp.pi / 2) == (0, 1) and _cos_sin(sp.Symbol("q")) == (sp.cos(sp.Symbol("q")), sp.sin(sp.Symbol("q")))


def test_rounded_quarter_turns_and_near_axes_stay_within_the_contract():
    """Angles and axes whose tangent or projection lies just off a simple rational: tan(-1.570796/2)
    = -1 + 3.3e-7 has no rational with denominator below 9e6 nearer than -1 itself (a rotation
    3.3e-7 off, issue 23), -3.1416 was 3.8e-12 off. Each exact factor is within 3e-13 of the
    floats, still exactly on the unit circle and sphere; and the 7-joint published-style arm
    imported with ``snap: false`` has every joint placement within 1e-12 of pinocchio's on the same
    text (rotation and translation, entry by entry)."""
    import math

    from lagrangelab.core.model.tree import _cos_sin, _unit, rpy_matrix
    from urdf_published import published_arm

    for text in ("-1.570796", "1.5708", "-3.1416", "3.1416", "1.57079", "-0.785398", "0.7853982"):
        angle = sp.Rational(text)
        c, s = _cos_sin(angle)
        assert c.is_Rational and s.is_Rational and c**2 + s**2 == 1
        assert max(abs(float(c) - math.cos(float(angle))), abs(float(s) - math.sin(float(angle)))) <= 3e-13, text
    for axis in ([1e-7, 0, 1], [0, -3e-7, -1], [0.7071068, 0, 0.7071068]):
        a = _unit(sp.Matrix([sp.Rational(x) for x in axis]), "axis")
        assert (a.T * a)[0, 0] == 1
        assert np.abs(np.array(a, dtype=float).ravel() - np.array(axis) / np.linalg.norm(axis)).max() <= 3e-13, axis
    text = published_arm(8, 7, prismatic=4)
    data, _ = import_urdf(text, parameters="numeric", snap=False)
    tree = load_model(data).tree
    pm = pin.buildModelFromXML(text)
    assert tree is not None and [lk.name for lk in tree[1:]] == [f"link_{k}" for k in range(1, 8)]
    for k, lk in enumerate(tree[1:], start=1):
        assert lk.joint is not None
        R = np.array(rpy_matrix(lk.joint.rpy).evalf(30), dtype=float)
        p = np.array(lk.joint.xyz.evalf(30), dtype=float).ravel()
        assert np.abs(R - pm.jointPlacements[k].rotation).max() <= 1e-12, lk.name
        assert np.abs(p - pm.jointPlacements[k].translation).max() <= 1e-12, lk.name
