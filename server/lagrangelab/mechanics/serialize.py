"""The derivation as JSON in the contract's shape: every expression as ``{"latex", "sympy"}``.

A scalar gives ``{"latex": "...", "sympy": "..."}``, a matrix ``{"latex", "sympy": [[...]]}``, a
vector (n×1) ``{"latex", "sympy": [...]}``. Displayed equations carry their left-hand side:
``{"lhs": "M_11", "lhs_latex": "M_{11}", "latex": "M_{11} = ...", "sympy": ...}``.
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from .derivation import Derivation, Equation, Step
from .expressions import to_sympy_string

__all__ = ["expr_json", "equation_json", "step_json", "derivation_json"]


def _latex(value: Any, names: dict) -> str:
    return sp.latex(value, symbol_names=names)


def expr_json(value: Any, names: dict, vector: bool | None = None) -> dict[str, Any]:
    """``{"latex", "sympy"}`` of an expression, vector or matrix."""
    if isinstance(value, sp.MatrixBase):
        rows, cols = value.shape
        if vector is None:
            vector = cols == 1
        if vector and cols == 1:
            return {"latex": _latex(value, names), "sympy": [to_sympy_string(e) for e in value]}
        return {
            "latex": _latex(value, names),
            "sympy": [[to_sympy_string(value[i, j]) for j in range(cols)] for i in range(rows)],
        }
    value = sp.sympify(value)
    return {"latex": _latex(value, names), "sympy": to_sympy_string(value)}


def equation_json(eq: Equation, names: dict) -> dict[str, Any]:
    body = expr_json(eq.rhs, names)
    out = {
        "lhs": eq.lhs,
        "lhs_latex": eq.lhs_latex,
        "latex": f"{eq.lhs_latex} = {body['latex']}",
        "sympy": body["sympy"],
    }
    if eq.note:
        out["note"] = eq.note
    return out


def step_json(step: Step, names: dict) -> dict[str, Any]:
    return {
        "id": step.id,
        "title": step.title,
        "text": step.text,
        "equations": [equation_json(e, names) for e in step.equations],
        "seconds": round(step.seconds, 4),
    }


def derivation_json(d: Derivation) -> dict[str, Any]:
    """The whole derivation in the contract's form."""
    m = d.model
    names = m.latex_names
    n = m.n
    props = d.properties
    reg = props.get("regressor", {})
    base = props.get("base_regressor", {})
    out: dict[str, Any] = {
        "model": m.name,
        "title": m.title,
        "coordinates": m.coordinate_names,
        "velocities": [str(s) for s in m.qd],
        "accelerations": [str(s) for s in m.qdd],
        "parameters": {str(k): v for k, v in m.parameters.items()},
        "inputs": m.input_names,
        "latex_names": {str(k): v for k, v in names.items()},
        "kinetic_energy": expr_json(d.kinetic_energy, names),
        "potential_energy": expr_json(d.potential_energy, names),
        "lagrangian": expr_json(d.lagrangian, names),
        "dissipation": expr_json(d.dissipation, names),
        "equations": [expr_json(e, names) for e in d.equations],
        "equations_rhs": [to_sympy_string(e) for e in d.equations_rhs],
        "mass_matrix": expr_json(d.mass_matrix, names, vector=False),
        "coriolis_matrix": expr_json(d.coriolis_matrix, names, vector=False),
        "gravity_vector": expr_json(d.gravity_vector, names, vector=True),
        "christoffel": {
            "sympy": [[[to_sympy_string(d.christoffel[i][j][k]) for k in range(n)] for j in range(n)] for i in range(n)],
            "latex": [
                {"ijk": [i + 1, j + 1, k + 1], "latex": f"c_{{{i + 1}{j + 1}{k + 1}}} = " + _latex(d.christoffel[i][j][k], names)}
                for i in range(n) for j in range(n) for k in range(n) if d.christoffel[i][j][k] != 0
            ],
        },
        "properties": {
            "mass_matrix_symmetric": props.get("mass_matrix_symmetric"),
            "mass_matrix_positive_definite": props.get("mass_matrix_positive_definite"),
            "mdot_minus_2c_skew_symmetric": props.get("mdot_minus_2c_skew_symmetric"),
            "regressor": {
                "Y": expr_json(reg["Y"], names, vector=False),
                "theta": expr_json(reg["theta"], names, vector=True),
            } if reg else None,
            "regressor_reproduces_equations": props.get("regressor_reproduces_equations"),
            "base_regressor": {
                "Y": expr_json(base["Y"], names, vector=False),
                "theta": expr_json(base["theta"], names, vector=True),
            } if base else None,
        },
        "checks": {
            "gravity_matches_potential": d.extras.get("gravity_matches_potential"),
            "dalembert_matches": d.extras.get("dalembert_matches"),
            "mass_matrix_constructions_agree": d.extras.get("mass_matrix_constructions_agree"),
            "canonical_matches": d.extras.get("canonical_matches"),
        },
        "steps": [step_json(s, names) for s in d.steps],
        "seconds": round(d.seconds, 4),
    }
    if d.constraint_matrix is not None:
        out["constraints"] = {
            "A": expr_json(d.constraint_matrix, names, vector=False),
            "multipliers": [str(s) for s in d.multipliers],
        }
    for key, value in d.extras.items():
        if key.startswith("json:"):
            out[key[5:]] = value
    return out

