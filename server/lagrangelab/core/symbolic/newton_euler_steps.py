"""The steps a student reads of the recursive Newton-Euler route (:mod:`.newton_euler`).

One step for the base (gravity as its acceleration), one outward step per moving link (ω, ω̇, the
accelerations of the origin and the centre of mass, the wrench the link needs), one inward step
per moving link from the leaves (the wrench through its joint and the joint's torque), and the
torques collected. Each equation's ``note`` says what the quantity is and in which frame.
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from lagrangelab.core.model.model import Model
from lagrangelab.core.symbolic.records import Equation, Step
from lagrangelab.core.symbolic.simplify import collect_linear

__all__ = ["recursion_steps", "shown"]


def _tidy(e: sp.Expr, masses: list[sp.Symbol]) -> sp.Expr:
    """Expanded and grouped by the masses: cheap (a trigsimp of every entry would cost more than
    the whole recursion)."""
    return collect_linear(sp.expand(e), masses)


def shown(value: Any, masses: list[sp.Symbol]) -> Any:
    """A display form of an expression or vector, exactly equal to it."""
    if isinstance(value, sp.MatrixBase):
        return value.applyfunc(lambda e: _tidy(e, masses))
    return _tidy(value, masses)


def _eq(name: str, latex: str, value: Any, note: str, masses: list[sp.Symbol]) -> Equation:
    return Equation.named(name, shown(value, masses), note, lhs_latex=latex)


def _base_step(model: Model, masses: list[sp.Symbol]) -> Step:
    root = (model.tree or [])[0]
    g = model.gravity if model.gravity is not None else sp.zeros(3, 1)
    return Step(
        "ne_base", "Start at the base: gravity as an upward acceleration",
        f"Frame 0 is the root link '{root.name}', fixed to the ground: it neither turns nor moves. "
        "Giving it the acceleration −g instead of zero is the recursion's one trick: every link then "
        "carries the acceleration a body would need to hover, so its weight is inside m a and no "
        "gravity term is needed anywhere else.",
        [_eq("omega_0", r"\omega_{0}", sp.zeros(3, 1), "the base does not turn", masses),
         _eq("omega_dot_0", r"\dot\omega_{0}", sp.zeros(3, 1), "", masses),
         _eq("a_0", r"a_{0}", -g, "minus the gravity vector of the model: the base accelerates 'up' by g", masses)],
    )


def _out_step(lm: Any, model: Model, masses: list[sp.Symbol]) -> Step:
    i, lk = lm.index, lm.link
    j = lk.joint
    coord = str(j.coordinate) if j.coordinate is not None else None
    kind = j.type
    joint_text = {
        "revolute": f"a revolute joint turning about its axis a = {list(j.axis)} by {coord}: it adds a·{coord}_dot "
                    f"to ω and a·{coord}_ddot plus the turning of the axis to ω̇",
        "prismatic": f"a prismatic joint sliding along a = {list(j.axis)} by {coord}: ω passes through unchanged, "
                     f"and the origin gains a·{coord}_ddot and the Coriolis term 2 ω × a·{coord}_dot",
        "fixed": "a fixed joint: the frame moves with its parent",
    }[kind]
    return Step(
        f"ne_out_{lk.name}", f"Outward, link {i} ({lk.name})",
        f"Frame {i} hangs from frame {lm.parent_index} through {joint_text}. Everything below is written in frame {i}: "
        "the parent's vectors are turned by Rᵀ, the transpose of this frame's orientation in the parent. "
        "The centre of mass sits at c in this frame; Newton and Euler then give the force and the moment "
        "the link needs for this motion.",
        [_eq(f"omega_{i}", rf"\omega_{{{i}}}", lm.omega, f"angular velocity of link {i}, in frame {i}", masses),
         _eq(f"omega_dot_{i}", rf"\dot\omega_{{{i}}}", lm.alpha, "angular acceleration", masses),
         _eq(f"a_{i}", rf"a_{{{i}}}", lm.accel, f"acceleration of frame {i}'s origin (the joint), gravity included", masses),
         _eq(f"a_c{i}", rf"a_{{c{i}}}", lm.accel_com, "acceleration of the centre of mass: a + ω̇ × c + ω × (ω × c)", masses),
         _eq(f"F_{i}", rf"F_{{{i}}}", lm.force, "Newton: F = m a_c, the net force the link needs", masses),
         _eq(f"N_{i}", rf"N_{{{i}}}", lm.moment, "Euler: N = I ω̇ + ω × (I ω), the net moment about the centre of mass", masses)],
    )


def _in_step(lm: Any, names: list[str], masses: list[sp.Symbol]) -> Step:
    i, lk = lm.index, lm.link
    kids = [k for k in names if k]
    carried = (f"It carries the wrenches of its children ({', '.join(kids)}), turned into frame {i} by their R and "
               "moved to this origin by r × f." if kids else "It is a leaf: nothing beyond it pushes back.")
    eqs = [_eq(f"f_{i}", rf"f_{{{i}}}", lm.f, f"force the parent exerts on link {i} through the joint, frame {i}", masses),
           _eq(f"n_{i}", rf"n_{{{i}}}", lm.n, f"moment the parent exerts on link {i}, about frame {i}'s origin", masses)]
    if lm.tau is not None:
        j = lk.joint
        what = "n" if j.type == "revolute" else "f"
        eqs.append(_eq(f"tau_{j.coordinate}", rf"\tau_{{{sp.latex(j.coordinate)}}}", lm.tau,
                       f"the joint supplies only the component of {what}_{i} along its axis: τ = aᵀ {what}_{i}", masses))
    return Step(
        f"ne_in_{lk.name}", f"Inward, link {i} ({lk.name})",
        f"Link {i} needs F_{i} and N_{i}; the parent must supply them plus whatever holds up the links beyond. {carried}",
        eqs,
    )


def recursion_steps(model: Model, links: list[Any], tau: list[sp.Expr]) -> list[Step]:
    """The steps of the recursion on ``model`` (``links``: the :class:`.newton_euler.LinkMotion` of
    every link, parents first)."""
    masses = sorted(model.mass_symbols, key=str)
    steps = [_base_step(model, masses)]
    moving = [lm for lm in links if lm.link.parent is not None]
    steps += [_out_step(lm, model, masses) for lm in moving]
    for lm in reversed(moving):
        kids = [c.link.name for c in moving if c.link.parent == lm.link.name]
        steps.append(_in_step(lm, kids, masses))
    steps.append(Step(
        "ne_torques", "The joint torques",
        "Read off one torque per joint: the same generalized forces the Euler-Lagrange equations give, "
        "found without differentiating anything.",
        [_eq(f"tau_{q}", rf"\tau_{{{sp.latex(q)}}}", t, "", masses) for q, t in zip(model.q, tau)],
    ))
    return steps
