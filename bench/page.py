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
  ``lesson.js`` (and the ``modulepreload`` links of its modules) replaced by a module that only typesets the text with the app's KaTeX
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
    PYTHONPATH=server .venv/bin/python bench/page.py --bundle   # lesson.js's graph as one module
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
    ``bundled``, the lesson pages load ``lesson.js``'s whole module graph as one module (made
    once here by ``bench/module_bundle.py``) instead of 15 modules and their preload links."""
    import uvicorn
    from fastapi.responses import HTMLResponse, Response

    from lagrangelab.api.app import create_app
    from lagrangelab.api.assets import versioned
    from lagrangelab.api.routes import pages as page_routes
    from lagrangelab.api.routes.pages import _lesson_html
    from lagrangelab.app.resources import web_dir

    app = create_app()

    live = versioned("", "js/lesson.js", folder=True)
    script = STATIC_JS.replace("./math.js", live.replace("lesson.js", "math.js"))
    if bundled:
        from module_bundle import bundle

        code, graph_html = bundle(web_dir() / "js", "lesson.js"), page_routes._script_html
        live = "/bench/lesson.bundle.js"
        page_routes._script_html = lambda root, name: (  # type: ignore[assignment]
            f'<script type="module" src="{live}"></script>' if name == "lesson.js" else graph_html(root, name))

        @app.get(live)
        def lesson_bundle() -> Response:
            return Response(code, media_type="text/javascript")

    @app.get("/bench/static.js")
    def static_twin_js() -> Response:
        return Response(script, media_type="text/javascript")

    @app.get("/bench/static/{slug:path}", response_class=HTMLResponse)
    def static_twin(slug: str) -> HTMLResponse:
        page = _lesson_html(app.state.lessons.library(), "", slug)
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
    proc = subprocess.Popen([sys.executable, __file__, "--serve", str(port)] + ["--bundle"] * bundled, env=env)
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


def ready_ms(browser: Any, url: str, condition: str) -> float:
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    try:
        page = context.new_page()
        page.goto(url, wait_until="commit", timeout=120_000)
        page.wait_for_function(condition, polling="raf", timeout=120_000)
        return float(page.evaluate("() => window.__readyAt"))
    finally:
        context.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=5, help="fresh browser contexts per page (median)")
    parser.add_argument("--lessons", nargs="*", help="slugs (default: the four heaviest)")
    parser.add_argument("--bundle", action="store_true",
                        help="the live page loads lesson.js's module graph as one module (a probe)")
    parser.add_argument("--serve", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        serve(args.serve, args.bundle)
        return 0
    from playwright.sync_api import sync_playwright

    port = free_port()
    base = f"http://127.0.0.1:{port}"
    proc = start(port, args.bundle)
    try:
        weight = warm(base)
        slugs = args.lessons or sorted(weight, key=weight.get, reverse=True)[:4]
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=shutil.which("chromium"), args=ARGS)
            ready_ms(browser, f"{base}/lessons/{slugs[0]}", LIVE_READY)  # the browser's own first start
            print("| lesson | kB to fetch and typeset | live ms | static ms | live / static |")
            print("| --- | --- | --- | --- | --- |")
            ratios = []
            for slug in slugs:
                live, static = [], []
                for _ in range(args.runs):  # interleaved: a load change hits both alike
                    live.append(ready_ms(browser, f"{base}/lessons/{slug}", LIVE_READY))
                    static.append(ready_ms(browser, f"{base}/bench/static/{slug}", STATIC_READY))
                lm, sm = statistics.median(live), statistics.median(static)
                ratios.append(lm / sm)
                print(f"| {slug} | {weight.get(slug, 0) / 1000:.0f} | {lm:.0f} | {sm:.0f} | {lm / sm:.2f} |", flush=True)
            browser.close()
        print(f"median ratio {statistics.median(ratios):.2f}, worst {max(ratios):.2f} (target ≤ 1.0)")
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
