"""A class opens a new model at once: concurrent first simulations against a lone one.

Starts ``lagrangelab serve`` (127.0.0.1, a free port, a subprocess) and derives two copies of
a planar n-link arm that differ only in their name (two derivations, so two cold numeric
cores). Then, in the same run:

* baseline: one client runs the first simulation of copy A (its kernel's cse, its generated
  loop and the energy functions are built inside that request);
* ``--clients`` clients start the first simulation of copy B at the same instant.

Each piece of numeric code is built by one request thread while the others wait for it
(``NumericCore.once``), so the concurrent wall time should stay close to the lone one. Before
that, every thread built its own copy under the GIL: with six links and 8 clients each waited
3.2 s against 0.99 s alone (ratio 3.2). Prints both, their ratio, and a warm repeat.

    .venv/bin/python bench/cold_start.py               # six links, 8 clients
    .venv/bin/python bench/cold_start.py --links 4 --clients 16

Target: concurrent / lone < 2 (each client waits for one build, not for all of them).
"""

from __future__ import annotations

import argparse
import asyncio
import concurrent.futures
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "server"))
from load import free_port, start_server, wait_ready  # bench/load.py: the same server set-up

from lagrangelab.core.model.builtin import planar_arm


def simulate_body(model: dict, n: int) -> dict:
    return {"model": model, "q0": [0.3] * n, "qdot0": [0.0] * n, "t_final": 2.0, "dt": 0.01, "integrator": "rk4"}


def timed_post(client: httpx.Client, url: str, body: dict) -> float:
    t0 = time.perf_counter()
    r = client.post(url, json=body, timeout=300)
    if r.status_code != 200:
        raise RuntimeError(f"{url} answered {r.status_code}: {r.text[:300]}")
    return time.perf_counter() - t0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--links", type=int, default=6)
    parser.add_argument("--clients", type=int, default=8)
    args = parser.parse_args()
    n = args.links
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    log = Path(tempfile.gettempdir()) / "lagrangelab-cold-start.log"
    server = start_server(port, log, [])
    try:
        try:
            asyncio.run(wait_ready(base, 120.0))
        except SystemExit:  # wait_ready's way of saying it did not come up
            print(f"the server did not start; see {log}")
            return 1
        with httpx.Client() as client:
            models = {}
            for tag in ("a", "b"):
                model = planar_arm(n)
                model["name"] = f"{model['name']}_{tag}"
                t = timed_post(client, base + "/api/derive", {"model": model})
                print(f"derive {model['name']}: {t:.2f} s (not timed below)")
                models[tag] = model
            lone = timed_post(client, base + "/api/simulate", simulate_body(models["a"], n))
            print(f"first simulation, one client:          {lone:.3f} s")

        start = threading.Barrier(args.clients)

        def one() -> float:
            with httpx.Client() as c:
                start.wait()
                return timed_post(c, base + "/api/simulate", simulate_body(models["b"], n))

        t0 = time.perf_counter()
        with concurrent.futures.ThreadPoolExecutor(args.clients) as pool:
            latencies = sorted(pool.map(lambda _: one(), range(args.clients)))
        wall = time.perf_counter() - t0
        print(f"first simulation, {args.clients} clients at once: wall {wall:.3f} s; "
              f"each {latencies[0]:.3f} to {latencies[-1]:.3f} s")
        with httpx.Client() as client:
            warm = min(timed_post(client, base + "/api/simulate", simulate_body(models["b"], n)) for _ in range(3))
        print(f"warm repeat:                           {warm:.3f} s")
        ratio = latencies[-1] / lone
        print(f"slowest concurrent / lone: {ratio:.2f} (target < 2; 3.2 when each thread built its own)")
        return 0 if ratio < 2 else 1
    finally:
        server.terminate()
        server.wait(timeout=30)


if __name__ == "__main__":
    raise SystemExit(main())
