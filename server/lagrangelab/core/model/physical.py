"""The physical checks of a model, numeric so that a hostile expression cannot stall them:
masses positive and inertia tensors positive semidefinite at given parameter values, an inertia
tensor symmetric, a map of generalized speeds invertible."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Protocol

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError

__all__ = ["PhysicalBody", "check_physical", "invertible", "symmetric"]


class PhysicalBody(Protocol):
    """What the physical checks read of a body (a :class:`.records.Body`; a protocol, so that
    this module needs nothing of the records that call it)."""

    @property
    def name(self) -> str: ...
    @property
    def mass(self) -> sp.Expr: ...
    @property
    def inertia(self) -> sp.Matrix | None: ...


def invertible(P: sp.Matrix, q: list[sp.Symbol], symbols: dict[str, sp.Symbol]) -> bool:
    """det P ≠ 0 at two random points (coordinates and parameters), evaluated numerically: no
    symbolic determinant of a hostile map."""
    rng = np.random.default_rng(1)
    syms = sorted(P.free_symbols, key=str)
    for _ in range(2):
        point = {s: float(rng.uniform(0.3, 1.3)) for s in syms}
        try:
            arr = np.array(P.evalf(15, subs=point).tolist(), dtype=float)
        except (TypeError, ValueError, OverflowError):
            return False
        if not np.all(np.isfinite(arr)) or abs(np.linalg.det(arr)) < 1e-9 * max(1.0, np.abs(arr).max()) ** len(q):
            return False
    return True


def symmetric(tensor: sp.Matrix, parameters: dict[sp.Symbol, float]) -> bool:
    """I = Iᵀ: entry by entry, structurally or else numerically at the defaults and at two
    random positive parameter points (no symbolic simplification: a hostile tensor of large
    powers would stall ``simplify`` or ``expand`` for seconds)."""
    pairs = [(tensor[i, j], tensor[j, i]) for i in range(3) for j in range(i + 1, 3)]
    pending = [(a, b) for a, b in pairs if a != b]
    if not pending:
        return True
    rng = np.random.default_rng(0)
    syms = list(parameters)
    points = [dict(parameters)] + [dict(zip(syms, rng.uniform(0.5, 2.0, len(syms)))) for _ in range(2)]
    for a, b in pending:
        for point in points:
            try:
                va, vb = complex(a.evalf(15, subs=point)), complex(b.evalf(15, subs=point))
            except (TypeError, ValueError, OverflowError):
                return False
            if not abs(va - vb) <= 1e-9 * max(1.0, abs(va), abs(vb)):
                return False
    return True


def check_physical(bodies: Iterable[PhysicalBody], values: dict[sp.Symbol, float], where: str) -> None:
    """Masses of a model's ``bodies`` must be positive and inertia tensors positive semidefinite
    at ``values``."""
    subs = {s: v for s, v in values.items()}
    for i, body in enumerate(bodies):
        try:
            m = float(body.mass.evalf(subs=subs))
        except (TypeError, ValueError):
            raise ModelError("bad_parameter", f"The mass of '{body.name}' is not a number.", f"model.bodies[{i}].mass") from None
        if not (m > 0 and math.isfinite(m)):
            names = sorted(str(s) for s in body.mass.free_symbols)
            at = f"{where}.{names[0]}" if len(names) == 1 and where.startswith("params") else f"model.bodies[{i}].mass"
            raise ModelError("bad_parameter", f"The mass of '{body.name}' must be positive (it is {m:g}).", at)
        if body.inertia is not None:
            try:
                arr = np.array(body.inertia.evalf(subs=subs).tolist(), dtype=float)
            except (TypeError, ValueError):
                raise ModelError("bad_parameter", f"The inertia of '{body.name}' is not numeric.", f"model.bodies[{i}].inertia") from None
            eig = np.linalg.eigvalsh(0.5 * (arr + arr.T))
            if not np.all(np.isfinite(eig)) or eig.min() < -1e-12 * max(1.0, abs(eig).max()):
                names = sorted(str(s) for s in body.inertia.free_symbols)
                at = f"{where}.{names[0]}" if len(names) == 1 and where.startswith("params") else f"model.bodies[{i}].inertia"
                raise ModelError(
                    "bad_parameter",
                    f"The inertia of '{body.name}' must be positive semidefinite (smallest eigenvalue {eig.min():g}).",
                    at,
                )
