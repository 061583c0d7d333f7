"""Benchmark: a derivation over HTTP, cold, against the same derivation in process.

For planar n-link arms (``planar_arm(n)``, n = 2..6, as ``bench/derive.py`` builds them) and the
built-in URDF robots (``double_pendulum``, ``pan_tilt``, ``elbow_arm``, ``six_axis_arm``), in one run:

* in process (a fresh ``spawn`` process, a warm-up on a one-joint arm, sympy's cache cleared:
  ``bench/derive.py``'s protocol): ``load s``, the model read and validated (``load_model``, as
  the server's ``ModelService.load`` does once per posted model); ``derive s``,
  ``derive_equations`` alone, the figure every ratio ``/d`` divides by (the issue's target is
  against the derivation alone); then, in the same process, ``+outline s`` (a fresh
  ``Display``'s outline) and ``+json s``, the full answer printed with its own printers
  (``derivation_json`` and its compact JSON text: what a worker prints after the derivation,
  or, with print-ahead, beside it). ``POST/work`` is the cold POST over ``load + derive +
  json``, the same work in one process on one core: what HTTP, the worker pool, pickling and
  gzip add (below 1 only where printing overlaps the derivation on a second core);
* cold ``POST /api/derive`` on a new server each time (``lagrangelab serve`` in a process of
  its own on 127.0.0.1, the app's default worker pool; the client accepts zstd and gzip), once the server has done its start-up warming
  (``GET /api/health`` says ``"warm": true``: what a class or a script meets once the server is
  up), of a copy of the model under a new title (a new content key: nothing derived before):
  seconds, the answer's size raw and as sent, and the ratio to the in-process derivation
  (``POST/d``); ``POST/wk``, the POST over the derivation's own ``seconds`` in the answer (the
  worker's derivation, timed inside the same request: what HTTP, validation, pickling and the
  printing left after the derivation add, free of the box's drift between minutes); and
  ``POST@start``, another renamed copy posted as soon as the server answers ``/api/health``,
  while it still derives the built-ins and lesson models at start-up;
* cold ``POST /api/derive?stream=true`` (what the workbench uses), on another new server once
  warm, of a renamed copy: when
  the first step arrives, the last step, and the ``done`` event, each from the request's start;
* the same ``POST /api/derive`` again, cached (median of 20);
* cold ``POST /api/derive`` with ``"detail": "outline"`` (large expressions deferred), on another
  new server once warm, of a renamed copy: seconds, size raw, ratio to the in-process derivation; in process, ``+outline``:
  what the outline costs to make (a fresh ``Display``, before the full answer is made);
* the workbench (headless Chromium, the system's chromium) on another new server once warm: a
  renamed copy of the model put
  in its JSON editor, the Derive button scrolled to the middle of the screen and pressed; when
  the first step is on the page, when the last is (the "Derived in" message) and when the frame
  that draws it is done (``wb drawn``), timed in the page from the click.

    PYTHONPATH=server .venv/bin/python bench/derive_http.py [--max-n 6] [--repeat 1] [--only six] [--no-browser] [--no-stream]

Each ``--repeat`` round measures every figure of a model once, the in-process derivation first,
and each ratio is the median over the rounds of that round's HTTP figure over that round's
in-process derivation (the worst model's rounds are printed in the summary): on this box the
speed drifts between minutes by more than the targets' margin.

Ratios are HTTP / in process: the issue's target is at most 1.2 for the cold POST and for the
stream's last step, and the first step in under 0.5 s.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing as mp
import os
import re
import statistics
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "server"), str(ROOT / "bench")]

URDF_ROBOTS = ["double_pendulum", "pan_tilt", "elbow_arm", "six_axis_arm"]


def _model(case: str) -> Any:
    """What the request posts as ``model``: a built-in id, or a planar arm's data."""
    from lagrangelab.core import planar_arm

    return planar_arm(int(case[len("planar_"):])) if case.startswith("planar_") else case


def _in_process(case: str, out: Any) -> None:
    import sympy as sp
    from sympy.core.cache import clear_cache

    from lagrangelab.core import derive_equations, load_model, planar_arm
    from lagrangelab.core.model.builtin import builtin_data
    from lagrangelab.core.output.outline import Display
    from lagrangelab.core.output.serialize import derivation_json

    derive_equations(load_model(planar_arm(1)))
    clear_cache()
    spec = _model(case)
    t0 = time.perf_counter()
    model = load_model(builtin_data(spec) if isinstance(spec, str) else spec)
    load_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    d = derive_equations(model)
    derive_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    outline = Display.of(d).text("outline")
    outline_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    text = json.dumps(derivation_json(d), separators=(",", ":"), allow_nan=False).encode()
    json_s = time.perf_counter() - t0
    out.put({"derive_s": derive_s, "json_s": json_s, "load_s": load_s, "bytes": len(text), "outline_s": outline_s,
             "outline_bytes": len(outline), "sympy": sp.__version__})


def in_process(case: str) -> dict[str, float]:
    ctx = mp.get_context("spawn")
    out = ctx.Queue()
    proc = ctx.Process(target=_in_process, args=(case, out))
    proc.start()
    result = out.get(timeout=900)
    proc.join()
    return result


class _Server:
    """``lagrangelab serve`` in a process of its own (as a user's server runs: a client in the
    same process would share its GIL; ``bench/load.py``'s ``start_server``), on 127.0.0.1 and a
    free port, with a fresh data dir; its URL once ``GET /api/health`` answers."""

    def __init__(self, derive_timeout_s: float) -> None:
        import socket
        import tempfile

        from load import start_server

        self._tmp = tempfile.mkdtemp(prefix="lagrangelab-bench-")
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self.proc = start_server(self.port, Path(self._tmp) / "server.log",
                                 ["--data-dir", self._tmp, "--derive-timeout", str(derive_timeout_s),
                                  "--log-level", "warning", "--no-log-requests"],
                                 env={"PYTHONPATH": str(ROOT / "server")})

    def __enter__(self) -> str:
        import httpx

        base = f"http://127.0.0.1:{self.port}"
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the server exited with {self.proc.returncode}")
            with contextlib.suppress(httpx.HTTPError):
                if httpx.get(f"{base}/api/health", timeout=5).status_code == 200:
                    return base
            time.sleep(0.05)
        raise RuntimeError("the server did not start")

    def __exit__(self, *exc: object) -> None:
        from load import stop_server

        stop_server(self.proc, self._tmp)


def _renamed(client: Any, case: str, tag: str) -> dict[str, Any]:
    """The model's data under a new title (a new content key: derived cold), a built-in's as
    ``GET /api/models/<id>`` gives it."""
    spec = _model(case)
    data = client.get(f"/api/models/{spec}").raise_for_status().json() if isinstance(spec, str) else dict(spec)
    return data | {"title": f"{data.get('title', case)} ({tag})"}


def _warmed(client: Any) -> None:
    """Wait until the server has derived what it derives at start-up (``"warm": true``)."""
    while not client.get("/api/health").json().get("warm"):
        time.sleep(0.1)
    time.sleep(1.0)  # (its garbage collected and frozen: the last thing the warming does)


def _post_s(client: Any, model: Any, detail: str) -> tuple[float, Any]:
    t0 = time.perf_counter()
    r = client.post("/api/derive", json={"model": model, "detail": detail})
    seconds = time.perf_counter() - t0
    r.raise_for_status()
    return seconds, r


def cold_post(case: str, detail: str = "full") -> dict[str, float]:
    import httpx

    with _Server(300.0) as base, httpx.Client(base_url=base, timeout=900) as client:
        at_start, _ = _post_s(client, _renamed(client, case, "at start"), detail)
        _warmed(client)
        model = _renamed(client, case, "cold")
        seconds, r = _post_s(client, model, detail)
        worker_s = r.json().get("seconds", float("nan"))
        cached = [_post_s(client, model, detail)[0] for _ in range(20)]
        return {"post_s": seconds, "start_s": at_start, "raw": len(r.content), "sent": r.num_bytes_downloaded,
                "cached_s": statistics.median(cached), "worker_s": worker_s}


def cold_stream(case: str) -> dict[str, float]:
    import httpx

    with _Server(300.0) as base, httpx.Client(base_url=base, timeout=900) as client:
        _warmed(client)
        model = _renamed(client, case, "streamed")
        t0 = time.perf_counter()
        first = last = done = None
        steps = 0
        with client.stream("POST", "/api/derive", params={"stream": "true"}, json={"model": model}) as r:
            r.raise_for_status()
            for line in r.iter_lines():
                if line == "event: step":
                    steps += 1
                    last = time.perf_counter() - t0
                    first = last if first is None else first
                elif line == "event: done":
                    done = time.perf_counter() - t0
                elif line == "event: error":
                    raise RuntimeError(f"{case}: the stream ended with an error")
        return {"first_s": first, "last_s": last, "done_s": done, "steps": steps}


#: times the workbench's derive in the page, from the click: to the first step, to the last (the
#: "Derived in" message, set as the last step's ``done`` arrives) and to the frame that draws it
#: (the next animation frame's callback, then a task after that frame). The Derive button is
#: scrolled to the middle of the screen first, as a person clicking it has it, so the steps
#: arrive on the screen (and the page typesets what is on it).
_WORKBENCH_JS = """() => new Promise((resolve) => {
  const box = document.getElementById("derivation"), msg = document.getElementById("run-message");
  let first = null, t0 = 0;
  const seen = () => {
    if (first === null && box.querySelector(".step")) first = performance.now() - t0;
    if (msg.dataset.kind === "ok" || msg.dataset.kind === "error") {
      obs.disconnect();
      const last = performance.now() - t0;
      requestAnimationFrame(() => {
        const channel = new MessageChannel();
        channel.port1.onmessage = () => resolve({first, last, drawn: performance.now() - t0, kind: msg.dataset.kind,
                                                 text: msg.textContent});
        channel.port2.postMessage(0);
      });
    }
  };
  const obs = new MutationObserver(seen);
  obs.observe(box, {childList: true});
  obs.observe(msg, {attributes: true, childList: true, characterData: true});
  const button = document.getElementById("derive");
  button.scrollIntoView({block: "center"});
  requestAnimationFrame(() => setTimeout(() => {
    t0 = performance.now();
    button.click();
  }, 0));
})"""


def workbench(case: str, browser: Any) -> dict[str, float]:
    import httpx

    with _Server(300.0) as base, httpx.Client(base_url=base, timeout=900) as client:
        _warmed(client)
        data = _renamed(client, case, "workbench")
        context = browser.new_context(viewport={"width": 1280, "height": 900})
        try:
            page = context.new_page()
            page.set_default_timeout(600_000)
            page.goto(f"{base}/workbench", wait_until="load")
            page.wait_for_selector("html[data-ready]", state="attached")
            from playwright.sync_api import expect

            expect(page.locator("#model-form")).not_to_have_attribute("aria-busy", "true", timeout=120_000)
            page.fill("#json", json.dumps(data))
            expect(page.locator("#coordinates")).to_have_value(re.compile(re.escape(data["coordinates"][0])), timeout=60_000)
            out = page.evaluate(_WORKBENCH_JS)
        finally:
            context.close()
    if out["kind"] != "ok":
        raise RuntimeError(f"{case}: the workbench said {out['text']}")
    return {"wb_first_s": out["first"] / 1000, "wb_last_s": out["last"] / 1000, "wb_drawn_s": out["drawn"] / 1000}


def _median(runs: list[dict[str, Any]], key: str) -> float:
    return statistics.median(r[key] for r in runs)


class _RoundRatios:
    """Ratios to the in-process derivation taken round by round: each round's HTTP figure over
    the derivation measured in process in the same round, minutes apart at most. This box's
    speed drifts by up to 40 % between minutes (the six-axis arm derived in 0.91 s in a fresh
    process and, six fresh processes later, in 0.51 s, with the same hash seed), more than the targets'
    margin, so a median of HTTP figures over a median of in-process ones from other minutes
    measured the drift as much as the server."""

    def __init__(self, local: list[dict[str, Any]]) -> None:
        self.derive_s = [r["derive_s"] for r in local]

    def _each(self, runs: list[dict[str, Any]], key: str) -> list[float]:
        return [r[key] / d for r, d in zip(runs, self.derive_s)]

    def of(self, runs: list[dict[str, Any]], key: str) -> float:
        return statistics.median(self._each(runs, key))

    def spread(self, runs: list[dict[str, Any]], key: str) -> str:
        each = self._each(runs, key)
        return f"{min(each):.2f}-{max(each):.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-n", type=int, default=6, help="largest planar arm")
    parser.add_argument("--repeat", type=int, default=1, help="runs per case (medians are printed)")
    parser.add_argument("--only", default="", help="only the cases whose name contains this")
    parser.add_argument("--no-browser", action="store_true", help="skip the workbench in Chromium")
    parser.add_argument("--no-stream", action="store_true", help="skip the streamed derive (and the workbench)")
    args = parser.parse_args()
    import subprocess

    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    load = os.getloadavg()
    print(f"commit {commit or '?'}, {mp.cpu_count()} cores, load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")
    cases = [f"planar_{n}" for n in range(2, args.max_n + 1)] + URDF_ROBOTS
    cases = [c for c in cases if args.only in c]
    print(f"{'model':<16} {'load s':>7} {'derive s':>8} {'+json s':>8} {'POST s':>8} {'POST/d':>7} {'POST/wk':>7} {'POST/work':>9} "
          f"{'POST@start s':>12} "
          f"{'raw kB':>8} {'sent kB':>8} "
          f"{'cached ms':>9} {'1st step s':>10} {'last s':>7} {'last/d':>7} {'done s':>7} {'wb 1st s':>8} {'wb last s':>9} "
          f"{'wb/d':>6} {'wb drawn s':>10} {'+outline s':>10} {'outline POST s':>14} {'outl/d':>6} {'outline kB':>10}")
    ratios = []
    with contextlib.ExitStack() as stack:
        browser = None if args.no_browser else _browser(stack)
        for case in cases:
            local, post, outline, stream, bench = [], [], [], [], []
            for _ in range(args.repeat):  # (each round's HTTP figures against its own in-process one)
                local.append(in_process(case))
                post.append(cold_post(case))
                outline.append(cold_post(case, "outline"))
                if not args.no_stream:
                    stream.append(cold_stream(case))
                    if browser:
                        bench.append(workbench(case, browser))
            d = _median(local, "derive_s")
            p = _median(post, "post_s")
            last = _median(stream, "last_s") if stream else float("nan")
            o = _median(outline, "post_s")
            per = _RoundRatios(local)
            wb = (f"{_median(bench, 'wb_first_s'):8.2f} {_median(bench, 'wb_last_s'):9.2f} "
                  f"{per.of(bench, 'wb_last_s'):6.2f} {_median(bench, 'wb_drawn_s'):10.2f}") if bench \
                else f"{'-':>8} {'-':>9} {'-':>6} {'-':>10}"
            ratios.append((case, per.of(post, "post_s"), per.of(stream, "last_s") if stream else float("nan"),
                           per.of(bench, "wb_last_s") if bench else None, per.of(outline, "post_s"),
                           per.of(post, "start_s"), per.spread(post, "post_s")))
            streamed = (f"{_median(stream, 'first_s'):10.2f} {last:7.2f} {per.of(stream, 'last_s'):7.2f} "
                        f"{_median(stream, 'done_s'):7.2f}" if stream else f"{'-':>10} {'-':>7} {'-':>7} {'-':>7}")
            work = statistics.median(r["load_s"] + r["derive_s"] + r["json_s"] for r in local)
            in_worker = statistics.median(r["post_s"] / r["worker_s"] for r in post)
            print(f"{case:<16} {_median(local, 'load_s'):7.3f} {d:8.2f} {_median(local, 'json_s'):8.2f} {p:8.2f} "
                  f"{per.of(post, 'post_s'):7.2f} {in_worker:7.2f} "
                  f"{p / work:9.2f} {_median(post, 'start_s'):12.2f} "
                  f"{_median(post, 'raw') / 1000:8.0f} {_median(post, 'sent') / 1000:8.0f} "
                  f"{_median(post, 'cached_s') * 1000:9.1f} {streamed} {wb} "
                  f"{_median(local, 'outline_s'):10.2f} {o:14.2f} {per.of(outline, 'post_s'):6.2f} "
                  f"{_median(outline, 'raw') / 1000:10.0f}", flush=True)
    worst = max(ratios, key=lambda r: r[1])
    print(f"\nPOST / in process: median {statistics.median(r[1] for r in ratios):.2f}, worst {worst[1]:.2f} ({worst[0]}, "
          f"its rounds {worst[6]}); "
          f"stream's last step / in process: median {statistics.median(r[2] for r in ratios):.2f}"
          + (f"; workbench's last step / in process: median {statistics.median(r[3] for r in ratios):.2f}"
             if ratios and ratios[0][3] is not None else "")
          + f"; outline POST / in process: median {statistics.median(r[4] for r in ratios):.2f}, "
          f"worst {max(r[4] for r in ratios):.2f} (target: at most 1.2 each); "
          f"POST@start / in process: median {statistics.median(r[5] for r in ratios):.2f}")
    load = os.getloadavg()
    print(f"load average at the end {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")


def _browser(stack: contextlib.ExitStack) -> Any:
    import shutil

    from playwright.sync_api import sync_playwright

    p = stack.enter_context(sync_playwright())
    browser = p.chromium.launch(executable_path=shutil.which("chromium"),
                                args=["--no-sandbox", "--disable-background-networking", "--enable-unsafe-swiftshader"])
    stack.callback(browser.close)
    return browser


if __name__ == "__main__":
    main()
