"""Kinematic trees: a model's bodies given as links and joints, with URDF's meaning.

Each link but the root names its parent and the joint between them. The joint's ``origin`` is
the child frame's pose in the parent frame at zero joint value (``xyz``, then ``rpy``: roll,
pitch, yaw about the fixed axes x, y, z, so R = R_z(yaw) R_y(pitch) R_x(roll)), and the joint
moves the child frame about (``revolute``) or along (``prismatic``) its unit ``axis``, given in
the child frame. Composing from the root,

.. math::

    {}^0T_c = {}^0T_p\\; T(\\mathrm{xyz}, \\mathrm{rpy})\\; T_{\\mathrm{joint}}(q_j), \\qquad
    T_{\\mathrm{revolute}} = \\begin{bmatrix} R_a(q_j) & 0 \\\\ 0 & 1\\end{bmatrix},\\;
    T_{\\mathrm{prismatic}} = \\begin{bmatrix} I & a\\,q_j \\\\ 0 & 1\\end{bmatrix}

with R_a(θ) = I + sin θ [a]ₓ + (1 − cos θ)[a]ₓ² (Rodrigues). A link's ``inertial`` places its
centre of mass and the axes of its inertia tensor in the link frame, so the body's centre is
r = p + R c and its orientation R R_rpy. Angular velocities need no differentiation of R:
ω_c = ω_p + R_p R_rpy a q̇_j for a revolute joint (R_a(q) a = a), and the body frame's ω_b = Rᵀ ω,
so W(q) = ∂ω_b/∂q̇ comes straight from the joint axes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.expressions import is_valid_name

__all__ = ["Joint", "Link", "Transform", "read_links", "compose", "rpy_matrix", "axis_rotation"]

JOINT_TYPES = ("revolute", "prismatic", "fixed")


@dataclass
class Joint:
    type: str
    coordinate: sp.Symbol | None
    axis: sp.Matrix  # unit, child frame
    xyz: sp.Matrix
    rpy: sp.Matrix


@dataclass
class Link:
    """One link: its joint to the parent (None for the root) and its inertia (None: massless)."""

    name: str
    parent: str | None
    joint: Joint | None
    mass: sp.Expr | None = None
    com: sp.Matrix = field(default_factory=lambda: sp.zeros(3, 1))  # link frame
    com_rpy: sp.Matrix = field(default_factory=lambda: sp.zeros(3, 1))
    inertia: sp.Matrix | None = None  # about the centre of mass, in the inertial frame's axes


@dataclass
class Transform:
    """The pose of a link frame in the inertial frame, R(q) and p(q), and its angular velocity
    ω(q, q̇) in the inertial frame."""

    R: sp.Matrix
    p: sp.Matrix
    omega: sp.Matrix  #: in the inertial frame
    omega_local: sp.Matrix = field(default_factory=lambda: sp.zeros(3, 1))  #: in the link frame

    @property
    def homogeneous(self) -> sp.Matrix:
        T = sp.eye(4)
        T[:3, :3] = self.R
        T[:3, 3] = self.p
        return T


#: constant angles and axes become rationals whose denominators start below this (a best rational
#: approximation p/q is within 1/q² of the number; a URDF gives four to six digits)
RATIONAL_DENOMINATOR = 10**6

#: how far each exact constant factor may be from the file's number: cos and sin of one angle, the
#: components of one unit axis (three factors of R_z R_y R_x stay within 1e-12, the contract's figure)
ROTATION_TOLERANCE = 3e-13


def _near_rational(x: float, error: Callable[[sp.Rational], float]) -> sp.Rational:
    """The best rational approximation of ``x`` with denominator up to 10⁶, or, when its
    ``error`` exceeds :data:`ROTATION_TOLERANCE`, up to 10⁷, 10⁸, ...: the smallest of these bounds
    that meets it. A bound alone does not: tan(−1.570796/2) = −1 + 3.3e−7 has no approximation
    between −1 and −9180070/9180071, and −1 is 3.3e−7 off."""
    bound = RATIONAL_DENOMINATOR
    while True:
        r = sp.Rational(x).limit_denominator(bound)
        if error(r) <= ROTATION_TOLERANCE or bound >= 10**17:  # beyond 2⁵³ the double itself is reached
            return r
        bound *= 10


def _cos_sin(angle: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """cos and sin of an angle. Of a plain number that is no exact value (a multiple of π/2,
    π/4, ...), an exact rational pair on the unit circle: with t ≈ tan(a/2) rational,
    c = (1 − t²)/(1 + t²), s = 2t/(1 + t²), so c² + s² = 1 holds exactly and the composed
    rotations are exactly orthogonal (a rational approximation of cos and sin apart would leave
    residues of c² + s² − 1 that no simplification removes). Trigonometric functions of
    constants would otherwise be carried through every product-to-sum as if they were
    functions of the state."""
    c, s = sp.cos(angle), sp.sin(angle)
    if not angle.is_number or not (c.has(sp.cos, sp.sin) or s.has(sp.cos, sp.sin)):
        return c, s
    a, sign = float(angle), 1
    if abs(math.cos(a / 2)) < 0.5:  # |a| near π: t would be large; a ∓ π turns cos and sin by −1
        a, sign = a - math.copysign(math.pi, a), -1
    ca, sa = math.cos(a), math.sin(a)

    def error(t: sp.Rational) -> float:
        return max(abs(float((1 - t**2) / (1 + t**2)) - ca), abs(float(2 * t / (1 + t**2)) - sa))

    t = _near_rational(math.tan(a / 2), error)
    return sign * (1 - t**2) / (1 + t**2), sign * 2 * t / (1 + t**2)


def rpy_matrix(rpy: sp.Matrix) -> sp.Matrix:
    """R = R_z(yaw) R_y(pitch) R_x(roll): URDF's roll, pitch, yaw about the fixed axes (the
    identity, not a product of three, when all three are 0: most origins of a file)."""
    if all(a == 0 for a in rpy):
        return sp.eye(3)
    (cr, sr), (cp, s_p), (cy, sy) = (_cos_sin(a) for a in rpy)
    Rx = sp.Matrix([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = sp.Matrix([[cp, 0, s_p], [0, 1, 0], [-s_p, 0, cp]])
    Rz = sp.Matrix([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz * Ry * Rx


def axis_rotation(a: sp.Matrix, theta: sp.Expr) -> sp.Matrix:
    """Rodrigues: R_a(θ) = I + sin θ [a]ₓ + (1 − cos θ)[a]ₓ², for a unit axis a."""
    K = sp.Matrix([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return (sp.eye(3) + sp.sin(theta) * K + (1 - sp.cos(theta)) * K * K).applyfunc(sp.expand)


def _fail(message: str, where: str) -> ModelError:
    return ModelError("bad_shape", message, where)


def _known_fields(raw: dict, allowed: set[str], kind: str, where: str) -> None:
    """Refuse the first field (alphabetically) that a ``kind`` object does not have, at its place."""
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise _fail(f"Unknown {kind} field '{unknown[0]}'.", f"{where}.{unknown[0]}")


def _origin(value: Any, where: str, vector: Callable[[Any, str], sp.Matrix]) -> tuple[sp.Matrix, sp.Matrix]:
    if value is None:
        return sp.zeros(3, 1), sp.zeros(3, 1)
    if not isinstance(value, dict) or set(value) - {"xyz", "rpy"}:
        raise _fail("An origin is {'xyz': [3 expressions], 'rpy': [3 expressions]}.", where)
    xyz = vector(value["xyz"], f"{where}.xyz") if "xyz" in value else sp.zeros(3, 1)
    rpy = vector(value["rpy"], f"{where}.rpy") if "rpy" in value else sp.zeros(3, 1)
    return xyz, rpy


def _unit(axis: sp.Matrix, where: str) -> sp.Matrix:
    """The axis scaled to unit length. A numeric axis whose length is irrational (0.57735 ...)
    becomes an exactly unit rational vector near it, by the inverse stereographic projection
    a = (2u, 2v, 1 − u² − v²)/(1 + u² + v²) of rational (u, v): then [a]ₓ² = a aᵀ − I holds
    exactly and the joint rotations stay exactly orthogonal."""
    norm2 = sp.expand(sum(a * a for a in axis))
    if norm2 == 0:
        raise _fail("A joint axis must not be zero.", where)
    if norm2 == 1:
        return axis
    if not norm2.is_number:
        return axis / sp.sqrt(norm2)
    root = sp.sqrt(norm2)
    if root.is_Rational:
        return axis / root
    x, y, z = (float(a) / float(root) for a in axis)
    flip = -1 if z < 0 else 1  # project from the pole opposite the axis (no division by ~0)

    def projected(w: float) -> sp.Rational:
        """u or v, which moves the axis by at most twice its own change: a quarter of the tolerance each."""
        return _near_rational(w, lambda r: 4 * abs(float(r) - w))

    u, v = projected(x / (1 + flip * z)), projected(y / (1 + flip * z))
    d = 1 + u**2 + v**2
    return sp.Matrix([2 * u / d, 2 * v / d, flip * (1 - u**2 - v**2) / d])


def read_links(
    data: Any, where: str, coordinates: dict[str, sp.Symbol], vector: Callable[[Any, str], sp.Matrix],
    matrix3: Callable[[Any, str], sp.Matrix], scalar: Callable[[Any, str], sp.Expr], max_joints: int,
) -> list[Link]:
    """Validate the ``links`` of a model and return them parents first.

    Every movable joint names one of the coordinates, each coordinate is moved by exactly one
    joint, exactly one link has no parent (the root, fixed to the inertial frame), and every
    parent exists and is reached without a loop. The limit counts joints (the links below the
    root): a robot of n joints has n + 1 links.
    """
    if not isinstance(data, list) or not data:
        raise _fail("'links' must be a list of links.", where)
    if len(data) - 1 > max_joints:
        raise ModelError("too_large", f"The model has {len(data) - 1} joints ({len(data)} links with the root); "
                                      f"the limit is {max_joints} joints.", where)
    links: dict[str, Link] = {}
    used: dict[str, str] = {}
    for i, raw in enumerate(data):
        at = f"{where}[{i}]"
        if not isinstance(raw, dict):
            raise _fail("A link must be an object.", at)
        _known_fields(raw, {"name", "parent", "joint", "inertial", "visual"}, "link", at)
        name = raw.get("name")
        if not isinstance(name, str) or not is_valid_name(name) or len(name) > 64:
            raise _fail("A link needs a 'name' (a plain name: letters, digits, _).", f"{at}.name")
        if name in links:
            raise _fail(f"Two links are named '{name}'.", f"{at}.name")
        parent = raw.get("parent")
        joint = None
        if parent is None:
            if "joint" in raw:
                raise _fail("The root link (no 'parent') has no joint.", f"{at}.joint")
        else:
            joint = _read_joint(raw.get("joint"), f"{at}.joint", coordinates, vector)
            if joint.coordinate is not None:
                c = str(joint.coordinate)
                if c in used:
                    raise _fail(f"Coordinate '{c}' is moved by two joints ('{used[c]}' and '{name}').", f"{at}.joint.coordinate")
                used[c] = name
        _check_visual(raw.get("visual"), f"{at}.visual")
        link = Link(name, parent, joint)
        if raw.get("inertial") is not None:
            _read_inertial(link, raw["inertial"], f"{at}.inertial", vector, matrix3, scalar)
        links[name] = link
    roots = [lk for lk in links.values() if lk.parent is None]
    if len(roots) != 1:
        raise _fail(f"A tree has exactly one root link (without 'parent'); this one has {len(roots)}.", where)
    missing = [c for c in coordinates if c not in used]
    if missing:
        raise _fail(f"Coordinate '{missing[0]}' is not moved by any joint.", f"{where}")
    return _parents_first(links, roots[0].name, where, data)


_VISUAL_KEYS = {"type", "origin", "size", "radius", "length", "filename"}


def _check_visual(value: Any, where: str) -> None:
    """Visual geometry is kept for the 3D scene only: boxes, cylinders, spheres, mesh names."""
    if value is None:
        return
    if not isinstance(value, list) or len(value) > 16:
        raise _fail("'visual' must be a list of at most 16 shapes.", where)
    for k, v in enumerate(value):
        at = f"{where}[{k}]"
        if not isinstance(v, dict) or v.get("type") not in ("box", "cylinder", "sphere", "mesh") or set(v) - _VISUAL_KEYS:
            raise _fail("A visual is {'type': box|cylinder|sphere|mesh, 'origin', 'size'|'radius'|'length'|'filename'}.", at)
        numbers = [*v.get("size", []), v.get("radius", 0), v.get("length", 0)]
        origin = v.get("origin", {})
        if isinstance(origin, dict):
            numbers += [*origin.get("xyz", []), *origin.get("rpy", [])]
        if not all(isinstance(x, (int, float)) and not isinstance(x, bool) and abs(x) < 1e6 for x in numbers):
            raise _fail("Visual sizes and origins are plain numbers.", at)
        if not isinstance(v.get("filename", ""), str) or len(v.get("filename", "")) > 200:
            raise _fail("A mesh filename is a short string (kept as a name, never opened).", at)


def _read_joint(raw: Any, where: str, coordinates: dict[str, sp.Symbol], vector: Callable[[Any, str], sp.Matrix]) -> Joint:
    if not isinstance(raw, dict):
        raise _fail("A link with a parent needs a 'joint' (type, coordinate, axis, origin).", where)
    _known_fields(raw, {"type", "coordinate", "axis", "origin", "limit"}, "joint", where)
    kind = raw.get("type")
    if kind not in JOINT_TYPES:
        raise ModelError("unsupported_joint" if isinstance(kind, str) else "bad_shape",
                         f"Joint type {kind!r} is not supported; use one of {', '.join(JOINT_TYPES)}.", f"{where}.type")
    xyz, rpy = _origin(raw.get("origin"), f"{where}.origin", vector)
    limit = raw.get("limit")
    if limit is not None and (not isinstance(limit, dict) or set(limit) - {"lower", "upper", "effort", "velocity"} or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in limit.values())):
        raise _fail("A joint limit is {'lower', 'upper', 'effort', 'velocity'}: numbers.", f"{where}.limit")
    if kind == "fixed":
        if raw.get("coordinate") is not None:
            raise _fail("A fixed joint has no coordinate.", f"{where}.coordinate")
        return Joint(kind, None, sp.Matrix([1, 0, 0]), xyz, rpy)
    name = raw.get("coordinate")
    if name not in coordinates:
        raise _fail(f"A {kind} joint needs 'coordinate', one of {', '.join(coordinates)}.", f"{where}.coordinate")
    axis = _unit(vector(raw.get("axis", ["1", "0", "0"]), f"{where}.axis"), f"{where}.axis")
    return Joint(kind, coordinates[name], axis, xyz, rpy)


def _read_inertial(link: Link, raw: Any, where: str, vector: Callable[[Any, str], sp.Matrix],
                   matrix3: Callable[[Any, str], sp.Matrix], scalar: Callable[[Any, str], sp.Expr]) -> None:
    if not isinstance(raw, dict) or "mass" not in raw:
        raise _fail("An inertial is {'mass', 'origin'?, 'inertia'?: 3×3}.", where)
    _known_fields(raw, {"mass", "origin", "inertia"}, "inertial", where)
    link.mass = scalar(raw["mass"], f"{where}.mass")
    link.com, link.com_rpy = _origin(raw.get("origin"), f"{where}.origin", vector)
    link.inertia = matrix3(raw["inertia"], f"{where}.inertia") if raw.get("inertia") is not None else None


def _parents_first(links: dict[str, Link], root: str, where: str, data: list) -> list[Link]:
    children: dict[str, list[str]] = {}
    for lk in links.values():
        if lk.parent is not None:
            if lk.parent not in links:
                i = next(k for k, raw in enumerate(data) if raw.get("name") == lk.name)
                raise _fail(f"Link '{lk.name}' names the parent '{lk.parent}', which is not a link.", f"{where}[{i}].parent")
            children.setdefault(lk.parent, []).append(lk.name)
    order, stack = [], [root]
    while stack:
        name = stack.pop()
        order.append(links[name])
        stack.extend(reversed(children.get(name, [])))
    if len(order) != len(links):
        stray = sorted(set(links) - {lk.name for lk in order})
        raise ModelError("unsupported_joint", f"Links {', '.join(stray)} form a kinematic loop (not a tree).", where)
    return order


def compose(links: list[Link], q: list[sp.Symbol], qd: list[sp.Symbol]) -> dict[str, Transform]:
    """The inertial-frame pose and angular velocity of every link frame (parents first)."""
    rate = dict(zip(q, qd))
    out: dict[str, Transform] = {}
    for lk in links:
        if lk.parent is None:
            out[lk.name] = Transform(sp.eye(3), sp.zeros(3, 1), sp.zeros(3, 1))
            continue
        par, j = out[lk.parent], lk.joint
        assert j is not None, f"link '{lk.name}' has a parent and no joint"  # read_links gives every child a joint
        Rrpy = rpy_matrix(j.rpy)
        R0 = (par.R * Rrpy).applyfunc(sp.expand)
        p = (par.p + par.R * j.xyz).applyfunc(sp.expand)
        omega, local = par.omega, Rrpy.T * par.omega_local
        if j.type == "revolute":
            Rj = axis_rotation(j.axis, j.coordinate)
            R = (R0 * Rj).applyfunc(sp.expand)
            omega = (omega + R0 * j.axis * rate[j.coordinate]).applyfunc(sp.expand)
            local = Rj.T * local + j.axis * rate[j.coordinate]
        elif j.type == "prismatic":
            R = R0
            p = (p + R0 * j.axis * j.coordinate).applyfunc(sp.expand)
        else:
            R = R0
        out[lk.name] = Transform(R, p, omega, local.applyfunc(sp.expand))
    return out
