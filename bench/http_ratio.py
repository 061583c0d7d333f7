"""Simulation, inverse dynamics and an answer check over HTTP against the same call in process.

Starts ``lagrangelab serve`` (bench/load.py's helpers: 127.0.0.1, a free port, a fresh data dir),
waits until its start-up warming is done, then for a derived model (``--model``, default the
two-link arm) times ``--repeat`` sequential requests of each kind and the same work in this
process on a service of its own (``build_service``, no worker pool: the derivation, the numerics
and the loop cache warmed first, as the server's are). Prints p50 of each, the ratio HTTP / in
process and the targets: simulation and inverse dynamics within 1.2x, the check under 50 ms (p50).

    .venv/bin/python bench/http_ratio.py
    .venv/bin/python bench/http_ratio.py --model pendulum --repeat 50
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from load import free_port, start_server, stop_server, wait_ready

SIMULATE = {"q0": [0.4, -0.3], "qdot0": [0.1, 0.0], "t_final": 2.0, "dt": 0.001, "integrator": "rk4", "samples": 201}
INVERSE = {"trajectory": ["0.5*sin(2*t)", "0.3*cos(t)"], "t_final": 2.0, "dt": 0.001, "samples": 201}
CHECK = {"target": "mass_matrix:1,1", "answer": "I1 + I2 + m1*lc1**2 + m2*(l1**2 + lc2**2 + 2*l1*lc2*cos(q2))"}


def p50(times: list[float]) -> float:
    return statistics.median(times) * 1e3


def in_process(model: str, repeat: int) -> dict[str, float]:
    """p50 ms of each call in this process, on a warmed service of its own."""
    from lagrangelab.api.routes.simulate import (
        InverseDynamicsRequest,
        SimulateRequest,
        _run_simulation,
    )
    from lagrangelab.app.composition import build_service
    from lagrangelab.app.config import Settings
    from lagrangelab.core.numeric.native import warm_numba
    from lagrangelab.core.numeric.simulation import inverse_dynamics, to_json

    service = build_service(Settings(workers=0, jit_background=True))
    warm_numba()
    service.derive_json_bytes(model)

    def simulate() -> None:
        json.dumps(_run_simulation(service, {"model": model, **SIMULATE}))

    def inverse() -> None:
        body = InverseDynamicsRequest.model_validate({"model": model, **INVERSE})
        num = service.numeric(body.model)
        json.dumps(to_json(inverse_dynamics(num, body.trajectory, t_final=body.t_final, dt=body.dt, samples=body.samples)))

    def check() -> None:
        service.check_answer(model, CHECK["target"], CHECK["answer"])

    SimulateRequest.model_validate({"model": model, **SIMULATE})
    out = {}
    for name, call in (("simulate 2 s", simulate), ("inverse dynamics 2 s", inverse), ("check", check)):
        for _ in range(max(3, repeat // 5)):  # warm: compiled kernels, the loop's rent (bench/load.py's server has them)
            call()
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            call()
            times.append(time.perf_counter() - t0)
        out[name] = p50(times)
    return out


def over_http(base: str, model: str, repeat: int) -> dict[str, float]:
    out = {}
    with httpx.Client(base_url=base, timeout=120) as c:
        for name, path, body in (("simulate 2 s", "/api/simulate", SIMULATE), ("inverse dynamics 2 s", "/api/inverse-dynamics", INVERSE),
                                 ("check", "/api/check", CHECK)):
            for _ in range(max(3, repeat // 5)):
                r = c.post(path, json={"model": model, **body})
                if r.status_code != 200:
                    raise SystemExit(f"{path}: HTTP {r.status_code} {r.text[:200]}")
            times = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                c.post(path, json={"model": model, **body}).raise_for_status()
                times.append(time.perf_counter() - t0)
            out[name] = p50(times)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default="two_link_arm")
    parser.add_argument("--repeat", type=int, default=30)
    args = parser.parse_args()
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    data_dir = tempfile.mkdtemp(prefix="lagrangelab-ratio-data-")
    log_path = Path(tempfile.gettempdir()) / f"lagrangelab-ratio-{port}.log"
    proc = start_server(port, log_path, ["--data-dir", data_dir])
    try:
        import asyncio

        warm_s = asyncio.run(wait_ready(base, timeout_s=120, warm_timeout_s=600))
        http = over_http(base, args.model, args.repeat)
    finally:
        stop_server(proc, data_dir)
    local = in_process(args.model, args.repeat)
    print(f"{args.model}, {args.repeat} sequential requests each (server warm after {warm_s:.1f} s; log {log_path})")
    print(f"{'call':<22} {'HTTP p50 ms':>12} {'in process':>11} {'ratio':>6}  target")
    for name in http:
        ratio = http[name] / local[name]
        target = "p50 < 50 ms" if name == "check" else "ratio <= 1.2"
        ok = http[name] < 50 if name == "check" else ratio <= 1.2
        print(f"{name:<22} {http[name]:>12.1f} {local[name]:>11.1f} {ratio:>6.2f}  {target} {'yes' if ok else 'NO'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
