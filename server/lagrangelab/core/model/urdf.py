"""URDF → a kinematic-tree model (the contract's ``links`` form), read defensively.

The robot description is untrusted text. It is refused before parsing when it is larger than
:data:`MAX_BYTES` or declares a DTD (``<!DOCTYPE``, ``<!ENTITY``: a billion-laughs file or an
external entity naming a local file never reaches the parser), then parsed by lxml with entity
resolution, DTD loading and network access off. Nothing a URDF names is opened: mesh file names
are kept as names for the 3D scene.

The conversion keeps URDF's meaning one to one: each ``<joint>`` becomes the ``joint`` of its child
link (revolute and continuous → ``revolute``, prismatic, fixed), with its origin xyz/rpy and axis;
each ``<inertial>`` the link's ``inertial``. Angles within 1e-4 of a multiple of π/2 become
exact (real files say ``rpy="1.5708 0 0"``), each such change larger than 1e-12 rad said in a
warning and listed (:attr:`UrdfImport.snapped`); ``snap=False`` keeps the file's numbers as
written. Links joined by a fixed joint are merged into their parent (mass, centre of mass and
inertia by the parallel-axis theorem), so a sensor frame adds no body. Coordinates are named
after the joints. With ``parameters="symbolic"`` every mass, inertia entry, joint offset and
damping coefficient becomes a named parameter whose default is the file's number.

A ``<mimic joint="a" multiplier="k" offset="c"/>`` becomes the holonomic constraint
q − (k q_a + c) = 0 (a Lagrange multiplier keeps it), ``<dynamics damping="d">`` the Rayleigh
dissipation D = ½ Σ d_j q̇_j² (the generalized force −d_j q̇_j); what is not read (collision
geometry, transmissions, simulator tags, Coulomb friction) is listed in the warnings
(:mod:`.urdf_audit`), and so is every link whose inertia is missing, zero or not a rigid body's.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.urdf_audit import (
    XACRO_MESSAGE,
    Dropped,
    dropped_elements,
    dropped_warnings,
    inertia_warning,
    is_xacro,
)
from lagrangelab.core.model.urdf_parts import (
    SNAP_TOLERANCE,
    Inertial,
    Joint,
    Link,
    Params,
    combine,
    identifier,
    number,
    pose,
    quarter_turn,
    rpy_matrix,
    rpy_of,
    say_snapped,
)
from lagrangelab.core.model.urdf_planar import import_planar

__all__ = ["import_urdf", "read_urdf", "UrdfImport", "MAX_BYTES", "MAX_JOINTS", "SNAP_TOLERANCE"]

#: the largest URDF accepted, bytes
MAX_BYTES = 1_000_000
#: the most joints and links a URDF may have (the model limits apply after the conversion too)
MAX_JOINTS = 64

_JOINT_TYPES = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic", "fixed": "fixed", "planar": "planar"}


def _bad(message: str, where: str, code: str = "bad_urdf") -> ModelError:
    return ModelError(code, message, where)


@dataclass
class UrdfImport:
    """The model, its warnings, the angles snapped to quarter turns and the elements not read."""

    model: dict[str, Any]
    warnings: list[str]
    snapped: list[dict[str, Any]] = field(default_factory=list)
    dropped: list[Dropped] = field(default_factory=list)
    #: a planar base's description (``urdf_planar``): mass, centre of mass, inertia, wheels, casters
    planar_base: dict[str, Any] | None = None


# ---- parsing --------------------------------------------------------------------------------------

def _parse(source: Any) -> Any:
    from lxml import etree

    if not isinstance(source, str):
        raise _bad("'source' must be the URDF text.", "source")
    if len(source.encode("utf-8", "replace")) > MAX_BYTES:
        raise ModelError("too_large", f"The URDF is larger than {MAX_BYTES // 1000} kB.", "source")
    if is_xacro(source):
        raise _bad(XACRO_MESSAGE, "robot")
    if re.search(r"<!\s*(DOCTYPE|ENTITY)", source, re.IGNORECASE):
        raise _bad("The URDF declares a DTD or entities; they are not allowed (remove the <!DOCTYPE ...> part).", "robot")
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, dtd_validation=False,
                             huge_tree=False, remove_comments=True, remove_pis=True)
    try:
        root = etree.fromstring(source.encode("utf-8"), parser=parser)
    except etree.XMLSyntaxError as exc:
        raise _bad(f"The URDF is not well-formed XML: {exc.msg}.", "robot") from None
    if root.tag != "robot":
        raise _bad(f"The root element must be <robot>, not <{root.tag}>.", "robot")
    return root


def _floats(text: Any, count: int, where: str, default: list[float] | None = None) -> np.ndarray:
    if text is None:
        if default is None:
            raise _bad("A required attribute is missing.", where)
        return np.array(default, dtype=float)
    try:
        values = [float(v) for v in str(text).split()]
    except ValueError:
        raise _bad(f"Expected {count} numbers, got {str(text)[:40]!r}.", where) from None
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise _bad(f"Expected {count} finite numbers, got {str(text)[:40]!r}.", where)
    return np.array(values, dtype=float)


def _origin(el: Any, where: str) -> tuple[np.ndarray, np.ndarray]:
    o = el.find("origin")
    if o is None:
        return np.zeros(3), np.zeros(3)
    return _floats(o.get("xyz"), 3, f"{where}/origin/@xyz", [0, 0, 0]), _floats(o.get("rpy"), 3, f"{where}/origin/@rpy", [0, 0, 0])


def _read_link(el: Any, where: str) -> Link:
    name = el.get("name")
    if not name:
        raise _bad("A <link> needs a name.", f"{where}/@name")
    inertial = None
    ine = el.find("inertial")
    if ine is not None:
        m = ine.find("mass")
        if m is None:
            raise _bad("An <inertial> needs a <mass>.", f"{where}/inertial")
        mass = _floats(m.get("value"), 1, f"{where}/inertial/mass/@value")[0]
        xyz, rpy = _origin(ine, f"{where}/inertial")
        I = np.zeros((3, 3))
        it = ine.find("inertia")
        if it is not None:
            v = {k: _floats(it.get(k), 1, f"{where}/inertial/inertia/@{k}", [0.0])[0] for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
            I = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]])
        inertial = Inertial(mass, xyz, rpy_matrix(rpy), I)
    return Link(name, inertial, _visuals(el, where), where)


def _visuals(el: Any, where: str) -> list[dict[str, Any]]:
    out = []
    for k, vis in enumerate(el.findall("visual")[:16]):
        geo = vis.find("geometry")
        if geo is None or len(geo) == 0:
            continue
        g = geo[0]
        xyz, rpy = _origin(vis, f"{where}/visual[{k + 1}]")
        item: dict[str, Any] = {"origin": {"xyz": xyz.tolist(), "rpy": rpy.tolist()}}
        at = f"{where}/visual[{k + 1}]/geometry/{g.tag}"
        if g.tag == "box":
            item |= {"type": "box", "size": _floats(g.get("size"), 3, f"{at}/@size").tolist()}
        elif g.tag == "cylinder":
            item |= {"type": "cylinder", "radius": _floats(g.get("radius"), 1, f"{at}/@radius")[0],
                     "length": _floats(g.get("length"), 1, f"{at}/@length")[0]}
        elif g.tag == "sphere":
            item |= {"type": "sphere", "radius": _floats(g.get("radius"), 1, f"{at}/@radius")[0]}
        elif g.tag == "mesh":
            item |= {"type": "mesh", "filename": str(g.get("filename", ""))[:200]}  # a name only, never opened
        else:
            continue
        out.append(item)
    return out


def _read_joint(el: Any, where: str) -> Joint:
    name, kind = el.get("name"), el.get("type")
    if not name:
        raise _bad("A <joint> needs a name.", f"{where}/@name")
    if kind == "floating":
        raise _bad(f"Joint '{name}' is floating (six degrees of freedom); only revolute, continuous, prismatic and fixed "
                   "joints are supported, and a planar joint (axis 0 0 1) for a wheeled base on flat ground.",
                   f"{where}/@type", "unsupported_joint")
    if kind not in _JOINT_TYPES:
        raise _bad(f"Joint '{name}' has an unknown type {kind!r}.", f"{where}/@type")
    parent, child = el.find("parent"), el.find("child")
    if parent is None or not parent.get("link") or child is None or not child.get("link"):
        raise _bad(f"Joint '{name}' needs <parent link=...> and <child link=...>.", where)
    xyz, rpy = _origin(el, where)
    axis_el = el.find("axis")
    axis = _floats(axis_el.get("xyz") if axis_el is not None else None, 3, f"{where}/axis/@xyz", [1, 0, 0])
    if _JOINT_TYPES[kind] != "fixed" and not np.linalg.norm(axis) > 1e-12:
        raise _bad(f"Joint '{name}' has a zero axis.", f"{where}/axis")
    limit = None
    lim = el.find("limit")
    if lim is not None and kind != "continuous":
        limit = {k: float(_floats(lim.get(k), 1, f"{where}/limit/@{k}")[0]) for k in ("lower", "upper", "effort", "velocity") if lim.get(k) is not None}
    dyn = el.find("dynamics")
    damping, friction = ((float(_floats(dyn.get(k), 1, f"{where}/dynamics/@{k}", [0.0])[0]) for k in ("damping", "friction"))
                         if dyn is not None else (0.0, 0.0))
    if damping < 0:
        raise _bad(f"Joint '{name}' has a negative damping {damping:g}: it would add energy.", f"{where}/dynamics/@damping")
    return Joint(name, _JOINT_TYPES[kind], parent.get("link"), child.get("link"), xyz, rpy, axis / np.linalg.norm(axis) if np.linalg.norm(axis) else axis,
                  limit, where, _mimic(el, name, where), damping, friction, continuous=kind == "continuous")


def _mimic(el: Any, name: str, where: str) -> tuple[str, float, float] | None:
    """``<mimic joint="a" multiplier="k" offset="c"/>``: q = k q_a + c."""
    m = el.find("mimic")
    if m is None:
        return None
    if not m.get("joint"):
        raise _bad(f"The <mimic> of joint '{name}' needs joint=\"...\" (the joint it follows).", f"{where}/mimic/@joint")
    k = float(_floats(m.get("multiplier"), 1, f"{where}/mimic/@multiplier", [1.0])[0])
    c = float(_floats(m.get("offset"), 1, f"{where}/mimic/@offset", [0.0])[0])
    return str(m.get("joint")), k, c


def _read(root: Any) -> tuple[dict[str, Link], list[Joint], str]:
    link_els, joint_els = root.findall("link"), root.findall("joint")
    if not link_els:
        raise _bad("The URDF has no <link>.", "robot")
    if len(joint_els) > MAX_JOINTS or len(link_els) > MAX_JOINTS + 1:
        raise ModelError("too_large", f"The URDF has {len(joint_els)} joints and {len(link_els)} links; the limit is {MAX_JOINTS} joints.", "robot")
    links: dict[str, Link] = {}
    for k, el in enumerate(link_els):
        lk = _read_link(el, f"robot/link[{k + 1}]")
        if lk.name in links:
            raise _bad(f"Two links are named '{lk.name}'.", f"robot/link[{k + 1}]/@name")
        links[lk.name] = lk
    joints = [_read_joint(el, f"robot/joint[{k + 1}]") for k, el in enumerate(joint_els)]
    children: dict[str, Joint] = {}
    for j in joints:
        for end in (j.parent, j.child):
            if end not in links:
                hint = (f" A robot fixed to the world frame declares it as a link: add <link name=\"{end}\"/> (as urdfdom asks)."
                        if end == j.parent and end == "world" else "")
                raise _bad(f"Joint '{j.name}' names the link '{end}', which is not in the file.{hint}", j.where)
        if j.child in children:
            raise _bad(f"Link '{j.child}' has two parents (joints '{children[j.child].name}' and '{j.name}'): "
                       "a kinematic loop, not a tree.", j.where, "unsupported_joint")
        children[j.child] = j
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise _bad(f"The links form {len(roots)} separate trees (or a loop); a robot has exactly one root link.",
                   "robot", "unsupported_joint")
    return links, joints, roots[0]


# ---- conversion -----------------------------------------------------------------------------------

def _merge_fixed(links: dict[str, Link], joints: list[Joint], warnings: list[str]) -> list[Joint]:
    """Fold every link hanging on a fixed joint into its parent: masses add, the centre of mass
    is the mass-weighted mean, inertias move by the parallel-axis theorem,
    I = Σ (R_i I_i R_iᵀ + m_i (|d_i|² E − d_i d_iᵀ)). The child's children hang from the parent
    at the composed origin."""
    by_child = {j.child: j for j in joints}
    while True:
        fixed = next((j for j in joints if j.type == "fixed"), None)
        if fixed is None:
            return joints
        T = pose(fixed.xyz, fixed.rpy)
        parent, child = links[fixed.parent], links[fixed.child]
        massless = child.inertial is None or child.inertial.mass == 0
        parent.inertial = combine(parent.inertial, child.inertial, T)
        parent.visuals += [_moved(v, T) for v in child.visuals]
        for j in joints:
            if j.parent == child.name:
                Tj = T @ pose(j.xyz, j.rpy)
                j.parent, j.xyz, j.rpy = parent.name, Tj[:3, 3], rpy_of(Tj[:3, :3])
                j.via = [*fixed.via, fixed.name, *j.via]
        joints = [j for j in joints if j is not fixed]
        del links[child.name]
        by_child.pop(child.name, None)
        warnings.append(f"Link '{child.name}' has no mass and is fixed to '{parent.name}' (joint '{fixed.name}'): "
                        "merged into it (a frame: the dynamics are the same)." if massless else
                        f"Link '{child.name}' is fixed to '{parent.name}' (joint '{fixed.name}'): merged into it.")


def _moved(visual: dict[str, Any], T: np.ndarray) -> dict[str, Any]:
    Tv = T @ pose(np.array(visual["origin"]["xyz"]), np.array(visual["origin"]["rpy"]))
    return visual | {"origin": {"xyz": Tv[:3, 3].tolist(), "rpy": rpy_of(Tv[:3, :3]).tolist()}}


def _inertial_warnings(links: dict[str, Link], joints: list[Joint], root: str) -> list[str]:
    """A warning for every link of the file whose inertia is missing, zero or no rigid body's,
    saying what it changes (nothing for the root, which never moves)."""
    by_child = {j.child: j for j in joints}
    out = []
    for name, lk in links.items():
        j = by_child.get(name)
        role = ("; it is the root link, which does not move: nothing changes" if j is None
                else f"; it is fixed to '{j.parent}' and merged into it" if j.type == "fixed" else "")
        ine = lk.inertial
        if j is not None and j.type == "fixed" and (ine is None or ine.mass == 0):
            continue  # (a massless frame: its merge says so)
        warning = inertia_warning(name, None if ine is None else ine.mass, None if ine is None else ine.in_link_axes(), role)
        if warning is not None:
            out.append(warning)
    return out


def _inertial_json(lk: Link, joint: str, ident: str, P: Params, warnings: list[str]) -> dict[str, Any] | None:
    ine = lk.inertial
    if ine is None or ine.mass <= 0:
        warnings.append(f"Joint '{joint}' moves link '{lk.name}', which carries no mass (nor does anything fixed to it): "
                        "it adds nothing to M, which is singular if nothing else moves with that joint.")
        return None
    I = ine.in_link_axes()
    keys = ("xx", "xy", "xz", "yy", "yz", "zz")
    idx = {"xx": (0, 0), "xy": (0, 1), "xz": (0, 2), "yy": (1, 1), "yz": (1, 2), "zz": (2, 2)}
    entry = {k: P(I[idx[k]], f"I{k}_{ident}") for k in keys}
    matrix = [[entry["xx"], entry["xy"], entry["xz"]], [entry["xy"], entry["yy"], entry["yz"]], [entry["xz"], entry["yz"], entry["zz"]]]
    return {"mass": P(ine.mass, f"m_{ident}"),
            "origin": {"xyz": [P(x, f"c{a}_{ident}") for x, a in zip(ine.xyz, "xyz")]},
            "inertia": matrix}


def _rpy_text(j: Joint, snap: bool, snapped: list[dict[str, Any]], warnings: list[str]) -> list[str]:
    """The joint origin's roll, pitch, yaw as text: snapped to quarter turns (each change over
    :data:`SNAP_SILENT` said and listed) or, without ``snap``, as the file wrote them."""
    if not snap:
        return [number(a, angle=True, literal=True) for a in j.rpy]
    out = []
    for a, part in zip(j.rpy, ("roll", "pitch", "yaw")):
        quarter = quarter_turn(float(a))
        out.append(number(a, angle=True))
        if quarter is not None:
            say_snapped(j, part, a, quarter, snapped, warnings)
    return out


def _mimic_constraints(joints: list[Joint], coords: list[str], all_joints: dict[str, Joint], taken: set[str],
                       warnings: list[str]) -> list[dict[str, Any]]:
    """Each mimic joint's holonomic constraint q − (k q_a + c) = 0, named by its multiplier."""
    coord_of = {j.name: c for j, c in zip(joints, coords)}
    out = []
    for j, coord in zip(joints, coords):
        if j.mimic is None:
            continue
        target, k, c = j.mimic
        at = f"{j.where}/mimic/@joint"
        if target not in all_joints:
            raise _bad(f"Joint '{j.name}' mimics '{target}', which is not a joint in the file.", at)
        if target not in coord_of:
            raise _bad(f"Joint '{j.name}' mimics '{target}', a fixed joint: it has no value to follow.", at)
        lead = coord_of[target]
        term = lead if k == 1 else f"{number(k)}*{lead}"
        rhs = term if c == 0 else f"{term} + {number(c)}" if c > 0 else f"{term} - {number(-c)}"
        name = identifier(f"lambda_{coord}", taken, "lam")
        out.append({"holonomic": f"{coord} - ({rhs})" if rhs != lead else f"{coord} - {lead}", "name": name})
        warnings.append(f"Joint '{j.name}' mimics '{target}': imported as the holonomic constraint {coord} = {rhs} "
                        f"(its multiplier {name}); a simulation's q0 and qdot0 must satisfy it.")
    return out


def _dissipation(joints: list[Joint], coords: list[str], P: Params, warnings: list[str]) -> str | None:
    """Rayleigh's D = ½ Σ d_j q̇_j² of the joints' damping (the generalized force −∂D/∂q̇_j = −d_j q̇_j)."""
    terms = [f"{P(j.damping, f'd_{c}')}*{c}_dot**2/2" for j, c in zip(joints, coords) if j.damping > 0]
    rubbing = [j for j in joints if j.friction != 0]
    if rubbing:
        listed = ", ".join(f"{j.friction:g} at '{j.name}'" for j in rubbing)
        warnings.append(f"Not imported: the Coulomb friction of {len(rubbing)} joint{'s' if len(rubbing) > 1 else ''} ({listed}; "
                        f"<dynamics friction> first at {rubbing[0].where}/dynamics/@friction): the model format has no dry "
                        "friction (the damping is imported).")
    return " + ".join(terms) if terms else None


def _limit_note(joints: list[Joint], warnings: list[str]) -> None:
    """That the position limits are kept (the scene's sliders) but are no part of the equations:
    M q̈ + h = τ + Aᵀλ has no joint stops, so a simulation moves a joint past them (the Panda's
    fingers, pushed apart by their rotation, slid 17 m out of the hand in 10 s)."""
    bounded = [j for j in joints if j.type != "fixed" and j.limit and "lower" in j.limit and "upper" in j.limit]
    if bounded:
        many = f"{len(bounded)} joints" if len(bounded) > 1 else "1 joint"
        warnings.append(f"Kept but not enforced: the position limits of {many} (<limit lower upper>, the first at "
                        f"{bounded[0].where}/limit): the 3D scene's sliders keep to them, the equations have no joint "
                        "stops, so a simulation may move a joint past them.")


def _fixed_notes(joints: list[Joint], warnings: list[str]) -> None:
    """What a fixed joint carries that has no meaning once its link is merged."""
    for j in joints:
        if j.type == "fixed" and (j.mimic is not None or j.damping or j.friction):
            warnings.append(f"Not imported: the <mimic> or <dynamics> of the fixed joint '{j.name}' (it does not move).")


def _planar(root: Any, links: dict[str, Link], joints: list[Joint], root_name: str, parameters: str, gravity: str,
            snap: bool, wheels: str) -> UrdfImport:
    """A planar base's import (:mod:`.urdf_planar`), named after the robot."""
    if gravity != "-z":
        raise ModelError("bad_shape", "A planar base moves on flat ground: gravity must be along -z.", "gravity")
    dropped = dropped_elements(root)
    out = import_planar(links, joints, root_name, parameters, wheels, snap)
    robot = root.get("name") or "robot"
    model = out.model | {"name": identifier(robot, set(), "robot"), "title": f"{robot} (from URDF, planar base)",
                         "summary": f"Imported from a URDF: a wheeled base on a planar joint, {len(links)} links."}
    return UrdfImport(model, _inertial_warnings(links, joints, root_name) + out.warnings + dropped_warnings(dropped),
                      out.snapped, dropped, out.planar_base)


def read_urdf(source: Any, parameters: str = "symbolic", gravity: str = "-z", snap: bool = True,
              wheels: str | None = None) -> UrdfImport:
    """A tree model (the contract's ``links`` form), its warnings, the snapped angles and the
    elements not read, from URDF text.

    Raises :class:`~lagrangelab.core.errors.ModelError`: ``bad_urdf`` (``where`` like
    ``robot/joint[2]/axis``; a xacro file, named as such), ``unsupported_joint`` (floating,
    a loop, what a planar base cannot carry), ``too_large``. A planar joint makes the robot a
    floating planar body (:mod:`.urdf_planar`; ``wheels``: ``"free"``, the default, or
    ``"no_slip"``); ``wheels`` on a robot without one is ``bad_shape``.
    """
    if parameters not in ("symbolic", "numeric"):
        raise ModelError("bad_shape", "'parameters' must be 'symbolic' or 'numeric'.", "parameters")
    root = _parse(source)
    links, joints, root_name = _read(root)
    if any(j.type == "planar" for j in joints):
        return _planar(root, links, joints, root_name, parameters, gravity, snap, wheels or "free")
    if wheels is not None:
        raise ModelError("bad_shape", "'wheels' applies to a URDF whose base moves on a planar joint; this one has none.", "wheels")
    dropped = dropped_elements(root)
    warnings = _inertial_warnings(links, joints, root_name)
    _fixed_notes(joints, warnings)
    all_joints = {j.name: j for j in joints}
    joints = _merge_fixed(links, joints, warnings)
    if not joints:
        raise _bad("The URDF has no movable joint: there is nothing to derive.", "robot")
    taken: set[str] = {"g", "t"}
    coords = [identifier(j.name, taken, "q") for j in joints]
    P = Params(parameters == "symbolic", taken, literal=not snap)
    names_taken: set[str] = set()
    ident = {name: identifier(name, names_taken, "link") for name in links}
    by_child = {j.child: (j, c) for j, c in zip(joints, coords)}
    out_links: list[dict[str, Any]] = [{"name": ident[root_name]}]
    if links[root_name].visuals:
        out_links[0]["visual"] = links[root_name].visuals
    snapped: list[dict[str, Any]] = []
    for name, lk in links.items():
        if name == root_name:
            continue
        j, coord = by_child[name]
        joint = {
            "type": j.type, "coordinate": coord, "axis": [number(a, literal=not snap) for a in j.axis],
            "origin": {"xyz": [P(x, f"{coord}_{a}") for x, a in zip(j.xyz, "xyz")], "rpy": _rpy_text(j, snap, snapped, warnings)},
        }
        if j.limit:
            joint["limit"] = j.limit
        item: dict[str, Any] = {"name": ident[name], "parent": ident[j.parent], "joint": joint}
        inertial = _inertial_json(lk, j.name, ident[name], P, warnings)
        if inertial is not None:
            item["inertial"] = inertial
        if lk.visuals:
            item["visual"] = lk.visuals
        out_links.append(item)
    robot = root.get("name") or "robot"
    g = {"-z": ["0", "0", "-g"], "-y": ["0", "-g", "0"]}[gravity]
    model = {
        "name": identifier(robot, set(), "robot"), "title": f"{robot} (from URDF)",
        "summary": f"Imported from a URDF: {len(coords)} joints, {len(out_links)} links.",
        "coordinates": coords, "parameters": {}, "links": out_links, "gravity": g,
    }
    constraints = _mimic_constraints(joints, coords, all_joints, taken, warnings)
    _limit_note(joints, warnings)
    dissipation = _dissipation(joints, coords, P, warnings)
    model["parameters"] = P.values | {"g": 9.81}
    if constraints:
        model["constraints"] = constraints
    if dissipation is not None:
        model["dissipation"] = dissipation
    return UrdfImport(model, warnings + dropped_warnings(dropped), snapped, dropped)


def import_urdf(source: Any, parameters: str = "symbolic", gravity: str = "-z", snap: bool = True,
                wheels: str | None = None) -> tuple[dict[str, Any], list[str]]:
    """The model and the warnings of :func:`read_urdf`."""
    out = read_urdf(source, parameters, gravity, snap, wheels)
    return out.model, out.warnings
