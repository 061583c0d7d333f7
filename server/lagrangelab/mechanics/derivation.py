"""The step-by-step Euler-Lagrange derivation of a model.

:func:`derive_equations` runs the textbook pipeline, each stage a step a student can read:

kinematics r_i(q) → Jacobians and virtual displacements δr_i = J_i δq → generalized forces
τ = Σ J_iᵀ F_i + Σ (∂ω_i/∂q̇)ᵀ T_i → D'Alembert Σ (F_i − d/dt(m_i v_i))·δr_i = 0 → kinetic energy
K = Σ ½ m_i v_iᵀ v_i + ½ ω_bᵀ I_b ω_b → potential V = −Σ m_i g·r_i + V_extra → L = K − V → the
three parts of τ_k = d/dt ∂L/∂q̇_k − ∂L/∂q_k (+ ∂D/∂q̇_k) → M(q) (as ∂²K/∂q̇_i∂q̇_j and as
Σ J_iᵀ m_i J_i + W_iᵀ I_i W_i) → Christoffel symbols c_ijk = ½(∂M_kj/∂q_i + ∂M_ki/∂q_j −
∂M_ij/∂q_k) → C_kj = Σ_i c_ijk q̇_i → g = ∂V/∂q → M q̈ + C q̇ + g = τ → Ṁ − 2C skew → Y Θ = τ.

Every result is simplified with :func:`~.simplify.textbook` and every claimed identity (the two
mass matrices agree, the canonical form equals the Euler-Lagrange equations, ...) is checked,
not assumed.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from .errors import ModelError
from .expressions import latex_name
from .kinematics import angular_velocity_body, body_rate_matrix, jacobian, time_derivative
from .model import Model
from .properties import is_symmetric, positive_definite, skew_symmetric
from .regressor import base_parameters, regressor
from .simplify import (
    display,
    factor_groups,
    is_zero,
    numerically_zero,
    scale,
    textbook,
    textbook_matrix,
    trig_expand,
)

__all__ = ["Derivation", "Step", "derive_equations", "STEP_IDS"]

STEP_IDS = (
    "kinematics", "virtual_displacements", "generalized_forces", "dalembert", "kinetic_energy",
    "potential_energy", "lagrangian", "partial_qdot", "time_derivative", "partial_q",
    "euler_lagrange", "mass_matrix", "christoffel", "coriolis", "gravity", "canonical_form",
    "skew_symmetry", "regressor",
)


@dataclass
class Equation:
    """One displayed equation ``lhs = rhs``; ``rhs`` is an expression or a matrix."""

    lhs: str
    lhs_latex: str
    rhs: Any
    note: str = ""


@dataclass
class Step:
    id: str
    title: str
    text: str
    equations: list[Equation] = field(default_factory=list)
    seconds: float = 0.0


@dataclass
class Derivation:
    """All results of :func:`derive_equations` as sympy objects, with the steps."""

    model: Model
    jacobians: list[sp.Matrix] = field(default_factory=list)
    body_rates: list[sp.Matrix | None] = field(default_factory=list)
    omega_body: list[sp.Matrix | None] = field(default_factory=list)
    kinetic_energy: sp.Expr = sp.Integer(0)
    potential_energy: sp.Expr = sp.Integer(0)
    lagrangian: sp.Expr = sp.Integer(0)
    dissipation: sp.Expr = sp.Integer(0)
    partial_qdot: list[sp.Expr] = field(default_factory=list)
    time_derivative: list[sp.Expr] = field(default_factory=list)
    partial_q: list[sp.Expr] = field(default_factory=list)
    mass_matrix: sp.Matrix = field(default_factory=lambda: sp.zeros(0, 0))
    christoffel: list = field(default_factory=list)
    coriolis_matrix: sp.Matrix = field(default_factory=lambda: sp.zeros(0, 0))
    gravity_vector: sp.Matrix = field(default_factory=lambda: sp.zeros(0, 1))
    damping_vector: sp.Matrix = field(default_factory=lambda: sp.zeros(0, 1))
    external_forces: sp.Matrix = field(default_factory=lambda: sp.zeros(0, 1))
    constraint_matrix: sp.Matrix | None = None
    multipliers: list[sp.Symbol] = field(default_factory=list)
    inputs_direct: bool = True
    equations: list[sp.Expr] = field(default_factory=list)
    equations_rhs: list[sp.Expr] = field(default_factory=list)
    properties: dict[str, Any] = field(default_factory=dict)
    regressor_Y: sp.Matrix | None = None
    regressor_theta: sp.Matrix | None = None
    base_Y: sp.Matrix | None = None
    base_theta: sp.Matrix | None = None
    steps: list[Step] = field(default_factory=list)
    extras: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0

    def __getstate__(self) -> dict[str, Any]:
        """Pickle the results only: caches attached later (the compiled numeric core of
        :func:`.numeric.numeric_core`) stay in the process that built them."""
        return {k: v for k, v in self.__dict__.items() if not k.startswith("_")}

    @property
    def input_vector(self) -> sp.Matrix:
        """τ acting directly on the coordinates (zeros when the inputs enter through forces)."""
        n = self.model.n
        if self.inputs_direct:
            return sp.Matrix(self.model.inputs[:n])
        return sp.zeros(n, 1)

    @property
    def bias_vector(self) -> sp.Matrix:
        """h(q, q̇, t, u) = C q̇ + g + ∂D/∂q̇ − Q_ext, so that M q̈ + h = τ."""
        qd = sp.Matrix(self.model.qd)
        return self.coriolis_matrix * qd + self.gravity_vector + self.damping_vector - self.external_forces

    def step(self, step_id: str) -> Step:
        for s in self.steps:
            if s.id == step_id:
                return s
        raise KeyError(step_id)


def _delta(sym: sp.Symbol) -> sp.Symbol:
    return sp.Symbol(f"delta_{sym}", real=True)


def _random_state(symbols: list[sp.Symbol], seed: int) -> dict[sp.Symbol, sp.Float]:
    import random

    rng = random.Random(seed)
    return {s: sp.Float(rng.uniform(0.3, 1.7) * rng.choice([1, -1]), 30) for s in symbols}


def _dalembert_check(m: Model, d: Derivation, canonical_inertial: sp.Matrix, trials: int = 2) -> bool:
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
    for b, J, W, w in zip(m.bodies, d.jacobians, d.body_rates, d.omega_body):
        rot = None
        if W is not None and b.inertia is not None:
            rot = (W, w, time_derivative(w, q, qd, qdd))
        pieces.append((b, J, time_derivative(J, q, qd), rot))
    for trial in range(trials):
        point = _random_state(syms, 100 + trial)
        total = sp.zeros(m.n, 1)
        qdn, qddn = qdvec.xreplace(point), qddvec.xreplace(point)
        for b, J, Jdot, rot in pieces:
            Jn = J.xreplace(point)
            a = Jn * qddn + Jdot.xreplace(point) * qdn
            total += Jn.T * (b.mass.xreplace(point) * a)
            if rot is not None:
                W, w, wdot = rot
                Ib = b.inertia.xreplace(point)
                wn = w.xreplace(point)
                total += W.xreplace(point).T * (Ib * wdot.xreplace(point) + wn.cross(Ib * wn))
        ref = canonical_inertial.xreplace(point)
        scale = 1 + max(abs(sp.N(x)) for x in ref)
        if any(abs(sp.N(total[k] - ref[k], 30)) > 1e-15 * scale for k in range(m.n)):
            return False
    return True


def derive_equations(model: Model, on_step: Callable[[Step], None] | None = None) -> Derivation:
    """Derive the equations of motion of ``model`` step by step.

    The k-th entry of ``equations`` is the expression that equals the k-th input:

    .. math:: \\tau_k = \\frac{d}{dt}\\frac{\\partial L}{\\partial \\dot q_k}
              - \\frac{\\partial L}{\\partial q_k} + \\frac{\\partial D}{\\partial \\dot q_k} - Q_k

    with Q the generalized force of the model's ``forces`` and ``torques`` (when those involve
    the inputs, the right-hand side is 0 instead and the inputs enter through Q).

    ``on_step`` is called with each completed :class:`Step` (for progress streaming).

    >>> from lagrangelab.mechanics.builtin import load_builtin
    >>> d = derive_equations(load_builtin("pendulum"))
    >>> d.equations[0]
    g*l*m*sin(theta) + l**2*m*theta_ddot
    """
    start = time.perf_counter()
    d = Derivation(model=model)
    m = model
    q, qd, qdd, n = m.q, m.qd, m.qdd, m.n
    masses = sorted(m.mass_symbols, key=str)
    collect_by = masses

    def tb(e: sp.Expr) -> sp.Expr:
        return textbook(e, collect_by)

    def emit(step: Step, t0: float) -> None:
        step.seconds = time.perf_counter() - t0
        d.steps.append(step)
        if on_step is not None:
            on_step(step)

    qdvec, qddvec = sp.Matrix(qd), sp.Matrix(qdd)
    dq = sp.Matrix([_delta(s) for s in q])

    # ---- kinematics -------------------------------------------------------------------------
    t0 = time.perf_counter()
    text = (
        f"The configuration is q = ({', '.join(map(str, q))}). Forward kinematics gives the "
        "position of each centre of mass in the inertial frame as a function of q alone"
    )
    eqs = []
    for b in m.bodies:
        eqs.append(Equation(f"r_{b.name}", rf"r_{{\mathrm{{{b.name}}}}}", b.com))
        if b.planar:
            eqs.append(Equation(f"theta_{b.name}", rf"\theta_{{\mathrm{{{b.name}}}}}", b.angle, "the angle about $z$"))
        elif b.rotation is not None:
            eqs.append(Equation(f"R_{b.name}", rf"R_{{\mathrm{{{b.name}}}}}", b.rotation))
    if m.bodies:
        text += ", and the orientation of each body as an angle about z or a rotation matrix R(q)."
    else:
        text += "; this model gives its kinetic energy directly, so there are no bodies to place."
    emit(Step("kinematics", "Configuration and forward kinematics", text, eqs), t0)

    # ---- virtual displacements --------------------------------------------------------------
    t0 = time.perf_counter()
    eqs = []
    for b in m.bodies:
        J = jacobian(b.com, q)
        d.jacobians.append(J)
        eqs.append(Equation(f"J_{b.name}", rf"J_{{\mathrm{{{b.name}}}}}", J))
        eqs.append(Equation(f"delta_r_{b.name}", rf"\delta r_{{\mathrm{{{b.name}}}}}", (J * dq).applyfunc(sp.expand), r"$\delta r = J\,\delta q$"))
    emit(
        Step(
            "virtual_displacements",
            "Virtual displacements",
            r"A virtual displacement is a small change $\delta q$ of the coordinates, imagined at a "
            r"frozen instant. Every point moves consistently with the mechanism: "
            r"$\delta r_i = J_i(q)\,\delta q$ with $J_i = \partial r_i/\partial q$. The $\delta q_k$ "
            r"are independent even though the $\delta r_i$ are not.",
            eqs,
        ),
        t0,
    )

    # ---- angular velocities (needed by forces and energy) ----------------------------------
    for b in m.bodies:
        if b.planar:
            W = sp.Matrix([[0] * n, [0] * n, [sp.diff(b.angle, qi) for qi in q]])
            omega = W * qdvec
        elif b.rotation is not None:
            omega = angular_velocity_body(b.rotation, q, qd)
            W = body_rate_matrix(omega, qd)
        else:
            omega = W = None
        d.omega_body.append(omega)
        d.body_rates.append(W)

    # ---- generalized forces -----------------------------------------------------------------
    t0 = time.perf_counter()
    eqs = []
    V = sp.Integer(0)
    if m.gravity is not None:
        for b in m.bodies:
            V += -b.mass * (m.gravity.T * b.com)[0, 0]
    V = V + m.potential
    V = tb(V)
    Qg = sp.zeros(n, 1)
    if m.gravity is not None:
        for b, J in zip(m.bodies, d.jacobians):
            Qg += J.T * (b.mass * m.gravity)
        Qg = Qg.applyfunc(tb)
        eqs.append(Equation("Q_gravity", r"\tau_{\mathrm{gravity}} = \sum_i J_i^\top m_i \mathbf{g}", Qg))
    grav_check = all(is_zero(Qg[k] - sp.diff(V - m.potential, q[k]) * -1) for k in range(n))
    Q = sp.zeros(n, 1)
    for f in m.forces:
        Jp = jacobian(f.point, q)
        Q += Jp.T * f.force
    for tq in m.torques:
        b = next(b for b in m.bodies if b.name == tq.body)
        idx = m.bodies.index(b)
        omega_s = (b.rotation * d.omega_body[idx]) if b.rotation is not None else sp.zeros(3, 1)
        omega_s = omega_s.applyfunc(textbook)
        Q += omega_s.jacobian(qd).T * tq.torque
    Q = Q.applyfunc(tb)
    input_syms = set(m.inputs)
    d.inputs_direct = not (Q.free_symbols & input_syms)
    if d.inputs_direct and len(m.inputs) != n:
        raise ModelError(
            "bad_shape",
            f"The model has {n} coordinates but {len(m.inputs)} inputs; inputs act directly on the "
            "coordinates unless forces or torques use them.",
            "model.inputs",
        )
    d.external_forces = Q
    if m.forces or m.torques:
        eqs.append(Equation("Q_applied", r"Q = \sum_p J_p^\top F_p + \sum_i \left(\frac{\partial \omega_i}{\partial \dot q}\right)^\top T_i", Q))
    if d.inputs_direct:
        eqs.append(Equation("tau", r"\tau", sp.Matrix(m.inputs), "the inputs act directly on the coordinates"))
    text = (
        r"The virtual work of the applied forces is $\delta W = \sum_i F_i^\top \delta r_i = "
        r"\left(\sum_i J_i^\top F_i\right)^\top \delta q$, so the generalized force on coordinate "
        r"$k$ is $\tau_k = \sum_i (J_i^\top F_i)_k$, with torques entering through "
        r"$(\partial\omega_i/\partial\dot q)^\top T_i$. A generalized force need not be in "
        r"newtons; $\tau_k\,\delta q_k$ is always energy."
    )
    if m.gravity is not None:
        text += (
            r" Gravity does work too: its generalized force equals $-\partial V/\partial q$"
            + (" (checked for this model)." if grav_check else " (the check FAILED).")
        )
    d.extras["gravity_generalized_force"] = Qg
    d.extras["gravity_matches_potential"] = grav_check
    emit(Step("generalized_forces", "Virtual work and generalized forces", text, eqs), t0)

    # ---- kinetic energy (needed by D'Alembert's comparison) ---------------------------------
    t_ke = time.perf_counter()
    ke_eqs = []
    mm_agree: bool | None = None
    M_jac: sp.Matrix | None = None
    if m.kinetic_energy is not None:
        K = tb(m.kinetic_energy)
        ke_eqs.append(Equation("K", "K", K, "given by the model"))
        t_ke = time.perf_counter() - t_ke
        t_mm = time.perf_counter()
        M = textbook_matrix(sp.hessian(K, qd), collect_by)
        if (M.free_symbols & (set(qd) | set(qdd))) or not is_zero(K - (qdvec.T * M * qdvec)[0, 0] / 2):
            raise ModelError(
                "bad_shape",
                "The kinetic energy must be a quadratic form ½ q̇ᵀ M(q) q̇ of the rates (no linear or "
                "constant terms in the rates).",
                "model.kinetic_energy",
            )
    else:
        # Per body: M_i = m_i J_iᵀ J_i + W_iᵀ I_i W_i, product-to-sum'ed once (the real work of
        # the simplification), and K_i = ½ q̇ᵀ M_i q̇; sums of these expanded forms stay
        # expanded, so M and K only need their readable forms made.
        K_terms = []
        Mx = sp.zeros(n, n)
        for b, J, W in zip(m.bodies, d.jacobians, d.body_rates):
            Mi = b.mass * (J.T * J)
            if W is not None and b.inertia is not None:
                Mi += W.T * b.inertia * W
            Mi_x = sp.zeros(n, n)
            for i in range(n):
                for j in range(i, n):
                    Mi_x[i, j] = Mi_x[j, i] = trig_expand(Mi[i, j])
            Mx += Mi_x
            Kb_x = sp.Add(*[scale(Mi_x[i, j], qd[i] * qd[j] / 2) for i in range(n) for j in range(n)])
            Kb = display(Kb_x, collect_by)
            K_terms.append(Kb_x)
            ke_eqs.append(Equation(f"K_{b.name}", rf"K_{{\mathrm{{{b.name}}}}}", Kb))
        K = display(sp.Add(*K_terms), collect_by)
        ke_eqs.append(Equation("K", "K", K))
        # Independent check of K: ½ m v·v + ½ ω_bᵀ I_b ω_b from the raw velocities, at random states.
        raw_K = sp.Integer(0)
        for b, J, w in zip(m.bodies, d.jacobians, d.omega_body):
            v = J * qdvec
            raw_K += b.mass * (v.T * v)[0, 0] / 2
            if w is not None and b.inertia is not None:
                raw_K += (w.T * b.inertia * w)[0, 0] / 2
        # ½ q̇ᵀ M q̇ agreeing with the true K at random (q, q̇) makes M its Hessian in q̇: a
        # quadratic form is fixed by its values.
        ke_ok = numerically_zero(raw_K - K, trials=3)
        d.extras["kinetic_energy_matches_velocities"] = ke_ok
        t_ke = time.perf_counter() - t_ke
        t_mm = time.perf_counter()
        M_jac = M = Mx.applyfunc(lambda e: display(e, collect_by))
        mm_agree = ke_ok
    d.kinetic_energy = K
    d.mass_matrix = M
    t_mm = time.perf_counter() - t_mm

    # Everything below works on expanded, product-to-sum'ed forms ("…x"): sums and
    # derivatives of flat sums stay flat, so no further expand is needed; the readable forms
    # (collected by the masses) are made once for display.
    def disp(e: sp.Expr) -> sp.Expr:
        return display(e, collect_by)

    if m.kinetic_energy is not None:
        Mx = M.applyfunc(trig_expand)
    t_ch = time.perf_counter()
    dM = [Mx.diff(qi) for qi in q]
    half = sp.Rational(1, 2)
    cx = [[[sp.Add(*(scale(dM[i][k, j], half), scale(dM[j][k, i], half), scale(dM[k][i, j], -half))) for k in range(n)] for j in range(n)] for i in range(n)]
    c = [[[disp(cx[i][j][k]) for k in range(n)] for j in range(n)] for i in range(n)]
    d.christoffel = c
    t_ch = time.perf_counter() - t_ch
    t_co = time.perf_counter()
    Cx = sp.Matrix(n, n, lambda k, j: sp.Add(*[scale(cx[i][j][k], qd[i]) for i in range(n)]))
    params_set = set(m.parameters)
    C = Cx.applyfunc(lambda e: factor_groups(disp(e), params_set))
    d.coriolis_matrix = C
    t_co = time.perf_counter() - t_co
    t_g = time.perf_counter()
    Vx = trig_expand(V)
    gx = sp.Matrix([sp.diff(Vx, qi) for qi in q])
    gvec = gx.applyfunc(disp)
    d.gravity_vector = gvec
    d.potential_energy = V
    Dx = trig_expand(m.dissipation) if m.dissipation != 0 else sp.Integer(0)
    D = disp(Dx)
    d.dissipation = D
    damp_x = sp.Matrix([sp.diff(Dx, qdi) for qdi in qd])
    d.damping_vector = damp_x.applyfunc(disp)
    Qx = Q.applyfunc(trig_expand)
    t_g = time.perf_counter() - t_g

    # ---- constraints (Lagrange multipliers) --------------------------------------------------
    A = None
    if m.constraints:
        rows = []
        for cons in m.constraints:
            if cons.kind == "holonomic":
                rows.append(sp.Matrix([[sp.diff(cons.expr, qi) for qi in q]]))
            else:
                rows.append(cons.row)
        A = sp.Matrix.vstack(*rows).applyfunc(textbook)
        d.constraint_matrix = A
        d.multipliers = [m.symbols[cons.name] for cons in m.constraints]
    constraint_force = (A.T * sp.Matrix(d.multipliers)) if A is not None else sp.zeros(n, 1)
    cfx = constraint_force.applyfunc(trig_expand)

    # ---- D'Alembert -------------------------------------------------------------------------
    t0 = time.perf_counter()
    eqs = []
    canonical_inertial = Mx * qddvec + Cx * qdvec
    if m.kinetic_energy is None:
        dal_ok = _dalembert_check(m, d, canonical_inertial)
        balance = sp.Matrix([tb(canonical_inertial[k]) for k in range(n)])
        eqs.append(
            Equation(
                "dalembert",
                r"\sum_i \left(F_i - \frac{d}{dt}(m_i v_i)\right)^{\top} \delta r_i + \sum_i \left(T_i - \frac{d}{dt}(I_i\omega_i)\right)^{\top}\delta\theta_i",
                sp.Integer(0),
            )
        )
        for k in range(n):
            rhs_k = Qg[k] + Q[k] + (m.inputs[k] if d.inputs_direct else 0) + constraint_force[k]
            eqs.append(
                Equation(
                    f"inertia_{k + 1}",
                    rf"\sum_i m_i a_i^\top \frac{{\partial r_i}}{{\partial {latex_name(str(q[k]))}}} + \dots",
                    balance[k],
                    f"equals the applied generalized force on ${latex_name(str(q[k]))}$: "
                    f"${sp.latex(rhs_k, symbol_names=m.latex_names)}$",
                )
            )
        text = (
            r"D'Alembert adds the inertia force $-\frac{d}{dt}(m_i v_i)$ of every mass to the applied "
            r"forces; the total virtual work of these effective forces is zero for every admissible "
            r"$\delta q$. The $\delta r_i$ are not independent, but the $\delta q_k$ are, so the sum "
            r"splits into one balance per coordinate: the generalized inertia force "
            r"$\sum_i m_i a_i^\top \partial r_i/\partial q_k$ (plus the rotational part) equals the "
            r"generalized applied force on $q_k$. Computed here directly from the accelerations, it "
            r"equals $M\ddot q + C\dot q$ from the energy route"
            + (" (checked at random configurations)." if dal_ok else " (the check FAILED).")
        )
    else:
        dal_ok = None
        text = (
            r"D'Alembert's principle says the virtual work of applied plus inertia forces vanishes for "
            r"every admissible $\delta q$. This model gives its kinetic energy directly, so the "
            r"per-body inertia forces are not available; the energy route below gives the same balance."
        )
    d.extras["dalembert_matches"] = dal_ok
    emit(Step("dalembert", "D'Alembert's principle", text, eqs), t0)

    # ---- energies, Lagrangian -----------------------------------------------------------------
    emit(
        Step(
            "kinetic_energy",
            "Kinetic energy",
            r"Each body contributes the translation of its centre of mass, "
            r"$\tfrac12 m_i v_i^\top v_i$ with $v_i = J_i\dot q$, and its rotation about the centre of "
            r"mass, $\tfrac12 \omega_b^\top I_b\,\omega_b$, with the body-frame angular velocity from "
            r"$S(\omega_b) = R^\top \dot R$.",
            ke_eqs,
            t_ke,
        ),
        time.perf_counter() - t_ke,
    )
    t0 = time.perf_counter()
    v_eqs = [Equation("V", "V", V)]
    emit(
        Step(
            "potential_energy",
            "Potential energy",
            r"Gravity contributes $V = -\sum_i m_i\,\mathbf g^\top r_i$ ($\mathbf g$ the gravitational "
            r"acceleration vector), plus any extra potential of the model such as springs. Only "
            r"differences of $V$ matter.",
            v_eqs,
        ),
        t0,
    )
    t0 = time.perf_counter()
    Lag = tb(K - V)
    d.lagrangian = Lag
    emit(Step("lagrangian", "The Lagrangian", r"$L = K - V$, a function of $q$ and $\dot q$.", [Equation("L", "L", Lag)]), t0)

    # ---- the three parts of the Euler-Lagrange equation ---------------------------------------
    t0 = time.perf_counter()
    # With K = ½ q̇ᵀ M q̇ − V: ∂L/∂q̇ = M q̇, d/dt ∂L/∂q̇ = M q̈ + Ṁ q̇,
    # ∂L/∂q_k = ½ q̇ᵀ (∂M/∂q_k) q̇ − ∂V/∂q_k (computed from M, exact and much cheaper than
    # differentiating the expanded L).
    pqd_x = [sp.Add(*[scale(Mx[k, j], qd[j]) for j in range(n)]) for k in range(n)]
    pqd = [disp(e) for e in pqd_x]
    d.partial_qdot = pqd
    emit(
        Step(
            "partial_qdot",
            "∂L/∂q̇: generalized momenta",
            r"Differentiate $L$ with respect to each rate, holding $q$ fixed. Since "
            r"$K = \tfrac12\dot q^\top M\dot q$, this is $M\dot q$.",
            [Equation(f"dL_d{qd[k]}", rf"\frac{{\partial L}}{{\partial {latex_name(str(qd[k]))}}}", pqd[k]) for k in range(n)],
        ),
        t0,
    )
    t0 = time.perf_counter()
    tdv_x = [
        sp.Add(*[scale(Mx[k, j], qdd[j]) for j in range(n)], *[scale(dM[i][k, j], qd[i] * qd[j]) for i in range(n) for j in range(n)])
        for k in range(n)
    ]
    tdv = [disp(e) for e in tdv_x]
    d.time_derivative = tdv
    emit(
        Step(
            "time_derivative",
            "d/dt ∂L/∂q̇",
            r"Take the total time derivative along the motion: every $q_i$ and $\dot q_i$ depends on "
            r"$t$, so $\frac{df}{dt} = \sum_i \frac{\partial f}{\partial q_i}\dot q_i + "
            r"\sum_i \frac{\partial f}{\partial \dot q_i}\ddot q_i$. This is $M\ddot q + \dot M\dot q$.",
            [Equation(f"ddt_dL_d{qd[k]}", rf"\frac{{d}}{{dt}}\frac{{\partial L}}{{\partial {latex_name(str(qd[k]))}}}", tdv[k]) for k in range(n)],
        ),
        t0,
    )
    t0 = time.perf_counter()
    pq_x = [
        sp.Add(*[scale(dM[k][i, j], half * qd[i] * qd[j]) for i in range(n) for j in range(n)], -gx[k])
        for k in range(n)
    ]
    pq = [disp(e) for e in pq_x]
    d.partial_q = pq
    emit(
        Step(
            "partial_q",
            "∂L/∂q",
            "Differentiate L with respect to each coordinate, holding the rates fixed: the velocity "
            r"dependence of $M(q)$ gives $\tfrac12\dot q^\top (\partial M/\partial q_k)\,\dot q$, and the "
            r"potential gives $-\partial V/\partial q_k$.",
            [Equation(f"dL_d{q[k]}", rf"\frac{{\partial L}}{{\partial {latex_name(str(q[k]))}}}", pq[k]) for k in range(n)],
        ),
        t0,
    )

    t0 = time.perf_counter()
    el_x = [sp.Add(tdv_x[k], -pq_x[k], damp_x[k], -Qx[k], -cfx[k]) for k in range(n)]
    el = [disp(e) for e in el_x]
    d.equations = el
    d.equations_rhs = list(m.inputs[:n]) if d.inputs_direct else [sp.Integer(0)] * n
    eqs = []
    for k in range(n):
        lhs = str(m.inputs[k]) if d.inputs_direct else "0"
        lhs_tex = latex_name(lhs) if d.inputs_direct else "0"
        eqs.append(Equation(lhs, lhs_tex, el[k]))
    text = (
        r"The Euler-Lagrange equation $\tau_k = \frac{d}{dt}\frac{\partial L}{\partial \dot q_k} - "
        r"\frac{\partial L}{\partial q_k}$ collects the three parts."
    )
    if A is None:
        text += (
            " The constraints built into the choice of q (rigid links, joints) do no virtual work, "
            "so their forces never appear."
        )
    if D != 0:
        text += r" The Rayleigh dissipation function $D$ adds $\partial D/\partial \dot q_k$ (friction, damping)."
    if m.forces or m.torques:
        text += r" The applied forces enter as their generalized force $Q_k$ on the right."
    if A is not None:
        text += (
            r" The coordinates here are not independent: the constraints $A(q)\dot q = 0$ restrict the "
            r"admissible $\delta q$, so their forces appear as $A^\top\lambda$, with one multiplier "
            r"$\lambda$ per constraint. They do no work on any admissible motion, since $A\,\delta q = 0$."
        )
    emit(Step("euler_lagrange", "The Euler-Lagrange equations", text, eqs), t0)

    # ---- mass matrix ---------------------------------------------------------------------------
    eqs = [Equation("M", "M(q)", M, r"$M_{ij} = \partial^2 K/\partial\dot q_i\partial\dot q_j$")]
    if M_jac is not None:
        eqs.append(Equation("M_jacobian", r"\sum_i J_i^\top m_i J_i + W_i^\top I_i W_i", M_jac))
    text = (
        r"$K$ is a quadratic form in the rates, $K = \tfrac12\dot q^\top M(q)\,\dot q$, so "
        r"$M_{ij} = \partial^2 K/\partial\dot q_i\partial\dot q_j$. The same matrix comes from the "
        r"Jacobians: $M = \sum_i J_i^\top m_i J_i + W_i^\top I_i W_i$"
    )
    if M_jac is not None:
        text += " — both constructions agree here." if mm_agree else " — the two constructions DISAGREE."
    else:
        text += "; this model gives K directly, so only the Hessian construction applies."
    d.extras["mass_matrix_constructions_agree"] = mm_agree
    d.extras["mass_matrix_jacobian"] = M_jac
    emit(Step("mass_matrix", "The mass matrix M(q)", text, eqs, t_mm), time.perf_counter() - t_mm)

    t0 = time.perf_counter()
    eqs = []
    for i in range(n):
        for j in range(i, n):
            for k in range(n):
                if c[i][j][k] != 0:
                    eqs.append(Equation(f"c_{i + 1}{j + 1}{k + 1}", f"c_{{{i + 1}{j + 1}{k + 1}}}", c[i][j][k], f"$= c_{{{j + 1}{i + 1}{k + 1}}}$" if i != j else ""))
    text = (
        r"Christoffel symbols of the first kind, $c_{ijk} = \tfrac12\left(\frac{\partial M_{kj}}{\partial q_i} "
        r"+ \frac{\partial M_{ki}}{\partial q_j} - \frac{\partial M_{ij}}{\partial q_k}\right)$, "
        "symmetric in i and j. "
        + (f"{len(eqs)} of them (with i ≤ j) are non-zero for this model." if eqs else "All are zero: M is constant.")
    )
    emit(Step("christoffel", "Christoffel symbols", text, eqs, t_ch), time.perf_counter() - t_ch)
    emit(
        Step(
            "coriolis",
            "Coriolis and centrifugal matrix",
            r"$C_{kj} = \sum_i c_{ijk}\,\dot q_i$. Terms in $\dot q_i^2$ are centrifugal, terms in "
            r"$\dot q_i\dot q_j$ ($i \ne j$) Coriolis. Other matrices give the same $C\dot q$; this "
            r"choice is the one that makes $\dot M - 2C$ skew-symmetric.",
            [Equation("C", r"C(q, \dot q)", C), Equation("Cqdot", r"C\dot q", (C * qdvec).applyfunc(tb))],
            t_co,
        ),
        time.perf_counter() - t_co,
    )
    emit(
        Step(
            "gravity",
            "Gravity vector",
            r"$g(q) = \partial V/\partial q$: the generalized force the potential needs to be held against.",
            [Equation("g", "g(q)", gvec)],
            t_g,
        ),
        time.perf_counter() - t_g,
    )

    # ---- canonical form -------------------------------------------------------------------------
    t0 = time.perf_counter()
    canonical_x = [
        sp.Add(*[scale(Mx[k, j], qdd[j]) for j in range(n)], *[scale(Cx[k, j], qd[j]) for j in range(n)], gx[k], damp_x[k], -Qx[k], -cfx[k])
        for k in range(n)
    ]
    canonical = sp.Matrix([disp(e) for e in canonical_x])
    canon_ok = all(sp.Add(canonical_x[k], -el_x[k]) == 0 or is_zero(canonical_x[k] - el_x[k]) for k in range(n))
    eqs = [Equation("canonical", r"M(q)\ddot q + C(q,\dot q)\dot q + g(q)", canonical)]
    extra = []
    if D != 0:
        extra.append(r"$\partial D/\partial\dot q$")
    if m.forces or m.torques:
        extra.append(r"$-Q$")
    if A is not None:
        extra.append(r"$-A^\top\lambda$")
    text = (
        r"Writing $\frac{d}{dt}(M\dot q) - \partial K/\partial q$ with the Christoffel symbols gives "
        r"the canonical form $M\ddot q + C\dot q + g = \tau$"
        + (f" (with {', '.join(extra)})" if extra else "")
        + (". It reproduces the Euler-Lagrange equations term by term (checked)." if canon_ok else ". It does NOT reproduce the equations (check failed).")
    )
    emit(Step("canonical_form", "The canonical form", text, eqs), t0)

    # ---- skew symmetry ---------------------------------------------------------------------------
    t0 = time.perf_counter()
    Nx = sp.Matrix(n, n, lambda i, j: sp.Add(*[scale(dM[k][i, j], qd[k]) for k in range(n)], scale(Cx[i, j], -2)))
    N = Nx.applyfunc(disp)
    skew_ok = skew_symmetric(Nx)
    emit(
        Step(
            "skew_symmetry",
            "Ṁ − 2C is skew-symmetric",
            r"With $C$ from the Christoffel symbols, $N = \dot M - 2C$ has "
            r"$N_{kj} = \sum_i \left(\frac{\partial M_{ij}}{\partial q_k} - \frac{\partial M_{ki}}{\partial q_j}\right)\dot q_i$, "
            r"so $N_{jk} = -N_{kj}$ and $\dot q^\top N\dot q = 0$ for every $\dot q$: the forces $C\dot q$ do no net work. "
            + (r"Checked for this model: $N + N^\top = 0$." if skew_ok else "For this model the check FAILED."),
            [Equation("N", r"\dot M - 2C", N)],
        ),
        t0,
    )

    # ---- properties -------------------------------------------------------------------------------
    const_rows = []
    if m.kinetic_energy is None:
        for b, J, W in zip(m.bodies, d.jacobians, d.body_rates):
            for r in range(3):
                row = J[r, :]
                if any(e != 0 for e in row) and not (row.free_symbols & set(q)):
                    const_rows.append(row)
            if W is not None and b.inertia is not None and b.planar:
                izz = b.inertia[2, 2]
                if float(izz.evalf(subs=m.parameters)) > 0:
                    row = W[2, :]
                    if any(e != 0 for e in row) and not (row.free_symbols & set(q)):
                        const_rows.append(row)
    pd = positive_definite(M, q, m.parameters, const_rows, psd_by_construction=m.kinetic_energy is None)
    d.properties = {
        "mass_matrix_symmetric": is_symmetric(M),
        "mass_matrix_positive_definite": pd,
        "mdot_minus_2c_skew_symmetric": skew_ok,
    }

    # ---- regressor -------------------------------------------------------------------------------
    t0 = time.perf_counter()
    params = list(m.parameters)
    # The regressor covers the dynamics M q̈ + C q̇ + g (+ ∂D/∂q̇); applied forces and constraint
    # forces stay on the right-hand side with τ.
    forced = bool(m.forces or m.torques or A is not None)
    dyn = [sp.Add(tdv_x[k], -pq_x[k], damp_x[k]) for k in range(n)] if forced else el_x
    Y, theta = regressor(dyn, params)
    d.regressor_Y, d.regressor_theta = Y, theta
    reproduces = all(sp.expand((Y * theta)[k] - dyn[k]) == 0 for k in range(n)) if theta.shape[0] else all(e == 0 for e in dyn)
    leftover = Y.free_symbols & m.mass_symbols
    Yb, thb = base_parameters(Y, theta)
    d.base_Y, d.base_theta = Yb, thb
    d.properties["regressor"] = {"Y": Y, "theta": theta}
    d.properties["regressor_reproduces_equations"] = bool(reproduces and not leftover)
    d.properties["base_regressor"] = {"Y": Yb, "theta": thb}
    emit(
        Step(
            "regressor",
            "Linearity in the parameters",
            "Every term of the equations is a product of parameters (masses, inertias, lengths, g) and a "
            rf"function of $q, \dot q, \ddot q$, so $\tau = Y(q, \dot q, \ddot q)\,\Theta$. Here $\Theta$ has {theta.shape[0]} products of parameters; "
            f"columns of Y that are proportional merge into {thb.shape[0]} grouped parameters. "
            + (r"$Y\Theta$ reproduces the equations (checked)." if reproduces else r"$Y\Theta$ does NOT reproduce the equations.")
            + (r" Here $Y\Theta$ stands for the left-hand side $M\ddot q + C\dot q + g$; the applied and constraint forces stay with $\tau$." if forced else ""),
            [Equation("theta", r"\Theta", theta), Equation("Y", r"Y(q,\dot q,\ddot q)", Y), Equation("theta_base", r"\Theta_{\mathrm{base}}", thb)],
        ),
        t0,
    )
    d.extras["canonical_matches"] = canon_ok
    # keep the steps in the contract's order (kinetic energy was computed early)
    order = {sid: i for i, sid in enumerate(STEP_IDS)}
    d.steps.sort(key=lambda s: order.get(s.id, len(order)))
    d.seconds = time.perf_counter() - start
    return d
