"""The energy steps: the kinetic energy and M(q) (computed body by body in the algebra), the
Christoffel symbols, C(q, q̇), and g(q) with the dissipation and constraint forces."""

from __future__ import annotations

from typing import Any

import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.symbolic.algebra import AGREES_TOLERANCE, ExprAlgebra
from lagrangelab.core.symbolic.shown import is_zero_form
from lagrangelab.core.symbolic.simplify import (
    is_zero,
    textbook,
    textbook_matrix,
)
from lagrangelab.core.symbolic.steps_work import BodyElements, Work, eq, new_step
from lagrangelab.core.symbolic.tree_values import tree_value

#: past this many terms in M (its n² entries in the ring), K from the velocities is compared with
#: ½ q̇ᵀ M q̇ at three random states, not expanded in the ring again: the expansion repeats the
#: products of M itself (the Panda, 9 coordinates, about 20 000 terms: 1.3 s CPU of 21)
KINETIC_EXACT_MAX_TERMS = 8000


def kinetic_energy(w: Work) -> list:
    """K = Σ ½ m_i v_iᵀ v_i + ½ ω_bᵀ I_b ω_b per body (or K as given), and M(q)."""
    m = w.m
    eqs = _given_kinetic_energy(w) if m.kinetic_energy is not None else _body_kinetic_energy(w)
    return [new_step(
        "kinetic_energy", "Kinetic energy",
        r"Each body contributes the translation of its centre of mass, "
        r"$\tfrac12 m_i v_i^\top v_i$ with $v_i = J_i\dot q$, and its rotation about the centre of "
        r"mass, $\tfrac12 \omega_b^\top I_b\,\omega_b$, with the body-frame angular velocity from "
        r"$S(\omega_b) = R^\top \dot R$.",
        eqs,
    )]


def _given_kinetic_energy(w: Work) -> list:
    m, d, A = w.m, w.d, w.alg
    qdvec = sp.Matrix(m.qd)
    K = w.tb(m.kinetic_energy)
    M = textbook_matrix(sp.hessian(K, m.qd), w.collect_by)
    if (M.free_symbols & (set(m.qd) | set(m.qdd))) or not is_zero(K - (qdvec.T * M * qdvec)[0, 0] / 2):
        raise ModelError(
            "bad_shape",
            "The kinetic energy must be a quadratic form ½ q̇ᵀ M(q) q̇ of the rates (no linear or "
            "constant terms in the rates).",
            "model.kinetic_energy",
        )
    d.kinetic_energy, d.mass_matrix = K, M
    w.x.K = A.to(K)
    w.x.Mx = [[A.to(M[i, j]) for j in range(m.n)] for i in range(m.n)]
    return [eq("K", "K", K, "given by the model")]


def _body_kinetic_energy(w: Work) -> list:
    """Per body M_i = m_i J_iᵀ J_i + W_iᵀ I_i W_i, in the algebra (the products are the real work
    of the simplification), and K_i = ½ q̇ᵀ M_i q̇; checked against ½ m v·v + ½ ωᵀ I ω (a quadratic
    form is fixed by its values, so this also makes M its Hessian): identically in a ring, at
    random states on expression trees."""
    m, d, n, A = w.m, w.d, w.m.n, w.alg
    qd = m.qd
    eqs, K_terms = [], []
    Mx = [[A.zero] * n for _ in range(n)]
    for idx, b in enumerate(m.bodies):
        Mi = _body_mass_matrix(A, body_elements(w, idx), n)
        for i in range(n):
            for j in range(i, n):
                Mx[i][j] = Mx[i][j] + Mi[i][j]
                Mx[j][i] = Mx[i][j]
        Kb = A.sum([A.scale(Mi[i][j], qd[i] * qd[j] * (1 if i == j else 2) / 2) for i in range(n) for j in range(i, n)])
        K_terms.append(Kb)
        eqs.append(eq(f"K_{b.name}", rf"K_{{\mathrm{{{b.name}}}}}", w.shown(Kb)))
    Kx = w.x.K = A.sum(K_terms)
    K = w.show(Kx)
    eqs.append(eq("K", "K", K))
    terms = sum(A.nterms(e) for row in Mx for e in row)
    exact = None if terms <= KINETIC_EXACT_MAX_TERMS else False
    ke_ok = A.agrees(lambda: _velocities_kinetic_energy(w), Kx, K, lambda point: _velocities_kinetic_energy_at(w, point), exact=exact)
    w.x.ke_sampled = exact is False and A.evaluates and not w.floating
    d.checks.kinetic_energy_matches_velocities = ke_ok
    d.checks.mass_matrix_constructions_agree = ke_ok
    d.kinetic_energy = K
    d.mass_matrix = d.mass_matrix_jacobian = sp.Matrix([[w.show(e) for e in row] for row in Mx])
    w.x.Mx = Mx
    return eqs


def _velocities_kinetic_energy(w: Work) -> sp.Expr:
    """K = Σ ½ m_i v_iᵀ v_i + ½ ω_bᵀ I_b ω_b with v_i = J_i q̇, as a tree (not expanded)."""
    m, d = w.m, w.d
    qdvec = sp.Matrix(m.qd)
    raw_K = sp.Integer(0)
    for b, J, om in zip(m.bodies, d.jacobians, d.omega_body):
        v = J * qdvec
        raw_K += b.mass * (v.T * v)[0, 0] / 2
        if om is not None and b.inertia is not None:
            raw_K += (om.T * b.inertia * om)[0, 0] / 2
    return raw_K


def _velocities_kinetic_energy_at(w: Work, point: dict[sp.Expr, float]) -> complex:
    """The value of :func:`_velocities_kinetic_energy` at ``point``, from the values of J_i,
    ω_b, m_i and I_b there (:func:`.tree_values.tree_value`; no tree of K built)."""
    m, d = w.m, w.d
    memo: dict[sp.Basic, complex] = {}

    def at(e: sp.Expr) -> complex:
        return tree_value(e, point, memo)

    qd = [at(s) for s in m.qd]
    total = 0j
    for b, J, om in zip(m.bodies, d.jacobians, d.omega_body):
        v = [sum((at(J[r, c]) * qd[c] for c in range(J.cols)), 0j) for r in range(J.rows)]
        total += at(b.mass) * sum(x * x for x in v) / 2
        if om is not None and b.inertia is not None:
            w_b = [at(x) for x in om]
            total += sum(w_b[r] * at(b.inertia[r, c]) * w_b[c] for r in range(3) for c in range(3)) / 2
    return total


def body_elements(w: Work, i: int) -> BodyElements:
    """Body i in the algebra, converted once per derivation (the mass matrix and D'Alembert's
    check both use it)."""
    cache = w.x.bodies
    if i not in cache:
        A, n, b = w.alg, w.m.n, w.m.bodies[i]
        J, W, om = w.d.jacobians[i], w.d.body_rates[i], w.d.omega_body[i]
        e = BodyElements(A.to(b.mass), [[A.to(J[r, c]) for c in range(n)] for r in range(3)])
        if W is not None and b.inertia is not None:
            e.W = [[A.to(W[r, c]) for c in range(n)] for r in range(3)]
            e.I = [[A.to(b.inertia[r, c]) for c in range(3)] for r in range(3)]
            e.omega = [A.to(x) for x in om] if om is not None else None
        cache[i] = e
    return cache[i]


def _body_mass_matrix(A: ExprAlgebra, e: BodyElements, n: int) -> list[list[Any]]:
    """M_i = m_i J_iᵀ J_i + W_iᵀ I_i W_i in the algebra (upper triangle computed, mirrored)."""
    Jr, mass, Wr, Ir = e.J, e.mass, e.W, e.I
    rot = None  # (W, I W) of a rotating body
    if Wr is not None and Ir is not None:
        rot = Wr, [[A.sum(A.mul(Ir[a][k], Wr[k][j]) for k in range(3) if Ir[a][k] and Wr[k][j]) for j in range(n)] for a in range(3)]
    out = [[A.zero] * n for _ in range(n)]
    for i in range(n):
        for j in range(i, n):
            x = A.mul(mass, A.sum(A.mul(Jr[r][i], Jr[r][j]) for r in range(3) if Jr[r][i] and Jr[r][j]))
            if rot is not None:
                W, IW = rot
                x = x + A.sum(A.mul(W[a][i], IW[a][j]) for a in range(3) if W[a][i] and IW[a][j])
            out[i][j] = out[j][i] = x
    return out


def mass_matrix(w: Work) -> list:
    """M_ij = ∂²K/∂q̇_i∂q̇_j, and Σ J_iᵀ m_i J_i + W_iᵀ I_i W_i."""
    d = w.d
    eqs = [eq("M", "M(q)", d.mass_matrix, r"$M_{ij} = \partial^2 K/\partial\dot q_i\partial\dot q_j$")]
    if d.mass_matrix_jacobian is not None:
        eqs.append(eq("M_jacobian", r"\sum_i J_i^\top m_i J_i + W_i^\top I_i W_i", d.mass_matrix_jacobian))
    text = (
        r"$K$ is a quadratic form in the rates, $K = \tfrac12\dot q^\top M(q)\,\dot q$, so "
        r"$M_{ij} = \partial^2 K/\partial\dot q_i\partial\dot q_j$. The same matrix comes from the "
        r"Jacobians: $M = \sum_i J_i^\top m_i J_i + W_i^\top I_i W_i$"
    )
    if d.mass_matrix_jacobian is not None:
        text += " — both constructions agree here" if d.checks.mass_matrix_constructions_agree else " — the two constructions DISAGREE"
        text += (f" (K from the velocities against ½ q̇ᵀ M q̇ at three random states, to {AGREES_TOLERANCE:g} of the size of "
                 f"the terms: M has over {KINETIC_EXACT_MAX_TERMS} terms, and expanding K again would repeat its products)."
                 if w.x.ke_sampled else ".")
    else:
        text += "; this model gives K directly, so only the Hessian construction applies."
    return [new_step("mass_matrix", "The mass matrix M(q)", text, eqs)]


def christoffel(w: Work) -> list:
    """c_ijk = ½(∂M_kj/∂q_i + ∂M_ki/∂q_j − ∂M_ij/∂q_k)."""
    m, n, A = w.m, w.m.n, w.alg
    Mx = w.x.Mx
    half = sp.Rational(1, 2)
    dM = w.x.dM = []
    for qi in m.q:  # ∂M/∂q_i, symmetric like M
        D = [[A.zero] * n for _ in range(n)]
        for k in range(n):
            for j in range(k, n):
                D[k][j] = D[j][k] = A.diff(Mx[k][j], qi)
        dM.append(D)
    cx = w.x.cx = [[[A.zero] * n for _ in range(n)] for _ in range(n)]
    for i in range(n):
        for j in range(i, n):
            for k in range(n):
                cx[i][j][k] = cx[j][i][k] = A.scale(dM[i][k][j] + dM[j][k][i] - dM[k][i][j], half)
    shown = [[[w.shown(cx[i][j][k]) if j >= i else None for k in range(n)] for j in range(n)] for i in range(n)]
    c = w.hold("christoffel", [[[shown[min(i, j)][max(i, j)][k] for k in range(n)] for j in range(n)] for i in range(n)])
    eqs = [eq(f"c_{i + 1}{j + 1}{k + 1}", f"c_{{{i + 1}{j + 1}{k + 1}}}", c[i][j][k], f"$= c_{{{j + 1}{i + 1}{k + 1}}}$" if i != j else "")
           for i in range(n) for j in range(i, n) for k in range(n) if not is_zero_form(c[i][j][k])]
    text = (
        r"Christoffel symbols of the first kind, $c_{ijk} = \tfrac12\left(\frac{\partial M_{kj}}{\partial q_i} "
        r"+ \frac{\partial M_{ki}}{\partial q_j} - \frac{\partial M_{ij}}{\partial q_k}\right)$, "
        "symmetric in i and j. "
        + (f"{len(eqs)} of them (with i ≤ j) are non-zero for this model." if eqs else "All are zero: M is constant.")
    )
    return [new_step("christoffel", "Christoffel symbols", text, eqs)]


def coriolis(w: Work) -> list:
    """C_kj = Σ_i c_ijk q̇_i (the choice that makes Ṁ − 2C skew-symmetric)."""
    m, n, A = w.m, w.m.n, w.alg
    cx, qd = w.x.cx, m.qd
    Cx = w.x.Cx = [[A.sum(A.scale(cx[i][j][k], qd[i]) for i in range(n)) for j in range(n)] for k in range(n)]
    params = set(m.parameters)
    C = w.hold("coriolis_matrix", w.shown_matrix(Cx, params))
    Cqd = w.shown_matrix([[A.sum(A.scale(Cx[k][j], qd[j]) for j in range(n))] for k in range(n)])
    return [new_step(
        "coriolis", "Coriolis and centrifugal matrix",
        r"$C_{kj} = \sum_i c_{ijk}\,\dot q_i$. Terms in $\dot q_i^2$ are centrifugal, terms in "
        r"$\dot q_i\dot q_j$ ($i \ne j$) Coriolis. Other matrices give the same $C\dot q$; this "
        r"choice is the one that makes $\dot M - 2C$ skew-symmetric.",
        [eq("C", r"C(q, \dot q)", C), eq("Cqdot", r"C\dot q", Cqd)],
    )]


def gravity(w: Work) -> list:
    """g(q) = ∂V/∂q; also the dissipation's ∂D/∂q̇ and the constraint forces for the later steps."""
    m, d, A = w.m, w.d, w.alg
    gx = w.x.gx = [A.diff(w.x.V, qi) for qi in m.q]
    d.gravity_vector = sp.Matrix([w.show(e) for e in gx])
    d.potential_energy = w.show(w.x.V)
    Dx = A.to(m.dissipation)
    d.dissipation = w.show(Dx)
    damp_x = w.x.damp_x = [A.diff(Dx, qdi) for qdi in m.qd]
    d.damping_vector = sp.Matrix([w.show(e) for e in damp_x])
    _constraints(w)
    return [new_step(
        "gravity", "Gravity vector",
        r"$g(q) = \partial V/\partial q$: the generalized force the potential needs to be held against.",
        [eq("g", "g(q)", d.gravity_vector)],
    )]


def _constraints(w: Work) -> None:
    """A(q): ∂h/∂q of each holonomic constraint or the Pfaffian row; one multiplier each.

    When the constraints are outside the algebra (:attr:`.steps_work.Work.constraints_apart`: a
    square root of the state), an entry of A holding a root is kept as differentiated (expanding
    it would multiply out the root's products, and λ only multiplies it) and Aᵀλ stays a tree."""
    m, d = w.m, w.d
    A = None
    if m.constraints:
        rows = [sp.Matrix([[sp.diff(c.expr, qi) for qi in m.q]]) if c.kind == "holonomic" else c.row for c in m.constraints]
        tidy = _unless_root(set(m.q)) if w.constraints_apart else textbook
        A = d.constraint_matrix = sp.Matrix.vstack(*rows).applyfunc(tidy)
        d.multipliers = [m.symbols[c.name] for c in m.constraints]
    force = (A.T * sp.Matrix(d.multipliers)) if A is not None else sp.zeros(m.n, 1)
    w.x.constraint_force = force
    w.x.cfx = [w.alg.zero] * m.n if w.constraints_apart else [w.alg.to(e) for e in force]


def has_root(e: sp.Expr, state: set[sp.Symbol]) -> bool:
    """Whether ``e`` holds a non-integer power (a root) of an expression of the state."""
    return any(not p.exp.is_Integer and p.base.free_symbols & state for p in sp.sympify(e).atoms(sp.Pow))


def _unless_root(state: set[sp.Symbol]) -> Any:
    def tidy(e: sp.Expr) -> sp.Expr:
        return e if has_root(e, state) else textbook(e)
    return tidy
