"""The one service that the tests which only derive, simulate and read share.

:func:`shared_service` builds it on first use with the app's own factory
(:func:`lagrangelab.app.composition.build_service`, default settings) and returns the same one after,
so each built-in is derived and compiled once per test session. The ``service`` fixture
(``conftest.py``) is this service; module-level helpers and parametrizations, which run without
fixtures, call :func:`shared_service` directly. A test that changes limits or registers
something builds its own service instead.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

import pytest

from lagrangelab.app.composition import build_service
from lagrangelab.app.config import Settings
from lagrangelab.app.service import ModelService
from lagrangelab.core.model.builtin import builtin_ids

__all__ = ["HANG_GUARD_S", "SLOW_BUILTINS", "builtin_params", "fast_builtin_ids", "hang_guarded", "shared_service"]

T = TypeVar("T")

#: seconds after which :func:`hang_guarded` calls a call hung: a guard that turns a hang into a
#: failure, never a timing (what such a test asserts is the outcome; on a loaded machine the
#: call may take many times its quiet duration and still pass)
HANG_GUARD_S = 60.0

#: Built-ins too big for the default run's every-built-in tests: the 6-DOF arm (numeric
#: parameters, a spatial chain of six joints). It derives in about 4 s now, but the tests that
#: take every built-in through independent references (finite differences of lambdified K and
#: V, reparsing every printed string, pinocchio) spend minutes on its 4.7 MB of equations. They
#: mark it ``slow`` and ``reference``: out of the default run, in ``pytest -m reference`` (which
#: ``make test`` runs after it). The default run still derives it and builds its scene
#: (test_scene.py's slow-built-ins test).
SLOW_BUILTINS = frozenset({"six_axis_arm"})


def fast_builtin_ids() -> list[str]:
    """The built-ins that derive in seconds (all but :data:`SLOW_BUILTINS`), in teaching order."""
    return [mid for mid in builtin_ids() if mid not in SLOW_BUILTINS]


def builtin_params(ids: Iterable[str] | None = None, xfail: dict[str, str] | None = None) -> list:
    """``ids`` (default every built-in) for ``pytest.mark.parametrize`` or fixture ``params``,
    each of :data:`SLOW_BUILTINS` marked ``slow`` and ``reference``; each id in ``xfail`` (id → reason, a known
    limitation of the engine) marked as a strict xfail, so that the test says when it is mended."""
    out = []
    for mid in builtin_ids() if ids is None else ids:
        marks = [pytest.mark.slow, pytest.mark.reference] if mid in SLOW_BUILTINS else []
        if xfail and mid in xfail:
            marks.append(pytest.mark.xfail(strict=True, reason=xfail[mid]))
        out.append(pytest.param(mid, marks=marks) if marks else mid)
    return out


@functools.cache
def shared_service() -> ModelService:
    """The session's shared service (built on the first call)."""
    return build_service(Settings())


def hang_guarded(fn: Callable[..., T], *args: Any, guard_s: float = HANG_GUARD_S) -> T:
    """``fn(*args)``'s result (or its exception, re-raised), run in a daemon thread so that a call
    that never returns fails the test after ``guard_s`` seconds instead of stalling the run."""
    out: list[Any] = []
    errors: list[BaseException] = []

    def run() -> None:
        try:
            out.append(fn(*args))
        except BaseException as exc:  # noqa: BLE001 - re-raised in the caller's thread
            errors.append(exc)

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(guard_s)
    if worker.is_alive():
        pytest.fail(f"{getattr(fn, '__name__', fn)!s} did not return within the {guard_s:g} s hang guard")
    if errors:
        raise errors[0]
    return out[0]
