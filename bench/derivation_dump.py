"""Dump derivation_json (timing fields dropped) of built-in models and time three arms' derive,
so that a refactor of the engine can be shown byte-identical and no slower: run it on the old
and the new tree into two folders and ``cmp`` the files.

    PYTHONPATH=<tree>/server .venv/bin/python bench/derivation_dump.py OUTDIR
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from lagrangelab.core.model.builtin import load_builtin
from lagrangelab.core.output.serialize import derivation_json
from lagrangelab.core.symbolic.derivation import derive_equations

DUMPED = ("pendulum", "two_link_arm", "cart_pole", "mobile_robot", "elbow_arm", "three_link_arm",
          "mass_spring_damper", "pendulum_xy", "differential_drive", "two_link_point_masses",
          "double_pendulum", "pan_tilt")
TIMED = ("two_link_arm", "three_link_arm", "six_axis_arm")
TIMING_KEYS = {"seconds", "derive_seconds", "elapsed"}


def strip(o: Any) -> Any:
    """``o`` without the fields that measure time."""
    if isinstance(o, dict):
        return {k: strip(v) for k, v in o.items() if k not in TIMING_KEYS}
    if isinstance(o, list):
        return [strip(v) for v in o]
    return o


def dump(out: Path, model_id: str, d: Any) -> None:
    text = json.dumps(strip(derivation_json(d)), sort_keys=True, indent=0, default=str)
    (out / f"{model_id}.json").write_text(text)


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for model_id in DUMPED:
        dump(out, model_id, derive_equations(load_builtin(model_id)))
    times = {}
    for model_id in TIMED:
        model = load_builtin(model_id)
        runs = []
        for _ in range(3):
            t0 = time.perf_counter()
            d = derive_equations(model)
            runs.append(time.perf_counter() - t0)
        times[model_id] = {"runs": [round(t, 3) for t in runs], "median": round(statistics.median(runs), 3)}
        if model_id == "six_axis_arm":
            dump(out, model_id, d)
    print(json.dumps(times))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
