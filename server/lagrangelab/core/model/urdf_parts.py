"""What the URDF importers share: rigid-body math on the file's numbers and the model's names.

A link's ``inertial`` (mass, centre of mass, inertia about it), poses as 4×4 transforms of a
URDF origin (``xyz``, then ``rpy``: R = R_z(y) R_y(p) R_x(r)), the merge of rigidly joined
bodies by the parallel-axis theorem, I = Σ (R_i I_i R_iᵀ + m_i (|d_i|² E − d_i d_iᵀ)) about the
common centre of mass, and numbers and names as the model's expression text (quarter turns
snapped, identifiers made unique, named parameters in ``symbolic`` mode).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lagrangelab.core.model.expressions import RESERVED_NAMES

__all__ = ["Inertial", "Joint", "Link", "SNAP_TOLERANCE", "SNAP_SILENT", "combine", "identifier", "number", "parallel_axis", "pose",
           "quarter_turn", "rpy_matrix", "rpy_of", "Params", "say_snapped"]

#: angles this close to a multiple of π/2 (rad) are made exact; changes below SNAP_SILENT are not listed
SNAP_TOLERANCE = 1e-4
SNAP_SILENT = 1e-12


@dataclass
class Inertial:
    """A link's ``<inertial>``: mass, centre of mass and the inertia about it (in axes R)."""

    mass: float
    xyz: np.ndarray  # centre of mass in the link frame
    R: np.ndarray  # the inertia's axes in the link frame
    I: np.ndarray  # about the centre of mass, in those axes

    def in_link_axes(self) -> np.ndarray:
        return self.R @ self.I @ self.R.T


@dataclass
class Link:
    """A ``<link>`` as read: its name, inertial, visuals and where it is in the file."""

    name: str
    inertial: Inertial | None
    visuals: list[dict[str, Any]] = field(default_factory=list)
    where: str = ""


@dataclass
class Joint:
    """A ``<joint>`` as read: type (revolute, prismatic, fixed, planar), ends, origin, unit axis."""

    name: str
    type: str
    parent: str
    child: str
    xyz: np.ndarray
    rpy: np.ndarray
    axis: np.ndarray
    limit: dict[str, float] | None
    where: str
    mimic: tuple[str, float, float] | None = None  # (joint, multiplier, offset)
    damping: float = 0.0
    friction: float = 0.0
    via: list[str] = field(default_factory=list)  # fixed joints composed into this origin
    continuous: bool = False  # a URDF continuous joint (a revolute joint without limits)


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def pose(xyz: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rpy_matrix(rpy), xyz
    return T


def rpy_of(R: np.ndarray) -> np.ndarray:
    """roll, pitch, yaw of R = R_z(y) R_y(p) R_x(r)."""
    p = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    if abs(math.cos(p)) > 1e-9:
        return np.array([math.atan2(R[2, 1], R[2, 2]), p, math.atan2(R[1, 0], R[0, 0])])
    return np.array([math.atan2(-R[1, 2], R[1, 1]), p, 0.0])


def parallel_axis(I: np.ndarray, mass: float, d: np.ndarray) -> np.ndarray:
    """The inertia I of a mass m about its centre C, moved to a point P with d = C − P by the
    parallel-axis theorem: I_P = I + m (|d|² E − d dᵀ)."""
    return I + mass * (d @ d * np.eye(3) - np.outer(d, d))


def combine(a: Inertial | None, b: Inertial | None, T: np.ndarray) -> Inertial | None:
    parts = []
    if a is not None:
        parts.append((a.mass, a.xyz, a.in_link_axes()))
    if b is not None:
        R, p = T[:3, :3], T[:3, 3]
        parts.append((b.mass, p + R @ b.xyz, R @ b.in_link_axes() @ R.T))
    if not parts:
        return None
    mass = sum(m for m, _, _ in parts)
    c: np.ndarray = np.asarray(sum(m * x for m, x, _ in parts) / mass) if mass > 0 else parts[0][1]
    I = np.zeros((3, 3))
    for m, x, Ii in parts:
        d = x - c
        I += parallel_axis(Ii, m, d)
    return Inertial(mass, c, np.eye(3), I)


def quarter_turn(x: float) -> tuple[str, float] | None:
    """The exact multiple of π/2 within :data:`SNAP_TOLERANCE` of ``x`` and the change, or None."""
    k = round(x / (math.pi / 2))
    if abs(x - k * math.pi / 2) < SNAP_TOLERANCE:
        return {0: "0", 1: "pi/2", -1: "-pi/2", 2: "pi", -2: "-pi"}.get(k, f"{k}*pi/2"), k * math.pi / 2 - x
    return None


def say_snapped(j: Joint, part: str, a: float, quarter: tuple[str, float], snapped: list[dict[str, Any]],
                warnings: list[str]) -> None:
    """List and say the snap of the joint origin's ``part`` (roll, pitch, yaw) from the file's
    ``a`` to the quarter turn ``quarter`` (its text, the change), when the change is over
    :data:`SNAP_SILENT`."""
    if abs(quarter[1]) <= SNAP_SILENT:
        return
    via = f" (composed with the fixed joint{'s' if len(j.via) > 1 else ''} {', '.join(repr(v) for v in j.via)})" if j.via else ""
    snapped.append({"joint": j.name, "where": f"{j.where}/origin/@rpy", "angle": part, "file": float(a),
                    "model": quarter[0], "change": quarter[1]} | ({"via": list(j.via)} if j.via else {}))
    warnings.append(f"Joint '{j.name}': the {part} {float(a):.12g} of its origin{via} was snapped to {quarter[0]}, "
                    f"a change of {quarter[1]:.3g} rad (import with snap: false to keep the file's number).")


def number(x: float, angle: bool = False, literal: bool = False) -> str:
    """A number as expression text. Snapped: angles near k·π/2 to exact multiples of pi/2,
    values within 1e-12 of 0 or ±1 to them, 12 digits. ``literal``: the shortest text that reads
    back as the same double (a file's "1.5708" stays 1.5708)."""
    if literal:
        return next((str(int(e)) for e in (0.0, 1.0, -1.0) if x == e), repr(float(x)))
    if angle:
        snapped = quarter_turn(x)
        if snapped is not None:
            return snapped[0]
    for exact in (0.0, 1.0, -1.0):
        if abs(x - exact) < 1e-12:
            return repr(exact).replace(".0", "")
    return f"{float(x):.12g}"


def identifier(name: str, taken: set[str], prefix: str) -> str:
    base = re.sub(r"[^A-Za-z0-9_]", "_", name).strip("_") or prefix
    if not base[0].isalpha():
        base = f"{prefix}_{base}"
    base = base[:28].rstrip("_")
    out, k = base, 2
    while out in taken or out in RESERVED_NAMES or out.endswith("_dot") or out.endswith("_ddot"):
        out, k = f"{base}_{k}", k + 1
    taken.add(out)
    return out


class Params:
    """Numbers as they go into the model: literal (numeric mode) or named parameters."""

    def __init__(self, symbolic: bool, taken: set[str], literal: bool = False) -> None:
        self.symbolic, self.taken, self.literal = symbolic, taken, literal
        self.values: dict[str, float] = {}

    def __call__(self, value: float, name: str, angle: bool = False) -> str:
        text = number(value, angle, self.literal)
        if not self.symbolic or text == "0" or angle:  # a 1 kg mass or a 1 m offset is a parameter too
            return text
        pname = identifier(name, self.taken, "p")
        self.values[pname] = float(value)
        return pname


