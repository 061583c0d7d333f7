"""The pasted published-style arm's flow over HTTP, step by step: server CPU and wall seconds.

What ``tests/browser/test_workbench_published_arm.py`` does, as the workbench's requests: start
``lagrangelab serve`` (default limits) and wait for its start-up warming, then

1. import ``published_arm(0, n)``'s URDF with numeric parameters (``POST /api/models/import``);
2. derive its outline, streamed (``POST /api/derive?stream=true``, ``"detail": "outline"``), and
   the outline again as the test asks for it (cached);
3. open one deferred entry of the mass matrix (``POST /api/derive/part``);
4. simulate it as the page does (5 s, dt 0.01, RK4, 800 samples, q0 = 0.5, q̇0 = 0);
5. create its 3D scene (``POST /api/scenes``) and, with ``--browser``, open the scene page in a
   headless Chromium until its session has drawn a few frames (the scene's own derivation and
   drawing; Chromium's CPU is not counted).

For each step: the CPU seconds (user + system) of the server process and all its descendants
(the derivation workers), measured before and after, and the wall seconds. The CPU is what a
loaded 2-core machine must find for the step within the 30 s limit.

    .venv/bin/python bench/pasted_arm.py                 # the 7-joint arm
    .venv/bin/python bench/pasted_arm.py --joints 6 --browser
"""

from __future__ import annotations

import argparse
import asyncio
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import httpx
import psutil

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT.parent / "tests"))
from load import free_port, start_server, stop_server, wait_ready  # noqa: E402

from urdf_published import published_arm  # noqa: E402


def tree_cpu(pid: int) -> float:
    """CPU seconds of a process and its live descendants (and the children it has waited for)."""
    p = psutil.Process(pid)
    procs = [p, *p.children(recursive=True)]
    total = 0.0
    for proc in procs:
        try:
            t = proc.cpu_times()
        except psutil.NoSuchProcess:
            continue
        total += t.user + t.system + (t.children_user + t.children_system if proc is p else 0.0)
    return total


def first_deferred(outline: dict, prefix: str = "mass_matrix") -> str:
    """The path of the first deferred part of the outline's step ``prefix``."""
    found: list[str] = []

    def walk(x: object) -> None:
        if isinstance(x, dict):
            if isinstance(x.get("deferred"), str) and prefix in x["deferred"]:
                found.append(x["deferred"])
            for v in x.values():
                walk(v)
        elif isinstance(x, list):
            for v in x:
                walk(v)

    walk(outline)
    if not found:
        raise SystemExit(f"no deferred part under {prefix!r} in the outline")
    return found[0]


def stream_outline(c: httpx.Client, model: dict) -> dict:
    done = None
    with c.stream("POST", "/api/derive?stream=true", json={"model": model, "detail": "outline"},
                  headers={"Accept": "text/event-stream"}) as r:
        r.raise_for_status()
        name, data = "message", []
        for line in r.iter_lines():
            if line.startswith("event: "):
                name = line[7:]
            elif line.startswith("data: "):
                data.append(line[6:])
            elif not line and data:
                if name == "error":
                    raise SystemExit(f"derive: {''.join(data)[:300]}")
                if name == "done":
                    done = json.loads("\n".join(data))
                name, data = "message", []
    if done is None:
        raise SystemExit("derive: the stream ended before its done event")
    return done


def scene_in_browser(url: str) -> None:
    from playwright.sync_api import sync_playwright

    args = ["--no-sandbox", "--disable-background-networking", "--enable-unsafe-swiftshader"]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=shutil.which("chromium"), args=args)
        page = browser.new_page(viewport={"width": 640, "height": 420})
        page.goto(url)
        page.get_by_text("Connected").wait_for(timeout=120_000)
        page.get_by_text("joints").first.wait_for(timeout=120_000)
        page.wait_for_timeout(2000)
        browser.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--joints", type=int, default=7)
    ap.add_argument("--browser", action="store_true", help="also open the scene page in headless Chromium")
    ap.add_argument("serve_args", nargs="*", help="flags for `lagrangelab serve` (after --)")
    a = ap.parse_args()
    port = free_port()
    data_dir = tempfile.mkdtemp(prefix="lagrangelab-pasted-")
    proc = start_server(port, Path(data_dir) / "server.log", ["--data-dir", data_dir, *a.serve_args])
    base = f"http://127.0.0.1:{port}"
    rows: list[tuple[str, float, float]] = []
    try:
        asyncio.run(wait_ready(base, timeout_s=120, warm_timeout_s=300))
        time.sleep(1.0)
        with httpx.Client(base_url=base, timeout=300) as c:
            def step(name: str, call):  # type: ignore[no-untyped-def]
                cpu0, t0 = tree_cpu(proc.pid), time.perf_counter()
                out = call()
                rows.append((name, tree_cpu(proc.pid) - cpu0, time.perf_counter() - t0))
                return out

            def post(path: str, body: dict) -> dict:
                r = c.post(path, json=body)
                if r.status_code != 200:
                    raise SystemExit(f"{path}: HTTP {r.status_code} {r.text[:300]}")
                return r.json()

            text = published_arm(0, a.joints)
            model = step("import", lambda: post("/api/models/import", {"format": "urdf", "source": text,
                                                                         "parameters": "numeric", "snap": True}))["model"]
            outline = step("derive (outline, streamed)", lambda: stream_outline(c, model))
            step("derive (outline, cached)", lambda: post("/api/derive", {"model": model, "detail": "outline"}))
            path = first_deferred(outline)
            step(f"part {path}", lambda: post("/api/derive/part", {"model": model, "path": path}))
            n = len(model["coordinates"])
            sim = {"model": model, "q0": [0.5] * n, "qdot0": [0.0] * n, "t_final": 5.0, "dt": 0.01,
                   "integrator": "rk4", "samples": 800}
            out = step("simulate (first)", lambda: post("/api/simulate", sim))
            step("simulate (again)", lambda: post("/api/simulate", sim))
            scene = step("scene (create)", lambda: post("/api/scenes", {"model": model}))
            if a.browser:
                step("scene (page drawn)", lambda: scene_in_browser(base + scene["url"]))
        print(f"published_arm(0, {a.joints}): {len(out['t'])} samples simulated; load average {psutil.getloadavg()[0]:.1f}")
        print(f"{'step':<44} {'server CPU s':>12} {'wall s':>8}")
        for name, cpu, wall in rows:
            print(f"{name:<44} {cpu:>12.2f} {wall:>8.2f}")
        print(f"{'total':<44} {sum(r[1] for r in rows):>12.2f} {sum(r[2] for r in rows):>8.2f}")
    finally:
        stop_server(proc, data_dir)


if __name__ == "__main__":
    main()
