"""Compressed responses, hashed static URLs with long-lived cache headers, the start-up warming list.

The pages name their scripts and style sheets by URLs that carry the hash of ``web/``
(``api/assets.py``); those answer ``Cache-Control: public, max-age=31536000, immutable``, while
the plain URLs keep working with an ETag and ``no-cache``. What a browser may take gzipped comes
gzipped; an event stream event by event: the instructor's grid events still arrive one by one.
"""

from __future__ import annotations

import json
import re
from concurrent.futures import ThreadPoolExecutor

import anyio
import httpx
from fastapi.testclient import TestClient
from starlette.staticfiles import StaticFiles

from classroom import new_class, signed_in
from lagrangelab.api.app import create_app
from lagrangelab.api.assets import IMMUTABLE, asset_version
from lagrangelab.api.cookies import INSTRUCTOR_COOKIE
from lagrangelab.api.lifespan import lesson_models
from lagrangelab.app.config import Settings
from live_server import serve


def _run(fn, *args):
    """``anyio.run`` in a thread of its own: the suite may already run an event loop in this one."""
    with ThreadPoolExecutor(1) as pool:
        return pool.submit(anyio.run, fn, *args).result()

GZIP = {"Accept-Encoding": "gzip"}


def test_katex_and_derive_answers_come_gzipped(client):
    r = client.get("/static/vendor/katex/katex.min.js", headers=GZIP)
    assert r.status_code == 200 and r.headers["content-encoding"] == "gzip"
    assert "katex" in r.text  # decoded by the client: the same script
    r = client.post("/api/derive", json={"model": "pendulum"}, headers=GZIP)
    assert r.headers["content-encoding"] == "gzip" and r.json()["steps"]
    plain = client.get("/static/css/site.css", headers={"Accept-Encoding": "identity"})
    assert "content-encoding" not in plain.headers


def test_cached_derivations_and_pages_are_gzipped_once(client):
    """Fifty students on one lesson: its page and its derivation are compressed once, not per
    request (api/compression.py), and decode to the very bytes sent uncompressed."""
    squeeze = client.app.state.gzip_once
    plain = {"Accept-Encoding": "identity"}
    for method, url, body in (("POST", "/api/derive", {"model": "two_link_arm"}), ("GET", "/lessons/acrobot", None),
                              ("GET", "/", None)):
        reference = client.request(method, url, json=body, headers=plain)
        assert "content-encoding" not in reference.headers and reference.headers["vary"] == "Accept-Encoding", url
        before = squeeze.compressions
        for _ in range(5):
            r = client.request(method, url, json=body, headers=GZIP)
            assert r.headers["content-encoding"] == "gzip" and r.headers["vary"] == "Accept-Encoding", url
            assert r.content == reference.content, url  # (httpx decodes the gzip)
        assert squeeze.compressions - before <= 1, url


def test_a_lesson_page_names_hashed_assets_cached_for_a_year(client):
    page = client.get("/lessons/acrobot").text
    urls = re.findall(r'(?:src|href)="(/static/[^"]+)"', page)
    version = asset_version()
    hashed = [u for u in urls if f"v={version}" in u or f"/static/v/{version}/" in u]
    assert any(re.search(r"/js/lesson\.bundle-[0-9a-f]{12}\.js$", u) for u in hashed)
    assert any("katex.min.js" in u for u in hashed) and any("site.css" in u for u in hashed)
    assert "modulepreload" not in page  # one module: the graph is in it
    for url in hashed:
        r = client.get(url)
        assert r.status_code == 200, url
        assert r.headers["cache-control"] == IMMUTABLE, url


def test_each_page_loads_its_module_graph_as_one_hashed_bundle(client):
    """The course, a lesson, the workbench and the instructor's page each load one module, made by
    the app from their script's whole graph (``api/module_bundle.py``), at a URL carrying its own
    hash: the bundle's bytes, gzipped once, cached for a year; another hash is a 404."""
    from lagrangelab.api.module_bundle import bundle
    from lagrangelab.app.resources import web_dir

    for url, script in (("/", "course.js"), ("/lessons/acrobot", "lesson.js"), ("/workbench", "workbench.js"),
                        ("/instructor", "instructor.js")):
        page = client.get(url).text
        modules = re.findall(r'<script type="module" src="([^"]+)"></script>', page)
        assert len(modules) == 1 and "modulepreload" not in page, url
        stem = script.removesuffix(".js")
        assert re.fullmatch(rf"/static/v/{asset_version()}/js/{stem}\.bundle-[0-9a-f]{{12}}\.js", modules[0]), url
        for _ in range(2):
            r = client.get(modules[0], headers=GZIP)
            assert r.status_code == 200 and r.headers["cache-control"] == IMMUTABLE, url
            assert r.headers["content-encoding"] == "gzip" and r.headers["content-type"].startswith("text/javascript")
            assert r.text == bundle(web_dir() / "js", script), url
        assert client.get(modules[0], headers={"If-None-Match": r.headers["etag"]}).status_code == 304
        other = modules[0][:-15] + "0123456789ab.js"
        assert client.get(other).status_code == 404, other
    version = asset_version()
    for path in ("js/nosuch.bundle-0123456789ab.js", "js/../lesson.bundle-0123456789ab.js", "js/lesson.bundle-x.js"):
        assert client.get(f"/static/v/{version}/{path}").status_code == 404, path


def test_unbundled_pages_load_each_module_with_preload_links(service):
    """With ``bundle_modules`` off (for development) a page loads its script's own file and a
    ``modulepreload`` link for every module it imports, each at its hashed URL, as before."""
    from lagrangelab.api.routes.pages import module_graph

    app = create_app(Settings(workers=0, bundle_modules=False, log_requests=False), service=service)
    with TestClient(app) as c:
        for url, script in (("/lessons/acrobot", "lesson.js"), ("/workbench", "workbench.js")):
            page = c.get(url).text
            base = f"/static/v/{asset_version()}/js/"
            assert f'<script type="module" src="{base}{script}"></script>' in page and ".bundle-" not in page, url
            preloaded = re.findall(r'<link rel="modulepreload" href="([^"]+)">', page)
            assert preloaded == [base + m for m in module_graph(script)] and len(preloaded) >= 10, url
            for href in preloaded[:3]:
                assert c.get(href).headers["cache-control"] == IMMUTABLE, href


def test_hashed_assets_come_from_memory_gzipped_once(client, monkeypatch):
    """A current-version file is read and gzipped once (api/assets.py: AssetMemory), then sent
    from memory: the same bytes as the file on disk, gzipped for a client that takes it, cached for
    a year, a 304 for its ETag; fonts are sent as they are (woff2 is compressed already)."""
    from lagrangelab.api import assets
    from lagrangelab.app.resources import web_dir

    loads: list[str] = []
    load = assets._load
    monkeypatch.setattr(assets, "_load", lambda full_path: loads.append(full_path) or load(full_path))
    version = asset_version()
    urls = {f"/static/v/{version}/js/lesson.js": "js/lesson.js",
            f"/static/vendor/katex/katex.min.js?v={version}": "vendor/katex/katex.min.js",
            f"/static/vendor/katex/fonts/KaTeX_Main-Regular.woff2?v={version}": "vendor/katex/fonts/KaTeX_Main-Regular.woff2"}
    for url, file in urls.items():
        on_disk = (web_dir() / file).read_bytes()
        for _ in range(3):
            r = client.get(url, headers=GZIP)
            assert r.status_code == 200 and r.content == on_disk, url  # (httpx decodes the gzip)
            assert r.headers["cache-control"] == IMMUTABLE, url
            assert r.headers.get("content-encoding") == (None if file.endswith(".woff2") else "gzip"), url
        plain = client.get(url, headers={"Accept-Encoding": "identity"})
        assert plain.content == on_disk and "content-encoding" not in plain.headers, url
        assert client.get(url, headers={"If-None-Match": plain.headers["etag"]}).status_code == 304, url
        since = {"If-Modified-Since": plain.headers["last-modified"]}
        assert client.get(url, headers=since).status_code == 304, url
        assert client.get(url, headers={"If-None-Match": '"other"'}).status_code == 200, url
    assert len(loads) == len(set(loads))  # each read at most once (the app may have sent it before)
    memory, static = assets.AssetMemory(), StaticFiles(directory=web_dir())
    for path in ("js/./lesson.js", "js/../js/lesson.js", "/etc/passwd", "../pyproject.toml", "js", "js/no-such.js"):
        assert _run(memory.get, static, path) is None, path  # StaticFiles answers these; none is kept
    assert _run(memory.get, static, "js/lesson.js").body == (web_dir() / "js/lesson.js").read_bytes()
    assert client.get(f"/static/v/{version}/../pyproject.toml").status_code == 404
    assert client.get(f"/static/v/{version}/js").status_code == 404  # a folder is no asset


def test_a_hashed_asset_answers_conditional_requests_as_static_files_do(client):
    """Memory and StaticFiles follow one set of rules for a 304: a matching (or weak, or ``*``)
    If-None-Match, else an If-Modified-Since not before the file's date; an If-None-Match
    that does not match is a 200 whatever the date says."""
    old_date = "Thu, 01 Jan 1970 00:00:00 GMT"

    def answers(url: str) -> list[int]:
        r = client.get(url)
        etag, date = r.headers["etag"], r.headers["last-modified"]
        asks = [{"If-None-Match": etag}, {"If-None-Match": f'"x", W/{etag}'}, {"If-None-Match": "*"},
                {"If-None-Match": '"other"', "If-Modified-Since": date}, {"If-Modified-Since": date},
                {"If-Modified-Since": old_date}, {}]
        return [client.get(url, headers=h).status_code for h in asks]

    expected = [304, 304, 304, 200, 304, 200, 200]
    assert answers(f"/static/v/{asset_version()}/js/lesson.js") == answers("/static/js/lesson.js") == expected


def test_plain_and_stale_static_urls_still_work_and_revalidate(client):
    for url in ("/static/js/lesson.js", "/static/v/0123456789ab/js/lesson.js", "/static/css/site.css?v=old"):
        r = client.get(url)
        assert r.status_code == 200, url
        assert r.headers["cache-control"] == "no-cache" and r.headers["etag"], url
    etag = client.get("/static/css/site.css").headers["etag"]
    assert client.get("/static/css/site.css", headers={"If-None-Match": etag}).status_code == 304
    assert client.get(f"/static/v/{asset_version()}/js/no-such.js").status_code == 404
    assert client.get(f"/static/v/{asset_version()}/../../pyproject.toml").status_code == 404


def test_the_grid_events_stream_compressed_each_as_it_happens(tmp_path, service, lessons):
    """A client that accepts gzip gets the event stream gzipped event by event, each grid as it
    happens: the first decodes while the stream is still open (a real socket)."""
    app = create_app(Settings(workers=0, data_dir=str(tmp_path)), service=service, lessons=lessons)
    code = new_class(app)
    cookie = signed_in(app).cookies[INSTRUCTOR_COOKIE]
    with serve(app) as port, httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=20, headers=GZIP,
                                          cookies={INSTRUCTOR_COOKIE: cookie}) as teacher, \
            teacher.stream("GET", f"/api/instructor/classes/{code}/events") as events:
        assert events.headers["content-type"].startswith("text/event-stream")
        assert events.headers["content-encoding"] == "gzip"
        first = next(json.loads(line[6:]) for line in events.iter_lines() if line.startswith("data: "))
        assert first["students"] == []  # the first grid arrived while the stream is still open


def test_start_up_warms_every_lesson_model_including_model_files(lessons):
    models = lesson_models(lessons)
    names = [m if isinstance(m, str) else m["name"] for m in models]
    assert "box_zyx" in names  # lesson 8's model file, not a built-in
    assert {"two_link_arm", "cart_pole", "mobile_robot"} <= set(names)
    assert len({json.dumps(m, sort_keys=True) for m in models}) == len(models)


def test_the_warming_collects_its_garbage_and_freezes_what_it_keeps(tmp_path, service, lessons, monkeypatch):
    """Once the start-up warming is done, its garbage is collected (a reference cycle it left is
    gone) and what it kept lives in the collector's permanent generation, out of every later full
    collection (lifespan.freeze_warm_heap); no warming, no freeze."""
    import gc
    import time
    import weakref

    from fastapi.testclient import TestClient

    from lagrangelab.api import lifespan

    class Node:
        pass

    def warm(svc, store):
        cycle = Node()
        cycle.me = cycle  # garbage only a collection frees
        left.append(weakref.ref(cycle))

    left: list = []
    monkeypatch.setattr(lifespan, "warm_all", warm)
    gc.unfreeze()
    try:
        with TestClient(create_app(Settings(workers=0, data_dir=str(tmp_path / "b")), service=service, lessons=lessons)):
            assert gc.get_freeze_count() == 0  # no warming, no freeze
        app = create_app(Settings(workers=0, warm_builtins=True, data_dir=str(tmp_path)), service=service, lessons=lessons)
        with TestClient(app) as client:
            deadline = time.monotonic() + 60
            while not client.get("/api/health").json()["warm"] and time.monotonic() < deadline:
                app.state.warmed.wait(0.05)
            assert left and left[0]() is None
            assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()


def test_health_says_when_the_start_up_warming_is_done(tmp_path, service, lessons, monkeypatch):
    """``GET /api/health`` answers ``"warm": false`` while the start-up derives the lesson models
    and true once it is done (bench/load.py starts its clock then)."""
    import threading
    import time

    from fastapi.testclient import TestClient

    from lagrangelab.api import lifespan

    release = threading.Event()
    monkeypatch.setattr(lifespan, "warm_all", lambda svc, store: release.wait(60))
    app = create_app(Settings(workers=0, warm_builtins=True, data_dir=str(tmp_path)), service=service, lessons=lessons)
    with TestClient(app) as client:
        assert client.get("/api/health").json()["warm"] is False
        release.set()
        deadline = time.monotonic() + 60
        while not client.get("/api/health").json()["warm"] and time.monotonic() < deadline:
            release.wait(0.05)
        assert client.get("/api/health").json() | {"version": None} == {"status": "ok", "version": None, "warm": True}
    with TestClient(create_app(Settings(workers=0, data_dir=str(tmp_path / "b")), service=service, lessons=lessons)) as client:
        assert client.get("/api/health").json()["warm"] is True  # no warming: warm at once
