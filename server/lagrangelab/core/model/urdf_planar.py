"""A wheeled robot's URDF with a planar base joint → the lecture's floating planar body.

A ``<joint type="planar">`` (axis 0 0 1: the plane's normal) from the root link (the ground, e.g.
``odom``) to the base link makes the base a rigid body moving on flat ground. The model is the
one the built-in mobile robot has, so the engine recognises it by its structure
(:func:`~lagrangelab.core.symbolic.planar_body.planar_body`): q = (X, Y, ψ), the position of the
base frame's origin B and its heading, one body whose centre of mass C is fixed in it, and the
body-frame speeds ν = (u, v, r) of B with q̇ = R(ψ) ν. The lecture's equations then follow,

.. math::

    F_x &= m(\\dot u - v r - x_{bc} r^2 - y_{bc}\\dot r), \\qquad
    F_y = m(\\dot v + u r - y_{bc} r^2 + x_{bc}\\dot r), \\\\
    M_z &= I_z\\dot r + m\\big(x_{bc}(\\dot v + u r) - y_{bc}(\\dot u - v r)\\big) + m\\dot r(x_{bc}^2 + y_{bc}^2),

with m, C = (x_bc, y_bc) and I_z (about C) those of everything rigidly carried: every link below
the base, at the zero angle of its wheel and caster joints, merged by the parallel-axis theorem
(:func:`~.urdf_parts.combine`). The height of C and the roll and pitch parts of the inertia do
not enter motion on flat ground (the ground's normal forces carry them).

Wheels are continuous joints with a horizontal axis a (in the base frame) on the rigid part of
the base; the radius ρ is that of the wheel link's cylinder (or sphere). Rolling without
slipping on flat ground, the contact point P = (x, y) (below the wheel's centre) has no
velocity along a:

.. math::

    a_x (u - r y) + a_y (v + r x) = 0 \\quad\\Leftrightarrow\\quad
    [a_x\\cos\\psi - a_y\\sin\\psi,\\; a_x\\sin\\psi + a_y\\cos\\psi,\\; a_y x - a_x y]\\,\\dot q = 0 .

The independent ones of these rows (two wheels on one axle give the same row) are the
constraints ``wheels: "no_slip"`` adds, each wheel's torque τ about +a then driving the body
with τ/ρ along f = a × ẑ at P. The spin of the wheels is left out (their spin inertia I_a would
add I_a/ρ² along the rolling direction: each warning says how much). A continuous joint about
the vertical is a caster's swivel: the caster moves with the body and adds no constraint.
Anything else on a planar base (a limited revolute or prismatic joint, an arm) is refused as
``unsupported_joint``: the model would no longer be one planar body.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.urdf_parts import (
    SNAP_SILENT,
    Inertial,
    Joint,
    Link,
    Params,
    combine,
    identifier,
    number,
    parallel_axis,
    pose,
    quarter_turn,
    say_snapped,
)

__all__ = ["PlanarImport", "Wheel", "import_planar", "WHEEL_MODES"]

#: what ``wheels`` may say: the free body driven by F_x, F_y, M_z, or the wheels' constraints and torques
WHEEL_MODES = ("free", "no_slip")
#: |a_z| below this: a horizontal axis (a wheel); above 1 − this: vertical (a caster's swivel);
#: a file's rounded quarter turns (1.5708) tilt an axis by about 4e-6, said in a warning
_AXIS_TOL = 1e-3
#: wheels whose lowest points differ by more than this (m) do not stand on one flat floor
_FLOOR_TOL = 1e-3


def _unsupported(message: str, where: str) -> ModelError:
    return ModelError("unsupported_joint", message, where)


@dataclass(eq=False)
class Wheel:
    """A wheel: its joint and link, unit horizontal axis (base frame), centre and radius."""

    joint: str
    link: str
    axis: np.ndarray  # (a_x, a_y), unit
    centre: np.ndarray  # (x, y, z) in the base frame
    radius: float | None
    spin_inertia: float
    where: str
    constraint: str = "none"  # "offered" | "dependent" | "none"

    def row(self) -> np.ndarray:
        """The no-slip row (a_x, a_y, a_y x − a_x y) on (u, v, r)."""
        (ax, ay), (x, y) = self.axis, self.centre[:2]
        return np.array([ax, ay, ay * x - ax * y])

    def as_json(self) -> dict[str, Any]:
        return {"joint": self.joint, "link": self.link, "axis": self.axis.tolist(), "centre": self.centre.tolist(),
                "radius": self.radius, "spin_inertia": self.spin_inertia, "constraint": self.constraint}


@dataclass
class PlanarImport:
    """The planar-body model, its warnings and the answer's ``planar_base`` description."""

    model: dict[str, Any]
    warnings: list[str]
    snapped: list[dict[str, Any]]
    planar_base: dict[str, Any]


@dataclass
class _Groups:
    """The base's links by what carries them: the rigid body, a wheel, a caster."""

    poses: dict[str, np.ndarray] = field(default_factory=dict)  # link → T (base frame, zero joint angles)
    wheel_links: dict[str, list[str]] = field(default_factory=dict)  # wheel joint → its links
    wheel_joints: list[tuple[Joint, np.ndarray]] = field(default_factory=list)  # with the axis in the base frame
    casters: list[str] = field(default_factory=list)


def _snap_rpy(j: Joint, snap: bool, snapped: list[dict[str, Any]], warnings: list[str]) -> np.ndarray:
    """The joint origin's rpy with angles near a quarter turn made exact (each change listed)."""
    if not snap:
        return j.rpy
    out = []
    for a, part in zip(j.rpy, ("roll", "pitch", "yaw")):
        q = quarter_turn(float(a))
        out.append(float(a) if q is None else float(a) + q[1])
        if q is not None:
            say_snapped(j, part, a, q, snapped, warnings)
    return np.array(out)


def _planar_joint(joints: list[Joint], root: str) -> Joint:
    planar = [j for j in joints if j.type == "planar"]
    if len(planar) > 1:
        raise _unsupported(f"The URDF has {len(planar)} planar joints; a wheeled robot has one, from the ground to its base.",
                           planar[1].where + "/@type")
    pj = planar[0]
    if pj.parent != root or any(j.parent == root and j is not pj for j in joints):
        raise _unsupported(f"The planar joint '{pj.name}' must join the root link (the ground, e.g. odom) to the base, "
                           "and be the root's only joint.", pj.where)
    if not np.allclose(pj.axis, [0, 0, 1], atol=1e-9) or abs(pj.rpy[0]) > 1e-9 or abs(pj.rpy[1]) > 1e-9:
        raise _unsupported(f"The planar joint '{pj.name}' must move its base in the horizontal plane: axis 0 0 1 (the "
                           "plane's normal) and no roll or pitch in its origin.", pj.where + "/axis")
    return pj


def _walk(links: dict[str, Link], joints: list[Joint], base: str, snap: bool, snapped: list[dict[str, Any]],
          warnings: list[str]) -> _Groups:
    """Every link below the base with its pose at zero joint angles, grouped by what carries it."""
    below: dict[str, list[Joint]] = {}
    for j in joints:
        below.setdefault(j.parent, []).append(j)
    g = _Groups(poses={base: np.eye(4)})
    stack: list[tuple[str, str | None]] = [(base, None)]  # (link, the wheel or caster joint carrying it)
    while stack:
        name, carrier = stack.pop()
        for j in below.get(name, []):
            T = g.poses[name] @ pose(j.xyz, _snap_rpy(j, snap, snapped, warnings))
            g.poses[j.child] = T
            if j.type in ("prismatic", "planar") or (j.type == "revolute" and not j.continuous):
                raise _unsupported(f"Joint '{j.name}' is a {'limited revolute' if j.type == 'revolute' else j.type} joint on "
                                   "the planar base: only fixed links, wheels and casters (continuous joints) may ride on "
                                   "it (a mobile manipulator is not one planar body).", j.where + "/@type")
            child_carrier = carrier
            if j.type == "revolute" and carrier is None:
                a = T[:3, :3] @ j.axis
                az = min(1.0, abs(float(a[2])))
                if az < _AXIS_TOL:
                    g.wheel_joints.append((j, a))
                    g.wheel_links[j.name] = []
                    tilt, plane = math.asin(az), "horizontal"
                elif az > 1 - _AXIS_TOL:
                    g.casters.append(j.name)
                    tilt, plane = math.acos(az), "vertical"
                else:
                    raise _unsupported(f"Joint '{j.name}' turns about {np.round(a, 6).tolist()} in the base frame: neither "
                                       "horizontal (a wheel) nor vertical (a caster's swivel).", j.where + "/axis")
                if tilt > SNAP_SILENT:
                    warnings.append(f"Joint '{j.name}': its axis is {tilt:.3g} rad off the {plane} in the base frame; "
                                    "taken as exactly so.")
                child_carrier = j.name
            if child_carrier in g.wheel_links:
                g.wheel_links[child_carrier].append(j.child)
            stack.append((j.child, child_carrier))
    return g


def _merged(links: dict[str, Link], names: list[str], poses: dict[str, np.ndarray]) -> Inertial | None:
    total: Inertial | None = None
    for name in names:
        total = combine(total, links[name].inertial, poses[name])
    return total


def _radius(link: Link, axis_local: np.ndarray) -> float | None:
    """The radius of the wheel link's sphere, or of its cylinder whose axis is the joint's."""
    for v in link.visuals:
        if v["type"] == "sphere":
            return float(v["radius"])
        if v["type"] == "cylinder":
            cyl_axis = pose(np.zeros(3), np.array(v["origin"]["rpy"]))[:3, 2]
            if abs(abs(float(cyl_axis @ axis_local)) - 1) < 1e-4:
                return float(v["radius"])
    return None


def _wheels(links: dict[str, Link], g: _Groups, warnings: list[str]) -> list[Wheel]:
    out = []
    for j, a in g.wheel_joints:
        T = g.poses[j.child]
        centre = T[:3, 3]
        radius = _radius(links[j.child], j.axis)
        part = _merged(links, g.wheel_links[j.name], g.poses)
        spin = 0.0
        if part is not None and part.mass > 0:
            d = part.xyz - centre
            spin = float(a @ parallel_axis(part.I, part.mass, d) @ a)
        axis = a[:2] / np.linalg.norm(a[:2])
        wheel = Wheel(j.name, j.child, np.where(np.abs(axis) < 1e-12, 0.0, axis), centre, radius, spin, j.where)
        extra = (f" It is left out: rolling, it would add I_a/rho^2 = {spin / radius**2:.4g} kg along its rolling direction."
                 if radius and spin > 0 else "")
        found = (f"radius {radius:g} m from its {('cylinder' if any(v['type'] == 'cylinder' for v in links[j.child].visuals) else 'sphere')}"
                 if radius else "no cylinder or sphere about its axis, so no radius: not driven (its no-slip constraint needs none)")
        warnings.append(f"Wheel '{j.name}' (continuous joint, axis ({axis[0]:.6g}, {axis[1]:.6g}) in the base frame, {found}): "
                        f"assumed to roll without slipping on flat ground below its centre ({centre[0]:.6g}, {centre[1]:.6g}); "
                        f"its mass moves with the body, its spin inertia about the axle is I_a = {spin:.4g} kg m^2.{extra}")
        out.append(wheel)
    floor = [w.centre[2] - w.radius for w in out if w.radius]
    if floor and max(floor) - min(floor) > _FLOOR_TOL:
        warnings.append(f"The wheels' lowest points differ by {max(floor) - min(floor):.3g} m: they do not all stand on one "
                        "flat floor as the no-slip constraints assume.")
    return out


def _offer(wheels: list[Wheel], warnings: list[str]) -> list[Wheel]:
    """The wheels whose no-slip rows are independent (kept in order); all none when they lock the body."""
    kept: list[Wheel] = []
    for w in wheels:
        rows = np.array([k.row() for k in kept] + [w.row()])
        if np.linalg.matrix_rank(rows, tol=1e-9) > len(kept):
            kept.append(w)
            w.constraint = "offered"
        else:
            w.constraint = "dependent"
            warnings.append(f"Wheel '{w.joint}': its no-slip constraint follows from the other wheels' (one axle): not added again.")
    if len(kept) == 3:
        for w in wheels:
            w.constraint = "none"
        warnings.append("The wheels' no-slip constraints are three independent ones: the body could not move at all, "
                        "so none is offered (the wheels are treated as free).")
        return []
    return kept


def _numeric(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _term(c: str, f: str) -> str | None:
    """c·f as text (c a number's or a parameter's text; f a factor, "-f" for its negative), None if zero."""
    negative = f.startswith("-")
    f = f.removeprefix("-")
    value, other = _numeric(c), _numeric(f)
    if value is not None and other is not None:
        product = -value * other if negative else value * other
        return None if product == 0 else number(product)
    if value is not None:
        if value == 0:
            return None
        c = (c[1:] if c.startswith("-") else f"-{c}") if negative else c
        return f if c in ("1", "1.0") else f"-{f}" if c in ("-1", "-1.0") else f"{c}*{f}"
    if other is not None:
        c, f = f, c
        return _term(c, f"-{f}" if negative else f)
    return f"-{c}*{f}" if negative else f"{c}*{f}"


def _terms(pairs: list[tuple[str, str]]) -> str:
    """Σ c·f as text, zero terms dropped."""
    parts = [t for t in (_term(c, f) for c, f in pairs) if t is not None]
    return " + ".join(parts).replace("+ -", "- ") or "0"


def _rotated(x: str, y: str) -> list[str]:
    """R(ψ) (x, y) as text: x cos ψ − y sin ψ, x sin ψ + y cos ψ."""
    return [_terms([(x, "cos(psi)"), (y, "-sin(psi)")]), _terms([(x, "sin(psi)"), (y, "cos(psi)")])]


def _on_ground(x: str, y: str) -> list[str]:
    """The point (x, y) of the base frame in the ground's frame as text: (X, Y) + R(ψ) (x, y), height 0."""
    return [f"{origin} + {part}".replace("+ -", "- ").removesuffix(" + 0") for origin, part in zip(("X", "Y"), _rotated(x, y))] + ["0"]


def _wheel_parts(wheels: list[Wheel], kept: list[Wheel], P: Params, base: str, warnings: list[str]) -> dict[str, Any]:
    """The no-slip constraints, the wheel torques and the forces they apply (``wheels: "no_slip"``)."""
    taken = P.taken
    constraints, forces, inputs, texts = [], [], [], []
    for w in sorted(wheels, key=lambda w: float(w.centre[1])):  # right (body y < 0) to left, as a differential drive's inputs
        ident = identifier(w.link, set(), "wheel")
        x, y = P(float(w.centre[0]), f"x_{ident}"), P(float(w.centre[1]), f"y_{ident}")
        ax, ay = (number(float(c)) for c in w.axis)
        if w in kept:
            moment = _terms([(ay, x), (ax, f"-{y}")])
            constraints.append({"pfaffian": [*_rotated(ax, ay), moment], "name": identifier(f"lam_{ident}", taken, "lam")})
        if w.radius is None:
            continue
        rho, tau = P(w.radius, f"rho_{ident}"), identifier(f"tau_{ident}", taken, "tau")
        inputs.append(tau)
        texts.append((y, rho))
        point = _on_ground(x, y)
        push = [_terms([(ay, "cos(psi)"), (ax, "sin(psi)")]), _terms([(ay, "sin(psi)"), (ax, "-cos(psi)")])]
        forces.append({"body": base, "point": point, "force": [f"{tau}/{rho}*({push[0]})", f"{tau}/{rho}*({push[1]})", "0"]})
    warnings.append(f"Imported with wheels: 'no_slip': {len(constraints)} no-slip constraint{'s' if len(constraints) != 1 else ''} "
                    f"and the torques {', '.join(inputs) or '(none: no wheel has a radius)'} of the driven wheels.")
    return {"constraints": constraints, "forces": forces, "inputs": inputs, "texts": texts}


def _scene_wheels(wheels: list[Wheel], parts: dict[str, Any]) -> dict[str, Any] | None:
    """``scene.wheels`` for two equal wheels on one axle through B, mirrored about x_b, each turning
    forward about +y_b (the scene's wheel rates and motor losses read them so)."""
    if len(wheels) != 2 or len(parts["forces"]) != 2 or any(abs(w.axis[1] - 1) > 1e-9 for w in wheels):
        return None
    a, b = wheels
    if max(abs(a.centre[0]), abs(b.centre[0])) > 1e-9 or abs(a.centre[1] + b.centre[1]) > 1e-9 or a.radius != b.radius:
        return None
    (y_right, rho), (y_left, _) = parts["texts"]  # the driven wheels' y and radius as model text, right first
    return {"track": f"{y_left} - ({y_right})", "radius": rho}


def _body_size(link: Link) -> list[float]:
    boxes = [v["size"] for v in link.visuals if v["type"] == "box"]
    return [float(x) for x in max(boxes, key=lambda s: s[0] * s[1])] if boxes else [0.6, 0.4, 0.2]


def import_planar(links: dict[str, Link], joints: list[Joint], root: str, parameters: str, wheels_mode: str,
                  snap: bool) -> PlanarImport:
    """The floating planar body of a URDF whose base hangs from the root on a planar joint."""
    if wheels_mode not in WHEEL_MODES:
        raise ModelError("bad_shape", "'wheels' must be 'free' or 'no_slip'.", "wheels")
    warnings: list[str] = []
    snapped: list[dict[str, Any]] = []
    pj = _planar_joint(joints, root)
    base = pj.child
    g = _walk(links, joints, base, snap, snapped, warnings)
    body = _merged(links, list(g.poses), g.poses)
    if body is None or body.mass <= 0:
        raise ModelError("bad_urdf", f"The base '{base}' and what rides on it carry no mass: there is no body to move.", pj.where)
    if body.I[2, 2] <= 0:
        raise ModelError("bad_urdf", f"The base '{base}' and what rides on it have no inertia about the vertical.", pj.where)
    taken = {"g", "t", "X", "Y", "psi", "u", "v", "r", "F_X", "F_Y", "F_x", "F_y", "M_z"}
    P = Params(parameters == "symbolic", taken, literal=not snap)
    m, I_z = P(body.mass, "m"), P(float(body.I[2, 2]), "I_z")
    x_bc, y_bc = P(float(body.xyz[0]), "x_bc"), P(float(body.xyz[1]), "y_bc")
    wheels = _wheels(links, g, warnings)
    kept = _offer(wheels, warnings)
    base_name = identifier(base, set(), "base")
    model: dict[str, Any] = {
        "name": "robot", "title": "", "summary": "",
        "coordinates": ["X", "Y", "psi"], "parameters": {},
        "bodies": [{"name": base_name, "mass": m, "com": _on_ground(x_bc, y_bc), "rotation_z": "psi",
                    "inertia": I_z, "shape": "box", "size": _body_size(links[base])}],
        "speeds": {"names": ["u", "v", "r"],
                   "map": [["cos(psi)", "-sin(psi)", "0"], ["sin(psi)", "cos(psi)", "0"], ["0", "0", "1"]],
                   "inputs": ["F_x", "F_y", "M_z"]},
        "inputs": ["F_X", "F_Y", "M_z"],
    }
    if wheels_mode == "no_slip":
        parts = _wheel_parts(wheels, kept, P, base_name, warnings)
        model |= {"inputs": parts["inputs"], "forces": parts["forces"]} | ({"constraints": parts["constraints"]} if parts["constraints"] else {})
        scene = _scene_wheels(wheels, parts)
        if scene is not None:
            model["scene"] = {"wheels": scene}
    elif wheels:
        warnings.append(f"Imported with wheels: 'free': the body is driven by F_x, F_y, M_z directly; {len(kept)} no-slip "
                        "constraint(s) of the wheels are offered (import with wheels: 'no_slip' to add them and the wheel torques).")
    model["parameters"] = dict(P.values)
    head = (f"Joint '{pj.name}' is planar: the base '{base}' is a floating planar body, pose X, Y, psi of its origin B "
            f"(in the frame of the joint's origin) and body-frame speeds u, v, r. The {len(g.poses)} links it carries "
            f"(fixed joints, wheels and casters at their zero angle) are merged: m = {body.mass:.6g} kg, C at (x_bc, y_bc) = "
            f"({body.xyz[0]:.6g}, {body.xyz[1]:.6g}) m, I_z = {body.I[2, 2]:.6g} kg m^2 about C; the height of C "
            f"({body.xyz[2]:.6g} m) and the roll and pitch inertia do not enter motion on flat ground.")
    ignored = [j for j in joints if j.type != "planar" and (j.mimic is not None or j.damping or j.friction)]
    if ignored:
        warnings.append("Not imported: the <mimic> or <dynamics> of " + ", ".join(repr(j.name) for j in ignored)
                        + " (the wheels and casters are merged into the body at their zero angle; they have no coordinate).")
    casters = [f"Joint '{c}' turns about the vertical: a caster's swivel; the caster moves with the body (merged at its "
               "zero angle) and adds no constraint." for c in g.casters]
    described = {"joint": pj.name, "base": base, "mass": body.mass, "com": body.xyz.tolist(), "inertia_z": float(body.I[2, 2]),
                 "wheels": [w.as_json() for w in wheels], "casters": list(g.casters), "mode": wheels_mode}
    return PlanarImport(model, [head, *casters, *warnings], snapped, described)
