"""The derivation as JSON in the contract's shape: every expression as ``{"latex", "sympy"}``.

A scalar gives ``{"latex": "...", "sympy": "..."}``, a matrix ``{"latex", "sympy": [[...]]}``, a
vector (n×1) ``{"latex", "sympy": [...]}``. Displayed equations carry their left-hand side:
``{"lhs": "M_11", "lhs_latex": "M_{11}", "latex": "M_{11} = ...", "sympy": ...}``.
"""

from __future__ import annotations

from typing import Any

import sympy as sp
from sympy.printing.latex import LatexPrinter
from sympy.printing.str import StrPrinter

from lagrangelab.core.symbolic.derivation import Derivation, Equation, Step

__all__ = ["Printers", "expr_json", "equation_json", "step_json", "derivation_json"]


class _Memo:
    """A printer that remembers what it printed: a derivation shows the same subexpressions
    (entries of M inside C, the canonical form, the regressor; the Lagrangian inside its
    partials) again and again, and printing a large sum is slow (sympy orders its terms)."""

    def _print(self, expr: Any, **kwargs: Any) -> str:
        if kwargs or not isinstance(expr, sp.Basic) or expr.is_Atom:
            return super()._print(expr, **kwargs)  # type: ignore[misc]
        memo = self.__dict__.setdefault("_memo", {})
        hit = memo.get(expr)
        if hit is None:
            hit = memo[expr] = super()._print(expr)  # type: ignore[misc]
        return hit


class _MemoLatex(_Memo, LatexPrinter):
    pass


class _MemoStr(_Memo, StrPrinter):
    pass


class Printers:
    """LaTeX (with the model's symbol names) and sympy-syntax printing, memoised for one derivation.

    The sympy syntax is :func:`.expressions.to_sympy_string`'s (``sstr`` with ``order="none"``),
    which round-trips the parser.
    """

    def __init__(self, names: dict) -> None:
        self.names = names
        self._latex = _MemoLatex({"symbol_names": names})
        self._str = _MemoStr({"order": "none"})

    def latex(self, value: Any) -> str:
        return self._latex.doprint(_readable_numbers(value))

    def sympy(self, value: Any) -> str:
        return self._str.doprint(value)


def _readable_numbers(value: Any) -> Any:
    """For display only: exact fractions with long denominators (a URDF's decimals multiplied
    out, 1600000000000000026666666666666667/10**35) as 6-digit decimals; the sympy text keeps
    the exact value."""
    if not isinstance(value, (sp.Basic, sp.MatrixBase)):
        return value
    long = {r: sp.Float(r, 6) for r in value.atoms(sp.Rational) if r.q > 10**4}
    return value.xreplace(long) if long else value


def _printers(names: dict | Printers) -> Printers:
    return names if isinstance(names, Printers) else Printers(names)


def _latex(value: Any, names: dict | Printers) -> str:
    return _printers(names).latex(value)


def expr_json(value: Any, names: dict | Printers, vector: bool | None = None) -> dict[str, Any]:
    """``{"latex", "sympy"}`` of an expression, vector or matrix (``names``: the model's LaTeX
    names, or the :class:`Printers` of the derivation being serialised)."""
    pr = _printers(names)
    if isinstance(value, sp.MatrixBase):
        rows, cols = value.shape
        if vector is None:
            vector = cols == 1
        if vector and cols == 1:
            return {"latex": pr.latex(value), "sympy": [pr.sympy(e) for e in value]}
        return {
            "latex": pr.latex(value),
            "sympy": [[pr.sympy(value[i, j]) for j in range(cols)] for i in range(rows)],
        }
    value = sp.sympify(value)
    return {"latex": pr.latex(value), "sympy": pr.sympy(value)}


def equation_json(eq: Equation, names: dict | Printers) -> dict[str, Any]:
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


def step_json(step: Step, names: dict | Printers) -> dict[str, Any]:
    names = _printers(names)
    return {
        "id": step.id,
        "title": step.title,
        "text": step.text,
        "equations": [equation_json(e, names) for e in step.equations],
        "seconds": round(step.seconds, 4),
    }


def derivation_json(d: Derivation, printers: Printers | None = None) -> dict[str, Any]:
    """The whole derivation in the contract's form (``printers``: those its steps were
    streamed with, so what they printed is not printed again)."""
    m = d.model
    names = printers or Printers(m.latex_names)
    sstr = names.sympy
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
        "latex_names": {str(k): v for k, v in names.names.items()},
        "kinetic_energy": expr_json(d.kinetic_energy, names),
        "potential_energy": expr_json(d.potential_energy, names),
        "lagrangian": expr_json(d.lagrangian, names),
        "dissipation": expr_json(d.dissipation, names),
        "equations": [expr_json(e, names) for e in d.equations],
        "equations_rhs": [sstr(e) for e in d.equations_rhs],
        "mass_matrix": expr_json(d.mass_matrix, names, vector=False),
        "coriolis_matrix": expr_json(d.coriolis_matrix, names, vector=False),
        "gravity_vector": expr_json(d.gravity_vector, names, vector=True),
        "christoffel": {
            "sympy": [[[sstr(d.christoffel[i][j][k]) for k in range(n)] for j in range(n)] for i in range(n)],
            "latex": [
                {"ijk": [i + 1, j + 1, k + 1], "latex": f"c_{{{i + 1}{j + 1}{k + 1}}} = " + _latex(d.christoffel[i][j][k], names)}
                for i in range(n) for j in range(n) for k in range(n) if d.christoffel[i][j][k] != 0
            ],
        },
        "properties": {
            "mass_matrix_symmetric": props.get("mass_matrix_symmetric"),
            "mass_matrix_positive_definite": props.get("mass_matrix_positive_definite"),
            "mass_matrix_positive_definite_evidence": props.get("mass_matrix_positive_definite_evidence"),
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
            "gravity_matches_potential": d.checks.gravity_matches_potential,
            "dalembert_matches": d.checks.dalembert_matches,
            "mass_matrix_constructions_agree": d.checks.mass_matrix_constructions_agree,
            "canonical_matches": d.checks.canonical_matches,
        },
        "steps": [step_json(s, names) for s in d.steps],
        "seconds": round(d.seconds, 4),
    }
    if d.constraint_matrix is not None:
        out["constraints"] = {
            "A": expr_json(d.constraint_matrix, names, vector=False),
            "multipliers": [str(s) for s in d.multipliers],
        }
    if d.speeds is not None:
        from lagrangelab.core.output.speeds import speeds_json

        out["speeds"] = speeds_json(d, names)
    if d.body_frame is not None:
        from lagrangelab.core.output.speeds import body_frame_json, reduced_json

        bf = d.body_frame
        out["body_frame"] = body_frame_json(d, bf.result)
        if bf.reduced is not None:
            out["nonholonomic"] = reduced_json(d, bf.result, bf.reduced)
    return out

