"""The derivation as JSON in the contract's shape.

Every expression is printed by :mod:`.forms` (``{"latex", "sympy"}`` with its size); the
sections of the registered extensions (``speeds``, ``body_frame``, ``nonholonomic``) come from
:mod:`.sections`, one writer per extension.
"""

from __future__ import annotations

import json
from typing import Any

from lagrangelab.core.output.forms import (
    BIG_LATEX_CHARS,
    ROUNDED_DIGITS,
    SUMMARY_LATEX_CHARS,
    Printers,
    christoffel_json,
    equation_json,
    expr_json,
    step_json,
    symbol_roles,
)
from lagrangelab.core.output.sections import extension_sections
from lagrangelab.core.symbolic.records import Derivation
from lagrangelab.core.symbolic.shown import is_zero_form

__all__ = ["Printers", "expr_json", "equation_json", "step_json", "derivation_json", "derivation_text", "answer_text", "compact_json",
           "BIG_LATEX_CHARS",
           "SUMMARY_LATEX_CHARS", "ROUNDED_DIGITS"]


def derivation_json(d: Derivation, printers: Printers | None = None,
                    printed: dict[str, bytes] | None = None) -> dict[str, Any]:
    """The whole derivation in the contract's form (``printers``: those its steps were
    streamed with, so what they printed is not printed again; printers in outline mode give
    the outline, its large parts :class:`~.forms.Pending`, see :mod:`.outline`). A step whose
    id is in ``printed`` is that JSON text (printed elsewhere: :mod:`.printed_steps`), as bytes."""
    m = d.model
    names = printers or Printers.for_model(m)
    if not names.roles:
        names.roles = symbol_roles(m)
    sstr = names.sympy_text  # (the sympy text; in an outline, a Pending one when it is large)
    n = m.n
    props = d.properties
    c = d.form("christoffel")  # (the display forms as held: made here only where printed)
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
        "equations": [expr_json(e, names) for e in d.form("equations")],
        "equations_rhs": [sstr(e) for e in d.equations_rhs],
        "mass_matrix": expr_json(d.mass_matrix, names, vector=False),
        "coriolis_matrix": expr_json(d.form("coriolis_matrix"), names, vector=False),
        "gravity_vector": expr_json(d.gravity_vector, names, vector=True),
        "christoffel": {
            "sympy": [[[sstr(c[i][j][k]) for k in range(n)] for j in range(n)] for i in range(n)],
            "latex": [christoffel_json(c[i][j][k], (i + 1, j + 1, k + 1), names)
                      for i in range(n) for j in range(n) for k in range(n) if not is_zero_form(c[i][j][k])],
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
        "steps": [printed[s.id] if printed and s.id in printed else step_json(s, names) for s in d.steps],
        "seconds": round(d.seconds, 4),
        "trig_basis": d.trig_basis,
        "display": {"big_latex_chars": BIG_LATEX_CHARS, "summary_latex_chars": SUMMARY_LATEX_CHARS,
                    "rounded_digits": ROUNDED_DIGITS},
    }
    if d.constraint_matrix is not None:
        out["constraints"] = {
            "A": expr_json(d.constraint_matrix, names, vector=False),
            "multipliers": [str(s) for s in d.multipliers],
        }
    out |= extension_sections(d, names)
    return out


def derivation_text(d: Derivation, printers: Printers | None = None,
                    printed: dict[str, bytes] | None = None) -> bytes:
    """:func:`derivation_json` as the compact UTF-8 JSON text ``POST /api/derive`` sends; the
    steps in ``printed`` (their JSON texts, by id) written in as they are."""
    return answer_text(derivation_json(d, printers, printed))


def answer_text(out: dict[str, Any]) -> bytes:
    """An answer (:func:`derivation_json`'s dict) as its compact JSON text, the steps that are
    texts already (bytes: printed elsewhere) written in as they are."""
    if not any(isinstance(s, bytes) for s in out["steps"]):
        return compact_json(out)
    keys = list(out)
    at = keys.index("steps")  # (never first: "model" is)
    head, tail = compact_json({k: out[k] for k in keys[:at]}), compact_json({k: out[k] for k in keys[at + 1:]})
    parts: list[bytes | memoryview] = [memoryview(head)[:-1], b',"steps":[']
    for i, s in enumerate(out["steps"]):
        parts += [b","] * bool(i) + [s if isinstance(s, bytes) else compact_json(s)]
    parts += [b"],", memoryview(tail)[1:]] if len(tail) > 2 else [b"]}"]
    return b"".join(parts)  # (one copy of a 31 MB answer, not one per piece added)


def compact_json(value: Any) -> bytes:
    """``value`` as the compact UTF-8 JSON text the answers are (no spaces, no NaN)."""
    return json.dumps(value, separators=(",", ":"), allow_nan=False).encode()
