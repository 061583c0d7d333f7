"""The Euler-Lagrange derivation, one function per step, each with the prose a student reads.

The functions run in the order of :data:`COMPUTE_ORDER` (a step may need what a later-shown
one computes: D'Alembert's check uses M and C) on a :class:`~.steps_work.Work` that carries
the elements of the derivation's algebra between them in a typed record
(:class:`~.steps_work.Elements`: ring elements, or expanded product-to-sum'ed sympy sums, see
:mod:`.algebra`); the readable forms, collected by the masses, are made once for display.
:func:`.derivation.derive_equations` runs them and shows the steps in the contract's order.

The steps are grouped by concept: :mod:`.steps_kinematics` (configuration to generalized
forces), :mod:`.steps_energy` (K, M, the Christoffel symbols, C, g), :mod:`.steps_dalembert`,
:mod:`.steps_lagrange` (L and the Euler-Lagrange equations, the canonical form) and
:mod:`.steps_properties` (Ṁ − 2C, M > 0, the regressor). None of them asks which algebra it
computes in: what differs between the rings and expression trees is the algebra's own method.
"""

from __future__ import annotations

from collections.abc import Callable

from lagrangelab.core.symbolic.steps_dalembert import dalembert
from lagrangelab.core.symbolic.steps_energy import (
    christoffel,
    coriolis,
    gravity,
    kinetic_energy,
    mass_matrix,
)
from lagrangelab.core.symbolic.steps_kinematics import (
    generalized_forces,
    kinematics,
    virtual_displacements,
)
from lagrangelab.core.symbolic.steps_lagrange import (
    canonical_form,
    euler_lagrange,
    lagrangian,
    partial_q,
    partial_qdot,
    potential_energy,
    time_derivative_step,
)
from lagrangelab.core.symbolic.steps_properties import regressor_step, skew_symmetry
from lagrangelab.core.symbolic.steps_work import Elements, Work

__all__ = ["COMPUTE_ORDER", "Elements", "Work"]

#: the step functions in the order they must run (each returns the steps it completes)
COMPUTE_ORDER: tuple[Callable[[Work], list], ...] = (
    kinematics, virtual_displacements, generalized_forces, kinetic_energy, mass_matrix, christoffel,
    coriolis, gravity, dalembert, potential_energy, lagrangian, partial_qdot, time_derivative_step,
    partial_q, euler_lagrange, canonical_form, skew_symmetry, regressor_step,
)
