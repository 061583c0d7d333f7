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

from lagrangelab.app.composition import build_service
from lagrangelab.app.config import Settings
from lagrangelab.app.service import ModelService

__all__ = ["shared_service"]


@functools.cache
def shared_service() -> ModelService:
    """The session's shared service (built on the first call)."""
    return build_service(Settings())
