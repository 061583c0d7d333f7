"""Numeric kinematics of a model for drawing: where each body is, how it is turned, how it moves.

From the derivation (never redone by hand) this compiles, with the parameters as arguments so a
slider does not force a recompilation:

- r_i(q), the centre of mass of body i in the inertial frame (the model's ``com``);
- R_i(q), its body-to-inertial rotation, R_z(θ_i) for a planar body;
- J_i(q) = ∂r_i/∂q (the derivation's ``jacobians``), so that a virtual displacement is
  δr_i = J_i(q) δq;
- the points of a drawing skeleton (joints, link ends) from the model's ``scene`` field
  (:mod:`lagrangelab.core.model.scene_field`): named points written as model-format
  expressions, parsed by the project's safe parser, and the bodies' centres r_i(q) by name;
  a model whose ``scene`` field draws nothing gets the skeleton its bodies or links imply
  (:mod:`.skeleton_inference`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.expressions import parse_expression
from lagrangelab.core.model.model import Model
from lagrangelab.core.model.scene_field import SceneField, read_scene
from lagrangelab.core.symbolic.derivation import Derivation
from lagrangelab.scene.skeleton_inference import infer_skeleton

__all__ = ["Skeleton", "Kinematics", "kinematics_for", "skeleton_of", "skeleton_rows", "initial_state", "scene_field"]


@dataclass(frozen=True)
class Skeleton:
    """How to draw a model beyond its bodies.

    ``points``: named points as 3 expressions of q and the parameters (model-format strings
    from a ``scene`` field, sympy expressions when inferred from the model); ``links``: pairs of
    point or body names joined by a cylinder (a body name stands for its centre of mass r_i(q));
    ``joints``: points (or bodies) drawn as revolute joints (axis z);
    ``boxes``: bodies drawn as boxes instead of spheres; ``spring``: (anchor point, body) drawn
    as a zig-zag; ``rail``: a fixed guide line between two fixed points.
    """

    points: dict[str, tuple[Any, Any, Any]] = field(default_factory=dict)
    links: tuple[tuple[str, str], ...] = ()
    joints: tuple[str, ...] = ()
    boxes: tuple[str, ...] = ()
    spring: tuple[str, str] | None = None
    rail: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None


def scene_field(model: Model) -> SceneField | None:
    """The model's validated ``scene`` field (None when it has none)."""
    return read_scene(model.data.get("scene"), model.coordinate_names, [str(p) for p in model.parameters],
                      [b.name for b in model.bodies])


def skeleton_of(model: Model) -> Skeleton | None:
    """The drawing skeleton the model's ``scene`` field asks for; without one (or one that draws
    nothing) the skeleton inferred from its bodies or links (None: the generic drawing)."""
    f = scene_field(model)
    if f is None or not (f.points or f.links or f.joints or f.boxes or f.spring or f.rail):
        found = infer_skeleton(model)
        if found is None:
            return None
        return Skeleton(points=found.points, links=tuple(found.links), joints=tuple(found.joints),
                        boxes=tuple(found.boxes))
    return Skeleton(points=dict(f.points), links=f.links, joints=f.joints, boxes=f.boxes, spring=f.spring,
                    rail=f.rail)


def skeleton_rows(skeleton: Skeleton, model: Model) -> dict[str, list[Any]]:
    """The skeleton's named points as sympy expressions of (q, parameters), then each body its
    links and joints name (its centre of mass r_i(q))."""
    rows: dict[str, list[Any]] = {
        k: [parse_expression(e, model.symbols, f"scene.points.{k}") if isinstance(e, str) else e for e in xyz]
        for k, xyz in skeleton.points.items()}
    coms = {b.name: list(b.com) for b in model.bodies}
    for name in [e for pair in skeleton.links for e in pair] + list(skeleton.joints):
        if name not in rows:
            if name not in coms:
                raise ModelError("bad_shape", f"The scene names {name!r}, neither a point nor a body.", "model.scene")
            rows[name] = coms[name]
    return rows


def initial_state(model: Model) -> np.ndarray | None:
    """q(0) from the ``scene`` field's ``initial`` (coordinates it does not name start at 0)."""
    f = scene_field(model)
    if f is None or not f.initial:
        return None
    return np.array([f.initial.get(c, 0.0) for c in model.coordinate_names], float)


class Kinematics:
    """Compiled r_i(q, p), R_i(q, p), J_i(q, p) and skeleton points of one derivation."""

    def __init__(self, derivation: Derivation, skeleton: Skeleton | None = None) -> None:
        m = derivation.model
        self.model = m
        self.skeleton = skeleton or Skeleton()
        self.body_names = [b.name for b in m.bodies]
        self.param_symbols = list(m.parameters)
        self.param_names = [str(s) for s in self.param_symbols]
        args = list(m.q) + self.param_symbols
        nb = len(m.bodies)
        coms = sp.Matrix.vstack(*[b.com.T for b in m.bodies]) if nb else sp.zeros(0, 3)
        rots = [b.rotation for b in m.bodies]  # R_z(angle) for planar bodies (model.py)
        self.has_rotation = [r is not None for r in rots]
        rot_stack = sp.Matrix.vstack(*[r for r in rots if r is not None]) if any(self.has_rotation) else None
        jac_stack = sp.Matrix.vstack(*derivation.jacobians) if derivation.jacobians else None
        self._com = sp.lambdify(args, coms, modules="numpy", cse=True)
        self._rot = sp.lambdify(args, rot_stack, modules="numpy", cse=True) if rot_stack is not None else None
        self._jac = sp.lambdify(args, jac_stack, modules="numpy", cse=True) if jac_stack is not None else None
        self._mass = sp.lambdify(self.param_symbols, sp.Matrix([b.mass for b in m.bodies]), modules="numpy")
        self._gravity = (
            sp.lambdify(self.param_symbols, m.gravity, modules="numpy") if m.gravity is not None else None
        )
        rows = self._point_rows(m)
        names = list(rows)
        self.point_names = names
        if names:
            pts = sp.Matrix([list(rows[k]) for k in names])
            self._points = sp.lambdify(args, pts, modules="numpy", cse=True)
        else:
            self._points = None
        self.n = m.n

    def _point_rows(self, m: Any) -> dict[str, Any]:
        return skeleton_rows(self.skeleton, m)

    # ---- values -----------------------------------------------------------------------------
    def param_vector(self, values: dict[str, float]) -> list[float]:
        """Parameter values in the compiled argument order (defaults for names not given)."""
        return [float(values.get(n, self.model.parameters[s])) for n, s in zip(self.param_names, self.param_symbols)]

    def _call(self, fn: Any, q: np.ndarray, p: list[float]) -> np.ndarray:
        return np.asarray(fn(*np.asarray(q, float), *p), dtype=float)

    def centres(self, q: np.ndarray, p: list[float]) -> np.ndarray:
        """r_i(q), one row per body, inertial frame (metres)."""
        return self._call(self._com, q, p).reshape(len(self.body_names), 3)

    def rotations(self, q: np.ndarray, p: list[float]) -> list[np.ndarray | None]:
        """R_i(q) body-to-inertial per body (None for a point mass)."""
        out: list[np.ndarray | None] = []
        stack = self._call(self._rot, q, p).reshape(-1, 3, 3) if self._rot is not None else np.zeros((0, 3, 3))
        k = 0
        for has in self.has_rotation:
            if has:
                out.append(stack[k])
                k += 1
            else:
                out.append(None)
        return out

    def jacobians(self, q: np.ndarray, p: list[float]) -> np.ndarray:
        """J_i(q) = ∂r_i/∂q, shape (bodies, 3, n)."""
        if self._jac is None:
            return np.zeros((0, 3, self.n))
        return self._call(self._jac, q, p).reshape(len(self.body_names), 3, self.n)

    def masses(self, p: list[float]) -> np.ndarray:
        return np.asarray(self._mass(*p), dtype=float).reshape(-1)

    def gravity(self, p: list[float]) -> np.ndarray | None:
        """The gravitational acceleration vector g (inertial frame, m/s²), or None."""
        if self._gravity is None:
            return None
        return np.asarray(self._gravity(*p), dtype=float).reshape(3)

    def points(self, q: np.ndarray, p: list[float]) -> dict[str, np.ndarray]:
        """Skeleton points by name (inertial frame)."""
        if self._points is None:
            return {}
        arr = self._call(self._points, q, p).reshape(len(self.point_names), 3)
        return dict(zip(self.point_names, arr))

    def virtual_work(self, q: np.ndarray, p: list[float], dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(δr_i, δW_i): δr_i = J_i(q) δq and the virtual work of gravity δW_i = m_i g·δr_i."""
        J = self.jacobians(q, p)
        dr = J @ np.asarray(dq, float)
        g = self.gravity(p)
        if g is None:
            return dr, np.zeros(len(self.body_names))
        return dr, self.masses(p) * (dr @ g)


def kinematics_for(derivation: Derivation, skeleton: Skeleton | None = None) -> Kinematics:
    """The compiled :class:`Kinematics` of a derivation drawn with ``skeleton``, built once and
    shared by every tab (it holds no per-session state; parameters are arguments of its
    functions). It is kept with the derivation, beside its numeric cores in
    ``derivation.compiled`` (never pickled), so it lives as long as the service caches the
    derivation and no module holds it."""
    built: list[tuple[Skeleton | None, Kinematics]] = derivation.compiled.setdefault(_KEPT_AS, [])
    for drawn, kin in built:
        if drawn == skeleton:
            return kin
    kin = Kinematics(derivation, skeleton)
    built.append((skeleton, kin))
    return kin


#: the key of the scene's kinematics in ``Derivation.compiled``
_KEPT_AS = "scene kinematics"
