"""The state and dynamics a scene shows, without any drawing (testable without a browser).

:class:`MechanismMotion` integrates any unconstrained model with the compiled forward dynamics
of its derivation, q̈ = M(q)⁻¹(τ − h(q, q̇, t, u)) (``service.numeric(model, params).forward``),
and reports the energies K(q, q̇), V(q); a tree whose structure allows the recursive path (a URDF
arm with numbers, :func:`lagrangelab.core.numeric.tree_path.tree_state`) gets both from the
articulated-body algorithm over its arrays instead, as ``POST /api/simulate`` does, its
constraints of constant rows (a mimic joint) and their multipliers included.

:class:`SpeedsMotion` integrates a model with speeds in its speed form, the state (q, ν) with
q̇ = P(q) ν and M_ν ν̇ = w − h_ν (or Kane's independent speeds of a constrained model), exactly
as ``POST /api/simulate`` does. :class:`MobileRobotMotion` drives a floating planar body by the
forces dual to its speeds (the mobile robot's F_x, F_y, M_z) and shows each term of the derived
speed equations at the current state (:meth:`~MobileRobotMotion.terms`: the terms are the
engine's, never typed here); :class:`DifferentialDriveMotion` drives the no-side-slip robot by
its wheel torques and reports λ. Which one a scene uses follows from the derivation's
structure (the scene kind its extensions name, :func:`lagrangelab.core.symbolic.extensions.scene_kind`),
never from the model's name; these classes are the scene's adapters of the speeds and
planar-body extensions and read their results (``extensions.result_of``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.app.service import ModelService
from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.expressions import to_sympy_string
from lagrangelab.core.numeric.compiled import NumericModel
from lagrangelab.core.numeric.tree_path import TreeState, tree_state
from lagrangelab.core.symbolic.extensions import PlanarBodyExtension, SpeedsExtension, result_of
from lagrangelab.core.symbolic.planar_body import BodyFrameCommentary
from lagrangelab.core.symbolic.speeds import SpeedsResult
from lagrangelab.scene.dynamics import PHYSICS_DT_S, rk4_step
from lagrangelab.scene.planar_geometry import wheels_of

#: Baumgarte's ω (1/s) of the scenes' holonomic constraints; ω·dt = 0.04 at the physics step
SCENE_STABILIZATION = 10.0

__all__ = ["MechanismMotion", "SpeedsMotion", "MobileRobotMotion", "DifferentialDriveMotion", "Term",
           "is_floating_planar_body"]


def _check_finite(q: np.ndarray, qd: np.ndarray) -> None:
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))) or np.max(np.abs(qd), initial=0.0) > 1e6:
        raise ModelError("diverged", "The motion diverged; press Reset or change the parameters.", "")


class MechanismMotion:
    """One unconstrained model in motion: (q, q̇, t) advanced by RK4 on the derived dynamics."""

    def __init__(self, spec: Any, params: dict[str, float] | None = None, *, svc: ModelService) -> None:
        self.service = svc
        self.spec = spec
        self.derivation = self.service.derive(spec)
        self.model = self.derivation.model
        self.n = self.model.n
        self.params: dict[str, float] = {}
        self.numeric: NumericModel
        self.set_params(params or {})
        self.q0 = np.zeros(self.n)
        self.qd0 = np.zeros(self.n)
        self.u = np.zeros(len(self.model.inputs))
        #: the Lagrange multipliers λ of the last evaluation (constrained models)
        self.multipliers = np.zeros(len(self.derivation.multipliers))
        self.reset()

    @property
    def constrained(self) -> bool:
        return bool(self.derivation.multipliers)

    @property
    def stabilization(self) -> float:
        """Baumgarte's ω for models with holonomic constraints (0 otherwise): a start off the
        constraint (a slider moved x(0), or l) is pulled onto it within about 1/ω seconds
        instead of keeping its error forever."""
        return SCENE_STABILIZATION if any(c.kind == "holonomic" for c in self.model.constraints) else 0.0

    def set_params(self, values: dict[str, float]) -> None:
        """Take new parameter values (ModelError bad_parameter if unphysical); the compiled
        dynamics are the model's, shared by every parameter set."""
        merged = {str(k): float(v) for k, v in self.model.parameters.items()}
        merged.update({k: float(v) for k, v in values.items()})
        self.numeric = self.service.numeric(self.spec, merged)
        #: the recursive path when the structure allows it (a URDF arm with numbers): its first
        #: frame then lambdifies no M, h, K (seconds of sympy for a 7-joint arm)
        self.tree: TreeState | None = tree_state(self.numeric)
        self.params = merged

    def reset(self, q0: np.ndarray | None = None, qd0: np.ndarray | None = None) -> None:
        if q0 is not None:
            self.q0 = np.asarray(q0, float).copy()
        if qd0 is not None:
            self.qd0 = np.asarray(qd0, float).copy()
        self.q, self.qd, self.t = self.q0.copy(), self.qd0.copy(), 0.0

    def accel(self, q: np.ndarray, qd: np.ndarray, t: float) -> np.ndarray:
        """q̈ from the compiled forward dynamics at the current inputs ``self.u``.

        A constrained model solves M q̈ + h = τ + Aᵀλ with A q̈ + Ȧ q̇ = 0 (the engine's KKT
        solve, with Baumgarte's terms of :attr:`stabilization`) and keeps λ in :attr:`multipliers`;
        a tree on the recursive path (its constraints, if any, of constant rows c(q) = A q + c₀:
        a mimic joint) solves the same system from its arrays (:meth:`.tree_path.TreeState.solve`:
        ABA and one solve per row), evaluating no symbolic M or h.
        """
        return self._accel_with(q, qd, self.u, t)

    def _accel_with(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray, t: float) -> np.ndarray:
        if self.tree is not None:  # (constraints of constant rows too: the same KKT and Baumgarte terms)
            qdd_tree, lam_tree = self.tree.solve(q, qd, u, self.stabilization)
            if self.constrained:
                self.multipliers = lam_tree
            return qdd_tree
        if self.constrained:
            qdd, lam = self.numeric.accelerations(t, q[None, :], qd[None, :], np.asarray(u, np.float64)[None, :],
                                                  stabilization=self.stabilization)
            if lam is not None:
                self.multipliers = np.asarray(lam[0], np.float64)
            return np.asarray(qdd[0], float)
        return self.numeric.forward(q, qd, u, t)

    def step(self, h: float = PHYSICS_DT_S) -> None:
        q, qd = rk4_step(self.accel, self.q, self.qd, self.t, h)
        _check_finite(q, qd)
        self.q, self.qd, self.t = q, qd, self.t + h

    def energies(self) -> tuple[float, float]:
        """(K, V) at the current state, joules."""
        if self.tree is not None:
            return self.tree.energies(self.q, self.qd)
        return self.numeric.kinetic_energy(self.q, self.qd), self.numeric.potential_energy(self.q)

    def gravity_gradient(self) -> np.ndarray:
        """∂V/∂q at the current q (the derivation's gravity vector g(q))."""
        return self.numeric.gravity(self.q)


def is_floating_planar_body(derivation: Any) -> bool:
    """The mobile-robot scenes apply to a floating planar body in body-frame speeds (the
    derivation's structure: :mod:`lagrangelab.core.symbolic.planar_body`), whatever its name."""
    return result_of(derivation, PlanarBodyExtension.name) is not None


@dataclass
class Term:
    """One term of a speed equation: the equation's name (the force it equals), the term as
    sympy text, and its value now."""

    equation: str  # "F_x", "F_y" or "M_z" for the mobile robot
    label: str
    value: float


class SpeedsMotion(MechanismMotion):
    """A model with speeds in motion in its speed form: ``q`` and ``v`` (the speeds ν, or Kane's
    independent speeds η of a constrained model), advanced by RK4 with q̇ = P(q) v.

    ``qd`` (the coordinate rates) is kept up to date for the energies and the 3D drawing.
    """

    speed_numeric: NumericModel

    def __init__(self, spec: Any, params: dict[str, float] | None = None, *, svc: ModelService) -> None:
        super().__init__(spec, params, svc=svc)
        speeds: SpeedsResult | None = result_of(self.derivation, SpeedsExtension.name)
        if speeds is None:
            raise ModelError("bad_shape", "This scene needs a model with speeds.", "model.speeds")
        #: the equations in the model's speeds (the speeds extension's result)
        self.speed_equations: SpeedsResult = speeds

    def set_params(self, values: dict[str, float]) -> None:
        super().set_params(values)
        self.speed_numeric = self.service.numeric(self.spec, self.params, speeds=True)

    def reset(self, q0: np.ndarray | None = None, qd0: np.ndarray | None = None) -> None:
        super().reset(q0, qd0)
        nv = len(self.speed_numeric.form.v)
        self.v = np.zeros(nv)
        self.qd = np.zeros(self.n)
        self.multipliers = np.zeros(len(self.derivation.multipliers))

    def forces(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """The input values of the speed form at this state (subclasses apply their commands)."""
        return np.zeros(len(self.speed_numeric.form.inputs))

    def _vdot(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """v̇ of the speed form at this state, under the subclass's forces."""
        return self.speed_numeric.accelerations(t, q[None, :], v[None, :], self.forces(q, v, t)[None, :])[0][0]

    def _qdot(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        return self.speed_numeric.coordinate_rates(q[None, :], v[None, :])[0]

    def step(self, h: float = PHYSICS_DT_S) -> None:
        q, v = rk4_step(self._vdot, self.q, self.v, self.t, h, rates=self._qdot)
        _check_finite(q, v)
        self.q, self.v, self.t = q, v, self.t + h
        self.qd = self.speed_numeric.coordinate_rates(q[None, :], v[None, :])[0]
        self._update_multipliers()

    def _update_multipliers(self) -> None:
        num = self.speed_numeric
        if num.form.multipliers is None:
            return
        Q, V = self.q[None, :], self.v[None, :]
        U = self.forces(self.q, self.v, self.t)[None, :]
        vdot = num.accelerations(self.t, Q, V, U)[0]
        self.multipliers = np.asarray(num.removed_multipliers(np.array([self.t]), Q, V, vdot, U)[0], float)

    def nu(self) -> np.ndarray:
        """Every speed ν now."""
        return self.speed_numeric.all_speeds(self.q[None, :], self.v[None, :])[0]

    def nu_dot(self) -> np.ndarray:
        """ν̇ now (of the state's speeds, mapped to all of them by S when Kane's are used)."""
        vdot = self._vdot(self.q, self.v, self.t)
        red = self.speed_equations.reduced
        if red is None:
            return vdot
        out = np.zeros(self.n)
        out[red.independent] = vdot  # the dependent speeds of a constant S stay zero (no side slip)
        return out

    def energies(self) -> tuple[float, float]:
        K, V = self.speed_numeric.energies(self.q[None, :], self.v[None, :])
        return float(K[0]), float(V[0])


class MobileRobotMotion(SpeedsMotion):
    """A floating planar body driven by the forces dual to its speeds (for the mobile robot
    F_x, F_y at B and M_z about B, in the body frame).

    ``drag`` (N·s/m) and ``drag_r`` (N·m·s) add a linear resistance −d u, −d v, −d_r r to the
    inputs so that constant inputs lead to a steady motion; set them to 0 for the bare model.
    """

    def __init__(self, spec: Any, params: dict[str, float] | None = None, *, svc: ModelService) -> None:
        super().__init__(spec, params, svc=svc)
        d = self.derivation
        if not is_floating_planar_body(d) or d.constraint_matrix is not None or not self.speed_equations.inputs_direct:
            raise ModelError("bad_shape", "This scene needs a free floating planar body driven by the forces of its speeds.", "model")
        self.body_input = np.zeros(3)  # commanded forces of the speeds (F_x, F_y, M_z)
        self.drag = 0.0
        self.drag_r = 0.0
        self.equation_names = [str(w) for w in self.speed_equations.inputs]
        self._terms = self._term_functions()

    def applied_body(self, nu: np.ndarray) -> np.ndarray:
        """The forces of the speeds actually applied: the commanded values minus the drag."""
        return self.body_input - np.array([self.drag * nu[0], self.drag * nu[1], self.drag_r * nu[2]])

    def forces(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        return self.applied_body(v)

    def generalized_input(self, q: np.ndarray, body: np.ndarray) -> np.ndarray:
        """The model's own inputs τ (for the mobile robot F_X, F_Y, M_z) that the forces w of the
        speeds amount to: w = P(q)ᵀ τ, so τ = P(q)⁻ᵀ w."""
        num = self.speed_numeric
        P = num.state_values(list(self.speed_equations.map), np.asarray(q, float)[None, :],
                                np.zeros((1, len(num.form.v))))[0].reshape(self.n, self.n)
        return np.linalg.solve(P.T, np.asarray(body, dtype=float))

    def _term_functions(self) -> list[tuple[str, str, sp.Expr]]:
        """(equation, term text, term) for every term of the derived speed equations."""
        return [(name, to_sympy_string(term), term)
                for name, eq in zip(self.equation_names, self.speed_equations.equations) for term in sp.Add.make_args(sp.expand(eq))]

    def terms(self) -> list[Term]:
        """Each term of the derived speed equations at the current state (N or N·m)."""
        num = self.speed_numeric
        f = num.core.vector_function_with(list(self.speed_equations.nu_dot), [t for _, _, t in self._terms])
        U = self.forces(self.q, self.v, self.t)[None, :]
        values = f(self.q[None, :], self.v[None, :], np.array([self.t]), self.nu_dot()[None, :], U, num.pvals)[0]
        return [Term(eq, label, float(x)) for (eq, label, _), x in zip(self._terms, values)]


class DifferentialDriveMotion(SpeedsMotion):
    """A floating planar body on wheels with no side slip (Kane's independent speeds u, r) driven
    by its wheel torques, with the lateral tyre force λ.

    ``motor_damping`` c (N·m·s/rad) is a viscous loss in each wheel motor, τ = τ_cmd − c ω with
    the wheel rates ω_R = (u + b r)/ρ, ω_L = (u − b r)/ρ (right wheel at body y = −b; b and ρ
    from the model's ``scene.wheels``), so that constant commands give a steady motion.
    """

    def __init__(self, spec: Any, params: dict[str, float] | None = None, *, svc: ModelService) -> None:
        super().__init__(spec, params, svc=svc)
        bf: BodyFrameCommentary | None = result_of(self.derivation, PlanarBodyExtension.name)
        if bf is None or bf.reduced is None or len(self.model.inputs) != 2:
            raise ModelError("bad_shape", "This scene needs a floating planar body with no side slip and two wheel torques.", "model")
        self.command = np.zeros(2)
        self.motor_damping = 0.0
        #: the wheels of the model's ``scene.wheels`` (None: no wheel rates, so no motor damping)
        self.wheels = wheels_of(self.model)

    def wheel_rates(self, nu: np.ndarray) -> np.ndarray:
        """ω_R, ω_L of the wheels (zero when the model gives no ``scene.wheels``)."""
        if self.wheels is None:
            return np.zeros(2)
        u, _, r = nu
        b, rho = self.wheels.at(self.params)
        return np.array([(u + b * r) / rho, (u - b * r) / rho])

    def forces(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        nu = self.speed_numeric.all_speeds(q[None, :], v[None, :])[0]
        return self.command - self.motor_damping * self.wheel_rates(nu)
