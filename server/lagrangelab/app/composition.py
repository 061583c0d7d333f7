"""The composition root: the one place a :class:`~.service.ModelService` is built and wired.

:func:`build_service` makes a service with the settings' limits. Nothing is registered on it:
what a model's structure calls for (its speeds, a floating planar body's commentary) is part of
the engine itself (``core/symbolic/speeds.py``, ``core/symbolic/planar_body.py``). The app
(``api/app.py: create_app``), the CLI (``lagrangelab derive``), ``python -m lagrangelab.lessons.loader
--derive`` and the standalone 3D scenes each call it; nothing else constructs the service, and
no module holds one. No web imports here.
"""

from __future__ import annotations

from lagrangelab.app.config import Settings, get_settings
from lagrangelab.app.service import ModelService
from lagrangelab.core.numeric.native import NativeCache

__all__ = ["build_service"]


def build_service(settings: Settings | None = None) -> ModelService:
    """A new service: posted models are held to ``settings.model_limits()``, one answer check to
    ``settings.check_timeout_s``, a built-in's derivation in a worker to
    ``settings.builtin_derive_timeout_s`` (a posted model's to the pool's ``derive_timeout_s``),
    a full answer to ``settings.max_answer_mb``;
    its numba-compiled simulation loops are kept in ``settings.jit_cache_path()`` (and compiled
    in a background process if ``jit_background``).

    ``settings`` defaults to the process-wide :func:`~.config.get_settings`. The worker pool is
    not started here: the app's lifespan starts it (``api/lifespan.py``) and hands it to
    :meth:`~.service.ModelService.use_pool`; without one, derivations run in the calling thread.
    """
    s = settings if settings is not None else get_settings()
    svc = ModelService()
    svc.set_limits(s.model_limits())
    svc.check_timeout_s = s.check_timeout_s
    svc.builtin_timeout_s = s.builtin_derive_timeout_s
    svc.max_answer_bytes = s.max_answer_bytes()
    svc.native = NativeCache(s.jit_cache_path(), background=s.jit_background)
    return svc
