"""The FastAPI application: routers, error handlers, static files."""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

from .. import __version__
from . import security
from .errors import install_error_handlers
from .routes import check, derive, evaluate, models
from .routes import simulate as simulate_routes
from .routes import scene as scene_routes
from .routes import export as export_routes
from .routes import lessons as lesson_routes
from .routes import pages as page_routes

WEB_DIR = Path(__file__).resolve().parents[3] / "web"


def create_app() -> FastAPI:
    """Build the app (one process serves the API, the pages and the 3D scenes)."""
    app = FastAPI(
        title="Lagrange Lab",
        version=__version__,
        summary="Robot dynamics by the Euler-Lagrange method: derivations, simulation, lessons.",
        lifespan=scene_routes.lifespan,  # stops the 3D scenes' viser server (routes/scene.py)
        docs_url=None,  # served below from the vendored Swagger UI: no CDN
        redoc_url=None,
    )
    install_error_handlers(app)
    security.install(app)  # limits, security headers, request log, worker pool (api/security.py)

    @app.get("/api/health", tags=["health"])
    async def read_health() -> dict:  # async: answers even when every worker thread is busy
        return {"status": "ok", "version": __version__}

    for module in (models, derive, evaluate, check):
        app.include_router(module.router)
    app.include_router(simulate_routes.router)
    app.include_router(scene_routes.router)
    for module in (lesson_routes, export_routes, page_routes):
        app.include_router(module.router)
    app.mount("/static", StaticFiles(directory=WEB_DIR), name="static")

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

    lesson_routes.store.library()  # read the lessons now: their problems are logged at start-up
    return app
