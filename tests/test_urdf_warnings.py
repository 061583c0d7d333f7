"""What the URDF importer changes, drops or finds wrong is said (issue 23), against references:

* snapping: each angle made a quarter turn is named with the size of the change; ``snap:
  false`` keeps the file's numbers, and then pinocchio on the literal file (rounded quarter
  turns, non-round constants) agrees to 1e-9 on M(q) and h(q, q̇) = rnea(q, q̇, 0);
* links whose inertia is missing, zero, not positive semidefinite or against the triangle
  inequality are warned about; elements the importer does not read are listed;
* a mimic joint is the holonomic constraint q_m = k q + c (a simulation's follower obeys it);
  ``<dynamics damping>`` is Rayleigh's dissipation (τ gains d q̇: the force −d q̇ is balanced);
* a xacro file is named as such, ``world`` without its link says to add it, and a 12-joint
  robot (13 links) is accepted where 12 coordinates are allowed.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf, read_urdf
from shared import shared_service
from urdf_random import random_chain

INERTIA = '<inertia ixx="{a}" ixy="{d}" ixz="0.0013" iyy="{b}" iyz="-0.0021" izz="{c}"/>'


def _link(name: str, mass: float, com: str, a: float, b: float, c: float, d: float = 0.0011) -> str:
    return (f'<link name="{name}"><inertial><origin xyz="{com}" rpy="0.2113 -0.0371 0.4417"/><mass value="{mass}"/>'
            + INERTIA.format(a=a, b=b, c=c, d=d) + "</inertial></link>")


#: a published-style arm: quarter turns rounded to 4-5 digits, non-round lengths and masses, an
#: arbitrary angle, a fixed tool flange
LITERAL = f"""<?xml version="1.0"?>
<robot name="literal_arm">
  <link name="base_link"/>
  {_link("shoulder", 1.7321, "0.0113 -0.0271 0.0917", 0.0131, 0.0117, 0.0093)}
  {_link("upper_arm", 2.2369, "0.1573 0.0031 0.0127", 0.0071, 0.0432, 0.0418)}
  {_link("forearm", 0.9137, "0.1211 -0.0093 0.0041", 0.0023, 0.0171, 0.0162)}
  {_link("flange", 0.1379, "0 0 0.0117", 0.0002, 0.0002, 0.0003, 0.0)}
  <joint name="yaw" type="revolute"><parent link="base_link"/><child link="shoulder"/>
    <origin xyz="0 0 0.1519" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
  <joint name="pitch" type="revolute"><parent link="shoulder"/><child link="upper_arm"/>
    <origin xyz="0.0137 0.1198 0" rpy="1.5708 0 3.1416"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="-0.24365 0.0021 0.0093" rpy="0 -1.57079 0.37"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
  <joint name="tool" type="fixed"><parent link="forearm"/><child link="flange"/>
    <origin xyz="0.21325 0 0" rpy="-1.5708 0 0"/></joint>
</robot>"""


def _pinocchio_mh(text: str, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    model = pin.buildModelFromXML(text)
    data = model.createData()
    M = pin.crba(model, data, q)
    return np.triu(M) + np.triu(M, 1).T, pin.rnea(model, data, q, v, np.zeros(model.nv))


# ---- snapping -----------------------------------------------------------------------------------

def test_each_snapped_angle_is_named_with_its_change():
    out = read_urdf(LITERAL, "numeric")
    got = {(s["joint"], s["angle"]): s for s in out.snapped}
    assert set(got) == {("pitch", "roll"), ("pitch", "yaw"), ("elbow", "pitch")}  # the tool's roll is composed away
    assert got[("pitch", "roll")]["model"] == "pi/2" and got[("pitch", "yaw")]["model"] == "pi"
    assert got[("pitch", "roll")]["change"] == pytest.approx(math.pi / 2 - 1.5708, abs=1e-15)
    assert got[("pitch", "yaw")]["change"] == pytest.approx(math.pi - 3.1416, abs=1e-15)
    assert got[("elbow", "pitch")]["change"] == pytest.approx(-math.pi / 2 + 1.57079, abs=1e-15)
    said = [w for w in out.warnings if "snapped" in w]
    assert len(said) == 3 and any("'pitch'" in w and "roll 1.5708" in w and "-3.67e-06 rad" in w for w in said)
    joints = {lk["name"]: lk.get("joint") for lk in out.model["links"]}
    assert joints["upper_arm"]["origin"]["rpy"] == ["pi/2", "0", "pi"]
    composed = _two_links('<link name="arm"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>'
                          '<link name="plate"/><joint name="mount" type="fixed"><parent link="base"/><child link="plate"/>'
                          '<origin rpy="0 0 1.5708"/></joint>').replace('<parent link="base"/><child link="arm"/>', '<parent link="plate"/><child link="arm"/>')
    (entry,) = read_urdf(composed, "numeric").snapped
    assert (entry["joint"], entry["angle"], entry["model"], entry["via"]) == ("j", "yaw", "pi/2", ["mount"])
    exact = random_chain(3, 3, aligned=True)  # quarter turns written as doubles: a double's own π/2 changes nothing worth saying
    assert read_urdf(exact, "numeric").snapped == []


@pytest.fixture(scope="module")
def literal_numeric():
    model, warnings = import_urdf(LITERAL, "numeric", snap=False)
    return model, warnings, shared_service().numeric(model)


def test_snap_false_keeps_the_files_numbers(literal_numeric):
    model, warnings, _ = literal_numeric
    assert not any("snapped" in w for w in warnings)
    joints = {lk["name"]: lk.get("joint") for lk in model["links"]}
    assert joints["upper_arm"]["origin"]["rpy"] == ["1.5708", "0", "3.1416"]
    assert joints["forearm"]["origin"]["rpy"] == ["0", "-1.57079", "0.37"]


def test_snap_false_agrees_with_pinocchio_on_the_literal_file(literal_numeric):
    """M(q) and h(q, q̇) at random states, to 1e-9 relative; the snapped model differs from the
    literal file by more than that (so the literal numbers are what is compared)."""
    _, _, num = literal_numeric
    snapped = shared_service().numeric(import_urdf(LITERAL, "numeric")[0])
    rng = np.random.default_rng(23)
    worst_snapped = 0.0
    for _ in range(5):
        q, v = rng.uniform(-2.5, 2.5, 3), rng.uniform(-2, 2, 3)
        M, h = _pinocchio_mh(LITERAL, q, v)
        np.testing.assert_allclose(num.mass_matrix(q), M, rtol=1e-9, atol=1e-12 * np.abs(M).max())
        np.testing.assert_allclose(num.bias(q, v), h, rtol=1e-9, atol=1e-12 * np.abs(h).max())
        worst_snapped = max(worst_snapped, float(np.abs(snapped.mass_matrix(q) - M).max() / np.abs(M).max()))
    assert worst_snapped > 1e-7


def test_snap_over_http(client):
    r = client.post("/api/models/import", json={"source": LITERAL, "parameters": "numeric", "snap": False})
    assert r.status_code == 200, r.text
    assert r.json()["snapped"] == [] and r.json()["model"]["links"][2]["joint"]["origin"]["rpy"][0] == "1.5708"
    assert r.json()["dropped"] == []
    r = client.post("/api/models/import", json={"source": LITERAL, "parameters": "numeric"})
    first = r.json()["snapped"][0]
    assert (first["joint"], first["angle"], first["where"]) == ("pitch", "roll", "robot/joint[2]/origin/@rpy")


# ---- inertias and what is not read --------------------------------------------------------------

def _two_links(second: str) -> str:
    return (f'<robot name="r"><link name="base"/>{second}'
            '<joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/></joint></robot>')


@pytest.mark.parametrize(("inertial", "said"), [
    ("", "Link 'arm' has no inertial"),
    ('<inertial><mass value="0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>', "Link 'arm' has a mass of 0."),
    ('<inertial><mass value="1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>', "'arm' has a zero inertia tensor"),
    ('<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.3"/></inertial>',
     "break the triangle inequality I1 + I2 >= I3 (by 0.1, 0.33 of I3)"),
    ('<inertial><mass value="1"/><inertia ixx="0.1" ixy="0.2" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>',
     "not positive semidefinite (principal moments -0.1, 0.1, 0.3)"),
], ids=["missing", "zero-mass", "zero-tensor", "triangle", "indefinite"])
def test_links_whose_inertia_no_body_has_are_warned_about(inertial, said):
    warnings = read_urdf(_two_links(f'<link name="arm">{inertial}</link>'), "numeric").warnings
    assert any(said in w for w in warnings), warnings
    assert any("'base' has no inertial" in w and "root link" in w for w in warnings)


def test_a_massless_fixed_frame_is_said_once():
    """A tool frame without mass, fixed to the last link: one sentence says it has no mass and is
    merged (it was two: its inertia's and its merge's)."""
    text = (_two_links('<link name="arm"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" '
                       'iyz="0" izz="0.1"/></inertial></link>')
            .replace("</robot>", '<link name="tool"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" '
                     'iyz="0" izz="0"/></inertial></link><joint name="t" type="fixed"><parent link="arm"/>'
                     '<child link="tool"/></joint></robot>'))
    said = [w for w in read_urdf(text, "numeric").warnings if "'tool'" in w]
    assert said == ["Link 'tool' has no mass and is fixed to 'arm' (joint 't'): merged into it (a frame: the dynamics "
                    "are the same)."], said


def test_a_valid_inertia_and_a_thin_rod_are_not_warned_about():
    rod = '<inertial><mass value="1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0.25" iyz="0" izz="0.25"/></inertial>'
    warnings = read_urdf(_two_links(f'<link name="arm">{rod}</link>'), "numeric").warnings
    assert not any("'arm'" in w for w in warnings), warnings


def test_what_is_not_read_is_listed():
    text = """<robot name="r" xmlns:drake="http://drake.mit.edu"><material name="blue"/>
      <link name="base"/><link name="arm"><collision><geometry><box size="1 1 1"/></geometry></collision>
      <collision><geometry><box size="1 1 1"/></geometry></collision>
      <inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
      <joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
        <dynamics damping="0.2" friction="0.4"/><drake:rotor_inertia value="0.01"/></joint>
      <transmission name="t"><joint name="j"/></transmission><gazebo/></robot>"""
    out = read_urdf(text, "numeric")
    dropped = {d.element: (d.count, d.where) for d in out.dropped}
    assert dropped == {"material": (1, "robot/material[1]"), "collision": (2, "robot/link[2]/collision[1]"),
                       "drake:rotor_inertia": (1, "robot/joint[1]/drake:rotor_inertia[1]"),
                       "transmission": (1, "robot/transmission[1]"), "gazebo": (1, "robot/gazebo[1]")}
    assert any(w.startswith("Not imported: <collision> (2 elements, the first at robot/link[2]/collision[1])") for w in out.warnings)
    assert any("Coulomb friction of 1 joint (0.4 at 'j'; <dynamics friction> first at robot/joint[1]/dynamics/@friction)" in w
               for w in out.warnings)


# ---- mimic joints and damping -------------------------------------------------------------------

GRIPPER = """<robot name="gripper"><link name="base"/>
  <link name="palm"><inertial><mass value="0.8"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.003"/></inertial></link>
  <link name="left"><inertial><origin xyz="0 0.02 0.04"/><mass value="0.1"/><inertia ixx="2e-5" ixy="0" ixz="0" iyy="2e-5" iyz="0" izz="1e-5"/></inertial></link>
  <link name="right"><inertial><origin xyz="0 -0.02 0.04"/><mass value="0.15"/><inertia ixx="2e-5" ixy="0" ixz="0" iyy="2e-5" iyz="0" izz="1e-5"/></inertial></link>
  <joint name="wrist" type="revolute"><parent link="base"/><child link="palm"/><origin rpy="1.5708 0 0"/><axis xyz="1 0 0"/>
    <dynamics damping="0.05"/></joint>
  <joint name="finger_left" type="prismatic"><parent link="palm"/><child link="left"/><origin xyz="0 0.01 0.05"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/></joint>
  <joint name="finger_right" type="prismatic"><parent link="palm"/><child link="right"/><origin xyz="0 -0.01 0.05"/><axis xyz="0 1 0"/>
    <mimic joint="finger_left" multiplier="-1.5" offset="0.002"/></joint>
</robot>"""


def test_a_mimic_joint_is_a_holonomic_constraint_the_follower_obeys(client):
    r = client.post("/api/models/import", json={"source": GRIPPER, "parameters": "numeric"})
    assert r.status_code == 200, r.text
    model = r.json()["model"]
    assert model["constraints"] == [{"holonomic": "finger_right - (-1.5*finger_left + 0.002)", "name": "lambda_finger_right"}]
    assert any("'finger_right' mimics 'finger_left'" in w for w in r.json()["warnings"])
    q0, v0 = [0.3, 0.01, -1.5 * 0.01 + 0.002], [1.0, 0.05, -1.5 * 0.05]
    s = client.post("/api/simulate", json={"model": model, "q0": q0, "qdot0": v0, "inputs": ["0", "0.4*sin(3*t)", "0"],
                                           "t_final": 1.0, "dt": 0.001, "integrator": "rk4", "samples": 11})
    assert s.status_code == 200, s.text
    q = np.array(s.json()["q"])
    assert np.ptp(q[:, 1]) > 1e-3  # the leader moves
    np.testing.assert_allclose(q[:, 2], -1.5 * q[:, 1] + 0.002, atol=1e-8)
    assert np.abs(np.array(s.json()["multipliers"])).max() > 0  # the constraint does work on the fingers


def test_a_mimic_of_a_missing_joint_is_refused_where_it_is():
    with pytest.raises(ModelError) as err:
        import_urdf(GRIPPER.replace('mimic joint="finger_left"', 'mimic joint="thumb"'), "numeric")
    assert err.value.code == "bad_urdf" and err.value.where == "robot/joint[3]/mimic/@joint"
    assert "'thumb', which is not a joint" in err.value.message


def test_damping_is_a_viscous_dissipation(client):
    """τ = M q̈ + h + ∂D/∂q̇ with D = ½ d q̇²: the damped model needs d q̇ more torque than the
    same file without its <dynamics>, on the damped joint only."""
    model, _ = import_urdf(GRIPPER, "numeric")
    assert model["dissipation"] == "0.05*wrist_dot**2/2"
    plain, _ = import_urdf(GRIPPER.replace('<dynamics damping="0.05"/>', ""), "numeric")
    q, v, a = [0.4, 0.01, -0.013], [1.3, 0.02, -0.03], [0.5, 0.1, -0.15]
    tau = [client.post("/api/evaluate", json={"model": m, "q": q, "qdot": v, "qddot": a}).json()["tau"] for m in (model, plain)]
    np.testing.assert_allclose(np.array(tau[0]) - np.array(tau[1]), [0.05 * 1.3, 0.0, 0.0], atol=1e-12)
    symbolic, _ = import_urdf(GRIPPER, "symbolic")
    assert symbolic["dissipation"] == "d_wrist*wrist_dot**2/2" and symbolic["parameters"]["d_wrist"] == 0.05


# ---- files that are not quite URDF, and the limits ----------------------------------------------

def test_a_xacro_file_is_named_as_such(client):
    xacro = """<?xml version="1.0"?><robot name="arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
      <xacro:property name="l" value="0.3"/><xacro:macro name="seg" params="n"><link name="${n}"/></xacro:macro>
      <xacro:seg n="a"/></robot>"""
    r = client.post("/api/models/import", json={"source": xacro})
    assert r.status_code == 422 and r.json()["detail"]["error"] == "bad_urdf"
    assert "xacro file" in r.json()["detail"]["message"] and "xacro robot.urdf.xacro > robot.urdf" in r.json()["detail"]["message"]
    with pytest.raises(ModelError, match="xacro file"):  # a substitution alone is xacro too
        import_urdf(GRIPPER.replace('value="0.8"', 'value="${palm_mass}"'), "numeric")
    expanded = GRIPPER.replace('<robot name="gripper">', '<robot name="gripper" xmlns:xacro="http://www.ros.org/wiki/xacro">')
    assert import_urdf(expanded, "numeric")[0]["coordinates"] == ["wrist", "finger_left", "finger_right"]  # xacro's output keeps the namespace


def test_world_as_a_parent_without_its_link_says_to_add_it():
    text = ('<robot name="r"><link name="a"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'
            '<joint name="j" type="revolute"><parent link="world"/><child link="a"/><axis xyz="0 0 1"/></joint></robot>')
    with pytest.raises(ModelError) as err:
        import_urdf(text, "numeric")
    assert err.value.code == "bad_urdf" and err.value.where == "robot/joint[1]"
    assert 'add <link name="world"/>' in err.value.message
    model, _ = import_urdf(text.replace('<robot name="r">', '<robot name="r"><link name="world"/>'), "numeric")
    assert model["links"][0]["name"] == "world"


def test_twelve_joints_and_thirteen_links_are_accepted():
    links = "".join(f'<link name="l{k}"><inertial><origin xyz="0.1 0 0"/><mass value="1"/>'
                    '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>' for k in range(1, 13))
    axes = ("1 0 0", "0 1 0", "0 0 1")  # (sliding joints: the composed poses stay short, the test is the count)
    joints = "".join(f'<joint name="j{k}" type="prismatic"><parent link="l{k - 1}"/><child link="l{k}"/>'
                     f'<origin xyz="0.2 0 0"/><axis xyz="{axes[k % 3]}"/></joint>' for k in range(1, 13))
    text = f'<robot name="snake"><link name="l0"/>{links}{joints}</robot>'
    model, _ = import_urdf(text, "numeric")
    assert len(model["coordinates"]) == 12 and len(model["links"]) == 13
    assert len(load_model(model).q) == 12
    with pytest.raises(ModelError) as err:  # a 13th joint is over the limit, and said in joints
        load_model(model | {"links": [*model["links"], {"name": "extra", "parent": "l12", "joint": {"type": "fixed"}}]})
    assert err.value.code == "too_large" and "13 joints" in err.value.message and "limit is 12 joints" in err.value.message


def test_position_limits_are_said_to_be_kept_but_not_enforced():
    """The Panda's fingers have <limit lower="0" upper="0.04">; a simulation has no joint stops,
    and from a bent pose they slid 17 m out of the hand in 10 s: the import says so, once."""
    from urdf_published import published_arm

    model, warnings = import_urdf(published_arm(0, 2, fingers=True), "numeric")
    said = [w for w in warnings if "not enforced" in w]
    assert len(said) == 1 and "the position limits of 4 joints" in said[0] and "robot/joint[1]/limit" in said[0]
    assert model["links"][-1]["joint"]["limit"] == {"lower": 0.0, "upper": 0.04, "effort": 100.0, "velocity": 0.2}
    free, warnings = import_urdf(published_arm(0, 2, fingers=True).replace('type="revolute"', 'type="continuous"')
                                 .replace('<limit lower="0.0" upper="0.04" effort="100" velocity="0.2"/>', ""), "numeric")
    assert not any("not enforced" in w for w in warnings) and "limit" not in free["links"][1]["joint"]
