"""The robot scene of a kinematic tree (``scene/link_poses.py``, ``link_shapes.py``, ``tree_scene.py``).

The link poses and the drawn visuals are checked against a forward kinematics written here in
numpy from the URDF's own numbers (not the engine's transforms); a link without visual geometry,
or with only a mesh, gets exactly one box that spans its joints; the scene follows the model's
structure; a posted URDF scene builds, moves and stops; a second tab lambdifies nothing.
"""

from __future__ import annotations

import doctest
import math
from pathlib import Path

import numpy as np
import pytest
import sympy
import viser
import viser.transforms as vtf

import lagrangelab.scene.link_shapes as link_shapes_module
from lagrangelab.app.service import ModelService
from lagrangelab.core.model.builtin import builtin_data
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.scene.hub import SceneCatalog, create_session, session_kind
from lagrangelab.scene.link_poses import LinkPoses, TreeJoint
from lagrangelab.scene.mechanism_scene import MechanismSession
from lagrangelab.scene.tree_scene import TreeSession, joint_range, shown_value
from live_server import wait_until
from urdf_published import published_arm

pytestmark = pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection")

ROBOTS = Path(__file__).resolve().parents[1] / "server" / "lagrangelab" / "core" / "model" / "robots"

#: a robot without any box, cylinder or sphere: no visual at all, or only a mesh (never opened)
BARE_URDF = """<robot name="bare_arm">
  <link name="base"/>
  <link name="slider"><inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="package://nowhere/slider.stl"/></geometry></visual></link>
  <link name="link1"><inertial><origin xyz="0.25 0 0"/><mass value="1.0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <link name="link2"><inertial><origin xyz="0.2 0 0"/><mass value="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="rail" type="prismatic"><parent link="base"/><child link="slider"/><origin xyz="0 0 0.4"/><axis xyz="1 0 0"/>
    <limit lower="-0.3" upper="0.3" effort="10" velocity="1"/></joint>
  <joint name="j1" type="revolute"><parent link="slider"/><child link="link1"/><origin xyz="0 0 0.1" rpy="1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <joint name="j2" type="continuous"><parent link="link1"/><child link="link2"/><origin xyz="0.5 0 0"/><axis xyz="0 0 1"/></joint>
</robot>"""


# ---- an independent forward kinematics, from the numbers of elbow_arm.urdf ----------------------

def _trans(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _rot(axis: str, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    R = {"x": [[1, 0, 0], [0, c, -s], [0, s, c]], "y": [[c, 0, s], [0, 1, 0], [-s, 0, c]],
         "z": [[c, -s, 0], [s, c, 0], [0, 0, 1]]}[axis]
    T = np.eye(4)
    T[:3, :3] = R
    return T


def elbow_arm_fk(q: np.ndarray) -> dict[str, np.ndarray]:
    """⁰T of each link of elbow_arm.urdf: yaw about z at 0.1 m, shoulder about y 0.2 m above,
    elbow about y 0.4 m along the upper arm."""
    turret = _trans(0, 0, 0.1) @ _rot("z", q[0])
    upper = turret @ _trans(0, 0, 0.2) @ _rot("y", q[1])
    fore = upper @ _trans(0.4, 0, 0) @ _rot("y", q[2])
    return {"base": np.eye(4), "turret": turret, "upper_arm": upper, "forearm": fore}


#: the visual origins of elbow_arm.urdf (xyz, then rpy = (0, 1.5708, 0): R_y(1.5708))
ELBOW_VISUALS = {"base": np.eye(4), "turret": _trans(0, 0, 0.1),
                 "upper_arm": _trans(0.2, 0, 0) @ _rot("y", 1.5708), "forearm": _trans(0.15, 0, 0) @ _rot("y", 1.5708)}


def _elbow_arm(mode: str = "symbolic") -> dict:
    model, _ = import_urdf((ROBOTS / "elbow_arm.urdf").read_text(), mode)
    return model


@pytest.mark.parametrize("mode", ["symbolic", "numeric"])
def test_link_poses_equal_an_independent_forward_kinematics(mode: str, service: ModelService):
    num = service.numeric(_elbow_arm(mode))
    poses = LinkPoses(num)
    rng = np.random.default_rng(4)
    for q in [np.zeros(3), *rng.uniform(-3, 3, size=(5, 3))]:
        got = poses.poses(q, num.pvals)
        for name, T in elbow_arm_fk(q).items():
            np.testing.assert_allclose(got[name], T, atol=1e-12, err_msg=name)
    children, centres = poses.local_offsets(num.pvals)
    np.testing.assert_allclose(children["upper_arm"][0], [0.4, 0, 0], atol=1e-12)
    np.testing.assert_allclose(centres["forearm"], [0.15, 0, 0], atol=1e-12)
    axes = {j.link: j.axis for j in poses.joints(num.pvals)}
    assert axes == {"turret": (0.0, 0.0, 1.0), "upper_arm": (0.0, 1.0, 0.0), "forearm": (0.0, 1.0, 0.0)}


def test_link_poses_are_cheap_per_frame(service: ModelService, monkeypatch):
    """A frame is one call of the compiled function and no sympy at all (about 10 µs on a quiet
    machine): with lambdify, subs, evalf and xreplace made to fail, 200 frames give the same
    poses, each from exactly one call of the compiled function."""
    num = service.numeric(_elbow_arm())
    poses = LinkPoses(num)
    q = np.array([0.3, -0.4, 0.5])
    first = poses.evaluate(q, num.pvals)

    def forbidden(*_a, **_k):
        raise AssertionError("a frame did symbolic work")

    monkeypatch.setattr(sympy, "lambdify", forbidden)
    for owner, name in ((sympy.Basic, "subs"), (sympy.Basic, "xreplace"), (sympy.Expr, "evalf")):
        monkeypatch.setattr(owner, name, forbidden)
    compiled, calls = poses._f, []
    monkeypatch.setattr(poses, "_f", lambda *a: calls.append(1) or compiled(*a))
    for _ in range(200):
        T, coms = poses.evaluate(q, num.pvals)
        np.testing.assert_array_equal(T, first[0])
        np.testing.assert_array_equal(coms, first[1])
    assert len(calls) == 200


def _node_pose(handle) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = vtf.SO3(np.asarray(handle.wxyz, float)).as_matrix()
    T[:3, 3] = np.asarray(handle.position, float)
    return T


@pytest.fixture(scope="module")
def viser_server():
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


def _session(server, service: ModelService, model: dict) -> TreeSession:
    catalog = SceneCatalog(service)
    session = create_session(server, catalog, catalog.add_custom(model))
    assert isinstance(session, TreeSession)
    session.start()
    assert session.ready.wait(60), session.error
    assert session.error is None
    return session


def test_a_mimic_arm_scene_builds_draws_and_moves_on_the_tree(viser_server, service: ModelService):
    """The robot scene of a mimic arm (a URDF's gripper, imported as q_f2 − q_f1 = 0): it builds,
    draws and moves in real time with the fingers held on the mimic and λ shown in the motion,
    on the recursive path (no symbolic M, h, K, V built: ``tests/test_tree_constraint_paths.py``
    holds that motion to the symbolic one)."""
    data, _ = import_urdf(published_arm(0, 3, fingers=True), parameters="numeric")
    s = _session(viser_server, service, data | {"name": "mimic_scene"})
    try:
        assert wait_until(lambda: s.frames > 3 and s.motion.t > 0.2)
        mo = s.motion
        assert mo.tree is not None and mo.multipliers.shape == (1,) and np.isfinite(mo.multipliers).all()
        assert abs(mo.q[4] - mo.q[3]) < 1e-9 and np.isfinite(mo.energies()).all()
        assert not any(mo.numeric.core.built(f) for f in ("Mflat", "hflat", "K", "V"))
    finally:
        s.stop()
    assert not s.alive


def test_drawn_visuals_are_the_link_pose_times_the_visual_origin(viser_server, service: ModelService):
    s = _session(viser_server, service, _elbow_arm())
    try:
        assert s.playing and wait_until(lambda: s.motion.t > 0.05)  # it moves under gravity by itself
        q = np.array([0.7, -0.9, 1.3])
        for slider, v in zip(s.joint_sliders, q):  # a student drags the joints: the motion pauses
            slider.value = float(v)
        assert wait_until(lambda: not s.playing and np.allclose(s.motion.q, q) and s._drawn == (s.motion.q.tobytes(), s.motion.numeric.pvals))
        t_paused = s.motion.t
        assert _node_pose(viser_server.scene._handle_from_node_name[s.root]) == pytest.approx(np.eye(4))  # −g is +z already
        expected = elbow_arm_fk(q)
        for name, node in zip(s.link_poses.link_names, s.link_nodes):
            np.testing.assert_allclose(_node_pose(node), expected[name], atol=1e-6, err_msg=name)
            (shape,) = s.shape_nodes[name]
            drawn = _node_pose(node) @ _node_pose(shape)
            np.testing.assert_allclose(drawn, expected[name] @ ELBOW_VISUALS[name], atol=1e-5, err_msg=name)
        assert s.motion.t == t_paused  # posed, not moving
        s.playing = True  # Play: the motion starts from the pose
        assert wait_until(lambda: s.motion.t > 0.05 and not np.allclose(s.motion.q, q))
    finally:
        s.stop()
    assert not s.alive


def test_a_link_without_visual_or_with_only_a_mesh_gets_one_box(viser_server, service: ModelService):
    model, _ = import_urdf(BARE_URDF, "numeric")
    s = _session(viser_server, service, model)
    try:
        shapes = s.shapes
        assert {k: len(v) for k, v in shapes.items()} == {"base": 1, "slider": 1, "link1": 1, "link2": 1}
        assert all(sh.kind == "box" and sh.stand_in for v in shapes.values() for sh in v)
        # (size along the box's own x, y, z with z its long axis; centre in the link frame)
        expect = {"base": ((0.06, 0.06, 0.4), (0, 0, 0.2), (0, 0, 1)),       # root up to the rail joint
                  "slider": ((0.02, 0.02, 0.1), (0, 0, 0.05), (0, 0, 1)),   # mesh only: up to joint j1
                  "link1": ((0.06, 0.06, 0.5), (0.25, 0, 0), (1, 0, 0)),    # to joint j2 (its centre is between)
                  "link2": ((0.06, 0.06, 0.4), (0.2, 0, 0), (1, 0, 0))}     # a leaf: twice its centre of mass
        for name, (size, centre, axis) in expect.items():
            (box,) = shapes[name]
            np.testing.assert_allclose(box.size, size, atol=1e-9, err_msg=name)
            np.testing.assert_allclose(box.origin[:3, 3], centre, atol=1e-9, err_msg=name)
            np.testing.assert_allclose(box.origin[:3, 2], axis, atol=1e-9, err_msg=name)
            np.testing.assert_allclose(box.origin[:3, :3] @ box.origin[:3, :3].T, np.eye(3), atol=1e-12)
        joints = {j.link: j for j in s.tree_joints}
        assert joints["slider"].type == "prismatic" and s.ranges[0] == (-0.3, 0.3)
        assert s.ranges[2] == (-math.pi, math.pi)  # continuous j2
    finally:
        s.stop()


def test_joint_slider_ranges_and_shown_values():
    rev = TreeJoint("a", 0, "revolute", (0.0, 0.0, 1.0), None)
    lim = TreeJoint("b", 1, "revolute", (0.0, 1.0, 0.0), (-2.0, 2.0))
    pri = TreeJoint("c", 2, "prismatic", (1.0, 0.0, 0.0), None)
    assert joint_range(rev, 0.8) == (-math.pi, math.pi)
    assert joint_range(lim, 0.8) == (-2.0, 2.0)
    assert joint_range(pri, 0.3) == (-0.5, 0.5) and joint_range(pri, 1.234) == (-1.23, 1.23)
    assert shown_value(rev, 2 * math.pi + 0.5, -math.pi, math.pi) == pytest.approx(0.5)
    assert shown_value(lim, 4 * math.pi + 1.0, -2.0, 2.0) == pytest.approx(1.0)  # the same pose, in range
    assert shown_value(lim, 2.5, -2.0, 2.0) == 2.0
    assert shown_value(pri, -3.0, -0.5, 0.5) == -0.5


def test_a_tree_gets_the_robot_scene_by_its_structure_not_its_name(service: ModelService):
    tree = _elbow_arm() | {"name": "pendulum"}
    assert session_kind(service.derive(tree)) is TreeSession
    assert session_kind(service.derive(builtin_data("pendulum") | {"name": "elbow_arm"})) is MechanismSession


def test_posted_urdf_scenes_build_move_and_stop(client, viser_server):
    catalog = client.app.state.scene_host.catalog
    for robot in ("pan_tilt", "elbow_arm"):
        r = client.post("/api/models/import", json={"source": (ROBOTS / f"{robot}.urdf").read_text()})
        assert r.status_code == 200
        r = client.post("/api/scenes", json={"model": r.json()["model"]})
        assert r.status_code == 200
        scene_id = r.json()["id"]
        s = create_session(viser_server, catalog, scene_id)
        assert isinstance(s, TreeSession)
        s.start()
        try:
            assert s.ready.wait(60) and s.error is None, s.error
            q0 = s.motion.q.copy()
            assert wait_until(lambda: s.motion.t > 0.2 and not np.allclose(s.motion.q, q0)), robot  # noqa: B023
        finally:
            s.stop()
        assert not s.alive


def test_a_second_tab_lambdifies_nothing(viser_server, service: ModelService, monkeypatch):
    model = _elbow_arm() | {"name": "elbow_twice"}
    first = _session(viser_server, service, model)  # the first tab compiles (the core's functions are lazy)
    try:
        assert wait_until(lambda: first.frames > 3 and first.motion.t > 0)
    finally:
        first.stop()
    calls = []
    real = sympy.lambdify
    monkeypatch.setattr(sympy, "lambdify", lambda *a, **k: calls.append(a) or real(*a, **k))
    s = _session(viser_server, service, model)
    try:
        assert wait_until(lambda: s.frames > 3 and s.motion.t > 0)
    finally:
        s.stop()
    assert calls == []


def test_link_shapes_docstring_examples():
    result = doctest.testmod(link_shapes_module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0
