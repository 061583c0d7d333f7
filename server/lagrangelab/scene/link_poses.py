"""The pose of every link of a kinematic tree, ⁰T_i(q), as numbers for drawing.

The derivation composes each link frame from the root (:func:`lagrangelab.core.model.tree.compose`,
kept on the model as ``model.transforms``):

.. math::

    {}^0T_c(q) = {}^0T_p(q)\\; T(\\mathrm{xyz}, \\mathrm{rpy})\\; T_{\\mathrm{joint}}(q_j),
    \\qquad {}^0T_i = \\begin{bmatrix} R_i(q) & p_i(q) \\\\ 0 & 1 \\end{bmatrix}

:class:`LinkPoses` evaluates those R_i and p_i, and each body's centre of mass r_i(q) = p_i + R_i c_i,
through the numeric core's cached functions (``NumericCore.vector_function``): the expressions
are lambdified once per model, whatever the number of tabs, and the parameters are arguments, so
a parameter slider recompiles nothing. One call per frame costs one vectorised function call.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.compiled import NumericModel

__all__ = ["LinkPoses", "PointSet", "TreeJoint"]


@dataclass(frozen=True)
class TreeJoint:
    """A movable joint as the scene needs it: the link it moves, its coordinate's index in q,
    its type, its unit axis in the link frame and its limit (lower, upper) or None."""

    link: str
    index: int
    type: str  # "revolute" or "prismatic"
    axis: tuple[float, float, float]
    limit: tuple[float, float] | None


class LinkPoses:
    """⁰T_i(q) of every link and r_i(q) of every body of a tree model, compiled on the model's
    numeric core (built once per model, shared by every tab and parameter set)."""

    def __init__(self, numeric: NumericModel) -> None:
        m = numeric.derivation.model
        if not m.tree or not m.transforms:
            raise ModelError("bad_shape", "This scene needs a model given as a kinematic tree ('links').", "model.links")
        self.link_names = [lk.name for lk in m.tree]
        #: the parent of each link (None for the root), parents first
        self.parents = {lk.name: lk.parent for lk in m.tree}
        #: (body name, link name) of each body with a mass
        self.bodies = [(b.name, (b.source or {}).get("link", b.name)) for b in m.bodies]
        exprs: list[sp.Expr] = []
        for name in self.link_names:
            T = m.transforms[name]
            exprs += list(T.R) + list(T.p)  # row-major R, then p
        for b in m.bodies:
            exprs += list(b.com)
        core = numeric.core
        self.n = m.n
        self._nv = len(core.form.v)
        self._f = core.vector_function(exprs)  # cached on the core: no lambdify per tab
        self._jointed = [lk for lk in m.tree if lk.joint is not None]
        self._axes_f = core.vector_function([a for lk in self._jointed for a in lk.joint.axis])
        self._index = {str(s): k for k, s in enumerate(m.q)}
        self._limits = _limits(m.data.get("links") or [])

    def _call(self, f: Callable[..., Any], q: np.ndarray, pvals: tuple[float, ...]) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64).reshape(self.n)
        return np.asarray(f(*q, *np.zeros(self._nv), 0.0, *pvals), dtype=np.float64).reshape(-1)

    def evaluate(self, q: np.ndarray, pvals: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(⁰T_i (links, 4, 4), r_i (bodies, 3)) at q for the parameter values ``pvals`` (the
        numeric model's order, ``NumericModel.pvals``); metres, inertial frame."""
        flat = self._call(self._f, q, pvals)
        L = len(self.link_names)
        frames = flat[: 12 * L].reshape(L, 12)
        T = np.zeros((L, 4, 4))
        T[:, :3, :3] = frames[:, :9].reshape(L, 3, 3)
        T[:, :3, 3] = frames[:, 9:]
        T[:, 3, 3] = 1.0
        return T, flat[12 * L:].reshape(len(self.bodies), 3)

    def poses(self, q: np.ndarray, pvals: tuple[float, ...]) -> dict[str, np.ndarray]:
        """⁰T_i(q) by link name."""
        T, _ = self.evaluate(q, pvals)
        return dict(zip(self.link_names, T))

    def local_offsets(self, pvals: tuple[float, ...]) -> tuple[dict[str, list[np.ndarray]], dict[str, np.ndarray]]:
        """In each link's own frame: the origins of its child joints and its centre of mass.

        A child's origin in its parent's frame is R_pᵀ (p_c − p_p) at q = 0 (the joint's ``xyz``,
        a prismatic joint not slid); a centre of mass is c_i = R_iᵀ (r_i − p_i) at any q. Both
        come from the compiled poses, so they follow the parameter values.
        """
        T, coms = self.evaluate(np.zeros(self.n), pvals)
        at = dict(zip(self.link_names, T))
        children: dict[str, list[np.ndarray]] = {name: [] for name in self.link_names}
        for name, parent in self.parents.items():
            if parent is not None:
                Tp, Tc = at[parent], at[name]
                children[parent].append(Tp[:3, :3].T @ (Tc[:3, 3] - Tp[:3, 3]))
        centres = {}
        for (_, link), r in zip(self.bodies, coms):
            Tl = at[link]
            centres[link] = Tl[:3, :3].T @ (r - Tl[:3, 3])
        return children, centres

    def joints(self, pvals: tuple[float, ...]) -> list[TreeJoint]:
        """The movable joints in tree order, their axes evaluated at ``pvals``."""
        axes = self._call(self._axes_f, np.zeros(self.n), pvals).reshape(-1, 3)
        out = []
        for lk, a in zip(self._jointed, axes):
            if lk.joint.coordinate is not None:
                index = self._index[str(lk.joint.coordinate)]
                out.append(TreeJoint(lk.name, index, lk.joint.type, (float(a[0]), float(a[1]), float(a[2])),
                                     self._limits.get(lk.name)))
        return out


class PointSet:
    """Named points p_k(q) as numbers for drawing (a skeleton's joints and link ends: sympy
    expressions of q and the parameters), compiled on the numeric core like the link poses:
    lambdified once per model, one vectorised call per frame."""

    def __init__(self, numeric: NumericModel, rows: dict[str, list[Any]]) -> None:
        self.names = list(rows)
        self.n = numeric.derivation.model.n
        self._nv = len(numeric.core.form.v)
        exprs = [sp.sympify(e) for name in self.names for e in rows[name]]
        self._f = numeric.core.vector_function(exprs) if exprs else None

    def evaluate(self, q: np.ndarray, pvals: tuple[float, ...]) -> dict[str, np.ndarray]:
        """Each point at q for the parameter values ``pvals`` (``NumericModel.pvals``), metres."""
        if self._f is None:
            return {}
        q = np.asarray(q, dtype=np.float64).reshape(self.n)
        flat = np.asarray(self._f(*q, *np.zeros(self._nv), 0.0, *pvals), dtype=np.float64)
        return dict(zip(self.names, flat.reshape(len(self.names), 3)))


def _limits(links_data: list) -> dict[str, tuple[float, float]]:
    """(lower, upper) of each link's joint that declares both (the model's ``joint.limit``)."""
    out = {}
    for raw in links_data:
        limit = (raw.get("joint") or {}).get("limit") if isinstance(raw, dict) else None
        if isinstance(limit, dict) and "lower" in limit and "upper" in limit and limit["lower"] < limit["upper"]:
            out[raw["name"]] = (float(limit["lower"]), float(limit["upper"]))
    return out
