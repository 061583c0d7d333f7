"""Dump derivation_json (timing fields dropped) of built-in models and time three arms' derive,
so that a refactor of the engine can be shown byte-identical and no slower: run it on the old
and the new tree into two folders and `cmp` the files.

    PYTHONPATH=<tree>/server .venv/bin/python bench/derivation_dump.py OUTDIR
"""
import json, sys, time, statistics
from pathlib import Path
from lagrangelab.core.model.builtin import load_builtin
from lagrangelab.core.symbolic.derivation import derive_equations
from lagrangelab.core.output.serialize import derivation_json

out = Path(sys.argv[1]); out.mkdir(parents=True, exist_ok=True)

def strip(o):
    if isinstance(o, dict):
        return {k: strip(v) for k, v in o.items() if k not in ("seconds", "derive_seconds", "elapsed")}
    if isinstance(o, list):
        return [strip(v) for v in o]
    return o

for mid in ["pendulum", "two_link_arm", "cart_pole", "mobile_robot", "elbow_arm", "three_link_arm", "mass_spring_damper", "pendulum_xy", "differential_drive", "two_link_point_masses", "double_pendulum", "pan_tilt"]:
    d = derive_equations(load_builtin(mid))
    (out / f"{mid}.json").write_text(json.dumps(strip(derivation_json(d)), sort_keys=True, indent=0, default=str))
times = {}
for mid in ["two_link_arm", "three_link_arm", "six_axis_arm"]:
    m = load_builtin(mid)
    ts = []
    for _ in range(3):
        t0 = time.perf_counter(); d = derive_equations(m); ts.append(time.perf_counter() - t0)
    times[mid] = ts
    if mid == "six_axis_arm":
        (out / f"{mid}.json").write_text(json.dumps(strip(derivation_json(d)), sort_keys=True, indent=0, default=str))
print(json.dumps({k: [round(x, 3) for x in v] + ["median", round(statistics.median(v), 3)] for k, v in times.items()}))
