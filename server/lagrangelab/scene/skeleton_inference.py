"""A drawing skeleton inferred from a model's own structure, for models without a ``scene`` field.

Two structures are read, never a model's name:

- a kinematic tree (``links``): each jointed link's frame origin p_i(q) (the engine's composed
  transforms, ``model.transforms``) is a joint; the link's segment runs from its origin to its
  first child's origin, or for a leaf to its centre of mass (nothing when it has neither);
- bodies given by their centres of mass (a planar chain written by hand): body i *adds* the
  coordinates of r_i(q) that no earlier body uses. The terms of r_i free of them are where the
  body hangs, p_i(q); the rest is its offset. When the added coordinates enter the offset only
  inside sines and cosines the body turns about p_i: p_i is a joint, and the body's segment runs
  from it to the joint of the first later body that hangs on this body's coordinates (else to
  its own centre of mass). A body that adds one coordinate entering outside any sine or cosine
  slides: it is drawn as a box, without a joint; a body that adds several such (a free body)
  gets neither.

So the two-link arm r_1 = l_c1 (cos q1, sin q1), r_2 = l_1 (cos q1, sin q1) + l_c2 (cos(q1+q2),
sin(q1+q2)) gets the joints (0, 0) and l_1 (cos q1, sin q1) and two segments, and a cart-pole
a box for the cart and the pole's joint at the cart.

The skeleton's points are sympy expressions (a ``scene`` field's are model-format strings);
:class:`~lagrangelab.scene.geometry.Kinematics` compiles either.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from lagrangelab.core.model.model import Body, Model

__all__ = ["InferredSkeleton", "infer_skeleton"]


@dataclass
class InferredSkeleton:
    """What :func:`infer_skeleton` found: named points (3 expressions each), segments between
    point or body names, the joints and the bodies drawn as boxes."""

    points: dict[str, tuple[Any, Any, Any]] = field(default_factory=dict)
    links: list[tuple[str, str]] = field(default_factory=list)
    joints: list[str] = field(default_factory=list)
    boxes: list[str] = field(default_factory=list)

    def empty(self) -> bool:
        return not (self.links or self.joints or self.boxes)


def infer_skeleton(model: Model) -> InferredSkeleton | None:
    """The skeleton of ``model`` by its structure (None when nothing is found: the generic drawing)."""
    sk = _tree_skeleton(model) if model.tree and model.transforms else _chain_skeleton(model)
    return None if sk.empty() else sk


def _point_name(taken: set[str], base: str) -> str:
    name, k = f"{base}_joint", 2
    while name in taken:
        name, k = f"{base}_joint{k}", k + 1
    taken.add(name)
    return name


def _xyz(v: Any) -> tuple[Any, Any, Any]:
    return (v[0], v[1], v[2])


def _tree_skeleton(model: Model) -> InferredSkeleton:
    """Joints at the jointed links' origins, a segment per jointed link (to a child or its centre)."""
    assert model.tree is not None and model.transforms is not None
    sk = InferredSkeleton()
    taken = {b.name for b in model.bodies}
    origin: dict[str, str] = {}
    for lk in model.tree:
        if lk.parent is not None:
            origin[lk.name] = _point_name(taken, lk.name)
            sk.points[origin[lk.name]] = _xyz(model.transforms[lk.name].p)
    body_of = {(b.source or {}).get("link", b.name): b.name for b in model.bodies}
    for lk in model.tree:
        if lk.name not in origin or lk.joint is None or lk.joint.type == "fixed":
            continue
        sk.joints.append(origin[lk.name])
        child = next((c.name for c in model.tree if c.parent == lk.name), None)
        end = origin[child] if child is not None else body_of.get(lk.name)
        if end is not None:
            sk.links.append((origin[lk.name], end))
    return sk


def _coordinates(e: sp.Basic, q: set[sp.Symbol]) -> set[sp.Symbol]:
    return set(e.free_symbols) & q


def _turns(offset: list[sp.Expr], added: set[sp.Symbol]) -> bool:
    """Whether the added coordinates enter the offset only inside sines and cosines (a hinge)."""
    outside = [e.replace(lambda f: isinstance(f, (sp.sin, sp.cos)), lambda f: sp.Integer(1)) for e in offset]
    return any(_coordinates(e, added) for e in offset) and not any(_coordinates(e, added) for e in outside)


def _split(body: Body, added: set[sp.Symbol]) -> tuple[list[sp.Expr], list[sp.Expr]]:
    """(p_i, offset): each component of r_i split into the terms free of ``added`` and the rest."""
    base, offset = [], []
    for e in body.com:
        terms = sp.Add.make_args(sp.expand(e))
        base.append(sp.Add(*[t for t in terms if not _coordinates(t, added)]))
        offset.append(sp.Add(*[t for t in terms if _coordinates(t, added)]))
    return base, offset


def _chain_skeleton(model: Model) -> InferredSkeleton:
    """Joints, segments and sliders of bodies given by their centres of mass (see the module)."""
    q = set(model.q)
    sk = InferredSkeleton()
    taken = {b.name for b in model.bodies}
    seen: set[sp.Symbol] = set()
    hinges: list[tuple[Body, set[sp.Symbol], str, list[sp.Expr]]] = []  # body, its coordinates, joint, p_i
    for body in model.bodies:
        used = set().union(*(_coordinates(e, q) for e in body.com))
        added = used - seen
        seen |= used
        if not added:
            continue
        base, offset = _split(body, added)
        if _turns(offset, added):
            name = _point_name(taken, body.name)
            sk.points[name] = (base[0], base[1], base[2])
            sk.joints.append(name)
            hinges.append((body, added, name, base))
        elif len(added) == 1:
            sk.boxes.append(body.name)
    for k, (body, added, joint, _) in enumerate(hinges):
        child = next((j for _, _, j, base in hinges[k + 1:] if any(_coordinates(e, added) for e in base)), None)
        sk.links.append((joint, child if child is not None else body.name))
    return sk
