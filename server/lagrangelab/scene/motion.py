"""The state and dynamics a scene shows, without any drawing (testable without a browser).

:class:`MechanismMotion` integrates any unconstrained model with the compiled forward dynamics
of its derivation, q̈ = M(q)⁻¹(τ − h(q, q̇, t, u)) (``service.numeric(model, params).forward``),
and reports the energies K(q, q̇), V(q).

:class:`MobileRobotMotion` integrates the mobile robot in its inertial coordinates q = (X, Y, ψ)
(pose of the reference point B) with the generalized forces obtained by turning the body-frame
inputs into the inertial frame,

.. math:: F_X + i F_Y = e^{i\\psi}(F_x + i F_y),

and reads back the body-frame velocities of B,
u + i v = e^{-iψ}(Ẋ + i Ẏ), r = ψ̇, and their rates u̇ = cos ψ Ẍ + sin ψ Ÿ + r v,
v̇ = −sin ψ Ẍ + cos ψ Ÿ − r u, ṙ = ψ̈. With C at (x_bc, y_bc) in the body frame, m and I_z
(about C), the body-frame equations are

.. math::
   F_x &= m(\\dot u - v r - x_{bc} r^2 - y_{bc}\\dot r) \\\\
   F_y &= m(\\dot v + u r + x_{bc}\\dot r - y_{bc} r^2) \\\\
   M_z &= (I_z + m(x_{bc}^2 + y_{bc}^2))\\dot r + m x_{bc}(\\dot v + u r) - m y_{bc}(\\dot u - v r)

and :meth:`MobileRobotMotion.terms` gives the value of each of their terms at the current state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lagrangelab.app.service import ModelService
from lagrangelab.core.errors import ModelError
from lagrangelab.scene.dynamics import PHYSICS_DT_S, rk4_step

#: Baumgarte's ω (1/s) of the scenes' holonomic constraints; ω·dt = 0.04 at the physics step
SCENE_STABILIZATION = 10.0

__all__ = ["MechanismMotion", "MobileRobotMotion", "DifferentialDriveMotion", "Term", "is_mobile_robot"]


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
        self.numeric = None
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
        numeric = self.service.numeric(self.spec, merged)
        if self.derivation.multipliers and not getattr(numeric, "n_constraints", 0):
            raise ModelError("bad_shape", "This model has constraints and the constrained solver is not available.", "model.constraints")
        self.numeric = numeric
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
        solve) and keeps λ in :attr:`multipliers`.
        """
        return self._accel_with(q, qd, self.u, t)

    def _accel_with(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray, t: float) -> np.ndarray:
        if self.constrained:
            qdd, lam = self.numeric.accelerations(t, q[None, :], qd[None, :], np.asarray(u, float)[None, :],
                                                  stabilization=self.stabilization)
            self.multipliers = np.asarray(lam[0], float)
            return np.asarray(qdd[0], float)
        return self.numeric.forward(q, qd, u, t)

    def step(self, h: float = PHYSICS_DT_S) -> None:
        q, qd = rk4_step(self.accel, self.q, self.qd, self.t, h)
        _check_finite(q, qd)
        self.q, self.qd, self.t = q, qd, self.t + h

    def energies(self) -> tuple[float, float]:
        """(K, V) at the current state, joules."""
        return self.numeric.kinetic_energy(self.q, self.qd), self.numeric.potential_energy(self.q)

    def gravity_gradient(self) -> np.ndarray:
        """∂V/∂q at the current q (the derivation's gravity vector g(q))."""
        return self.numeric.gravity(self.q)


def is_mobile_robot(model: Any) -> bool:
    """The mobile-robot scene applies to a model named mobile_robot on (X, Y, psi)."""
    return model.name == "mobile_robot" and model.coordinate_names == ["X", "Y", "psi"]


@dataclass
class Term:
    """One term of a body-frame equation: its label (sympy text) and its value now."""

    equation: str  # "F_x", "F_y" or "M_z"
    label: str
    value: float


class MobileRobotMotion(MechanismMotion):
    """The mobile robot driven by body-frame inputs (F_x, F_y at B, M_z about B).

    ``drag`` (N·s/m) and ``drag_r`` (N·m·s) add a linear resistance −d u, −d v, −d_r r to the
    inputs so that constant inputs lead to a steady motion; set them to 0 for the bare model.
    """

    def __init__(self, spec: Any = "mobile_robot", params: dict[str, float] | None = None, *,
                 svc: ModelService) -> None:
        super().__init__(spec, params, svc=svc)
        if not is_mobile_robot(self.model):
            raise ModelError("bad_shape", "The mobile-robot scene needs coordinates X, Y, psi.", "model.coordinates")
        names = self.model.input_names
        try:
            self._order = [names.index("F_X"), names.index("F_Y"), names.index("M_z")]
        except ValueError:
            raise ModelError("bad_shape", "The mobile robot's inputs must be F_X, F_Y, M_z.", "model.inputs") from None
        self.body_input = np.zeros(3)  # commanded F_x, F_y, M_z
        self.drag = 0.0
        self.drag_r = 0.0

    # ---- frames -------------------------------------------------------------------------------
    @staticmethod
    def nu_of(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """(u, v, r): u + i v = e^{−iψ}(Ẋ + i Ẏ), r = ψ̇."""
        c, s = math.cos(q[2]), math.sin(q[2])
        return np.array([c * qd[0] + s * qd[1], -s * qd[0] + c * qd[1], qd[2]])

    def applied_body(self, nu: np.ndarray) -> np.ndarray:
        """F_x, F_y, M_z actually applied: the commanded values minus the drag."""
        return self.body_input - np.array([self.drag * nu[0], self.drag * nu[1], self.drag_r * nu[2]])

    def generalized_input(self, q: np.ndarray, body: np.ndarray) -> np.ndarray:
        """(F_X, F_Y, M_z) in the model's input order from body-frame (F_x, F_y, M_z)."""
        c, s = math.cos(q[2]), math.sin(q[2])
        inertial = np.array([c * body[0] - s * body[1], s * body[0] + c * body[1], body[2]])
        u = np.zeros(len(self.model.inputs))
        u[self._order] = inertial
        return u

    def accel(self, q: np.ndarray, qd: np.ndarray, t: float) -> np.ndarray:
        body = self.applied_body(self.nu_of(q, qd))
        return self._accel_with(q, qd, self.generalized_input(q, body), t)

    # ---- readings -----------------------------------------------------------------------------
    def nu(self) -> np.ndarray:
        return self.nu_of(self.q, self.qd)

    def nu_dot(self) -> np.ndarray:
        """(u̇, v̇, ṙ) from q̈ of the forward dynamics."""
        qdd = self.accel(self.q, self.qd, self.t)
        u, v, r = self.nu()
        c, s = math.cos(self.q[2]), math.sin(self.q[2])
        return np.array([c * qdd[0] + s * qdd[1] + r * v, -s * qdd[0] + c * qdd[1] - r * u, qdd[2]])

    def centre_of_mass(self) -> np.ndarray:
        """C in the inertial frame: r_C = r_B + R(ψ)(x_bc, y_bc)."""
        c, s = math.cos(self.q[2]), math.sin(self.q[2])
        xb, yb = self.params["x_bc"], self.params["y_bc"]
        return np.array([self.q[0] + c * xb - s * yb, self.q[1] + s * xb + c * yb, 0.0])

    def terms(self) -> list[Term]:
        """Each term of the body-frame equations at the current state (N or N·m)."""
        u, v, r = self.nu()
        ud, vd, rd = self.nu_dot()
        m, Iz, xb, yb = (self.params[k] for k in ("m", "I_z", "x_bc", "y_bc"))
        rows = [
            ("F_x", "m*u_dot", m * ud), ("F_x", "-m*v*r", -m * v * r),
            ("F_x", "-m*x_bc*r**2", -m * xb * r * r), ("F_x", "-m*y_bc*r_dot", -m * yb * rd),
            ("F_y", "m*v_dot", m * vd), ("F_y", "m*u*r", m * u * r),
            ("F_y", "m*x_bc*r_dot", m * xb * rd), ("F_y", "-m*y_bc*r**2", -m * yb * r * r),
            ("M_z", "I_z*r_dot", Iz * rd), ("M_z", "m*(x_bc**2 + y_bc**2)*r_dot", m * (xb * xb + yb * yb) * rd),
            ("M_z", "m*x_bc*v_dot", m * xb * vd), ("M_z", "m*x_bc*u*r", m * xb * u * r),
            ("M_z", "-m*y_bc*u_dot", -m * yb * ud), ("M_z", "m*y_bc*v*r", m * yb * v * r),
        ]
        return [Term(e, label, float(val)) for e, label, val in rows]


class DifferentialDriveMotion(MechanismMotion):
    """The differential-drive robot: wheel torques τ_R, τ_L and the no-side-slip multiplier λ.

    ``motor_damping`` c (N·m·s/rad) is a viscous loss in each wheel motor, τ = τ_cmd − c ω with
    the wheel rates ω_R = (u + b r)/ρ, ω_L = (u − b r)/ρ (right wheel at body y = −b), so that
    constant commands give a steady motion.
    """

    def __init__(self, spec: Any = "differential_drive", params: dict[str, float] | None = None, *,
                 svc: ModelService) -> None:
        super().__init__(spec, params, svc=svc)
        if self.model.coordinate_names != ["X", "Y", "psi"] or not self.constrained:
            raise ModelError("bad_shape", "The differential-drive scene needs X, Y, psi and a constraint.", "model")
        names = self.model.input_names
        self._order = [names.index("tau_R"), names.index("tau_L")] if {"tau_R", "tau_L"} <= set(names) else [0, 1]
        self.command = np.zeros(2)
        self.motor_damping = 0.0

    def wheel_rates(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        u, _, r = MobileRobotMotion.nu_of(q, qd)
        b, rho = self.params.get("b", 0.25), self.params.get("rho", 0.05)
        return np.array([(u + b * r) / rho, (u - b * r) / rho])

    def accel(self, q: np.ndarray, qd: np.ndarray, t: float) -> np.ndarray:
        tau = self.command - self.motor_damping * self.wheel_rates(q, qd)
        u = np.zeros(len(self.model.inputs))
        u[self._order] = tau
        return self._accel_with(q, qd, u, t)
