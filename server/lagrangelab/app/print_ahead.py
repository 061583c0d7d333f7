"""Printing a derivation's completed steps beside the deriving worker, while it derives on.

A cold ``POST /api/derive`` is the derivation and then the printing of its answer (the LaTeX
and sympy text of every expression of every step): 0.2-0.7x the derivation on one core. On a
machine with a second core free, the steps already derived can be printed beside the steps
still to come, by the worker's printer process (:mod:`lagrangelab.app.step_printer`, forked
once when the worker starts): each batch of completed steps is sent to it, and what it printed
comes back as the steps' JSON texts and the texts of what they hold
(:mod:`lagrangelab.core.output.printed_steps`), which the worker's printers adopt; the worker
prints only the rest.

At the end the two share the steps sent and not printed yet: the printer prints them from the
first on, the worker from the last back, each claiming a step before printing it, until they
meet (the derivation's last steps come in a burst: the six-axis arm's fourteen last within
120 ms of its 720).

A batch is sent once the steps waiting for one took :data:`MIN_STEP_SECONDS` of CPU to derive,
and only while a core is free (:func:`core_free`, the printer's own counted as free when it is
busy with this job): a printer that has to share the worker's core slows the derivation by as
much as it prints (measured on the 2-core box at load 2-2.6 with forks, the way before: the
derivation in the worker took 0.85 s against 0.67 s without for planar n = 6, 0.76 against 0.56
s for the six-axis arm). Without a printer (no ``os.fork``, a printer that could not be forked or
failed, a job outside a worker) the worker prints every step itself: the answer is the same
bytes either way.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable

from lagrangelab.app.step_printer import PrinterJob, StepPrinter
from lagrangelab.core.output.forms import Printers
from lagrangelab.core.output.printed_steps import PrintedSteps, adopt, step_text
from lagrangelab.core.symbolic.records import Step

__all__ = ["MIN_STEP_SECONDS", "PrintAhead", "core_free"]

log = logging.getLogger("lagrangelab.app.print_ahead")

#: a batch is sent once the completed steps waiting for one took this much CPU to derive (CPU,
#: not the clock, so that a loaded machine does not send more batches)
MIN_STEP_SECONDS = 0.01


class PrintAhead:
    """Feed it each completed step in the derivation's order (:meth:`add`), and each step as soon
    as it is computed, before the steps shown ahead of it (:meth:`ready`: printed then, by the
    printer, while those are derived); :meth:`finish` gives the steps' JSON texts by id once the
    derivation is done, ``printers`` having adopted the texts of what they hold."""

    def __init__(self, printers: Printers, printer: StepPrinter | None = None, min_step_seconds: float | None = None,
                 on_printed: Callable[[bytes], None] | None = None) -> None:
        self.printers = printers
        self.printer = printer
        self.min_step_seconds = MIN_STEP_SECONDS if min_step_seconds is None else min_step_seconds
        #: called with each step's JSON text as soon as it and every step before it are printed
        #: (a stream's events); the first step is printed here at once, not held for the printer
        self.on_printed = on_printed
        self.printed: dict[str, bytes] = {}
        self._steps: dict[str, Step] = {}  # (the step each text is of)
        self._order: list[Step] = []  # (every step added, in order)
        self._sent = 0  # (how many of them went to on_printed)
        self.batches = 0  #: how many batches went to the printer (the tests count them)
        self._waiting: list[Step] = []
        self._queued: list[Step] = []  # (every step queued for printing: added or ready)
        self._job: PrinterJob | None = None
        self._since = time.process_time()  # (when the waiting steps began: this process's CPU)
        self._stopped = False

    def add(self, step: Step) -> None:
        """A step has been derived, in order: send it (with those waiting) to the printer when it
        pays (a step :meth:`ready` had is not queued again)."""
        if self._stopped:
            return
        self._order.append(step)
        if self.on_printed is not None and len(self._order) == 1 and not self._had(step):
            self._queued.append(step)
            self._done(step, step_text(step, self.printers))
            self._send()
            return
        if self._had(step):
            self._send()  # (it may have been printed already)
        else:
            self._queue(step)
        self._print_ahead_when_it_pays()

    def ready(self, step: Step) -> None:
        """A step has been computed before a step shown ahead of it: send it (with those
        waiting) to the printer when it pays; :meth:`add` hands it on in its turn."""
        if not self._stopped and not self._had(step):
            self._queue(step)
            self._print_ahead_when_it_pays()

    def _had(self, step: Step) -> bool:
        return any(s is step for s in self._queued)

    def _queue(self, step: Step) -> None:
        """Wait for a batch (a step made again replaces the one of its id waiting)."""
        self._queued.append(step)
        self._waiting = [s for s in self._waiting if s.id != step.id] + [step]

    def _print_ahead_when_it_pays(self) -> None:
        if self._job is not None:
            self._take(self._job.answers(block=False), None)
        now = time.process_time()
        if self._waiting and now - self._since >= self.min_step_seconds and self._batch(self._waiting):
            self._waiting, self._since = [], now

    def _batch(self, steps: list[Step]) -> bool:
        """Send ``steps`` to the printer as a batch if a core is free for it (its own counted
        as free while it is busy with this job's steps); whether they were sent. A printer that
        cannot take them is not asked again: every step is printed here from then on."""
        if self.printer is None or not core_free(mine=self._job is not None and bool(self._job.waiting)):
            return False
        if self._job is None:
            self._job = self.printer.job(self.printers)
        if self._job is not None and self._job.send(steps):
            self.batches += 1
            return True
        self.printer = None
        return False

    def finish(self, steps: list[Step]) -> dict[str, bytes]:
        """The derivation is done (``steps``: its steps): send the steps not sent yet as a last
        batch (:meth:`_shared`; or print them here), print here the last ones of those sent and
        not printed yet (while the printer prints the first), take
        the printer's, and give the JSON text of each of ``steps`` printed, by id (a step the
        derivation made again, on trees after a ring failed, is not the one printed: it is left
        out)."""
        shown = {id(s) for s in steps}  # (a step ready from a derivation given up is not printed)
        waiting, self._waiting = [step for step in self._waiting if id(step) in shown], []
        here = [] if self._shared(waiting) else [(step, step_text(step, self.printers)) for step in waiting]
        job = self._job
        if job is not None:
            mine: set[int] = set()
            for i in job.claim_from_the_end():  # (each claimed once the one after it is printed)
                mine.add(id(job.sent[i]))
                if id(job.sent[i]) in shown:
                    here.append((job.sent[i], step_text(job.sent[i], self.printers)))
            self._take(job.answers(block=True), shown, mine)
            self.close()
        for step, text in here:
            self._done(step, text)
        self._send()
        return {s.id: self.printed[s.id] for s in steps if self._steps.get(s.id) is s}

    def _shared(self, steps: list[Step]) -> bool:
        """Send the steps left at the end to the printer as one last batch, so that the two
        print them together (it from the first on, the worker from the last back) instead of
        the worker alone while the printer has nothing to do; whether they were sent. Sent when
        there are two or more and a core is free for the printer (a small model's last steps
        come in a burst shorter than :data:`MIN_STEP_SECONDS`: planar n = 2's last fourteen in
        8 ms)."""
        return len(steps) >= 2 and self._batch(steps)

    def stop(self) -> None:
        """Print nothing more (the answer the steps were for will not be made: its size is past
        the server's limit): the printer's work for it is stopped, the waiting steps dropped,
        and :meth:`add` does nothing from now on."""
        self._stopped = True
        self._waiting = []
        self.close()

    def close(self) -> None:
        """Stop the printer's work for these steps if any is left (a derivation that failed)."""
        if self._job is not None:
            self._job.close()
            self._job = None

    def _take(self, answers: list[tuple[list[Step], PrintedSteps | None]], shown: set[int] | None,
              mine: frozenset[int] | set[int] = frozenset()) -> None:
        """Adopt what the printer printed of each batch; with ``shown`` (at the end), print here
        the steps of ``shown`` it left (failed), unless claimed here (``mine``)."""
        for sent, printed in answers:
            taken = [s for s in sent if printed is not None and s.id in printed.texts]
            if printed is None:  # (nothing more is sent to it for these steps)
                log.warning("the step printer failed a batch of %d steps", len(sent))
                self.printer = None
            else:
                texts = adopt(self.printers, taken, printed)
                for step in taken:  # (a step given up is left out by finish, by identity)
                    self._done(step, texts[step.id])
            took = {id(s) for s in taken}
            left = [s for s in sent if id(s) not in took and id(s) not in mine]
            if shown is None:
                self._waiting = left + self._waiting
            else:
                for step in left:
                    if id(step) in shown:
                        self._done(step, step_text(step, self.printers))
        self._send()

    def _done(self, step: Step, text: bytes) -> None:
        self.printed[step.id] = text
        self._steps[step.id] = step

    def _send(self) -> None:
        """Give on_printed the steps printed since, in order, up to the first not printed yet."""
        if self.on_printed is None:
            return
        while self._sent < len(self._order) and self._steps.get(self._order[self._sent].id) is self._order[self._sent]:
            self.on_printed(self.printed[self._order[self._sent].id])
            self._sent += 1


def core_free(mine: bool = False) -> bool:
    """Whether a core is free for the printer now: fewer tasks running than this process may
    use (Linux's ``/proc/loadavg``, whose fourth field counts the tasks running at this instant,
    this one among them, and with ``mine`` the printer busy with this job's steps); True where
    that cannot be read."""
    try:
        with open("/proc/loadavg", "rb") as f:
            running = int(f.read().split()[3].split(b"/")[0])
        cores = len(os.sched_getaffinity(0))
    except (OSError, ValueError, IndexError, AttributeError):
        return True
    return running - int(mine) < cores
