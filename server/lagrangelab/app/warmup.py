"""Warming a derivation worker: the first model it is sent finds the code paths of a job
already taken (their lazy imports, sympy's first uses, the process's pages its own).

:func:`warm_up` runs a derivation job (:func:`lagrangelab.app.jobs.derive_job`: the model
unpickled, derived, its steps printed as they complete, the answer printed and the derivation
pickled) on a one-joint arm, in full and as a streamed outline, and then forgets it and clears
sympy's cache, so no expression of the warm-up is kept. It runs at this module's import (the
last of ``workers.PRELOAD``: under the ``forkserver`` start method, once in the fork server) and
again in every worker before it says it is ready (:func:`warm_worker`): a fork shares the fork
server's memory until it writes to it, and a cold worker's first job wrote to ~500 pages of it
(a reference count is a write), each fault a copy, and used fresh memory: 3-6 ms more CPU for a
two-link arm's first derivation than for its second. It ends with a collection, so that a job
does not start with one due, and ``gc.freeze()``: the modules and what they hold are left out
of every later collection (and a fork's collections do not write to their pages). Best effort: a failure is logged and the
worker starts cold.
"""

from __future__ import annotations

import gc
import logging
import os
import pickle
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lagrangelab.app.step_printer import StepPrinter

__all__ = ["warm_printer", "warm_up", "warm_worker", "warmed_here"]

log = logging.getLogger("lagrangelab.app.warmup")

_warmed_in: int | None = None  # (the process the last warm-up ran in)


def warm_up() -> None:
    """Run a derivation job on ``planar_arm(1)`` (full; outline, streamed), forget it, then
    clear sympy's cache."""
    global _warmed_in
    try:
        _derive_and_forget(None, 1, outline=True)
        gc.freeze()  # (what is alive now lives as long as the process: no collection walks it again)
    except Exception as exc:  # noqa: BLE001 - warming is best effort
        log.warning("the worker warm-up failed: %s", exc)
    _warmed_in = os.getpid()


def warm_printer(printer: StepPrinter) -> None:
    """Fork the worker's step printer and run a derivation job on ``planar_arm(2)`` with it:
    after the fork every page of the worker's heap is copy-on-write, and the pages a job writes
    to are made its own here, once, not in its first job. Best effort."""
    try:
        if printer.start():
            _derive_and_forget(printer, 2, outline=False)
    except Exception as exc:  # noqa: BLE001 - warming is best effort
        log.warning("warming the step printer failed: %s", exc)


def _derive_and_forget(printer: StepPrinter | None, links: int, outline: bool) -> None:
    """A derivation job on ``planar_arm(links)`` in full (and with ``outline`` as a streamed
    outline) with ``printer``; then the derivation forgotten, sympy's cache cleared and the
    garbage collected."""
    from sympy.core.cache import clear_cache

    from lagrangelab.app.jobs import WorkerContext, derive_job
    from lagrangelab.core.model.builtin import planar_arm
    from lagrangelab.core.model.model import load_model

    model = pickle.dumps(load_model(planar_arm(links)), protocol=pickle.HIGHEST_PROTOCOL)
    worker = WorkerContext(_Dropped(), printer)
    derive_job(worker, "warm-up", model, ())
    if outline:
        derive_job(worker, "warm-up-outline", model, ("step_json",), "outline")
    worker.derivations.clear()
    clear_cache()
    gc.collect()


def warm_worker() -> None:
    """:func:`warm_up` in this worker process, unless it already ran here (``spawn``: at the
    import)."""
    if not warmed_here():
        warm_up()


def warmed_here() -> bool:
    """Whether the last warm-up ran in this process (a worker: after its fork)."""
    return _warmed_in == os.getpid()


class _Dropped:
    """A connection that drops what the job sends (its progress messages)."""

    def send(self, message: Any) -> None:
        """Drop ``message``."""


warm_up()
