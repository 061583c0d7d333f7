"""The steps from the configuration to the generalized forces: forward kinematics, the
Jacobians of the virtual displacements (and the choice of the derivation's algebra), and the
virtual work of gravity and the applied forces."""

from __future__ import annotations

import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.symbolic.algebra import ExprAlgebra, algebra_apart, tree_algebra
from lagrangelab.core.symbolic.angle_offsets import offset_note
from lagrangelab.core.symbolic.kinematics import (
    angular_velocity_body,
    body_rate_matrix,
    jacobian,
    virtual_displacement,
)
from lagrangelab.core.symbolic.simplify import (
    textbook,
)
from lagrangelab.core.symbolic.steps_work import Work, delta, eq, new_step, tex_name


def kinematics(w: Work) -> list:
    """r_i(q) and R_i(q) (or the planar angle) of every body."""
    m = w.m
    eqs = []
    transforms = m.transforms or {}  # set whenever the model is a tree
    for lk in m.tree or []:
        if lk.parent is not None:
            T = transforms[lk.name].homogeneous
            eqs.append(eq(f"T_{lk.name}", rf"{{}}^{{0}}T_{{\mathrm{{{tex_name(lk.name)}}}}}", T,
                           f"the frame of {lk.name}: T of {lk.parent}, then the joint origin, then the {lk.joint.type} joint"))
    for b in m.bodies:
        eqs.append(eq(f"r_{b.name}", rf"r_{{\mathrm{{{tex_name(b.name)}}}}}", b.com))
        if b.planar:
            eqs.append(eq(f"theta_{b.name}", rf"\theta_{{\mathrm{{{b.name}}}}}", b.angle, "the angle about $z$"))
        elif b.rotation is not None:
            eqs.append(eq(f"R_{b.name}", rf"R_{{\mathrm{{{tex_name(b.name)}}}}}", b.rotation))
    text = (f"The configuration is q = ({', '.join(map(str, m.q))}). Forward kinematics gives the "
            "position of each centre of mass in the inertial frame as a function of q alone")
    if m.tree:
        text = (f"The configuration is q = ({', '.join(map(str, m.q))}). The model is a kinematic tree: each link's "
                "frame is its parent's frame moved by the joint's fixed origin (a translation xyz, then the "
                r"rotation $R_z(\mathrm{yaw})R_y(\mathrm{pitch})R_x(\mathrm{roll})$) and then by the joint itself "
                r"(a rotation $R_a(q_j)$ about its axis, or a slide along it). Composing the homogeneous transforms "
                r"${}^0T_c = {}^0T_p\,T_{\mathrm{origin}}\,T_{\mathrm{joint}}(q_j)$ from the root gives each link's "
                "pose, then each centre of mass r_i(q) and orientation R_i(q).")
    elif m.bodies:
        text += ", and the orientation of each body as an angle about z or a rotation matrix R(q)."
    else:
        text += "; this model gives its kinetic energy directly, so there are no bodies to place."
    if w.angle_offsets:
        text += offset_note(w.angle_offsets)
    return [new_step("kinematics", "Configuration and forward kinematics", text, eqs)]


def virtual_displacements(w: Work) -> list:
    """J_i = ∂r_i/∂q and δr_i = J_i δq; also ω_i = W_i(q) q̇ for the later steps."""
    m, d = w.m, w.d
    dq = sp.Matrix([delta(s) for s in m.q])
    eqs = []
    _angular_velocities(w)
    if w.floating:  # the ring first, then J = ∂r/∂q in it (trees of long decimals differentiate slowly)
        w.alg = _algebra(w)
        d.jacobians = [_ring_jacobian(w.alg, b.com, m.q) for b in m.bodies]
    else:
        d.jacobians = [jacobian(b.com, m.q) for b in m.bodies]
    for b, J in zip(m.bodies, d.jacobians):
        eqs.append(eq(f"J_{b.name}", rf"J_{{\mathrm{{{b.name}}}}}", J))
        eqs.append(eq(f"delta_r_{b.name}", rf"\delta r_{{\mathrm{{{b.name}}}}}", virtual_displacement(J, dq), r"$\delta r = J\,\delta q$"))
    if not w.floating:
        w.alg = _algebra(w)
    d.algebra = w.alg.name
    return [new_step(
        "virtual_displacements", "Virtual displacements",
        r"A virtual displacement is a small change $\delta q$ of the coordinates, imagined at a "
        r"frozen instant. Every point moves consistently with the mechanism: "
        r"$\delta r_i = J_i(q)\,\delta q$ with $J_i = \partial r_i/\partial q$. The $\delta q_k$ "
        r"are independent even though the $\delta r_i$ are not.",
        eqs,
    )]


def _ring_jacobian(A: ExprAlgebra, r: sp.Matrix, q: list[sp.Symbol]) -> sp.Matrix:
    """J = ∂r/∂q computed in the algebra (its expanded form)."""
    rows = [A.to(e) for e in r]
    return sp.Matrix([[A.back(A.diff(x, qi)) for qi in q] for x in rows])


def _angular_velocities(w: Work) -> None:
    """ω_b = W(q) q̇ per body: from the planar angle, or S(ω_b) = Rᵀ Ṙ."""
    m, d = w.m, w.d
    qdvec = sp.Matrix(m.qd)
    for b in m.bodies:
        if b.planar:
            W = sp.Matrix([[0] * m.n, [0] * m.n, [sp.diff(b.angle, qi) for qi in m.q]])
            omega = W * qdvec
        elif b.omega is not None:  # a tree link: from the joint axes, no differentiation of R
            omega = b.omega
            W = body_rate_matrix(omega, m.qd)
        elif b.rotation is not None:
            omega = angular_velocity_body(b.rotation, m.q, m.qd)
            W = body_rate_matrix(omega, m.qd)
        else:
            omega = W = None
        d.omega_body.append(omega)
        d.body_rates.append(W)


def _algebra(w: Work) -> ExprAlgebra:
    """The ring of every expression the steps will combine (:func:`.algebra.algebra_for`)."""
    m, d = w.m, w.d
    exprs = [e for J in d.jacobians for e in J] + [e for W in d.body_rates if W is not None for e in W]
    exprs += [e for om in d.omega_body if om is not None for e in om]
    for b in m.bodies:
        exprs += [b.mass, *b.com, *(b.inertia if b.inertia is not None else []), *(b.rotation if b.rotation is not None else [])]
    exprs += [*(m.gravity if m.gravity is not None else []), m.potential, m.dissipation]
    exprs += [e for f in m.forces for e in [*f.point, *f.force]] + [e for tq in m.torques for e in tq.torque]
    if m.kinetic_energy is not None:
        exprs.append(m.kinetic_energy)
    constraints = [e for c in m.constraints for e in ([c.expr] if c.kind == "holonomic" else list(c.row if c.row is not None else []))]
    extra = [*m.parameters, *m.inputs, *(m.symbols[c.name] for c in m.constraints), *m.qd, *m.qdd]
    state = [*m.q, *m.qd, *m.qdd, m.t]
    if not w.rings:
        return tree_algebra(exprs + constraints, state, extra)
    alg, w.constraints_apart = algebra_apart(exprs, constraints, state, extra, d.trig_basis, w.floating)
    return alg


def generalized_forces(w: Work) -> list:
    """τ = Σ J_iᵀ F_i + Σ (∂ω_i/∂q̇)ᵀ T_i; gravity's −∂V/∂q checked; V made here."""
    m, d, n, A = w.m, w.d, w.m.n, w.alg
    V = sp.Integer(0)
    if m.gravity is not None:
        for b in m.bodies:
            V += -b.mass * (m.gravity.T * b.com)[0, 0]
    Vx = w.x.V = A.to(V + m.potential)
    eqs = []
    Qg = sp.zeros(n, 1)
    if m.gravity is not None:
        for b, J in zip(m.bodies, d.jacobians):
            Qg += J.T * (b.mass * m.gravity)
    Qgx = w.x.Qg = [A.to(e) for e in Qg]
    if m.gravity is not None:
        Qg = sp.Matrix([w.show(e) for e in Qgx])
        eqs.append(eq("Q_gravity", r"Q_{\mathrm{gravity}} = \sum_i J_i^\top m_i \mathbf{g}", Qg))
    V_gravity = Vx - A.to(m.potential)
    grav_check = all(A.is_zero(Qgx[k] + A.diff(V_gravity, m.q[k])) for k in range(n))
    Q_raw = _applied_force(w)
    w.x.Qx = [A.to(e) for e in Q_raw]
    Q = sp.Matrix([w.show(e) for e in w.x.Qx])
    d.inputs_direct = not (Q.free_symbols & set(m.inputs))
    if d.inputs_direct and len(m.inputs) != n:
        raise ModelError(
            "bad_shape",
            f"The model has {n} coordinates but {len(m.inputs)} inputs; inputs act directly on the "
            "coordinates unless forces or torques use them.",
            "model.inputs",
        )
    d.external_forces = Q
    if m.forces or m.torques:
        eqs.append(eq("Q_applied", r"Q = \sum_p J_p^\top F_p + \sum_i \left(\frac{\partial \omega_i}{\partial \dot q}\right)^\top T_i", Q))
    if d.inputs_direct:
        eqs.append(eq("tau", r"\tau", sp.Matrix(m.inputs), "the inputs act directly on the coordinates"))
    text = (
        r"The virtual work of the applied forces is $\delta W = \sum_i F_i^\top \delta r_i = "
        r"\left(\sum_i J_i^\top F_i\right)^\top \delta q$, so the generalized force on coordinate "
        r"$k$ is $Q_k = \sum_i (J_i^\top F_i)_k$, with torques entering through "
        r"$(\partial\omega_i/\partial\dot q)^\top T_i$; the inputs $\tau$ are the part of it that "
        r"actuators supply. A generalized force need not be in newtons; $Q_k\,\delta q_k$ is always energy."
    )
    if m.gravity is not None:
        text += (r" Gravity does work too: its generalized force equals $-\partial V/\partial q$"
                 + (" (checked for this model)." if grav_check else " (the check FAILED)."))
    d.gravity_generalized_force = Qg
    d.checks.gravity_matches_potential = grav_check
    return [new_step("generalized_forces", "Virtual work and generalized forces", text, eqs)]


def _applied_force(w: Work) -> sp.Matrix:
    """Q = Σ_p J_pᵀ F_p + Σ_i (∂ω_i,s/∂q̇)ᵀ T_i (ω in the inertial frame)."""
    m, d = w.m, w.d
    Q = sp.zeros(m.n, 1)
    for f in m.forces:
        Q += jacobian(f.point, m.q).T * f.force
    for tq in m.torques:
        idx = next(i for i, b in enumerate(m.bodies) if b.name == tq.body)
        b = m.bodies[idx]
        omega_s = (b.rotation * d.omega_body[idx]) if b.rotation is not None else sp.zeros(3, 1)
        Q += omega_s.applyfunc(textbook).jacobian(m.qd).T * tq.torque
    return Q
