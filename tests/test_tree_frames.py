"""The link frames and bodies' poses composed in the polynomial ring (core/model/tree_frames.py)
are the very trees sympy's route gives: ``tree.compose`` and the products expanded by
``sp.expand`` (``==`` and ``srepr``), on the built-in robots' URDFs, random chains (arbitrary
and aligned axes, numeric and symbolic parameters), a published-style arm, and a symbolic rpy
angle and a π/4 turn (√2: the sympy route)."""

from __future__ import annotations

from pathlib import Path

import pytest
import sympy as sp

from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.tree import compose, rpy_matrix
from lagrangelab.core.model.urdf import import_urdf
from urdf_published import published_arm
from urdf_random import random_chain

ROBOTS = Path(__file__).resolve().parents[1] / "server" / "lagrangelab" / "core" / "model" / "robots"


def _sympy_route(model):
    """Frames by tree.compose and each body's (r, R R_c, ω_b) as sympy products, expanded."""
    frames = compose(model.tree, model.q, model.qd)
    poses = {}
    for lk in model.tree:
        if lk.mass is not None:
            f, Rc = frames[lk.name], rpy_matrix(lk.com_rpy)
            poses[lk.name] = ((f.p + f.R * lk.com).applyfunc(sp.expand), (f.R * Rc).applyfunc(sp.expand),
                              (Rc.T * f.omega_local).applyfunc(sp.expand))
    return frames, poses


def _same(a: sp.Matrix, b: sp.Matrix) -> bool:
    return a.shape == b.shape and all(x == y and sp.srepr(x) == sp.srepr(y) for x, y in zip(a, b))


def _assert_sympys(model) -> None:
    frames, poses = _sympy_route(model)
    assert list(model.transforms) == list(frames)
    for name, f in frames.items():
        g = model.transforms[name]
        for part in ("R", "p", "omega", "omega_local"):
            assert _same(getattr(g, part), getattr(f, part)), (name, part)
    bodies = {b.name: b for b in model.bodies}
    for name, (com, rotation, omega) in poses.items():
        b = bodies[name]
        assert _same(b.com, com) and _same(b.rotation, rotation) and _same(b.omega, omega), name


@pytest.mark.parametrize("name", ["pan_tilt", "elbow_arm", "six_axis_arm", "double_pendulum"])
@pytest.mark.parametrize("parameters", ["numeric", "symbolic"])
def test_builtin_robots(name: str, parameters: str) -> None:
    _assert_sympys(load_model(import_urdf((ROBOTS / f"{name}.urdf").read_text(), parameters=parameters)[0]))


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("aligned", [False, True])
@pytest.mark.parametrize("parameters", ["numeric", "symbolic"])
def test_random_chains(seed: int, aligned: bool, parameters: str) -> None:
    _assert_sympys(load_model(import_urdf(random_chain(seed, 3, aligned=aligned), parameters=parameters)[0]))


def test_a_published_style_arm() -> None:
    _assert_sympys(load_model(import_urdf(published_arm(0, 4), parameters="numeric")[0]))


def _two_links(rpy: str, params: dict) -> dict:
    return {"name": "t", "coordinates": ["q1", "q2"], "parameters": params, "links": [
        {"name": "base"},
        {"name": "a", "parent": "base", "joint": {"type": "revolute", "coordinate": "q1", "axis": ["0", "0", "1"],
                                                   "origin": {"xyz": ["l", "0", "0"], "rpy": [rpy, "0", "0"]}},
         "inertial": {"mass": "m", "origin": {"xyz": ["l/2", "0", "0"]}, "inertia": [["1", "0", "0"], ["0", "1", "0"], ["0", "0", "1"]]}},
        {"name": "b", "parent": "a", "joint": {"type": "prismatic", "coordinate": "q2", "axis": ["1", "1", "0"]},
         "inertial": {"mass": "m", "origin": {"rpy": [rpy, "0", "0"]}, "inertia": [["1", "0", "0"], ["0", "1", "0"], ["0", "0", "1"]]}},
    ]}


@pytest.mark.parametrize("rpy", ["alpha", "pi/4", "0.3"])
def test_symbolic_angles_and_irrational_turns(rpy: str) -> None:
    params = {"l": 1, "m": 1} | ({"alpha": 0.3} if rpy == "alpha" else {})
    _assert_sympys(load_model(_two_links(rpy, params)))
