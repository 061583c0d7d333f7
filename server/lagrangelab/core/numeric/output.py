"""The numeric answers as the API serves them: nested lists (JSON) and CSV text."""

from __future__ import annotations

import io
from typing import Any

import numpy as np

from lagrangelab.core.numeric.compiled import NumericModel
from lagrangelab.core.symbolic.extensions import output_columns

__all__ = ["to_json", "to_csv", "inverse_dynamics_csv", "csv_text"]


def to_json(result: dict[str, Any]) -> dict[str, Any]:
    """Arrays as nested lists (the API's JSON form)."""
    out: dict[str, Any] = {}
    for k, v in result.items():
        out[k] = to_json(v) if isinstance(v, dict) else v.tolist() if isinstance(v, np.ndarray) else v
    return out


def inverse_dynamics_csv(result: dict[str, Any], num: NumericModel) -> str:
    """CSV text of :func:`inverse_dynamics`: t, the wanted motion (``<q>``, ``<q>_dot``,
    ``<q>_ddot``), the torque ``tau_<q>``, the mobile robot's ``u, v, r, F_x, F_y, M_z``, and with
    a round trip the replay (``<q>_replay``, ``<q>_dot_replay``) and the torque it applied
    (``tau_<q>_applied``)."""
    names = num.derivation.model.coordinate_names
    header = ["t", *names, *(f"{c}_dot" for c in names), *(f"{c}_ddot" for c in names), *(f"tau_{c}" for c in names)]
    cols = [result["t"][:, None], result["q"], result["qdot"], result["qddot"], result["tau"]]
    for key, names in output_columns(num.derivation).items():  # what the extensions added (speeds: ν, w)
        if key in result:
            header += names
            cols += [result[key]]
    rt = result.get("round_trip")
    if rt is not None:
        header += [*(f"{c}_replay" for c in names), *(f"{c}_dot_replay" for c in names), *(f"tau_{c}_applied" for c in names)]
        cols += [rt["q"], rt["qdot"], rt["tau"]]
    table = np.concatenate(cols, axis=1)
    return csv_text(header, [table])


def to_csv(result: dict[str, np.ndarray], num: NumericModel) -> str:
    """CSV text: columns t, the coordinates, the rates (``<q>_dot``), energy, the inputs and,
    for a constrained model, the multipliers and the residuals of each constraint
    (``residual_k``, ``rate_residual_k``; a model in speeds whose speeds remove its constraints
    has the multipliers only), a controller's ``tau_<q>`` (``<q>_ref``, ``<q>_error``), then the
    request's ``quantities`` under their names; a batch adds a leading ``batch`` column."""
    m = num.derivation.model
    columns = output_columns(num.derivation)
    added = [k for k in columns if k in result]  # the arrays the extensions add (a model in speeds: all speeds ν)
    header = ["t", *m.coordinate_names, *(str(s) for s in m.qd), *(c for k in added for c in columns[k]), "energy",
              *map(str, num.form.inputs)]
    parts = ["t", "q", "qdot", *added, "energy", "inputs"]
    if "multipliers" in result:  # (constraints the speeds removed have multipliers and no residuals)
        header += [str(s) for s in num.derivation.multipliers]
        parts += ["multipliers"]
    if "constraint_residual" in result:
        c = num.n_constraints
        header += [f"residual_{k + 1}" for k in range(c)] + [f"rate_residual_{k + 1}" for k in range(c)]
        parts += ["constraint_residual", "constraint_rate_residual"]
    if "tau" in result:  # a controller's force (its inputs, for LQR), and its reference and error
        width = result["tau"].shape[-1]
        header += [f"tau_{c}" for c in (m.coordinate_names if width == num.n else map(str, num.form.inputs))]
        parts += ["tau"]
        if "reference" in result:
            header += [f"{c}_ref" for c in m.coordinate_names] + [f"{c}_error" for c in m.coordinate_names]
            parts += ["reference", "error"]
    asked: Any = result.get("quantities")  # the request's quantities, one column each, under their names
    quantities: dict[str, np.ndarray] = asked if isinstance(asked, dict) else {}
    header += list(quantities)
    result = dict(result) | {f"quantity:{k}": v for k, v in quantities.items()}
    parts += [f"quantity:{k}" for k in quantities]
    batch = result["t"].ndim == 2

    def rows(res: dict[str, np.ndarray]) -> np.ndarray:
        cols = [res[p][:, None] if res[p].ndim == 1 else res[p] for p in parts]
        return np.concatenate(cols, axis=1)

    blocks = [rows({p: result[p][b] for p in parts}) for b in range(len(result["t"]))] if batch else [rows(result)]
    return csv_text(header, blocks, batch)


def csv_text(header: list[str], blocks: list[np.ndarray], batch: bool = False) -> str:
    """The one CSV writer of the numeric answers: a header line, then every row of each block
    (numbers as Python's shortest round-tripping repr); with ``batch`` a leading ``batch``
    column holds the block's index."""
    buf = io.StringIO()
    buf.write(",".join((["batch"] if batch else []) + header) + "\n")
    for b, block in enumerate(blocks):
        lead = f"{b}," if batch else ""
        for row in block:
            buf.write(lead + ",".join(repr(float(x)) for x in row) + "\n")
    return buf.getvalue()
