"""What a derivation worker runs (:mod:`lagrangelab.app.workers`): its context, which keeps
the derivations it derived or was sent, and the jobs, module-level functions ``fn(worker, *args)``
pickled by reference. No web imports here.
"""

from __future__ import annotations

import contextlib
import pickle
from collections import Counter
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lagrangelab.app.step_printer import StepPrinter

__all__ = ["WorkerContext", "check_job", "derive_job", "display_job"]

#: derivations a worker keeps for checking answers (most recent last)
KEPT_DERIVATIONS = 32
#: derivations a worker keeps with their printers' memos (the most recent ones)
_MEMOS_KEPT = 4


class WorkerContext:
    """What a job gets inside a worker process: call it to send a progress message; it keeps the
    derivations it derived or was sent, by model key, each with its display forms (a
    :class:`~lagrangelab.core.output.outline.Display`: the most recent last, at most
    :data:`KEPT_DERIVATIONS`)."""

    def __init__(self, conn: Any, printer: StepPrinter | None = None) -> None:
        self._conn = conn
        self.derivations: dict[str, Any] = {}
        #: the worker's :class:`~lagrangelab.app.step_printer.StepPrinter` (None: the job prints
        #: every step itself)
        self.printer = printer

    def __call__(self, kind: str, data: Any) -> None:
        """Forward ``(kind, data)`` to the caller's ``on_message``."""
        self._conn.send(("msg", kind, data))

    def keep(self, key: str, display: Any) -> None:
        """Remember ``display`` (a derivation's Display) under ``key`` as the most recent; forget
        the oldest past the size, and the printers' memos of all but the :data:`_MEMOS_KEPT`
        most recent (a large derivation's memos hold every printed subexpression)."""
        self.derivations.pop(key, None)
        self.derivations[key] = display
        while len(self.derivations) > KEPT_DERIVATIONS:
            self.derivations.pop(next(iter(self.derivations)))
        older = list(self.derivations.values())[:-_MEMOS_KEPT]
        if older:
            older[-1].forget_memos()  # (the ones before it were forgotten when they were here)

    def held(self, key: str, blob: bytes | None) -> Any:
        """The Display of ``key``: kept, or made from ``blob`` (the pickled derivation) and kept;
        ``KeyError`` when neither (the caller then sends the blob)."""
        from lagrangelab.core.output.outline import Display
        from lagrangelab.core.symbolic.derivation import collector_paused

        display = self.derivations.get(key)
        if display is None:
            if blob is None:
                raise KeyError(key)
            with collector_paused():  # unpickling rebuilds every node of the derivation
                display = Display.of(pickle.loads(blob))
        self.keep(key, display)
        return display


def derive_job(worker: WorkerContext, key: str, model: bytes, stream: tuple[str, ...],
               detail: str = "full", max_answer_bytes: int | None = None) -> tuple[Any, bytes, dict[str, int]]:
    """Derive a model in the worker: ``(answer, derivation, work)``.

    ``model`` is the pickled :class:`~lagrangelab.core.model.model.Model` the server has
    validated (it is not parsed or validated again here). ``answer`` is the derivation JSON as
    ``POST /api/derive`` sends it with ``detail`` (``full`` or ``outline``: compact UTF-8 text,
    printed once, with the printers the streamed steps used), ``derivation`` the pickled
    :class:`~lagrangelab.core.symbolic.records.Derivation` (pickled once: the server keeps the
    bytes, unpickles them only when it needs the object, and sends the same bytes to a worker
    that checks answers); ``work`` counts what the job did (``serialized`` or ``outlined``,
    ``pickled``). The worker keeps the derivation and its display forms under ``key`` for
    checking answers and printing the rest (:meth:`WorkerContext.keep`, :func:`display_job`).

    ``max_answer_bytes`` (with ``detail`` ``full``): the full answer's estimated size
    (:class:`~lagrangelab.core.output.answer_size.AnswerLimit`) past which it is not printed:
    ``answer`` is then an :class:`~lagrangelab.core.output.answer_size.AnswerTooLarge`, and the
    derivation is kept and returned as always (an outline asked for next is printed from it).
    Once the steps alone are past the limit, no more of them are printed (nor streamed).

    ``stream`` names the progress messages wanted: ``"step"`` sends each completed
    :class:`~lagrangelab.core.symbolic.derivation.Step`, ``"step_json"`` its JSON form (for
    server-sent events), as ``("step_text", <its JSON text>)`` (in an outline, the step's
    outline) once printed: by the worker's printer process (:mod:`lagrangelab.app.print_ahead`)
    while the next steps are derived.
    Everything a model's structure calls for (its speeds, a floating planar body's commentary)
    is part of the derivation itself, so nothing needs to travel with the job.
    """
    from lagrangelab.app.print_ahead import PrintAhead
    from lagrangelab.core.output.answer_size import AnswerLimit
    from lagrangelab.core.output.outline import Display
    from lagrangelab.core.output.serialize import Printers
    from lagrangelab.core.symbolic import tree_pickle
    from lagrangelab.core.symbolic.derivation import collector_paused, derive_equations

    loaded = pickle.loads(model)
    display = Display(Printers.for_model(loaded))  # what the streamed steps print, the JSON reuses
    # the steps printed by the printer process while the next ones are derived (streamed as
    # their texts, "step_text", once printed)
    texts = (lambda text: worker("step_text", text)) if "step_json" in stream else None
    ahead = PrintAhead(display.printers_for(detail), worker.printer, on_printed=texts)
    limit = AnswerLimit.of(loaded, detail, max_answer_bytes)

    def on_step(step: Any) -> None:
        if "step" in stream:
            worker("step", step)
        if limit is None or limit.step(step):
            ahead.add(step)
        else:  # (the answer will not be printed: neither will its steps)
            ahead.stop()

    # (a step computed before those shown ahead of it is printed then; past the limit, or when
    # the derivation fails, the printer's work for it is stopped)
    with collector_paused(), contextlib.closing(ahead):  # printing and pickling the derivation allocate as much as deriving it
        display.derivation = d = derive_equations(loaded, on_step=on_step, on_ready=ahead.ready)
        refused = limit.check(d) if limit is not None else None
        if refused is None:
            display.printed[detail] = ahead.finish(d.steps)
        else:
            ahead.stop()
        worker.keep(key, display)
        answer = refused if refused is not None else display.text(detail)
        pickled = tree_pickle.dumps(d)
    return answer, pickled, dict(display.work) | {"pickled": 1}


def display_job(worker: WorkerContext, key: str, derivation: bytes | None, detail: str,
                path: str | None = None, max_answer_bytes: int | None = None) -> tuple[Any, dict[str, int]]:
    """A display form of a derivation the worker keeps (or is sent, pickled, as for
    :func:`check_job`): the answer's text with ``detail`` (``full``, ``outline``), or with
    ``path`` the full JSON of that part. ``(result, work)``: ``work`` counts what was printed
    now (nothing already printed is printed again). The full answer is first estimated against
    ``max_answer_bytes`` (when given): past it, ``result`` is an
    :class:`~lagrangelab.core.output.answer_size.AnswerTooLarge` and nothing is printed. (The
    worker runs every job with the collector paused: printing allocates as much as deriving.)"""
    from lagrangelab.core.output.answer_size import AnswerLimit

    display = worker.held(key, derivation)
    limit = AnswerLimit.of(display.derivation.model, detail, max_answer_bytes) if path is None else None
    refused = limit.check(display.derivation) if limit is not None else None
    if refused is not None:
        return refused, {}
    before = Counter(display.work)
    result = display.text(detail) if path is None else display.part(path)
    return result, dict(display.work - before)


def check_job(worker: WorkerContext, key: str, derivation: bytes | None, target: Any, answer: Any,
              values: dict[str, float] | None = None) -> Any:
    """Check a student's answer against a derivation in the worker (``CheckResult``).

    Comparing an answer such as ``(q1 + q2 + m1 + ...)**64`` with the derived expression can
    expand for minutes; here the pool's time limit ends it. ``derivation`` is the pickled
    derivation, or None when this worker should already hold ``key`` (then ``KeyError`` asks
    the caller to send it); the worker keeps it (:meth:`WorkerContext.keep`).
    """
    from lagrangelab.core.symbolic.check import check_answer

    d = worker.held(key, derivation).derivation
    return check_answer(d, target, answer, values)
