"""Benchmark: the full answer's estimated size (``core/output/answer_size.py``) against its
printed size, and what each costs, in process.

For each model: derive (all steps), estimate the full answer (CPU s, a fresh estimator), print
it (CPU s, fresh printers: ``derivation_text``) and compare. The estimate is what the server
checks against ``--max-answer-mb`` before printing; it must be a safe bound or close, and cheap
against the derivation.

    .venv/bin/python bench/answer_size.py [--urdf PATH ...] [--no-print LABEL ...] [--quick]

``--no-print LABEL``: estimate only (the Panda's printing takes 80 s of CPU and GBs).

``--http PATH...``: each URDF over HTTP on a new default server (the 30 s derivation limit or
``--max-seconds``, the default ``--max-answer-mb``): import, the full ``POST /api/derive`` (its wall seconds, and its
refusal's message when refused), then on the same server the outline (from the cached derivation).
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "server"), str(ROOT / "tests")]

from lagrangelab.core.model.builtin import builtin_data, planar_arm  # noqa: E402
from lagrangelab.core.model.model import load_model  # noqa: E402
from lagrangelab.core.model.urdf import import_urdf  # noqa: E402
from lagrangelab.core.output.answer_size import AnswerSize  # noqa: E402
from lagrangelab.core.output.serialize import Printers, derivation_text  # noqa: E402
from lagrangelab.core.symbolic.derivation import collector_paused, derive_equations  # noqa: E402
from urdf_random import random_chain  # noqa: E402


def models(urdfs: list[str], quick: bool) -> list[tuple[str, dict]]:
    out = [(f"planar n = {n}", planar_arm(n)) for n in range(2, 7)]
    out.append(("six_axis_arm", builtin_data("six_axis_arm")))
    if not quick:
        out.append(("random_chain(0, 6)", import_urdf(random_chain(0, 6), parameters="numeric")[0]))
    for path in urdfs:
        out.append((Path(path).stem, import_urdf(Path(path).read_text(), parameters="numeric")[0]))
    return out


def over_http(path: str, max_seconds: float = 30.0) -> None:
    """Import ``path``, ask for its full answer and then its outline on one new default server
    (its derivation limit ``max_seconds``)."""
    import httpx
    from derive import _Server  # (bench/derive.py: uvicorn on 127.0.0.1, a fresh data dir)

    server = _Server(max_seconds)
    with server as base, httpx.Client(base_url=base, timeout=900) as client:
        r = client.post("/api/models/import", json={"source": Path(path).read_text(), "parameters": "numeric"})
        r.raise_for_status()
        model = r.json()["model"]
        pool = server.server.config.app.state.worker_pool
        for detail in ("full", "outline"):
            c0, t0 = _cpu(pool.pids), time.perf_counter()
            r = client.post("/api/derive", json={"model": model, "detail": detail})
            seconds, c1 = time.perf_counter() - t0, _cpu(pool.pids)
            what = f"{len(r.content) / 1e6:.1f} MB" if r.status_code == 200 else f"{r.status_code} {r.json()['detail']}"
            print(f"{Path(path).stem} {detail}: {seconds:.1f} s wall, CPU s in the workers {c1[0] - c0[0]:.1f} and their "
                  f"forks {c1[1] - c0[1]:.1f}, {what}", flush=True)


def _cpu(pids: list[int]) -> tuple[float, float]:
    """CPU seconds of the processes ``pids`` and of their reaped children, the forks that print
    ahead (Linux: /proc/<pid>/stat)."""
    import os

    own = children = 0
    for pid in pids:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        own += int(fields[11]) + int(fields[12])  # (utime, stime)
        children += int(fields[13]) + int(fields[14])  # (cutime, cstime)
    tick = os.sysconf("SC_CLK_TCK")
    return own / tick, children / tick


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--urdf", nargs="*", default=[])
    parser.add_argument("--no-print", nargs="*", default=[])
    parser.add_argument("--quick", action="store_true", help="no random_chain(0, 6)")
    parser.add_argument("--http", nargs="*", default=[], help="URDF files to ask a default server for (only these)")
    parser.add_argument("--max-seconds", type=float, default=30.0, help="the HTTP server's derivation limit")
    args = parser.parse_args()
    load = " ".join(Path("/proc/loadavg").read_text().split()[:3])
    print(f"load average {load}")
    if args.http:
        for path in args.http:
            over_http(path, args.max_seconds)
        return
    print(f"{'model':<22} {'derive cpu s':>12} {'estimate cpu s':>14} {'estimate MB':>11} {'print cpu s':>11} {'answer MB':>9} {'est / real':>10}")
    for label, data in models(args.urdf, args.quick):
        model = load_model(data)
        with collector_paused():
            c0 = time.process_time()
            d = derive_equations(model)
            c1 = time.process_time()
            est = AnswerSize(model).answer_bytes(d)
            c2 = time.process_time()
            if label in args.no_print:
                real, c3 = None, c2
            else:
                real = len(derivation_text(d, Printers.for_model(model)))
                c3 = time.process_time()
        ratio = f"{est / real:10.3f}" if real else f"{'-':>10}"
        print(f"{label:<22} {c1 - c0:12.2f} {c2 - c1:14.2f} {est / 1e6:11.2f} {c3 - c2 if real else float('nan'):11.2f} "
              f"{real / 1e6 if real else float('nan'):9.2f} {ratio}", flush=True)
        del d
        gc.collect()


if __name__ == "__main__":
    main()
