"""Published-style URDF arms for the tests and benches: what the vendors' files look like (written
here from scratch, no published file copied). Joint origins with four-digit lengths (0.3105),
quarter turns rounded to four or five digits (``rpy="-3.1416 0 0"``, ``1.5708``, ``1.57079``),
joint axes along ±z after those rounded turns, full inertia tensors with six or seven significant
digits (off-diagonal terms included) and centres of mass off every axis, a fixed flange and tool
at the tip — the features that make the derivation of such arms slow (non-round exact constants
whose rational rotations grow to hundreds of digits)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: rounded quarter turns as published files write them
_TURNS = ("0", "1.5708", "-1.5708", "3.1416", "-3.1416", "1.57079", "-1.570796")


def _sig(x: float, digits: int) -> str:
    return f"{float(f'{x:.{digits}g}'):.{digits}g}"


def _inertia(rng: np.random.Generator) -> str:
    """A physically valid tensor (principal moments meeting the triangle inequality, turned by a
    random rotation, so off-diagonal terms appear) written to 6 or 7 significant digits."""
    a, b = rng.uniform(0.002, 0.02, 2)
    c = rng.uniform(abs(a - b) + 1e-4, a + b - 1e-4)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    I = Q @ np.diag([a, b, c]) @ Q.T
    d = int(rng.integers(6, 8))
    return (f'<inertia ixx="{_sig(I[0, 0], d)}" ixy="{_sig(I[0, 1], d)}" ixz="{_sig(I[0, 2], d)}" '
            f'iyy="{_sig(I[1, 1], d)}" iyz="{_sig(I[1, 2], d)}" izz="{_sig(I[2, 2], d)}"/>')


def _rpy(rng: np.random.Generator) -> str:
    """Roll and pitch among the rounded quarter turns (at most one non-zero, as arms are drawn),
    yaw zero or a rounded quarter turn."""
    r = ["0", "0", "0"]
    r[int(rng.integers(2))] = _TURNS[int(rng.integers(len(_TURNS)))]
    if rng.random() < 0.3:
        r[2] = _TURNS[int(rng.integers(len(_TURNS)))]
    return " ".join(r)


def published_arm(seed: int = 0, n: int = 7, prismatic: int | None = None, tool: bool = True, fingers: bool = False) -> str:
    """A serial arm of ``n`` joints in the published style (revolute about ±z of each joint frame,
    joint ``prismatic`` sliding), a fixed flange link and a tool link at the tip when ``tool``;
    with ``fingers`` two light fingers sliding on the tool (gripper style: both prismatic, in
    opposite directions, the second a ``<mimic>`` of the first), two leaves of the tree."""
    rng = np.random.default_rng(seed)
    lines = ['<?xml version="1.0"?>', f'<robot name="published_{seed}">',
             '<link name="base_link"><inertial><origin xyz="-0.000648 -0.000166 0.084487"/>'
             f'<mass value="1.697353"/>{_inertia(rng)}</inertial></link>']
    parent = "base_link"
    for k in range(n):
        link = f"link_{k + 1}"
        com = " ".join(f"{x:.6f}" for x in rng.uniform(-0.08, 0.08, 3))
        lines.append(f'<link name="{link}"><inertial><origin xyz="{com}" rpy="0 0 0"/>'
                     f'<mass value="{rng.uniform(0.4, 2.5):.6f}"/>{_inertia(rng)}</inertial></link>')
        xyz = [0.0, 0.0, 0.0]
        xyz[int(rng.integers(3))] = round(float(rng.uniform(-0.35, 0.35)), 4)
        if rng.random() < 0.5:
            xyz[int(rng.integers(3))] = round(float(rng.uniform(-0.02, 0.02)), 4)
        kind = "prismatic" if k == prismatic else "revolute"
        sign = "-1" if rng.random() < 0.3 else "1"
        lines.append(f'<joint name="joint_{k + 1}" type="{kind}"><parent link="{parent}"/><child link="{link}"/>'
                     f'<origin xyz="{" ".join(f"{x:g}" for x in xyz)}" rpy="{_rpy(rng) if k else "0 0 0"}"/>'
                     f'<axis xyz="0 0 {sign}"/><limit lower="-2.9" upper="2.9" effort="39" velocity="1.39"/>'
                     '<dynamics damping="0.1"/></joint>')
        parent = link
    if tool:
        lines.append('<link name="flange"/>')
        lines.append(f'<joint name="flange_joint" type="fixed"><parent link="{parent}"/><child link="flange"/>'
                     '<origin xyz="0 0 0.107" rpy="0 0 -0.785398"/></joint>')
        lines.append('<link name="tool"><inertial><origin xyz="0.0 0.0 0.0585" rpy="0 0 0"/>'
                     f'<mass value="0.73"/>{_inertia(rng)}</inertial></link>')
        lines.append('<joint name="tool_joint" type="fixed"><parent link="flange"/><child link="tool"/>'
                     '<origin xyz="0 0 0" rpy="0 0 0"/></joint>')
    if fingers:
        lines += _fingers(rng, "tool" if tool else parent)
    lines.append("</robot>")
    return "\n".join(lines)


def _fingers(rng: np.random.Generator, parent: str) -> list[str]:
    """Two finger links on ``parent``, sliding along ±y from a common origin (the second joint
    mimics the first), each with a small off-axis inertial."""
    lines = []
    for k, (axis, mimic) in enumerate((("0 1 0", ""), ("0 -1 0", '<mimic joint="finger_joint1"/>'))):
        link = ("left", "right")[k] + "_finger"
        com = " ".join(f"{x:.6f}" for x in rng.uniform(-0.02, 0.02, 3))
        lines.append(f'<link name="{link}"><inertial><origin xyz="{com}" rpy="0 0 0"/>'
                     f'<mass value="{rng.uniform(0.01, 0.05):.6f}"/>{_inertia(rng)}</inertial></link>')
        lines.append(f'<joint name="finger_joint{k + 1}" type="prismatic"><parent link="{parent}"/><child link="{link}"/>'
                     f'<origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="{axis}"/>'
                     f'<limit lower="0.0" upper="0.04" effort="100" velocity="0.2"/>{mimic}</joint>')
    return lines


def written_back(text: str) -> str:
    """``text`` with every rounded quarter turn written as the multiple of pi/2 the importer snaps
    it to (full double precision): the file as the importer read it, for pinocchio."""
    for t in sorted(set(_TURNS) - {"0"}, key=len, reverse=True):
        exact = repr(round(float(t) / (np.pi / 2)) * (np.pi / 2))
        text = text.replace(f'"{t} ', f'"{exact} ').replace(f' {t} ', f' {exact} ').replace(f' {t}"', f' {exact}"')
    return text


def pinocchio_disagreement(text: str, d, points: int = 5, seed: int = 3) -> tuple[float, float]:
    """The largest relative differences (to the largest entry) of M(q) and h(q, q̇) = C q̇ + g of
    the derivation ``d`` from pinocchio's ``crba`` and ``rnea(q, q̇, 0)`` on ``text`` (read by
    ``pin.buildModelFromXML``, gravity (0, 0, −9.81)) at ``points`` random states (h = C(q, q̇) q̇ + g
    evaluated as written, each entry's terms summed by ``math.fsum``)."""
    import pinocchio as pin
    import sympy as sp

    model = d.model
    values = {s: float(v) for s, v in model.parameters.items()}
    n, q_and_v = model.n, [model.q, model.qd]

    def terms(e: sp.Expr, args: list) -> Any:
        # an entry as the list of its terms, summed by fsum: one lambdified sum of thousands of
        # terms nests too deep for Python's compiler
        return sp.lambdify(args, list(sp.Add.make_args(e.xreplace(values))), "math")

    fM = [[terms(d.mass_matrix[i, j], [model.q]) for j in range(n)] for i in range(n)]
    fC = [[terms(d.coriolis_matrix[i, j], q_and_v) for j in range(n)] for i in range(n)]
    fg = [terms(e, [model.q]) for e in d.gravity_vector]

    def M_at(q):
        return np.array([[math.fsum(f(q)) for f in row] for row in fM])

    def h_at(q, v):
        C = np.array([[math.fsum(f(q, v)) for f in row] for row in fC])
        return C @ v + np.array([math.fsum(f(q)) for f in fg])

    pm = pin.buildModelFromXML(text)
    data = pm.createData()
    rng = np.random.default_rng(seed)
    err_M = err_h = 0.0
    for _ in range(points):
        q, v = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
        Mp = pin.crba(pm, data, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        hp = pin.rnea(pm, data, q, v, np.zeros(n))
        err_M = max(err_M, float(np.abs(M_at(q) - Mp).max() / np.abs(Mp).max()))
        err_h = max(err_h, float(np.abs(h_at(q, v) - hp).max() / np.abs(hp).max()))
    return err_M, err_h
