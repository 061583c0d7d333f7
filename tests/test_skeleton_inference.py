"""A model without a ``scene`` field is drawn from its structure (``scene/skeleton_inference.py``).

A planar two-link arm written here by hand and a two-link URDF written here get one segment per
link, joints where an independent forward kinematics (numpy, from the numbers written here)
puts them at a random q; a cart-pole without a scene gets its cart as a box and the pole's joint
on the cart; a free point mass gets nothing (the generic drawing). The URDF's robot scene (a
:class:`~lagrangelab.scene.tree_scene.TreeSession`) draws that skeleton too, posed where the
forward kinematics says.
"""

from __future__ import annotations

import numpy as np
import viser
import viser.transforms as vtf

from lagrangelab.app.service import ModelService
from lagrangelab.core.model.builtin import builtin_data
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.scene.geometry import kinematics_for, skeleton_of
from lagrangelab.scene.hub import SceneCatalog, create_session
from lagrangelab.scene.mechanism_scene import MechanismSession
from lagrangelab.scene.tree_scene import TreeSession
from live_server import wait_until

RNG = np.random.default_rng(20)

#: a planar arm, relative angles a, b; links of 0.7 m and 0.4 m, centres at 0.3 m and 0.25 m
ARM = {
    "name": "hand_arm", "coordinates": ["a", "b"],
    "parameters": {"L": 0.7, "c1": 0.3, "c2": 0.25, "M1": 1.0, "M2": 0.6, "g": 9.81},
    "bodies": [
        {"name": "upper", "mass": "M1", "com": ["c1*cos(a)", "c1*sin(a)", "0"]},
        {"name": "lower", "mass": "M2", "com": ["L*cos(a) + c2*cos(a + b)", "L*sin(a) + c2*sin(a + b)", "0"]},
    ],
    "gravity": ["0", "-g", "0"],
}

#: two revolute joints about z, the second 0.5 m along the first link; centres at 0.25 m and 0.2 m
URDF = """<robot name="flat_arm">
  <link name="base"/>
  <link name="first"><inertial><origin xyz="0.25 0 0"/><mass value="1.0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <link name="second"><inertial><origin xyz="0.2 0 0"/><mass value="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="shoulder" type="continuous"><parent link="base"/><child link="first"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/></joint>
  <joint name="elbow" type="continuous"><parent link="first"/><child link="second"/><origin xyz="0.5 0 0"/><axis xyz="0 0 1"/></joint>
</robot>"""


def _planar(r: float, angle: float) -> np.ndarray:
    return r * np.array([np.cos(angle), np.sin(angle), 0.0])


def _segments(points: dict[str, np.ndarray], centres: dict[str, np.ndarray], links) -> list[np.ndarray]:
    at = points | centres
    return [np.stack([at[a], at[b]]) for a, b in links]


def _drawn(d, q: np.ndarray):
    sk = skeleton_of(d.model)
    assert sk is not None
    kin = kinematics_for(d, sk)
    p = kin.param_vector({})
    centres = dict(zip(kin.body_names, kin.centres(q, p)))
    points = kin.points(q, p)
    return sk, points, _segments(points, centres, sk.links)


def test_a_posted_hand_written_arm_gets_a_segment_per_link_at_its_forward_kinematics(service: ModelService):
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        cat = SceneCatalog(service)
        session = create_session(server, cat, cat.add_custom(ARM))
        assert type(session) is MechanismSession and session.skeleton is not None
    finally:
        server.stop()
    d = service.derive(ARM)
    a, b = q = RNG.uniform(-np.pi, np.pi, 2)
    sk, points, segments = _drawn(d, q)
    assert len(sk.links) == len(ARM["bodies"]) and len(sk.joints) == 2 and not sk.boxes
    shoulder, elbow = np.zeros(3), _planar(0.7, a)
    assert np.allclose(points[sk.joints[0]], shoulder) and np.allclose(points[sk.joints[1]], elbow)
    assert np.allclose(segments[0], [shoulder, elbow])  # the upper link: shoulder to elbow
    assert np.allclose(segments[1], [elbow, elbow + _planar(0.25, a + b)])  # the lower: elbow to its centre


def test_a_urdf_without_a_scene_gets_a_segment_per_jointed_link_at_its_forward_kinematics(service: ModelService):
    data, _ = import_urdf(URDF, "numeric")
    assert "scene" not in data
    d = service.derive(data)
    q = RNG.uniform(-np.pi, np.pi, 2)
    assert d.model.coordinate_names == ["shoulder", "elbow"]  # one coordinate per joint, named for it
    q1, q2 = q
    sk, _, segments = _drawn(d, q)
    assert len(sk.links) == 2 and len(sk.joints) == 2
    shoulder = np.array([0.0, 0.0, 0.1])
    elbow = shoulder + _planar(0.5, q1)
    assert np.allclose(segments[0], [shoulder, elbow])
    assert np.allclose(segments[1], [elbow, elbow + _planar(0.2, q1 + q2)])


def test_the_robot_scene_of_a_urdf_without_a_scene_draws_its_inferred_skeleton(service: ModelService):
    """Posed by its joint sliders at a random q, the tree scene's skeleton dots sit at the joints
    and each segment's cylinder spans shoulder → elbow and elbow → the second link's centre, as
    the forward kinematics written here puts them."""
    data, _ = import_urdf(URDF, "numeric")
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        cat = SceneCatalog(service)
        s = create_session(server, cat, cat.add_custom(data))
        assert isinstance(s, TreeSession)
        s.start()
        try:
            assert s.ready.wait(60) and s.error is None, s.error
            sk = skeleton_of(s.motion.model)
            assert s.skeleton == sk and len(s.links) == 2 and len(s.skeleton_joints) == 2
            q = RNG.uniform(-np.pi, np.pi, 2)
            for slider, v in zip(s.joint_sliders, q):  # the motion pauses, the robot is posed at q
                slider.value = float(v)
            assert wait_until(lambda: not s.playing and np.allclose(s.motion.q, q)
                              and s._drawn == (s.motion.q.tobytes(), s.motion.numeric.pvals), 60)
            q1, q2 = s.motion.q
            shoulder = np.array([0.0, 0.0, 0.1])
            elbow = shoulder + _planar(0.5, q1)
            centre = elbow + _planar(0.2, q1 + q2)
            np.testing.assert_allclose([n.position for n in s.skeleton_joints], [shoulder, elbow], atol=1e-6)
            for cyl, (a, b) in zip(s.links, [(shoulder, elbow), (elbow, centre)]):
                np.testing.assert_allclose(cyl.position, 0.5 * (a + b), atol=1e-6)
                assert abs(cyl.height - np.linalg.norm(b - a)) < 1e-6
                axis = vtf.SO3(np.asarray(cyl.wxyz, float)).as_matrix()[:, 2]  # a cylinder's length is along its z
                np.testing.assert_allclose(axis, (b - a) / np.linalg.norm(b - a), atol=1e-6)
        finally:
            s.stop()
    finally:
        server.stop()


def test_a_cart_pole_without_a_scene_gets_a_box_and_the_pole_jointed_on_the_cart(service: ModelService):
    data = builtin_data("cart_pole")
    del data["scene"]
    d = service.derive(data)
    q = RNG.uniform(-1.0, 1.0, d.model.n)
    sk, points, _ = _drawn(d, q)
    cart, pole = (b.name for b in d.model.bodies)
    assert sk.boxes == (cart,) and len(sk.links) == 1 and sk.links[0][1] == pole
    kin = kinematics_for(d, sk)
    cart_at = kin.centres(q, kin.param_vector({}))[0]
    assert np.allclose(points[sk.joints[0]], cart_at)


def test_a_free_point_mass_gets_the_generic_drawing(service: ModelService):
    data = {"name": "puck", "coordinates": ["x", "y"], "parameters": {"m": 1.0},
            "bodies": [{"name": "puck", "mass": "m", "com": ["x", "y", "0"]}]}
    assert skeleton_of(service.derive(data).model) is None
