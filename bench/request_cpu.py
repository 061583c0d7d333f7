"""Server CPU per request, endpoint by endpoint, under fifty concurrent clients.

Starts ``lagrangelab serve`` (bench/load.py's helpers), waits for its start-up warming, then for
each endpoint of the fifty students' round (a page, a lesson page, a cached derive, an evaluate,
a 2 s simulation; the health check as the floor) sends ``--rounds`` requests from each of
``--clients`` concurrent clients and prints the server process's CPU seconds (user + system,
psutil) divided by the requests: what each kind of request costs the server, whatever the
client and the machine's other load make of the wall time.

    .venv/bin/python bench/request_cpu.py
    .venv/bin/python bench/request_cpu.py -- --no-warm-builtins    # flags for `lagrangelab serve`
"""

from __future__ import annotations

import argparse
import asyncio
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from load import MODEL, cpu_s, free_port, start_server, stop_server, wait_ready


def endpoints(slugs: list[str], rng: random.Random) -> dict:
    def state() -> list[float]:
        return [rng.uniform(-3, 3), rng.uniform(-3, 3)]

    return {
        "health": lambda c: c.get("/api/health"),
        "page /": lambda c: c.get("/"),
        "page /lessons": lambda c: c.get(f"/lessons/{rng.choice(slugs)}"),
        "derive (cached)": lambda c: c.post("/api/derive", json={"model": MODEL}),
        "evaluate": lambda c: c.post("/api/evaluate", json={"model": MODEL, "q": state(), "qdot": state(), "tau": [0.0, 0.0]}),
        "simulate 2 s": lambda c: c.post("/api/simulate", json={"model": MODEL, "q0": state(), "qdot0": state(), "t_final": 2.0,
                                                                  "dt": 0.001, "integrator": "rk4", "samples": 201}),
    }


async def _rounds(name: str, call, c: httpx.AsyncClient, rounds: int) -> None:
    for _ in range(rounds):
        r = await call(c)
        if r.status_code != 200:
            raise SystemExit(f"{name}: HTTP {r.status_code} {r.text[:200]}")


async def measure(base: str, proc: subprocess.Popen, clients_n: int, rounds: int) -> None:
    clients = [httpx.AsyncClient(base_url=base, timeout=60) for _ in range(clients_n)]
    try:
        slugs = [lesson["slug"] for lesson in (await clients[0].get("/api/lessons")).json()]
        calls = endpoints(slugs, random.Random(0))
        for call in calls.values():  # warm: compiled numerics, the loop's rent, pages rendered
            await asyncio.gather(*(call(c) for c in clients[:10]))
        print(f"{'endpoint':<16} {'server CPU ms':>14} {'req/s':>7}")
        for name, call in calls.items():
            cpu0, t0 = cpu_s(proc), time.perf_counter()
            await asyncio.gather(*(_rounds(name, call, c, rounds) for c in clients))
            n = clients_n * rounds
            print(f"{name:<16} {(cpu_s(proc) - cpu0) / n * 1e3:>14.2f} {n / (time.perf_counter() - t0):>7.0f}")
    finally:
        for c in clients:
            await c.aclose()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--clients", type=int, default=50)
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("server_args", nargs="*", help="extra flags for `lagrangelab serve` (after --)")
    args = parser.parse_args()
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    data_dir = tempfile.mkdtemp(prefix="lagrangelab-cpu-data-")
    proc = start_server(port, Path(data_dir) / "server.log", ["--data-dir", data_dir, *args.server_args])
    try:
        warm_s = asyncio.run(wait_ready(base, timeout_s=120, warm_timeout_s=600))
        print(f"{args.clients} clients x {args.rounds} requests per endpoint (server warm after {warm_s:.1f} s)")
        asyncio.run(measure(base, proc, args.clients, args.rounds))
    finally:
        stop_server(proc, data_dir)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
