"""What the HTTP layer, the CLI and the 3D scene share: model resolution and caches.

Derivations are cached by model content (a SHA-256 of the model JSON), so asking twice for
the same model, built-in or custom, is a dictionary lookup; compiled numeric functions are
cached by model content and parameter values. No web imports here.

Each piece of a derivation's work is done once: the server validates a posted model once
(:meth:`ModelService.load`) and sends the worker the validated model, pickled; the worker prints
the derivation JSON once and pickles the derivation once; the server keeps those bytes (the
answer and the pickle; the API gzips a cached answer once, ``api/compression.py``), unpickles the
derivation only when something needs the object (a simulation, a scene) and sends the same
pickle to a worker that checks answers.
:attr:`ModelService.stats` counts each (``validated``, ``derivations`` run here or in a worker,
``serialized`` (an answer printed as its text, never dumped again from a parsed form), ``pickled``,
``unpickled``; ``outlined``: an outline printed,
``parts``: a deferred part printed): work done, not time taken; a cache hit adds to none of them.

An outline (``detail="outline"``, :mod:`lagrangelab.core.output.outline`) is printed where the
derivation is, instead of the full answer; the full answer and each deferred part are printed
later, when first asked for, where the derivation lives: the worker that keeps it (another is
sent the pickle), or here without a pool. Each is kept, so nothing is printed twice.

There is no shared instance: :func:`lagrangelab.app.composition.build_service` builds one for the
app, the CLI and the standalone 3D scenes.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import pickle
import threading
import time
from collections.abc import Callable
from typing import Any

from lagrangelab.app.lru import LRU
from lagrangelab.app.newton_euler import NewtonEulerAnswers
from lagrangelab.app.priority import Priority
from lagrangelab.app.workers import WorkerPool, check_job, derive_job, display_job
from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.builtin import builtin_data, builtin_ids, workbench_model
from lagrangelab.core.model.model import (
    DEFAULT_MODEL_LIMITS,
    Model,
    ModelLimits,
    load_model,
    model_key,
)
from lagrangelab.core.numeric.compiled import NumericModel, compile_numeric
from lagrangelab.core.numeric.native import NativeCache, warm_numba
from lagrangelab.core.numeric.tree_path import warm_tree_kernels
from lagrangelab.core.output.answer_size import AnswerLimit, AnswerTooLarge
from lagrangelab.core.output.outline import Display
from lagrangelab.core.output.serialize import Printers
from lagrangelab.core.symbolic import tree_pickle
from lagrangelab.core.symbolic.check import CheckResult, check_answer
from lagrangelab.core.symbolic.derivation import (
    Derivation,
    Step,
    collector_paused,
    derive_equations,
)
from lagrangelab.core.symbolic.extensions import COORDINATES, simulator_forms

__all__ = ["ModelService"]

log = logging.getLogger("lagrangelab")



def _megabytes(n: int) -> str:
    """``n`` bytes as a message says it (1 MB = 10**6 bytes): ``927 MB``, ``2.5 MB``, ``50 kB``."""
    if n >= 10**7:
        return f"{n / 1e6:.0f} MB"
    return f"{n / 1e6:.1f} MB" if n >= 10**6 else f"{n / 1e3:.0f} kB"


class ModelService:
    """Resolves ``"<id>"`` or a model dict, derives it once, compiles numerics once."""

    def __init__(self, cache_size: int = 256) -> None:
        self._derivations = LRU(cache_size)
        self._json = LRU(cache_size)
        self._numeric = LRU(cache_size * 2)
        self._numeric_keys = LRU(cache_size * 8)
        self._checks = LRU(4096)
        #: the Newton-Euler answers, cached like the derivations
        self.newton_euler = NewtonEulerAnswers(self)
        self._locks: dict[str, threading.Lock] = {}
        self._guard = threading.Lock()
        #: requests' derivations before the warming's (:meth:`warm`, :meth:`background`)
        self.priority = Priority()
        self._models = LRU(cache_size)
        self._failures = LRU(cache_size)
        self._bytes = LRU(cache_size)
        self._blobs = LRU(cache_size)
        self._outlines = LRU(cache_size)
        self._parts = LRU(cache_size * 16)
        #: by model key and limit (_check_slot), the full answer's check against
        #: max_answer_bytes once made: False (within it) or the AnswerTooLarge refusal
        self._answer_checks = LRU(cache_size)
        #: without a pool, the display forms (and printers' memos) of the last few derivations
        #: (with a pool, the workers keep them)
        self._displays = LRU(8)
        #: how often each piece of work was done (see the module's docstring)
        self.stats = {"validated": 0, "derivations": 0, "serialized": 0, "pickled": 0, "unpickled": 0,
                      "outlined": 0, "parts": 0}
        #: seconds a worker may spend checking one answer
        self.check_timeout_s = 10.0
        #: seconds a worker may spend deriving a built-in (trusted files; None: the pool's limit,
        #: which is meant for posted models)
        self.builtin_timeout_s: float | None = None
        #: seconds a model that hit the time or memory limit is refused without a new try
        self.failure_ttl_s = 300.0
        #: the worker pool derivations run in (None: in the calling thread); see use_pool
        self.pool: WorkerPool | None = None
        #: limits for posted models (see set_limits)
        self.limits: ModelLimits = DEFAULT_MODEL_LIMITS
        #: the largest full answer (``detail`` ``full``) printed, bytes as estimated from the
        #: derivation's structure before printing (None: no limit; build_service sets the
        #: settings' ``max_answer_mb``); past it ``too_large``, the outline never refused
        self.max_answer_bytes: int | None = None
        #: where the numba-compiled simulation loops are kept (build_service sets the settings')
        self.native = NativeCache(None)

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
            hit = self._models.get(raw_key)
            if hit is not None:
                return hit
        data = self.model_data(spec)  # refuses anything but an id or a dict: raw_key is set below
        model = load_model(data) if isinstance(spec, str) else load_model(data, self.limits)
        self._count("validated")
        out = (model_key(model.data), model)
        assert raw_key is not None
        self._models.put(raw_key, out)
        return out

    def _loaded(self, spec: Any) -> tuple[str, Model] | None:
        """The cached (key, model) of ``spec`` if it was loaded before; never parses anything."""
        if isinstance(spec, str):
            return self._models.get("id:" + spec)
        if isinstance(spec, dict):
            return self._models.get(model_key(spec))
        return None

    def cached_json_bytes(self, spec: Any, detail: str = "full") -> bytes | None:
        """The derivation JSON of ``spec`` (``detail``: ``full`` or ``outline``) when it is
        already cached, else None (no work done): lets the event loop answer the hot path
        without a thread hop."""
        hit = self._loaded(spec)
        return None if hit is None else self._texts(detail).get(hit[0])

    def _texts(self, detail: str) -> LRU:
        return self._outlines if detail == "outline" else self._bytes

    def cached_numeric(self, spec: Any, params: dict[str, float] | None = None) -> NumericModel | None:
        """The compiled numerics of ``spec`` at default parameters when already cached, else None."""
        if params:
            return None
        hit = self._loaded(spec)
        if hit is None:
            return None
        return self._numeric.get(self._numeric_key(hit[0], hit[1], None, COORDINATES))

    def list_models(self) -> list[dict[str, Any]]:
        """The built-ins in teaching order; ``workbench`` marks the one the workbench opens with."""
        out = []
        start = workbench_model()
        for mid in builtin_ids():
            data = builtin_data(mid)
            out.append({
                "id": mid,
                "title": data.get("title", mid),
                "summary": data.get("summary", ""),
                "coordinates": data["coordinates"],
                "parameters": data.get("parameters", {}),
                "workbench": mid == start,
            })
        return out

    # ---- derivations ---------------------------------------------------------------------------
    def _lock(self, key: str) -> threading.Lock:
        with self._guard:
            return self._locks.setdefault(key, threading.Lock())

    def _count(self, name: str, k: int = 1) -> None:
        with self._guard:
            self.stats[name] += k

    def cached(self, spec: Any) -> Derivation | None:
        """The cached derivation of ``spec`` if there is one (no derivation otherwise)."""
        key, _ = self.load(spec)
        return self._derivation(key)

    def derive(
        self,
        spec: Any,
        on_step: Callable[[Step], None] | None = None,
        on_step_json: Callable[[dict[str, Any] | bytes], None] | None = None,
    ) -> Derivation:
        """The derivation of ``spec``, computed once per model content (see :meth:`ensure`)."""
        key = self.ensure(spec, on_step, on_step_json)
        d = self._derivation(key)
        if d is None:  # evicted since (a full cache under load): derive it again
            d = self._derivation(self.ensure(spec))
        assert d is not None
        return d

    def ensure(
        self,
        spec: Any,
        on_step: Callable[[Step], None] | None = None,
        on_step_json: Callable[[dict[str, Any] | bytes], None] | None = None,
        detail: str = "full",
    ) -> str:
        """The content key of ``spec``, once its derivation is cached (derived now if it was not).

        With a worker pool (:meth:`use_pool`, started by the app) the work runs in a worker
        process under the pool's time and memory limits (``ModelError`` ``timeout`` or
        ``too_large`` past them); without one it runs in the calling thread. ``on_step`` gets
        each completed step, ``on_step_json`` its JSON form, as they complete: a dict, or the
        compact JSON text (bytes) a worker printed it as (all at once for a cached derivation,
        from its cached JSON: nothing is printed again). A model that
        exceeded a limit is refused again at once for a few minutes instead of being derived again.
        ``detail`` (``full`` or ``outline``): which answer a cold derivation prints, and the
        form of the streamed steps.
        """
        key, model = self.load(spec)
        if not self._has(key):
            self.priority.turn()  # (background work waits while a request derives)
            with self._lock(key):
                if not self._has(key):
                    self._refuse_recent_failure(key)
                    try:
                        limits = None if isinstance(spec, str) else self.limits
                        with self.priority.deriving():
                            self._compute(key, model, limits, on_step, on_step_json, detail)
                        return key
                    except ModelError as err:
                        if err.code in ("timeout", "too_large") and not getattr(err, "transient", False):
                            self._failures.put(key, (time.monotonic(), err))
                        raise
        self._replay(key, on_step, on_step_json, detail)
        return key

    def _has(self, key: str) -> bool:
        return key in self._derivations or key in self._blobs

    def _derivation(self, key: str) -> Derivation | None:
        """The derivation object of ``key``: unpickled from the worker's bytes the first time."""
        d = self._derivations.get(key)
        if d is None:
            blob = self._blobs.get(key)
            if blob is None:
                return None
            with collector_paused():  # unpickling rebuilds every node of the derivation
                d = pickle.loads(blob)
            self._count("unpickled")
            self._derivations.put(key, d)
        return d

    def _replay(self, key: str, on_step: Callable[[Step], None] | None,
                on_step_json: Callable[[dict[str, Any] | bytes], None] | None, detail: str = "full") -> None:
        if on_step is not None:
            d = self._derivation(key)
            for s in d.steps if d is not None else []:
                on_step(s)
        if on_step_json is not None:
            for sj in self._json_of(key, detail=detail)["steps"]:
                on_step_json(sj)

    def _refuse_recent_failure(self, key: str) -> None:
        failed = self._failures.get(key)
        if failed is not None:
            when, err = failed
            if time.monotonic() - when < self.failure_ttl_s:
                raise ModelError(err.code, err.message + " (This model failed in the same way a moment ago.)", err.where)
            self._failures.pop(key, None)

    def _compute(self, key: str, model: Model, limits: ModelLimits | None, on_step: Callable[[Step], None] | None,
                 on_step_json: Callable[[dict[str, Any] | bytes], None] | None, detail: str = "full") -> None:
        self._count("derivations")
        pool = self.pool
        if pool is None:
            display = Display(Printers.for_model(model))
            # (a streamed full answer is printed now, its steps first: estimated as they come)
            limit = AnswerLimit.of(model, detail, self.max_answer_bytes) if on_step_json is not None else None

            def both(step: Step) -> None:
                if on_step is not None:
                    on_step(step)
                if on_step_json is not None and (limit is None or limit.step(step)):  # (none past the limit)
                    on_step_json(display.step(step, detail))

            display.derivation = d = derive_equations(model, on_step=both if (on_step or on_step_json) else None)
            self._derivations.put(key, d)
            self._displays.put(key, display)
            if limit is not None:
                self._answer_checks.put(self._check_slot(key), limit.check(d) or False)
            if (on_step_json is not None or detail != "full") and not self._answer_checks.get(self._check_slot(key)):
                self._text(key, detail)  # its steps are printed: the rest now, with the same printers
            return
        stream = tuple(n for n, cb in (("step", on_step), ("step_json", on_step_json)) if cb is not None)

        def forward(kind: str, data: Any) -> None:
            if kind == "step" and on_step is not None:
                on_step(data)
            elif kind == "step_text" and on_step_json is not None:  # (a step's JSON text, printed ahead)
                on_step_json(data)  # (as it is: not parsed here to be dumped again by the stream)

        timeout_s = self.builtin_timeout_s if limits is None else None  # limits None: a built-in
        validated = tree_pickle.dumps(model)
        most = self.max_answer_bytes if detail == "full" else None
        answer, blob, work = pool.run(derive_job, (key, validated, stream, detail, most), timeout_s=timeout_s,
                                      on_message=forward, key=key)
        for name, k in work.items():
            self._count(name, k)
        if isinstance(answer, AnswerTooLarge):
            self._answer_checks.put(self._check_slot(key), answer)
        else:
            self._texts(detail).put(key, answer)
            if most is not None:
                self._answer_checks.put(self._check_slot(key), False)
        self._blobs.put(key, blob)

    def _check_slot(self, key: str) -> str:
        """Where the check of ``key``'s full answer against the current limit is kept."""
        return f"{key}|{self.max_answer_bytes}"

    def _refuse_large_answer(self, key: str) -> None:
        """``ModelError`` ``too_large`` when the full answer of the derived ``key`` was found past
        :attr:`max_answer_bytes` (its derivation stays cached: the outline is printed from it)."""
        refused = self._answer_checks.get(self._check_slot(key))
        if refused:
            raise ModelError(
                "too_large",
                f"The full answer of this derivation would be about {_megabytes(refused.estimated_bytes)} of JSON, "
                f"over this server's limit of {_megabytes(refused.limit_bytes)} for one answer; ask for "
                "\"detail\": \"outline\": every step, each large expression by its size and summary, "
                "printed on demand by POST /api/derive/part.",
                "detail",
            )

    def _text(self, key: str, detail: str) -> bytes:
        """The answer's text with ``detail`` of the derived ``key``: cached, or printed once
        where the derivation is (:meth:`_display`)."""
        cache = self._texts(detail)
        hit = cache.get(key)
        if hit is None:
            if detail == "full":
                self._refuse_large_answer(key)
            hit = self._display(key, detail, None)
            if isinstance(hit, AnswerTooLarge):
                self._answer_checks.put(self._check_slot(key), hit)
                self._refuse_large_answer(key)
            cache.put(key, hit)
        return hit

    def _display(self, key: str, detail: str, path: str | None) -> Any:
        """A display form of the derived ``key`` (its text with ``detail``, or with ``path`` that
        part), printed where the derivation lives: the worker that keeps it (another is sent its
        pickle) or, without a pool, here. What was printed is counted."""
        if self.pool is None:
            display = self._displays.get(key)
            if display is None:
                d = self._derivation(key)
                if d is None:
                    raise KeyError(key)
                display = Display.of(d)
                self._displays.put(key, display)
            done = display.derivation
            unchecked = done is not None and path is None and self._answer_checks.get(self._check_slot(key)) is None
            limit = AnswerLimit.of(done.model, detail, self.max_answer_bytes) if unchecked else None
            with collector_paused():  # (printing allocates as much as deriving, as in a worker)
                if limit is not None:
                    refused = limit.check(done)  # (estimated before anything is printed)
                    if refused is not None:
                        return refused
                before = dict(display.work)
                result = display.text(detail) if path is None else display.part(path)
            work = {k: v - before.get(k, 0) for k, v in display.work.items()}
        else:
            unchecked = detail == "full" and path is None and self._answer_checks.get(self._check_slot(key)) is None
            most = self.max_answer_bytes if unchecked else None
            try:
                result, work = self.pool.run(display_job, (key, None, detail, path, most), key=key)
            except ModelError as err:
                if getattr(err, "exception_name", "") != "KeyError":
                    raise  # (a KeyError: this worker does not keep the derivation)
                result, work = self.pool.run(display_job, (key, self._blob(key), detail, path, most), key=key)
        for name, k in work.items():
            if k:
                self._count(name, k)
        return result

    def _blob(self, key: str) -> bytes:
        """The pickled derivation of the derived ``key``: the worker's bytes, or pickled here once."""
        blob = self._blobs.get(key)
        if blob is None:
            d = self._derivation(key)
            if d is None:
                raise KeyError(key)
            blob = tree_pickle.dumps(d)
            self._count("pickled")
            self._blobs.put(key, blob)
        return blob

    def _json_of(self, key: str, spec: Any = None, detail: str = "full") -> dict[str, Any]:
        """The derivation JSON of ``key``, in full or its outline, parsed once (``spec`` derives
        it when it is not cached)."""
        slot = key if detail == "full" else f"{key}#{detail}"
        hit = self._json.get(slot)
        if hit is None:
            if spec is not None:
                self.ensure(spec, detail=detail)
            hit = json.loads(self._text(key, detail))
            self._json.put(slot, hit)
        return hit

    def derive_json(self, spec: Any, detail: str = "full") -> dict[str, Any]:
        """The derivation of ``spec`` in the contract's JSON form (cached), in full or its outline."""
        key, _ = self.load(spec)
        return self._json_of(key, spec, detail)

    def derive_json_bytes(self, spec: Any, detail: str = "full") -> bytes:
        """:meth:`derive_json` as UTF-8 JSON text, cached (what ``POST /api/derive`` sends)."""
        key, _ = self.load(spec)
        hit = self._texts(detail).get(key)
        if hit is None:
            self.ensure(spec, detail=detail)
            hit = self._text(key, detail)
        return hit

    def derive_part(self, spec: Any, path: str) -> Any:
        """One part of the derivation of ``spec`` in full (a ``deferred`` path of its outline, or
        ``steps/<id>``), printed once and cached; a cold model is derived (its outline printed,
        never its full answer). ``ModelError`` ``bad_shape`` at ``path`` for any other path."""
        key, _ = self.load(spec)
        hit = self._parts.get(f"{key}|{path}")
        if hit is None:
            self.ensure(spec, detail="outline")
            hit = self._display(key, "outline", path)
            self._parts.put(f"{key}|{path}", hit)
        return hit

    def derivation_blob(self, spec: Any) -> bytes:
        """The pickled derivation of ``spec`` (what a worker that needs the derivation is sent):
        the worker's own bytes, or pickled here once for a derivation made without a pool."""
        return self._blob(self.ensure(spec))

    # ---- checking answers ---------------------------------------------------------------------------
    def check_answer(self, spec: Any, target: Any, answer: Any, values: dict[str, float] | None = None) -> CheckResult:
        """Check a student's ``answer`` for ``target`` of the derivation of ``spec`` (with
        ``values`` substituted into the target: a student's variant of an exercise).

        With a pool this runs in a worker under :attr:`check_timeout_s` (an answer whose
        comparison would expand for minutes is a 422 ``timeout``); the worker keeps the
        derivation (the one that derived it already has it), so it travels at most once per
        worker and model, as the bytes the deriving worker pickled.

        Results are remembered by (model content, target, answer text, values): a class sends
        the same right answer and the same few wrong ones again and again, and each took a
        worker tens of milliseconds of sympy (fifty students answering at once queued behind two
        workers for most of a second). A refusal (a parse error, a timeout) is not remembered.
        """
        memo = json.dumps([self.load(spec)[0], target, answer, sorted(values.items()) if values else None], default=str)
        hit = self._checks.get(memo)
        if hit is None:
            hit = self._check_in_worker(spec, target, answer, values)
            self._checks.put(memo, hit)
        return dataclasses.replace(hit)  # (the caller's own copy)

    def _check_in_worker(self, spec: Any, target: Any, answer: Any, values: dict[str, float] | None) -> CheckResult:
        """:meth:`check_answer` without the memo: in the pool when there is one."""
        if self.pool is None:
            return check_answer(self.derive(spec), target, answer, values)
        key = self.ensure(spec)
        message = (f"Checking this answer took longer than {self.check_timeout_s:g} s; "
                   "write it in a simpler (factored) form.")
        try:
            try:
                return self.pool.run(check_job, (key, None, target, answer, values), timeout_s=self.check_timeout_s,
                                     key=key)
            except ModelError as err:
                if getattr(err, "exception_name", "") != "KeyError":
                    raise  # (a KeyError: this worker has not seen the derivation yet)
            blob = self.derivation_blob(spec)
            return self.pool.run(check_job, (key, blob, target, answer, values), timeout_s=self.check_timeout_s,
                                 key=key)
        except ModelError as err:
            if err.code == "timeout" and not getattr(err, "transient", False):
                raise ModelError("timeout", message, "answer") from None
            raise

    # ---- limits and workers -----------------------------------------------------------------------
    def use_pool(self, pool: WorkerPool | None) -> None:
        """Run derivations in ``pool`` from now on (None: in the calling thread)."""
        self.pool = pool

    def set_limits(self, limits: ModelLimits) -> None:
        """Validate posted (custom) models against ``limits``; built-ins are always accepted."""
        self.limits = limits
        self._models.clear()

    def background(self) -> Any:
        """A context in which this thread's derivations are background work: each starts only
        when no request's derivation is running (:class:`~lagrangelab.app.priority.Priority`)."""
        return self.priority.background()

    def warm(self, model_ids: list[str] | None = None) -> dict[str, float]:
        """Derive the built-in models now (seconds each), as background work (:meth:`background`:
        each waits while a request derives); failures are logged, not raised. With a
        compiled-loop cache, numba's first use (about 0.5 s) is done first, so that the first
        long simulation loads its compiled loop instead of running the Python one; the recursive
        path's kernels (:mod:`.tree_path`) are loaded from numba's disk cache (compiled, the
        first time on a machine), so that a tree model's first run is fast."""
        out: dict[str, float] = {}
        with self.background():  # (the kernels too wait their turn: they take this process's GIL and a core)
            if self.native.directory is not None:
                self.priority.turn()
                out["numba"] = warm_numba()
            self.priority.turn()
            out["tree_kernels"] = warm_tree_kernels()  # (the recursive path's kernels: loaded, or compiled once per machine)
            for mid in model_ids if model_ids is not None else builtin_ids():
                t0 = time.perf_counter()
                try:
                    self.derive_json_bytes(mid)
                    out[mid] = time.perf_counter() - t0
                except Exception as exc:  # noqa: BLE001 - warming is best effort
                    log.warning("could not warm %s: %s", mid, exc)
        return out

    # ---- numerics --------------------------------------------------------------------------------
    def numeric(self, spec: Any, params: dict[str, float] | None = None, speeds: bool = False, *,
                form: str | None = None) -> NumericModel:
        """The numeric model of ``spec`` at ``params`` in the form called ``form`` (one of
        ``extensions.simulator_forms(d)``; default its coordinates, ``speeds`` for its speeds)."""
        d = self.derive(spec)
        form = form or ("speeds" if speeds else COORDINATES)
        if form not in simulator_forms(d):
            raise ModelError("bad_shape", f"This model declares no {form}.", f"model.{form}")
        key = self._numeric_key(self.load(spec)[0], d.model, params, form)
        hit = self._numeric.get(key)
        if hit is None:
            hit = compile_numeric(d, d.model.defaults(params), form, native=self.native)
            self._numeric.put(key, hit)
        return hit

    def _numeric_key(self, content_key: str, model: Model, params: dict[str, float] | None, form: str) -> str:
        """The cache key of the numerics of ``d`` (content ``content_key``) at ``params`` in ``form``:
        the parameter values in full (the defaults with the overrides, validated), so that an
        override equal to its default finds the same numerics. Made once per (model, overrides,
        form) and remembered: printing the parameters' names cost more than the rest of an
        evaluate request (80 µs of its 300)."""
        memo = f"{content_key}|{sorted(params.items()) if params else ''}|{form}"  # (no sympy printing)
        key = self._numeric_keys.get(memo)
        if key is None:
            values = model.defaults(params)  # (refuses an unknown or unphysical override)
            key = content_key + repr(sorted((str(k), v) for k, v in values.items())) + ("" if form == COORDINATES else f"|{form}")
            self._numeric_keys.put(memo, key)
        return key


