"""Commentary for a floating planar rigid body in body-frame speeds (the lecture's mobile robot).

The equations themselves come from the general speeds engine (:mod:`.speeds`). This module
adds what the lecture says about them, for every model whose STRUCTURE is a floating planar
body (never chosen by its name): q = (X, Y, ψ) of a reference point B and the heading, one
planar body turning with ψ whose centre of mass is fixed in it, and speeds that are the
body-frame velocities of B (q̇ = R(ψ) ν). A hovercraft, a boat or a robot with other symbol
names gets the same steps.

A planar rigid body: reference point B at (X, Y) with heading ψ; the centre of mass C sits at
r_BC = (x_bc, y_bc) in the body frame; m is the mass, I_z the yaw inertia about C. The body-frame
velocities of B are ν = (u, v, r):

.. math::

    \\dot X = u\\cos\\psi - v\\sin\\psi, \\qquad \\dot Y = u\\sin\\psi + v\\cos\\psi, \\qquad
    \\dot\\psi = r .

The forces the wheels exert are naturally body-frame quantities τ = (F_x, F_y, M_z) (at B, body
axes; M_z about B). This module derives, from the model's bodies alone,

.. math::

    F_x &= m(\\dot u - v r - x_{bc} r^2 - y_{bc}\\dot r) \\\\
    F_y &= m(\\dot v + u r - y_{bc} r^2 + x_{bc}\\dot r) \\\\
    M_z &= I_z\\dot r + m\\big(x_{bc}(\\dot v + u r) - y_{bc}(\\dot u - v r)\\big)
           + m\\dot r(x_{bc}^2 + y_{bc}^2)

by three independent routes, each checked against the others:

1. Lagrange in (X, Y, ψ) (the generic engine's equations), with the body-frame wrench mapped to
   generalized forces by virtual work, then ν and ν̇ substituted and the map solved for τ;
2. the quasi-velocity (Kirchhoff / Euler-Poincaré) form from L(u, v, r):
   F = d/dt ∂L/∂v_B + ω × ∂L/∂v_B, M = d/dt ∂L/∂ω + ω × ∂L/∂ω + v_B × ∂L/∂v_B;
3. Newton-Euler: a_C = ν̇_B + ω × v_B + ω̇ × r_BC + ω × (ω × r_BC), F = m a_C,
   M_B = I_C ω̇ + r_BC × m a_C.

It also gives the "naive" d/dt ∂L/∂ν (= M_RB ν̇) with the terms it misses, the matrix form
M_RB ν̇ + C_RB(ν) ν = τ with C_RB = −C_RBᵀ, and, for the differential drive (no side slip of B),
the multiplier λ and the reduced equations in (u, r).

:func:`body_frame_commentary` derives these as typed results and
:func:`.planar_body_steps.planar_body_steps` makes the steps; :mod:`.extensions` registers them
as the ``planar_body`` extension.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.expressions import latex_name
from lagrangelab.core.model.model import Model
from lagrangelab.core.symbolic.kinematics import time_derivative
from lagrangelab.core.symbolic.records import Derivation
from lagrangelab.core.symbolic.simplify import is_zero, tidy

__all__ = [
    "BodyFrameSymbols",
    "PlanarBody",
    "BodyFrameResult",
    "ReducedResult",
    "BodyFrameCommentary",
    "planar_body",
    "derive_body_frame",
    "derive_reduced",
    "body_frame_commentary",
    "display_names",
    "wrench_names",
    "tidy_body",
]


@dataclass(frozen=True)
class BodyFrameSymbols:
    """ν = (u, v, r), ν̇ and the body-frame wrench τ = (F_x, F_y, M_z)."""

    u: sp.Symbol
    v: sp.Symbol
    r: sp.Symbol
    u_dot: sp.Symbol
    v_dot: sp.Symbol
    r_dot: sp.Symbol
    F_x: sp.Symbol
    F_y: sp.Symbol
    M_z: sp.Symbol

    @property
    def nu(self) -> list[sp.Symbol]:
        return [self.u, self.v, self.r]

    @property
    def nu_dot(self) -> list[sp.Symbol]:
        return [self.u_dot, self.v_dot, self.r_dot]

    @property
    def wrench(self) -> list[sp.Symbol]:
        return [self.F_x, self.F_y, self.M_z]

    def by_name(self) -> dict[str, sp.Symbol]:
        return {str(s): s for s in self.nu + self.nu_dot + self.wrench}


def body_frame_symbols(model: Model) -> BodyFrameSymbols:
    """The model's own speeds (surge, sway, yaw rate), their rates and the forces dual to them."""
    s = model.speeds
    if s is None:
        raise ModelError("bad_shape", "A floating planar body needs the body-frame speeds.", "model.speeds")
    return BodyFrameSymbols(*s.nu, *s.nu_dot, *s.inputs)


@dataclass
class PlanarBody:
    """The one rigid body of a mobile-robot model, read off the model's data.

    ``r_bc`` are the body-frame coordinates of C relative to B (found as Rᵀ(r_C − r_B), so a
    model only has to give the inertial centre of mass), ``inertia`` is I_z about C.
    """

    X: sp.Symbol
    Y: sp.Symbol
    psi: sp.Symbol
    mass: sp.Expr
    inertia: sp.Expr
    r_bc: sp.Matrix  # 3×1, body frame, z = 0
    rotation: sp.Matrix  # R_z(psi), body to inertial


def tidy_body(e: Any, collect_by: list[sp.Expr] | None = None) -> sp.Expr:
    """The tidy display form of a body-frame result, grouped by ``collect_by`` (e.g. the mass)."""
    return tidy(e, collect_by or [])


def _simple(e: sp.Expr) -> sp.Expr:
    return tidy_body(e)


def planar_body(model: Model) -> PlanarBody:
    """Check that ``model`` is a mobile robot (q = (X, Y, ψ), one planar body with heading ψ and a
    centre of mass fixed in the body) and read off m, I_z and r_BC.

    Raises ``bad_shape`` when it is not.
    """
    where = "model"
    if model.speeds is None or model.n != 3 or len(model.bodies) != 1:
        raise ModelError("bad_shape", "A mobile robot has coordinates (X, Y, psi) and one body.", where)
    X, Y, psi = model.q
    body = model.bodies[0]
    R = body.rotation
    if not body.planar or sp.expand(body.angle - psi) != 0 or body.inertia is None or R is None:
        raise ModelError(
            "bad_shape", "The mobile robot's body needs rotation_z equal to its heading and an inertia.",
            f"{where}.bodies[0]",
        )
    offset = R.T * (body.com - sp.Matrix([X, Y, 0]))
    r_bc = offset.applyfunc(_simple)
    if r_bc.free_symbols & set(model.q) or r_bc[2] != 0:
        raise ModelError(
            "bad_shape",
            "The centre of mass must be fixed in the body: com = (X, Y) + R(psi) (x_bc, y_bc).",
            f"{where}.bodies[0].com",
        )
    s = model.speeds
    if s is None:
        raise ModelError("bad_shape", "A floating planar body needs the body-frame speeds.", f"{where}.speeds")
    u, v, r = s.nu
    body_rates = sp.Matrix([R[0, 0] * u + R[0, 1] * v, R[1, 0] * u + R[1, 1] * v, r])
    if any(_simple(e) != 0 for e in (s.map * sp.Matrix(s.nu) - body_rates)):
        raise ModelError("bad_shape", "The speeds are not the body-frame velocities of B.", f"{where}.speeds.map")
    return PlanarBody(X, Y, psi, body.mass, body.inertia[2, 2], r_bc, R)


def _cross(a: sp.Matrix, b: sp.Matrix) -> sp.Matrix:
    return sp.Matrix(a).cross(sp.Matrix(b))


@dataclass
class BodyFrameResult:
    """Every body-frame result, as sympy objects (τ = (F_x, F_y, M_z) in each list)."""

    symbols: BodyFrameSymbols
    body: PlanarBody
    pose_rates: sp.Matrix  # (Ẋ, Ẏ, ψ̇) in ν
    pose_accelerations: sp.Matrix  # (Ẍ, Ÿ, ψ̈) in ν, ν̇
    wrench_map: sp.Matrix  # Q = wrench_map · τ (generalized forces of a body-frame wrench)
    lagrangian: sp.Expr  # L(u, v, r)
    lagrange: list[sp.Expr]  # route 1: Lagrange in (X, Y, ψ), rotated back
    quasi_velocity: list[sp.Expr]  # route 2: Kirchhoff / Euler-Poincaré
    newton_euler: list[sp.Expr]  # route 3
    acceleration_C: sp.Matrix  # a_C, body frame
    naive: list[sp.Expr]  # d/dt ∂L/∂ν alone
    missing: list[sp.Expr]  # true − naive
    lecture_patch: list[sp.Expr] | None  # the lecture's ẋ_bc ⇒ ẋ_C substitution applied to the naive form
    mass_matrix: sp.Matrix  # M_RB
    coriolis_matrix: sp.Matrix  # C_RB(ν)
    checks: dict[str, bool | None] = field(default_factory=dict)

    @property
    def equations(self) -> list[sp.Expr]:
        """The body-frame equations (route 1, the one the lecture follows)."""
        return self.lagrange


def _same(a: list[sp.Expr], b: list[sp.Expr]) -> bool:
    return all(is_zero(x - y) for x, y in zip(a, b))


def derive_body_frame(d: Derivation) -> BodyFrameResult:
    """Derive the mobile robot's body-frame equations from the generic derivation ``d``.

    Route 1 (Lagrange in X, Y, ψ): the engine gives E_k = d/dt ∂L/∂q̇_k − ∂L/∂q_k. A body-frame
    wrench τ = (F_x, F_y, M_z) at B does virtual work (J_Bᵀ R(ψ) [F_x, F_y, 0] + Wᵀ [0, 0, M_z])·δq,
    so E = A(ψ) τ with A the Jacobian of that map. Substituting q̇ = q̇(ν), q̈ = d/dt q̇(ν) and solving
    τ = A⁻¹ E gives F_x, F_y, M_z in ν, ν̇; ψ must drop out (frame invariance, checked).
    """
    m = d.model
    body = planar_body(m)
    s = body_frame_symbols(m)
    X, Y, psi = m.q
    u, v, r = s.nu
    nu, nu_dot = sp.Matrix(s.nu), sp.Matrix(s.nu_dot)

    # kinematics: inertial velocity of B = R(ψ) (u, v), ψ̇ = r; accelerations by the chain rule
    lin = body.rotation[:2, :2] * sp.Matrix([u, v])
    pose_rates = sp.Matrix([lin[0], lin[1], r])
    state, state_rates = [psi, u, v, r], [r, s.u_dot, s.v_dot, s.r_dot]
    pose_acc = time_derivative(pose_rates, state, state_rates).applyfunc(sp.expand)
    sub = dict(zip(m.qd, pose_rates)) | dict(zip(m.qdd, pose_acc))

    # the generalized force of a body-frame wrench at B (virtual work)
    J_B = sp.Matrix([X, Y, 0]).jacobian(m.q)
    omega = sp.Matrix([0, 0, time_derivative(m.bodies[0].angle, m.q, m.qd)])
    W = omega.jacobian(m.qd)
    Q_wrench = J_B.T * (body.rotation * sp.Matrix([s.F_x, s.F_y, 0])) + W.T * sp.Matrix([0, 0, s.M_z])
    A = Q_wrench.jacobian(s.wrench).applyfunc(_simple)
    det = _simple(A.det())
    E = sp.Matrix([d.time_derivative[k] - d.partial_q[k] for k in range(3)]).xreplace(sub)
    tau = (A.adjugate() * E / det).applyfunc(_simple)
    lagrange = [tidy_body(e, [body.mass]) for e in tau]
    frame_invariant = not any(e.has(psi) for e in lagrange)

    # L(u, v, r): the kinetic energy with q̇ = q̇(ν) (no potential on flat ground)
    L_nu = tidy_body(d.lagrangian.xreplace(sub), [body.mass])

    def ddt(e: Any) -> Any:
        return time_derivative(e, s.nu, s.nu_dot)

    # route 2: Kirchhoff / Euler-Poincaré on the plane
    p = sp.Matrix([sp.diff(L_nu, u), sp.diff(L_nu, v), 0])
    pi = sp.Matrix([0, 0, sp.diff(L_nu, r)])
    w_vec, vB = sp.Matrix([0, 0, r]), sp.Matrix([u, v, 0])
    F_q = ddt(p) + _cross(w_vec, p)
    M_q = ddt(pi) + _cross(w_vec, pi) + _cross(vB, p)
    quasi = [tidy_body(e, [body.mass]) for e in (F_q[0], F_q[1], M_q[2])]
    naive = [tidy_body(e, [body.mass]) for e in (ddt(p)[0], ddt(p)[1], ddt(pi)[2])]
    missing = [tidy_body(t - n, [body.mass]) for t, n in zip(lagrange, naive)]

    # the lecture's patch: differentiate ∂L/∂ν as if x_bc, y_bc moved, then put ẋ_bc ⇒ ẋ_C
    patch = None
    rx, ry = body.r_bc[0], body.r_bc[1]
    if isinstance(rx, sp.Symbol) and isinstance(ry, sp.Symbol):
        rxd, ryd = sp.Dummy("x_bc_dot"), sp.Dummy("y_bc_dot")
        vC = vB + _cross(w_vec, body.r_bc)
        grads = [sp.diff(L_nu, x) for x in s.nu]
        patched = [time_derivative(g, s.nu + [rx, ry], s.nu_dot + [rxd, ryd]) for g in grads]
        patch = [tidy_body(e.xreplace({rxd: vC[0], ryd: vC[1]}), [body.mass]) for e in patched]

    # route 3: Newton-Euler about B
    r_bc = body.r_bc
    w_dot = sp.Matrix([0, 0, s.r_dot])
    a_C = (sp.Matrix([s.u_dot, s.v_dot, 0]) + _cross(w_vec, vB) + _cross(w_dot, r_bc)
           + _cross(w_vec, _cross(w_vec, r_bc))).applyfunc(sp.expand)
    I_C = sp.diag(0, 0, body.inertia)
    F_ne = body.mass * a_C
    M_ne = I_C * w_dot + _cross(w_vec, I_C * w_vec) + _cross(r_bc, F_ne)
    newton = [tidy_body(e, [body.mass]) for e in (F_ne[0], F_ne[1], M_ne[2])]

    # matrix form: M_RB and C_RB(ν) are the speeds engine's M_ν and C_ν; the lecture's C_RB built
    # from the linear momentum p = ∂L/∂v_B is an independent check of the gyroscopic part
    speeds = d.extensions["speeds"]
    M_RB = speeds.mass_matrix
    C_RB = speeds.coriolis_matrix
    px, py = p[0], p[1]
    C_momentum = sp.Matrix([[0, 0, -py], [0, 0, px], [py, -px, 0]])
    matrix = list(M_RB * nu_dot + C_RB * nu)

    checks: dict[str, bool | None] = {
        "frame_invariant": frame_invariant,
        "wrench_map_orthogonal": is_zero(det - 1),
        "quasi_velocity_agrees": _same(quasi, lagrange),
        "newton_euler_agrees": _same(newton, lagrange),
        "naive_plus_missing": _same([a + b for a, b in zip(naive, missing)], lagrange),
        "naive_is_mass_matrix_times_nu_dot": _same(naive, list(M_RB * nu_dot)),
        "mass_matrix_constant": not (M_RB.free_symbols & set(s.nu + s.nu_dot + list(m.q))),
        "mass_matrix_symmetric": all(is_zero(M_RB[i, j] - M_RB[j, i]) for i in range(3) for j in range(3)),
        "coriolis_skew_symmetric": all(is_zero(C_RB[i, j] + C_RB[j, i]) for i in range(3) for j in range(3)),
        "matrix_form_agrees": _same(matrix, lagrange),
        "coriolis_is_momentum_form": _same(list(C_RB), list(C_momentum)),
        "speeds_engine_agrees": _same(list(speeds.equations), lagrange),
        "lecture_patch_agrees": _same(patch, lagrange) if patch is not None else None,
    }
    return BodyFrameResult(
        symbols=s, body=body, pose_rates=pose_rates, pose_accelerations=pose_acc, wrench_map=A,
        lagrangian=L_nu, lagrange=lagrange, quasi_velocity=quasi, newton_euler=newton,
        acceleration_C=a_C, naive=naive, missing=missing, lecture_patch=patch,
        mass_matrix=M_RB, coriolis_matrix=C_RB, checks=checks,
    )


# ---- the differential drive: no side slip of B ------------------------------------------------


@dataclass
class ReducedResult:
    """The constrained (no side slip) robot in η = (u, r): τ_red = M_red η̇ + h_red(η).

    ``applied`` is the body-frame wrench of the wheels and the tyre force, (F_x, F_y, M_z) in the
    inputs and λ; ``lateral_force`` is λ solved from the F_y equation with v = v̇ = 0;
    ``inertial`` are the F_x and M_z equations with v = v̇ = 0, equal to ``driving``.
    """

    multiplier: sp.Symbol
    constraint_body: sp.Expr  # A(q) q̇(ν), simplified (it is v)
    null_space: sp.Matrix  # S(q): q̇ = S η
    applied: list[sp.Expr]
    lateral_force: sp.Expr
    inertial: list[sp.Expr]
    driving: list[sp.Expr]
    projected: list[sp.Expr]  # Sᵀ(E − Q − Aᵀλ) at q̇ = S η: route 2, residuals
    mass_matrix: sp.Matrix  # M_red (constant)
    bias: sp.Matrix  # h_red(η)
    checks: dict[str, bool | None] = field(default_factory=dict)


def derive_reduced(d: Derivation, bf: BodyFrameResult) -> ReducedResult:
    """The mobile robot with one Pfaffian constraint that forbids side slip of B.

    The engine's equations read E(q, q̇, q̈) = Q + Aᵀλ (A = [−sin ψ, cos ψ, 0], so Aᵀλ is a force
    λ along the body y axis at B). Mapping Q + Aᵀλ back to a body-frame wrench gives the applied
    (F_x, F_y, M_z); in ν the constraint reads v = 0. Route 1 sets v = v̇ = 0 in the body-frame
    equations: the F_y equation gives λ = m(u r + x_bc ṙ − y_bc r²), the F_x and M_z equations are
    the motion. Route 2 projects onto the admissible motions q̇ = S(q) η, η = (u, r):
    Sᵀ(E − Q − Aᵀλ) = 0, where λ drops out because A S = 0.
    """
    m = d.model
    s, body = bf.symbols, bf.body
    if d.constraint_matrix is None or len(d.multipliers) != 1:
        raise ModelError("bad_shape", "The differential drive needs exactly one Pfaffian constraint.", "model.constraints")
    lam = d.multipliers[0]
    A = d.constraint_matrix
    constraint_body = _simple((A * bf.pose_rates)[0])
    sol = sp.solve(constraint_body, s.v)
    if sol != [0]:
        raise ModelError("bad_shape", "The constraint must forbid sideways motion of B (v = 0).", "model.constraints")
    no_slip = {s.v: 0, s.v_dot: 0}

    # the applied body-frame wrench: wheels (Q) and tyre (Aᵀλ), mapped back through A_w⁻¹
    Aw = bf.wrench_map
    Q_tot = d.external_forces + A.T * sp.Matrix([lam])
    applied = list((Aw.adjugate() * Q_tot / _simple(Aw.det())).applyfunc(_simple))
    applied_invariant = not any(e.has(body.psi) for e in applied)

    # route 1: v = v̇ = 0 in the body-frame equations
    true = [e.xreplace(no_slip) for e in bf.equations]
    lam_sol = sp.solve(true[1] - applied[1], lam)
    if len(lam_sol) != 1:
        raise ModelError("bad_shape", "The lateral equation does not determine the multiplier.", "model.constraints")
    lateral = tidy_body(lam_sol[0], [body.mass])
    inertial = [tidy_body(true[0], [body.mass]), tidy_body(true[2], [body.mass])]
    driving = [applied[0], applied[2]]

    # route 2: project the constrained Lagrange equations onto q̇ = S η
    eta, eta_dot = [s.u, s.r], [s.u_dot, s.r_dot]
    rates = bf.pose_rates.xreplace(no_slip)
    S = rates.jacobian(eta)
    acc = time_derivative(rates, [body.psi, s.u, s.r], [s.r, s.u_dot, s.r_dot])
    sub = dict(zip(m.qd, rates)) | dict(zip(m.qdd, acc))
    residual = sp.Matrix(d.equations).xreplace(sub)
    projected = [tidy_body(e, [body.mass]) for e in (S.T * residual)]

    M_red = sp.Matrix([[sp.diff(e, a) for a in eta_dot] for e in inertial]).applyfunc(lambda e: tidy_body(e, [body.mass]))
    bias = sp.Matrix([tidy_body(e.xreplace({s.u_dot: 0, s.r_dot: 0}), [body.mass]) for e in inertial])
    checks: dict[str, bool | None] = {
        "constraint_is_no_side_slip": True,
        "applied_frame_invariant": applied_invariant,
        "null_space_annihilates_constraint": all(is_zero(e) for e in (A * S)),
        "projection_free_of_multiplier": not any(e.has(lam) for e in projected),
        "projection_agrees": _same(projected, [a - b for a, b in zip(inertial, driving)]),
        "multiplier_is_lateral_force": is_zero(applied[1] - lam),
        "reduced_mass_matrix_constant": not (M_red.free_symbols & set(s.nu + s.nu_dot + list(m.q))),
        "reduced_form_agrees": _same(list(M_red * sp.Matrix(eta_dot) + bias), inertial),
    }
    return ReducedResult(
        multiplier=lam, constraint_body=constraint_body, null_space=S, applied=applied,
        lateral_force=lateral, inertial=inertial, driving=driving, projected=projected,
        mass_matrix=M_red, bias=bias, checks=checks,
    )


# ---- steps and JSON ---------------------------------------------------------------------------

def display_names(d: Derivation, s: BodyFrameSymbols) -> dict:
    """The LaTeX names of the model's symbols and of the body-frame speeds, rates and wrench."""
    return d.model.latex_names | {sym: latex_name(str(sym)) for sym in s.by_name().values()}


def wrench_names(bf: BodyFrameResult) -> tuple[str, str, str]:
    """The names of the forces dual to the speeds (the lecture's F_x, F_y, M_z)."""
    return tuple(str(w) for w in bf.symbols.wrench)  # type: ignore[return-value]


def _fits(d: Derivation) -> BodyFrameResult | None:
    try:
        return derive_body_frame(d)
    except ModelError:
        return None


@dataclass(frozen=True)
class BodyFrameCommentary:
    """What :func:`body_frame_commentary` found: the body-frame routes and, with a no-side-slip
    constraint, the reduced equations in (u, r)."""

    result: BodyFrameResult
    reduced: ReducedResult | None = None

    def targets(self) -> dict[str, Any]:
        """Check targets: ``body_frame_equation:k``, and ``reduced_equation:k``, ``lateral_force``."""
        out: dict[str, Any] = {"body_frame_equation": list(self.result.equations)}
        if self.reduced is not None:
            out["reduced_equation"] = list(self.reduced.inertial)
            out["lateral_force"] = self.reduced.lateral_force
        return out


def body_frame_commentary(d: Derivation) -> BodyFrameCommentary | None:
    """The body-frame routes of a floating planar body in body-frame speeds and, with one
    Pfaffian constraint that forbids side slip, the reduced equations; None for any other model
    (the choice is by structure alone)."""
    bf = _fits(d)
    if bf is None:
        return None
    red = None
    if d.constraint_matrix is not None:
        try:
            red = derive_reduced(d, bf)
        except ModelError:
            red = None
    return BodyFrameCommentary(bf, red)
