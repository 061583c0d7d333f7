"""Benchmark: a cold ``POST /api/derive`` of two checkouts, interleaved, with its CPU.

For each model (``bench/derive_http.py``'s cases: ``planar_<n>`` or a built-in id) and each
round: the derivation in process (``derive_http.in_process``: a fresh process, a warm-up, sympy's
cache cleared), then one cold POST on a new server of each checkout (``bench/derive.py``'s
``_Server``, run from that checkout with its own ``PYTHONPATH``, so its workers run its code), the
order of the two swapped every round. Printed per model: medians of the wall-clock seconds, the
ratio to the in-process derivation, and the request's CPU seconds from ``/proc`` (the server
process, all its threads, and the worker processes, to the nanosecond from ``schedstat``; apart, the CPU spent printing
steps beside a worker, ``app/print_ahead.py``: its printer process, ``app/step_printer.py``, and on older trees the forks
it printed in, counted once the worker has waited for them). The connection is opened
(``GET /api/health``) before the timed request.

    .venv/bin/python bench/derive_ab.py BEFORE_TREE AFTER_TREE [--rounds 3] [--cases planar_2,planar_5,six_axis_arm]
    .venv/bin/python bench/derive_ab.py BEFORE_TREE AFTER_TREE --renamed 8 [--cases ...]

A tree is a checkout's root (``git worktree add`` or ``git archive REV | tar -x -C DIR``). On a
loaded machine read the CPU columns, not the wall-clock ones.

``--renamed N``: many cold samples a minute instead of one a round. One server per checkout
(``lagrangelab serve``, its own ``PYTHONPATH``, both running at once), and N cold POSTs of each
model to each, alternating, each of a copy of the model under a new title (a new key: cold, the
same derivation). Printed per model: medians of the POST's seconds and of the answer's own
``seconds`` (the derivation in the worker), and of their ratio.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

TICK = os.sysconf("SC_CLK_TCK")
DEFAULT_CASES = "planar_2,planar_3,planar_4,planar_5,double_pendulum,pan_tilt,elbow_arm"


def _cpu_s(pid: int | str = "self", children: bool = False) -> float:
    """CPU seconds of ``pid``, all its threads, to the nanosecond (``/proc/<pid>/task/*/schedstat``;
    the 10 ms ticks of ``stat`` where there is none); ``children``: of its children it has
    waited for, the forks a worker prints steps in (ticks)."""
    if not children:
        with contextlib.suppress(OSError, ValueError):
            tasks = list(Path(f"/proc/{pid}/task").iterdir())
            return sum(int((t / "schedstat").read_text().split()[0]) for t in tasks) / 1e9
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    at = 13 if children else 11
    return (int(fields[at]) + int(fields[at + 1])) / TICK


def _printing_cpu_s(worker: int) -> float:
    """CPU seconds spent printing beside ``worker``: its live children (its step printer) and the
    children it has waited for (the forks of older trees)."""
    live = []
    with contextlib.suppress(OSError):
        live = [int(c) for t in Path(f"/proc/{worker}/task").iterdir() for c in (t / "children").read_text().split()]
    return _cpu_s(worker, children=True) + sum(_cpu_s(c) for c in live)


def _one(tree: str, case: str, what: str) -> None:
    """In a child process run from ``tree``: print one measurement as JSON."""
    sys.path[:0] = [f"{tree}/server", f"{tree}/bench"]
    import derive_http

    if what == "in_process":
        print(json.dumps(derive_http.in_process(case)))
        return
    import httpx
    from derive import _Server

    server = _Server(300.0)
    with server as base, httpx.Client(base_url=base, timeout=900) as client:
        client.get("/api/health").raise_for_status()
        pids = server.server.config.app.state.worker_pool.pids
        c0, w0, t0 = _cpu_s(), sum(_cpu_s(p) for p in pids), time.perf_counter()
        f0 = sum(_printing_cpu_s(p) for p in pids)
        r = client.post("/api/derive", json={"model": derive_http._model(case)})
        wall = time.perf_counter() - t0
        c1, w1 = _cpu_s(), sum(_cpu_s(p) for p in pids)
        f1 = sum(_printing_cpu_s(p) for p in pids)
        r.raise_for_status()
    print(json.dumps({"post_s": wall, "server_cpu_s": c1 - c0, "worker_cpu_s": w1 - w0, "fork_cpu_s": f1 - f0,
                      "bytes": len(r.content)}))


def _run(tree: str, case: str, what: str) -> dict[str, Any]:
    env = dict(os.environ, PYTHONPATH=f"{tree}/server")
    out = subprocess.run([sys.executable, __file__, "--one", tree, case, what], capture_output=True, text=True,
                         env=env, cwd=tree, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _renamed(trees: list[str], cases: list[str], n: int) -> None:
    """``--renamed``: N cold POSTs of renamed copies of each model, on one server per tree."""
    import socket
    import tempfile

    import httpx

    sys.path[:0] = [f"{trees[1]}/server"]
    from lagrangelab.core.model.builtin import builtin_data, planar_arm

    servers = []
    for tree in trees:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        proc = subprocess.Popen([sys.executable, "-m", "lagrangelab.cli", "serve", "--port", str(port), "--no-warm-builtins",
                                 "--log-level", "warning", "--no-log-requests", "--data-dir", tempfile.mkdtemp()],
                                env=dict(os.environ, PYTHONPATH=f"{tree}/server"), cwd=tree)
        servers.append((proc, f"http://127.0.0.1:{port}"))
    runs: dict[tuple[str, int], list[tuple[float, float]]] = {}
    try:
        with httpx.Client(timeout=900) as client:
            for _, base in servers:
                _wait_for(client, base)
            for i in range(n):
                for case in cases:
                    data = planar_arm(int(case[len("planar_"):])) if case.startswith("planar_") else builtin_data(case)
                    data = dict(data, title=f"{data.get('title', case)} (copy {i})")
                    for side in ((0, 1) if i % 2 == 0 else (1, 0)):
                        t0 = time.perf_counter()
                        r = client.post(f"{servers[side][1]}/api/derive", json={"model": data})
                        r.raise_for_status()
                        runs.setdefault((case, side), []).append((time.perf_counter() - t0, r.json()["seconds"]))
    finally:
        for proc, _ in servers:
            proc.terminate()
            proc.wait(30)
    print(f"{'model':<16} {'POST s before/after':>20} {'derivation in the worker s':>27} {'POST / it':>12}")
    for case in cases:
        post, seconds, ratio = ({side: statistics.median(f(x) for x in runs[(case, side)]) for side in (0, 1)}
                                for f in (lambda x: x[0], lambda x: x[1], lambda x: x[0] / x[1]))
        print(f"{case:<16} {post[0]:9.3f} / {post[1]:<8.3f} {seconds[0]:13.3f} / {seconds[1]:<11.3f} "
              f"{ratio[0]:5.2f} / {ratio[1]:<5.2f}")
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


def _wait_for(client: Any, base: str) -> None:
    """Until the server at ``base`` answers its health check (it starts its workers first)."""
    for _ in range(1200):
        with contextlib.suppress(Exception):
            if client.get(f"{base}/api/health", timeout=2).status_code == 200:
                return
        time.sleep(0.1)
    raise RuntimeError(f"{base} did not start")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trees", nargs="*", help="two checkouts: before, after")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--cases", default=DEFAULT_CASES)
    parser.add_argument("--renamed", type=int, default=0, metavar="N",
                        help="N cold POSTs of renamed copies of each model on one server per checkout")
    parser.add_argument("--one", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        _one(*args.one)
        return
    if len(args.trees) != 2:
        parser.error("give two checkouts: before, after")
    trees = [str(Path(t).resolve()) for t in args.trees]
    cases = args.cases.split(",")
    print(f"before {trees[0]}, after {trees[1]}; load average {os.getloadavg()[0]:.1f}", flush=True)
    if args.renamed:
        _renamed(trees, cases, args.renamed)
        return
    runs: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in range(args.rounds):
        for case in cases:
            runs.setdefault((case, "derive"), []).append(_run(trees[1], case, "in_process"))
            for side in (("before", "after") if r % 2 == 0 else ("after", "before")):
                tree = trees[0] if side == "before" else trees[1]
                runs.setdefault((case, side), []).append(_run(tree, case, "post"))
        print(f"round {r + 1} done, load average {os.getloadavg()[0]:.1f}", flush=True)
    print(f"{'model':<16} {'derive s':>8} {'+json s':>8} {'POST s before/after':>20} {'POST/d before/after':>20} "
          f"{'CPU s (server+workers) before/after':>36} {'printing CPU s after':>20}")
    for case in cases:
        d = statistics.median(x["derive_s"] for x in runs[(case, "derive")])
        j = statistics.median(x["json_s"] for x in runs[(case, "derive")])
        post = {s: statistics.median(x["post_s"] for x in runs[(case, s)]) for s in ("before", "after")}
        cpu = {s: (statistics.median(x["server_cpu_s"] for x in runs[(case, s)]),
                   statistics.median(x["worker_cpu_s"] for x in runs[(case, s)])) for s in ("before", "after")}
        print(f"{case:<16} {d:8.3f} {j:8.3f} {post['before']:9.3f} / {post['after']:<8.3f} "
              f"{post['before'] / d:9.2f} / {post['after'] / d:<8.2f} "
              f"{cpu['before'][0]:.3f} + {cpu['before'][1]:.3f} / {cpu['after'][0]:.3f} + {cpu['after'][1]:.3f} "
              f"{statistics.median(x.get('fork_cpu_s', 0.0) for x in runs[(case, 'after')]):20.2f}")
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
