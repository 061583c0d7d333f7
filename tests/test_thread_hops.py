"""A request that needs the thread pool goes there once (issue 22).

A plain ``def`` route runs in one hop to the pool, its answer validated on the event loop
(``api/one_hop.py``; FastAPI alone validates it in a second hop). ``api/deps.py`` hands a route
the cookie (``StudentCookie``, ``InstructorCookie``); the session and the student are read when
the route asks, in that same hop, once. A cookie this server did not sign is known without the
database: the instructor's routes are 401 before anything runs, and a student's is no one.
"""

from __future__ import annotations

import inspect
import threading

import anyio.to_thread

from classroom import RIGHT, client, joined, new_class, signed_in, with_cookie
from lagrangelab.api.cookies import INSTRUCTOR_COOKIE, STUDENT_COOKIE
from lagrangelab.api.one_hop import OneHopRoute
from lagrangelab.classes.sessions import INSTRUCTOR

EXERCISE = "l01-pendulum-torque"


class _Hops:
    """Count the request's hops to the thread pool (``anyio.to_thread.run_sync``: Starlette's
    ``run_in_threadpool`` and FastAPI's calls of a plain ``def`` route and dependency), and
    record which functions ran in which thread."""

    def __init__(self, monkeypatch) -> None:
        self.count = 0
        self.ran: list[tuple[str, int]] = []
        real = anyio.to_thread.run_sync

        async def run_sync(*args, **kwargs):
            self.count += 1
            return await real(*args, **kwargs)

        monkeypatch.setattr(anyio.to_thread, "run_sync", run_sync)
        self._monkeypatch = monkeypatch

    def watch(self, obj, name: str) -> None:
        real = getattr(obj, name)

        def call(*args, **kwargs):
            self.ran.append((name, threading.get_ident()))
            return real(*args, **kwargs)

        self._monkeypatch.setattr(obj, name, call)

    def reset(self) -> None:
        self.count, self.ran = 0, []


def test_every_plain_route_runs_in_one_hop(class_app, monkeypatch):
    from fastapi.routing import APIRoute

    def routes(items):  # (an included router holds its own: FastAPI's _IncludedRouter)
        for r in items:
            yield from routes(r.original_router.routes) if hasattr(r, "original_router") else [r]

    plain = [r for r in routes(class_app.routes) if isinstance(r, APIRoute)
             and not inspect.iscoroutinefunction(inspect.unwrap(r.endpoint))]
    assert len(plain) > 30  # (most routes are plain functions)
    for route in plain:
        assert isinstance(route, OneHopRoute) and inspect.iscoroutinefunction(route.dependant.call), route.path
    hops = _Hops(monkeypatch)
    c = client(class_app)
    for path in ("/api/models", "/api/lessons", "/api/models/pendulum"):
        hops.reset()
        assert c.get(path).status_code == 200 and hops.count == 1, (path, hops.count)


def test_a_students_session_is_read_in_the_routes_own_thread_hop(class_app, monkeypatch):
    classes = class_app.state.classes
    code = new_class(class_app)
    c = joined(class_app, code, "Ada")
    hops = _Hops(monkeypatch)
    hops.watch(classes.sessions, "subject")
    for name in ("me", "check"):
        hops.watch(classes, name)
    assert c.get("/api/me").status_code == 200
    assert hops.count == 1 and [n for n, _ in hops.ran] == ["subject", "me"], (hops.count, hops.ran)
    assert len({t for _, t in hops.ran}) == 1
    hops.reset()
    r = c.post("/api/check", json={"exercise": EXERCISE, "answer": RIGHT[EXERCISE]})
    assert r.status_code == 200 and r.json()["recorded"] is True
    assert hops.count == 1 and [n for n, _ in hops.ran] == ["subject", "check"], (hops.count, hops.ran)
    hops.reset()
    assert c.post("/api/check", json={"exercise": EXERCISE, "answer": RIGHT[EXERCISE]}).json()["attempts"] == 2
    assert [n for n, _ in hops.ran] == ["subject", "check"]  # (read once a request, not once a call)


def test_an_instructors_session_is_read_in_the_routes_own_thread_hop(class_app, monkeypatch):
    classes = class_app.state.classes
    code = new_class(class_app)
    prof = signed_in(class_app)
    hops = _Hops(monkeypatch)
    hops.watch(classes.sessions, "subject")
    hops.watch(classes.teaching, "grid")
    assert prof.get(f"/api/instructor/classes/{code}").status_code == 200
    assert hops.count == 1 and [n for n, _ in hops.ran] == ["subject", "grid"], (hops.count, hops.ran)
    assert len({t for _, t in hops.ran}) == 1


def test_a_cookie_this_server_did_not_sign_reads_no_database(class_app):
    db = class_app.state.classes.db
    code = new_class(class_app)
    forged = with_cookie(class_app, INSTRUCTOR_COOKIE, "not-a-signed-session")
    student = with_cookie(class_app, STUDENT_COOKIE, "not-a-signed-session")
    before = db.transactions
    r = forged.get(f"/api/instructor/classes/{code}")
    assert r.status_code == 401 and r.json()["detail"]["error"] == "not_signed_in"
    r = forged.patch(f"/api/instructor/classes/{code}", json={"max_attempts": "many"})  # a bad body too: still 401
    assert r.status_code == 401
    r = student.post("/api/check", json={"exercise": EXERCISE, "answer": RIGHT[EXERCISE]})
    assert r.status_code == 200 and r.json()["recorded"] is False
    assert db.transactions == before


def test_a_closed_session_is_refused_when_the_route_asks(class_app):
    classes = class_app.state.classes
    code = new_class(class_app)
    prof = signed_in(class_app)
    cookie = prof.cookies.get(INSTRUCTOR_COOKIE)
    assert prof.get(f"/api/instructor/classes/{code}").status_code == 200
    classes.sessions.close(INSTRUCTOR, cookie)
    for r in (prof.get(f"/api/instructor/classes/{code}"), prof.get("/api/instructor/me"),
              prof.patch(f"/api/instructor/classes/{code}", json={"max_attempts": 3})):
        assert r.status_code == 401 and r.json()["detail"]["error"] == "not_signed_in", r.text
    assert classes.roster.find_class(code).max_attempts is None  # (the refused change was not made)
