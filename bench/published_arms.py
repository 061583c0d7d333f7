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
from lagrangelab.core.numeric.tree_path import warm_tree_kernels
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
    q0 = bench.hanging_state(service, model)
    n = len(q0)
    v0 = [0.0] * n
    notes: dict[str, str] = {}
    t0 = time.perf_counter()
    first = simulate(num, q0, v0, t_final=t_final, dt=dt, limits=bench.LIMITS, notes=notes)
    t_first = time.perf_counter() - t0
    pin_model = bench.pinocchio_urdf(written_back(text))
    t_warm = t_pin = float("inf")
    for _ in range(args.repeats):  # interleaved, so that both sides see the same load on a busy machine
        t, _ = bench.best_of(1, lambda: simulate(num, q0, v0, t_final=t_final, dt=dt, limits=bench.LIMITS))
        tp, qpin = bench.best_of(1, lambda: bench.pinocchio_rk4(pin_model, np.array(q0), np.zeros(n), dt, steps))
        t_warm, t_pin = min(t_warm, t), min(t_pin, tp)
    t_before, d_py = float("nan"), float("nan")
    if not args.no_python_loop:
        t_before, before = bench.best_of(1, lambda: simulate(num, q0, v0, t_final=t_final, dt=dt, limits=bench.LIMITS, policy=PYTHON_LOOP))
        d_py = float(np.abs(before["q"] - first["q"]).max())
    return {"label": label, "n": n, "derive": t_derive, "path": notes.get("path", "?"), "first": t_first, "warm": t_warm,
            "before": t_before, "pin": t_pin, "d_pin": float(np.abs(qpin - first["q"]).max()), "d_py": d_py}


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
              f"max |q - q_pin| = {row['d_pin']:.1e}, |q - q_python| = {row['d_py']:.1e}", flush=True)
    print("\n| arm | n | derivation | path | first run | warm run | pinocchio ABA, Python RK4 | first / pinocchio | warm / pinocchio "
          "| before: generated Python loop | max abs(q − q_pin) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['label']} | {r['n']} | {r['derive']:.1f} s | {r['path']} | {r['first']:.3f} s | {r['warm']:.3f} s | {r['pin']:.3f} s | "
              f"{r['first'] / r['pin']:.2f} | {r['warm'] / r['pin']:.2f} | {r['before']:.2f} s | {r['d_pin']:.1e} |")
    return rows
