"""The anchor for spatial arms: a URDF chain's equations of motion by sympy's KanesMethod.

Built from the URDF text on its own (``xml.etree``, no Lagrange Lab code), so that the bench in
``derive.py`` compares two independent readings of the same robot:

* a joint's origin places its frame J in the parent link's frame: ``p = xyz``,
  ``R = R_z(yaw) R_y(pitch) R_x(roll)`` (URDF's fixed-axis roll, pitch, yaw), which is sympy's
  ``orientnew('Body', [yaw, pitch, roll], 'ZYX')`` (intrinsic z-y'-x'');
* a revolute or continuous joint turns the child frame about its axis (given in J) by q:
  ``J.orientnew('Axis', [q, axis])``; a prismatic one slides the child's origin by ``q · axis``;
* ``<inertial>``: mass, centre of mass (xyz in the link frame) and the inertia tensor in axes
  turned by its rpy, R I Rᵀ in the link frame;
* a link on a fixed joint with no children is merged into its parent (masses add, centre of
  mass weighted, inertias by the parallel-axis theorem) as the importer does, so that both
  sides have the same bodies and, with ``parameters="symbolic"``, the same parameters;
* generalized speeds ``u_i = q̇_i`` (kinematic equations ``q̇_i − u_i = 0``), gravity (0, 0, −g).

Numbers become what the importer makes of them: angles within 1e-4 of a multiple of π/2 and
axis components within 1e-9 of 0 or ±1 exact; with ``parameters="symbolic"`` every mass,
inertia entry, centre-of-mass and joint offset other than 0 and ±1 a symbol (defaults in
:attr:`KaneChain.defaults`), otherwise a Float. g is a symbol in both modes, as in the model the
importer writes.
"""

from __future__ import annotations

import math
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np
import sympy as sp
from sympy.physics import mechanics as me

__all__ = ["KaneChain", "kanes_method_urdf"]


@dataclass
class KaneChain:
    """KanesMethod's bare equations M(q) u̇ = F(q, u) of a URDF robot, and what they are in."""

    seconds: float
    mass_matrix: sp.Matrix
    forcing: sp.Matrix
    q: list[sp.Function]
    u: list[sp.Function]
    defaults: dict[sp.Symbol, float] = field(default_factory=dict)


def _floats(text: str | None, default: tuple[float, ...]) -> np.ndarray:
    return np.array([float(v) for v in text.split()] if text else default, dtype=float)


def _origin(el: ET.Element | None) -> tuple[np.ndarray, np.ndarray]:
    o = None if el is None else el.find("origin")
    if o is None:
        return np.zeros(3), np.zeros(3)
    return _floats(o.get("xyz"), (0, 0, 0)), _floats(o.get("rpy"), (0, 0, 0))


def _rot(rpy: np.ndarray) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp_, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp_], [0, 1, 0], [-sp_, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _angle(x: float) -> sp.Expr:
    k = round(x / (math.pi / 2))
    return k * sp.pi / 2 if abs(x - k * math.pi / 2) < 1e-4 else sp.Float(x)


def _unit(x: float) -> sp.Expr:
    for exact in (0, 1, -1):
        if abs(x - exact) < 1e-9:
            return sp.Integer(exact)
    return sp.Float(x)


@dataclass
class _Inertial:
    mass: float
    com: np.ndarray
    inertia: np.ndarray  # about the centre of mass, in link axes


def _inertial(link: ET.Element) -> _Inertial | None:
    ine = link.find("inertial")
    if ine is None:
        return None
    xyz, rpy = _origin(ine)
    it = ine.find("inertia")
    v = {k: float(it.get(k, 0)) if it is not None else 0.0 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    I = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]])
    R = _rot(rpy)
    return _Inertial(float(ine.find("mass").get("value")), xyz, R @ I @ R.T)


def _merge(parent: _Inertial | None, child: _Inertial | None, xyz: np.ndarray, rpy: np.ndarray) -> _Inertial | None:
    """I = Σ (I_i + m_i (|d_i|² E − d_i d_iᵀ)), d_i from the combined centre of mass."""
    R = _rot(rpy)
    parts = [] if parent is None else [(parent.mass, parent.com, parent.inertia)]
    if child is not None:
        parts.append((child.mass, xyz + R @ child.com, R @ child.inertia @ R.T))
    if not parts:
        return None
    m = sum(p[0] for p in parts)
    c = sum(p[0] * p[1] for p in parts) / m
    I = sum(Ii + mi * ((ci - c) @ (ci - c) * np.eye(3) - np.outer(ci - c, ci - c)) for mi, ci, Ii in parts)
    return _Inertial(m, c, I)


class _Numbers:
    """A file's number as the equations see it: 0, ±1 exact; else a named symbol or a Float."""

    def __init__(self, symbolic: bool) -> None:
        self.symbolic = symbolic
        self.defaults: dict[sp.Symbol, float] = {}

    def __call__(self, value: float, name: str) -> sp.Expr:
        for exact in (0, 1, -1):
            if abs(value - exact) < 1e-12:
                return sp.Integer(exact)
        if not self.symbolic:
            return sp.Float(value)
        s = sp.Symbol(name)
        self.defaults[s] = float(value)
        return s


def kanes_method_urdf(text: str, parameters: str = "numeric") -> KaneChain:
    """Parse ``text``, build the chain (frames, points, bodies, gravity) and form KanesMethod's
    equations; ``seconds`` covers all of it, up to reading ``mass_matrix`` and ``forcing``."""
    t0 = time.perf_counter()
    root = ET.fromstring(text)
    links = {el.get("name"): el for el in root.findall("link")}
    inertial = {name: _inertial(el) for name, el in links.items()}
    joints = root.findall("joint")
    has_children = {j.find("parent").get("link") for j in joints}
    for j in joints:  # a fixed leaf (a sensor, a tool) joins its parent's body
        child = j.find("child").get("link")
        if j.get("type") == "fixed" and child not in has_children:
            parent = j.find("parent").get("link")
            inertial[parent] = _merge(inertial[parent], inertial.pop(child), *_origin(j))
    joints = [j for j in joints if j.find("child").get("link") in inertial]
    movable = [j for j in joints if j.get("type") != "fixed"]
    q = me.dynamicsymbols(f"q1:{len(movable) + 1}")
    u = me.dynamicsymbols(f"u1:{len(movable) + 1}")
    num = _Numbers(parameters == "symbolic")
    g = sp.Symbol("g")

    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    frame, origin = {}, {}
    child_links = {j.find("child").get("link") for j in joints}
    (base,) = [name for name in inertial if name not in child_links]
    frame[base], origin[base] = N, O
    bodies, loads = [], []
    k = 0
    by_child = {j.find("child").get("link"): j for j in joints}

    def place(name: str) -> None:
        nonlocal k
        if name in frame:
            return
        j = by_child[name]
        parent = j.find("parent").get("link")
        place(parent)
        F, P = frame[parent], origin[parent]
        xyz, rpy = _origin(j)
        J = F.orientnew(f"J_{name}", "Body", [_angle(rpy[2]), _angle(rpy[1]), _angle(rpy[0])], "ZYX") if np.any(rpy) else F
        Pj = P.locatenew(f"P_{name}", sum((num(x, f"d{a}_{name}") * F_ for x, a, F_ in zip(xyz, "xyz", (F.x, F.y, F.z))), sp.S.Zero * F.x))
        Pj.v2pt_theory(P, N, F)
        kind = j.get("type")
        if kind == "fixed":
            C, Pc = J, Pj
        else:
            ax_el = j.find("axis")
            axis = _floats(ax_el.get("xyz") if ax_el is not None else None, (1, 0, 0))
            axis = axis / np.linalg.norm(axis)
            a = sum((_unit(c) * e for c, e in zip(axis, (J.x, J.y, J.z))), sp.S.Zero * J.x)
            qi, ui = q[k], u[k]
            k += 1
            if kind in ("revolute", "continuous"):
                C, Pc = J.orientnew(f"C_{name}", "Axis", [qi, a]), Pj
                C.set_ang_vel(J, ui * a)
            else:  # prismatic
                C, Pc = J, Pj.locatenew(f"O_{name}", qi * a)
                Pc.set_vel(J, ui * a)
                Pc.v1pt_theory(Pj, N, J)
        frame[name], origin[name] = C, Pc
        ine = inertial[name]
        if ine is None or ine.mass <= 0:
            return
        G = Pc.locatenew(f"G_{name}", sum((num(x, f"c{a}_{name}") * e for x, a, e in zip(ine.com, "xyz", (C.x, C.y, C.z))), sp.S.Zero * C.x))
        G.v2pt_theory(Pc, N, C)
        m = num(ine.mass, f"m_{name}")
        I = ine.inertia
        dyadic = me.inertia(C, *(num(I[i, j_], f"I{a}_{name}") for (i, j_), a in
                                  zip(((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2)), ("xx", "yy", "zz", "xy", "yz", "xz"))))
        bodies.append(me.RigidBody(f"B_{name}", G, C, m, (dyadic, G)))
        loads.append((G, -m * g * N.z))

    for name in inertial:
        place(name)
    KM = me.KanesMethod(N, q_ind=q, u_ind=u, kd_eqs=[qi.diff() - ui for qi, ui in zip(q, u)])
    KM.kanes_equations(bodies, loads)
    M, F = KM.mass_matrix, KM.forcing
    return KaneChain(time.perf_counter() - t0, M, F, q, u, num.defaults)
