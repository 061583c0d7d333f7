"""Per evaluation of the recursive kernels: the compiled RK4 loop (:func:`.tree_loops.rk4_loop`)
and the batch acceleration (:func:`.tree_loops.accel_batch`) on trees built straight from URDF
text (no derivation), in process time (steadier than wall time on a shared machine).

For each tree: 10 s of RK4 at 1 kHz from a small random start moved onto its constant-row
constraints (a mimic joint), zero inputs, the joint damping taken out, best of ``--repeats``;
then 20 000 random states as one batch. One evaluation is one stage: the inputs' program, the
damping, ABA, and with constraints one force-only pass per row and the KKT solve. ``--save``
writes the trajectories, accelerations and multipliers (an .npz) to compare two versions of
the kernels bit for bit.

Run: ``PYTHONPATH=server:tests .venv/bin/python bench/tree_evaluation.py [URDF ...]`` (default:
the tests' published-style arms ``published_arm(0, 7, fingers=True)`` and ``(2, 7, prismatic=2)``).
"""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

import numpy as np

from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.numeric.tree_inputs import input_program
from lagrangelab.core.numeric.tree_model import build_tree
from lagrangelab.core.numeric.tree_path import PIVOT_TOLERANCE, kernels
from urdf_published import published_arm  # (tests/ on the path)


def measure(k, text: str, repeats: int) -> tuple[float, float, dict[str, np.ndarray]]:
    """(µs per evaluation in the RK4 loop, in the batch, the arrays to compare)."""
    data, _ = import_urdf(re.sub(r"<dynamics[^>]*/>", "", text), parameters="numeric")
    model = load_model(data)
    a = build_tree(model, model.parameters)
    n, m = a.n, a.crow.shape[0]
    program = input_program([0] * n, [], {})
    rng = np.random.default_rng(1)
    q0 = rng.uniform(-0.1, 0.1, n)
    if m:
        q0 = q0 - np.linalg.pinv(a.crow) @ (a.crow @ q0 + a.c0)
    steps, keep = 10_000, np.arange(0, 10_001, 100)
    out = np.empty((1, keep.size, 2 * n + 2 + m))
    best = float("inf")
    for _ in range(repeats):
        Y0 = np.concatenate([q0, np.zeros(n)])[None].copy()
        status, tfail = np.zeros(1, dtype=np.int64), np.zeros(1)
        t0 = time.process_time()
        k.rk4_loop(*a.kinematics(), a.damping, a.v_fixed, *a.constraints(0.0), *program, Y0, 1e-3, 0, steps, keep, out, status,
                   tfail, PIVOT_TOLERANCE)
        best = min(best, time.process_time() - t0)
    B = 20_000
    Q, V, T = rng.uniform(-1, 1, (B, n)), rng.uniform(-1, 1, (B, n)), np.zeros(B)
    acc, lam = np.empty((B, n)), np.empty((B, m))
    batch = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        k.accel_batch(*a.dynamics(), a.damping, *a.constraints(0.0), *program, T, Q, V, acc, lam, PIVOT_TOLERANCE)
        batch = min(batch, time.process_time() - t0)
    return best / (4 * steps) * 1e6, batch / B * 1e6, {"run": out[0].copy(), "acc": acc, "lam": lam}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("urdf", nargs="*", help="URDF files (default: two published-style arms)")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--save", default="", help="an .npz for the arrays (to compare two versions)")
    args = ap.parse_args()
    trees = {Path(p).name: Path(p).read_text() for p in args.urdf} or {
        "published_arm(0, 7, fingers=True)": published_arm(0, 7, fingers=True), "published_arm(2, 7, prismatic=2)": published_arm(2, 7, prismatic=2)}
    k = kernels()
    saved: dict[str, np.ndarray] = {}
    for name, text in trees.items():
        loop, batch, arrays = measure(k, text, args.repeats)
        print(f"{name}: {loop:.2f} µs per evaluation in the RK4 loop, {batch:.2f} µs in the batch", flush=True)
        saved |= {f"{name} {key}": value for key, value in arrays.items()}
    if args.save:
        np.savez(args.save, **saved)


if __name__ == "__main__":
    main()
