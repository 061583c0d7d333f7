"""A lesson page against a static page of the same text: how long until each is ready to read.

Starts the app (this script with ``--serve``: ``create_app()`` under uvicorn on 127.0.0.1 in a
subprocess, plus the bench-only routes ``/bench/static/{slug}`` and ``/bench/static.js``) and warms it: every model a
lesson derives is posted to ``/api/derive`` once. Then, for each lesson measured, ``--runs``
times each in a fresh headless Chromium context (an empty cache, the system's chromium):

* live: ``/lessons/{slug}``, ready when ``lesson.js`` has run (``html[data-ready]``), no live
  derivation still says it is deriving (every open derivation's answer arrived and shown) and
  no formula on the first screen is left as TeX (the page typesets the rest, and starts its
  plots' simulations, as they come near the screen: ``web/js/typeset.js``);
* static: ``/bench/static/{slug}``, the same rendered page with the live blocks left empty (and
  no early derive requests: ``early_derivations.js`` and its list removed) and
  the page's module (the bundle of ``lesson.js``'s graph the app serves, or with ``--unbundled``
  ``lesson.js`` and the ``modulepreload`` links of its modules) replaced by a module that only typesets the text with the app's KaTeX
  (``web/js/math.js``): the same text, CSS, KaTeX and fonts, served by the same app; ready
  when that module has run and (the same test as live) no formula on the first screen is TeX.

Ready times are ``performance.now()`` (from navigation start) once the frame in which the
condition first holds (checked at each animation frame) has been laid out and painted: the same
criterion, and the same frame work, on both pages (``AFTER_FRAME``).
Prints, per lesson, the medians and their ratio live / static (target: at most 1.0). The lessons
measured are the four heaviest by default: the most bytes to fetch and typeset (the page's HTML
as the twin has it, its formulas as TeX, plus the derive answers of its open derivations).

    PYTHONPATH=server .venv/bin/python bench/page.py --runs 7
    PYTHONPATH=server .venv/bin/python bench/page.py --lessons euler-lagrange acrobot
    PYTHONPATH=server .venv/bin/python bench/page.py --unbundled   # the 15 modules, bundle_modules off

The live page is what the app serves: by default ``lesson.js``'s module graph as one bundled
module (``api/module_bundle.py``); ``--unbundled`` serves it with the setting ``bundle_modules``
off (``lesson.js``, its 14 modules and their ``modulepreload`` links). Each row also gives the
live page's requests and kB transferred until it was ready (Resource Timing: the page itself,
its assets and its derive answers, gzipped as sent), medians over the runs.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import socket
import statistics
import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "server"))

ARGS = ["--no-sandbox", "--disable-background-networking", "--disable-gpu", "--disable-quic",
        "--no-first-run", "--disable-component-update", "--disable-sync"]
STATIC_JS = ('import { renderMath } from "./math.js";\n'
             'renderMath(document.querySelector("article.lesson"));\n'
             'document.documentElement.dataset.ready = "1";\n')
FIRST_SCREEN_TYPESET = """(() => ![...document.querySelectorAll('.tex-later, .math:not([data-rendered])')].some((e) => {
    const r = e.getBoundingClientRect();
    return (r.width || r.height) && r.bottom > 0 && r.top < innerHeight;
  }))()"""
#: When the page's own condition first holds (checked at each animation frame), the time is taken
#: after that frame: a message posted from the frame's callback is handled once the frame's style,
#: layout and paint are done, on both pages alike. (Timed in the callback itself, a condition that
#: needs no layout, as the twin's once no formula is left as TeX, was timed before its page was
#: laid out, the live page's after: it finds formulas left for later and measures them.)
AFTER_FRAME = """() => {
  if (window.__readyAt === undefined && window.__frameAt === undefined && (CONDITION)) {
    window.__frameAt = performance.now();
    const channel = new MessageChannel();
    channel.port1.onmessage = () => { window.__readyAt = performance.now(); };
    channel.port2.postMessage(0);
  }
  return window.__readyAt !== undefined;
}"""
LIVE_READY = AFTER_FRAME.replace("CONDITION", """document.documentElement.dataset.ready &&
    !document.querySelector('.live-derive .status[data-kind="info"]:not([hidden])') && FIRST_SCREEN""")
STATIC_READY = AFTER_FRAME.replace("CONDITION", "document.documentElement.dataset.ready && FIRST_SCREEN")
LIVE_READY, STATIC_READY = (c.replace("FIRST_SCREEN", FIRST_SCREEN_TYPESET) for c in (LIVE_READY, STATIC_READY))


def serve(port: int, bundled: bool) -> None:
    """The app with the static twin of each lesson page (``--serve``; runs until killed); with
    ``bundled`` (the app's default), the lesson pages load ``lesson.js``'s whole module graph as
    one bundled module, else 15 modules and their preload links (``bundle_modules`` off)."""
    import uvicorn
    from fastapi.responses import HTMLResponse, Response

    from lagrangelab.api.app import create_app
    from lagrangelab.api.assets import bundle_url, versioned
    from lagrangelab.api.routes.pages import _lesson_html
    from lagrangelab.app.config import Settings

    app = create_app(Settings.from_env(bundle_modules=bundled))

    live = bundle_url("", "lesson.js") if bundled else versioned("", "js/lesson.js", folder=True)
    script = STATIC_JS.replace("./math.js", versioned("", "js/math.js", folder=True))

    @app.get("/bench/static.js")
    def static_twin_js() -> Response:
        return Response(script, media_type="text/javascript")

    @app.get("/bench/static/{slug:path}", response_class=HTMLResponse)
    def static_twin(slug: str) -> HTMLResponse:
        page = _lesson_html(app.state.lessons.library(), "", slug, bundled=bundled)
        page = re.sub(r'<link rel="modulepreload"[^>]*>\n?', "", page)  # the live page's modules
        page = re.sub(r'<script type="application/json" id="lesson-derivations">.*?</script>\n?', "", page)
        page = re.sub(r'<script async fetchpriority="high" src="[^"]*early_derivations\.js"></script>\n?', "", page)
        return HTMLResponse(page.replace(live, "/bench/static.js"))

    uvicorn.run(app, host="127.0.0.1", port=port, log_level="warning")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def get(url: str) -> bytes:
    with urllib.request.urlopen(url, timeout=300) as r:
        return r.read()


def post(url: str, body: Any) -> bytes:
    req = urllib.request.Request(url, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=600) as r:
        return r.read()


def start(port: int, bundled: bool) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "server")}
    proc = subprocess.Popen([sys.executable, __file__, "--serve", str(port)] + ["--unbundled"] * (not bundled), env=env)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            get(f"http://127.0.0.1:{port}/api/health")
            return proc
        except OSError:
            time.sleep(0.2)
    proc.kill()
    raise SystemExit("the app did not start")


def warm(base: str) -> dict[str, int]:
    """Post every open derive model of every lesson once; the bytes each lesson fetches and typesets."""
    weight: dict[str, int] = {}
    for item in json.loads(get(base + "/api/lessons")):
        lesson = json.loads(get(f"{base}/api/lessons/{item['slug']}"))
        models = {json.dumps(b["model"], sort_keys=True): b["model"] for b in lesson["blocks"]
                  if b["kind"] == "derive" and b.get("model") and not b.get("error")}
        sizes = {key: len(post(base + "/api/derive", {"model": m})) for key, m in models.items()}
        open_keys = {json.dumps(b["model"], sort_keys=True) for b in lesson["blocks"]
                     if b["kind"] == "derive" and b.get("model") and not b.get("gate") and not b.get("error")}
        if open_keys:
            # the text's bytes as the twin has them (the live page's formulas come typeset from the
            # server: its HTML is 3-10x the text's, which would change which lessons are heaviest)
            weight[item["slug"]] = len(get(f"{base}/bench/static/{item['slug']}")) + sum(sizes[k] for k in open_keys)
    return weight


#: the ready time, and the requests and bytes transferred until then (the page, its resources)
TAKEN = """() => {
  const nav = performance.getEntriesByType("navigation")[0];
  const got = performance.getEntriesByType("resource").filter((e) => e.startTime <= window.__readyAt);
  return [window.__readyAt, got.length + 1, got.reduce((sum, e) => sum + e.transferSize, nav.transferSize)];
}"""


def ready_ms(browser: Any, url: str, condition: str) -> tuple[float, int, int]:
    """Milliseconds from navigation until ready, and the requests and bytes until then."""
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    try:
        page = context.new_page()
        page.goto(url, wait_until="commit", timeout=120_000)
        page.wait_for_function(condition, polling="raf", timeout=120_000)
        ms, requests, size = page.evaluate(TAKEN)
        return float(ms), int(requests), int(size)
    finally:
        context.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=5, help="fresh browser contexts per page (median)")
    parser.add_argument("--lessons", nargs="*", help="slugs (default: the four heaviest)")
    parser.add_argument("--unbundled", action="store_true",
                        help="the live page loads lesson.js and its 14 modules (the setting bundle_modules off)")
    parser.add_argument("--serve", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        serve(args.serve, not args.unbundled)
        return 0
    from playwright.sync_api import sync_playwright

    port = free_port()
    base = f"http://127.0.0.1:{port}"
    proc = start(port, not args.unbundled)
    try:
        weight = warm(base)
        slugs = args.lessons or sorted(weight, key=weight.get, reverse=True)[:4]
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=shutil.which("chromium"), args=ARGS)
            ready_ms(browser, f"{base}/lessons/{slugs[0]}", LIVE_READY)  # the browser's own first start
            print("| lesson | kB to fetch and typeset | live ms | static ms | live / static "
                  "| live requests | live kB sent | static requests | static kB sent |")
            print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
            ratios = []
            for slug in slugs:
                live, static = [], []
                for _ in range(args.runs):  # interleaved: a load change hits both alike
                    live.append(ready_ms(browser, f"{base}/lessons/{slug}", LIVE_READY))
                    static.append(ready_ms(browser, f"{base}/bench/static/{slug}", STATIC_READY))
                (lm, ln, lb), (sm, sn, sb) = ([statistics.median(r[i] for r in runs) for i in range(3)]
                                              for runs in (live, static))
                ratios.append(lm / sm)
                print(f"| {slug} | {weight.get(slug, 0) / 1000:.0f} | {lm:.0f} | {sm:.0f} | {lm / sm:.2f} "
                      f"| {ln:.0f} | {lb / 1000:.0f} | {sn:.0f} | {sb / 1000:.0f} |", flush=True)
            browser.close()
        print(f"median ratio {statistics.median(ratios):.2f}, worst {max(ratios):.2f} (target ≤ 1.0)")
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
