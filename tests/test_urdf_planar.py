"""A wheeled robot's URDF with a planar base joint: the lecture's mobile robot (issue 23, "Beyond the anchors").

References, none of which use the importer's merge or the engine's planar-body commentary:

* the merged mass, centre of mass and yaw inertia computed here by hand from the numbers typed
  in ``robots/diff_drive.urdf`` (parallel-axis theorem, the payload's rolled inertia axes and the
  wheels' quarter-turn written out);
* the lecture's equations m(u̇ − v r − x_bc r² − y_bc ṙ) = F_x etc., typed in;
* the built-in ``mobile_robot`` and ``differential_drive`` models, given the same numbers;
* pinocchio on the same URDF text (its planar joint's velocity is (u, v, r) in the base frame):
  M's base block and the base wrench of RNEA with the wheels at rest.
"""

from __future__ import annotations

import json
import math
from importlib import resources

import numpy as np
import pytest
import sympy as sp
from fastapi.testclient import TestClient

from lagrangelab.api.app import create_app
from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.builtin import builtin_data
from lagrangelab.core.model.urdf import read_urdf
from mechanics_reference import R, assert_identically_zero

URDF = (resources.files("lagrangelab.core.model") / "robots" / "diff_drive.urdf").read_text()

m, Iz, xb, yb = R("m"), R("I_z"), R("x_bc"), R("y_bc")
u, v, r, ud, vd, rd = (R(n) for n in ("u", "v", "r", "u_dot", "v_dot", "r_dot"))

#: the lecture's equations (F_x, F_y, M_z at B, body axes), typed in
LECTURE = [
    m * (ud - v * r - xb * r**2 - yb * rd),
    m * (vd + u * r - yb * r**2 + xb * rd),
    Iz * rd + m * (xb * (vd + u * r) - yb * (ud - v * r)) + m * rd * (xb**2 + yb**2),
]


def _by_hand() -> dict[str, float]:
    """m, x_bc, y_bc, I_z of the file's links, merged here: (mass, centre in the base frame, I_zz
    in base axes about the link's own centre). The payload's axes are rolled by 0.3 rad, so its
    base-frame I_zz = sin² 0.3 I_yy + cos² 0.3 I_zz; the wheels are rolled by −π/2 (their local y
    is the base's −z), so their base-frame I_zz is their local I_yy."""
    parts = [
        (5.0, (0.02, 0.0), 0.17883),  # base_link
        (6.0, (0.2, 0.1), math.sin(0.3) ** 2 * 0.0122 + math.cos(0.3) ** 2 * 0.0144),  # payload
        (0.5, (0.0, 0.2), 0.00035),  # wheel_left
        (0.5, (0.0, -0.2), 0.00035),  # wheel_right
        (0.2, (-0.2 - 0.015, 0.0), 0.00002),  # caster_swivel
        (0.1, (-0.2 - 0.03, 0.0), 0.000036),  # caster_wheel
    ]
    mass = sum(p[0] for p in parts)
    cx = sum(p[0] * p[1][0] for p in parts) / mass
    cy = sum(p[0] * p[1][1] for p in parts) / mass
    izz = sum(p[2] + p[0] * ((p[1][0] - cx) ** 2 + (p[1][1] - cy) ** 2) for p in parts)
    return {"m": mass, "x_bc": cx, "y_bc": cy, "I_z": izz}


BY_HAND = _by_hand()


@pytest.fixture(scope="module")
def client() -> TestClient:
    return TestClient(create_app())


def _plain(text: str) -> sp.Expr:
    e = sp.sympify(text)
    return e.xreplace({s: R(s.name) for s in e.free_symbols})


# ---- the import -----------------------------------------------------------------------------------

def test_the_merged_body_is_the_files_numbers_merged_by_hand():
    params = builtin_data("diff_drive_urdf")["parameters"]
    assert set(params) == set(BY_HAND)
    for k, value in BY_HAND.items():
        assert params[k] == pytest.approx(value, rel=1e-12, abs=1e-15), k
    assert math.hypot(params["x_bc"], params["y_bc"]) > 0.1  # the payload moves C visibly off B


def test_the_model_has_the_mobile_robots_structure():
    data = builtin_data("diff_drive_urdf")
    assert data["coordinates"] == ["X", "Y", "psi"]
    assert data["speeds"] == builtin_data("mobile_robot")["speeds"]
    assert data["inputs"] == builtin_data("mobile_robot")["inputs"]
    (body,) = data["bodies"]
    assert body["rotation_z"] == "psi" and body["mass"] == "m" and body["inertia"] == "I_z"
    assert body["com"] == builtin_data("mobile_robot")["bodies"][0]["com"]
    assert body["size"] == [0.56, 0.34, 0.12]  # the base link's box


def test_the_import_says_what_it_assumed():
    out = read_urdf(URDF, "numeric", wheels="no_slip")
    text = "\n".join(out.warnings)
    assert "is planar" in text and "m = 12.3 kg" in text
    assert "I_a/rho^2 = 0.25 kg" in text  # 0.000625 / 0.05²: the spin inertia left out, said
    assert "caster_swivel_joint' turns about the vertical" in text
    assert "follows from the other wheels'" in text  # the right wheel's row is the left's
    assert {s["joint"] for s in out.snapped} == {"wheel_left_joint", "wheel_right_joint"}
    base = out.planar_base
    assert base is not None and base["casters"] == ["caster_swivel_joint"] and base["mode"] == "no_slip"
    assert [w["constraint"] for w in base["wheels"]] == ["offered", "dependent"]
    assert [w["radius"] for w in base["wheels"]] == [0.05, 0.05]
    assert out.model["constraints"] == [{"pfaffian": ["-sin(psi)", "cos(psi)", "0"], "name": "lam_wheel_left"}]


def test_without_snapping_the_files_rounded_quarter_turns_tilt_the_wheels_slightly():
    out = read_urdf(URDF, "symbolic", snap=False, wheels="no_slip")
    assert out.snapped == []
    assert sum("rad off the horizontal" in w for w in out.warnings) == 2  # 1.5708 is not quite pi/2
    for k, value in BY_HAND.items():
        assert out.model["parameters"][k] == pytest.approx(value, rel=1e-9), k
    assert out.model["constraints"][0]["pfaffian"] == ["-sin(psi)", "cos(psi)", "0"]


# ---- the lecture's equations -----------------------------------------------------------------------

@pytest.mark.parametrize("model_id", ["diff_drive_urdf", "diff_drive_urdf_rolling"])
def test_body_frame_equations_are_the_lectures(client, model_id):
    body = client.post("/api/derive", json={"model": model_id}).json()
    eqs = body["body_frame"]["equations"]
    assert [e["lhs"] for e in eqs] == ["F_x", "F_y", "M_z"]
    for k in range(3):
        assert_identically_zero(_plain(eqs[k]["sympy"]) - LECTURE[k], f"{model_id} equation {k + 1}")


def _run(client, model, **req):
    body = {"model": model, "t_final": 2.0, "dt": 0.01, "integrator": "rk4"} | req
    res = client.post("/api/simulate", json=body)
    assert res.status_code == 200, res.text
    return res.json()


def test_it_moves_as_the_builtin_mobile_robot_with_the_same_numbers(client):
    inputs = ["2*cos(t)", "0.5 - t/4", "0.3*sin(3*t)"]
    start = {"nu0": [0.4, -0.1, 0.8], "pose0": [0.1, -0.2, 0.3], "inputs": inputs}
    ours = _run(client, "diff_drive_urdf", **start)
    theirs = _run(client, "mobile_robot", params=BY_HAND, **start)
    for key in ("pose", "nu"):
        np.testing.assert_allclose(ours[key], theirs[key], rtol=1e-10, atol=1e-12, err_msg=key)
    assert np.ptp(np.array(ours["pose"])[:, 2]) > 0.5  # it turns


def test_rolling_it_moves_as_the_builtin_differential_drive_with_the_same_numbers(client):
    start = {"nu0": [0.5, 0.0, 0.6], "pose0": [0.0, 0.1, -0.4]}
    assert builtin_data("diff_drive_urdf_rolling")["inputs"] == ["tau_wheel_right", "tau_wheel_left"]  # right first
    ours = _run(client, "diff_drive_urdf_rolling", inputs=["0.1 + 0.05*t", "0.2*sin(t)"], **start)
    theirs = _run(client, "differential_drive", params=BY_HAND | {"b": 0.2, "rho": 0.05},
                  inputs=["0.1 + 0.05*t", "0.2*sin(t)"], **start)  # tau_R, tau_L
    for key in ("pose", "nu", "multipliers"):
        np.testing.assert_allclose(ours[key], theirs[key], rtol=1e-10, atol=1e-12, err_msg=key)
    assert np.abs(np.array(ours["nu"])[:, 1]).max() < 1e-12  # no side slip of the axle
    assert np.abs(np.array(ours["multipliers"])).max() > 0.1  # the tyres do push


def test_a_wheel_turning_about_minus_y_drives_the_other_way(client):
    """The right wheel's joint axis flipped (0 0 −1): its torque pushes along a × z, now backwards."""
    flipped = URDF.replace('<origin xyz="0 -0.2 0" rpy="-1.5708 0 0"/>\n    <axis xyz="0 0 1"/>',
                           '<origin xyz="0 -0.2 0" rpy="-1.5708 0 0"/>\n    <axis xyz="0 0 -1"/>')
    assert flipped != URDF
    model = client.post("/api/models/import", json={"source": flipped, "wheels": "no_slip"}).json()["model"]
    start = {"nu0": [0.5, 0.0, 0.6], "pose0": [0.0, 0.1, -0.4], "t_final": 1.0}
    ours = _run(client, model, inputs=["-0.1", "0.2"], **start)  # right, left
    same = _run(client, "diff_drive_urdf_rolling", inputs=["0.1", "0.2"], **start)
    np.testing.assert_allclose(ours["pose"], same["pose"], rtol=1e-10, atol=1e-12)
    assert "scene" not in model  # the scene's wheel rates read a forward turn about +y_b


# ---- pinocchio on the same file ------------------------------------------------------------------

def test_pinocchio_agrees_on_the_same_urdf():
    """pinocchio's planar joint: configuration (x, y, cos ψ, sin ψ), velocity (u, v, r) in the base
    frame. With the wheels and caster at rest (angle 0), M's base block is M_RB and RNEA's base
    wrench is (F_x, F_y, M_z) of the lecture's equations with the hand-merged numbers."""
    import pinocchio as pin

    pm = pin.buildModelFromXML(URDF)
    pm.gravity.linear = np.zeros(3)
    data = pm.createData()
    assert pm.joints[1].shortname() == "JointModelPlanar" and pm.nv == 3 + 4
    numbers = {m: BY_HAND["m"], Iz: BY_HAND["I_z"], xb: BY_HAND["x_bc"], yb: BY_HAND["y_bc"]}
    lecture = [sp.lambdify([u, v, r, ud, vd, rd], e.xreplace(numbers)) for e in LECTURE]
    rng = np.random.default_rng(23)
    for _ in range(5):
        X, Y, psi = rng.uniform(-2, 2, 3)
        q = np.concatenate([[X, Y, math.cos(psi), math.sin(psi)], [1.0, 0.0] * 4])
        nu, nu_dot = rng.uniform(-2, 2, 3), rng.uniform(-3, 3, 3)
        vel, acc = np.concatenate([nu, np.zeros(4)]), np.concatenate([nu_dot, np.zeros(4)])
        tau = pin.rnea(pm, data, q, vel, acc)[:3]
        expected = [f(*nu, *nu_dot) for f in lecture]
        np.testing.assert_allclose(tau, expected, rtol=1e-9, atol=1e-10)
        M = pin.crba(pm, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        M_rb = np.array([[BY_HAND["m"], 0, -BY_HAND["m"] * BY_HAND["y_bc"]],
                         [0, BY_HAND["m"], BY_HAND["m"] * BY_HAND["x_bc"]],
                         [-BY_HAND["m"] * BY_HAND["y_bc"], BY_HAND["m"] * BY_HAND["x_bc"],
                          BY_HAND["I_z"] + BY_HAND["m"] * (BY_HAND["x_bc"] ** 2 + BY_HAND["y_bc"] ** 2)]])
        np.testing.assert_allclose(M[:3, :3], M_rb, rtol=1e-9, atol=1e-12)


# ---- what a planar base may carry, and errors --------------------------------------------------------

def _robot(extra: str, base_joint: str = '<joint name="base" type="planar"><parent link="odom"/><child link="b"/>'
                                         '<axis xyz="0 0 1"/></joint>') -> str:
    return ('<robot name="t"><link name="odom"/><link name="b"><inertial><mass value="2"/>'
            '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>'
            f"{base_joint}{extra}</robot>")


def _wheel(name: str, xyz: str, rpy: str = "-1.5708 0 0") -> str:
    return (f'<link name="{name}"><visual><geometry><cylinder radius="0.1" length="0.02"/></geometry></visual>'
            f'<inertial><mass value="0.2"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.002"/></inertial></link>'
            f'<joint name="{name}_j" type="continuous"><parent link="b"/><child link="{name}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="0 0 1"/></joint>')


def test_a_wheels_damping_is_said_to_be_left_out():
    damped = _wheel("l", "0 0.2 0").replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 1"/><dynamics damping="0.1"/>')
    out = read_urdf(_robot(damped), "numeric")
    assert any(w.startswith("Not imported: the <mimic> or <dynamics> of 'l_j'") for w in out.warnings)
    assert "dissipation" not in out.model


def test_wheels_on_crossed_axes_give_two_constraints_and_three_lock_the_body():
    two = read_urdf(_robot(_wheel("l", "0 0.2 0") + _wheel("r", "0 -0.2 0") + _wheel("f", "0.3 0 0", "-1.5708 0 1.5708")),
                    "numeric", wheels="no_slip")
    assert len(two.model["constraints"]) == 2  # v = 0 and u = 0: B may only turn on the spot
    three = read_urdf(_robot(_wheel("l", "0 0.2 0") + _wheel("f", "0.3 0 0", "-1.5708 0 1.5708")
                             + _wheel("k", "-0.3 0.1 0", "-1.5708 0 0.7")), "numeric", wheels="no_slip")
    assert "constraints" not in three.model and any("could not move at all" in w for w in three.warnings)


PRISMATIC = ('<link name="s"/><joint name="lift" type="prismatic"><parent link="b"/><child link="s"/>'
             '<axis xyz="0 0 1"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>')


@pytest.mark.parametrize(("source", "wheels", "code", "where"), [
    (_robot(""), None, None, None),
    (_robot("", '<joint name="base" type="floating"><parent link="odom"/><child link="b"/></joint>'), None,
     "unsupported_joint", "robot/joint[1]/@type"),
    (_robot("", '<joint name="base" type="planar"><parent link="odom"/><child link="b"/><axis xyz="1 0 0"/></joint>'), None,
     "unsupported_joint", "robot/joint[1]/axis"),
    (_robot(PRISMATIC), None, "unsupported_joint", "robot/joint[2]/@type"),
    (_robot(_wheel("w", "0 0.2 0", "-0.5 0 0")), None, "unsupported_joint", "robot/joint[2]/axis"),
    (_robot("").replace('<inertial><mass value="2"/>', '<inertial><mass value="0"/>'), None, "bad_urdf", "robot/joint[1]"),
    ('<robot name="a"><link name="w"/><link name="l"/><joint name="j" type="revolute"><parent link="w"/>'
     '<child link="l"/><axis xyz="0 0 1"/></joint></robot>', "no_slip", "bad_shape", "wheels"),
])
def test_import_answers_or_refuses_clearly(client, source, wheels, code, where):
    req = {"source": source} | ({"wheels": wheels} if wheels else {})
    res = client.post("/api/models/import", json=req)
    if code is None:
        assert res.status_code == 200, res.text
        assert res.json()["planar_base"]["wheels"] == []
        return
    assert res.status_code == 422, res.text
    detail = res.json()["detail"]
    assert (detail["error"], detail["where"]) == (code, where), detail
    assert detail["message"]


def test_the_floating_message_points_to_the_planar_joint():
    with pytest.raises(ModelError) as err:
        read_urdf(_robot("", '<joint name="base" type="floating"><parent link="odom"/><child link="b"/></joint>'))
    assert "planar joint (axis 0 0 1)" in err.value.message


def test_an_axle_ahead_of_b_forbids_sideways_motion_of_the_axle_not_of_b(client):
    """Wheels at x = 0.05: the constraint is v + 0.05 r = 0 (the axle's sway), and the robot
    derives and moves with it (B itself slips sideways by −0.05 r)."""
    ahead = URDF.replace('xyz="0 0.2 0"', 'xyz="0.05 0.2 0"').replace('xyz="0 -0.2 0"', 'xyz="0.05 -0.2 0"')
    model = client.post("/api/models/import", json={"source": ahead, "wheels": "no_slip", "parameters": "numeric"}).json()["model"]
    assert model["constraints"][0]["pfaffian"] == ["-sin(psi)", "cos(psi)", "0.05"]
    assert "body_frame" in client.post("/api/derive", json={"model": model}).json()
    out = _run(client, model, nu0=[0.5, -0.025, 0.5], pose0=[0, 0, 0], inputs=["0.1", "0.2"], t_final=1.0)
    nu = np.array(out["nu"])
    np.testing.assert_allclose(nu[:, 1] + 0.05 * nu[:, 2], 0.0, atol=1e-9)
    assert np.abs(nu[:, 1]).max() > 1e-3


def test_the_cli_imports_the_planar_base_with_its_wheels(tmp_path, capsys):
    from lagrangelab.cli import main

    path = tmp_path / "diff_drive.urdf"
    path.write_text(URDF)
    assert main(["import-urdf", str(path), "--numeric", "--wheels", "no_slip"]) == 0
    out = capsys.readouterr()
    model = json.loads(out.out)
    assert model["inputs"] == ["tau_wheel_right", "tau_wheel_left"] and len(model["constraints"]) == 1
    assert "is planar" in out.err


def test_the_scenes_draw_the_base_box_and_c_off_b_by_the_merged_offset(service):
    """The free body gets the mobile robot's scene, the rolling one the differential drive's
    (wheels on the axle, torque sliders named by the model's inputs); C is drawn at (x_bc, y_bc)."""
    import viser

    from lagrangelab.scene.hub import SceneCatalog, create_session
    from lagrangelab.scene.mobile_scene import DifferentialDriveSession, MobileRobotSession

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    cat = SceneCatalog(service)
    try:
        for model_id, kind in (("diff_drive_urdf", MobileRobotSession), ("diff_drive_urdf_rolling", DifferentialDriveSession)):
            s = create_session(server, cat, model_id)
            s.start()
            assert s.ready.wait(60) and s.error is None, s.error
            s.stop(timeout_s=60)
            assert isinstance(s, kind)
            assert s.size == (0.56, 0.34, 0.12)
            np.testing.assert_allclose(s.c_node.position[:2], [BY_HAND["x_bc"], BY_HAND["y_bc"]], rtol=1e-9)
        assert [sl.label for sl in s.tau_sliders] == ["tau_wheel_right (N·m)", "tau_wheel_left (N·m)"]
    finally:
        server.stop()
