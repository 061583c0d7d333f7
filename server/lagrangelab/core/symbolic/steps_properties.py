"""Properties of the equations: Ṁ − 2C skew-symmetric, what is known of M(q) > 0, and the
regressor τ = Y Θ with its base parameters."""

from __future__ import annotations

from typing import Any

import sympy as sp

from lagrangelab.core.symbolic.properties import (
    is_symmetric,
    positive_definite,
    tree_positive_definite,
)
from lagrangelab.core.symbolic.steps_work import Work, eq, new_step


def skew_symmetry(w: Work) -> list:
    """N = Ṁ − 2C with N_kj = Σ_i (∂M_ij/∂q_k − ∂M_ki/∂q_j) q̇_i, so N = −Nᵀ."""
    m, n, A = w.m, w.m.n, w.alg
    dM, Cx = w.x.dM, w.x.Cx
    Nx = [[w.sum(w.scale(dM[k][i][j], m.qd[k]) for k in range(n)) - w.scale(Cx[i][j], 2) for j in range(n)] for i in range(n)]
    ok = w.x.skew_ok = all(A.is_zero(Nx[i][j] + Nx[j][i]) for i in range(n) for j in range(i, n))
    _properties(w)
    return [new_step(
        "skew_symmetry", "Ṁ − 2C is skew-symmetric",
        r"With $C$ from the Christoffel symbols, $N = \dot M - 2C$ has "
        r"$N_{kj} = \sum_i \left(\frac{\partial M_{ij}}{\partial q_k} - \frac{\partial M_{ki}}{\partial q_j}\right)\dot q_i$, "
        r"so $N_{jk} = -N_{kj}$ and $\dot q^\top N\dot q = 0$ for every $\dot q$. Hence "
        r"$\dot q^\top C\dot q = \tfrac12\dot q^\top\dot M\dot q$ (in general not zero: $C\dot q$ does have power), "
        r"and the energy changes only by the applied power, $\dot E = \dot q^\top\tau$. "
        + (r"Checked for this model: $N + N^\top = 0$." if ok else "For this model the check FAILED.")
        + " " + _definiteness_sentence(w.d.properties["mass_matrix_positive_definite_evidence"]),
        [eq("N", r"\dot M - 2C", w.shown_matrix(Nx))],
    )]


def _constant_rows(w: Work) -> list[sp.Matrix]:
    """Rows of the stacked Jacobians that do not depend on q (they help prove M > 0)."""
    m, d = w.m, w.d
    rows: list[sp.Matrix] = []
    if m.kinetic_energy is not None:
        return rows
    for b, J, W in zip(m.bodies, d.jacobians, d.body_rates):
        candidates = [J[r, :] for r in range(3)]
        if W is not None and b.inertia is not None and b.planar and float(b.inertia[2, 2].evalf(subs=m.parameters)) > 0:
            candidates.append(W[2, :])
        rows += [row for row in candidates if any(e != 0 for e in row) and not (row.free_symbols & set(m.q))]
    return rows


def _definiteness_sentence(evidence: dict[str, Any]) -> str:
    """What is known of M(q) > 0, said as it is: proved (and how), checked at N configurations, refuted."""
    status, method = evidence["status"], evidence["method"]
    if status == "proved":
        return f"M(q) is positive definite for every q, proved by {method}."
    if status == "checked":
        return (f"M(q) was positive definite at all {evidence['configurations']} configurations tried at the "
                "default parameters; no proof for every q was found in the time allowed.")
    if status == "refuted":
        return f"M(q) is NOT positive definite: {method}."
    return "Whether M(q) is positive definite is unknown."


def _properties(w: Work) -> None:
    m, d = w.m, w.d
    structure = tree_positive_definite(m.tree, m.parameters) if m.tree and m.kinetic_energy is None else None
    terms = sum(w.alg.nterms(e) for row in w.x.Mx for e in row)
    pd = positive_definite(d.mass_matrix, m.q, m.parameters, _constant_rows(w), psd_by_construction=m.kinetic_energy is None,
                           structure=structure, terms=terms)
    d.properties = {
        "mass_matrix_symmetric": is_symmetric(d.mass_matrix),
        "mass_matrix_positive_definite": pd.value,
        "mass_matrix_positive_definite_evidence": pd.as_dict(),
        "mdot_minus_2c_skew_symmetric": w.x.skew_ok,
    }


def regressor_step(w: Work) -> list:
    """τ = Y(q, q̇, q̈) Θ: the dynamics M q̈ + C q̇ + g (+ ∂D/∂q̇) are linear in products of parameters."""
    m, d, n, x = w.m, w.d, w.m.n, w.x
    forced = bool(m.forces or m.torques or d.constraint_matrix is not None)
    A = w.alg
    dyn = [x.tdv_x[k] - x.pq_x[k] + x.damp_x[k] for k in range(n)] if forced else x.el_x
    Y, theta = A.regressor(dyn, list(m.parameters))
    d.regressor_Y, d.regressor_theta = Y, theta
    if not theta.shape[0]:
        reproduces = all(A.is_zero(e) for e in dyn)
    else:
        reproduces = A.regressor_reproduces(Y, theta, dyn)
    report: dict[str, int] = {}
    Yb, thb = A.base_parameters(Y, theta, report)
    rank = report.get("rank", thb.shape[0])
    minimal = ("as many as Y has independent columns (its rank at random states). " if rank == thb.shape[0] else
               f"Y's rank at random states is {rank}, so {thb.shape[0] - rank} more combinations exist whose exact coefficients were not found. ")
    d.base_Y, d.base_theta = Yb, thb
    d.properties["regressor"] = {"Y": Y, "theta": theta}
    # (no mass symbols, numeric parameters: nothing to find in Y, whose symbols a 9-coordinate
    # arm's entries take 0.7 s to collect)
    d.properties["regressor_reproduces_equations"] = bool(reproduces and not (m.mass_symbols and Y.free_symbols & m.mass_symbols))
    d.properties["base_regressor"] = {"Y": Yb, "theta": thb}
    return [new_step(
        "regressor", "Linearity in the parameters",
        "Every term of the equations is a product of parameters (masses, inertias, lengths, g) and a "
        rf"function of $q, \dot q, \ddot q$, so $\tau = Y(q, \dot q, \ddot q)\,\Theta$. Here $\Theta$ has {theta.shape[0]} products of parameters; "
        f"columns of Y that are combinations of other columns merge into {thb.shape[0]} grouped parameters, " + minimal
        + (r"$Y\Theta$ reproduces the equations (checked)." if reproduces else r"$Y\Theta$ does NOT reproduce the equations.")
        + (r" Here $Y\Theta$ stands for the left-hand side $M\ddot q + C\dot q + g$; the applied and constraint forces stay with $\tau$." if forced else ""),
        [eq("theta", r"\Theta", theta), eq("Y", r"Y(q,\dot q,\ddot q)", Y), eq("theta_base", r"\Theta_{\mathrm{base}}", thb)],
    )]
