"""Benchmark part of ``bench/derive.py``: your own URDF files over HTTP, cold (issue 23).

``bench/derive.py --urdf PATH...`` measures each file as a user meets it, with numeric
parameters, each measurement on a new server (``derive._Server``: uvicorn on 127.0.0.1, a fresh
data directory, the app's default worker processes, the derivation limit ``--max-seconds``; 30 is
the default server's):

* ``POST /api/models/import``: the coordinates and the warnings (each printed in full);
* ``POST /api/derive`` with ``"detail": "outline"`` (large entries deferred), seconds and the
  answer's size, then on the same server the first ``POST /api/simulate`` of the model just
  derived: 10 s at 1 kHz with RK4 from rest at q = 0 (``--t-final``), seconds (the integration's
  own limit, 30 s, stays the default);
* on another new server, the full ``POST /api/derive``, seconds and size.

A refusal prints its status and error code in place of the seconds. Nothing is cached between
the measurements; the load average is printed with the table (the figures move with it).

    PYTHONPATH=server .venv/bin/python bench/derive.py --urdf my_arm.urdf other_arm.urdf [--max-seconds 300]
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from mechanics_discs import load_average


def _error(r: Any, seconds: float) -> str:
    try:
        error = r.json()["detail"]["error"]
    except (ValueError, KeyError, TypeError):
        error = r.text[:80]
    return f"{r.status_code} {error} after {seconds:.1f} s"


class _NoAnswer:
    """What a request that got no answer within the client's timeout prints."""

    status_code = 0
    content = b""
    text = "no answer"

    def json(self) -> Any:
        return {"detail": {"error": "no answer (client timeout)"}}


def _timed_post(client: Any, url: str, body: dict[str, Any]) -> tuple[float, Any]:
    import httpx

    t0 = time.perf_counter()
    try:
        r = client.post(url, json=body)
    except httpx.TimeoutException:
        r = _NoAnswer()
    return time.perf_counter() - t0, r


def _figure(seconds: float, r: Any) -> str:
    return f"{seconds:.1f} ({len(r.content) / 1e6:.1f} MB)" if r.status_code == 200 else _error(r, seconds)


def outline_and_simulate(server: Any, text: str, max_seconds: float, t_final: float) -> dict[str, Any]:
    """Import, the outline's derivation and the first simulation on one new server."""
    import httpx

    with server(max_seconds) as base, httpx.Client(base_url=base, timeout=max_seconds + 120) as client:
        t_import, r = _timed_post(client, "/api/models/import", {"source": text, "parameters": "numeric"})
        if r.status_code != 200:
            return {"import": _error(r, t_import)}
        body = r.json()
        model, n = body["model"], len(body["model"]["coordinates"])
        row: dict[str, Any] = {"import": f"{t_import:.1f}", "n": n, "warnings": body.get("warnings", [])}
        seconds, r = _timed_post(client, "/api/derive", {"model": model, "detail": "outline"})
        row["outline"] = _figure(seconds, r)
        if r.status_code != 200:
            return row
        seconds, r = _timed_post(client, "/api/simulate", {
            "model": model, "q0": [0.0] * n, "qdot0": [0.0] * n, "t_final": t_final, "dt": 1e-3,
            "integrator": "rk4", "samples": 101})
        row["simulate"] = f"{seconds:.1f}" if r.status_code == 200 else _error(r, seconds)
        return row


def full(server: Any, text: str, max_seconds: float) -> str:
    """Import and the full derivation on a new server."""
    import httpx

    with server(max_seconds) as base, httpx.Client(base_url=base, timeout=max_seconds + 120) as client:
        t_import, r = _timed_post(client, "/api/models/import", {"source": text, "parameters": "numeric"})
        if r.status_code != 200:
            return _error(r, t_import)
        seconds, r = _timed_post(client, "/api/derive", {"model": r.json()["model"]})
        return _figure(seconds, r)


def bench_urdf_files(server: Any, paths: list[str], max_seconds: float, t_final: float = 10.0) -> None:
    """Print one row per file and its import warnings under it."""
    print(f"\n== URDF files over HTTP, cold (load average {load_average()}; derivation limit {max_seconds:g} s; "
          f"simulate {t_final:g} s at 1 kHz, RK4)")
    print(f"{'file':<40} {'n':>2} {'import s':>8} {'warnings':>8}  {'outline s (answer)':<22} {'simulate s':<12} full s (answer)")
    for path in paths:
        text = Path(path).read_text()
        row = outline_and_simulate(server, text, max_seconds, t_final)
        name = Path(path).name
        if "n" not in row:
            print(f"{name:<40} import refused: {row['import']}", flush=True)
            continue
        whole = full(server, text, max_seconds)
        print(f"{name:<40} {row['n']:>2} {row['import']:>8} {len(row['warnings']):>8}  {row['outline']:<22} "
              f"{row.get('simulate', '-'):<12} {whole}", flush=True)
        for warning in row["warnings"]:
            print(f"    warning: {warning}")
