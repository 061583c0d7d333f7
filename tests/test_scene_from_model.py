"""Scenes are drawn from the model (its bodies and its ``scene`` field), never from its name.

Each built-in is posted under another name with every parameter renamed (and its coordinates
too) and must give the same scene: for a model-format model the same skeleton points, the same
initial state, the same centre-of-mass offset and wheels of a planar body; for a robot (a
kinematic tree from a URDF) the same link poses, shapes, joints, slider ranges and skeleton. That no code of the
server (the scene package included) names a built-in id or a parameter name is
tests/test_names_in_code.py's scan.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import viser

from lagrangelab.app.service import ModelService
from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.builtin import builtin_data, builtin_ids, builtin_robots
from lagrangelab.core.model.model import load_model
from lagrangelab.scene.geometry import initial_state, kinematics_for, skeleton_of
from lagrangelab.scene.hub import SceneCatalog, create_session
from lagrangelab.scene.planar_geometry import BodyOffset, wheels_of
from lagrangelab.scene.tree_scene import TreeSession
from shared import builtin_params

#: the robots drawn as kinematic trees; a URDF robot on a planar base is a bodies model like the JSON ones
TREE_ROBOTS = [m for m in builtin_robots() if "links" in builtin_data(m)]
JSON_BUILTINS = [m for m in builtin_ids() if m not in TREE_ROBOTS]


def _renamed(model_id: str) -> tuple[dict, dict[str, str]]:
    """The built-in's JSON under another name, each parameter p as p_r and each coordinate c as
    c_w (with its _dot, _ddot), in every expression and key; and the old → new names."""
    data = builtin_data(model_id)
    names = {p: f"{p}_r" for p in data["parameters"]} | {c: f"{c}_w" for c in data["coordinates"]}
    word = re.compile(r"\b(" + "|".join(map(re.escape, names)) + r")(_dot|_ddot)?\b")

    def fix(value):
        if isinstance(value, str):
            return word.sub(lambda m: names[m.group(1)] + (m.group(2) or ""), value)
        if isinstance(value, list):
            return [fix(v) for v in value]
        if isinstance(value, dict):
            return {names.get(k, k) if k not in ("name", "title", "summary") else k: fix(v) for k, v in value.items()}
        return value

    out = {k: fix(v) for k, v in data.items() if k not in ("name", "title", "summary")}
    out["coordinates"] = [names[c] for c in data["coordinates"]]
    out["name"] = f"renamed_{model_id}"
    return out, names


def _params(model) -> list[float]:
    return [float(v) for v in model.parameters.values()]


@pytest.mark.parametrize("model_id", JSON_BUILTINS)
def test_a_renamed_builtin_gets_the_same_skeleton_and_initial_state(model_id, service: ModelService):
    data, _ = _renamed(model_id)
    same, other = service.derive(model_id), service.derive(data)
    sk_same, sk_other = skeleton_of(same.model), skeleton_of(other.model)
    assert (sk_same is None) == (sk_other is None)
    q0 = initial_state(same.model)
    q0_other = initial_state(other.model)
    assert (q0 is None) == (q0_other is None)
    if q0 is not None:
        assert np.array_equal(q0, q0_other)
    if sk_same is None:
        return
    assert sk_same.links == sk_other.links and sk_same.joints == sk_other.joints and sk_same.rail == sk_other.rail
    q = q0 if q0 is not None else np.zeros(same.model.n)
    pts = kinematics_for(same, sk_same).points(q, _params(same.model))
    pts_other = kinematics_for(other, sk_other).points(q, _params(other.model))
    assert list(pts) == list(pts_other) and pts
    for name in pts:
        assert np.allclose(pts[name], pts_other[name]), name


@pytest.mark.parametrize("model_id", [m for m in JSON_BUILTINS if builtin_data(m).get("speeds")])
def test_a_renamed_planar_body_gets_the_same_offset_sliders_and_wheels(model_id, service: ModelService):
    data, names = _renamed(model_id)
    same, other = service.derive(model_id), service.derive(data)
    a, b = BodyOffset(same), BodyOffset(other)
    assert np.allclose(a.at({}), b.at({})) and np.linalg.norm(a.at({})) > 0.1
    assert [names[n] for n in a.offset_names] == b.offset_names and len(a.offset_names) == 2
    assert [names[n] for n in a.inertial_names] == b.inertial_names and len(a.inertial_names) == 2
    moved = {b.offset_names[0]: 0.3}
    assert b.at(moved)[0] == pytest.approx(0.3)  # C follows its own parameter, whatever its name
    w_same, w_other = wheels_of(same.model), wheels_of(other.model)
    assert (w_same is None) == (w_other is None)
    if w_same is not None:
        assert w_same.at({}) == pytest.approx(w_other.at({})) and w_same.at({})[0] > 0


def test_renamed_sessions_build_the_same_scene(service: ModelService):
    """Through the hub, as a posted scene: the same points at the same starting state."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    cat = SceneCatalog(service)
    try:
        for model_id in ("cart_pole", "three_link_arm", "mass_spring_damper"):
            pair = [create_session(server, cat, model_id),
                    create_session(server, cat, cat.add_custom(_renamed(model_id)[0]))]
            for s in pair:
                s.start()
                assert s.ready.wait(60) and s.error is None, s.error
                s.stop(timeout_s=60)
            a, b = pair
            assert np.array_equal(a.motion.q0, b.motion.q0) and np.any(a.motion.q0 != 0)
            pa, pb = a.kin.points(a.motion.q0, a._p()), b.kin.points(b.motion.q0, b._p())
            assert list(pa) == list(pb) and all(np.allclose(pa[k], pb[k]) for k in pa)
            assert a.reach == pytest.approx(b.reach) and a.chain is None and b.chain is None
    finally:
        server.stop()


def test_renamed_planar_body_sessions_place_c_and_name_their_sliders_alike(service: ModelService):
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    cat = SceneCatalog(service)
    try:
        for model_id in ("mobile_robot", "differential_drive"):
            data, names = _renamed(model_id)
            a, b = create_session(server, cat, model_id), create_session(server, cat, cat.add_custom(data))
            for s in (a, b):
                s.start()
                assert s.ready.wait(60) and s.error is None, s.error
                s.stop(timeout_s=60)
            assert [names[k] for k in a.param_sliders] == list(b.param_sliders) and len(a.param_sliders) == 4
            assert np.allclose(a.c_node.position, b.c_node.position) and np.linalg.norm(a.c_node.position[:2]) > 0.1
    finally:
        server.stop()


@pytest.mark.parametrize("model_id", builtin_params(TREE_ROBOTS))
def test_a_renamed_robot_gets_the_same_tree_scene(model_id, service: ModelService):
    """A robot posted under another name, its parameters and joint coordinates renamed: the same
    link poses, shapes, joints and ranges, the same inferred skeleton, at its start and at a
    random pose; the parameter sliders carry the new names."""
    data, names = _renamed(model_id)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    cat = SceneCatalog(service)
    try:
        pair = [create_session(server, cat, model_id), create_session(server, cat, cat.add_custom(data))]
        for s in pair:
            assert isinstance(s, TreeSession)
            s.start()
            assert s.ready.wait(120) and s.error is None, s.error
            s.stop(timeout_s=60)
    finally:
        server.stop()
    a, b = pair
    assert np.array_equal(a.motion.q0, b.motion.q0)
    assert a.tree_joints == b.tree_joints and a.ranges == b.ranges and a.reach == pytest.approx(b.reach)
    assert {k: [(sh.kind, sh.stand_in) for sh in v] for k, v in a.shapes.items()} == \
        {k: [(sh.kind, sh.stand_in) for sh in v] for k, v in b.shapes.items()}
    for k, shapes in a.shapes.items():
        for sa, sb in zip(shapes, b.shapes[k]):
            assert np.allclose(sa.size, sb.size) and np.allclose(sa.origin, sb.origin), k
    assert a.skeleton is not None and b.skeleton is not None  # (robots have no scene field: inferred)
    assert (a.skeleton.links, a.skeleton.joints) == (b.skeleton.links, b.skeleton.joints) and a.skeleton.links
    assert [names.get(k, k) for k in a.param_sliders] == list(b.param_sliders)
    pa, pb = a.motion.numeric.pvals, b.motion.numeric.pvals
    for q in (a.motion.q0, np.random.default_rng(7).uniform(-1.0, 1.0, a.motion.model.n)):
        (Ta, ca), (Tb, cb) = a.link_poses.evaluate(q, pa), b.link_poses.evaluate(q, pb)
        assert np.allclose(Ta, Tb) and np.allclose(ca, cb)
        ka, kb = a.skeleton_points.evaluate(q, pa), b.skeleton_points.evaluate(q, pb)
        assert list(ka) == list(kb) and all(np.allclose(ka[n], kb[n]) for n in ka)


def test_a_model_without_a_scene_field_gets_the_skeleton_of_its_bodies(service: ModelService):
    """Joints and links inferred from the bodies (``skeleton_inference``; more in test_skeleton_inference.py)."""
    data = builtin_data("two_link_point_masses")
    given = skeleton_of(service.derive(data).model)
    del data["scene"]
    d = service.derive(data)
    sk = skeleton_of(d.model)
    assert initial_state(d.model) is None and sk is not None and len(sk.links) == len(d.model.bodies)
    q = np.array([0.4, -1.1])
    ours, theirs = kinematics_for(d, sk).points(q, _params(d.model)), kinematics_for(d, given).points(q, _params(d.model))
    assert np.allclose(ours[sk.joints[0]], theirs["O"]) and np.allclose(ours[sk.joints[1]], theirs["A"])


@pytest.mark.parametrize("scene, where", [
    ("no", "model.scene"),
    ({"colour": 1}, "model.scene.colour"),
    ({"initial": {"nope": 1.0}}, "model.scene.initial.nope"),
    ({"initial": {"theta": "1"}}, "model.scene.initial.theta"),
    ({"points": {"O": ["0", "0"]}}, "model.scene.points.O"),
    ({"points": {"bob": ["0", "0", "0"]}}, "model.scene.points.bob"),
    ({"points": {"O": ["0", "zz", "0"]}}, "model.scene.points.O[1]"),
    ({"links": [["O", "bob"]]}, "model.scene.links[0][0]"),
    ({"boxes": ["O"]}, "model.scene.boxes[0]"),
    ({"rail": [[0, 0, 0]]}, "model.scene.rail"),
    ({"view": {"reach": -1}}, "model.scene.view.reach"),
    ({"wheels": {"track": "theta"}}, "model.scene.wheels"),
    ({"wheels": {"track": "theta", "radius": "l"}}, "model.scene.wheels.track"),
])
def test_a_bad_scene_field_is_a_model_error_naming_the_entry(scene, where):
    data = builtin_data("pendulum") | {"scene": scene}
    with pytest.raises(ModelError) as e:
        load_model(data)
    assert e.value.where == where
