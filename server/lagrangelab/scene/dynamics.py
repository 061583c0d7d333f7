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

from lagrangelab.core.numeric.integrators import integrate_fixed

__all__ = ["Accel", "rk4_step", "RealTimeClock", "PHYSICS_DT_S"]

#: physics step of the scenes, seconds (a few ms, as the integrators' accuracy tests use)
PHYSICS_DT_S = 0.004

#: q̈ = accel(q, q̇, t)
Accel = Callable[[np.ndarray, np.ndarray, float], np.ndarray]


def rk4_step(accel: Accel, q: np.ndarray, qd: np.ndarray, t: float, h: float,
             rates: Accel | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Advance (q, v) by one classical RK4 step of length ``h`` seconds under v̇ = accel(q, v, t)
    and q̇ = rates(q, v, t) (default q̇ = v): the engine's own fixed-step RK4
    (:func:`lagrangelab.core.numeric.integrators.integrate_fixed`), one step at a time.

    >>> q, qd = rk4_step(lambda q, qd, t: -q, np.array([1.0]), np.array([0.0]), 0.0, 0.01)
    >>> round(float(q[0]), 8) == round(float(np.cos(0.01)), 8)
    True
    """
    Q, V = integrate_fixed(
        "rk4", lambda tt, qq, vv: accel(qq, vv, tt), np.asarray(q, float), np.asarray(qd, float), h, 1,
        (True, True), rates=None if rates is None else (lambda tt, qq, vv: rates(qq, vv, tt)),
    )
    return Q[-1], V[-1]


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
