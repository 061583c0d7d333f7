"""What the HTTP layer, the CLI and the 3D scene share: model resolution and caches.

Derivations are cached by model content (a SHA-256 of the model JSON), so asking twice for
the same model, built-in or custom, is a dictionary lookup; compiled numeric functions are
cached by model content and parameter values. No web imports here.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any, Callable

import sympy as sp

from .mechanics.builtin import builtin_data, builtin_ids
from .mechanics.derivation import Derivation, Step, derive_equations
from .mechanics.errors import ModelError
from .mechanics.model import Model, load_model, model_key
from .mechanics.numeric import NumericModel, compile_numeric
from .mechanics.serialize import derivation_json

__all__ = ["ModelService", "service"]


class _LRU(OrderedDict):
    def __init__(self, size: int) -> None:
        super().__init__()
        self.size = size

    def get_item(self, key: str) -> Any:
        if key in self:
            self.move_to_end(key)
            return self[key]
        return None

    def put(self, key: str, value: Any) -> None:
        self[key] = value
        self.move_to_end(key)
        while len(self) > self.size:
            self.popitem(last=False)


class ModelService:
    """Resolves ``"<id>"`` or a model dict, derives it once, compiles numerics once."""

    def __init__(self, cache_size: int = 256) -> None:
        self._derivations = _LRU(cache_size)
        self._json = _LRU(cache_size)
        self._numeric = _LRU(cache_size * 2)
        self._locks: dict[str, threading.Lock] = {}
        self._guard = threading.Lock()
        #: hooks that post-process a derivation of a given model name (e.g. the mobile robot)
        self.extensions: dict[str, Callable[[Derivation], None]] = {}
        #: model name -> function(request: dict) -> response dict, for models whose
        #: simulation takes its own inputs (the mobile robot's nu0/pose0)
        self.simulators: dict[str, Callable[[dict[str, Any]], dict[str, Any]]] = {}
        self._models = _LRU(cache_size)

    # ---- models ------------------------------------------------------------------------------
    def model_data(self, spec: Any, where: str = "model") -> dict[str, Any]:
        """The model JSON for a built-in id or a posted model dict."""
        if isinstance(spec, str):
            return builtin_data(spec)
        if isinstance(spec, dict):
            return spec
        raise ModelError("bad_shape", "'model' must be a built-in model id or a model object.", where)

    def load(self, spec: Any) -> tuple[str, Model]:
        """(content key, validated model) for a built-in id or a model dict (cached)."""
        raw_key = ("id:" + spec) if isinstance(spec, str) else model_key(spec) if isinstance(spec, dict) else None
        if raw_key is not None:
            hit = self._models.get_item(raw_key)
            if hit is not None:
                return hit
        data = self.model_data(spec)
        model = load_model(data)
        out = (model_key(model.data), model)
        self._models.put(raw_key, out)
        return out

    def list_models(self) -> list[dict[str, Any]]:
        out = []
        for mid in builtin_ids():
            data = builtin_data(mid)
            out.append({
                "id": mid,
                "title": data.get("title", mid),
                "summary": data.get("summary", ""),
                "coordinates": data["coordinates"],
                "parameters": data.get("parameters", {}),
            })
        return out

    # ---- derivations ---------------------------------------------------------------------------
    def _lock(self, key: str) -> threading.Lock:
        with self._guard:
            return self._locks.setdefault(key, threading.Lock())

    def cached(self, spec: Any) -> Derivation | None:
        """The cached derivation of ``spec`` if there is one (no work otherwise)."""
        key, _ = self.load(spec)
        return self._derivations.get_item(key)

    def derive(self, spec: Any, on_step: Callable[[Step], None] | None = None) -> Derivation:
        key, model = self.load(spec)
        hit = self._derivations.get_item(key)
        if hit is not None:
            if on_step is not None:
                for s in hit.steps:
                    on_step(s)
            return hit
        with self._lock(key):
            hit = self._derivations.get_item(key)
            if hit is None:
                hit = derive_equations(model, on_step=on_step)
                ext = self.extensions.get(model.name)
                if ext is not None:
                    ext(hit)
                self._derivations.put(key, hit)
            elif on_step is not None:
                for s in hit.steps:
                    on_step(s)
        return hit

    def put_derivation(self, spec: Any, d: Derivation) -> None:
        """Store a derivation computed elsewhere (e.g. in a worker process)."""
        key, _ = self.load(spec)
        self._derivations.put(key, d)

    def derive_json(self, spec: Any) -> dict[str, Any]:
        key, _ = self.load(spec)
        hit = self._json.get_item(key)
        if hit is None:
            hit = derivation_json(self.derive(spec))
            self._json.put(key, hit)
        return hit

    # ---- numerics --------------------------------------------------------------------------------
    def numeric(self, spec: Any, params: dict[str, float] | None = None) -> NumericModel:
        d = self.derive(spec)
        values = d.model.defaults(params)
        key = model_key(d.model.data) + repr(sorted((str(k), v) for k, v in values.items()))
        hit = self._numeric.get_item(key)
        if hit is None:
            hit = compile_numeric(d, values)
            self._numeric.put(key, hit)
        return hit


service = ModelService()

_ = sp
