"""Printing a derivation's completed steps in a fork of the deriving process, while it derives on.

A cold ``POST /api/derive`` is the derivation and then the printing of its answer (the LaTeX
and sympy text of every expression of every step): 0.2-0.7x the derivation on one core. On a
machine with a second core free, the steps already derived can be printed beside the steps
still to come. A fork of the deriving worker holds the steps as they are (nothing is pickled to
get them there: the fork shares the process's memory, copied on write), prints them with
printers like the worker's, writes what it printed to a file and exits; the worker takes the
steps' JSON texts and the texts of what they hold (:mod:`lagrangelab.core.output.printed_steps`)
and prints only the rest. One fork runs at a time; steps completed meanwhile wait for the next
one, or, at the end, are printed by the worker while the last fork finishes.

At the end the two also share the last fork's steps: the fork prints them from the first on,
the worker from the last back, each claiming a step in a byte of memory both map (0 free, 1 the
fork's, 2 the worker's) before printing it, until they meet. (The derivation's last steps come
in a burst: the six-axis arm's fourteen last steps within 120 ms of its 720, then printed by one
fork for 475 ms while the worker waited.) A step both claim at once is printed twice, to the
same text: either is taken.

A fork costs the worker about 1.5 ms to make and then 5-25 ms of page faults (every page of the
heap it writes to again, a reference count, is copied: 1,300-3,000 pages a fork), so a fork is
made only once the steps waiting for one took :data:`MIN_STEP_SECONDS` of CPU to derive (a
two-link arm's whole derivation takes 25 ms, its printing 10: it makes none), and only while a
core is free (:func:`core_free`): a fork that has to share the worker's core slows the
derivation by as much as it prints (measured on the 2-core box at load 2-2.6, cold POSTs on two
servers in turn: the derivation in the worker took 0.85 s with forks against 0.67 s without for
planar n = 6, 0.76 against 0.56 s for the six-axis arm). Where ``os.fork`` is missing, or a fork fails or dies,
the worker prints those steps itself: the answer is the same bytes either way.
"""

from __future__ import annotations

import contextlib
import logging
import mmap
import os
import pickle
import signal
import tempfile
import time
from collections.abc import Callable
from typing import IO

from lagrangelab.core.output.forms import Printers
from lagrangelab.core.output.printed_steps import PrintedSteps, adopt, print_steps, step_text
from lagrangelab.core.symbolic.records import Step

__all__ = ["MIN_STEP_SECONDS", "PrintAhead", "core_free"]

log = logging.getLogger("lagrangelab.app.print_ahead")

#: a fork is made once the completed steps waiting for one took this much CPU to derive (CPU,
#: not the clock, so that a loaded machine does not make more forks)
MIN_STEP_SECONDS = 0.05


#: a step's claim (a byte of a fork's ``claims``): free, the fork's, the worker's
_FREE, _FORKS, _WORKERS = 0, 1, 2


class _Fork:
    """One forked process printing ``steps``, its answer in ``out``; ``claims``, shared with it,
    says which of them each process took (:data:`_FORKS`, :data:`_WORKERS`)."""

    def __init__(self, pid: int, steps: list[Step], out: IO[bytes], claims: mmap.mmap) -> None:
        self.pid, self.steps, self.out, self.claims = pid, steps, out, claims

    def close(self) -> None:
        self.out.close()
        self.claims.close()


class PrintAhead:
    """Feed it each completed step in the derivation's order (:meth:`add`), and each step as soon
    as it is computed, before the steps shown ahead of it (:meth:`ready`: printed then, in a fork,
    while those are derived); :meth:`finish` gives the steps' JSON texts by id once the derivation
    is done, ``printers`` having adopted the texts of what they hold."""

    def __init__(self, printers: Printers, min_step_seconds: float | None = None,
                 on_printed: Callable[[bytes], None] | None = None) -> None:
        self.printers = printers
        self.min_step_seconds = MIN_STEP_SECONDS if min_step_seconds is None else min_step_seconds
        #: called with each step's JSON text as soon as it and every step before it are printed
        #: (a stream's events); the first step is printed here at once, not held for a fork
        self.on_printed = on_printed
        self.printed: dict[str, bytes] = {}
        self._steps: dict[str, Step] = {}  # (the step each text is of)
        self._order: list[Step] = []  # (every step added, in order)
        self._sent = 0  # (how many of them went to on_printed)
        self.forks = 0  #: how many forks were made (the tests count them)
        self._waiting: list[Step] = []
        self._queued: list[Step] = []  # (every step queued for printing: added or ready)
        self._fork: _Fork | None = None
        self._can_fork = hasattr(os, "fork")
        self._since = time.process_time()  # (when the waiting steps began: this process's CPU)
        self._stopped = False

    def add(self, step: Step) -> None:
        """A step has been derived, in order: print it (with those waiting) in a fork when it pays
        (a step :meth:`ready` had is not queued again)."""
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
        self._fork_when_it_pays()

    def ready(self, step: Step) -> None:
        """A step has been computed before a step shown ahead of it: print it (with those
        waiting) in a fork when it pays; :meth:`add` hands it on in its turn."""
        if not self._stopped and not self._had(step):
            self._queue(step)
            self._fork_when_it_pays()

    def _had(self, step: Step) -> bool:
        return any(s is step for s in self._queued)

    def _queue(self, step: Step) -> None:
        """Wait for a fork (a step made again replaces the one of its id waiting)."""
        self._queued.append(step)
        self._waiting = [s for s in self._waiting if s.id != step.id] + [step]

    def _fork_when_it_pays(self) -> None:
        if self._fork is not None and not self._collect(block=False):
            return
        now = time.process_time()
        if self._waiting and self._can_fork and now - self._since >= self.min_step_seconds and core_free():
            self._start(self._waiting)
            self._waiting, self._since = [], now

    def finish(self, steps: list[Step]) -> dict[str, bytes]:
        """The derivation is done (``steps``: its steps): print here the steps no fork took
        (while the last fork runs), take the fork's, and give the JSON text of each of ``steps``
        printed, by id (a step the derivation made again, on trees after a ring failed, is not
        the one printed: it is left out)."""
        shown = {id(s) for s in steps}  # (a step ready from a derivation given up is not printed)
        here = [(step, step_text(step, self.printers)) for step in self._waiting if id(step) in shown]
        self._waiting = []
        if self._fork is not None:
            here += self._share_last_fork()
            self._collect(block=True)
            for step in self._waiting:  # (a fork that failed: its steps come before those above)
                if id(step) in shown:
                    self._done(step, step_text(step, self.printers))
            self._waiting = []
        for step, text in here:
            self._done(step, text)
        self._send()
        return {s.id: self.printed[s.id] for s in steps if self._steps.get(s.id) is s}

    def stop(self) -> None:
        """Print nothing more (the answer the steps were for will not be made: its size is past
        the server's limit): the running fork is killed and reaped, the waiting steps dropped,
        and :meth:`add` does nothing from now on."""
        self._stopped = True
        self._waiting = []
        fork, self._fork = self._fork, None
        if fork is None:
            return
        with contextlib.suppress(OSError):
            os.kill(fork.pid, signal.SIGKILL)
        with contextlib.suppress(ChildProcessError):
            os.waitpid(fork.pid, 0)
        fork.close()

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

    # ---- the fork ---------------------------------------------------------------------------
    def _start(self, steps: list[Step]) -> None:
        out = tempfile.TemporaryFile()  # noqa: SIM115 - closed when the fork is collected
        claims = mmap.mmap(-1, len(steps))  # (anonymous and shared: the fork writes to the same bytes)
        parent = os.getpid()
        try:
            pid = os.fork()
        except OSError as exc:  # (out of processes or memory: print here)
            log.warning("could not fork to print steps: %s", exc)
            out.close()
            claims.close()
            self._can_fork = False
            self._waiting = steps + self._waiting
            return
        if pid == 0:  # pragma: no cover - the fork (its coverage is not collected)
            _print_and_exit(steps, self.printers, out, parent, claims)
        self.forks += 1
        self._fork = _Fork(pid, steps, out, claims)

    def _share_last_fork(self) -> list[tuple[Step, bytes]]:
        """Print the running fork's steps from the last back, each claimed first, until one the
        fork has claimed (it prints from the first on): the steps printed here, in order."""
        fork = self._fork
        assert fork is not None
        done: list[tuple[Step, bytes]] = []
        for i in range(len(fork.steps) - 1, -1, -1):
            if fork.claims[i] != _FREE:
                break
            fork.claims[i] = _WORKERS
            done.append((fork.steps[i], step_text(fork.steps[i], self.printers)))
        return done[::-1]

    def _collect(self, block: bool) -> bool:
        """Take the running fork's texts if it is done (``block``: wait for it); whether it is."""
        fork = self._fork
        assert fork is not None
        pid, status = os.waitpid(fork.pid, 0 if block else os.WNOHANG)
        if pid == 0:
            return False
        self._fork = None
        printed: PrintedSteps | None = None
        if os.waitstatus_to_exitcode(status) == 0:
            fork.out.seek(0)
            with contextlib.suppress(Exception):
                printed = pickle.loads(fork.out.read())
        # (the steps claimed here are printed by finish; the others, when the fork failed, too)
        left = [s for i, s in enumerate(fork.steps) if fork.claims[i] != _WORKERS
                and (printed is None or s.id not in printed.texts)]
        fork.close()
        if printed is None:
            log.warning("a fork printing steps failed (status %s)", status)
        else:
            taken = [s for s in fork.steps if s.id in printed.texts]
            texts = adopt(self.printers, taken, printed)
            for step in taken:
                self._done(step, texts[step.id])
        self._waiting = left + self._waiting
        self._send()
        return True


def core_free() -> bool:
    """Whether a core is free for a fork now: fewer tasks running than this process may use
    (Linux's ``/proc/loadavg``, whose fourth field counts the tasks running at this instant,
    this one among them); True where that cannot be read."""
    try:
        with open("/proc/loadavg", "rb") as f:
            running = int(f.read().split()[3].split(b"/")[0])
        cores = len(os.sched_getaffinity(0))
    except (OSError, ValueError, IndexError, AttributeError):
        return True
    return running < cores


def _print_and_exit(steps: list[Step], printers: Printers, out: IO[bytes], parent: int,  # pragma: no cover - runs in the fork
                    claims: mmap.mmap) -> None:
    """In the fork: print ``steps`` from the first on, each claimed in ``claims`` first, up to
    one the worker has claimed; write the result to ``out`` and exit (0 when written), never
    returning into the worker's code."""
    code = 1

    def take(i: int) -> bool:
        if claims[i] != _FREE:
            return False
        claims[i] = _FORKS
        return True

    try:
        _die_with_parent()
        if os.getppid() != parent:  # (it died before that)
            return
        out.write(pickle.dumps(print_steps(steps, printers, take), protocol=pickle.HIGHEST_PROTOCOL))
        out.flush()
        code = 0
    except BaseException:  # noqa: BLE001 - the worker prints the steps itself
        pass
    finally:
        os._exit(code)


def _die_with_parent() -> None:  # pragma: no cover - runs in the fork
    """Ask Linux to kill this fork when the worker dies (a worker past its time limit is
    killed, and its fork must not print on); elsewhere the fork ends when it has printed."""
    with contextlib.suppress(Exception):
        import ctypes
        import signal

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
