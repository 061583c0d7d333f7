"""The Newton-Euler answers of a :class:`~lagrangelab.app.service.ModelService`: the recursion's
steps, τ(q, q̇, q̈), its agreement with M q̈ + C q̇ + g and the operation counts, computed in the
service's worker pool (under a derivation's time limit; a built-in under the built-ins' limit)
and cached by model content and parameter values. No web imports here."""

from __future__ import annotations

import json
from typing import Any, Protocol

from lagrangelab.app.lru import LRU
from lagrangelab.app.workers import WorkerPool
from lagrangelab.core.model.records import Model
from lagrangelab.core.output.newton_euler_json import newton_euler_job, newton_euler_json
from lagrangelab.core.symbolic.newton_euler import refusal
from lagrangelab.core.symbolic.records import Derivation

__all__ = ["NewtonEulerAnswers"]


class _Service(Protocol):
    """What the answers use of a :class:`~lagrangelab.app.service.ModelService` (a protocol: the
    service owns its answers, this module needs nothing of it)."""

    pool: WorkerPool | None
    builtin_timeout_s: float | None

    def load(self, spec: Any) -> tuple[str, Model]: ...
    def derive(self, spec: Any) -> Derivation: ...
    def derivation_blob(self, spec: Any) -> bytes: ...


class NewtonEulerAnswers:
    """The Newton-Euler answers of one service, at most ``size`` kept (least recently used out)."""

    def __init__(self, service: _Service, size: int = 64) -> None:
        self.service = service
        self._cache = LRU(size)

    def answer(self, spec: Any, params: dict[str, float] | None) -> dict[str, Any]:
        """The JSON answer of ``POST /api/derive/newton-euler`` for ``spec`` at ``params``; a model
        that is not a kinematic tree of inertia and gravity, or a bad parameter, is refused before
        any work."""
        service = self.service
        key, model = service.load(spec)
        err = refusal(model)
        if err is not None:
            raise err
        model.defaults(params)
        cache_key = key + json.dumps(params or {}, sort_keys=True)
        hit = self._cache.get(cache_key)
        if hit is not None:
            return hit
        if service.pool is None:
            d = service.derive(spec)
            out = newton_euler_json(d, d.model.defaults(params))
        else:
            timeout = service.builtin_timeout_s if isinstance(spec, str) else None
            out = service.pool.run(newton_euler_job, (service.derivation_blob(spec), params), timeout_s=timeout)
        self._cache.put(cache_key, out)
        return out
