"""Simulation speed: Lagrange Lab's RK4 loops against pinocchio's ABA in a Python RK4 loop.

For planar arms (the two-link arm, ``planar_arm(3)``, ``planar_arm(6)``) and spatial URDF arms
(the pan-tilt head, the elbow arm, random chains of 4 and 6 joints with axes along ±x, ±y, ±z
from ``tests/urdf_random.py``, imported with ``import_urdf(text, parameters="numeric")``),
10 s at dt = 1 ms with RK4:

* ours, compiled: :func:`lagrangelab.core.numeric.simulation.simulate` once its numba loop is
  ready (the first long run starts a background compile; later runs load it);
* ours, Python: the generated pure-Python function that holds the loop, the cse'd M and h and an
  unrolled LDLᵀ solve (``policy=PYTHON_LOOP``), what every run used before;
* ours, first request: what a cold model costs without the numba path (code generation and the
  Python loop), and what the numba path adds to it (printing the module the background compiles);
* pinocchio: ``pin.aba`` inside the same RK4 formulas in a Python loop (the anchor), on a model
  built from the same data (``pin.buildModelFromXML`` of the URDF text; gravity −z, 9.81).

The compile is reported apart: the background process's wall time, its own compile time, a load
from the disk cache in this process and in a fresh process (a restarted server). For the planar
arms, also the straightforward path (lambdified M, h and ``np.linalg.solve`` every stage), 1000
initial conditions as one batch against 1000 single runs, and simulations at new parameter
values against repeats (a lesson slider). Prints times, ratios and the largest difference
between the trajectories (must be below 1e-9).

Run: ``.venv/bin/python bench/simulate.py`` (``--quick`` for the two-link arm only,
``--planar`` / ``--spatial`` for one group; needs the ``bench`` extra, ``pip install pin``, for
the comparison). Deriving the six-joint spatial chain takes minutes.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from lagrangelab.app.composition import build_service
from lagrangelab.app.config import Settings
from lagrangelab.app.service import ModelService
from lagrangelab.core.model.builtin import builtin_data, planar_arm
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.numeric.loop_choice import loop_source_for, native_key
from lagrangelab.core.numeric.native import warm_numba
from lagrangelab.core.numeric.simulation import (
    BATCH_JIT_MIN,
    PYTHON_LOOP,
    LoopPolicy,
    SimulationLimits,
    parse_inputs,
    simulate,
)

try:
    import pinocchio as pin
except ImportError:  # pragma: no cover - optional extra
    pin = None

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "server" / "lagrangelab" / "core" / "model" / "robots"
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "bench"))
from published_arms import published_arms  # noqa: E402 - the "published arms" table

from urdf_published import published_arm  # noqa: E402 - the tests' published-style arms
from urdf_random import random_chain  # noqa: E402 - the tests' generator of random chains

#: the model's own loops (its numba loop or generated Python loop), not the recursive tree path:
#: what the tables before the "published arms" one measure
MODEL_LOOPS = LoopPolicy(tree=False)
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


def pinocchio_urdf(text: str) -> Any:
    """pinocchio's model of the URDF text. A ``continuous`` joint becomes ``revolute`` with wide
    limits: pinocchio would give it (cos, sin) coordinates, the same dynamics in another chart.
    Gravity is pinocchio's default (0, 0, −9.81), the importer's (−z, g = 9.81)."""
    text = text.replace('type="continuous">', 'type="revolute"><limit lower="-1e3" upper="1e3" effort="1" velocity="1"/>')
    model = pin.buildModelFromXML(text)
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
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


_FRESH_LOAD = """\
import importlib.util, sys, time
t0 = time.perf_counter()
import numba
t1 = time.perf_counter()
numba.njit("float64(float64)")(lambda x: x + 1.0)
t2 = time.perf_counter()
name, path = sys.argv[1:3]
spec = importlib.util.spec_from_file_location(name, path)
module = importlib.util.module_from_spec(spec)
sys.modules[name] = module
spec.loader.exec_module(module)
t3 = time.perf_counter()
hits = sum(module._run_batch.stats.cache_hits.values())
print(f"{t1 - t0:.3f} {t2 - t1:.3f} {t3 - t2:.3f} {hits}")
"""


def fresh_process_load(service: ModelService, src: Any) -> str:
    """A restarted server's load of the compiled loop: numba's import and first use, then the
    module from the disk cache, in a new process."""
    path = service.native.directory / f"{src.name}.py"
    out = subprocess.run([sys.executable, "-c", _FRESH_LOAD, src.name, str(path)], capture_output=True, text=True, check=True)
    imp, first, load, hits = out.stdout.split()
    return (f"a fresh process: import numba {float(imp):.2f} s + numba's first use {float(first):.2f} s + "
            f"the loop from the disk cache {float(load):.3f} s ({'cache hit' if int(hits) else 'CACHE MISS: compiled'})")


def hanging_state(service: ModelService, model: dict[str, Any]) -> list[float]:
    """An initial state 0.1 rad from the arm's stable rest (V minimised over the turning joints,
    the sliding ones at 0): a regular motion, so that two correct integrations that differ by
    rounding stay close for 10 s. (From a random pose these arms move chaotically, and rounding
    differences of 1e-16 grow to 1e-7 over 10 s whatever the method.)"""
    from scipy.optimize import minimize

    num = service.numeric(model)
    coords = model["coordinates"]
    kinds = {lk["joint"]["coordinate"]: lk["joint"]["type"] for lk in model["links"] if "joint" in lk}
    turning = [i for i, c in enumerate(coords) if kinds[c] in ("revolute", "continuous")]

    def full(x: np.ndarray) -> np.ndarray:
        q = np.zeros(len(coords))
        q[turning] = x
        return q

    rest = minimize(lambda x: num.potential_energy(full(x)), np.full(len(turning), 0.1), method="BFGS").x
    return (full(rest) + 0.1 * (-1.0) ** np.arange(len(coords))).tolist()


def bench_model(service: ModelService, label: str, data: dict[str, Any], q0: list[float], pin_model: Any, args: Any,
                planar: bool, derive_s: float | None = None) -> dict[str, Any]:
    n = len(q0)
    t0 = time.perf_counter()
    num = service.numeric(data)
    t_derive = time.perf_counter() - t0 if derive_s is None else derive_s
    dt, t_final, repeats = 1e-3, args.t_final, args.repeats
    steps = round(t_final / dt)
    v0 = [0.0] * n
    print(f"\n== {label} (n = {n}): derivation {t_derive:.2f} s")

    def run(policy: LoopPolicy = MODEL_LOOPS) -> dict[str, Any]:
        return simulate(num, q0, v0, t_final=t_final, dt=dt, limits=LIMITS, policy=policy)

    t_today, _ = best_of(1, lambda: run(PYTHON_LOOP))  # the first request as it was: code generation and the Python loop
    t0 = time.perf_counter()
    src = loop_source_for(num, "rk4", parse_inputs(num, None), None, False)
    t_src = time.perf_counter() - t0
    print(f"first request without the numba path {t_today:.3f} s; what the numba path adds to a cold request: "
          f"printing its module {t_src:.3f} s (stage code {src.lines if src else '-'} lines)")

    t_first, _ = best_of(1, run)  # the Python loop (warm now); the background compile starts
    running = bool(service.native.running())
    t0 = time.perf_counter()
    service.native.wait()
    t_wait = time.perf_counter() - t0
    ready = service.native.directory / f"{src.name}.ready" if src else None
    own = ready.read_text().strip() if ready is not None and ready.exists() else "-"
    t_load, _ = best_of(1, run)  # loads the compiled loop from the disk cache (numba is warm here)
    used = bool(src) and bool(num.core.compiled_batch.get(native_key("rk4", parse_inputs(num, None), None, False)))
    print(f"a request before the compile {t_first:.3f} s (Python loop; background compile {'started' if running else 'NOT started'}); "
          f"background compile ready {t_wait:.2f} s later (the child's own compile {own} s); "
          f"next request, loading it from the disk cache: {t_load:.3f} s")
    if src is not None and used:
        print("  restart: " + fresh_process_load(service, src))
    t_jit, fast = best_of(repeats, run)
    t_py, py = best_of(repeats, lambda: run(PYTHON_LOOP))
    d_py = float(np.max(np.abs(fast["q"] - py["q"])))
    print(f"RK4 {t_final:g} s at 1 ms ({steps} steps): compiled {t_jit:.4f} s ({1e6 * t_jit / steps:.2f} µs/step{'' if used else ', NOT COMPILED'}), "
          f"Python loop {t_py:.3f} s ({1e6 * t_py / steps:.1f} µs/step); max |q_compiled - q_python| = {d_py:.1e}")
    energy = fast["energy"]
    print(f"  energy drift over {t_final:g} s: {np.max(np.abs(energy - energy[0])) / abs(energy[0]):.1e} relative")
    row = {"label": label, "n": n, "derive": t_derive, "first": t_today, "src": t_src, "bg": t_wait, "own": own, "load": t_load,
           "jit": t_jit, "py": t_py, "d_py": d_py}
    if planar and not args.no_straightforward:
        t_plain, plain = best_of(1, lambda: simulate(num, q0, v0, t_final=t_final, dt=dt, limits=LIMITS, fast=False))
        print(f"  straightforward path {t_plain:.3f} s; max |q_compiled - q_straightforward| = {np.max(np.abs(fast['q'] - plain['q'])):.2e}")
    if pin_model is not None:
        t_pin, qpin = best_of(repeats, lambda: pinocchio_rk4(pin_model, np.array(q0), np.zeros(n), dt, steps))
        diff = float(np.max(np.abs(qpin - fast["q"])))
        row |= {"pin": t_pin, "d_pin": diff}
        print(f"  pinocchio ABA in a Python RK4 loop: {t_pin:.3f} s  -> ours/pinocchio {t_jit / t_pin:.3f} compiled, "
              f"{t_py / t_pin:.2f} Python loop; "
              f"max |q_ours - q_pin| = {diff:.2e} {'OK' if diff < 1e-9 else 'EXCEEDS 1e-9'}")
    else:
        print("  pinocchio is not installed (pip install pin): no comparison")
    if planar and args.batch:
        bench_batch(num, q0, n, args)
    return row


def bench_batch(num: Any, q0: list[float], n: int, args: Any) -> None:
    """1000 initial conditions as one batch against 1000 single runs (the same compiled loop)."""
    dt, batch = 1e-3, args.batch
    rng = np.random.default_rng(0)
    Q0 = np.array(q0) + 0.05 * rng.standard_normal((batch, n))
    V0 = 0.05 * rng.standard_normal((batch, n))
    bsteps = round(args.batch_horizon / dt)
    t0 = time.perf_counter()  # the loop is the single runs' one: compiled already
    simulate(num, Q0[:BATCH_JIT_MIN].tolist(), V0[:BATCH_JIT_MIN].tolist(), t_final=dt, dt=dt, limits=LIMITS)
    t_jit = time.perf_counter() - t0
    t_batch, res = best_of(3, lambda: simulate(num, Q0.tolist(), V0.tolist(), t_final=args.batch_horizon, dt=dt, limits=LIMITS))
    t0 = time.perf_counter()
    singles = [simulate(num, Q0[b].tolist(), V0[b].tolist(), t_final=args.batch_horizon, dt=dt, limits=LIMITS)["q"] for b in range(batch)]
    t_single = time.perf_counter() - t0
    diff = np.max(np.abs(res["q"] - np.stack(singles)))
    print(f"batch of {batch} x {bsteps} steps: {t_batch:.3f} s ({1e6 * t_batch / (batch * bsteps):.2f} µs per state-step) "
          f"vs {batch} single runs {t_single:.3f} s -> batch {t_single / t_batch:.1f}x faster; "
          f"max |batch - single| = {diff:.2e}; first batch (loop already compiled) {t_jit:.3f} s")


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
    ap.add_argument("--planar", action="store_true", help="the planar arms only")
    ap.add_argument("--spatial", action="store_true", help="the URDF arms only")
    ap.add_argument("--published", action="store_true", help="the published arms table only")
    ap.add_argument("--no-python-loop", action="store_true", help="published arms: skip the generated Python loop (slow)")
    ap.add_argument("--urdf", nargs="+", default=[], help="published arms: these URDF files instead of the built-in list (e.g. the Panda's)")
    ap.add_argument("--t-final", type=float, default=10.0)
    ap.add_argument("--batch", type=int, default=1000, help="batch size (0: no batch comparison)")
    ap.add_argument("--batch-horizon", type=float, default=0.2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-straightforward", action="store_true", help="skip the slow straightforward path")
    ap.add_argument("--jit-cache-dir", default="", help="the compiled loops' folder (default: a new temporary one, so every compile is real)")
    args = ap.parse_args()
    print("pinocchio", pin.__version__ if pin is not None else "NOT INSTALLED")
    folder = args.jit_cache_dir or tempfile.mkdtemp(prefix="lagrangelab-bench-jit-")
    service = build_service(Settings(jit_cache_dir=folder, jit_background=True))
    print(f"compiled loops in {folder}")
    t_numba = warm_numba()  # what a server does once at start (ModelService.warm)
    print(f"numba's import and first use in this process (once per server process): {t_numba:.2f} s")
    rows = []
    planar, spatial = not args.spatial or args.planar, not args.planar or args.spatial
    if args.published or not (args.quick or args.planar or args.spatial):
        arms = [("published_arm(0, 6)", published_arm(0, 6)), ("published_arm(0, 7)", published_arm(0, 7)),
                ("published_arm(2, 7, prismatic=2)", published_arm(2, 7, prismatic=2)),
                ("published_arm(0, 7, fingers=True) (a mimic finger)", published_arm(0, 7, fingers=True))]
        arms += [(name, (ROBOTS / name).read_text()) for name in ("double_pendulum.urdf", "pan_tilt.urdf", "elbow_arm.urdf", "six_axis_arm.urdf")]
        if args.urdf:
            arms = [(Path(f).name, Path(f).read_text()) for f in args.urdf]
        published_arms(service, sys.modules[__name__], arms, args)
        if args.published:
            return
    if planar:
        data = builtin_data("two_link_arm")
        rows.append(bench_model(service, "two_link_arm", data, [-1.2, 0.4], pin and pinocchio_arm(data, 2), args, True))
        if not args.quick:
            bench_new_parameters(service, "two_link_arm", [-1.2, 0.4])
            bench_new_parameters(service, "three_link_arm", [-1.2, 0.4, 0.2])
            for n, q0 in ((3, [-1.2, 0.2, -0.1]), (6, [-1.2, 0.2, -0.1, 0.15, 0.1, -0.1])):
                data = planar_arm(n)
                rows.append(bench_model(service, f"planar_arm({n})", data, q0, pin and pinocchio_arm(data, n), args, True))
    if spatial and not args.quick:
        arms = [("pan_tilt.urdf", (ROBOTS / "pan_tilt.urdf").read_text()), ("elbow_arm.urdf", (ROBOTS / "elbow_arm.urdf").read_text()),
                ("random_chain(4, 4, aligned)", random_chain(4, 4, aligned=True)),
                ("random_chain(6, 6, aligned)", random_chain(6, 6, aligned=True))]
        for label, text in arms:
            model, _ = import_urdf(text, parameters="numeric")
            t0 = time.perf_counter()
            service.numeric(model)
            t_derive = time.perf_counter() - t0
            q0 = hanging_state(service, model)
            rows.append(bench_model(service, label, model, q0, pin and pinocchio_urdf(text), args, False, t_derive))
    print("\n| arm | n | derivation | first request (+ module printing) | background compile (child's own) | ours, compiled | ours, Python loop | pinocchio | compiled / pinocchio | Python / pinocchio | max |q − q_pin| |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        pin_t = r.get("pin")
        ratio = f"{r['jit'] / pin_t:.3f}" if pin_t else "-"
        pratio = f"{r['py'] / pin_t:.2f}" if pin_t else "-"
        print(f"| {r['label']} | {r['n']} | {r['derive']:.2f} s | {r['first']:.3f} s (+{r['src']:.3f} s) | {r['bg']:.2f} s ({r['own']} s) | {r['jit']:.4f} s | "
              f"{r['py']:.3f} s | {pin_t:.3f} s | {ratio} | {pratio} | {r.get('d_pin', float('nan')):.1e} |")


if __name__ == "__main__":
    main()
