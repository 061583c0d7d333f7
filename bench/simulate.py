"""Simulation speed: Lagrange Lab's generated RK4 loop against pinocchio's ABA in a Python RK4 loop.

For the planar two-link arm, a three-link and a six-link arm (``planar_arm(3)``, ``planar_arm(6)``),
10 s at dt = 1 ms with RK4:

* ours, fast path: :func:`lagrangelab.core.numeric.simulation.simulate` (one generated function
  holds the loop, the cse'd M and h and an unrolled LDLᵀ solve);
* ours, straightforward path (``fast=False``): lambdified M, h on arrays + ``np.linalg.solve``
  every stage (what the notes measured at 0.74 s for n = 2);
* pinocchio: ``pin.aba`` inside the same RK4 formulas in a Python loop (the anchor).

Then 1000 initial conditions as one batch against 1000 single runs (shorter horizon), and
simulations at new parameter values against repeats (a lesson slider). Prints times, ratios and
the largest difference between the trajectories (must be below 1e-9).

Run: ``.venv/bin/python bench/simulate.py`` (``--quick`` for the two-link arm only; needs the
``bench`` extra, ``pip install pin``, for the comparison).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from lagrangelab.app.composition import build_service
from lagrangelab.app.service import ModelService
from lagrangelab.core.model.builtin import builtin_data, planar_arm
from lagrangelab.core.numeric.simulation import BATCH_JIT_MIN, SimulationLimits, simulate

try:
    import pinocchio as pin
except ImportError:  # pragma: no cover - optional extra
    pin = None

LIMITS = SimulationLimits(max_steps=10**7, max_batch=10**5, max_state_steps=10**9, max_values=10**9, max_seconds=3600)


def best_of(repeats: int, fn: Any) -> tuple[float, Any]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def pinocchio_arm(data: dict[str, Any], n: int) -> Any:
    """The same planar chain in pinocchio: revolute joints about z, link i along its x axis."""
    p = data["parameters"]
    model = pin.Model()
    parent = 0
    for i in range(1, n + 1):
        if i == 1:
            placement = pin.SE3.Identity()
        else:
            placement = pin.SE3(np.eye(3), np.array([p[f"l{i - 1}"], 0.0, 0.0]))
        joint = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i}")
        izz = p[f"I{i}"]
        inertia = pin.Inertia(p[f"m{i}"], np.array([p[f"lc{i}"], 0.0, 0.0]), np.diag([izz, izz, izz]))
        model.appendBodyToJoint(joint, inertia, pin.SE3.Identity())
        parent = joint
    model.gravity.linear = np.array([0.0, -p["g"], 0.0])
    return model


def pinocchio_rk4(model: Any, q0: np.ndarray, v0: np.ndarray, dt: float, steps: int) -> np.ndarray:
    """RK4 (same formulas as ours) with pin.aba as the acceleration; returns q at every step."""
    data = model.createData()
    tau = np.zeros(model.nv)
    aba = pin.aba
    q, v = q0.copy(), v0.copy()
    out = np.empty((steps + 1, len(q0)))
    out[0] = q
    h2, h6 = dt / 2, dt / 6
    for k in range(steps):
        k1v = aba(model, data, q, v, tau).copy()
        k2q = v + h2 * k1v
        k2v = aba(model, data, q + h2 * v, k2q, tau).copy()
        k3q = v + h2 * k2v
        k3v = aba(model, data, q + h2 * k2q, k3q, tau).copy()
        k4q = v + dt * k3v
        k4v = aba(model, data, q + dt * k3q, k4q, tau).copy()
        q = q + h6 * (v + 2 * (k2q + k3q) + k4q)
        v = v + h6 * (k1v + 2 * (k2v + k3v) + k4v)
        out[k + 1] = q
    return out


def bench_model(service: ModelService, label: str, data: dict[str, Any], q0: list[float], t_final: float, batch_horizon: float, batch: int, repeats: int) -> None:
    n = len(data["coordinates"])
    t0 = time.perf_counter()
    num = service.numeric(data)
    t_derive = time.perf_counter() - t0
    dt = 1e-3
    steps = round(t_final / dt)
    v0 = [0.0] * n
    t0 = time.perf_counter()
    simulate(num, q0, v0, t_final=dt, dt=dt, limits=LIMITS)  # generates and compiles the loop
    t_compile = time.perf_counter() - t0
    print(f"\n== {label} (n = {n}): derivation {t_derive:.2f} s, code generation + compile {t_compile:.2f} s")
    t_fast, fast = best_of(repeats, lambda: simulate(num, q0, v0, t_final=t_final, dt=dt, limits=LIMITS))
    t_plain, plain = best_of(1, lambda: simulate(num, q0, v0, t_final=t_final, dt=dt, limits=LIMITS, fast=False))
    print(f"RK4 {t_final:g} s at 1 ms ({steps} steps): fast {t_fast:.3f} s ({1e6 * t_fast / steps:.1f} µs/step), "
          f"straightforward {t_plain:.3f} s  -> fast is {t_plain / t_fast:.1f}x faster")
    print(f"  max |q_fast - q_straightforward| = {np.max(np.abs(fast['q'] - plain['q'])):.2e}")
    energy = fast["energy"]
    print(f"  energy drift over {t_final:g} s: {np.max(np.abs(energy - energy[0])) / abs(energy[0]):.1e} relative")
    if pin is not None:
        model = pinocchio_arm(data, n)
        t_pin, qpin = best_of(repeats, lambda: pinocchio_rk4(model, np.array(q0), np.zeros(n), dt, steps))
        diff = np.max(np.abs(qpin - fast["q"]))
        print(f"  pinocchio ABA in a Python RK4 loop: {t_pin:.3f} s  -> ours/pinocchio time ratio {t_fast / t_pin:.2f} "
              f"({t_pin / t_fast:.1f}x faster); max |q_ours - q_pin| = {diff:.2e} {'OK' if diff < 1e-9 else 'EXCEEDS 1e-9'}")
    else:
        print("  pinocchio is not installed (pip install pin): no comparison")

    rng = np.random.default_rng(0)
    Q0 = np.array(q0) + 0.05 * rng.standard_normal((batch, n))
    V0 = 0.05 * rng.standard_normal((batch, n))
    bsteps = round(batch_horizon / dt)
    simulate(num, Q0[:2].tolist(), V0[:2].tolist(), t_final=dt, dt=dt, limits=LIMITS)  # compile the numpy loop
    t0 = time.perf_counter()  # the first large batch also compiles the numba loop (once per model)
    simulate(num, Q0[:BATCH_JIT_MIN].tolist(), V0[:BATCH_JIT_MIN].tolist(), t_final=dt, dt=dt, limits=LIMITS)
    t_jit = time.perf_counter() - t0
    t_batch, res = best_of(3, lambda: simulate(num, Q0.tolist(), V0.tolist(), t_final=batch_horizon, dt=dt, limits=LIMITS))
    t0 = time.perf_counter()
    singles = [simulate(num, Q0[b].tolist(), V0[b].tolist(), t_final=batch_horizon, dt=dt, limits=LIMITS)["q"] for b in range(batch)]
    t_single = time.perf_counter() - t0
    diff = np.max(np.abs(res["q"] - np.stack(singles)))
    print(f"batch of {batch} x {bsteps} steps: {t_batch:.3f} s ({1e6 * t_batch / (batch * bsteps):.2f} µs per state-step) "
          f"vs {batch} single runs {t_single:.3f} s -> batch {t_single / t_batch:.1f}x faster; "
          f"max |batch - single| = {diff:.2e}; the batch loop's one-time numba compile: {t_jit:.2f} s")


def bench_new_parameters(service: ModelService, model_id: str, q0: list[float], sets: int = 5) -> None:
    """A slider moving: 2 s simulations at new parameter values against repeats at one set.

    The parameters are arguments of the compiled code, so new values should cost what a repeat
    costs (before, each new set was compiled on its own: 140 ms against 25 ms at n = 3)."""
    n = len(q0)
    name = next(iter(builtin_data(model_id)["parameters"]))
    base = float(builtin_data(model_id)["parameters"][name])

    def run(value: float) -> None:
        simulate(service.numeric(model_id, {name: value}), q0, [0.0] * n, t_final=2.0, dt=1e-3, limits=LIMITS)

    run(base)  # compile once
    t0 = time.perf_counter()
    for k in range(sets):
        run(base * (1.0 + 0.01 * (k + 1)))
    t_new = (time.perf_counter() - t0) / sets
    t0 = time.perf_counter()
    for _ in range(sets):
        run(base)
    t_same = (time.perf_counter() - t0) / sets
    print(f"\n== {model_id}: 2 s RK4 at new values of {name}: {1e3 * t_new:.1f} ms each, repeats {1e3 * t_same:.1f} ms "
          f"-> new/repeat {t_new / t_same:.2f}")


def main() -> None:
    """Run the benchmark and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two-link arm only")
    ap.add_argument("--t-final", type=float, default=10.0)
    ap.add_argument("--batch", type=int, default=1000)
    ap.add_argument("--batch-horizon", type=float, default=0.2)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print("pinocchio", pin.__version__ if pin is not None else "NOT INSTALLED")
    service = build_service()
    bench_model(service, "two_link_arm", builtin_data("two_link_arm"), [-1.2, 0.4], args.t_final, args.batch_horizon, args.batch, args.repeats)
    bench_new_parameters(service, "two_link_arm", [-1.2, 0.4])
    bench_new_parameters(service, "three_link_arm", [-1.2, 0.4, 0.2])
    if not args.quick:
        # n = 3: the upper end of the "at least as fast as pinocchio" target
        bench_model(service, "planar_arm(3)", planar_arm(3), [-1.2, 0.2, -0.1], args.t_final, args.batch_horizon, args.batch, args.repeats)
        q0 = [-1.2, 0.2, -0.1, 0.15, 0.1, -0.1]
        bench_model(service, "planar_arm(6)", planar_arm(6), q0, args.t_final, args.batch_horizon, args.batch, args.repeats)


if __name__ == "__main__":
    main()
