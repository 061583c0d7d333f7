"""Names for the dynamics at the current state, usable in a state expression.

An expression controller's law, a switch controller's ``when`` and a simulation's
``quantities`` are written in the coordinates, their rates, ``t`` and the parameters; with this
module they may also name the terms of the canonical form at the current state:

* ``M_ij``     the mass matrix entry (1-based, ``M_i_j`` when the model has 10 or more coordinates)
* ``Mdot_ij``  its rate dM_ij/dt = Σ_k ∂M_ij/∂q_k q̇_k
* ``C_ij``     the Coriolis matrix entry (Christoffel symbols of the first kind)
* ``h_i``      the bias C q̇ + g + ∂D/∂q̇ − Q with the inputs at zero
* ``g_i``      the gravity vector ∂V/∂q_i
* ``energy``, ``kinetic_energy``, ``potential_energy``: K + V, K and V

A name the model already uses (a coordinate, a rate, a parameter) keeps its model meaning. The
controller's names are those of the *controller's* model: its parameters are the symbols of
``csub``, whose values the caller binds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.expressions import parse_expression
from lagrangelab.core.numeric.compiled import NumericModel
from lagrangelab.core.numeric.rhs import vector_function

__all__ = ["dynamics_names", "state_symbols", "parse_state_expression", "evaluate_quantities", "MAX_QUANTITIES"]

MAX_QUANTITIES = 16


def _pair(n: int, i: int, j: int) -> str:
    return f"{i + 1}{j + 1}" if n < 10 else f"{i + 1}_{j + 1}"


def dynamics_names(num: NumericModel, csub: dict[sp.Symbol, sp.Symbol] | None = None) -> dict[str, sp.Expr]:
    """Name → expression of (q, q̇, t, parameters) for the terms listed in the module docstring;
    with ``csub`` the parameters are replaced by the controller's own symbols. Built once per
    numeric core and ``csub`` (n² derivatives for Ṁ: every expression of a request would redo them)."""
    key = tuple(sorted((csub or {}).items(), key=str))
    return num.core.once(num.core.dynamics_names, key, lambda: _dynamics_names(num, csub))


def _dynamics_names(num: NumericModel, csub: dict[sp.Symbol, sp.Symbol] | None) -> dict[str, sp.Expr]:
    form, d, n = num.form, num.derivation, num.n
    q, v = list(form.q), list(form.v)
    M = form.mass_matrix
    h = form.bias.xreplace({u: 0 for u in form.inputs})
    out: dict[str, sp.Expr] = {}
    for i in range(n):
        for j in range(n):
            ij = _pair(n, i, j)
            out[f"M_{ij}"] = M[i, j]
            out[f"Mdot_{ij}"] = sum((sp.diff(M[i, j], q[k]) * v[k] for k in range(n)), sp.Integer(0))
            out[f"C_{ij}"] = d.coriolis_matrix[i, j] if d.coriolis_matrix.shape == (n, n) else sp.Integer(0)
        out[f"h_{i + 1}"] = h[i]
        out[f"g_{i + 1}"] = d.gravity_vector[i] if len(d.gravity_vector) == n else sp.Integer(0)
    K, P = sp.sympify(form.kinetic_energy), sp.sympify(form.potential_energy)
    out |= {"energy": K + P, "kinetic_energy": K, "potential_energy": P}
    if csub:
        out = {k: sp.sympify(e).xreplace(csub) for k, e in out.items()}
    return out


def state_symbols(num: NumericModel, csub: dict[sp.Symbol, sp.Symbol] | None = None) -> dict[str, sp.Symbol]:
    """The model's own names: coordinates, rates, ``t`` and the parameters (as the controller's
    symbols with ``csub``)."""
    form = num.form
    out: dict[str, sp.Symbol] = {str(s): s for s in list(form.q) + list(form.v)} | {"t": form.t}
    out |= {str(p): (csub or {}).get(p, p) for p in num.core.params}
    return out


def parse_state_expression(num: NumericModel, text: Any, where: str,
                           csub: dict[sp.Symbol, sp.Symbol] | None = None,
                           extra: dict[str, sp.Expr] | None = None) -> sp.Expr:
    """``text`` as an expression of the state with the model's names, the dynamics names and
    ``extra`` (the model's own names win; then ``extra``)."""
    if num.form.rates is not None:
        raise ModelError("bad_shape", "State expressions with the dynamics' names need a model in its coordinates, "
                                      "without speeds.", where)
    own = state_symbols(num, csub)
    named = {k: e for k, e in ({**dynamics_names(num, csub), **(extra or {})}).items() if k not in own}
    holders = {k: sp.Symbol(f"_name_{k}", real=True) for k in named}
    expr = parse_expression(text, own | holders, where)
    return expr.xreplace({holders[k]: e for k, e in named.items()})


def evaluate_quantities(num: NumericModel, spec: Any, result: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``spec`` ({name: expression}) evaluated at every sample of a simulation ``result``, at the
    model's parameter values; each value is shaped like ``result["t"]``."""
    if not isinstance(spec, dict) or not spec or len(spec) > MAX_QUANTITIES:
        raise ModelError("bad_shape", f"'quantities' must be an object of 1 to {MAX_QUANTITIES} name: expression pairs.", "quantities")
    names, exprs = [], []
    for name, text in spec.items():
        if not isinstance(name, str) or not name.isidentifier() or len(name) > 40:
            raise ModelError("bad_shape", f"'quantities' names must be short identifiers (got {name!r}).", "quantities")
        names.append(name)
        exprs.append(parse_state_expression(num, text, f"quantities.{name}"))
    T, Q, V = result["t"], result["q"], result["qdot"]
    lead = T.shape
    with np.errstate(all="ignore"):
        values = vector_function(num, exprs)(T.reshape(-1), Q.reshape(-1, num.n), V.reshape(-1, V.shape[-1]))
    bad = np.flatnonzero(~np.all(np.isfinite(values), axis=0))
    if len(bad):
        name = names[int(bad[0])]
        raise ModelError("diverged", f"The quantity '{name}' is not finite along the motion (a division by zero?).",
                         f"quantities.{name}")
    return {name: values[:, k].reshape(lead) for k, name in enumerate(names)}
