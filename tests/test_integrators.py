"""``core/numeric/integrators.py`` and the ``simulate`` entry point against exact solutions.

References: the harmonic oscillator q = q0 cos ωt + (v0/ω) sin ωt and the under-damped
mass-spring-damper x = F/k + e^{−ζω₀t}(A cos ω_d t + B sin ω_d t) (closed forms); the order of
each method measured from the error ratio at dt and dt/2 (2^p, within a band); explicit Euler's
energy on the undamped oscillator, which grows by exactly (1 + ω²h²) per step; the quadratic
invariant that semi-implicit Euler conserves exactly, ½(m v² + k q² − h k q v) (so its energy
error stays bounded); and the straightforward numpy path (``fast=False``) for the generated code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lagrangelab.core.numeric.integrators import (
    IntegrationFailure,
    integrate_dop853,
    integrate_fixed,
)
from lagrangelab.core.numeric.simulation import simulate
from shared import shared_service

ORDER = {"euler": 1, "semi_implicit_euler": 1, "rk4": 4}
#: a step for each method where the error is well above rounding and in the asymptotic range
STEP = {"euler": 0.01, "semi_implicit_euler": 0.01, "rk4": 0.05}
OMEGA = 2.0


def _oscillator(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    return -OMEGA**2 * q


def _oscillator_error(method: str, dt: float, t_final: float = 2.0) -> float:
    steps = round(t_final / dt)
    q0, v0 = np.array([1.0]), np.array([0.5])
    Q, _ = integrate_fixed(method, _oscillator, q0, v0, dt, steps, [True] * (steps + 1))
    t = np.arange(steps + 1) * dt
    exact = np.cos(OMEGA * t) + 0.5 / OMEGA * np.sin(OMEGA * t)
    return float(np.max(np.abs(Q[:, 0] - exact)))


def _measured_order(error, dt: float) -> float:
    return math.log2(error(dt) / error(dt / 2))


@pytest.mark.parametrize("method", list(ORDER))
def test_order_of_convergence_on_the_harmonic_oscillator(method: str) -> None:
    p = _measured_order(lambda h: _oscillator_error(method, h), STEP[method])
    assert abs(p - ORDER[method]) < 0.25, f"{method}: measured order {p:.3f}"


# ---- the mass-spring-damper through simulate (generated code) -----------------------------

MSD = {"m": 1.0, "b": 0.4, "k": 4.0}
F, X0, V0 = 2.0, 1.0, -0.5


def _msd_exact(t: np.ndarray) -> np.ndarray:
    """m x'' + b x' + k x = F, under-damped."""
    m, b, k = MSD["m"], MSD["b"], MSD["k"]
    w0 = math.sqrt(k / m)
    zeta = b / (2 * math.sqrt(k * m))
    wd = w0 * math.sqrt(1 - zeta**2)
    xs = F / k
    A = X0 - xs
    B = (V0 + zeta * w0 * A) / wd
    return xs + np.exp(-zeta * w0 * t) * (A * np.cos(wd * t) + B * np.sin(wd * t))


def _msd_error(method: str, dt: float, fast: bool = True, **kw) -> float:
    num = shared_service().numeric("mass_spring_damper", MSD)
    r = simulate(num, [X0], [V0], [str(F)], t_final=2.0, dt=dt, integrator=method, fast=fast, **kw)
    assert np.array_equal(r["t"], np.arange(len(r["t"])) * dt)  # samples at t_k = k·dt exactly
    return float(np.max(np.abs(r["q"][:, 0] - _msd_exact(r["t"]))))


@pytest.mark.parametrize("fast", [True, False], ids=["generated", "numpy"])
@pytest.mark.parametrize("method", list(ORDER))
def test_order_of_convergence_through_simulate(method: str, fast: bool) -> None:
    p = _measured_order(lambda h: _msd_error(method, h, fast), STEP[method])
    assert abs(p - ORDER[method]) < 0.25, f"{method}: measured order {p:.3f}"


def test_dop853_is_within_its_tolerance() -> None:
    tight = _msd_error("dop853", 0.01)  # rtol 1e-10, atol 1e-12 by default
    loose = _msd_error("dop853", 0.01, rtol=1e-6, atol=1e-9)
    assert tight < 1e-8
    assert loose < 1e-4
    assert tight < loose  # the tolerance is what controls the error


def test_integrate_dop853_on_the_oscillator() -> None:
    t = np.linspace(0.0, 10.0, 101)

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        return [y[1], -OMEGA**2 * y[0]]

    Y = integrate_dop853(rhs, np.array([1.0, 0.5]), t, rtol=1e-10, atol=1e-12)
    assert Y.shape == (101, 2)
    exact = np.cos(OMEGA * t) + 0.5 / OMEGA * np.sin(OMEGA * t)
    assert np.max(np.abs(Y[:, 0] - exact)) < 1e-8


# ---- energy on the undamped oscillator over many periods ---------------------------------

UNDAMPED = {"m": 1.0, "b": 0.0, "k": 4.0}  # ω = 2, period π
DT, T_LONG = 0.01, 100.0  # about 32 periods


def _undamped(method: str) -> dict:
    num = shared_service().numeric("mass_spring_damper", UNDAMPED)
    return simulate(num, [1.0], [0.0], t_final=T_LONG, dt=DT, integrator=method, samples=1001)


def test_explicit_euler_energy_grows_by_the_exact_factor_per_step() -> None:
    r = _undamped("euler")
    E, k = r["energy"], np.rint(r["t"] / DT)
    w2 = UNDAMPED["k"] / UNDAMPED["m"]
    expected = E[0] * (1 + w2 * DT**2) ** k
    assert np.allclose(E, expected, rtol=1e-9, atol=0)
    assert E[-1] > 50 * E[0]  # (1.0004)^10000 ≈ 54.6


def test_semi_implicit_euler_energy_error_stays_bounded() -> None:
    r = _undamped("semi_implicit_euler")
    q, v, E = r["q"][:, 0], r["qdot"][:, 0], r["energy"]
    m, k = UNDAMPED["m"], UNDAMPED["k"]
    shadow = 0.5 * (m * v**2 + k * q**2 - DT * k * q * v)
    assert np.max(np.abs(shadow - shadow[0])) < 1e-9 * shadow[0]
    dev = np.abs(E - E[0]) / E[0]
    omega = math.sqrt(k / m)
    assert dev.max() < omega * DT  # the shadow energy is O(h) away from E
    tenth = len(dev) // 10
    assert dev[-tenth:].max() < 1.05 * dev[:tenth].max()  # no trend over 32 periods
    # and explicit Euler at the same step has long left that band
    euler = _undamped("euler")["energy"]
    assert abs(euler[-1] - euler[0]) / euler[0] > 100 * dev.max()


# ---- generated code against the straightforward path -----------------------------------------

@pytest.mark.parametrize("method", ["euler", "semi_implicit_euler", "rk4", "dop853"])
@pytest.mark.parametrize("model, params, q0, inputs", [
    ("mass_spring_damper", {"k": 7.0, "b": 0.9}, [0.8], ["sin(3*t) - 0.5*x_dot"]),
    ("pendulum", {"l": 0.7}, [2.5], ["-0.4*theta_dot + cos(t)"]),
])
def test_generated_code_equals_the_numpy_path(model, params, q0, inputs, method) -> None:
    num = shared_service().numeric(model, params)
    kw = dict(t_final=1.0, dt=1e-3, integrator=method, samples=21)
    fast = simulate(num, q0, [0.3], inputs, **kw)
    kind = "rhs" if method == "dop853" else "loop"
    assert any(key[:2] == (kind, method) for key in num._compiled), "no generated code ran"
    plain = simulate(num, q0, [0.3], inputs, fast=False, **kw)
    for key in ("q", "qdot", "energy", "inputs"):
        assert np.max(np.abs(fast[key] - plain[key])) < 1e-9, key


# ---- failures -------------------------------------------------------------------------------

def test_integrate_fixed_reports_divergence_with_its_time() -> None:
    def blow_up(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return q**3 * 1e200

    with pytest.raises(IntegrationFailure) as err, np.errstate(all="ignore"):
        integrate_fixed("euler", blow_up, np.array([1.0]), np.array([0.0]), 0.1, 100, [True] * 101)
    assert err.value.kind == "diverged"
    assert 0 < err.value.t <= 10.0


def test_integrate_fixed_stops_at_a_passed_deadline() -> None:
    with pytest.raises(IntegrationFailure) as err:
        integrate_fixed("rk4", _oscillator, np.array([1.0]), np.array([0.0]), 0.01, 10, [True] * 11,
                        deadline=-math.inf)
    assert err.value.kind == "timeout" and err.value.t == 0.0
