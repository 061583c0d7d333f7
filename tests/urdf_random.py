"""Random URDF robots for the tests: serial chains with mixed joint axes, non-zero rpy, full
inertia tensors (random positive definite, off-diagonal terms included), a prismatic joint and
a fixed joint, all numbers drawn from a seeded generator."""

from __future__ import annotations

import numpy as np


def _inertia(rng: np.random.Generator) -> str:
    A = rng.uniform(-0.3, 0.3, (3, 3))
    I = A @ A.T + np.diag(rng.uniform(0.01, 0.05, 3))
    return (f'<inertia ixx="{I[0, 0]:.6f}" ixy="{I[0, 1]:.6f}" ixz="{I[0, 2]:.6f}" '
            f'iyy="{I[1, 1]:.6f}" iyz="{I[1, 2]:.6f}" izz="{I[2, 2]:.6f}"/>')


def _triple(rng: np.random.Generator, lo: float, hi: float) -> str:
    return " ".join(f"{x:.4f}" for x in rng.uniform(lo, hi, 3))


def _quarter_turns(rng: np.random.Generator) -> str:
    return " ".join(repr(float(x)) for x in rng.integers(-2, 3, 3) * (np.pi / 2))


def random_chain(seed: int, n: int = 3, prismatic: int | None = 1, fixed: bool = True, aligned: bool = False) -> str:
    """A serial chain of ``n`` movable joints (joint ``prismatic`` slides, the others turn about
    random axes), with a fixed sensor link at the tip when ``fixed``. ``aligned``: joint axes
    along ±x, ±y, ±z and joint rpy in quarter turns (exact to double precision, so that the snapping to multiples of pi/2 changes nothing), as most
    robot arms are built; otherwise any axis and rpy."""
    rng = np.random.default_rng(seed)
    lines = ['<?xml version="1.0"?>', f'<robot name="random_{seed}">', '<link name="base"/>']
    parent = "base"
    for k in range(n):
        link = f"link{k + 1}"
        lines.append(f'<link name="{link}"><inertial><origin xyz="{_triple(rng, -0.2, 0.2)}" rpy="{_triple(rng, -1, 1)}"/>'
                     f'<mass value="{rng.uniform(0.5, 2.0):.4f}"/>{_inertia(rng)}</inertial></link>')
        kind = "prismatic" if k == prismatic else "revolute"
        axis = np.eye(3)[rng.integers(3)] * rng.choice([-1, 1]) if aligned else rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        rpy = _quarter_turns(rng) if aligned else _triple(rng, -1.2, 1.2)
        lines.append(f'<joint name="j{k + 1}" type="{kind}"><parent link="{parent}"/><child link="{link}"/>'
                     f'<origin xyz="{_triple(rng, -0.3, 0.3)}" rpy="{rpy}"/>'
                     f'<axis xyz="{axis[0]:.5f} {axis[1]:.5f} {axis[2]:.5f}"/>'
                     f'<limit lower="-3" upper="3" effort="10" velocity="5"/></joint>')
        parent = link
    if fixed:
        lines.append(f'<link name="tool"><inertial><origin xyz="0.05 0 0"/><mass value="0.3"/>{_inertia(rng)}</inertial></link>')
        lines.append(f'<joint name="tool_mount" type="fixed"><parent link="{parent}"/><child link="tool"/>'
                     f'<origin xyz="{_triple(rng, -0.1, 0.1)}" rpy="{_triple(rng, -1, 1)}"/></joint>')
    lines.append("</robot>")
    return "\n".join(lines)
