"""A process beside a derivation worker that prints the derivation's steps the worker sends it.

A cold ``POST /api/derive`` is the derivation and then the printing of its answer (the LaTeX
and sympy text of every step): 0.2-0.7x the derivation on one core. On a machine with a second
core free, the steps already derived can be printed there while the next ones are derived
(:mod:`lagrangelab.app.print_ahead` decides which and when). The printer is forked from the
worker once, when the worker starts, and serves every job after: a fork per batch of steps
would mark the worker's whole heap copy-on-write again each time, and on the 2-core box the
worker then paid ~10,000 more page faults for the six-axis arm's three forks.

What goes between the two:

* a job's printers are sent as their recipe (:meth:`.forms.Printers.recipe`), and its steps in
  batches, each pickled by one :class:`pickle.Pickler` per job, so a subexpression two steps
  share is sent once (the six-axis arm's steps: 210 kB in 29 ms, unpickled there in 155 ms);
* each batch comes back as a :class:`~lagrangelab.core.output.printed_steps.PrintedSteps` (each
  step's JSON text and the texts of what it holds), which the worker adopts by position;
* both ways, the payload is an anonymous file (``memfd_create``) whose descriptor goes with a
  one-line header over a Unix socket pair, so neither process ever blocks on a full pipe and
  nothing is left on disk when either dies;
* :attr:`StepPrinter.claims`, a byte per step shared by both (0 free, 1 the printer's, 2 the
  worker's), says who prints it: the printer claims the steps of a job in order before printing
  each, the worker at the end claims the last ones back to the first the printer took, and
  prints them itself, so the two finish together (a step both claim at once is printed twice,
  to the same text: either is taken).

A printer that dies (killed, out of memory) reads as end-of-file: the worker prints what it had
sent, and the next job forks a new one. The printer dies with its worker (Linux's
``PR_SET_PDEATHSIG``).
"""

from __future__ import annotations

import contextlib
import io
import logging
import mmap
import os
import pickle
import select
import signal
import socket
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from lagrangelab.app.result_transfer import anonymous_file
from lagrangelab.core.output.forms import Printers
from lagrangelab.core.output.printed_steps import PrintedSteps, print_steps
from lagrangelab.core.symbolic import tree_pickle
from lagrangelab.core.symbolic.records import Step

__all__ = ["MAX_STEPS", "PrinterJob", "StepPrinter"]

log = logging.getLogger("lagrangelab.app.step_printer")

#: the most steps one job can send (a claim byte each); past it the worker prints the rest
MAX_STEPS = 4096
#: a step's claim: free, the printer's, the worker's
FREE, PRINTERS, WORKERS = 0, 1, 2


class StepPrinter:
    """The printer process of one worker: :meth:`job` starts a job (forking the process first
    when none runs), whose steps go to it by :meth:`PrinterJob.send`."""

    def __init__(self) -> None:
        self.pid: int | None = None
        self.claims = mmap.mmap(-1, MAX_STEPS)  # (anonymous and shared: the fork maps the same bytes)
        self._socket: socket.socket | None = None
        self.started = 0  #: how many printer processes were forked (the tests count them)

    def job(self, printers: Printers) -> PrinterJob | None:
        """A new job printing with printers like ``printers``; None when no printer can run."""
        if not self.start():
            return None
        self.claims[0:MAX_STEPS] = bytes(MAX_STEPS)  # (no job runs: the last one ended answered, or killed it)
        return PrinterJob(self) if self._post(b"job", pickle.dumps(printers.recipe(), protocol=pickle.HIGHEST_PROTOCOL)) else None

    def start(self) -> bool:
        """Fork the printer unless it runs; whether it does."""
        if self.pid is not None:
            return True
        if not hasattr(os, "fork") or not hasattr(socket, "send_fds"):
            return False
        mine, its = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        parent = os.getpid()
        try:
            pid = os.fork()
        except OSError as exc:  # (out of processes or memory: the worker prints everything)
            log.warning("could not fork a step printer: %s", exc)
            mine.close()
            its.close()
            return False
        if pid == 0:  # pragma: no cover - the printer (its coverage is not collected)
            mine.close()
            _serve(its, self.claims, parent)
        its.close()
        mine.setblocking(False)
        self.pid, self._socket = pid, mine
        self.started += 1
        return True

    def kill(self) -> None:
        """Stop the printer now (what it prints is not wanted); the next job forks another."""
        if self.pid is None:
            return
        with contextlib.suppress(OSError):
            os.kill(self.pid, signal.SIGKILL)
        with contextlib.suppress(ChildProcessError):
            os.waitpid(self.pid, 0)
        if self._socket is not None:
            self._socket.close()
        self.pid, self._socket = None, None

    def _post(self, header: bytes, payload: bytes) -> bool:
        """Send ``header`` with ``payload`` in a file of its own; False (and the printer
        stopped) when it is gone."""
        assert self._socket is not None
        try:
            _send(self._socket, header, payload)
        except OSError as exc:
            log.warning("the step printer is gone: %s", exc)
            self.kill()
            return False
        return True

    def _answers(self, block: bool) -> list[tuple[int, PrintedSteps | None]] | None:
        """The answers that have come, ``(first step, printed or None: failed)``; with ``block``
        at least one is waited for. None when the printer is gone."""
        assert self._socket is not None
        out: list[tuple[int, PrintedSteps | None]] = []
        while True:
            try:
                got = _receive(self._socket)
            except BlockingIOError:
                if out or not block:
                    return out
                select.select([self._socket], [], [])
                continue
            except OSError:
                got = None
            if got is None:
                self.kill()
                return None
            first, data = got
            out.append((int(first), pickle.loads(data) if data else None))


def _send(sock: socket.socket, header: bytes, payload: bytes) -> None:
    """``header`` and, as the descriptor of an anonymous file holding it, ``payload``."""
    fd = anonymous_file("lagrangelab-steps", [payload])
    try:
        socket.send_fds(sock, [header], [fd])
    finally:
        os.close(fd)


def _receive(sock: socket.socket) -> tuple[bytes, bytes] | None:
    """One header and its payload (empty when none came); None at the end (the other side
    closed). Raises BlockingIOError on a non-blocking socket when nothing has come."""
    header, fds, _, _ = socket.recv_fds(sock, 256, 1)
    if not fds:  # (every message carries one: none is the end)
        return None
    with os.fdopen(fds[0], "rb") as f:
        f.seek(0)
        return header, f.read()


@dataclass
class PrinterJob:
    """One derivation's steps sent to a :class:`StepPrinter` (one job at a time: a job ends
    with every batch answered, or with the printer killed); ``sent[i]`` is the step of claim ``i``."""

    printer: StepPrinter
    sent: list[Step] = field(default_factory=list)
    #: the batches not answered yet: first step → how many
    waiting: dict[int, int] = field(default_factory=dict)
    _buffer: io.BytesIO = field(default_factory=io.BytesIO)

    def __post_init__(self) -> None:
        self._pickler = tree_pickle.pickler(self._buffer)  # (its memo kept: what an earlier batch held is not sent again)

    def send(self, steps: list[Step]) -> bool:
        """Send ``steps`` to be printed (after those sent before); False when they were not."""
        first = len(self.sent)
        if self.printer.pid is None or first + len(steps) > MAX_STEPS:
            return False
        self._buffer.seek(0)
        self._buffer.truncate()
        self._pickler.dump(steps)
        if not self.printer._post(b"%d" % first, self._buffer.getvalue()):
            return False
        self.sent += steps
        self.waiting[first] = len(steps)
        return True

    def answers(self, block: bool) -> list[tuple[list[Step], PrintedSteps | None]]:
        """The batches printed since (``block``: every batch sent, waited for): each as the
        steps sent and what came back of them (None: the printer failed them, or is gone)."""
        out: list[tuple[list[Step], PrintedSteps | None]] = []
        while self.waiting:
            got = self.printer._answers(block) if self.printer.pid is not None else None
            if got is None:  # (gone: nothing more will come)
                out += [(self.sent[f:f + n], None) for f, n in self.waiting.items()]
                self.waiting.clear()
                break
            for first, printed in got:
                n = self.waiting.pop(first, None)
                if n is not None:  # (every answer is of this job's batches: one job at a time)
                    out.append((self.sent[first:first + n], printed))
            if not block:
                break
        return out

    def claim_from_the_end(self) -> Iterator[int]:
        """Claim for the worker, one at a time (each once the one before is printed), the steps
        sent and not yet claimed, from the last back to the first the printer has taken: their
        indices, from the last."""
        claims = self.printer.claims
        pending = sorted(i for f, n in self.waiting.items() for i in range(f, f + n))
        for i in reversed(pending):
            if claims[i] != FREE:
                return
            claims[i] = WORKERS
            yield i

    def close(self) -> None:
        """The job is over: a printer still printing for it is stopped."""
        if self.waiting:
            self.printer.kill()
            self.waiting.clear()


class _Feed:
    """What one job's unpickler reads: the batches as they arrive, one stream (so that its memo
    holds across them, as the worker's pickler's does)."""

    def __init__(self) -> None:
        self.buffer = io.BytesIO()
        self.unpickler = pickle.Unpickler(self.buffer)

    def load(self, data: bytes) -> Any:
        at = self.buffer.tell()
        self.buffer.seek(0, io.SEEK_END)
        self.buffer.write(data)
        self.buffer.seek(at)
        return self.unpickler.load()


def _serve(sock: socket.socket, claims: mmap.mmap, parent: int) -> None:  # pragma: no cover - the printer
    """The printer's loop: take a message, do what it says; never return into the worker's code."""
    code = 1
    try:
        _die_with_parent()
        if os.getppid() != parent:  # (it died before that)
            return
        from lagrangelab.core.symbolic.derivation import collector_paused

        printers: Printers | None = None
        feed: _Feed | None = None
        with collector_paused():
            while (got := _receive(sock)) is not None:
                header, data = got
                if header == b"job":
                    printers, feed = Printers.from_recipe(pickle.loads(data)), _Feed()
                    continue
                answer = b""
                if printers is not None and feed is not None:
                    answer = _print_batch(feed, data, printers, claims, int(header))
                    if not answer:
                        feed = None  # (its stream is broken: the job's later batches fail too)
                _send(sock, header, answer)
        code = 0
    except BaseException:  # noqa: BLE001 - the worker prints the steps itself
        pass
    finally:
        os._exit(code)


def _print_batch(feed: _Feed, data: bytes, printers: Printers, claims: mmap.mmap, first: int) -> bytes:  # pragma: no cover - the printer
    """Print one batch, each step claimed first: what was printed, pickled; empty when it
    failed. A batch whose first step the worker took is not read (nor is any after it)."""
    def take(i: int) -> bool:
        if claims[first + i] != FREE:
            return False
        claims[first + i] = PRINTERS
        return True

    try:
        printed = print_steps(feed.load(data), printers, take) if claims[first] == FREE else PrintedSteps({}, [], [], [])
        return pickle.dumps(printed, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as exc:  # noqa: BLE001 - the worker prints them
        log.warning("the step printer could not print a batch: %s", exc)
        return b""


def _die_with_parent() -> None:  # pragma: no cover - runs in the printer
    """Ask Linux to kill this process when the worker dies (a worker past its time limit is
    killed, and its printer must not live on); elsewhere it ends at its inbox's end."""
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
