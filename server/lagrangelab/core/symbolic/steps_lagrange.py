"""The energy route to the equations: V, L = K − V, ∂L/∂q̇, d/dt ∂L/∂q̇, ∂L/∂q, the
Euler-Lagrange equations and the canonical form M q̈ + C q̇ + g = τ checked against them."""

from __future__ import annotations

import sympy as sp

from lagrangelab.core.model.expressions import latex_name
from lagrangelab.core.symbolic.steps_work import Work, eq, new_step


def potential_energy(w: Work) -> list:
    return [new_step(
        "potential_energy", "Potential energy",
        r"Gravity contributes $V = -\sum_i m_i\,\mathbf g^\top r_i$ ($\mathbf g$ the gravitational "
        r"acceleration vector), plus any extra potential of the model such as springs. Only "
        r"differences of $V$ matter.",
        [eq("V", "V", w.d.potential_energy)],
    )]


def lagrangian(w: Work) -> list:
    d = w.d
    d.lagrangian = w.show(w.x.K - w.x.V)
    return [new_step("lagrangian", "The Lagrangian", r"$L = K - V$, a function of $q$ and $\dot q$.", [eq("L", "L", d.lagrangian)])]


def _rate_name(s: sp.Symbol, what: str) -> str:
    return rf"\frac{{\partial L}}{{\partial {latex_name(str(s))}}}" if what == "partial" else \
        rf"\frac{{d}}{{dt}}\frac{{\partial L}}{{\partial {latex_name(str(s))}}}"


def partial_qdot(w: Work) -> list:
    """∂L/∂q̇ = M q̇ (K = ½ q̇ᵀ M q̇)."""
    m, d, n = w.m, w.d, w.m.n
    Mx = w.x.Mx
    d.partial_qdot = [w.show(w.sum(w.scale(Mx[k][j], m.qd[j]) for j in range(n))) for k in range(n)]
    return [new_step(
        "partial_qdot", "∂L/∂q̇: generalized momenta",
        r"Differentiate $L$ with respect to each rate, holding $q$ fixed. Since "
        r"$K = \tfrac12\dot q^\top M\dot q$, this is $M\dot q$.",
        [eq(f"dL_d{m.qd[k]}", _rate_name(m.qd[k], "partial"), d.partial_qdot[k]) for k in range(n)],
    )]


def time_derivative_step(w: Work) -> list:
    """d/dt ∂L/∂q̇ = M q̈ + Ṁ q̇ along the motion."""
    m, n = w.m, w.m.n
    Mx, dM, qd, qdd = w.x.Mx, w.x.dM, m.qd, m.qdd
    tdv_x = w.x.tdv_x = [
        w.sum([*(w.scale(Mx[k][j], qdd[j]) for j in range(n)), *(w.scale(dM[i][k][j], qd[i] * qd[j]) for i in range(n) for j in range(n))])
        for k in range(n)
    ]
    shown = w.hold("time_derivative", [w.shown(e) for e in tdv_x])
    return [new_step(
        "time_derivative", "d/dt ∂L/∂q̇",
        r"Take the total time derivative along the motion: every $q_i$ and $\dot q_i$ depends on "
        r"$t$, so $\frac{df}{dt} = \sum_i \frac{\partial f}{\partial q_i}\dot q_i + "
        r"\sum_i \frac{\partial f}{\partial \dot q_i}\ddot q_i$. This is $M\ddot q + \dot M\dot q$.",
        [eq(f"ddt_dL_d{qd[k]}", _rate_name(qd[k], "ddt"), shown[k]) for k in range(n)],
    )]


def partial_q(w: Work) -> list:
    """∂L/∂q_k = ½ q̇ᵀ (∂M/∂q_k) q̇ − ∂V/∂q_k (from M: exact and cheaper than differentiating L)."""
    m, n = w.m, w.m.n
    dM, qd, half = w.x.dM, m.qd, sp.Rational(1, 2)
    pq_x = w.x.pq_x = [
        w.sum(w.scale(dM[k][i][j], half * qd[i] * qd[j] * (1 if i == j else 2)) for i in range(n) for j in range(i, n)) - w.x.gx[k]
        for k in range(n)
    ]
    shown = w.hold("partial_q", [w.shown(e) for e in pq_x])
    return [new_step(
        "partial_q", "∂L/∂q",
        "Differentiate L with respect to each coordinate, holding the rates fixed: the velocity "
        r"dependence of $M(q)$ gives $\tfrac12\dot q^\top (\partial M/\partial q_k)\,\dot q$, and the "
        r"potential gives $-\partial V/\partial q_k$.",
        [eq(f"dL_d{m.q[k]}", rf"\frac{{\partial L}}{{\partial {latex_name(str(m.q[k]))}}}", shown[k]) for k in range(n)],
    )]


def euler_lagrange(w: Work) -> list:
    """τ_k = d/dt ∂L/∂q̇_k − ∂L/∂q_k + ∂D/∂q̇_k − Q_k − (Aᵀλ)_k."""
    m, d, n, x = w.m, w.d, w.m.n, w.x
    el_x = x.el_x = [x.tdv_x[k] - x.pq_x[k] + x.damp_x[k] - x.Qx[k] - x.cfx[k] for k in range(n)]
    shown = w.hold("equations", [w.show(e) - _apart(w, k) if w.constraints_apart else w.shown(e) for k, e in enumerate(el_x)])
    d.equations_rhs = list(m.inputs[:n]) if d.inputs_direct else [sp.Integer(0)] * n
    eqs = [eq(str(m.inputs[k]) if d.inputs_direct else "0", latex_name(str(m.inputs[k])) if d.inputs_direct else "0", shown[k])
           for k in range(n)]
    text = (r"The Euler-Lagrange equation $\tau_k = \frac{d}{dt}\frac{\partial L}{\partial \dot q_k} - "
            r"\frac{\partial L}{\partial q_k}$ collects the three parts.")
    if d.constraint_matrix is None:
        text += (" The constraints built into the choice of q (rigid links, joints) do no virtual work, "
                 "so their forces never appear.")
    if d.dissipation != 0:
        text += r" The Rayleigh dissipation function $D$ adds $\partial D/\partial \dot q_k$ (friction, damping)."
    if m.forces or m.torques:
        text += r" The applied forces enter as their generalized force $Q_k$ on the right."
    if d.constraint_matrix is not None:
        text += (r" The coordinates here are not independent: the constraints $A(q)\dot q = 0$ restrict the "
                 r"admissible $\delta q$, so their forces appear as $A^\top\lambda$, with one multiplier "
                 r"$\lambda$ per constraint. They do no work on any admissible motion, since $A\,\delta q = 0$.")
        if w.constraints_apart:
            text += r" ($A^\top\lambda$ holds square roots of the state: it is written as differentiated, unexpanded.)"
    return [new_step("euler_lagrange", "The Euler-Lagrange equations", text, eqs)]


def _apart(w: Work, k: int) -> sp.Expr:
    """(Aᵀλ)_k as a tree when the constraints are outside the algebra (then not in its elements)."""
    return w.x.constraint_force[k] if w.constraints_apart else sp.Integer(0)


# ---- the canonical form and its properties -------------------------------------------------------

def canonical_form(w: Work) -> list:
    """M q̈ + C q̇ + g (+ ∂D/∂q̇ − Q − Aᵀλ) = τ, checked term by term against the equations."""
    m, d, n, x = w.m, w.d, w.m.n, w.x
    Mx, Cx, qd, qdd = x.Mx, x.Cx, m.qd, m.qdd
    canonical_x = [
        w.sum([*(w.scale(Mx[k][j], qdd[j]) for j in range(n)), *(w.scale(Cx[k][j], qd[j]) for j in range(n))])
        + x.gx[k] + x.damp_x[k] - x.Qx[k] - x.cfx[k]
        for k in range(n)
    ]
    canonical = (sp.Matrix([w.show(e) - _apart(w, k) for k, e in enumerate(canonical_x)]) if w.constraints_apart
                 else w.shown_matrix([[e] for e in canonical_x]))
    el_x = x.el_x
    ok = d.checks.canonical_matches = all(w.alg.equal(canonical_x[k], el_x[k]) for k in range(n))
    extra = [t for t, on in ((r"$\partial D/\partial\dot q$", d.dissipation != 0), (r"$-Q$", bool(m.forces or m.torques)),
                             (r"$-A^\top\lambda$", d.constraint_matrix is not None)) if on]
    text = (
        r"Writing $\frac{d}{dt}(M\dot q) - \partial K/\partial q$ with the Christoffel symbols gives "
        r"the canonical form $M\ddot q + C\dot q + g = \tau$"
        + (f" (with {', '.join(extra)})" if extra else "")
        + (". It reproduces the Euler-Lagrange equations term by term (checked)." if ok else ". It does NOT reproduce the equations (check failed).")
        + (r" The constraint force $A^\top\lambda$ holds square roots of the state, which the polynomials do not: "
           r"it is carried as written, unexpanded, the same on both sides of the check." if w.constraints_apart else "")
    )
    return [new_step("canonical_form", "The canonical form", text, [eq("canonical", r"M(q)\ddot q + C(q,\dot q)\dot q + g(q)", canonical)])]
