"""Fifty students on one server: latency per endpoint under concurrent load.

Starts ``lagrangelab serve`` itself (127.0.0.1, a free port, a subprocess, a fresh data dir),
waits until its start-up warming is done (``"warm": true`` in ``/api/health``: every built-in and
lesson model derived; ``--warm-timeout 0`` starts at once), then runs ``--clients`` concurrent clients (asyncio + httpx).
Each client joins a class (made beforehand with ``lagrangelab instructor add`` and ``class
create`` on the server's data dir) and repeats, ``--rounds`` times or until ``--seconds`` have
passed: load the course page ``/`` and a lesson page ``/lessons/<slug>`` (``/api/models`` if the
pages are missing), answer an exercise (``POST /api/check`` with ``exercise``, recorded: right or
wrong in turn), read its own progress (``GET /api/me``), derive a built-in model (cached),
evaluate it at a random state and run a 2 s simulation (skipped with a note if
``/api/simulate`` is missing). Meanwhile an instructor polls the class's grid every
``--poll`` seconds as the page would (``GET /api/instructor/classes/{code}?since=<cursor>``:
the whole grid when it changed). At the end the grid must hold every attempt that was answered
``"recorded": true``, student by student ("no write lost"). Prints errors, p50/p99/max per
endpoint, and the server's RSS (the server process plus its derivation workers).

    .venv/bin/python bench/load.py                 # 50 clients, 5 rounds, at most 120 s
    .venv/bin/python bench/load.py --clients 10 --rounds 2
    .venv/bin/python bench/load.py --no-class      # as before the class server: no joining

Targets: 0 errors and no write lost; p99 < 0.5 s for pages, cached derive, evaluate, the
dashboard, a recorded answer and ``/api/me``; < 3 s for the simulation (none for the joins,
which all come in the same instant).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import random
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import httpx

try:
    import psutil
except ImportError:  # pragma: no cover
    psutil = None

TARGETS_S = {"page /": 0.5, "page /lessons": 0.5, "api /models": 0.5, "derive (cached)": 0.5, "evaluate": 0.5,
             "simulate 2 s": 3.0, "check (recorded)": 0.5, "me": 0.5, "dashboard": 0.5}
# (no target for "join": every client joins in the same instant, a burst no class makes)
MODEL = "two_link_arm"
PASSWORD = "load test password"
#: exercise id -> (a right answer, a wrong one); students answer them in turn
ANSWERS = {
    "l01-pendulum-torque": ("m*l**2*theta_ddot + m*g*l*sin(theta)", "m*l**2*theta_ddot - m*g*l*sin(theta)"),
    "l01-msd-equation": ("m*x_ddot + b*x_dot + k*x", "m*x_ddot + b*x_dot - k*x"),
    "l03-pendulum-kinetic": ("m*l**2*theta_dot**2/2", "m*l**2*theta_dot**2"),
    "l06-pendulum-holding": ("m*g*l*sin(theta)", "-m*g*l*sin(theta)"),
    "l09-two-link-m11": ("I1 + I2 + m1*lc1**2 + m2*(l1**2 + lc2**2 + 2*l1*lc2*cos(q2))", "I1 + I2 + m1*lc1**2 + m2*(l1**2 + lc2**2)"),
}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cli(*args: str, stdin: str = "") -> str:
    """Run ``lagrangelab ARGS``; its standard output."""
    r = subprocess.run([sys.executable, "-m", "lagrangelab.cli", *args], input=stdin, capture_output=True, text=True, timeout=120)
    if r.returncode != 0:
        raise SystemExit(f"lagrangelab {' '.join(args[:2])} failed: {r.stderr}")
    return r.stdout


def make_class(data_dir: str) -> str:
    """An instructor and a class in the server's data dir, by the CLI; the join code."""
    cli("instructor", "add", "load@example.edu", "--password-stdin", "--data-dir", data_dir, stdin=PASSWORD + "\n")
    return cli("class", "create", "Load test", "--instructor", "load@example.edu", "--data-dir", data_dir).split()[-1]


def start_server(port: int, log_path: Path, extra: list[str], env: dict[str, str] | None = None) -> subprocess.Popen:
    """``lagrangelab serve`` on 127.0.0.1 and ``port`` with ``extra`` flags, its output in
    ``log_path`` (``env``: variables set over this process's)."""
    cmd = [sys.executable, "-m", "lagrangelab.cli", "serve", "--host", "127.0.0.1", "--port", str(port), *extra]
    log = open(log_path, "w")  # noqa: SIM115 - closed with the process
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=os.environ | {"PYTHONUNBUFFERED": "1"} | (env or {}))


def stop_server(proc: subprocess.Popen, data_dir: str) -> None:
    """Stop a server :func:`start_server` started (killed if it has not ended in 20 s) and remove
    its data dir."""
    proc.terminate()
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
    shutil.rmtree(data_dir, ignore_errors=True)


def cpu_s(proc: subprocess.Popen) -> float:
    """CPU seconds (user + system) used so far by the server process itself."""
    if psutil is None:
        return float("nan")
    t = psutil.Process(proc.pid).cpu_times()
    return t.user + t.system


def rss_mb(proc: subprocess.Popen) -> tuple[float, float]:
    """(server process, server + workers) resident memory in MB."""
    if psutil is None:
        return float("nan"), float("nan")
    p = psutil.Process(proc.pid)
    own = p.memory_info().rss
    total = own + sum(c.memory_info().rss for c in p.children(recursive=True) if c.is_running())
    return own / 2**20, total / 2**20


async def wait_ready(base: str, timeout_s: float = 60.0, warm_timeout_s: float = 0.0) -> float:
    """Wait until the server answers; with ``warm_timeout_s``, also until its start-up warming is
    done (``"warm": true`` in ``/api/health``; a server without the field counts as warm), so that
    the derivations of the warming do not share the cores with the load. The seconds waited."""
    t0 = time.monotonic()
    deadline = t0 + timeout_s
    async with httpx.AsyncClient(base_url=base, timeout=5) as c:
        while time.monotonic() < deadline:
            try:
                r = await c.get("/api/health")
                if r.status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            await asyncio.sleep(0.2)
        else:
            raise SystemExit("the server did not start; see its log")
        warm_deadline = time.monotonic() + warm_timeout_s
        while not r.json().get("warm", True) and time.monotonic() < warm_deadline:
            await asyncio.sleep(0.5)
            r = await c.get("/api/health")
    return time.monotonic() - t0


class Recorder:
    def __init__(self, think_s: float = 0.0) -> None:
        self.think_s = think_s
        self.times: dict[str, list[float]] = defaultdict(list)
        self.errors: list[str] = []

    async def call(self, name: str, coro, ok=(200,)) -> httpx.Response | None:
        t0 = time.perf_counter()
        try:
            resp = await coro
        except httpx.HTTPError as exc:
            self.errors.append(f"{name}: {type(exc).__name__} {exc}")
            return None
        self.times[name].append(time.perf_counter() - t0)
        if resp.status_code not in ok:
            self.errors.append(f"{name}: HTTP {resp.status_code} {resp.text[:160]}")
        if self.think_s:
            await asyncio.sleep(random.uniform(0.5, 1.5) * self.think_s)  # a student reading
        return resp


async def student(i: int, c: httpx.AsyncClient, plan: dict, rec: Recorder, rounds: int, stop_at: float) -> None:
    rng = random.Random(i)
    if plan["code"]:
        r = await rec.call("join", c.post("/api/class/join", json={"code": plan["code"], "name": f"load student {i}"}))
        plan["recorded"][i] = 0
        plan["ids"][i] = r.json()["student"]["id"] if r is not None and r.status_code == 200 else None
    for k in range(rounds):
        if time.monotonic() > stop_at:
            return
        if plan["pages"]:
            await rec.call("page /", c.get("/"))
            await rec.call("page /lessons", c.get(f"/lessons/{rng.choice(plan['slugs'])}"))
        else:
            await rec.call("api /models", c.get("/api/models"))
        if plan["code"]:
            exercise = list(ANSWERS)[(i + k) % len(ANSWERS)]
            answer = ANSWERS[exercise][(i + k) % 2]
            r = await rec.call("check (recorded)", c.post("/api/check", json={"exercise": exercise, "answer": answer}))
            if r is not None and r.status_code == 200 and r.json().get("recorded") is True:
                plan["recorded"][i] += 1
            elif r is not None and r.status_code == 200:
                rec.errors.append(f"check (recorded): not recorded: {r.text[:160]}")
            await rec.call("me", c.get("/api/me"))
        await rec.call("derive (cached)", c.post("/api/derive", json={"model": MODEL}))
        q = [rng.uniform(-3, 3) for _ in range(2)]
        qd = [rng.uniform(-2, 2) for _ in range(2)]
        await rec.call("evaluate", c.post("/api/evaluate", json={"model": MODEL, "q": q, "qdot": qd, "tau": [0.0, 0.0]}))
        if plan["simulate"]:
            await rec.call("simulate 2 s", c.post("/api/simulate", json={
                "model": MODEL, "q0": q, "qdot0": qd, "t_final": 2.0, "dt": 0.001, "integrator": "rk4", "samples": 201}))


async def instructor(base: str, plan: dict, rec: Recorder, period_s: float, done: asyncio.Event) -> None:
    """Sign in, then poll the grid as the page would until the students are done."""
    async with httpx.AsyncClient(base_url=base, timeout=30) as c:
        r = await c.post("/api/instructor/login", json={"email": "load@example.edu", "password": PASSWORD})
        if r.status_code != 200:
            rec.errors.append(f"instructor login: HTTP {r.status_code} {r.text[:160]}")
            return
        cursor = None
        while not done.is_set():
            params = {"since": cursor} if cursor else {}
            t0 = time.perf_counter()
            r = await c.get(f"/api/instructor/classes/{plan['code']}", params=params)
            rec.times["dashboard"].append(time.perf_counter() - t0)
            if r.status_code != 200:
                rec.errors.append(f"dashboard: HTTP {r.status_code} {r.text[:160]}")
            else:
                body = r.json()
                cursor = body["cursor"]
                plan["polls"][body["changed"]] += 1
            with contextlib.suppress(TimeoutError):  # (the wait ends early when the students are done)
                await asyncio.wait_for(done.wait(), timeout=period_s)
        # every attempt answered "recorded" is in the grid, student by student
        grid = (await c.get(f"/api/instructor/classes/{plan['code']}")).json()
        stored = {s["id"]: s["attempts"] for s in grid["students"]}
        plan["lost"] = sum(max(0, n - stored.get(plan["ids"].get(i), 0)) for i, n in plan["recorded"].items())
        plan["stored"] = sum(stored.values())


async def probe(base: str) -> dict:
    plan = {"pages": True, "slugs": [], "simulate": True, "notes": [], "code": "", "recorded": {}, "ids": {},
            "polls": {True: 0, False: 0}, "lost": 0, "stored": 0}
    async with httpx.AsyncClient(base_url=base, timeout=60) as c:
        lessons = await c.get("/api/lessons")
        if lessons.status_code == 200 and lessons.json():
            plan["slugs"] = [lesson["slug"] for lesson in lessons.json()]
        page = await c.get("/")
        if page.status_code != 200 or not plan["slugs"] or (await c.get(f"/lessons/{plan['slugs'][0]}")).status_code != 200:
            plan["pages"] = False
            plan["notes"].append("lesson pages missing: loading /api/models instead")
        # warm: the built-in derivation and its compiled numerics
        await c.post("/api/derive", json={"model": MODEL})
        await c.post("/api/evaluate", json={"model": MODEL, "q": [0, 0], "qdot": [0, 0]})
        sim = await c.post("/api/simulate", json={"model": MODEL, "q0": [0, 0], "qdot0": [0, 0], "t_final": 0.1, "dt": 0.01})
        if sim.status_code == 404:
            plan["simulate"] = False
            plan["notes"].append("/api/simulate missing (404): simulation skipped")
    return plan


def pct(values: list[float], p: float) -> float:
    if not values:
        return float("nan")
    ordered = sorted(values)
    k = min(len(ordered) - 1, max(0, round(p / 100 * (len(ordered) - 1))))
    return ordered[k]


async def run(args: argparse.Namespace) -> int:
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    log_path = Path(tempfile.gettempdir()) / f"lagrangelab-load-{port}.log"
    data_dir = tempfile.mkdtemp(prefix="lagrangelab-load-data-")
    code = "" if args.no_class else make_class(data_dir)
    proc = start_server(port, log_path, ["--data-dir", data_dir, *args.server_args])
    try:
        warm_s = await wait_ready(base, warm_timeout_s=args.warm_timeout)
        plan = await probe(base)
        plan["code"] = code
        if args.no_simulate:
            plan["simulate"] = False
            plan["notes"].append("simulation left out (--no-simulate)")
        rss_idle = rss_mb(proc)
        rec = Recorder(args.think)
        peak = [rss_idle[1]]
        stop_at = time.monotonic() + args.seconds

        async def sample_rss() -> None:
            while True:
                peak.append(rss_mb(proc)[1])
                await asyncio.sleep(0.5)

        sampler = asyncio.create_task(sample_rss())
        cpu0 = cpu_s(proc)
        load0 = os.getloadavg()[0]
        # clients are made before the clock starts: making one costs ~0.1 s (its SSL context),
        # which would otherwise be counted as the first requests' latency
        clients = [httpx.AsyncClient(base_url=base, timeout=30) for _ in range(args.clients)]
        t0 = time.perf_counter()
        client_cpu0 = time.process_time()
        done = asyncio.Event()
        watcher = asyncio.create_task(instructor(base, plan, rec, args.poll, done)) if code else None
        await asyncio.gather(*(student(i, c, plan, rec, args.rounds, stop_at) for i, c in enumerate(clients)))
        wall = time.perf_counter() - t0
        client_cpu = time.process_time() - client_cpu0
        done.set()
        if watcher is not None:
            await watcher
        for c in clients:
            await c.aclose()
        cpu = cpu_s(proc) - cpu0
        sampler.cancel()
        rss_end = rss_mb(proc)
    finally:
        stop_server(proc, data_dir)

    total = sum(len(v) for v in rec.times.values())
    print(f"{args.clients} clients x {args.rounds} rounds (think {args.think:g} s): {total} requests in {wall:.1f} s ({total / wall:.0f} req/s), server log {log_path}")
    print(f"server ready and warm after {warm_s:.1f} s (the load starts then)")
    print(f"server CPU {cpu:.1f} s in {wall:.1f} s wall ({cpu / wall:.0%} of one core; "
          f"{cpu / max(total, 1) * 1e3:.1f} ms per request); machine load average at start {load0:.1f} on {os.cpu_count()} cores")
    print(f"this client's CPU {client_cpu:.1f} s ({client_cpu / wall:.0%} of one core; {client_cpu / max(total, 1) * 1e3:.1f} ms "
          "per request; near 100 % would mean the clients, not the server, set the pace)")
    for note in plan["notes"]:
        print("note:", note)
    print(f"{'endpoint':<18} {'n':>5} {'p50 ms':>8} {'p99 ms':>8} {'max ms':>8} {'target':>8}  ok")
    failed = bool(rec.errors)
    for name, values in rec.times.items():
        p50, p99, mx = pct(values, 50) * 1e3, pct(values, 99) * 1e3, max(values) * 1e3
        target = TARGETS_S.get(name, float("inf"))
        ok = p99 < target * 1e3
        failed |= not ok
        print(f"{name:<18} {len(values):>5} {p50:>8.1f} {p99:>8.1f} {mx:>8.1f} {target * 1e3:>8.0f}  {'yes' if ok else 'NO'}")
    if code:
        recorded = sum(plan["recorded"].values())
        print(f"class {code}: {len(plan['recorded'])} students joined, {recorded} answers acknowledged as recorded, "
              f"{plan['stored']} attempts in the grid at the end, lost: {plan['lost']}; "
              f"dashboard polls: {plan['polls'][True]} with a new grid, {plan['polls'][False]} unchanged")
        failed |= plan["lost"] > 0 or plan["stored"] < recorded
    print(f"errors: {len(rec.errors)}")
    for e in rec.errors[:20]:
        print("  ", e)
    print(f"server RSS: idle {rss_idle[0]:.0f} MB (with workers {rss_idle[1]:.0f} MB); after {rss_end[0]:.0f} MB "
          f"(with workers {rss_end[1]:.0f} MB); peak with workers {max(peak):.0f} MB")
    print(f"median of all requests: {statistics.median([v for vs in rec.times.values() for v in vs]) * 1e3:.1f} ms")
    return 1 if failed else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--clients", type=int, default=50)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=120.0, help="stop starting new rounds after this long")
    parser.add_argument("--think", type=float, default=0.0,
                        help="mean pause after each request, s (0: every client fires back to back)")
    parser.add_argument("--no-simulate", action="store_true", help="leave the simulation out (to see its share)")
    parser.add_argument("--no-class", action="store_true", help="students do not join a class nor answer exercises")
    parser.add_argument("--warm-timeout", type=float, default=600.0,
                        help="wait at most this long for the server's start-up warming before the load (0: do not wait)")
    parser.add_argument("--poll", type=float, default=1.0, help="the instructor's grid is polled this often, s")
    parser.add_argument("server_args", nargs="*", help="extra flags for `lagrangelab serve` (after --)")
    return asyncio.run(run(parser.parse_args()))


if __name__ == "__main__":
    raise SystemExit(main())
