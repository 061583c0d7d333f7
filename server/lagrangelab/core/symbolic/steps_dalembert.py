"""D'Alembert's principle: the generalized inertia forces of the bodies against M q̈ + C q̇,
checked identically, at random states from the ring, or at random states on trees
(whichever the algebra affords)."""

from __future__ import annotations

import random
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.model.expressions import latex_name
from lagrangelab.core.model.model import Model
from lagrangelab.core.symbolic.kinematics import (
    time_derivative,
)
from lagrangelab.core.symbolic.steps_energy import body_elements
from lagrangelab.core.symbolic.steps_work import Work, eq, new_step


def _random_state(symbols: list[sp.Symbol], seed: int) -> dict[sp.Symbol, sp.Float]:
    rng = random.Random(seed)
    return {s: sp.Float(rng.uniform(0.3, 1.7) * rng.choice([1, -1]), 30) for s in symbols}


def dalembert_check(m: Model, d: Any, canonical_inertial: sp.Matrix, trials: int = 2) -> bool:
    """Σ_i J_iᵀ m_i a_i + W_iᵀ(I_i ω̇_i + ω_i × I_i ω_i) equals M q̈ + C q̇, at random states.

    The left side is D'Alembert's generalized inertia force computed from the accelerations
    a_i = J_i q̈ + J̇_i q̇ (Newton-Euler per body); the right side comes from the energy route.
    Evaluated numerically (30 digits) body by body, which avoids building the huge symbolic
    product.
    """
    q, qd, qdd = m.q, m.qd, m.qdd
    qdvec, qddvec = sp.Matrix(qd), sp.Matrix(qdd)
    syms = sorted(set(q) | set(qd) | set(qdd) | set(m.parameters), key=str)
    pieces = []
    for b, J, W, om in zip(m.bodies, d.jacobians, d.body_rates, d.omega_body):
        rot = (W, b.inertia, om, time_derivative(om, q, qd, qdd)) if W is not None and b.inertia is not None and om is not None else None
        pieces.append((b, J, time_derivative(J, q, qd), rot))
    for trial in range(trials):
        point = _random_state(syms, 100 + trial)
        total = sp.zeros(m.n, 1)
        qdn, qddn = qdvec.xreplace(point), qddvec.xreplace(point)
        for b, J, Jdot, rot in pieces:
            Jn = J.xreplace(point)
            total += Jn.T * (b.mass.xreplace(point) * (Jn * qddn + Jdot.xreplace(point) * qdn))
            if rot is not None:
                W, inertia, om, omdot = rot
                Ib, on = inertia.xreplace(point), om.xreplace(point)
                total += W.xreplace(point).T * (Ib * omdot.xreplace(point) + on.cross(Ib * on))
        ref = canonical_inertial.xreplace(point)
        size = 1 + max(abs(sp.N(x)) for x in ref)
        if any(abs(sp.N(total[k] - ref[k], 30)) > 1e-15 * size for k in range(m.n)):
            return False
    return True


def _dalembert_exact(w: Work, canonical_inertial: list[Any]) -> bool:
    """Σ_i J_iᵀ m_i a_i + W_iᵀ(I_i ω̇_i + ω_i × I_i ω_i) = M q̈ + C q̇, identically in the ring.

    a_i = d/dt (J_i q̇) and ω̇_i are the time derivatives along the motion (Newton-Euler per body).
    """
    m, n, A = w.m, w.m.n, w.alg
    total = [A.zero] * n
    for idx in range(len(m.bodies)):
        e = body_elements(w, idx)
        Jr = e.J
        ma = [A.mul(e.mass, w.td(A.sum(A.scale(Jr[r][c], m.qd[c]) for c in range(n)))) for r in range(3)]
        parts = [(Jr, ma)]
        if e.W is not None and e.I is not None and e.omega is not None:
            Wr, Ir, omr = e.W, e.I, e.omega
            Iom = [A.sum(A.mul(Ir[a][k], omr[k]) for k in range(3)) for a in range(3)]
            Iomd = [A.sum(A.mul(Ir[a][k], w.td(omr[k])) for k in range(3)) for a in range(3)]
            gyro = [A.mul(omr[1], Iom[2]) - A.mul(omr[2], Iom[1]), A.mul(omr[2], Iom[0]) - A.mul(omr[0], Iom[2]),
                    A.mul(omr[0], Iom[1]) - A.mul(omr[1], Iom[0])]
            parts.append((Wr, [Iomd[a] + gyro[a] for a in range(3)]))
        for rows, force in parts:
            for k in range(n):
                total[k] = total[k] + A.sum(A.mul(rows[r][k], force[r]) for r in range(3) if rows[r][k] and force[r])
    return all(A.equal(total[k], canonical_inertial[k]) for k in range(n))


#: up to this many terms in M(q), D'Alembert's balance is checked identically in the Fourier
#: ring (0.03 s for the planar six-link arm, M of 721 terms); a bigger M, or the polynomial basis
#: (1.2 s for the six-axis arm's 188 terms: the products J_iᵀ m_i a_i cost as much as M), is
#: checked at random states
DALEMBERT_EXACT_MAX_TERMS = 2000


def _dalembert_numeric(w: Work, canonical_inertial: list[Any], trials: int = 2) -> bool:
    """The balance of :func:`_dalembert_exact` at random states, in floats (no symbolic products)."""
    partials: dict[tuple[int, sp.Symbol], Any] = {}  # ∂x/∂s of the ring's elements, made once for every trial
    return all(_dalembert_at(w, canonical_inertial, w.alg.random_point(200 + trial), partials) for trial in range(trials))


def _dalembert_at(w: Work, canonical_inertial: list[Any], pt: dict[sp.Expr, float],
                  partials: dict[tuple[int, sp.Symbol], Any]) -> bool:
    """J_i, W_i, ω_i and their partial derivatives evaluated from the ring at ``pt``;
    a_i = J_i q̈ + Σ_j (∂J_i/∂q_j q̇_j) q̇ and ω̇_i = Σ_j ∂ω_i/∂q_j q̇_j + ∂ω_i/∂q̇_j q̈_j combined
    numerically; equal to M q̈ + C q̇ to 1e-9 of the terms' magnitude."""
    m, n, A = w.m, w.m.n, w.alg

    def val(x: Any) -> float:
        return A.evaluate(x, pt)[0]

    def partial(x: Any, s: sp.Symbol) -> Any:
        key = (id(x), s)  # (the elements are the body's, kept by body_elements: their ids stay theirs)
        hit = partials.get(key)
        if hit is None:
            hit = partials[key] = A.diff(x, s)
        return hit

    def rates(x: Any, syms: list) -> np.ndarray:
        return np.array([val(partial(x, s)) for s in syms])

    qd, qdd = np.array([pt[s] for s in m.qd]), np.array([pt[s] for s in m.qdd])
    total, size = np.zeros(n), np.zeros(n)
    for idx in range(len(m.bodies)):
        body = body_elements(w, idx)
        Jn = np.array([[val(e) for e in row] for row in body.J])
        Jdot = np.array([[rates(e, m.q) @ qd for e in row] for row in body.J])
        force = val(body.mass) * (Jn @ qdd + Jdot @ qd)
        total += Jn.T @ force
        size += np.abs(Jn.T) @ np.abs(force)
        if body.W is not None and body.I is not None and body.omega is not None:
            Wn = np.array([[val(e) for e in row] for row in body.W])
            In = np.array([[val(e) for e in row] for row in body.I])
            on = np.array([val(e) for e in body.omega])
            ond = np.array([rates(e, m.q) @ qd + rates(e, m.qd) @ qdd for e in body.omega])
            torque = In @ ond + np.cross(on, In @ on)
            total += Wn.T @ torque
            size += np.abs(Wn.T) @ np.abs(torque)
    ref = [A.evaluate(e, pt) for e in canonical_inertial]
    return all(abs(total[k] - v) <= 1e-9 * (size[k] + s + 1e-300) for k, (v, s) in enumerate(ref))


def dalembert(w: Work) -> list:
    """Σ (F_i − d/dt(m_i v_i))·δr_i = 0 split per coordinate; checked against M q̈ + C q̇."""
    m, d, n = w.m, w.d, w.m.n
    if m.kinetic_energy is not None:
        d.checks.dalembert_matches = None
        return [new_step(
            "dalembert", "D'Alembert's principle",
            r"D'Alembert's principle says the virtual work of applied plus inertia forces vanishes for "
            r"every admissible $\delta q$. This model gives its kinetic energy directly, so the "
            r"per-body inertia forces are not available; the energy route below gives the same balance.",
        )]
    A, Mx, Cx = w.alg, w.x.Mx, w.x.Cx
    ci = [A.sum([*(A.scale(Mx[k][j], m.qdd[j]) for j in range(n)), *(A.scale(Cx[k][j], m.qd[j]) for j in range(n))]) for k in range(n)]
    exact = A.exact_products and sum(A.nterms(e) for row in Mx for e in row) <= DALEMBERT_EXACT_MAX_TERMS
    if exact:
        ok = _dalembert_exact(w, ci)
    elif A.evaluates:
        ok = _dalembert_numeric(w, ci)
    else:
        ok = dalembert_check(m, d, sp.Matrix([A.back(e) for e in ci]))
    d.checks.dalembert_matches = ok
    balance = [w.shown(e) for e in ci]
    eqs = [eq("dalembert", r"\sum_i \left(F_i - \frac{d}{dt}(m_i v_i)\right)^{\top} \delta r_i + \sum_i \left(T_i - \frac{d}{dt}(I_i\omega_i)\right)^{\top}\delta\theta_i", sp.Integer(0))]
    Qg = d.gravity_generalized_force if d.gravity_generalized_force is not None else sp.zeros(n, 1)  # set by generalized_forces
    for k in range(n):
        rhs_k = Qg[k] + d.external_forces[k] + (m.inputs[k] if d.inputs_direct else 0) + w.x.constraint_force[k]
        eqs.append(eq(
            f"inertia_{k + 1}", rf"\sum_i m_i a_i^\top \frac{{\partial r_i}}{{\partial {latex_name(str(m.q[k]))}}} + \dots", balance[k],
            f"equals the applied generalized force on ${latex_name(str(m.q[k]))}$: ${sp.latex(rhs_k, symbol_names=m.latex_names)}$",
        ))
    text = (
        r"D'Alembert adds the inertia force $-\frac{d}{dt}(m_i v_i)$ of every mass to the applied "
        r"forces; the total virtual work of these effective forces is zero for every admissible "
        r"$\delta q$. The $\delta r_i$ are not independent, but the $\delta q_k$ are, so the sum "
        r"splits into one balance per coordinate: the generalized inertia force "
        r"$\sum_i m_i a_i^\top \partial r_i/\partial q_k$ (plus the rotational part) equals the "
        r"generalized applied force on $q_k$. Computed here directly from the accelerations, it "
        r"equals $M\ddot q + C\dot q$ from the energy route"
        + ((" (checked: identical, term by term)." if exact else " (checked at random configurations).") if ok else " (the check FAILED).")
    )
    return [new_step("dalembert", "D'Alembert's principle", text, eqs)]
