"""One classical RK4 step of q̈ = acc(q, q̇), in the formulas of the engine's fixed-step loop:
the reference integrator the tests and bench/ wrap around pinocchio's dynamics.

k1 = acc(q, v); k2 = acc(q + h/2 v, v + h/2 k1); k3 = acc(q + h/2 (v + h/2 k1), v + h/2 k2);
k4 = acc(q + h (v + h/2 k2), v + h k3); q += h/6 (v + 2 (q̇₂ + q̇₃) + q̇₄), v += h/6 (k1 + 2 (k2 + k3) + k4).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["rk4_step"]


def rk4_step(acc: Callable[[np.ndarray, np.ndarray], np.ndarray], q: np.ndarray, v: np.ndarray,
             dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(q, v) after one step of ``dt`` (see the module's docstring)."""
    h2 = dt / 2
    k1 = acc(q, v)
    k2 = acc(q + h2 * v, v + h2 * k1)
    k3 = acc(q + h2 * (v + h2 * k1), v + h2 * k2)
    k4 = acc(q + dt * (v + h2 * k2), v + dt * k3)
    return q + dt / 6 * (v + 2 * ((v + h2 * k1) + (v + h2 * k2)) + (v + dt * k3)), v + dt / 6 * (k1 + 2 * (k2 + k3) + k4)
