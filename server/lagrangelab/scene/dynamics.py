"""Time stepping for the live scenes: the project's own forward dynamics, paced in real time.

Every motion a scene shows comes from :meth:`NumericModel.forward`, which solves
M(q) q̈ = τ − h(q, q̇, t, u) for the compiled derivation. The state x = (q, q̇) advances by the
classical fourth-order Runge-Kutta step

.. math:: x_{k+1} = x_k + \\tfrac{h}{6}(k_1 + 2k_2 + 2k_3 + k_4),\\quad
          k_1 = f(t_k, x_k),\\ k_2 = f(t_k + \\tfrac h2, x_k + \\tfrac h2 k_1),\\ \\dots

with f(t, x) = (q̇, q̈(q, q̇, u, t)), a few milliseconds per step, inside each tab's own thread.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

__all__ = ["Accel", "rk4_step", "RealTimeClock", "PHYSICS_DT_S"]

#: physics step of the scenes, seconds (a few ms, as the integrators' accuracy tests use)
PHYSICS_DT_S = 0.004

#: q̈ = accel(q, q̇, t)
Accel = Callable[[np.ndarray, np.ndarray, float], np.ndarray]


def _local_rk4_step(accel: Accel, q: np.ndarray, qd: np.ndarray, t: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 step of q̈ = accel(q, q̇, t) from (q, q̇) at time t with step h (seconds)."""
    a1 = accel(q, qd, t)
    q2, qd2 = q + 0.5 * h * qd, qd + 0.5 * h * a1
    a2 = accel(q2, qd2, t + 0.5 * h)
    q3, qd3 = q + 0.5 * h * qd2, qd + 0.5 * h * a2
    a3 = accel(q3, qd3, t + 0.5 * h)
    q4, qd4 = q + h * qd3, qd + h * a3
    a4 = accel(q4, qd4, t + h)
    q_new = q + h / 6.0 * (qd + 2.0 * qd2 + 2.0 * qd3 + qd4)
    qd_new = qd + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return q_new, qd_new


def rk4_step(accel: Accel, q: np.ndarray, qd: np.ndarray, t: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Advance (q, q̇) by one classical RK4 step of length ``h`` seconds under q̈ = accel(q, q̇, t).

    >>> q, qd = rk4_step(lambda q, qd, t: -q, np.array([1.0]), np.array([0.0]), 0.0, 0.01)
    >>> round(float(q[0]), 8) == round(float(np.cos(0.01)), 8)
    True
    """
    return _local_rk4_step(accel, np.asarray(q, float), np.asarray(qd, float), t, h)


class RealTimeClock:
    """How many physics steps to take per frame so simulated time follows wall time.

    At most ``max_steps`` per frame: a slow machine runs the scene in slow motion instead of
    falling further and further behind.
    """

    def __init__(self, dt_s: float = PHYSICS_DT_S, max_steps: int = 40) -> None:
        self.dt_s = dt_s
        self.max_steps = max_steps
        self._debt = 0.0
        self._last = time.perf_counter()

    def restart(self) -> None:
        self._debt = 0.0
        self._last = time.perf_counter()

    def steps_due(self, speed: float = 1.0) -> int:
        now = time.perf_counter()
        self._debt += (now - self._last) * speed
        self._last = now
        n = int(self._debt / self.dt_s)
        self._debt -= n * self.dt_s
        if n > self.max_steps:
            n, self._debt = self.max_steps, 0.0
        return n
