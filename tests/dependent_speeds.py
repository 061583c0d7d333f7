"""Comparing the engine's reduced equations in dependent speeds with ``KanesMethod``'s.

Kane's method with dependent speeds gives M u̇ = F for all speeds u = (u_ind, u_dep) and the
velocity constraints u_dep = A_rs u_ind; the engine gives M_red η̇ + bias = driving for its
independent speeds η. At a state on the constraints both give the same u̇_ind = η̇. Shared by
test_rolling_disc.py, test_sympy_mechanics_systems.py and bench/mechanics_discs.py.
"""

from __future__ import annotations

import sympy as sp


def relative(a: sp.Matrix, b: sp.Matrix) -> float:
    """max |a − b| over max(1, max |b|), entry by entry."""
    scale = max(1.0, *(abs(float(x)) for x in b))
    return max(abs(float(x - y)) for x, y in zip(a, b)) / scale


def engine_accelerations(d, state: dict, digits: int = 40) -> tuple[sp.Matrix, sp.Matrix]:
    """(q̇, η̇) of the engine's reduced equations M_red η̇ + bias = driving (inputs zero) at ``state``
    (q, the independent speeds η and the parameters)."""
    r = d.extensions["speeds"]
    red = r.reduced
    zero = {s: 0 for s in [*d.model.inputs, *r.inputs]}
    rhs = (sp.Matrix(red.driving) - red.bias).xreplace(zero).xreplace(state)
    eta_dot = red.mass_matrix.xreplace(state).evalf(digits).LUsolve(rhs.evalf(digits))
    eta = sp.Matrix([r.nu[k] for k in red.independent])
    qdot = (r.map * red.null_space * eta).xreplace(state).evalf(digits)
    return qdot, eta_dot


def eta_dot_disagreement(d, kane: tuple[sp.Matrix, sp.Matrix, sp.Matrix], state: dict, eta: dict,
                         dependent: list[sp.Symbol], digits: int = 40) -> float:
    """relative(η̇, u̇_ind) at (``state``, ``eta``): ``kane`` is (M, F, A_rs) in plain symbols, u̇ = M⁻¹ F
    with the ``dependent`` speeds set to A_rs η."""
    M_ref, F_ref, Ars = kane
    dep = Ars.xreplace(state) * sp.Matrix(list(eta.values()))
    full = state | eta | dict(zip(dependent, dep))
    u_dot = M_ref.xreplace(full).evalf(digits).LUsolve(F_ref.xreplace(full).evalf(digits))
    _, eta_dot = engine_accelerations(d, state | eta, digits)
    return relative(eta_dot, u_dot[:len(eta), 0])
