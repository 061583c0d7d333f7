"""What each route to the joint torques costs, counted by the engine.

* :func:`recursion_ops`: the arithmetic of the recursive Newton-Euler pass as a program would run
  it: every intermediate vector component (ω_i, ω̇_i, a_i, a_ci, F_i, N_i, f_i, n_i) is computed
  once from the previous ones, so the count is Σ count_ops of each component's defining formula in
  terms of named intermediates, plus one sine and one cosine per joint. It grows like n.
* :func:`lagrange_ops`: the size (sympy's ``count_ops``) of the closed-form equations of motion that
  the Euler-Lagrange derivation writes, τ_k as one expression each: it grows much faster, because
  link k's expression carries every link beyond it and every pair of velocities.

:func:`planar_chain` builds the planar n-link chains the course compares on (links of a kinematic
tree: revolute joints about z, gravity along −y).
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from lagrangelab.core.model.model import Model
from lagrangelab.core.symbolic.records import Derivation

__all__ = ["Tape", "recursion_ops", "lagrange_ops", "planar_chain"]


class Tape:
    """Counts the operations of a recursion: :meth:`vec` names each non-trivial component of a
    computed vector by a fresh symbol and adds the operations of its formula."""

    def __init__(self) -> None:
        self.ops = 0
        self._n = 0

    def scalar(self, e: sp.Expr) -> sp.Expr:
        e = sp.sympify(e)
        if e.is_Atom or (e.is_Mul and len(e.args) == 2 and e.args[0] == -1 and e.args[1].is_Atom):
            return e  # a number, a name, or its negative: nothing to compute
        self.ops += int(sp.count_ops(e))
        self._n += 1
        return sp.Symbol(f"_t{self._n}", real=True)

    def vec(self, v: sp.Matrix) -> sp.Matrix:
        return v.applyfunc(self.scalar)

    def trig(self, model: Model) -> dict[sp.Expr, sp.Symbol]:
        """cos q and sin q of every coordinate as names (two evaluations per joint)."""
        out: dict[sp.Expr, sp.Symbol] = {}
        for q in model.q:
            out[sp.cos(q)] = sp.Symbol(f"c_{q}", real=True)
            out[sp.sin(q)] = sp.Symbol(f"s_{q}", real=True)
            self.ops += 2
        return out


def recursion_ops(model: Model) -> int:
    """The operations of one recursive Newton-Euler pass on ``model`` (see the module)."""
    from lagrangelab.core.symbolic.newton_euler import run_recursion

    tape = Tape()
    run_recursion(model, tape)
    return tape.ops


def lagrange_ops(d: Derivation) -> int:
    """The size of the Euler-Lagrange equations of motion of ``d``: Σ count_ops(τ_k)."""
    return int(sum(sp.count_ops(e) for e in d.equations))


def planar_chain(n: int) -> dict[str, Any]:
    """A planar chain of ``n`` links as a kinematic tree: joint k turns about z by q_k at the end
    of link k − 1 (length l_{k−1}), link k has mass m_k, its centre at lc_k along it and the
    inertia I_k about the two axes across it (a thin rod); gravity along −y."""
    links: list[dict[str, Any]] = [{"name": "base"}]
    params: dict[str, float] = {"g": 9.81}
    for k in range(1, n + 1):
        params |= {f"m{k}": 1.0, f"lc{k}": 0.5, f"I{k}": 0.083}
        if k < n:
            params[f"l{k}"] = 1.0
        origin = ["0", "0", "0"] if k == 1 else [f"l{k - 1}", "0", "0"]
        links.append({
            "name": f"link{k}", "parent": "base" if k == 1 else f"link{k - 1}",
            "joint": {"type": "revolute", "coordinate": f"q{k}", "axis": ["0", "0", "1"], "origin": {"xyz": origin}},
            "inertial": {"mass": f"m{k}", "origin": {"xyz": [f"lc{k}", "0", "0"]},
                         "inertia": [["0", "0", "0"], ["0", f"I{k}", "0"], ["0", "0", f"I{k}"]]},
        })
    return {"name": f"planar_chain_{n}", "title": f"Planar {n}-link chain (tree)",
            "coordinates": [f"q{k}" for k in range(1, n + 1)], "parameters": params,
            "links": links, "gravity": ["0", "-g", "0"]}
