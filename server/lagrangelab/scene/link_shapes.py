"""What each link of a kinematic tree looks like: its visual geometry, or a box standing in.

A URDF ``<visual>`` places a box, cylinder or sphere in the link frame by its ``origin``
(xyz, then rpy: R = R_z(yaw) R_y(pitch) R_x(roll)), so the shape's pose in the inertial frame is

.. math:: {}^0T_{\\mathrm{shape}}(q) = {}^0T_{\\mathrm{link}}(q)\\; T(\\mathrm{xyz}, \\mathrm{rpy})

(the scene draws the shape as a child node of the link's frame, posed once by the origin). A box
is centred with its ``size`` along the local axes; a cylinder is centred on its local z axis
(``radius``, ``length``), as viser's cylinder is; a sphere has its ``radius``.

Meshes are never loaded (nothing a URDF names is opened). A link with no box, cylinder or sphere
gets one stand-in box (:func:`stand_in_box`) from its origin to its child joints and its centre of
mass, so every link of every imported robot is drawn. Pure numpy; the drawing is in
:mod:`lagrangelab.scene.tree_scene`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Shape", "pose_matrix", "visual_shapes", "stand_in_box", "link_shapes"]


@dataclass(frozen=True)
class Shape:
    """One drawable shape of a link: ``kind`` is ``box`` (``size`` = x, y, z extents),
    ``cylinder`` (``size`` = radius, length; axis local z) or ``sphere`` (``size`` = radius,);
    ``origin`` is its 4×4 pose in the link frame (metres); ``stand_in`` marks the box drawn for
    a link without visual geometry."""

    link: str
    kind: str
    size: tuple[float, ...]
    origin: np.ndarray
    stand_in: bool = False


def pose_matrix(xyz: Any, rpy: Any) -> np.ndarray:
    """T(xyz, rpy) = [R_z(y) R_y(p) R_x(r), xyz; 0, 1], URDF's origin as a 4×4 matrix.

    >>> T = pose_matrix([1, 2, 3], [0, 0, math.pi / 2])
    >>> np.round(T[:3, 0], 6).tolist(), T[:3, 3].tolist()
    ([0.0, 1.0, 0.0], [1.0, 2.0, 3.0])
    """
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp_, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    Ry = np.array([[cp, 0.0, sp_], [0.0, 1.0, 0.0], [-sp_, 0.0, cp]])
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = Rz @ Ry @ Rx
    T[:3, 3] = [float(v) for v in xyz]
    return T


def visual_shapes(link: str, visuals: Any) -> list[Shape]:
    """The boxes, cylinders and spheres of a link's ``visual`` list (meshes are skipped: their
    files are never opened). The model loader has checked that sizes and origins are numbers."""
    out = []
    for v in visuals or []:
        origin = v.get("origin") or {}
        T = pose_matrix(origin.get("xyz", (0, 0, 0)), origin.get("rpy", (0, 0, 0)))
        kind = v.get("type")
        if kind == "box" and len(v.get("size", ())) == 3:
            size: tuple[float, ...] = tuple(abs(float(s)) for s in v["size"])
        elif kind == "cylinder":
            size = (abs(float(v.get("radius", 0.0))), abs(float(v.get("length", 0.0))))
        elif kind == "sphere":
            size = (abs(float(v.get("radius", 0.0))),)
        else:
            continue
        if max(size, default=0.0) > 0.0:
            out.append(Shape(link, kind, size, T))
    return out


def stand_in_box(link: str, points: list[np.ndarray], leaf_centre: np.ndarray | None = None) -> Shape:
    """One box for a link without visual geometry, in its own frame.

    The box spans the link origin and ``points`` (its child joints' origins and its centre of
    mass, in the link frame). A link without children reaches to twice its centre of mass
    ``leaf_centre`` (a uniform bar from the joint has its centre at the middle). The box's long
    axis points at the farthest point, so a link from one joint to the next is a bar along it,
    with a thickness of 15 % of its length (2 to 6 cm); a link of no extent is a 5 cm cube.

    >>> box = stand_in_box("arm", [np.array([0.4, 0.0, 0.0])])
    >>> box.size, box.origin[:3, 3].round(6).tolist()
    ((0.06, 0.06, 0.4), [0.2, 0.0, 0.0])
    """
    pts = [np.asarray(p, dtype=float) for p in points]
    if leaf_centre is not None:
        pts.append(2.0 * np.asarray(leaf_centre, dtype=float))
    pts = [p for p in pts if float(np.linalg.norm(p)) > 1e-6]
    if not pts:
        return Shape(link, "box", (0.05, 0.05, 0.05), np.eye(4), stand_in=True)
    far = max(pts, key=lambda p: float(np.linalg.norm(p)))
    length = float(np.linalg.norm(far))
    width = min(0.06, max(0.02, 0.15 * length))
    R = _frame_along(far / length)
    local = np.array([R.T @ p for p in [np.zeros(3), *pts]])  # the points in the box's axes
    lo, hi = local.min(axis=0), local.max(axis=0)
    lo[:2] -= width / 2
    hi[:2] += width / 2
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = R @ ((lo + hi) / 2)
    size = tuple(round(float(s), 12) for s in hi - lo)
    return Shape(link, "box", size, T, stand_in=True)


def _frame_along(d: np.ndarray) -> np.ndarray:
    """A rotation whose third column is the unit vector d (the other two complete a right-handed
    frame)."""
    z = d / np.linalg.norm(d)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = helper - (helper @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def link_shapes(links_data: list[dict[str, Any]], children: dict[str, list[np.ndarray]],
                centres: dict[str, np.ndarray]) -> dict[str, list[Shape]]:
    """Every link's shapes: its visual boxes, cylinders and spheres, or one stand-in box.

    ``links_data`` is the model's ``links`` (their ``visual`` lists); ``children`` and
    ``centres`` are each link's child-joint origins and centre of mass in its own frame
    (:meth:`lagrangelab.scene.link_poses.LinkPoses.local_offsets`).
    """
    out = {}
    for raw in links_data:
        name = raw["name"]
        shapes = visual_shapes(name, raw.get("visual"))
        if not shapes:
            kids = children.get(name, [])
            c = centres.get(name)
            if kids:
                shapes = [stand_in_box(name, kids + ([c] if c is not None else []))]
            else:
                shapes = [stand_in_box(name, [], leaf_centre=c)]
        out[name] = shapes
    return out
