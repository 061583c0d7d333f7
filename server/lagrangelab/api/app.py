"""The FastAPI application: its state, routers, error handlers and static files.

:func:`create_app` is where the app's parts are built, once per app, and put on ``app.state``:

* ``settings``: the :class:`~lagrangelab.app.config.Settings` it was made with;
* ``service``: the :class:`~lagrangelab.app.service.ModelService`, from
  :func:`~lagrangelab.app.composition.build_service`;
* ``lessons``: the :class:`~lagrangelab.lessons.loader.LessonStore`;
* ``scene_host``: the 3D scenes' :class:`~lagrangelab.scene.hub.SceneHost`, on that service;
* ``classes``: the :class:`~lagrangelab.classes.service.ClassService` (the class database, the
  session secret, the service as checker, the lessons' exercises);
* ``pages``: the rendered course and lesson pages (:class:`~lagrangelab.api.routes.pages.RenderedPages`);
* ``gzip_once``, ``zstd_once``: the gzipped and the zstd'ed form of the bodies sent again and
  again (cached derivations, pages: :class:`~lagrangelab.api.compression.GzipOnce`, ``ZstdOnce``);
* ``call_times``: what the last run of each plain inverse dynamics cost, which says whether the
  next is answered on the event loop (:class:`~lagrangelab.api.quick_calls.CallTimes`);
* ``worker_pool``: set by the lifespan (``api/lifespan.py``) while the app runs;
* ``warmed``: an event the lifespan sets when the start-up warming is done (``GET /api/health``).

Routes reach them through the dependencies of ``api/deps.py``.
"""

from __future__ import annotations

import threading

from fastapi import FastAPI, Request
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse

from lagrangelab import __version__
from lagrangelab.api import security
from lagrangelab.api.assets import VersionedStatic
from lagrangelab.api.compression import GzipOnce, QuickCompression, ZstdOnce
from lagrangelab.api.errors import install_error_handlers
from lagrangelab.api.lifespan import lifespan
from lagrangelab.api.quick_calls import CallTimes
from lagrangelab.api.quick_lane import QuickLane
from lagrangelab.api.routes import check, derive, evaluate, instructor, lqr, models
from lagrangelab.api.routes import classes as class_routes
from lagrangelab.api.routes import export as export_routes
from lagrangelab.api.routes import identify as identify_routes
from lagrangelab.api.routes import lessons as lesson_routes
from lagrangelab.api.routes import newton_euler as newton_euler_routes
from lagrangelab.api.routes import pages as page_routes
from lagrangelab.api.routes import reveal as reveal_routes
from lagrangelab.api.routes import scene as scene_routes
from lagrangelab.api.routes import simulate as simulate_routes
from lagrangelab.app.composition import build_service
from lagrangelab.app.config import Settings, get_settings
from lagrangelab.app.resources import web_dir
from lagrangelab.app.service import ModelService
from lagrangelab.classes.service import ClassService, build_class_service
from lagrangelab.lessons.loader import LessonStore
from lagrangelab.scene.hub import SceneCatalog, SceneHost

#: the order of the groups on ``/docs`` (the routers are included in the order requests need them)
DOCS_TAG_ORDER = ("health", "models", "derive", "evaluate", "check", "classes", "instructor", "control", "simulate",
                  "identify", "scene", "lessons", "export")


def create_app(settings: Settings | None = None, *, service: ModelService | None = None,
               lessons: LessonStore | None = None, classes: ClassService | None = None) -> FastAPI:
    """Build the app (one process serves the API, the pages and the 3D scenes).

    ``settings`` defaults to :func:`~lagrangelab.app.config.get_settings`; the service is built from
    them unless one is given (tests share one between apps), the lessons are read from
    ``lessons/`` (or ``$LAGRANGELAB_LESSONS``) unless a store is given, and the class service
    opens the settings' database (``--database-url`` or SQLite in ``--data-dir``; migrated by the
    lifespan at start-up) unless one is given.
    """
    s = settings if settings is not None else get_settings()
    app = FastAPI(
        title="Lagrange Lab",
        version=__version__,
        summary="Robot dynamics by the Euler-Lagrange method: derivations, simulation, lessons.",
        lifespan=lifespan,  # the worker pool and the 3D scenes' viser server (api/lifespan.py)
        docs_url=None,  # served below from the vendored Swagger UI: no CDN
        redoc_url=None,
        openapi_tags=[{"name": t} for t in DOCS_TAG_ORDER],  # /docs groups in teaching order, whatever the routers' order
    )
    _build_state(app, s, service, lessons, classes)
    install_error_handlers(app)
    # innermost: a plain short simulation answered before the router, inside every middleware below
    app.add_middleware(QuickLane)  # (api/quick_lane.py)
    security.install(app, s)  # limits, security headers, request log (api/security.py)
    # outermost: compresses the answers made per request at level 1, with zstd for a client that
    # takes it, else gzip; cached derivations, pages and static files come gzipped once already
    # (api/compression.py, api/assets.py); never an event stream (Starlette's excluded types)
    app.add_middleware(QuickCompression)
    _include_routes(app)
    app.state.lessons.library()  # read the lessons now: their problems are logged at start-up
    prepare_routes(app)
    return app


def _build_state(app: FastAPI, settings: Settings, service: ModelService | None,
                 lessons: LessonStore | None, classes: ClassService | None) -> None:
    """Put the app's settings, service, lesson store, scene host, class service and page cache on
    ``app.state``."""
    svc = service if service is not None else build_service(settings)
    app.state.settings = settings
    app.state.service = svc
    app.state.lessons = lessons if lessons is not None else LessonStore()
    app.state.scene_host = SceneHost(SceneCatalog(svc))
    app.state.classes = classes if classes is not None else build_class_service(settings, svc, app.state.lessons)
    app.state.pages = page_routes.RenderedPages()
    app.state.gzip_once = GzipOnce()
    app.state.zstd_once = ZstdOnce()
    app.state.call_times = CallTimes()
    app.state.worker_pool = None
    app.state.warmed = threading.Event()  # set by the lifespan when the start-up warming is done


def _include_routes(app: FastAPI) -> None:
    """The health check, the routers, the static files and the offline ``/docs`` page."""

    @app.get("/api/health", tags=["health"])
    async def read_health(request: Request) -> dict:  # async: answers even when every worker thread is busy
        """Up; ``warm``: the start-up warming (every built-in and lesson model derived) is done."""
        return {"status": "ok", "version": __version__, "warm": request.app.state.warmed.is_set()}

    # FastAPI tries the routers in this order: the routes every student's step asks for come first
    # (measured in one process, alternating with the old order: a 2 s simulation's event-loop CPU
    # 0.94 -> 0.89 ms, the workbench's 1.00 -> 0.93)
    for module in (simulate_routes, derive, evaluate, check, models, class_routes, instructor, lqr):
        app.include_router(module.router)
    app.include_router(identify_routes.router)
    app.include_router(newton_euler_routes.router)
    app.include_router(scene_routes.router)
    for module in (lesson_routes, reveal_routes, export_routes, page_routes):
        app.include_router(module.router)
    # hashed URLs first (/static/v/<version>/…, cached for a year), then every plain one (api/assets.py)
    app.mount("/static/v", VersionedStatic(directory=web_dir(), prefixed=True), name="static-versioned")
    app.mount("/static", VersionedStatic(directory=web_dir()), name="static")

    @app.get("/docs", include_in_schema=False)
    async def read_docs(request: Request) -> HTMLResponse:
        """The OpenAPI documentation, with Swagger UI served by the app itself (offline)."""
        root = request.scope.get("root_path", "")
        return get_swagger_ui_html(
            openapi_url=f"{root}{app.openapi_url}",
            title="Lagrange Lab API",
            swagger_js_url=f"{root}/static/vendor/swagger-ui/swagger-ui-bundle.js",
            swagger_css_url=f"{root}/static/vendor/swagger-ui/swagger-ui.css",
            swagger_favicon_url=f"{root}/static/favicon.svg",
        )


def prepare_routes(app: FastAPI) -> None:
    """Have the router build what it builds on the first request that reaches each route.

    FastAPI makes an included router's routes ready (their dependencies analysed, their body
    models' validators made) the first time a request is matched against them: 3-4 ms of the
    event loop's CPU on a fresh server's first ``POST /api/derive``, on top of its work.
    Matching a path no route has, once, at start-up walks every router, so no request pays it."""
    scope = {"type": "http", "method": "GET", "path": "/\x00no-route", "root_path": "", "headers": [],
             "query_string": b""}
    for route in app.router.routes:
        route.matches(dict(scope))
