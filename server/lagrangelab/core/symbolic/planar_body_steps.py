"""The steps a student reads for a floating planar body in body-frame speeds: the lecture's prose
round the results of :mod:`.planar_body` (the body-frame routes, the naive Lagrange form and what
it misses, Newton-Euler, the matrix form; with no side slip the constraint and the reduced
equations), each term of F_x and F_y named as the lecture names it.
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from lagrangelab.core.model.expressions import latex_name, to_sympy_string
from lagrangelab.core.symbolic.planar_body import (
    BodyFrameCommentary,
    BodyFrameResult,
    BodyFrameSymbols,
    ReducedResult,
    display_names,
    tidy_body,
    wrench_names,
)
from lagrangelab.core.symbolic.records import Derivation, Equation, Step

__all__ = ["planar_body_steps"]


_TERM_NAMES = {
    "acceleration": "the acceleration of B along the body axis",
    "coriolis": "Coriolis-centripetal, the transport term ω × v_B: B's own velocity carried round by the turning "
                "axes (C has no velocity relative to the body, so there is no 2ω × v_rel term)",
    "centripetal": "Coriolis-centripetal, the centripetal part ω × (ω × r_BC): C swinging about B",
    "tangential": "tangential (the yaw acceleration acting on the arm B→C)",
}


def _classify(term: sp.Expr, s: BodyFrameSymbols) -> str:
    """Name one term of F_x or F_y the way the lecture does."""
    if term.has(s.r_dot):
        return "tangential"
    if term.has(s.u_dot) or term.has(s.v_dot):
        return "acceleration"
    if sp.degree(term, s.r) == 2:
        return "centripetal"
    return "coriolis"


def _tex(e: Any, names: dict) -> str:
    return sp.latex(e, symbol_names=names)


def _term_text(bf: BodyFrameResult, names: dict) -> str:
    s, mass = bf.symbols, bf.body.mass
    lines = []
    for label, eq in ((wrench_names(bf)[0], bf.equations[0]), (wrench_names(bf)[1], bf.equations[1])):
        parts = []
        for term in sp.Add.make_args(sp.expand(eq)):
            kind = _classify(term / mass, s)
            parts.append(f"${_tex(term, names)}$ — {_TERM_NAMES[kind]}")
        lines.append(f"- ${latex_name(label)}$: " + "; ".join(parts) + ".")
    return "\n".join(lines)


_eq = Equation.named


def _yes(flag: bool | None, what: str) -> str:
    return f"{what} (checked)." if flag else f"{what} — the check FAILED."


def _wrench_equations(bf: BodyFrameResult, values: list[sp.Expr], note: str = "") -> list[Equation]:
    return [_eq(n, e, note) for n, e in zip(wrench_names(bf), values)]


def _body_frame_steps(d: Derivation, bf: BodyFrameResult) -> list[Step]:
    s, c = bf.symbols, bf.checks
    names = display_names(d, s)
    X, Y, psi = d.model.q
    kin = [
        _eq(f"{q}_dot", e, "", rf"\dot{{{latex_name(str(q))}}}") for q, e in zip((X, Y, psi), bf.pose_rates)
    ] + [
        _eq(f"{q}_ddot", e, "", rf"\ddot{{{latex_name(str(q))}}}") for q, e in zip((X, Y, psi), bf.pose_accelerations)
    ]
    steps = [
        Step(
            "body_frame",
            "Equations in the body frame (u, v, r)",
            r"The wheels push along the robot's own axes, so the natural unknowns are the velocities of B "
            r"measured in the body frame: surge $u$, sway $v$ and yaw rate $r$. They fix the pose rates "
            r"through the heading, $(\dot X, \dot Y) = R(\psi)(u, v)$ and $\dot\psi = r$; differentiating "
            r"once more ($\dot\psi = r$ inside $R$) gives $\ddot X, \ddot Y, \ddot\psi$. A body-frame force "
            r"$(F_x, F_y)$ at B and a moment $M_z$ do virtual work "
            r"$(F_x, F_y)\cdot R^\top(\delta X, \delta Y) + M_z\,\delta\psi$, so the generalized forces of "
            r"the equations in $(X, Y, \psi)$ are $Q = A(\psi)(F_x, F_y, M_z)$ with $A$ below. Substituting "
            r"the rates into those equations and solving for the body-frame wrench gives the three "
            r"equations the lecture derives; "
            + _yes(c["frame_invariant"], "the heading ψ drops out of every one of them, as it must for a robot on flat ground"),
            kin
            + [_eq("A", bf.wrench_map, "Q = A(ψ) (F_x, F_y, M_z)"), _eq("L", bf.lagrangian, "L(u, v, r): no potential energy on flat ground")]
            + _wrench_equations(bf, bf.equations),
        ),
        Step(
            "quasi_velocity",
            "The same equations straight from L(u, v, r)",
            r"$u, v, r$ are not time derivatives of any coordinates (there is no angle whose rate is $v$): "
            r"they are quasi-velocities, and the Euler-Lagrange equation does not apply to them as if they "
            r"were $\dot q$. The form that does (Kirchhoff's, the planar case of the Euler-Poincaré or "
            r"Boltzmann-Hamel equations) adds the rotation of the frame in which the momenta are resolved: "
            r"with $p = \partial L/\partial(u, v)$ and $\pi = \partial L/\partial r$, "
            r"$F = \dot p + \omega\times p$ and $M_z = \dot\pi + (v_B\times p)_z$, $\omega = (0, 0, r)$. "
            + _yes(c["quasi_velocity_agrees"], "It reproduces the equations obtained in (X, Y, ψ) term by term"),
            [_eq("p_x", sp.diff(bf.lagrangian, s.u), "∂L/∂u"), _eq("p_y", sp.diff(bf.lagrangian, s.v), "∂L/∂v"),
             _eq("pi_z", sp.diff(bf.lagrangian, s.r), "∂L/∂r", r"\pi_{z}")]
            + _wrench_equations(bf, bf.quasi_velocity),
        ),
        Step(
            "naive_lagrange",
            "What d/dt ∂L/∂ν alone misses",
            r"Treating $u, v, r$ as if they were ordinary rates and writing "
            r"$F_x = \frac{d}{dt}\frac{\partial L}{\partial u}$ (and likewise for $F_y$, $M_z$) gives only "
            r"$M_{RB}\dot\nu$ "
            + ("(checked)" if c["naive_is_mass_matrix_times_nu_dot"] else "(check FAILED)")
            + ": every velocity-product term is lost. The lost terms are listed below; adding them back gives "
            + _yes(c["naive_plus_missing"], "the true equations")
            + r" They come from the body frame itself turning at the rate $r$: momentum resolved along axes "
            r"that rotate changes even when it is constant in the inertial frame, by $\omega\times p$. That "
            r"is why $-m v r$ and $+m u r$ survive even with the centre of mass at B ($x_{bc} = y_{bc} = 0$). "
            r"The lecture recovers them by letting $x_{bc}, y_{bc}$ carry rates in the chain rule and then "
            r"replacing $\dot x_{bc}, \dot y_{bc}$ by the body-frame velocity of C, "
            r"$(u - y_{bc} r,\; v + x_{bc} r)$; "
            + (
                _yes(c["lecture_patch_agrees"], r"done with the chain rule on $m r (x_{bc}^2 + y_{bc}^2)$, that device lands on exactly the missing terms")
                if c["lecture_patch_agrees"] is not None else "that device needs symbolic offsets, which this model does not have."
            )
            + " It is bookkeeping; the reason is the rotating frame.",
            [_eq(f"naive_{n}", e, "d/dt ∂L/∂ν alone", rf"\left.{latex_name(n)}\right|_{{\mathrm{{naive}}}}") for n, e in zip(wrench_names(bf), bf.naive)]
            + [_eq(f"missing_{n}", e, "true − naive", rf"\Delta {latex_name(n)}") for n, e in zip(wrench_names(bf), bf.missing)],
        ),
        Step(
            "newton_euler",
            "Newton-Euler: force and moment balance",
            r"The second route of the lecture balances forces and moments instead of energy. The centre of "
            r"mass C sits at $r_{BC}$ on the body, so its acceleration resolved in the body frame is "
            r"$a_C = \dot\nu_B + \omega\times v_B + \dot\omega\times r_{BC} + \omega\times(\omega\times r_{BC})$. "
            r"Newton gives $(F_x, F_y) = m\,a_C$; the moment about B is "
            r"$M_z = I_z\dot r + (r_{BC}\times m\,a_C)_z$, the moment about C plus the moment of $m\,a_C$ about B. "
            + _yes(c["newton_euler_agrees"], "The three equations agree with the energy route"),
            [_eq("a_Cx", bf.acceleration_C[0], "", r"a_{C,x}"), _eq("a_Cy", bf.acceleration_C[1], "", r"a_{C,y}")]
            + _wrench_equations(bf, bf.newton_euler),
        ),
        Step(
            "matrix_form",
            "Matrix-vector form M_RB ν̇ + C_RB(ν) ν = τ",
            r"The body-frame equations are linear in $\dot\nu$ with a constant rigid-body mass matrix "
            r"$M_{RB} = \partial^2 L/\partial\nu^2$ "
            + ("(constant: checked)" if c["mass_matrix_constant"] else "(NOT constant)")
            + r", and the velocity products collect into $C_{RB}(\nu)\,\nu$, built from the linear momentum "
            r"$p = \partial L/\partial(u, v)$: $C_{RB}\nu = (\omega\times p,\; (v_B\times p)_z)$. Written with "
            r"cross-product matrices this $C_{RB}$ is "
            + (r"skew-symmetric, $C_{RB} = -C_{RB}^\top$ (checked), " if c["coriolis_skew_symmetric"] else "NOT skew-symmetric (check failed), ")
            + r"so $\nu^\top C_{RB}\nu = 0$: these forces never change the kinetic energy. "
            + _yes(c["matrix_form_agrees"], r"$M_{RB}\dot\nu + C_{RB}\nu$ reproduces the three equations")
            + " Naming each acceleration term as the lecture does:\n\n"
            + _term_text(bf, names),
            [_eq("M_RB", bf.mass_matrix, "constant", r"M_{RB}"), _eq("C_RB", bf.coriolis_matrix, "C_RB = −C_RBᵀ", r"C_{RB}(\nu)"),
             _eq("C_RB_nu", (bf.coriolis_matrix * sp.Matrix(s.nu)).applyfunc(lambda e: tidy_body(e, [bf.body.mass])), "", r"C_{RB}(\nu)\,\nu")],
        ),
    ]
    return steps


def _reduced_steps(d: Derivation, bf: BodyFrameResult, red: ReducedResult) -> list[Step]:
    c = red.checks
    lam = red.multiplier
    A = d.constraint_matrix
    assert A is not None, "a reduced result comes from a constraint"
    force = (A.T * sp.Matrix([lam]))
    return [
        Step(
            "constraint",
            "No side slip: the constraint and its force",
            "The tyres do not slide sideways, so the velocity of B across the body is zero: "
            "A(q) q̇ = −sin ψ Ẋ + cos ψ Ẏ = 0. With the pose rates written in u, v, r this row is just "
            f"{to_sympy_string(red.constraint_body)} = 0. The multiplier adds Aᵀλ to the generalized forces: a force "
            "λ along the body's y axis, acting at B (no ψ component, so no moment about B). λ > 0 pushes the robot "
            "towards its left. On every motion the constraint allows its power λ v is zero, so it does no work. "
            "Mapping the wheel forces and Aᵀλ back to the body frame gives the applied wrench: the wheel torques "
            "push along x and turn the robot, λ is the whole of F_y"
            + (" (checked)." if c["multiplier_is_lateral_force"] and c["applied_frame_invariant"] else " (check FAILED)."),
            [_eq("A", A, "Pfaffian constraint A(q) q̇ = 0"), _eq("A_nu", red.constraint_body, "A(q) q̇ in body-frame velocities", r"A\,\dot q"),
             _eq("constraint_force", force, "Aᵀλ", r"A^\top\lambda")]
            + _wrench_equations(bf, red.applied, "applied: wheels and tyre"),
        ),
        Step(
            "reduced_equations",
            "Reduced equations in u and r",
            "Setting v = v̇ = 0 in the body-frame equations leaves two equations of motion, in u and r, and "
            "turns the F_y equation into the value of the multiplier: λ is exactly the sideways force the tyres "
            "must supply to keep v = 0. A second route projects the constrained Lagrange equations onto the "
            "motions the constraint allows, q̇ = S(q)(u, r): since A S = 0 the multiplier drops out of Sᵀ(…) "
            + ("(checked)" if c["projection_free_of_multiplier"] and c["null_space_annihilates_constraint"] else "(check FAILED)")
            + ", and "
            + _yes(c["projection_agrees"], "the result is the same pair of equations")
            + " The reduced mass matrix is constant"
            + (" (checked)." if c["reduced_mass_matrix_constant"] else " (check FAILED)."),
            [_eq("S", red.null_space, "q̇ = S(q) (u, r)")]
            + [_eq(n, e, f"= {to_sympy_string(rhs)}") for n, e, rhs in zip(wrench_names(bf)[::2], red.inertial, red.driving)]
            + [_eq(str(lam), red.lateral_force, "lateral tyre force (body +y, at B)"),
               _eq("M_red", red.mass_matrix, "", r"M_{\mathrm{red}}"), _eq("h_red", red.bias, "", r"h_{\mathrm{red}}")],
        ),
    ]


def planar_body_steps(d: Derivation, commentary: BodyFrameCommentary) -> list[Step]:
    """The lecture's steps (``body_frame``, ``quasi_velocity``, ``naive_lagrange``,
    ``newton_euler``, ``matrix_form``; with the no-side-slip constraint also ``constraint`` and
    ``reduced_equations``)."""
    bf, red = commentary.result, commentary.reduced
    steps = _body_frame_steps(d, bf)
    if red is not None:
        steps += _reduced_steps(d, bf, red)
    return steps
