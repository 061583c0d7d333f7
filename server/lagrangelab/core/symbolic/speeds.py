"""The equations of motion in generalized speeds ν, q̇ = P(q) ν, for any model that declares them.

Speeds are often not the rates of any coordinates (the mobile robot's sway v is no dq/dt):
they are quasi-velocities, and the Euler-Lagrange equation in ν alone misses terms. With
L*(q, ν) = L(q, P(q) ν), p = ∂L*/∂ν = M_ν ν and Q = P⁻¹, the Boltzmann-Hamel equations are

.. math::

    \\frac{d}{dt}\\frac{\\partial L^*}{\\partial \\nu_k}
    + \\sum_{j,l} \\gamma^l_{jk}\\,\\nu_j\\,p_l
    - \\sum_a P_{ak}\\frac{\\partial L^*}{\\partial q_a} = w_k,
    \\qquad
    \\gamma^l_{jk} = \\sum_{a,b} P_{ak} P_{bj}
        \\Big(\\frac{\\partial Q_{la}}{\\partial q_b} - \\frac{\\partial Q_{lb}}{\\partial q_a}\\Big)

(w = Pᵀ τ, the forces dual to ν). In matrix form M_ν ν̇ + C_ν(q, ν) ν + g_ν(q) = w with
M_ν = Pᵀ M P, g_ν = Pᵀ g and C_ν = C₁ + Γ(p): C₁ from the Christoffel symbols of M_ν taken
along the speed directions D_a = Σ_b P_ba ∂/∂q_b, and the gyroscopic Γ_kj = Σ_l γ^l_jk p_l,
skew-symmetric since γ^l_jk = −γ^l_kj. Hence Ṁ_ν − 2C_ν is skew-symmetric, as for q̇.

Constraints A(q) q̇ = 0 read B(q) ν = 0 with B = A P. Choosing dependent speeds (Kane) ν = S(q) η
with B S = 0 gives the reduced equations Sᵀ(M_ν ν̇ + C_ν ν + g_ν − w_applied) = 0, from which
the multipliers drop out, and the multipliers themselves from the dependent rows.

Each entry is computed as one fraction N/D of sin q, cos q (:mod:`.trig_fractions`; P of Euler-angle
rates holds 1/cos q₂ and tan q₂), and every zero test is exact there. Every identity is checked for the model at hand: the speed equations equal Pᵀ times the
Euler-Lagrange equations in q with q̇ = P ν substituted, Ṁ_ν − 2C_ν is skew, naive + missing is
the true equation, the reduced equations are free of λ.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.expressions import latex_name
from lagrangelab.core.model.model import Model
from lagrangelab.core.symbolic.kinematics import time_derivative
from lagrangelab.core.symbolic.records import Derivation, Equation, Step
from lagrangelab.core.symbolic.simplify import is_zero, tidy
from lagrangelab.core.symbolic.trig_fractions import TrigFractions

__all__ = ["SpeedsResult", "ReducedSpeeds", "derive_speeds", "speed_steps"]


@dataclass
class ReducedSpeeds:
    """Kane's reduction of a constrained model in speeds: ν = S(q) η with B(q) S = 0.

    ``inertial[k] = driving[k]`` are the reduced equations (one per independent speed);
    ``multipliers`` the λ solved from the dependent speeds' rows, in η, η̇.
    """

    constraint: sp.Matrix  # B = A P, c×n
    independent: list[int]
    dependent: list[int]
    null_space: sp.Matrix  # S, n×(n−c)
    inertial: list[sp.Expr]
    driving: list[sp.Expr]
    multipliers: list[sp.Expr]
    mass_matrix: sp.Matrix  # Sᵀ M_ν S
    bias: sp.Matrix  # the rest of the inertial side, at η̇ = 0
    checks: dict[str, bool] = field(default_factory=dict)


@dataclass
class SpeedsResult:
    """The equations of motion of a model in its speeds (see the module docstring)."""

    nu: list[sp.Symbol]
    nu_dot: list[sp.Symbol]
    inputs: list[sp.Symbol]  # w: the names of the forces dual to ν
    map: sp.Matrix  # P(q)
    inverse_map: sp.Matrix  # Q = P⁻¹
    rates: sp.Matrix  # q̇ = P ν
    accelerations: sp.Matrix  # q̈ = Ṗ ν + P ν̇
    lagrangian: sp.Expr  # L*(q, ν)
    mass_matrix: sp.Matrix  # M_ν
    coriolis_matrix: sp.Matrix  # C_ν = C₁ + Γ
    gyroscopic: sp.Matrix  # Γ(p)
    gravity_vector: sp.Matrix  # g_ν
    damping: sp.Matrix  # Pᵀ ∂D/∂q̇ at q̇ = P ν
    applied: sp.Matrix  # Pᵀ(τ + Q + Aᵀλ) in ν (w itself when the inputs act directly)
    equations: list[sp.Expr]  # k-th: M_ν ν̇ + C_ν ν + g_ν + damping, equal to applied[k]
    naive: list[sp.Expr]  # d/dt ∂L*/∂ν alone
    missing: list[sp.Expr]  # equations − naive
    inputs_direct: bool
    reduced: ReducedSpeeds | None = None
    checks: dict[str, bool] = field(default_factory=dict)

    def substitution(self, model: Model) -> dict[sp.Symbol, sp.Expr]:
        """q̇ → P ν and q̈ → Ṗ ν + P ν̇: an expression of the rates written in the speeds."""
        return dict(zip(model.qd, self.rates)) | dict(zip(model.qdd, self.accelerations))


def _matrix(rows: int, cols: int, f: Any) -> sp.Matrix:
    return sp.Matrix(rows, cols, lambda i, j: f(i, j))


def _directional(P: sp.Matrix, q: list[sp.Symbol], e: Any, a: int) -> Any:
    """D_a e = Σ_b P_ba ∂e/∂q_b: the derivative of e along the a-th speed direction."""
    return sum((P[b, a] * sp.diff(e, q[b]) for b in range(len(q)) if P[b, a] != 0), sp.Integer(0) * e)


def _hamel(P: sp.Matrix, Q: sp.Matrix, q: list[sp.Symbol], p: sp.Matrix, tb: Any) -> sp.Matrix:
    """Γ_kj = Σ_l γ^l_jk p_l with γ^l_jk = Σ_ab P_ak P_bj (∂Q_la/∂q_b − ∂Q_lb/∂q_a)."""
    n = len(q)
    dQ = [Q.diff(qb) for qb in q]  # dQ[b][l, a] = ∂Q_la/∂q_b
    curl = [[[dQ[b][l, a] - dQ[a][l, b] for b in range(n)] for a in range(n)] for l in range(n)]

    def gamma(l: int, j: int, k: int) -> sp.Expr:
        return sp.Add(*[P[a, k] * P[b, j] * curl[l][a][b] for a in range(n) for b in range(n)
                        if curl[l][a][b] != 0 and P[a, k] != 0 and P[b, j] != 0])

    return _matrix(n, n, lambda k, j: tb(sp.Add(*[gamma(l, j, k) * p[l] for l in range(n)])) if j != k else sp.Integer(0))


def _christoffel_matrix(M: sp.Matrix, P: sp.Matrix, q: list[sp.Symbol], nu: list[sp.Symbol], tb: Any) -> sp.Matrix:
    """C₁_kj = Σ_i ½(D_i M_kj + D_j M_ki − D_k M_ij) ν_i, and zero when M_ν is constant."""
    n = len(q)
    if not (M.free_symbols & set(q)):
        return sp.zeros(n, n)
    DM = [_directional(P, q, M, a) for a in range(n)]
    half = sp.Rational(1, 2)
    return _matrix(n, n, lambda k, j: tb(sp.Add(*[half * (DM[i][k, j] + DM[j][k, i] - DM[k][i, j]) * nu[i] for i in range(n)])))


def _skew(N: sp.Matrix, zero: Any) -> bool:
    n = N.shape[0]
    return all(zero(N[i, j] + N[j, i]) for i in range(n) for j in range(i, n))


def _algebra(d: Derivation) -> tuple[Any, Any]:
    """(tb, zero): the tidy form and the exact zero test of the speed forms, in the fractions
    N/D of sin q, cos q (:mod:`.trig_fractions`) where an expression is one, else on trees."""
    m: Model = d.model
    s = m.speeds
    assert s is not None
    masses = sorted(m.mass_symbols, key=str)
    symbols: set[sp.Symbol] = set(m.qd) | set(m.qdd) | set(s.nu) | set(s.nu_dot) | set(s.inputs)
    symbols |= set(m.inputs) | set(d.multipliers) | d.lagrangian.free_symbols
    for mat in (s.map, d.mass_matrix, d.gravity_vector, d.external_forces, d.damping_vector):
        symbols |= mat.free_symbols
    if d.constraint_matrix is not None:
        symbols |= d.constraint_matrix.free_symbols
    fractions = TrigFractions(list(m.q), sorted(symbols - set(m.q), key=str))

    def tb(e: Any) -> sp.Expr:
        out = fractions.tidy(e, masses)
        return tidy(e, masses) if out is None else out

    def zero(e: Any) -> bool:
        out = fractions.is_zero(e)
        return is_zero(e) if out is None else out

    return tb, zero


def derive_speeds(d: Derivation) -> SpeedsResult:
    """The speed form of the derivation ``d`` (a :class:`~.derivation.Derivation` of a model with
    ``speeds``): M_ν ν̇ + C_ν ν + g_ν = w, the naive d/dt ∂L*/∂ν and what it misses, and Kane's
    reduced equations when the model has constraints.
    """
    m: Model = d.model
    s = m.speeds
    assert s is not None
    n, q = m.n, list(m.q)
    tb, zero = _algebra(d)
    P, nu, nud = s.map, sp.Matrix(s.nu), sp.Matrix(s.nu_dot)
    det = tb(P.det())
    Q = (P.adjugate() / det).applyfunc(tb)
    rates = (P * nu).applyfunc(tb)
    Pdot = sum((P.diff(qa) * rates[a] for a, qa in enumerate(q)), sp.zeros(n, n))
    acc = (Pdot * nu + P * nud).applyfunc(tb)
    sub = dict(zip(m.qd, rates)) | dict(zip(m.qdd, acc))

    M_nu = (P.T * d.mass_matrix * P).applyfunc(tb)
    p = (M_nu * nu).applyfunc(tb)
    gyro = _hamel(P, Q, q, p, tb)
    C_nu = (_christoffel_matrix(M_nu, P, q, s.nu, tb) + gyro).applyfunc(tb)
    g_nu = (P.T * d.gravity_vector).applyfunc(tb)
    damping = (P.T * d.damping_vector.xreplace(sub)).applyfunc(tb)
    equations = [tb(e) for e in (M_nu * nud + C_nu * nu + g_nu + damping)]

    lagrangian = tb(d.lagrangian.xreplace(sub))
    naive = [tb(e) for e in time_derivative(p, q + list(s.nu), list(rates) + list(s.nu_dot))]
    missing = [tb(t - a) for t, a in zip(equations, naive)]

    # the applied side: w itself for direct inputs, else Pᵀ(Q + Aᵀλ) in ν
    tau = sp.Matrix(m.inputs[:n]) if d.inputs_direct else sp.zeros(n, 1)
    lam = sp.Matrix(d.multipliers) if d.multipliers else sp.zeros(0, 1)
    constraint_force = d.constraint_matrix.T * lam if d.constraint_matrix is not None else sp.zeros(n, 1)
    applied = (P.T * (tau + d.external_forces + constraint_force)).xreplace(sub).applyfunc(tb)
    if d.inputs_direct:
        applied = (sp.Matrix(s.inputs) + P.T * (d.external_forces + constraint_force).xreplace(sub)).applyfunc(tb)

    reference = P.T * sp.Matrix([d.time_derivative[k] - d.partial_q[k] + d.damping_vector[k] for k in range(n)]).xreplace(sub)
    Mdot = sum((_directional(P, q, M_nu, a) * s.nu[a] for a in range(n)), sp.zeros(n, n))
    checks = {
        "reproduces_equations": all(zero(e - r) for e, r in zip(equations, reference)),
        "mdot_minus_2c_skew_symmetric": _skew(Mdot - 2 * C_nu, zero),
        "gyroscopic_skew_symmetric": _skew(gyro, zero),
        "mass_matrix_symmetric": all(zero(M_nu[i, j] - M_nu[j, i]) for i in range(n) for j in range(i, n)),
        "naive_plus_missing": all(zero(a + b - t) for a, b, t in zip(naive, missing, equations)),
    }
    result = SpeedsResult(
        nu=list(s.nu), nu_dot=list(s.nu_dot), inputs=list(s.inputs), map=P, inverse_map=Q, rates=rates,
        accelerations=acc, lagrangian=lagrangian, mass_matrix=M_nu, coriolis_matrix=C_nu, gyroscopic=gyro,
        gravity_vector=g_nu, damping=damping, applied=applied, equations=equations, naive=naive,
        missing=missing, inputs_direct=d.inputs_direct, checks=checks,
    )
    if d.constraint_matrix is not None:
        result.reduced = _reduce(d, result, tb, zero)
    return result


def _dependent_speeds(B: sp.Matrix, q: list[sp.Symbol], tb: Any) -> list[int]:
    """c speeds whose columns of B form an invertible minor, constant minors first (Kane's
    dependent speeds; the mobile robot's no-side-slip row B = (0, 1, 0) picks the sway v)."""
    c, n = B.shape
    best = None
    for cols in itertools.combinations(reversed(range(n)), c):
        det = tb(B[:, list(cols)].det())
        if det == 0:
            continue
        if not (det.free_symbols & set(q)):
            return sorted(cols)
        best = best or sorted(cols)
    if best is None:
        raise ModelError("bad_shape", "The constraints in the speeds are dependent: no speeds can be solved for.",
                         "model.constraints")
    return best


def _reduce(d: Any, r: SpeedsResult, tb: Any, zero: Any) -> ReducedSpeeds:
    """ν = S η (η the independent speeds), Sᵀ(equations − applied) = 0 and λ from the rest."""
    m: Model = d.model
    q, n = list(m.q), m.n
    B = (d.constraint_matrix * r.map).applyfunc(tb)
    c = B.shape[0]
    dep = _dependent_speeds(B, q, tb)
    ind = [k for k in range(n) if k not in dep]
    Bd, Bi = B[:, dep], B[:, ind]
    solved = (-(Bd.adjugate() / tb(Bd.det())) * Bi).applyfunc(tb)  # ν_d = solved · η
    S = sp.zeros(n, len(ind))
    for col, k in enumerate(ind):
        S[k, col] = 1
    for row, k in enumerate(dep):
        S[k, :] = solved[row, :]
    eta, eta_dot = sp.Matrix([r.nu[k] for k in ind]), sp.Matrix([r.nu_dot[k] for k in ind])
    nu_eta = S * eta
    rates = r.map * nu_eta
    Sdot = sum((S.diff(qa) * rates[a] for a, qa in enumerate(q)), sp.zeros(*S.shape))
    nud_eta = S * eta_dot + Sdot * eta
    sub = dict(zip(r.nu, nu_eta)) | dict(zip(r.nu_dot, nud_eta))
    lam = list(d.multipliers)
    no_lam = {x: 0 for x in lam}
    inertial_full = sp.Matrix(r.equations).xreplace(sub)
    driving_full = r.applied.xreplace(sub)
    inertial = [tb(e) for e in S.T * inertial_full]
    driving = [tb(e) for e in S.T * driving_full.xreplace(no_lam)]
    projected = [tb(e) for e in S.T * (inertial_full - driving_full)]
    # the dependent rows: B_dᵀ λ = (equations − applied without λ) on those rows
    rest = sp.Matrix([inertial_full[k] - driving_full.xreplace(no_lam)[k] for k in dep])
    lam_sol = [tb(e) for e in (Bd.T.adjugate() / tb(Bd.T.det())) * rest] if c else []
    M_red = sp.Matrix([[tb(sp.diff(e, a)) for a in eta_dot] for e in inertial])
    bias = sp.Matrix([tb(e.xreplace({a: 0 for a in eta_dot})) for e in inertial])
    checks = {
        "null_space_annihilates_constraint": all(zero(e) for e in B * S),
        "projection_free_of_multiplier": not any(e.has(*lam) for e in projected) if lam else True,
        "projection_agrees": all(zero(p - (a - b)) for p, a, b in zip(projected, inertial, driving)),
        "reduced_form_agrees": all(zero(e) for e in (M_red * eta_dot + bias - sp.Matrix(inertial))),
    }
    return ReducedSpeeds(constraint=B, independent=ind, dependent=dep, null_space=S, inertial=inertial,
                         driving=driving, multipliers=lam_sol, mass_matrix=M_red, bias=bias, checks=checks)


# ---- steps and JSON ---------------------------------------------------------------------------

_eq = Equation.named


def _flag(ok: bool, what: str) -> str:
    return f"{what} (checked)." if ok else f"{what}: the check FAILED."


def speed_steps(d: Derivation) -> list[Step]:
    """The ``speeds`` step (and ``speeds_reduced`` for a constrained model) of a derivation."""
    r: SpeedsResult = d.extensions["speeds"]
    m: Model = d.model
    c = r.checks
    names = [str(x) for x in r.nu]
    rates = [_eq(f"{q}_dot", e, "", rf"\dot{{{latex_name(str(q))}}}") for q, e in zip(m.q, r.rates)]
    eqs = rates + [_eq("M_nu", r.mass_matrix, "M_ν = Pᵀ M P", r"M_\nu"),
                   _eq("C_nu", r.coriolis_matrix, "C_ν = C₁ + Γ(p)", r"C_\nu")]
    if any(e != 0 for e in r.gravity_vector):
        eqs.append(_eq("g_nu", r.gravity_vector, "g_ν = Pᵀ g", r"g_\nu"))
    eqs += [_eq(str(w), e, f"= {a}" if a != w else "") for w, e, a in zip(r.inputs, r.equations, r.applied)]
    text = (
        f"The model moves in the speeds ν = ({', '.join(names)}), with q̇ = P(q) ν: "
        r"$\dot q = P(q)\,\nu$ and $\ddot q = \dot P\nu + P\dot\nu$. A speed need not be the rate of any "
        r"coordinate (it is a quasi-velocity), so the Euler-Lagrange equation cannot be applied to it "
        r"as if it were $\dot q$. Its forces are the $w$ whose virtual power matches, "
        r"$w^\top\nu = \tau^\top\dot q$, so $w = P^\top\tau$. Multiplying the equations in $q$ by $P^\top$ "
        r"gives $M_\nu\dot\nu + C_\nu\nu + g_\nu = w$ with $M_\nu = P^\top M P$ and $g_\nu = P^\top g$; "
        r"$C_\nu$ collects the Christoffel terms of $M_\nu$ along the speed directions and the gyroscopic "
        r"part $\Gamma(p)$ of the Boltzmann-Hamel equations, built from the momenta $p = M_\nu\nu$ and the "
        r"way the speed directions fail to commute. "
        + _flag(c["reproduces_equations"], "These are the equations in q, multiplied by Pᵀ")
        + " " + _flag(c["mdot_minus_2c_skew_symmetric"], r"$\dot M_\nu - 2C_\nu$ is skew-symmetric")
    )
    naive = [_eq(f"naive_{w}", e, "d/dt ∂L/∂ν alone", rf"\left.{latex_name(str(w))}\right|_{{\mathrm{{naive}}}}")
             for w, e in zip(r.inputs, r.naive)]
    missing = [_eq(f"missing_{w}", e, "true − naive", rf"\Delta {latex_name(str(w))}") for w, e in zip(r.inputs, r.missing)]
    naive_text = (
        r"Treating the speeds as ordinary rates and writing only $\frac{d}{dt}\frac{\partial L}{\partial\nu}$ "
        r"gives $M_\nu\dot\nu + \dot M_\nu\nu$ and loses the terms listed below: those of $-P^\top\partial L/\partial q$ "
        r"and the gyroscopic $\Gamma(p)\,\nu$. "
        + _flag(c["naive_plus_missing"], "Adding them back gives the true equations")
    )
    steps = [Step("speeds", "Equations in the speeds", text, eqs),
             Step("speeds_naive", "What d/dt ∂L/∂ν alone misses", naive_text, naive + missing)]
    if r.reduced is not None:
        steps.append(_reduced_step(d, r, r.reduced))
    return steps


def _reduced_step(d: Derivation, r: SpeedsResult, red: ReducedSpeeds) -> Step:
    ind = [str(r.nu[k]) for k in red.independent]
    dep = [str(r.nu[k]) for k in red.dependent]
    c = red.checks
    text = (
        r"The constraints $A(q)\dot q = 0$ read $B(q)\nu = 0$ with $B = AP$. Solving them for the dependent "
        f"speeds ({', '.join(dep)}) in the independent ones ({', '.join(ind)}) gives ν = S(q) η with B S = 0 "
        r"(Kane's choice of speeds). Multiplying the speed equations by $S^\top$ removes the multipliers, since "
        r"$S^\top B^\top\lambda = (BS)^\top\lambda = 0$"
        + (" (checked)" if c["projection_free_of_multiplier"] else " (check FAILED)")
        + "; what remains is one equation per independent speed. The dependent rows then give the multipliers. "
        + _flag(c["reduced_form_agrees"], "The reduced equations are linear in η̇ with the mass matrix Sᵀ M_ν S")
    )
    w_ind = [str(r.inputs[k]) for k in red.independent]
    eqs = [_eq("B", red.constraint, "B = A P", "B"), _eq("S", red.null_space, "ν = S η")]
    eqs += [_eq(w, e, f"= {drv}") for w, e, drv in zip(w_ind, red.inertial, red.driving)]
    eqs += [_eq(str(lam), e, "from the dependent speeds") for lam, e in zip(d.multipliers, red.multipliers)]
    return Step("speeds_reduced", "Constraints by the choice of speeds", text, eqs)


#END
