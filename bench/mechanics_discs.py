"""Benchmark part of ``bench/derive.py``: sympy's rolling discs in Kane's speeds (issue 23).

The systems of ``tests/fixtures/sympy_mechanics/`` (``tests/test_rolling_disc.py`` checks them):
sympy's ``test_kane5`` rolling disc (5 coordinates, 5 speeds, 2 no-slip constraints), the same
disc in lean-frame speeds (``test_kane.py``'s), and a disc on a pivot in lean-frame speeds.

* in process: ``load_model`` + ``derive_equations`` (all steps and the speeds' steps with every
  check), wall and CPU seconds in a fresh ``spawn`` process after a one-joint warm-up and sympy's
  cache cleared, the slowest step named; for the rolling disc also KanesMethod's seconds on
  sympy's own system and the largest relative disagreement of the reduced mass matrix and of the
  accelerations with it at 3 random exact states;
* over HTTP cold: a new server with the default limits (30 s for a derivation), one
  ``POST /api/derive``: seconds and status. The load average is printed before each table.

    PYTHONPATH=server .venv/bin/python bench/derive.py --discs
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "tests" / "fixtures" / "sympy_mechanics"
DISCS = ["rolling_disc", "rolling_disc_lean_frame", "pivot_disc"]


def load_average() -> str:
    path = Path("/proc/loadavg")
    return " ".join(path.read_text().split()[:3]) if path.exists() else "?"


def _kane_agreement(d: Any) -> tuple[float, float]:
    """(seconds of KanesMethod on sympy's _create_rolling_disc, the largest relative
    disagreement of the reduced M and of u̇_ind with it at 3 random exact states)."""
    import test_rolling_disc as t  # tests/: the same comparison the test makes

    t0 = time.perf_counter()
    t.kane_disc()
    seconds = time.perf_counter() - t0
    return seconds, t.kane_disagreement(d, 5)


def job_disc(name: str) -> dict[str, Any]:
    """Wall and CPU seconds of load + derive in this (fresh) process, the slowest step, and for
    the rolling disc the agreement with KanesMethod."""
    from sympy.core.cache import clear_cache

    from lagrangelab.core import derive_equations, load_model, planar_arm

    derive_equations(load_model(planar_arm(1)))
    clear_cache()
    data = json.loads((FIXTURES / f"{name}.json").read_text())
    c0, t0 = time.process_time(), time.perf_counter()
    d = derive_equations(load_model(data))
    out: dict[str, Any] = {"seconds": time.perf_counter() - t0, "cpu": time.process_time() - c0}
    slow = max(d.steps, key=lambda s: s.seconds)
    out["slowest"] = f"{slow.id} {slow.seconds:.2f} s"
    if name == "rolling_disc":
        out["kane_s"], out["kane_err"] = _kane_agreement(d)
    return out


def http_cold_disc(name: str, server: Any) -> str:
    """Seconds of one cold ``POST /api/derive`` on a new server with the default limits, or the
    status and error it answered."""
    import httpx

    data = json.loads((FIXTURES / f"{name}.json").read_text())
    with server(30.0) as base, httpx.Client(base_url=base, timeout=120) as client:
        t0 = time.perf_counter()
        r = client.post("/api/derive", json={"model": data})
        seconds = time.perf_counter() - t0
    if r.status_code != 200:
        return f"{r.status_code} after {seconds:.1f} s"
    return f"{seconds:.2f}"


def bench_discs(timed: Any, server: Any, repeat: int, max_seconds: float, http: bool) -> None:
    """Print the table (``timed`` and ``server`` are bench/derive.py's)."""
    print(f"\n== sympy's rolling discs in Kane's speeds (load average {load_average()}): load + all steps")
    print(f"{'system':<26} {'wall s':>8} {'cpu s':>8}  {'slowest step':<24} {'Kane s':>7} {'Kane rel.':>9} "
          f"{'HTTP cold s':>11}")
    for name in DISCS:
        o = timed(job_disc, (name,), repeat, max_seconds)
        if o is None:
            print(f"{name:<26} {'timeout':>8}", flush=True)
            continue
        cold = http_cold_disc(name, server) if http else "-"
        kane = (f"{o['kane_s']:7.2f} {o['kane_err']:9.0e}") if "kane_s" in o else f"{'-':>7} {'-':>9}"
        print(f"{name:<26} {o['seconds']:8.2f} {o['cpu']:8.2f}  {o['slowest']:<24} {kane} {cold:>11}", flush=True)
    print(f"(load average after: {load_average()})")
