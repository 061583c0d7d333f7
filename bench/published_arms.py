"""The "published arms" table of ``bench/simulate.py``: a 10 s, 1 kHz RK4 run of published-style
arms (``tests/urdf_published.py``: ``published_arm(0, 6)``, ``(0, 7)``, ``(2, 7, prismatic=2)``)
and the built-in URDF arms, each imported with ``parameters="numeric"``, against pinocchio's ABA
in the same RK4 formulas in a Python loop (``simulate.pinocchio_rk4``).

* first run: the first :func:`simulate` of the model just derived, in a process whose recursive
  kernels are loaded (what a server has after its start-up, ``ModelService.warm``); the path it
  took (``notes["path"]``: ``tree`` is the recursive one);
* warm run: the best of ``--repeats`` later runs, each followed by a pinocchio run (interleaved,
  so that both see the same load on a busy machine; the best of each is reported);
* before: the same first run on the model's own generated Python loop (``PYTHON_LOOP``), what a
  new model's first run cost while numba compiled its loop;
* the kernels once per process (import numba, load the kernels from numba's disk cache) and once
  per machine (an empty cache: numba compiles them), each in a fresh process.

An arm with a ``<mimic>`` joint (the Panda's fingers; ``published_arm(0, 7, fingers=True)``) runs
on the recursive path with its constraint (CRBA, RNEA and the KKT solve). pinocchio's ABA refuses
mimic joints, so its speed reference is its ABA with the mimic read as a joint of its own (the
same tree, one more free coordinate); the agreement column compares with pinocchio's model of
the mimic (``mimic=True``: the reduced coordinates) integrated by the same RK4 with its ``crba``
and ``rnea`` (q̈_r = M_r⁻¹(τ_r − h_r)), timed too. The start is projected onto the constraint.

The arms' joint damping (``<dynamics damping>``) is taken out of the text, so that both sides
integrate the same undamped equations with zero torque (the damped case is checked against the
derivation by ``tests/test_tree_dynamics.py``). The start is 0.1 rad from the arm's hanging rest
(``simulate.hanging_state``), a regular motion on which two correct integrations stay within 1e-9.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.numeric.simulation import PYTHON_LOOP, simulate
from lagrangelab.core.numeric.tree_model import tree_arrays
from lagrangelab.core.numeric.tree_path import warm_tree_kernels
from rk4_reference import rk4_step  # (tests/ is on the path, as below)
from urdf_published import written_back  # (tests/ is on the path: bench/simulate.py puts it there)

_KERNELS = """\
import time
t0 = time.perf_counter()
from lagrangelab.core.numeric.tree_path import warm_tree_kernels
warm_tree_kernels()
print(f"{time.perf_counter() - t0:.3f}")
"""


def kernels_in_a_fresh_process(cache_dir: str | None) -> float:
    """Seconds a new process takes to import numba and load (or compile) the kernels."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", _KERNELS], capture_output=True, text=True, check=True, env=env)
    return float(out.stdout.split()[-1])


def undamped(text: str) -> str:
    return re.sub(r"<dynamics[^>]*/>", "", text)


def arm_row(service: Any, bench: Any, label: str, text: str, args: Any) -> dict[str, Any]:
    """One arm's figures: derivation, first and warm runs, the Python loop, pinocchio."""
    dt, t_final = 1e-3, args.t_final
    steps = round(t_final / dt)
    model, _ = import_urdf(text, parameters="numeric")
    t0 = time.perf_counter()
    num = service.numeric(model)
    t_derive = time.perf_counter() - t0
    q0 = on_the_constraints(num, bench.hanging_state(service, model))
    n = len(q0)
    v0 = [0.0] * n
    notes: dict[str, str] = {}
    t0 = time.perf_counter()
    first = simulate(num, q0, v0, t_final=t_final, dt=dt, limits=bench.LIMITS, notes=notes)
    t_first = time.perf_counter() - t0
    pin_model = bench.pinocchio_urdf(re.sub(r"<mimic[^>]*/>", "", written_back(text)))  # (ABA: the mimic as a joint of its own)
    t_warm = t_pin = float("inf")
    for _ in range(args.repeats):  # interleaved, so that both sides see the same load on a busy machine
        t, _ = bench.best_of(1, lambda: simulate(num, q0, v0, t_final=t_final, dt=dt, limits=bench.LIMITS))
        tp, qpin = bench.best_of(1, lambda: bench.pinocchio_rk4(pin_model, np.array(q0), np.zeros(n), dt, steps))
        t_warm, t_pin = min(t_warm, t), min(t_pin, tp)
    d_pin = float(np.abs(qpin - first["q"]).max())
    t_reduced = float("nan")
    if "<mimic" in text:  # the agreement: pinocchio's reduced model of the mimic, CRBA + RNEA
        d_pin, t_reduced = mimic_disagreement(text, model["coordinates"], first["q"], dt, steps)
    t_before, d_py = float("nan"), float("nan")
    if not args.no_python_loop:
        t_before, before = bench.best_of(1, lambda: simulate(num, q0, v0, t_final=t_final, dt=dt, limits=bench.LIMITS, policy=PYTHON_LOOP))
        d_py = float(np.abs(before["q"] - first["q"]).max())
    return {"label": label, "n": n, "derive": t_derive, "path": notes.get("path", "?"), "first": t_first, "warm": t_warm,
            "before": t_before, "pin": t_pin, "d_pin": d_pin, "d_py": d_py, "reduced": t_reduced}


def reduced_note(row: dict[str, Any]) -> str:
    """What a mimic arm adds to its line: pinocchio's reduced loop (CRBA + RNEA), timed."""
    t = row["reduced"]
    return "" if np.isnan(t) else f" (against pinocchio's mimic model, its CRBA + RNEA loop {t:.3f} s)"


def on_the_constraints(num: Any, q0: list[float]) -> list[float]:
    """q0 moved the least onto constant-row constraints A q + c₀ = 0 (a mimic joint), if any."""
    a = tree_arrays(num)
    if a is None or not a.crow.size:
        return q0
    A, q = a.crow, np.array(q0)
    return (q - A.T @ np.linalg.solve(A @ A.T, A @ q + a.c0)).tolist()


def mimic_disagreement(text: str, coordinates: list[str], q_ours: np.ndarray, dt: float, steps: int) -> tuple[float, float]:
    """max |q − q_pin| over the coordinates pinocchio keeps, with pinocchio's mimic model
    (``mimic=True``) integrated by RK4 on q̈ = M⁻¹(τ − h) from its crba and rnea; and its seconds."""
    import pinocchio as pin

    pm = pin.buildModelFromXML(written_back(text).replace('type="continuous">', 'type="revolute"><limit lower="-1e3" upper="1e3" effort="1" velocity="1"/>'),
                               mimic=True)
    pm.gravity.linear = np.array([0.0, 0.0, -9.81])
    pd = pm.createData()
    names = [str(pm.names[j]) for j in range(pm.njoints)]
    keep = [(i, pm.idx_qs[names.index(c)]) for i, c in enumerate(coordinates) if c in names and pm.nqs[names.index(c)] == 1]
    ours, theirs = [i for i, _ in keep], [j for _, j in keep]
    tau = np.zeros(pm.nv)

    def acc(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.linalg.solve(pin.crba(pm, pd, q), tau - pin.rnea(pm, pd, q, v, tau))

    q, v = np.zeros(pm.nq), np.zeros(pm.nv)
    q[theirs] = q_ours[0, ours]
    worst = 0.0
    t0 = time.perf_counter()
    for k in range(steps):
        q, v = rk4_step(acc, q, v, dt)
        worst = max(worst, float(np.abs(q[theirs] - q_ours[k + 1, ours]).max()))
    return worst, time.perf_counter() - t0


def published_arms(service: Any, bench: Any, arms: list[tuple[str, str]], args: Any) -> list[dict[str, Any]]:
    """Time each arm (see the module's docstring) and print one line per arm as it goes."""
    t_warm_kernels = warm_tree_kernels()
    print(f"\n== published arms: the recursive kernels loaded in this process in {t_warm_kernels:.2f} s")
    with tempfile.TemporaryDirectory(prefix="lagrangelab-bench-numba-") as empty:
        compile_s = kernels_in_a_fresh_process(empty)
        first_load = kernels_in_a_fresh_process(empty)
    load_s = kernels_in_a_fresh_process(None)
    print(f"kernels in a fresh process: compiled into an empty cache {compile_s:.2f} s (once per machine), "
          f"then loaded {first_load:.2f} s; from the default cache {load_s:.2f} s (import numba included)")
    rows = []
    for label, raw in arms:
        row = arm_row(service, bench, label, undamped(raw), args)
        rows.append(row)
        print(f"{label} (n = {row['n']}): derived {row['derive']:.1f} s; first run {row['first']:.3f} s on the {row['path']} path, "
              f"warm {row['warm']:.3f} s; generated Python loop {row['before']:.2f} s; pinocchio {row['pin']:.3f} s -> "
              f"first/pinocchio {row['first'] / row['pin']:.2f}, warm/pinocchio {row['warm'] / row['pin']:.2f}; "
              f"max |q - q_pin| = {row['d_pin']:.1e}, |q - q_python| = {row['d_py']:.1e}{reduced_note(row)}", flush=True)
    print("\n| arm | n | derivation | path | first run | warm run | pinocchio ABA, Python RK4 | first / pinocchio | warm / pinocchio "
          "| before: generated Python loop | max abs(q − q_pin) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['label']} | {r['n']} | {r['derive']:.1f} s | {r['path']} | {r['first']:.3f} s | {r['warm']:.3f} s | {r['pin']:.3f} s | "
              f"{r['first'] / r['pin']:.2f} | {r['warm'] / r['pin']:.2f} | {r['before']:.2f} s | {r['d_pin']:.1e} |")
    return rows
