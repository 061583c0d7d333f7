"""Benchmark: what printing a derivation's full answer costs, in CPU seconds, against the derivation.

For each model (``bench/derive_http.py``'s cases: ``planar_<n>``, a built-in id, or
``published_<n>``, ``tests/urdf_published.published_arm(0, n)`` with numeric parameters, or
``urdf:<path>``, a URDF file imported with numeric parameters), in a
fresh process run from ``--tree`` (default: this checkout): a warm-up on a one-joint arm, sympy's
cache cleared, ``derive_equations``, then a fresh ``Display``'s full answer (``text("full")``, what
a cold ``POST /api/derive`` prints in the worker, with Python's collector paused as there), all
timed by ``time.process_time`` (CPU, so a loaded machine changes the figures less than the wall
clock). Printed: both CPU times, their
ratio, the answer's size and the sha256 of its text with the timings blanked, so that two trees
can be checked to give the same bytes.

    .venv/bin/python bench/printing.py [--tree DIR] [--cases planar_2,planar_5,six_axis_arm]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CASES = "planar_2,planar_3,planar_4,planar_5,planar_6,double_pendulum,pan_tilt,elbow_arm,six_axis_arm"


def _one(case: str) -> dict[str, object]:
    from sympy.core.cache import clear_cache

    from lagrangelab.core import derive_equations, load_model, planar_arm
    from lagrangelab.core.model.builtin import builtin_data
    from lagrangelab.core.output.outline import Display
    from lagrangelab.core.symbolic.derivation import collector_paused

    derive_equations(load_model(planar_arm(1)))
    clear_cache()
    if case.startswith("planar_"):
        model = load_model(planar_arm(int(case[len("planar_"):])))
    elif case.startswith("published_"):
        from lagrangelab.core.model.urdf import import_urdf
        from urdf_published import published_arm

        model = load_model(import_urdf(published_arm(0, int(case[len("published_"):])), parameters="numeric")[0])
    elif case.startswith("urdf:"):  # (a URDF file of one's own, read where it is, numeric parameters)
        from lagrangelab.core.model.urdf import import_urdf

        model = load_model(import_urdf(Path(case[len("urdf:"):]).read_text(), parameters="numeric")[0])
    else:
        model = load_model(builtin_data(case))
    t0 = time.process_time()
    d = derive_equations(model)
    derive_s = time.process_time() - t0
    with collector_paused():  # (as a worker prints: ``workers`` runs each job with the collector paused)
        t0 = time.process_time()
        text = Display.of(d).text("full")
        print_s = time.process_time() - t0
    blanked = re.sub(rb'"seconds":[0-9.e-]+', b'"seconds":0', text)
    return {"derive_s": derive_s, "print_s": print_s, "bytes": len(text), "sha256": hashlib.sha256(blanked).hexdigest()[:16]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", default=str(ROOT), help="the checkout whose code is measured")
    parser.add_argument("--cases", default=DEFAULT_CASES)
    parser.add_argument("--one", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        sys.path[:0] = [f"{args.tree}/server", f"{args.tree}/tests"]
        print(json.dumps(_one(args.one)))
        return
    print(f"tree {args.tree}, load average {os.getloadavg()[0]:.1f}")
    print(f"{'model':<16} {'derive CPU s':>12} {'print CPU s':>11} {'print/derive':>12} {'kB':>8}  sha256 (timings blanked)")
    for case in args.cases.split(","):
        out = subprocess.run([sys.executable, __file__, "--tree", args.tree, "--one", case], capture_output=True,
                             text=True, check=True, env=dict(os.environ, PYTHONPATH=f"{args.tree}/server"))
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"{case:<16} {r['derive_s']:12.3f} {r['print_s']:11.3f} {r['print_s'] / r['derive_s']:12.2f} "
              f"{r['bytes'] / 1000:8.0f}  {r['sha256']}", flush=True)


if __name__ == "__main__":
    main()
