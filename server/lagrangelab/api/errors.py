"""One error shape for every 4xx: ``{"detail": {"error", "message", "where"}}``.

The core's :class:`ModelError` maps to 404 (``unknown_model``, ``unknown_lesson``) or 422; the
class layer's :class:`ClassError` carries its own status (401, 403, 404, 409, 422, 429, 503);
FastAPI's own validation errors are reshaped to the same form. Anything unexpected while
handling a request is logged and answered as a 422 naming the request, never a 500.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from lagrangelab.classes.errors import ClassError
from lagrangelab.core.errors import ModelError

log = logging.getLogger("lagrangelab")

NOT_FOUND = {"unknown_model", "unknown_lesson"}


def error_response(err: ModelError) -> JSONResponse:
    status = 404 if err.code in NOT_FOUND else 422
    return JSONResponse(status_code=status, content={"detail": err.as_dict()})


_UNION_TAGS = ("str", "int", "float", "bool", "list", "dict", "function-after", "function-plain", "tagged-union")


def _loc(loc: Sequence[Any]) -> str:
    """A request-body path like ``model.bodies[1].com[0]`` from pydantic's error location
    (dropping the ``body`` prefix and pydantic's union-member tags such as ``str`` or
    ``dict[str,any]``)."""
    parts = [
        p for p in loc
        if p not in ("body", "query", "path")
        and not (isinstance(p, str) and (p in _UNION_TAGS or p.startswith(("dict[", "list[", "function-"))))
    ]
    out = ""
    for p in parts:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out


#: validators that raise ``PydanticCustomError(code, ...)`` with a contract code keep it
_OWN_CODES = ("too_large", "bad_shape")


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(ModelError)
    async def _model_error(_: Request, exc: ModelError) -> JSONResponse:
        return error_response(exc)

    @app.exception_handler(ClassError)
    async def _class_error(_: Request, exc: ClassError) -> JSONResponse:
        headers = {"retry-after": str(max(1, int(exc.retry_after)))} if exc.retry_after is not None else None
        return JSONResponse(status_code=exc.status, content={"detail": exc.as_dict()}, headers=headers)

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = exc.errors()
        first = errors[0] if errors else {"loc": (), "msg": "Invalid request."}
        where = _loc(first.get("loc", ()))
        msg = str(first.get("msg", "Invalid request."))
        kind = first.get("type", "")
        code = kind if kind in _OWN_CODES else "bad_shape"
        if kind in ("json_invalid", "json_type"):
            code = "parse_error"
            where = ""
            msg = "The request body is not valid JSON."
        if kind == "missing":
            msg = f"'{where or 'body'}' is required."
        elif where and not msg.endswith("."):
            msg = f"{where}: {msg}."
        return JSONResponse(status_code=422, content={"detail": {"error": code, "message": msg, "where": where}})

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        if isinstance(exc.detail, dict) and "error" in exc.detail:
            return JSONResponse(status_code=exc.status_code, content={"detail": exc.detail})
        headers = getattr(exc, "headers", None)
        if exc.status_code == 400:
            # FastAPI's "There was an error parsing the body" (e.g. JSON nested too deeply)
            return JSONResponse(
                status_code=422,
                content={"detail": {"error": "parse_error", "message": "The request body could not be parsed as JSON.", "where": ""}},
            )
        if exc.status_code == 404:
            path = request.url.path
            lesson = path.startswith(("/lessons", "/api/lessons", "/static"))
            code = "unknown_lesson" if lesson else "unknown_model"
            message = f"There is nothing at {path}." if not path.startswith("/api/models") else "No such model."
            return JSONResponse(status_code=404, content={"detail": {"error": code, "message": message, "where": ""}}, headers=headers)
        return JSONResponse(
            status_code=exc.status_code,
            content={"detail": {"error": "bad_shape", "message": str(exc.detail), "where": ""}},
            headers=headers,
        )

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        log.exception("unexpected error on %s %s", request.method, request.url.path)
        code = "too_large" if isinstance(exc, (RecursionError, MemoryError, OverflowError)) else "bad_shape"
        return JSONResponse(
            status_code=422,
            content={"detail": {"error": code, "message": f"The request could not be processed ({type(exc).__name__}); check the model and the values sent.", "where": ""}},
        )
