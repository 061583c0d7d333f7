"""Simulation, inverse dynamics and an answer check over HTTP against the same call in process.

Starts ``lagrangelab serve`` (bench/load.py's helpers: 127.0.0.1, a free port, a fresh data dir),
waits until its start-up warming is done, and builds a service of its own in this process
(``build_service``, no worker pool: the derivation, the numerics and the loops warmed first, as
the server's are). Then, ``--rounds`` times, it sends ``--repeat`` sequential requests of each
call to the server and makes the same call as often in process, one call after the other
(rounds interleaved, so both see the machine's load of the moment). Prints, per call, the p50
wall time each way and their ratio, the server's CPU per request (psutil: what the request cost
the server, whatever the machine's other load did to the wall time) against the in-process
call's CPU, the load average, and the targets: simulation and inverse dynamics within 1.2x, the
check under 50 ms (p50).

Beside the ratio it prints ``vs +floor``: HTTP over (in process + the floor), and judges the
target that way too (``<= 1.2 of in+floor``). Why: issue 22's "within 1.2x the in-process call"
cannot hold for a call cheaper than a request that does nothing: the 2 s simulation took
0.32-0.39 ms in process where ``GET /api/health`` over the loopback took 0.50 ms (uvicorn's HTTP
parsing and framing, the event loop's wake-ups, the client's own work: branch h57's table in
docs/performance.md), so a server that added nothing to the call itself would be at 2.3-2.6x.
What the server and the protocol add *to the call* (its body read and checked, its answer
encoded, compressed, sent and read) is what a user can be spared, and that is HTTP against the
call plus the floor: 1.0 means HTTP adds to the call nothing beyond the cost of any request.

The calls:

* ``workbench simulate`` / ``workbench inverse``: what the workbench sends with its defaults
  (``web/js/workbench.js``, ``web/workbench.html``): the model it opens with (the pendulum, as
  model JSON from ``GET /api/models/pendulum``), q0 0.5, 5 s at dt 0.01, RK4, ``samples`` 800;
  the inverse dynamics of its placeholder motion ``0.8*sin(2*t)`` with ``round_trip``;
* ``simulate 2 s`` / ``inverse dynamics 2 s``: the two-link arm by id, 2000 RK4 steps, 201
  samples (what the lessons' plots and bench/load.py's students run);
* ``check``: an answer check of the two-link arm's M₁₁;
* ``health (floor)``: ``GET /api/health`` over HTTP, the fixed cost of a request that does
  nothing (uvicorn's parser, the middlewares, routing, the answer), with nothing in process.

What the columns hold (per call, p50 of ``--rounds`` × ``--repeat``):

* ``HTTP p50 ms``: one sequential ``httpx`` request on a kept-alive connection, wall time: the
  client's encoding of the body and its reading (and gunzipping, not parsing) of the answer,
  the socket both ways, and on the server uvicorn's HTTP parsing, every middleware, routing and
  dependencies, the body's JSON and validation, the call, the answer's JSON and its gzip;
* ``in process``: the route's own work in this process: the body's validation, the call and
  the answer's JSON bytes by the server's own encoder (pydantic's, as FastAPI encodes a route's
  answer; until branch h57 ``json.dumps``, 0.4-0.5 ms for a 23 kB simulation where the
  server's encoder takes 0.03-0.06 ms, which made the in-process figure about twice the call);
* ``vs +floor``: ``HTTP p50`` over (``in process`` + the floor's ``HTTP p50``);
* ``server CPU ms``: the server process's CPU (user + system, psutil) per request;
* ``in-process CPU``: this process's CPU per in-process call.

The client asks for what httpx asks for (``gzip, deflate, zstd`` with ``zstandard`` installed:
the server answers zstd, as it answers Chromium) unless ``--accept-encoding`` says otherwise
(``gzip``: a client without zstd; ``identity``: nothing compressed).

    .venv/bin/python bench/http_ratio.py
    .venv/bin/python bench/http_ratio.py --rounds 5 --repeat 40
    .venv/bin/python bench/http_ratio.py --accept-encoding gzip
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from load import cpu_s, free_port, start_server, stop_server, wait_ready
from pydantic import TypeAdapter

ARM = "two_link_arm"
SIMULATE = {"q0": [0.4, -0.3], "qdot0": [0.1, 0.0], "t_final": 2.0, "dt": 0.001, "integrator": "rk4", "samples": 201}
INVERSE = {"trajectory": ["0.5*sin(2*t)", "0.3*cos(t)"], "t_final": 2.0, "dt": 0.001, "samples": 201}
CHECK = {"target": "mass_matrix:1,1", "answer": "I1 + I2 + m1*lc1**2 + m2*(l1**2 + lc2**2 + 2*l1*lc2*cos(q2))"}
#: the workbench's defaults (web/workbench.html: q0 0.5 per coordinate, 5 s, dt 0.01, rk4; workbench.js: samples 800)
WORKBENCH = {"t_final": 5.0, "dt": 0.01, "integrator": "rk4", "samples": 800}
#: the row of a request that does nothing (HTTP only)
FLOOR = "health (floor)"


def calls(workbench_model: dict[str, Any]) -> dict[str, tuple[str, dict[str, Any]]]:
    """name → (path, body) of each call."""
    return {
        "workbench simulate": ("/api/simulate", {"model": workbench_model, "q0": [0.5], "qdot0": [0.0], **WORKBENCH}),
        "workbench inverse": ("/api/inverse-dynamics", {"model": workbench_model, "trajectory": ["0.8*sin(2*t)"],
                                                        **WORKBENCH, "round_trip": True}),
        "simulate 2 s": ("/api/simulate", {"model": ARM, **SIMULATE}),
        "inverse dynamics 2 s": ("/api/inverse-dynamics", {"model": ARM, **INVERSE}),
        "check": ("/api/check", {"model": ARM, **CHECK}),
    }


#: what FastAPI encodes a route's answer with (a route annotated ``-> Any``: ``TypeAdapter(Any).dump_json``)
ANSWER_JSON = TypeAdapter(Any).dump_json


def in_process_calls(bodies: dict[str, tuple[str, dict[str, Any]]]) -> dict[str, Callable[[], None]]:
    """The same work in this process, on a warmed service of its own: the route's own function
    (validation included) and the answer's JSON bytes by the server's encoder."""
    from lagrangelab.api.routes.simulate import _run_inverse, _run_simulation
    from lagrangelab.app.composition import build_service
    from lagrangelab.app.config import Settings
    from lagrangelab.core.numeric.native import warm_numba

    service = build_service(Settings(workers=0, jit_background=True))
    warm_numba()

    def simulate(body: dict[str, Any]) -> Callable[[], None]:
        def call() -> None:
            ANSWER_JSON(_run_simulation(service, body))
        return call

    def inverse(body: dict[str, Any]) -> Callable[[], None]:
        def call() -> None:
            ANSWER_JSON(_run_inverse(service, body))
        return call

    def check(body: dict[str, Any]) -> Callable[[], None]:
        def call() -> None:
            service.check_answer(body["model"], body["target"], body["answer"])
        return call

    out = {}
    for name, (path, body) in bodies.items():
        service.derive_json_bytes(body["model"])
        out[name] = simulate(body) if path == "/api/simulate" else inverse(body) if path == "/api/inverse-dynamics" else check(body)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=3, help="HTTP and in-process batches, interleaved")
    parser.add_argument("--repeat", type=int, default=30, help="calls of each kind per batch")
    parser.add_argument("--accept-encoding", default=None, help="the client's Accept-Encoding (default: httpx's own)")
    args = parser.parse_args()
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    data_dir = tempfile.mkdtemp(prefix="lagrangelab-ratio-data-")
    log_path = Path(tempfile.gettempdir()) / f"lagrangelab-ratio-{port}.log"
    proc = start_server(port, log_path, ["--data-dir", data_dir])
    wall: dict[tuple[str, str], list[float]] = {}
    cpu: dict[tuple[str, str], float] = {}
    loads = [os.getloadavg()[0]]
    try:
        warm_s = asyncio.run(wait_ready(base, timeout_s=120, warm_timeout_s=600))
        headers = {} if args.accept_encoding is None else {"Accept-Encoding": args.accept_encoding}
        with httpx.Client(base_url=base, timeout=120, headers=headers) as c:
            accept = c.headers.get("accept-encoding", "")
            bodies = calls(c.get("/api/models/pendulum").raise_for_status().json())
            local = in_process_calls(bodies)
            for name, (path, body) in bodies.items():  # warm both: compiled kernels, loops, the loop's rent
                for _ in range(max(3, args.repeat // 5)):
                    c.post(path, json=body).raise_for_status()
                    local[name]()
            for _ in range(args.rounds):
                c0 = cpu_s(proc)
                for _ in range(args.repeat):  # the floor: a request that does nothing
                    t0 = time.perf_counter()
                    c.get("/api/health").raise_for_status()
                    wall.setdefault((FLOOR, "http"), []).append(time.perf_counter() - t0)
                cpu[(FLOOR, "http")] = cpu.get((FLOOR, "http"), 0.0) + cpu_s(proc) - c0
                for name, (path, body) in bodies.items():
                    c0 = cpu_s(proc)
                    for _ in range(args.repeat):
                        t0 = time.perf_counter()
                        c.post(path, json=body).raise_for_status()
                        wall.setdefault((name, "http"), []).append(time.perf_counter() - t0)
                    cpu[(name, "http")] = cpu.get((name, "http"), 0.0) + cpu_s(proc) - c0
                    c0 = time.process_time()
                    for _ in range(args.repeat):
                        t0 = time.perf_counter()
                        local[name]()
                        wall.setdefault((name, "local"), []).append(time.perf_counter() - t0)
                    cpu[(name, "local")] = cpu.get((name, "local"), 0.0) + time.process_time() - c0
                loads.append(os.getloadavg()[0])
    finally:
        stop_server(proc, data_dir)
    n = args.rounds * args.repeat
    print(f"{n} sequential requests of each call, {args.rounds} rounds interleaved with the in-process calls "
          f"(server warm after {warm_s:.1f} s; load average {min(loads):.1f}-{max(loads):.1f}; "
          f"Accept-Encoding {accept!r}; log {log_path})")
    print(f"{'call':<22} {'HTTP p50 ms':>11} {'in process':>10} {'ratio':>6} {'vs +floor':>9} {'server CPU ms':>13} "
          f"{'in-process CPU':>14} {'ratio':>6}  target")
    floor, hc = statistics.median(wall[(FLOOR, "http")]) * 1e3, cpu[(FLOOR, "http")] / n * 1e3
    print(f"{FLOOR:<22} {floor:>11.2f} {'':>10} {'':>6} {'':>9} {hc:>13.2f}")
    for name in bodies:
        h, lo = statistics.median(wall[(name, "http")]) * 1e3, statistics.median(wall[(name, "local")]) * 1e3
        hc, lc = cpu[(name, "http")] / n * 1e3, cpu[(name, "local")] / n * 1e3
        if name == "check":
            target = f"p50 < 50 ms {'yes' if h < 50 else 'NO'}"
        else:
            target = (f"ratio <= 1.2 {'yes' if h / lo <= 1.2 else 'NO'}; "
                      f"<= 1.2 of in+floor {'yes' if h / (lo + floor) <= 1.2 else 'NO'}")
        print(f"{name:<22} {h:>11.2f} {lo:>10.2f} {h / lo:>6.2f} {h / (lo + floor):>9.2f} {hc:>13.2f} {lc:>14.2f} "
              f"{hc / lc:>6.2f}  {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
