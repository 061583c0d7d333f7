"""What the app starts with itself and stops at shutdown, all of it on ``app.state``.

At start-up :func:`lifespan` migrates the class database (``app.state.classes``; a database it
cannot reach stops the start), widens the thread pool the sync routes run in, starts the worker
pool (``settings.workers`` processes; none for 0) and hands it to ``app.state.service``, and,
when ``settings.warm_builtins`` is set, derives in one background thread (readiness does not wait
for it) the built-ins and then every model a lesson block derives (its ``model``: a built-in id or
a model file's data, such as lesson 8's ``box-zyx.json``), so that the first visitor of a lesson
gets cached derivations (``app.state.warmed`` is set when it is done: ``GET /api/health`` answers
``"warm": true``), and then freezes what the warming left alive out of the garbage collector's
full passes (:func:`freeze_warm_heap`). At shutdown, after
uvicorn's graceful shutdown has let running requests finish, it stops the 3D scene host
(``app.state.scene_host``: its viser server and every tab's thread), takes the pool back from
the service and closes it, and closes the database's connections.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import json
import logging
import threading
from collections.abc import AsyncIterator
from typing import Any

import anyio.to_thread
from fastapi import FastAPI

from lagrangelab.app.config import Settings
from lagrangelab.app.service import ModelService
from lagrangelab.app.workers import WorkerPool
from lagrangelab.lessons.loader import LessonStore

__all__ = ["freeze_warm_heap", "lesson_models", "lifespan", "warm_all"]

log = logging.getLogger(__name__)

#: the lesson blocks whose model the page derives (``POST /api/derive``) or checks against
_DERIVING_KINDS = ("derive", "exercise", "plot")


@contextlib.asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    """Start the worker pool (and the warming) with the app; stop the scenes and the pool after."""
    settings: Settings = app.state.settings
    service: ModelService = app.state.service
    await asyncio.to_thread(app.state.classes.start)
    _widen_thread_pool(settings)
    pool = app.state.worker_pool = await _start_pool(settings, service)
    if settings.warm_builtins:
        threading.Thread(target=_warm, args=(service, app.state.lessons, app.state.warmed), daemon=True,
                         name="lagrangelab-warm").start()
    else:
        app.state.warmed.set()
    try:
        yield
    finally:
        await asyncio.to_thread(app.state.scene_host.stop)
        await _stop_pool(service, pool)
        await asyncio.to_thread(app.state.classes.close)


def _widen_thread_pool(settings: Settings) -> None:
    """Sync routes run in anyio's thread pool (40 threads by default); requests waiting for a
    derivation must not use up every thread, so it gets ``max_queued + 48``."""
    limiter = anyio.to_thread.current_default_thread_limiter()
    limiter.total_tokens = max(limiter.total_tokens, settings.max_queued + 48)


async def _start_pool(settings: Settings, service: ModelService) -> WorkerPool | None:
    """The started worker pool, now used by ``service``; None when ``settings.workers`` is 0."""
    if settings.workers <= 0:
        return None
    pool = WorkerPool(settings.workers, settings.derive_timeout_s, settings.worker_memory_mb, settings.max_queued)
    await asyncio.to_thread(pool.start)
    service.use_pool(pool)
    return pool


async def _stop_pool(service: ModelService, pool: WorkerPool | None) -> None:
    """Take ``pool`` back from ``service`` (unless it uses another one by now) and close it."""
    if pool is None:
        return
    if service.pool is pool:
        service.use_pool(None)
    await asyncio.to_thread(pool.close)


def lesson_models(lessons: LessonStore) -> list[Any]:
    """Every distinct model (a built-in id or a model's data) of the lessons' derive, exercise and
    plot blocks, in course order."""
    seen: dict[str, Any] = {}
    for lesson in lessons.library().ordered():
        for block in lesson.blocks:
            model = block.get("model")
            if block.get("kind") in _DERIVING_KINDS and model and not block.get("error"):
                seen.setdefault(json.dumps(model, sort_keys=True), model)
    return list(seen.values())


def _warm(service: ModelService, lessons: LessonStore, done: threading.Event) -> None:
    """:func:`warm_all` and :func:`freeze_warm_heap`, then ``done`` set (``GET /api/health`` says
    ``"warm": true``)."""
    try:
        warm_all(service, lessons)
        freeze_warm_heap()
    finally:
        done.set()


def freeze_warm_heap() -> None:
    """Collect the warming's garbage once, then move every object still alive (the cached
    derivations, their sympy trees and kernels: about 330 000 objects once every lesson model
    is derived) to the collector's permanent generation (``gc.freeze``).

    They stay alive for the server's life, yet each full collection walked all of them: 190 ms
    of CPU, started on whatever request allocated the object that crossed the threshold (about
    one workbench simulation in 200, whose 501 states are 1 500 new lists): 0.9 ms a request on
    average, and a 190 ms stall for that one. After the freeze a full collection walks only what
    was made since (a few ms)."""
    gc.collect()
    gc.freeze()


def warm_all(service: ModelService, lessons: LessonStore) -> None:
    """Derive the built-ins, then every lesson model, into the service's caches (JSON bytes too:
    what ``POST /api/derive`` sends), as background work: each derivation waits while a request's
    runs (:meth:`ModelService.background`). Best effort: a model that fails is logged and skipped."""
    service.warm()
    with service.background():
        for model in lesson_models(lessons):
            try:
                service.derive_json_bytes(model)
            except Exception as exc:  # noqa: BLE001 - warming is best effort
                log.warning("could not warm a lesson model %s: %s", str(model)[:60], exc)
