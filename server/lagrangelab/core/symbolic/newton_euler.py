"""The recursive Newton-Euler route to the joint torques of a kinematic tree (Lynch & Park §8.3).

Where the Euler-Lagrange route differentiates one scalar, the Lagrangian, the recursion walks the
tree twice, every quantity of a link written in that link's own frame {i}:

* outward, from the root: the angular velocity ω_i, the angular acceleration ω̇_i and the
  acceleration a_i of the frame's origin, from the parent's and the joint's motion,

  .. math::

      \\omega_i = R^\\mathsf{T}\\omega_p + a\\,\\dot q_i, \\qquad
      \\dot\\omega_i = R^\\mathsf{T}\\dot\\omega_p + (R^\\mathsf{T}\\omega_p)\\times a\\,\\dot q_i + a\\,\\ddot q_i,
      \\qquad a_i = R^\\mathsf{T}\\big(a_p + \\dot\\omega_p\\times r + \\omega_p\\times(\\omega_p\\times r)\\big)

  (R, r: the child frame's orientation and origin in the parent frame; a prismatic joint adds
  2 ω_i × a q̇_i + a q̈_i to a_i instead of turning ω), then the centre of mass's acceleration
  a_ci = a_i + ω̇_i × c + ω_i × (ω_i × c) and the wrench the link needs,
  F_i = m a_ci and N_i = I ω̇_i + ω_i × (I ω_i) (Euler's equations, about the centre);
* inward, from the leaves: the wrench the parent exerts through the joint,
  f_i = F_i + Σ R_c f_c and n_i = N_i + c × F_i + Σ (R_c n_c + r_c × R_c f_c), and the joint torque
  τ_i = aᵀ n_i (revolute) or aᵀ f_i (prismatic).

Gravity enters as an acceleration of the base, a_0 = −g: every link then "feels" its weight
without a gravity term anywhere else. :func:`newton_euler` returns the per-link quantities as
derivation steps (:class:`~.records.Step`) and τ(q, q̇, q̈); :func:`agreement` compares τ with the
Euler-Lagrange equations M q̈ + C q̇ + g of the engine's derivation; :mod:`.newton_euler_cost`
counts the operations of both routes.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.model import Model
from lagrangelab.core.model.tree import Link, axis_rotation, rpy_matrix
from lagrangelab.core.symbolic.records import Derivation, Step
from lagrangelab.core.symbolic.simplify import product_to_sum

__all__ = ["LinkMotion", "NewtonEuler", "newton_euler", "run_recursion", "refusal", "agreement", "euler_lagrange_tau",
           "AGREEMENT_STATES"]

#: random states (q, q̇, q̈) at which τ_NE and M q̈ + C q̇ + g are compared numerically
AGREEMENT_STATES = 20


@dataclass
class LinkMotion:
    """What the recursion computes for one link, every vector in the link's own frame."""

    link: Link
    index: int  #: 0 for the root, 1.. parents first
    R: sp.Matrix  #: the link frame's orientation in its parent's frame
    r: sp.Matrix  #: the link frame's origin in its parent's frame
    omega: sp.Matrix
    alpha: sp.Matrix  #: ω̇
    accel: sp.Matrix  #: acceleration of the frame's origin (gravity included as −g at the base)
    accel_com: sp.Matrix = field(default_factory=lambda: sp.zeros(3, 1))
    force: sp.Matrix = field(default_factory=lambda: sp.zeros(3, 1))  #: F_i = m a_ci
    moment: sp.Matrix = field(default_factory=lambda: sp.zeros(3, 1))  #: N_i = I ω̇ + ω × I ω
    f: sp.Matrix = field(default_factory=lambda: sp.zeros(3, 1))  #: force from the parent
    n: sp.Matrix = field(default_factory=lambda: sp.zeros(3, 1))  #: moment from the parent, about the origin
    tau: sp.Expr | None = None
    parent_index: int = 0


@dataclass
class NewtonEuler:
    """The recursion's result for one model: per-link quantities, τ, and the steps to read."""

    model: Model
    links: list[LinkMotion]
    tau: list[sp.Expr]
    steps: list[Step]


def refusal(model: Model) -> ModelError | None:
    """Why the recursion does not apply to ``model`` (None when it does): it needs a kinematic
    tree of links, and carries gravity and the bodies' inertia only."""
    where = "model"
    if model.tree is None:
        kind = ("a floating planar body" if any(b.planar for b in model.bodies) and model.speeds is not None
                else "bodies given by their positions r_i(q)")
        return ModelError("bad_shape", f"The Newton-Euler recursion walks a kinematic tree ('links' with joints); "
                                       f"this model has {kind}, not a tree.", f"{where}.links")
    for key, what in (("constraints", "constraints (a closed chain needs multipliers)"),
                      ("speeds", "generalized speeds"), ("forces", "applied forces"), ("torques", "applied torques"),
                      ("potential", "a potential besides gravity"), ("dissipation", "dissipation"),
                      ("kinetic_energy", "a kinetic energy given by hand")):
        if model.data.get(key):
            return ModelError("bad_shape", f"The Newton-Euler recursion here carries the links' inertia and gravity "
                                           f"only; this model has {what}.", f"{where}.{key}")
    return None


def _x(v: sp.Matrix) -> sp.Matrix:
    return v.applyfunc(lambda e: sp.expand(e))


def _joint_frame(lk: Link) -> tuple[sp.Matrix, sp.Matrix]:
    """(R, r): the child frame's orientation and origin in the parent frame, at the joint's value."""
    j = lk.joint
    assert j is not None
    Rrpy = rpy_matrix(j.rpy)
    if j.type == "revolute":
        return _x(Rrpy * axis_rotation(j.axis, j.coordinate)), j.xyz
    if j.type == "prismatic":
        return Rrpy, _x(j.xyz + Rrpy * j.axis * j.coordinate)
    return Rrpy, j.xyz


class _Exact:
    """How the recursion finishes each computed vector: expanded (the exact expressions), or
    named and counted by a :class:`~.newton_euler_cost.Tape`."""

    def __init__(self, model: Model, tape: Any = None) -> None:
        self.tape = tape
        self.trig = tape.trig(model) if tape is not None else {}

    def vec(self, v: sp.Matrix) -> sp.Matrix:
        return self.tape.vec(v) if self.tape is not None else _x(v)

    def scalar(self, e: sp.Expr) -> sp.Expr:
        return self.tape.scalar(e) if self.tape is not None else sp.expand(e)

    def frame(self, lk: Link) -> tuple[sp.Matrix, sp.Matrix]:
        R, r = _joint_frame(lk)
        return (R.xreplace(self.trig), r) if self.trig else (R, r)


def _outward(model: Model, fin: _Exact) -> list[LinkMotion]:
    """ω_i, ω̇_i, a_i, a_ci, F_i and N_i of every link, parents first."""
    rate = dict(zip(model.q, model.qd))
    acc = dict(zip(model.q, model.qdd))
    g = model.gravity if model.gravity is not None else sp.zeros(3, 1)
    out: dict[str, LinkMotion] = {}
    for i, lk in enumerate(model.tree or []):
        if lk.parent is None:
            out[lk.name] = LinkMotion(lk, i, sp.eye(3), sp.zeros(3, 1), sp.zeros(3, 1), sp.zeros(3, 1), _x(-g))
            continue
        p, j = out[lk.parent], lk.joint
        assert j is not None
        R, r = fin.frame(lk)
        w_in = fin.vec(R.T * p.omega)
        alpha = R.T * p.alpha
        accel = R.T * (p.accel + p.alpha.cross(r) + p.omega.cross(p.omega.cross(r)))
        omega = w_in
        if j.type == "revolute":
            qd, qdd = rate[j.coordinate], acc[j.coordinate]
            omega = w_in + j.axis * qd
            alpha = alpha + w_in.cross(j.axis * qd) + j.axis * qdd
        elif j.type == "prismatic":
            qd, qdd = rate[j.coordinate], acc[j.coordinate]
            accel = accel + 2 * w_in.cross(j.axis * qd) + j.axis * qdd
        lm = LinkMotion(lk, i, R, r, fin.vec(omega), fin.vec(alpha), fin.vec(accel))
        lm.parent_index = p.index
        _wrench_needed(lm, fin)
        out[lk.name] = lm
    return list(out.values())


def link_inertia(lk: Link) -> tuple[sp.Expr, sp.Matrix]:
    """The link's mass and its inertia tensor about the centre of mass in the link frame's axes."""
    if lk.mass is None:
        return sp.Integer(0), sp.zeros(3, 3)
    Rc = rpy_matrix(lk.com_rpy)
    inertia = lk.inertia if lk.inertia is not None else sp.zeros(3, 3)
    return lk.mass, _x(Rc * inertia * Rc.T)


def _wrench_needed(lm: LinkMotion, fin: _Exact) -> None:
    """a_ci = a_i + ω̇ × c + ω × (ω × c), F = m a_ci, N = I ω̇ + ω × (I ω)."""
    m, inertia = link_inertia(lm.link)
    c = lm.link.com
    lm.accel_com = fin.vec(lm.accel + lm.alpha.cross(c) + lm.omega.cross(lm.omega.cross(c)))
    lm.force = fin.vec(m * lm.accel_com)
    lm.moment = fin.vec(inertia * lm.alpha + lm.omega.cross(inertia * lm.omega))


def _inward(links: list[LinkMotion], fin: _Exact) -> None:
    """f_i, n_i from the leaves in, and τ_i = aᵀ n_i or aᵀ f_i."""
    children: dict[str, list[LinkMotion]] = {}
    for lm in links:
        if lm.link.parent is not None:
            children.setdefault(lm.link.parent, []).append(lm)
    for lm in reversed(links):
        if lm.link.parent is None:
            continue  # the ground's reaction on the root: no joint torque to read from it
        f, n = lm.force, lm.moment + lm.link.com.cross(lm.force)
        for ch in children.get(lm.link.name, []):
            fc = fin.vec(ch.R * ch.f)
            f = f + fc
            n = n + ch.R * ch.n + ch.r.cross(fc)
        lm.f, lm.n = fin.vec(f), fin.vec(n)
        j = lm.link.joint
        if j is not None and j.type in ("revolute", "prismatic"):
            lm.tau = fin.scalar((j.axis.T * (lm.n if j.type == "revolute" else lm.f))[0])


def run_recursion(model: Model, tape: Any = None) -> list[LinkMotion]:
    """Both passes on ``model``: exact expressions, or counted by ``tape`` (see :mod:`.newton_euler_cost`)."""
    fin = _Exact(model, tape)
    links = _outward(model, fin)
    _inward(links, fin)
    return links


def newton_euler(model: Model) -> NewtonEuler:
    """The recursion on ``model`` (a tree: see :func:`refusal`), with its steps.

    ``tau[k]`` is the generalized force of coordinate k as a function of q, q̇ and q̈: the same
    quantity as the k-th Euler-Lagrange equation M q̈ + C q̇ + g.
    """
    err = refusal(model)
    if err is not None:
        raise err
    links = run_recursion(model)
    by_coord = {lm.link.joint.coordinate: lm.tau for lm in links if lm.link.joint is not None and lm.tau is not None}
    tau = [sp.Integer(0) if by_coord.get(q) is None else by_coord[q] for q in model.q]
    from lagrangelab.core.symbolic.newton_euler_steps import recursion_steps

    return NewtonEuler(model, links, tau, recursion_steps(model, links, tau))


def euler_lagrange_tau(d: Derivation) -> list[sp.Expr]:
    """M q̈ + C q̇ + g of the engine's derivation, one entry per coordinate."""
    qdd, qd = sp.Matrix(d.model.qdd), sp.Matrix(d.model.qd)
    return list(d.mass_matrix * qdd + d.coriolis_matrix * qd + d.gravity_vector)


def _symbolic_zero(expr: sp.Expr, budget: int = 20000) -> bool:
    """``expr ≡ 0`` by exact expansion and product-to-sum, tried only when it is small."""
    e = sp.expand(expr)
    if e == 0:
        return True
    if len(sp.Add.make_args(e)) > budget:
        return False
    return sp.expand(product_to_sum(e)) == 0


def agreement(ne: NewtonEuler, d: Derivation, values: dict[sp.Symbol, float], states: int = AGREEMENT_STATES,
              seed: int = 17, symbolic: bool = True) -> tuple[bool, str, float]:
    """Whether τ_NE − (M q̈ + C q̇ + g) = 0: (agrees, how it was checked, the largest residual).

    Always numerically, at ``states`` random (q, q̇, q̈) with the parameters at ``values``,
    relative to the size of the torques; also identically when ``symbolic`` and the exact
    reduction closes (then "symbolic").
    """
    el = euler_lagrange_tau(d)
    m = ne.model
    syms = [*m.q, *m.qd, *m.qdd]
    params = list(values)
    both = sp.lambdify([*syms, *params], [*ne.tau, *el], "math", cse=True)  # one compile for both routes
    n = len(el)
    fixed = [float(values[p]) for p in params]
    rng = random.Random(seed)
    worst = 0.0
    for _ in range(states):
        x = [rng.uniform(-3.0, 3.0) for _ in syms] + fixed
        out = both(*x)
        tau_ne, tau_el = out[:n], out[n:]
        size = max(1.0, *(abs(v) for v in tau_el))
        worst = max(worst, *(abs(a - b) / size for a, b in zip(tau_ne, tau_el)))
    agrees = worst < 1e-9
    checked = f"numeric at {states} states"
    if agrees and symbolic and all(_symbolic_zero(a - b) for a, b in zip(ne.tau, el)):
        checked = "symbolic"
    return agrees, checked, worst
