"""A plain ``def`` route in one hop to the thread pool, its answer validated on the event loop.

FastAPI runs a ``def`` route in the thread pool and then, when the route has a response model
(a return annotation such as ``-> dict[str, Any]`` is one), validates its answer in the thread
pool again: two hops to the pool and back for one request, three with a dependency that reads
the database in a hop of its own. Each hop waits for the event loop twice, once to be handed
to a thread and once to hand the result back; under ``bench/load.py``'s class load, with the
loop saturated, that was about 18 ms p50 each way (issue 22).

:class:`OneHopRoute` gives FastAPI an ``async`` endpoint that runs the route's own function in
the thread pool, so the route's work is one hop, and its answer is validated and encoded on the
loop as for any ``async`` route (pydantic's validation of a ``dict[str, Any]`` walks its keys
only; the encoding ran on the loop before too). The function, its signature, dependencies and
return annotation are the route's own: FastAPI reads them through ``__wrapped__``. A route that
is ``async`` already, or a generator, is left as it is.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from typing import Any

from fastapi.routing import APIRoute
from starlette.concurrency import run_in_threadpool

__all__ = ["OneHopRoute", "in_one_hop"]


def in_one_hop(function: Callable[..., Any]) -> Callable[..., Any]:
    """``function`` (a plain ``def``) as a coroutine function that runs it in the thread pool;
    anything else as it is."""
    if inspect.iscoroutinefunction(function) or inspect.isgeneratorfunction(function) \
            or inspect.isasyncgenfunction(function) or not inspect.isfunction(function):
        return function

    @functools.wraps(function)
    async def hop(*args: Any, **kwargs: Any) -> Any:
        return await run_in_threadpool(function, *args, **kwargs)

    return hop


class OneHopRoute(APIRoute):
    """An ``APIRoute`` whose plain ``def`` endpoint runs in one hop (:func:`in_one_hop`)."""

    def __init__(self, path: str, endpoint: Callable[..., Any], **kwargs: Any) -> None:
        super().__init__(path, in_one_hop(endpoint), **kwargs)
