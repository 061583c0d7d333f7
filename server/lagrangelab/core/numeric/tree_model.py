"""A tree model as the arrays of :mod:`.tree_kernels`, when its structure allows the recursive path.

A model qualifies by its structure alone (:func:`tree_arrays`): its bodies are a kinematic tree
(``links``: revolute, prismatic and fixed joints), its equations are in its coordinates
(no speeds), its constraints (if any) are holonomic with constant rows, c(q) = A q + c₀ with A
and c₀ numbers at the parameter values (a URDF's mimic joint, q_b − k q_a − c = 0: the
structure decides, never a name), its inputs act directly (τ = u, one per coordinate), it has no
potential, kinetic energy, forces or torques of its own beyond the links' inertia and a constant
gravity, and its dissipation is D = ½ q̇ᵀ B q̇ with a constant B (a URDF's joint damping). Then

.. math:: M(q)\\,\\ddot q + C(q, \\dot q)\\,\\dot q + g(q) + B\\dot q = u + A^\\top\\lambda

is what the derivation's equations say, and the articulated-body algorithm computes q̈ from the
tree directly (with constraints, ABA, one solve with its articulated inertias per row and the KKT system of :mod:`.tree_loops`). The links' entries must be numbers (a URDF imported with numeric parameters;
gravity and the damping may be parameters): a model whose links carry named parameters keeps the
symbolic path. The tree is evaluated with the same exact rotations the derivation composed
(:func:`.tree.rpy_matrix`), then in floats. Fixed joints are merged: a link fixed to a moving
body adds its spatial inertia to that body's; one fixed to the root adds a constant to V.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.model.tree import Link, rpy_matrix
from lagrangelab.core.numeric.compiled import NumericModel

__all__ = ["TreeArrays", "tree_arrays", "why_not_tree", "build_tree"]

JOINT_CODES = {"revolute": 1, "prismatic": 2}


@dataclass(frozen=True, eq=False)
class TreeArrays:
    """The moving bodies parents first: ``parent`` (−1: the world), joint type (1 revolute,
    2 prismatic), unit ``axis`` in the body frame, the fixed placement (``Rfix``, ``pfix``) of the
    body frame at q = 0 in its parent body's frame, the 6×6 spatial ``inertia`` about the body
    origin, ``mass`` and centre ``com`` (body frame), the coordinate index ``qidx``; ``gravity``
    (inertial frame), the damping matrix B, the constant potential of links fixed to the world and
    the constant rows of the constraints (``crow``: A, ``c0``: c₀ of c(q) = A q + c₀ = 0)."""

    parent: np.ndarray
    jtype: np.ndarray
    axis: np.ndarray
    Rfix: np.ndarray
    pfix: np.ndarray
    inertia: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    gravity: np.ndarray
    qidx: np.ndarray
    damping: np.ndarray
    v_fixed: float
    #: the constraints c(q) = A q + c₀ = 0: A (m×n, m = 0 without) and c₀ (m)
    crow: np.ndarray
    c0: np.ndarray

    @property
    def n(self) -> int:
        return int(self.parent.shape[0])

    def dynamics(self) -> tuple:
        """The arguments the kernels' dynamics take first: parent … inertia, gravity, qidx."""
        return (self.parent, self.jtype, self.axis, self.Rfix, self.pfix, self.inertia, self.gravity, self.qidx)

    def constraints(self, stab: float) -> tuple:
        """A, c₀, 2ω, ω² (what the loops take after the damping) for Baumgarte's ω ``stab``."""
        return (self.crow, self.c0, 2.0 * stab, stab * stab)

    def kinematics(self) -> tuple:
        """parent … inertia, mass, com, gravity, qidx (what :func:`.tree_kernels.energies` takes)."""
        return (self.parent, self.jtype, self.axis, self.Rfix, self.pfix, self.inertia, self.mass, self.com, self.gravity, self.qidx)


def why_not_tree(num: NumericModel) -> str | None:
    """Why ``num`` cannot take the recursive path (None: it can), from its structure."""
    form, model = num.form, num.derivation.model
    if model.tree is None:
        return "its bodies are not a kinematic tree"
    reasons = [
        (form.rates is not None, "it is integrated in speeds"),
        (bool(model.constraints) and _cached_rows(num) is None, "it has constraints whose rows are not constant (only c(q) = A q + c₀ is served)"),
        (model.kinetic_energy is not None, "it gives its own kinetic energy"),
        (model.potential != 0, "it has a potential beyond gravity"),
        (bool(model.forces) or bool(model.torques), "it has applied forces or torques"),
        (not num.derivation.inputs_direct or len(form.inputs) != num.n, "its inputs are not one torque per coordinate"),
    ]
    for cond, why in reasons:
        if cond:
            return why
    if num.core.once(num.core.sources, ("tree-symbolic",), lambda: _link_parameters(model)):
        return "its links' numbers are parameters (the symbolic path keeps them)"
    if _cached_damping(num) is None:
        return "its dissipation is not ½ q̇ᵀ B q̇ with a constant B"
    return None


def tree_arrays(num: NumericModel) -> TreeArrays | None:
    """The tree of ``num`` at its parameter values, or None when the structure does not allow
    the recursive path (:func:`why_not_tree`). Built once per core and parameter values."""
    if num.derivation.model.tree is None:
        return None

    def build() -> TreeArrays | bool:
        return (why_not_tree(num) is None and build_tree(num.derivation.model, num.params, _cached_damping(num))) or False

    return num.core.once(num.core.sources, ("tree-arrays", num.pvals), build) or None


def _link_parameters(model: Any) -> bool:
    """Whether a link's joint or inertial entries use a parameter (gravity and damping may)."""
    params = set(model.parameters)
    for link in model.tree:
        parts = [link.mass, link.com, link.com_rpy, link.inertia]
        if link.joint is not None:
            parts += [link.joint.xyz, link.joint.rpy, link.joint.axis]
        if any(p is not None and sp.sympify(p).free_symbols & params for p in parts):
            return True
    return False


def _values(params: dict[sp.Symbol, float]) -> dict[sp.Symbol, sp.Expr]:
    return {p: sp.Float(v, 17) for p, v in params.items()}


def _number(expr: sp.Expr, subs: dict) -> float | None:
    value = sp.sympify(expr).xreplace(subs)
    return float(value) if value.is_number and value.is_real is not False else None


def _matrix(m: sp.Matrix, subs: dict) -> np.ndarray | None:
    out = np.empty(m.shape)
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            x = _number(m[i, j], subs)
            if x is None:
                return None
            out[i, j] = x
    return out


def _cached_rows(num: NumericModel) -> tuple[np.ndarray, np.ndarray] | None:
    hit = num.core.once(num.core.sources, ("tree-rows", num.pvals), lambda: _constant_rows(num.derivation.model, num.params))
    return hit if hit is not False else None


def _constant_rows(model: Any, params: dict[sp.Symbol, float]) -> tuple[np.ndarray, np.ndarray] | bool:
    """(A, c₀) of constraints c_k(q) = A_k q + c₀_k, every one holonomic, a function of the
    coordinates and parameters alone with numbers for ∂c_k/∂q and c_k(0) at the parameter values
    (then c_k is affine in q); False for any other constraint (a Pfaffian row, a row of q)."""
    subs, q = _values(params), list(model.q)
    rows, c0 = [], []
    for c in model.constraints:
        if c.kind != "holonomic":
            return False
        expr = sp.sympify(c.expr).xreplace(subs)
        if not expr.free_symbols <= set(q):
            return False
        row = [_number(sp.diff(expr, s), {}) for s in q]
        at0 = _number(expr.xreplace({s: 0 for s in q}), {})
        if at0 is None or any(x is None for x in row):
            return False
        rows.append(row)
        c0.append(at0)
    return np.array(rows, dtype=float).reshape(len(rows), len(q)), np.array(c0, dtype=float)


def _cached_damping(num: NumericModel) -> np.ndarray | None:
    hit = num.core.once(num.core.sources, ("tree-damping", num.pvals), lambda: _damping(num.derivation.model, num.params))
    return hit if hit is not False else None


def _damping(model: Any, params: dict[sp.Symbol, float]) -> np.ndarray | bool:
    """B of D = ½ q̇ᵀ B q̇ (constant at the parameter values), or False for any other D: read off
    D as a polynomial in the rates, every term of degree 2 with a number for its coefficient."""
    qd = list(model.qd)
    n = len(qd)
    D = sp.expand(sp.sympify(model.dissipation).xreplace(_values(params)))
    B = np.zeros((n, n))
    if D == 0:
        return B
    try:
        terms = sp.Poly(D, *qd).terms()
    except sp.PolynomialError:
        return False
    for powers, coeff in terms:
        if sum(powers) != 2 or not coeff.is_number or coeff.is_real is False:
            return False
        i, j = [k for k, p in enumerate(powers) for _ in range(p)]
        if i == j:
            B[i, i] = 2.0 * float(coeff)
        else:
            B[i, j] = B[j, i] = float(coeff)
    return B


def _link_inertia(link: Link, subs: dict) -> tuple[float, np.ndarray, np.ndarray] | None:
    """(m, c, I_c) of a link in its own frame (I_c about the centre, link axes), or None."""
    mass = link.mass
    if mass is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    m = _number(mass, subs)
    c = _matrix(link.com, subs)
    Rc = _matrix(rpy_matrix(link.com_rpy), subs)
    inertia = link.inertia
    Ib = np.zeros((3, 3)) if inertia is None else _matrix(inertia, subs)
    if m is None or c is None or Rc is None or Ib is None:
        return None
    return m, c.reshape(3), Rc @ Ib @ Rc.T


def _spatial(m: float, c: np.ndarray, Ic: np.ndarray) -> np.ndarray:
    """[[I_c + m [c]ₓ[c]ₓᵀ, m [c]ₓ], [m [c]ₓᵀ, m 1]] about the frame's origin."""
    cx = np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])
    out = np.zeros((6, 6))
    out[:3, :3] = Ic + m * cx @ cx.T
    out[:3, 3:] = m * cx
    out[3:, :3] = m * cx.T
    out[3:, 3:] = m * np.eye(3)
    return out


def build_tree(model: Any, params: dict[sp.Symbol, float], damping: np.ndarray | None = None) -> TreeArrays | None:
    """The arrays of a tree ``model`` (its ``tree`` of links) at the parameter values ``params``
    (``damping``: B, when known already); None when an entry is not a number there or D is not
    ½ q̇ᵀ B q̇ or a constraint's rows are not constant."""
    subs = _values(params)
    B = _damping(model, params) if damping is None else damping
    constraint_rows = _constant_rows(model, params)
    if B is False or isinstance(constraint_rows, bool):
        return None
    g = np.zeros(3) if model.gravity is None else _matrix(model.gravity, subs)
    if g is None:
        return None
    g = g.reshape(3)
    coord = {s: i for i, s in enumerate(model.q)}
    # each link's body (index into the moving bodies, −1: the world) and its pose in that body
    where: dict[str, tuple[int, np.ndarray, np.ndarray]] = {}
    rows: list[dict] = []
    v_fixed = 0.0
    moments: dict[int, tuple[float, np.ndarray]] = {}
    for link in model.tree:
        if link.parent is None:
            where[link.name] = (-1, np.eye(3), np.zeros(3))
        else:
            body, Rb, pb = where[link.parent]
            j = link.joint
            Rrpy, xyz = _matrix(rpy_matrix(j.rpy), subs), _matrix(j.xyz, subs)
            if Rrpy is None or xyz is None:
                return None
            R, p = Rb @ Rrpy, pb + Rb @ xyz.reshape(3)
            if j.type == "fixed":
                where[link.name] = (body, R, p)
            else:
                axis = _matrix(j.axis, subs)
                if axis is None or not np.isfinite(axis).all() or j.coordinate not in coord:
                    return None
                rows.append({"parent": body, "jtype": JOINT_CODES[j.type], "axis": axis.reshape(3), "Rfix": R, "pfix": p,
                             "qidx": coord[j.coordinate], "inertia": np.zeros((6, 6))})
                where[link.name] = (len(rows) - 1, np.eye(3), np.zeros(3))
        inert = _link_inertia(link, subs)
        if inert is None:
            return None
        m, c, Ic = inert
        body, R, p = where[link.name]
        cb = p + R @ c
        if body < 0:
            v_fixed -= m * float(g @ cb)
        else:
            rows[body]["inertia"] = rows[body]["inertia"] + _spatial(m, cb, R @ Ic @ R.T)
            mm, first = moments.get(body, (0.0, np.zeros(3)))
            moments[body] = (mm + m, first + m * cb)
    mass = np.array([moments.get(i, (0.0, np.zeros(3)))[0] for i in range(len(rows))])
    com = np.array([moments[i][1] / moments[i][0] if moments.get(i, (0.0,))[0] > 0 else np.zeros(3) for i in range(len(rows))])

    def stack(name: str, dtype: type = float) -> np.ndarray:
        return np.ascontiguousarray(np.array([r[name] for r in rows], dtype=dtype))

    return TreeArrays(stack("parent", np.int64), stack("jtype", np.int64), stack("axis"), stack("Rfix"), stack("pfix"),
                      stack("inertia"), np.ascontiguousarray(mass, dtype=float), np.ascontiguousarray(com.reshape(-1, 3), dtype=float),
                      np.ascontiguousarray(g.reshape(3), dtype=float), stack("qidx", np.int64),
                      np.ascontiguousarray(B, dtype=float), float(v_fixed), np.ascontiguousarray(constraint_rows[0]),
                      np.ascontiguousarray(constraint_rows[1]))

