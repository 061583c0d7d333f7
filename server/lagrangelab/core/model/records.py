"""The records of a validated model: its bodies, external forces and torques, constraints,
generalized speeds, the :class:`Model` itself, and the size limits a model is read under.

:func:`~lagrangelab.core.model.model.load_model` builds them from JSON (the section readers are in
:mod:`.readers`); :mod:`.physical` holds the numeric checks (positive masses, symmetric inertias).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.expressions import latex_name
from lagrangelab.core.model.limits import DEFAULT_MODEL_LIMITS, ModelLimits
from lagrangelab.core.model.physical import check_physical

__all__ = ["Body", "Force", "Torque", "Constraint", "Speeds", "Model", "ModelLimits", "DEFAULT_MODEL_LIMITS"]




@dataclass
class Body:
    """One rigid body (or point mass when it has no inertia).

    ``rotation`` is the body-to-inertial rotation R(q) (3×3) and ``inertia`` the body-frame
    tensor I_b about the centre of mass (3×3); a planar body stores its angle in ``angle`` and
    R = R_z(angle), I_b = diag(0, 0, I_zz).
    """

    name: str
    mass: sp.Expr
    com: sp.Matrix
    rotation: sp.Matrix | None
    inertia: sp.Matrix | None
    angle: sp.Expr | None = None
    source: dict[str, Any] = field(default_factory=dict)
    #: the body-frame angular velocity ω_b(q, q̇) when the model knows it without
    #: differentiating R (a kinematic tree: from its joint axes); None: from S(ω_b) = Rᵀ Ṙ
    omega: sp.Matrix | None = None

    @property
    def planar(self) -> bool:
        return self.angle is not None


@dataclass
class Force:
    """An external force F (inertial frame) applied at ``point`` (inertial position, of q)."""

    body: str
    point: sp.Matrix
    force: sp.Matrix


@dataclass
class Torque:
    """An external torque T (inertial frame) applied to ``body``."""

    body: str
    torque: sp.Matrix


@dataclass
class Constraint:
    """A holonomic constraint h(q) = 0, or a Pfaffian one a(q)·q̇ = 0 (one row of A(q))."""

    kind: str  # "holonomic" or "pfaffian"
    expr: sp.Expr | None = None  # h(q) for holonomic
    row: sp.Matrix | None = None  # a(q), 1×n, for pfaffian
    name: str = ""


@dataclass
class Speeds:
    """Generalized speeds ν with q̇ = P(q) ν, and the generalized forces w dual to them.

    ``map`` is P(q) (n×n, invertible where the model is used). The forces w have the virtual
    power wᵀ ν = τᵀ q̇, so w = Pᵀ τ. A name in ``inputs`` may be one of the model's own inputs
    only when it is the same force: column k of P is then the unit vector of that input's
    coordinate (the mobile robot's M_z, about the heading ψ, in both lists).
    """

    nu: list[sp.Symbol]
    nu_dot: list[sp.Symbol]
    map: sp.Matrix
    inputs: list[sp.Symbol]


@dataclass
class Model:
    """A validated symbolic model (see :func:`load_model`)."""

    name: str
    title: str
    summary: str
    q: list[sp.Symbol]
    qd: list[sp.Symbol]
    qdd: list[sp.Symbol]
    t: sp.Symbol
    parameters: dict[sp.Symbol, float]
    inputs: list[sp.Symbol]
    bodies: list[Body]
    gravity: sp.Matrix | None
    potential: sp.Expr
    dissipation: sp.Expr
    kinetic_energy: sp.Expr | None
    forces: list[Force]
    torques: list[Torque]
    constraints: list[Constraint]
    data: dict[str, Any]
    symbols: dict[str, sp.Symbol]
    speeds: Speeds | None = None
    #: the kinematic tree (links parents first) and each link frame's pose, for a tree model
    tree: list[Any] | None = None
    transforms: dict[str, Any] | None = None

    @property
    def n(self) -> int:
        return len(self.q)

    @property
    def coordinate_names(self) -> list[str]:
        return [str(s) for s in self.q]

    @property
    def input_names(self) -> list[str]:
        return [str(s) for s in self.inputs]

    @property
    def latex_names(self) -> dict[sp.Symbol, str]:
        """LaTeX for every symbol of the model, for ``sympy.latex(symbol_names=...)``."""
        out = {sym: latex_name(name) for name, sym in self.symbols.items()}
        # the virtual displacements δq_k of the derivation's steps
        out.update({sp.Symbol(f"delta_{c}", real=True): rf"\delta {latex_name(c)}" for c in self.coordinate_names})
        return out

    @property
    def mass_symbols(self) -> set[sp.Symbol]:
        """Parameters that appear in a body's mass or inertia."""
        out: set[sp.Symbol] = set()
        for body in self.bodies:
            out |= body.mass.free_symbols
            if body.inertia is not None:
                out |= body.inertia.free_symbols
        return out & set(self.parameters)

    def to_dict(self) -> dict[str, Any]:
        """The model in the contract's JSON form (what was loaded, normalised)."""
        return json.loads(json.dumps(self.data))

    def defaults(self, overrides: dict[str, float] | None = None, where: str = "params") -> dict[sp.Symbol, float]:
        """Parameter values: the defaults with ``overrides`` by name, validated.

        The defaults alone were checked when the model was loaded, so only overrides are
        checked again (masses positive, inertias positive semidefinite).
        """
        values = dict(self.parameters)
        if not overrides:
            return values
        for name, value in (overrides or {}).items():
            sym = self.symbols.get(name)
            if sym is None or sym not in self.parameters:
                raise ModelError(
                    "unknown_symbol", f"'{name}' is not a parameter of this model.", f"{where}.{name}"
                )
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ModelError(
                    "bad_parameter", f"Parameter '{name}' must be a finite number.", f"{where}.{name}"
                )
            values[sym] = float(value)
        check_physical(self.bodies, values, where)
        return values
