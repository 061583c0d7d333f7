"""Benchmark: the full step-by-step derivation against sympy's LagrangesMethod, in one run.

For the planar n-link arm (n = 2..6; relative angles, gravity along −y) it times

* ``derive_equations`` — all 18 steps, simplification and every check included, and
* ``LagrangesMethod`` forming its mass matrix and forcing vector (no simplification),

and compares the size (``count_ops``) of M and of C q̇ + g with LagrangesMethod's M and
forcing. It also times a cached ``POST /api/derive`` over real HTTP (uvicorn on 127.0.0.1).
Each timed run starts with sympy's cache cleared. Prints ratios (ours / theirs): below 1 is
faster or smaller.

    .venv/bin/python bench/derive.py [--max-n 6] [--repeat 3]
"""

from __future__ import annotations

import argparse
import socket
import statistics
import threading
import time

import sympy as sp
from sympy.core.cache import clear_cache
from sympy.physics import mechanics as me

from lagrangelab.core import derive_equations, load_model, planar_arm


def lagranges_method(n: int) -> tuple[float, sp.Matrix, sp.Matrix]:
    """LagrangesMethod for the same arm: build, form the equations, read M and forcing."""
    t0 = time.perf_counter()
    q = me.dynamicsymbols(f"q1:{n + 1}")
    m = sp.symbols(f"m1:{n + 1}")
    l = sp.symbols(f"l1:{n + 1}")
    lc = sp.symbols(f"lc1:{n + 1}")
    inertia = sp.symbols(f"I1:{n + 1}")
    g = sp.Symbol("g")
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    frames, bodies, loads = [], [], []
    prev_frame, joint = N, O
    for i in range(n):
        A = prev_frame.orientnew(f"A{i}", "Axis", [q[i], prev_frame.z])
        A.set_ang_vel(N, sum((qj.diff() for qj in q[: i + 1]), 0) * N.z)
        G = joint.locatenew(f"G{i}", lc[i] * A.x)
        G.v2pt_theory(joint, N, A)
        body = me.RigidBody(f"B{i}", G, A, m[i], (me.inertia(A, 0, 0, inertia[i]), G))
        bodies.append(body)
        loads.append((G, -m[i] * g * N.y))
        nxt = joint.locatenew(f"P{i}", l[i] * A.x)
        nxt.v2pt_theory(joint, N, A)
        frames.append(A)
        prev_frame, joint = A, nxt
    L = me.Lagrangian(N, *bodies)
    LM = me.LagrangesMethod(L, q, forcelist=loads, frame=N)
    LM.form_lagranges_equations()
    M = LM.mass_matrix
    F = LM.forcing
    return time.perf_counter() - t0, M, F


def ours(n: int) -> tuple[float, sp.Matrix, sp.Matrix]:
    model = load_model(planar_arm(n))
    t0 = time.perf_counter()
    d = derive_equations(model)
    seconds = time.perf_counter() - t0
    assert d.checks.canonical_matches and d.properties["mdot_minus_2c_skew_symmetric"]
    h = d.coriolis_matrix * sp.Matrix(model.qd) + d.gravity_vector
    return seconds, d.mass_matrix, h


def _cold(fn, n: int):
    """Run with sympy's cache cleared first, so neither side profits from the other's work."""
    clear_cache()
    return fn(n)


def _median(fn, n: int, repeat: int):
    runs = [_cold(fn, n) for _ in range(repeat)]
    return statistics.median(r[0] for r in runs), runs[-1][1], runs[-1][2]


def http_cached(repeat: int = 50) -> float:
    """Median seconds of a cached POST /api/derive for two_link_arm over loopback HTTP."""
    import httpx
    import uvicorn

    from lagrangelab.api.app import create_app

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(create_app(), host="127.0.0.1", port=port, log_level="warning"))
    th = threading.Thread(target=server.run, daemon=True)
    th.start()
    while not server.started:
        time.sleep(0.02)
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}") as client:
            client.post("/api/derive", json={"model": "two_link_arm"}).raise_for_status()
            times = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                client.post("/api/derive", json={"model": "two_link_arm"}).raise_for_status()
                times.append(time.perf_counter() - t0)
        return statistics.median(times)
    finally:
        server.should_exit = True
        th.join(timeout=10)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--max-n", type=int, default=6)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"{'n':>2} {'ours s':>8} {'LM s':>8} {'time ratio':>10} {'ops M':>7} {'ops M LM':>8} {'ratio':>6} {'ops Cq+g':>8} {'ops F LM':>8} {'ratio':>6}")
    for n in range(2, args.max_n + 1):
        repeat = args.repeat if n <= 4 else 1
        t_ours, M, h = _median(ours, n, repeat)
        t_lm, M_lm, F_lm = _median(lagranges_method, n, repeat)
        ops = sp.count_ops(M)
        ops_lm = sp.count_ops(M_lm)
        ops_h = sp.count_ops(h)
        ops_f = sp.count_ops(F_lm)
        print(
            f"{n:>2} {t_ours:8.3f} {t_lm:8.3f} {t_ours / t_lm:10.2f} {ops:7d} {ops_lm:8d} {ops / ops_lm:6.2f}"
            f" {ops_h:8d} {ops_f:8d} {ops_h / ops_f:6.2f}"
        )
    print(f"cached POST /api/derive (two_link_arm, loopback HTTP): {http_cached() * 1000:.2f} ms median")


if __name__ == "__main__":
    main()
