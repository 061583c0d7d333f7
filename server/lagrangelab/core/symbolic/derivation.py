"""The step-by-step Euler-Lagrange derivation of a model.

:func:`derive_equations` runs the textbook pipeline, each stage a step a student can read:

kinematics r_i(q) → Jacobians and virtual displacements δr_i = J_i δq → generalized forces
τ = Σ J_iᵀ F_i + Σ (∂ω_i/∂q̇)ᵀ T_i → D'Alembert Σ (F_i − d/dt(m_i v_i))·δr_i = 0 → kinetic energy
K = Σ ½ m_i v_iᵀ v_i + ½ ω_bᵀ I_b ω_b → potential V = −Σ m_i g·r_i + V_extra → L = K − V → the
three parts of τ_k = d/dt ∂L/∂q̇_k − ∂L/∂q_k (+ ∂D/∂q̇_k) → M(q) (as ∂²K/∂q̇_i∂q̇_j and as
Σ J_iᵀ m_i J_i + W_iᵀ I_i W_i) → Christoffel symbols c_ijk = ½(∂M_kj/∂q_i + ∂M_ki/∂q_j −
∂M_ij/∂q_k) → C_kj = Σ_i c_ijk q̇_i → g = ∂V/∂q → M q̈ + C q̇ + g = τ → Ṁ − 2C skew → Y Θ = τ.

The steps compute in one algebra (:mod:`.algebra`): a ring of canonical trigonometric
polynomials (the Fourier basis, or the polynomial basis of spatial arms) when the model's
expressions allow, else sympy trees; its display forms are the textbook ones of
:mod:`.simplify`. Every claimed identity (the two mass matrices agree, the canonical form equals
the Euler-Lagrange equations, ...) is checked, not assumed: identically in a ring, by
:func:`~.simplify.is_zero` on trees. The steps themselves, one function each with its prose, are in :mod:`.steps`; the
registered :mod:`.extensions` add theirs where the model's structure fits (a model with speeds
the steps of :mod:`.speeds`, a floating planar body those of :mod:`.planar_body`). The records
(:class:`Derivation`, :class:`Step`, :class:`Equation`) are in :mod:`.records`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import gc
import time
from collections.abc import Callable, Iterator
from typing import Any

import sympy as sp

from lagrangelab.core.model.model import Model
from lagrangelab.core.symbolic.angle_offsets import offsets_expanded
from lagrangelab.core.symbolic.extensions import EXTENSIONS, run_extension
from lagrangelab.core.symbolic.fourier_ring import NotInRing
from lagrangelab.core.symbolic.records import Derivation, DerivationChecks, Equation, Step
from lagrangelab.core.symbolic.simplify import polynomial_basis, trig_basis
from lagrangelab.core.symbolic.steps import COMPUTE_ORDER, Work
from lagrangelab.core.symbolic.steps_work import floating_point_note
from lagrangelab.core.symbolic.trig_ring import approximate_constants, single_angles

__all__ = ["Derivation", "DerivationChecks", "Equation", "Step", "collector_paused", "derive_equations", "STEP_IDS"]

STEP_IDS = (
    "kinematics", "virtual_displacements", "generalized_forces", "dalembert", "kinetic_energy",
    "potential_energy", "lagrangian", "partial_qdot", "time_derivative", "partial_q",
    "euler_lagrange", "mass_matrix", "christoffel", "coriolis", "gravity", "canonical_form",
    "skew_symmetry", "regressor",
)


class _InOrder:
    """Hands completed steps on in the contract's order (STEP_IDS), whatever order they were
    computed in, each with the seconds its computation took; ``on_ready`` gets each step held
    back for one shown before it, as soon as it is computed."""

    def __init__(self, d: Derivation, on_step: Callable[[Step], None] | None,
                 on_ready: Callable[[Step], None] | None = None) -> None:
        self.d, self.on_step, self.on_ready = d, on_step, on_ready
        self.pending: dict[str, Step] = {}
        self.next = 0

    def add(self, steps: list[Step], seconds: float) -> None:
        made = [dataclasses.replace(st, seconds=seconds / len(steps)) for st in steps]
        for st in made:
            if st.id in STEP_IDS:
                self.pending[st.id] = st
            else:
                self._emit(st)
        while self.next < len(STEP_IDS) and STEP_IDS[self.next] in self.pending:
            self._emit(self.pending.pop(STEP_IDS[self.next]))
            self.next += 1
        for st in made:
            if self.on_ready is not None and self.pending.get(st.id) is st:
                self.on_ready(st)

    def _emit(self, st: Step) -> None:
        self.d.steps.append(st)
        if self.on_step is not None:
            self.on_step(st)


def _run(fn: Callable[..., list[Step]], arg: Any, out: _InOrder) -> None:
    """Run one step function and pass on its steps with the time it took."""
    t0 = time.perf_counter()
    steps = fn(arg)
    if isinstance(arg, Work):
        steps = [floating_point_note(arg, st) for st in steps]
    out.add(steps, time.perf_counter() - t0)


@contextlib.contextmanager
def collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector paused for the block, as it was after.

    A derivation allocates millions of sympy nodes, ring terms and tuples that live on, and
    hardly any reference cycles; the collector, triggered by the count of allocations, walks
    the growing heap again and again to find none. Measured on a 9-coordinate arm (the Panda:
    7 joints and two fingers, 0.9 GB of expressions), in CPU seconds: 47 with the collector, 25
    paused (the ring's conversion of a 50 000-term sum to sympy: 1.1 s against 0.2 s), and the
    garbage it then found, 63 000 objects, is freed by the next collection after the block.
    Nested blocks leave the collector paused until the outermost ends."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def derive_equations(model: Model, on_step: Callable[[Step], None] | None = None,
                     on_ready: Callable[[Step], None] | None = None) -> Derivation:
    """Derive the equations of motion of ``model`` step by step.

    The k-th entry of ``equations`` is the expression that equals the k-th input:

    .. math:: \\tau_k = \\frac{d}{dt}\\frac{\\partial L}{\\partial \\dot q_k}
              - \\frac{\\partial L}{\\partial q_k} + \\frac{\\partial D}{\\partial \\dot q_k} - Q_k

    with Q the generalized force of the model's ``forces`` and ``torques`` (when those involve
    the inputs, the right-hand side is 0 instead and the inputs enter through Q).

    ``on_step`` is called with each completed :class:`Step`, in the contract's order (for
    progress streaming); ``on_ready`` with each step computed before a step shown ahead of it,
    as soon as it is computed (the same object ``on_step`` gets in its turn: its printing may
    start early). A step of a derivation given up (a ring failed: derived again on trees) may
    have been ready and is then never handed to ``on_step``.

    >>> from lagrangelab.core.model.builtin import load_builtin
    >>> d = derive_equations(load_builtin("pendulum"))
    >>> d.equations[0]
    m*(g*l*sin(theta) + l**2*theta_ddot)
    """
    start = time.perf_counter()
    emitted: set[str] = set()

    def once(st: Step) -> None:  # a step already streamed is not streamed again by the retry
        if st.id not in emitted:
            emitted.add(st.id)
            if on_step is not None:
                on_step(st)

    with collector_paused():
        try:
            d = _derive(model, once, rings=True, on_ready=on_ready)
        except NotInRing:  # a later expression left the ring: start again on expression trees
            d = _derive(model, once, rings=False, on_ready=on_ready)
    d.seconds = time.perf_counter() - start
    return d


def _derive(model: Model, on_step: Callable[[Step], None] | None, rings: bool,
            on_ready: Callable[[Step], None] | None = None) -> Derivation:
    rewritten = offsets_expanded(model)
    offsets: list[sp.Expr] = []
    if rewritten is not None:  # constant angles by the addition formulas: the polynomial basis
        model, offsets = rewritten
    d = Derivation(model=model)
    d.trig_basis, approximate = _basis_and_constants(model)
    floating = rings and d.trig_basis == "polynomial" and approximate
    work = Work(d, sorted(model.mass_symbols, key=str), rings=rings, floating=floating, angle_offsets=offsets)
    out = _InOrder(d, on_step, on_ready)
    with trig_basis(d.trig_basis):
        for fn in COMPUTE_ORDER:
            _run(fn, work, out)
        for ext in EXTENSIONS:
            _run(functools.partial(run_extension, ext), d, out)
    return d


def _kinematics(model: Model) -> list:
    return [e for b in model.bodies for e in [*b.com, *(b.rotation if b.rotation is not None else [])]]


def basis_of(model: Model) -> str:
    """The trigonometric basis a model is derived in (:func:`.simplify.trig_basis`), by the
    structure of its kinematics: "polynomial" for many single joint angles, or for single joint
    angles with constants that are approximations (:func:`.trig_ring.approximate_constants`:
    computed in floating point, which only the polynomial ring does), else "fourier"."""
    return _basis_and_constants(model)[0]


def _basis_and_constants(model: Model) -> tuple[str, bool]:
    """:func:`basis_of` and whether the model's constants are approximations (the polynomial
    ring then computes in floating point), each decided once from the kinematics."""
    exprs = _kinematics(model)
    approximate = approximate_constants(exprs)
    polynomial = polynomial_basis(exprs) or (approximate and bool(single_angles(sp.Add(*exprs))))
    return "polynomial" if polynomial else "fourier", approximate
