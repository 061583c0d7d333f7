"""What the steps of the derivation share: the :class:`Work` they run on, with its typed
:class:`Elements` (the algebra's elements each step hands on), and the helpers that make a
step's records."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from lagrangelab.core.model.model import Model
from lagrangelab.core.symbolic.algebra import AGREES_TOLERANCE, ExprAlgebra
from lagrangelab.core.symbolic.records import Derivation, Equation, Step
from lagrangelab.core.symbolic.shown import ShownMatrix, held
from lagrangelab.core.symbolic.simplify import (
    display,
    textbook,
)
from lagrangelab.core.symbolic.trig_ring import APPROXIMATE_DIGITS, CHECK, CHOP

#: an element of the derivation's algebra (a ring element, or an expanded sympy sum)
El = Any


@dataclass(slots=True)
class BodyElements:
    """A body's mass, J (3×n), and when it rotates with an inertia W (3×n), I (3×3) and ω (3)
    as elements of the derivation's algebra."""

    mass: El
    J: list[list[El]]
    W: list[list[El]] | None = None
    I: list[list[El]] | None = None
    omega: list[El] | None = None


@dataclass(slots=True)
class Elements:
    """The algebra's elements the steps hand each other, by name (a misspelt name is an
    AttributeError, not a silently new key). Each is filled by the step named in its comment."""

    V: El = None  #: V = V_gravity + V_extra (generalized_forces)
    Qg: list[El] = field(default_factory=list)  #: Σ J_iᵀ m_i g (generalized_forces)
    Qx: list[El] = field(default_factory=list)  #: the applied generalized force Q (generalized_forces)
    K: El = None  #: the kinetic energy (kinetic_energy)
    Mx: list[list[El]] = field(default_factory=list)  #: M(q) (kinetic_energy)
    bodies: dict[int, BodyElements] = field(default_factory=dict)  #: each body converted once
    dM: list[list[list[El]]] = field(default_factory=list)  #: dM[i] = ∂M/∂q_i (christoffel)
    cx: list[list[list[El]]] = field(default_factory=list)  #: c_ijk (christoffel)
    Cx: list[list[El]] = field(default_factory=list)  #: C(q, q̇) (coriolis)
    gx: list[El] = field(default_factory=list)  #: g(q) = ∂V/∂q (gravity)
    damp_x: list[El] = field(default_factory=list)  #: ∂D/∂q̇ (gravity)
    constraint_force: sp.Matrix = field(default_factory=lambda: sp.zeros(0, 1))  #: Aᵀλ as sympy (gravity)
    cfx: list[El] = field(default_factory=list)  #: Aᵀλ in the algebra (gravity)
    tdv_x: list[El] = field(default_factory=list)  #: d/dt ∂L/∂q̇ (time_derivative)
    pq_x: list[El] = field(default_factory=list)  #: ∂L/∂q (partial_q)
    el_x: list[El] = field(default_factory=list)  #: the Euler-Lagrange left-hand sides (euler_lagrange)
    skew_ok: bool = False  #: N + Nᵀ = 0 (skew_symmetry)
    ke_sampled: bool = False  #: K checked at random states in an exact ring (kinetic_energy, M too large)


@dataclass
class Work:
    """What the steps hand each other: the derivation being filled and the expanded forms."""

    d: Derivation
    collect_by: list[sp.Symbol]
    x: Elements = field(default_factory=Elements)  #: the algebra's elements by name (Mx, dM, Cx, ...)
    alg: ExprAlgebra = field(default_factory=ExprAlgebra)
    #: False: compute on expression trees even where a ring would do (the fallback of a model
    #: whose later expressions leave the ring)
    rings: bool = True
    #: the model's constants are approximations (:func:`.trig_ring.approximate_constants`): the
    #: ring computes in floating point
    floating: bool = False
    #: the constraints' expressions are outside the algebra's ring (a square root): the constraint
    #: force Aᵀλ stays a sympy tree, unexpanded, and is added to the equations' display forms
    constraints_apart: bool = False
    #: the sines and cosines of constant angles the derivation wrote by the addition formulas
    #: (:func:`.angle_offsets.offsets_expanded`), for the kinematics step to say so
    angle_offsets: list[sp.Expr] = field(default_factory=list)

    @property
    def m(self) -> Model:
        return self.d.model

    def tb(self, e: sp.Expr) -> sp.Expr:
        return textbook(e, self.collect_by)

    def disp(self, e: sp.Expr) -> sp.Expr:
        return display(e, self.collect_by)

    def show(self, x: Any) -> sp.Expr:
        """The display form of an element of the algebra."""
        return self.alg.display(x, self.collect_by)

    def shown(self, x: Any, keep: set[sp.Symbol] | None = None) -> Any:
        """The display form of an element (``keep``: factored, :meth:`.algebra.RingAlgebra.factored`)
        for the printed answer: made when first read (:class:`.shown.Shown`) where the algebra's
        elements pickle, else now (:meth:`.algebra.ExprAlgebra.shown`). A record that holds it
        is set by :meth:`hold`."""
        return self.alg.shown(x, self.collect_by, keep)

    def shown_matrix(self, rows: list[list[Any]], keep: set[sp.Symbol] | None = None) -> Any:
        """A matrix of :meth:`shown` entries: made when first read (:class:`.shown.ShownMatrix`)
        where they are, else a sympy matrix now."""
        entries = [[self.shown(x, keep) for x in row] for row in rows]
        if held(entries):
            return ShownMatrix(entries)
        return sp.Matrix(entries)

    def hold(self, name: str, forms: Any) -> Any:
        """Set the record ``name`` to ``forms`` (:meth:`shown`'s): held unmade
        (:meth:`.records.Derivation.hold`) where they are display forms; ``forms`` returned."""
        if held(forms):
            self.d.hold(name, forms)
        else:
            setattr(self.d, name, forms)
        return forms

    def sum(self, terms: Any) -> Any:
        return self.alg.sum(terms)

    def scale(self, x: Any, factor: sp.Expr) -> Any:
        return self.alg.scale(x, factor)

    def td(self, x: Any) -> Any:
        """dx/dt = Σ_i ∂x/∂q_i q̇_i + ∂x/∂q̇_i q̈_i along the motion."""
        A, m = self.alg, self.m
        return A.sum([*(A.scale(A.diff(x, qi), qdi) for qi, qdi in zip(m.q, m.qd)),
                      *(A.scale(A.diff(x, qdi), qddi) for qdi, qddi in zip(m.qd, m.qdd))])


def new_step(step_id: str, title: str, text: str, equations: list | None = None) -> Step:
    """A step's record (no equations: an empty list)."""
    return Step(step_id, title, text, equations or [])


def eq(lhs: str, lhs_latex: str, rhs: Any, note: str = "") -> Equation:
    """An equation's record, ``lhs = rhs``."""
    return Equation(lhs, lhs_latex, rhs, note)


def tex_name(name: str) -> str:
    """A body's or link's name inside \\mathrm{}: underscores escaped (upper_arm, not upper_{a}rm)."""
    return name.replace("_", r"\_")


def delta(sym: sp.Symbol) -> sp.Symbol:
    """δq for a coordinate q (the virtual displacement's symbol)."""
    return sp.Symbol(f"delta_{sym}", real=True)


def floating_point_note(w: Work, st: Step) -> Step:
    """``st`` with what it computed in floating point said, when the derivation's algebra is the
    floating-point ring (:attr:`.trig_ring.TrigRing.floating`): the first step that uses it says
    why and to which tolerances, the later ones refer to it."""
    if not w.alg.floating or st.id == "kinematics":
        return st
    if st.id == "virtual_displacements":
        note = (
            r" This model's constant rotations are approximations: the cosines and sines of its "
            r"angles that are no multiple of $\pi/2$, and its axes of irrational length, are written "
            rf"as rationals of more than {APPROXIMATE_DIGITS} digits, so the kinematics above is exact "
            r"only for those stand-ins. From here on every step computes in double-precision floating "
            r"point (polynomials in $\sin q_i$, $\cos q_i$ with float coefficients, $\sin^2 q_i$ "
            rf"reduced to $1 - \cos^2 q_i$): a term below {CHOP:g} of the largest coefficient met is "
            rf"dropped as rounding residue, each identity is checked to {CHECK:g} of it, and the "
            rf"kinetic energy from the velocities is compared with $\tfrac12\dot q^\top M\dot q$ at "
            rf"three random states to {AGREES_TOLERANCE:g} relative. Nothing is left unexpanded; the "
            r"displayed numbers are rounded.")
    else:
        note = r" (Computed in floating point, as said under Virtual displacements.)"
    return dataclasses.replace(st, text=st.text + note)
