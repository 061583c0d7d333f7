"""A derivation's answer printed in a second worker while the first derives it.

Printing the answer (the LaTeX and sympy text of every expression of every step) costs about
as much CPU as the derivation itself (planar arms: 0.7-1.4× it), and it used to follow it in the
same worker: a cold ``POST /api/derive`` took derivation + printing. When another worker is idle
(:meth:`~.workers.WorkerPool.spare`), :func:`derive_and_print` has the deriving worker stream
each completed step (``derive_job`` with ``printed=False``) and the other print it
(:func:`print_step_job`) while later steps are derived; once the derivation is done, the
printing worker is sent it, pickled, and prints what is left (:func:`print_rest_job`: the
whole answer, every expression the steps showed found in its printers' memo: 3-25 ms for
planar n = 2..5, 50 ms for the six-axis arm). The answer is the same text, byte for byte, as one
worker's (the same printers on the same expressions; the workers share a hash seed).

The printing worker keeps the derivation with its display forms (:meth:`~.workers.WorkerContext.keep`)
as the deriving one does, so either can print its parts or check answers later. If the
printing worker fails, the answer is printed as before, where the derivation is (the caller's
fallback). No web imports here.
"""

from __future__ import annotations

import pickle
import queue
import threading
from collections.abc import Callable
from typing import Any

from lagrangelab.core.errors import ModelError

__all__ = ["derive_and_print", "print_rest_job", "print_step_job"]


# ---- inside the printing worker ------------------------------------------------------------


def print_step_job(worker: Any, key: str, model: bytes | None, step: Any, detail: str) -> None:
    """Print ``step`` (a :class:`~lagrangelab.core.symbolic.records.Step`) into the display forms
    kept under ``key``: made from ``model`` (the pickled validated model) with the first step."""
    from lagrangelab.core.output.outline import Display
    from lagrangelab.core.output.serialize import Printers

    display = worker.derivations.get(key)
    if display is None or display.derivation is not None:
        if model is None:
            raise KeyError(key)
        display = Display(Printers.for_model(pickle.loads(model)))
        worker.keep(key, display)
    display.step(step, detail)


def print_rest_job(worker: Any, key: str, derivation: bytes, detail: str) -> tuple[bytes, dict[str, int]]:
    """The answer's text with ``detail`` of the pickled ``derivation``, printed with the display
    forms its steps were printed into (kept under ``key``; new ones if there are none), and
    ``work``: what was printed (``serialized`` or ``outlined``)."""
    from lagrangelab.core.output.outline import Display
    from lagrangelab.core.output.serialize import Printers

    d = pickle.loads(derivation)
    display = worker.derivations.get(key)
    if display is None or display.derivation is not None:
        display = Display(Printers.for_model(d.model))
    display.derivation = d
    worker.keep(key, display)
    text = display.text(detail)
    return text, dict(display.work)


# ---- in the server -------------------------------------------------------------------------


def derive_and_print(pool: Any, derive_job: Callable[..., Any], key: str, validated: bytes, detail: str,
                     timeout_s: float | None,
                     on_step: Callable[[Any], None] | None) -> tuple[bytes | None, bytes, dict[str, int]] | None:
    """``(answer, pickled derivation, work)`` of the validated model (pickled, ``validated``),
    derived by ``derive_job`` in one worker of ``pool`` and printed in another as its steps
    complete; ``on_step`` gets each step too. None when no second worker is idle (nothing
    done); the answer None when the printing worker failed (the caller prints it where the
    derivation is). The deriving worker's errors are raised as :meth:`~.workers.WorkerPool.run` raises them."""
    with pool.spare() as printer:
        if printer is None:
            return None
        steps: queue.Queue[Any] = queue.Queue()
        failed: list[BaseException] = []

        def print_steps() -> None:
            model: bytes | None = validated
            while (step := steps.get()) is not None:
                if failed:
                    continue
                try:
                    printer.run(print_step_job, (key, model, step, detail))
                    model = None
                except ModelError as err:  # (the answer is printed by the caller instead)
                    failed.append(err)

        def forward(kind: str, data: Any) -> None:
            if kind == "step":
                steps.put(data)
                if on_step is not None:
                    on_step(data)

        thread = threading.Thread(target=print_steps, name="lagrangelab-step-printer", daemon=True)
        thread.start()
        try:
            _, blob, work = pool.run(derive_job, (key, validated, ("step",), detail, False),
                                     timeout_s=timeout_s, on_message=forward)
        finally:
            steps.put(None)
            thread.join()
        if failed:
            return None, blob, work
        try:
            text, printed = printer.run(print_rest_job, (key, blob, detail))
        except ModelError:
            return None, blob, work
    return text, blob, work | printed
