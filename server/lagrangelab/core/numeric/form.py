"""The first-order form the numeric engine integrates, one shape for every model.

.. math::

    \\dot q = P(q)\\,v, \\qquad M(q)\\,\\dot v + h(q, v, t, u) = \\tau(u) + A(q)^\\top\\lambda,
    \\qquad A(q)\\,\\dot v + \\dot A v = 0

For a model in its coordinates v = q̇ and P = I (``rates`` is None); for a model with speeds
(see :mod:`.speeds`) v = ν, P is the speeds' map and M, h, A are the speed forms M_ν, h_ν,
B = A P. The simulator, the generated kernels and the energies read only this form, so a
behaviour follows from the form's structure and never from what the model is called.

:data:`FORMS` maps the name of a form (``"coordinates"``, and the ``simulator_form`` an
extension of :mod:`lagrangelab.core.symbolic.extensions` names) to its builder, so the numeric
engine asks the registry which form a derivation runs in and never tests it for speeds.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.symbolic.extensions import (
    COORDINATES,
    SpeedsExtension,
    result_of,
    simulator_forms,
)
from lagrangelab.core.symbolic.records import Derivation
from lagrangelab.core.symbolic.simplify import tidy
from lagrangelab.core.symbolic.speeds import SpeedsResult

__all__ = ["DynamicsForm", "coordinate_form", "declared_speeds", "speeds_form", "constraint_terms", "constraint_functions", "FORMS",
           "form_of"]


@dataclass(eq=False)
class DynamicsForm:
    """M v̇ + h = τ(u) + Aᵀλ with q̇ = P(q) v; every field symbolic, the parameters kept."""

    q: list[sp.Symbol]
    v: list[sp.Symbol]  #: the velocity variables: q̇ or the speeds ν
    t: sp.Symbol
    params: list[sp.Symbol]
    inputs: list[sp.Symbol]  #: what a simulation's input expressions give values to
    input_direct: bool  #: τ = u (else the inputs act inside h, through forces)
    mass_matrix: sp.Matrix
    #: builds h(q, v, t, u) (read it as :attr:`bias`): a run on the recursive path never needs
    #: it, and a 7-joint arm's C q̇ is seconds of sympy
    bias_of: Callable[[], sp.Matrix]
    rates: sp.Matrix | None = None  #: q̇ = P(q) v; None when v = q̇
    constraint_matrix: sp.Matrix | None = None  #: A(q), rows on v
    constraint_bias: sp.Matrix | None = None  #: Ȧ v = ∂(A v)/∂q · q̇
    constraint_functions: sp.Matrix | None = None  #: h(q) of the holonomic rows, 0 for the others
    holonomic: tuple[bool, ...] | list[bool] = ()
    kinetic_energy: sp.Expr = sp.Integer(0)
    potential_energy: sp.Expr = sp.Integer(0)
    #: all the model's speeds ν = S(q) v when v holds only the independent ones (Kane)
    speeds: sp.Matrix | None = None
    #: the multipliers λ(q, v, v̇, t, u) of constraints that the choice of v removed
    multipliers: sp.Matrix | None = None
    #: the symbols of v̇ that ``multipliers`` uses
    v_dot: list[sp.Symbol] | None = None

    @cached_property
    def bias(self) -> sp.Matrix:
        """h(q, v, t, u), built on first use by :attr:`bias_of`."""
        return self.bias_of()

    @property
    def n(self) -> int:
        return len(self.q)

    @property
    def n_constraints(self) -> int:
        return 0 if self.constraint_matrix is None else self.constraint_matrix.shape[0]

    @property
    def velocity_names(self) -> list[str]:
        return [str(s) for s in self.v]


def constraint_terms(d: Derivation) -> tuple[sp.Matrix, sp.Matrix]:
    """A(q) and :math:`\\dot A \\dot q = \\partial (A\\dot q)/\\partial q\\;\\dot q` (symbolic)."""
    qd = sp.Matrix(d.model.qd)
    A = d.constraint_matrix
    if A is None:
        raise ModelError("bad_shape", "This model has no constraints.", "model.constraints")
    return A, (A * qd).jacobian(d.model.q) * qd


def constraint_functions(d: Derivation) -> sp.Matrix:
    """h(q) per constraint row: the holonomic constraint's function, 0 for a Pfaffian row
    (which has no position-level form)."""
    return sp.Matrix([c.expr if c.kind == "holonomic" else sp.Integer(0) for c in d.model.constraints])


def coordinate_form(d: Derivation) -> DynamicsForm:
    """The form of a derivation ``d`` in its coordinates: v = q̇, M(q) q̈ + h = τ + Aᵀλ with
    h = C q̇ + g + ∂D/∂q̇ − Q (``Derivation.bias_vector``, built when first read)."""
    m = d.model
    A = Adq = H = None
    if d.multipliers and d.constraint_matrix is not None:
        A, Adq = constraint_terms(d)
        H = constraint_functions(d)
    return DynamicsForm(
        q=list(m.q), v=list(m.qd), t=m.t, params=list(m.parameters), inputs=list(m.inputs),
        input_direct=d.inputs_direct, mass_matrix=d.mass_matrix, bias_of=lambda: d.bias_vector,
        constraint_matrix=A, constraint_bias=Adq, constraint_functions=H,
        holonomic=[c.kind == "holonomic" for c in m.constraints],
        kinetic_energy=d.kinetic_energy, potential_energy=d.potential_energy,
    )


def declared_speeds(d: Derivation) -> SpeedsResult:
    """The equations of ``d`` in its model's speeds ν (a ModelError when it declares none)."""
    r: SpeedsResult | None = result_of(d, SpeedsExtension.name)
    if r is None:
        raise ModelError("bad_shape", "This model declares no speeds.", "model.speeds")
    return r


def speeds_form(d: Derivation) -> DynamicsForm:
    """The first-order form of ``d`` in its speeds, for the numeric engine (see
    :class:`~.form.DynamicsForm`): state (q, ν), q̇ = P(q) ν and M_ν ν̇ = w − h_ν with
    h_ν = C_ν ν + g_ν + damping − (applied − w). A constrained model runs in its independent
    speeds η instead (Kane): q̇ = P S η, Sᵀ M_ν S η̇ = driving − bias, with λ evaluated from the
    dependent rows, so the constraint holds exactly rather than to rounding."""
    r = declared_speeds(d)
    m = d.model
    n = m.n
    K = tidy(sp.expand((sp.Matrix(r.nu).T * r.mass_matrix * sp.Matrix(r.nu))[0, 0] / 2))
    common = {"q": list(m.q), "t": m.t, "params": list(m.parameters), "potential_energy": d.potential_energy}
    red = r.reduced
    if red is not None:
        eta = [r.nu[k] for k in red.independent]
        eta_dot = [r.nu_dot[k] for k in red.independent]
        nu_eta = red.null_space * sp.Matrix(eta)
        inputs = list(r.inputs) if r.inputs_direct else list(m.inputs)
        return DynamicsForm(
            v=eta, inputs=inputs, input_direct=False, mass_matrix=red.mass_matrix,
            bias_of=lambda: red.bias - sp.Matrix(red.driving), rates=(r.map * nu_eta).applyfunc(tidy),
            kinetic_energy=tidy(K.xreplace(dict(zip(r.nu, nu_eta)))), speeds=nu_eta,
            multipliers=sp.Matrix(red.multipliers), v_dot=eta_dot, **common,
        )
    w = sp.Matrix(r.inputs) if r.inputs_direct else sp.zeros(n, 1)
    forced = r.applied - w

    def h() -> sp.Matrix:
        return sp.Matrix(r.equations).xreplace({a: 0 for a in r.nu_dot}) - forced

    return DynamicsForm(
        v=list(r.nu), inputs=list(r.inputs) if r.inputs_direct else list(m.inputs), input_direct=r.inputs_direct,
        mass_matrix=r.mass_matrix, bias_of=h, rates=r.rates, kinetic_energy=K, **common,
    )


#: form name -> the builder of that form of a derivation
FORMS: dict[str, Callable[[Derivation], DynamicsForm]] = {
    COORDINATES: coordinate_form,
    SpeedsExtension.simulator_form: speeds_form,
}


def form_of(d: Derivation, name: str) -> DynamicsForm:
    """The form called ``name`` of ``d`` (a ModelError when ``d`` has no such form)."""
    if name not in simulator_forms(d) or name not in FORMS:
        raise ModelError("bad_shape", f"This model declares no {name} (its forms: {', '.join(simulator_forms(d))}).",
                         f"model.{name}")
    return FORMS[name](d)
