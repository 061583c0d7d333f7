"""Worker processes for heavy symbolic work, with a time and a memory limit per job.

A derivation of a student's model can take minutes or exhaust memory (a 9-link arm, or
``(q1 + q2)**60`` in a centre of mass). It must not hold the server's GIL or threads, so it
runs in a separate process:

* each worker is a ``multiprocessing`` process (``forkserver`` context, so a replacement is a
  fork of a process that has already imported sympy; ``spawn`` where there is no forkserver),
  talking to the server over its own :func:`multiprocessing.Pipe`: the job goes in, progress
  messages (``("step", ...)``) and the pickled result come out (its large bytes beside the
  pickle, in an anonymous file whose descriptor goes over the pipe: :mod:`.result_transfer`);
* the worker sets ``RLIMIT_AS`` (address space) on itself, so an allocation past the limit
  raises :class:`MemoryError` in the worker and the server answers ``too_large``;
* the server side waits with :meth:`Connection.poll` (which releases the GIL) until the job's
  deadline; past it the worker is killed (SIGKILL) and replaced, and the caller gets a
  :class:`~lagrangelab.core.errors.ModelError` ``timeout``;
* a worker says ``("ready",)`` once it has imported :data:`PRELOAD` (the last of which runs a
  derivation job on a one-joint model, :mod:`lagrangelab.app.warmup`) and run that warm-up
  again in its own process, so the first real job finds sympy's and the printers' code paths
  warm and the pages they write to its own; :meth:`WorkerPool.start` waits for it, so a started
  pool answers its first job at once instead of making it wait for the imports;
* a job runs with the cyclic garbage collector paused until its answer is sent; the worker
  collects after that, off the request's path.

A pipe per worker, rather than one shared queue, is deliberate: killing a process while it
writes to a shared ``multiprocessing.Queue`` can leave the queue's lock held forever, while a
killed worker's pipe simply reads as closed.

Jobs (:mod:`lagrangelab.app.jobs`) are module-level functions ``fn(worker, *args)`` (pickled by reference). ``worker`` is the
process's :class:`WorkerContext`: ``worker(kind, data)`` forwards a progress message to the caller's
``on_message``, and it holds what the process keeps between jobs (the derivations sent for
checking answers); the worker loop builds it, no module does. No web imports here.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import multiprocessing as mp
import os
import pickle
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from lagrangelab.app import result_transfer
from lagrangelab.app.jobs import KEPT_DERIVATIONS, WorkerContext, check_job, derive_job, display_job
from lagrangelab.core.errors import ModelError

__all__ = ["PRELOAD", "WorkerContext", "WorkerPool", "check_job", "derive_job", "display_job"]

log = logging.getLogger("lagrangelab.app.workers")

#: Modules the forkserver imports once, so that every forked worker starts warm.
PRELOAD = ["lagrangelab.app.workers", "lagrangelab.app.jobs", "lagrangelab.core.symbolic.derivation", "lagrangelab.core.output.outline",
           "lagrangelab.core.symbolic.check", "lagrangelab.app.warmup"]

#: Environment of the worker processes: one BLAS thread (less address space, no
#: oversubscription of a small machine) and a fixed hash seed, so that every replica prints
#: the same derivation in the same term order.
WORKER_ENV = {"PYTHONHASHSEED": "0", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

_EXIT_OUT_OF_MEMORY = 3
#: seconds :meth:`WorkerPool.start` waits for each worker's imports (a loaded machine)
READY_TIMEOUT_S = 120.0
_OOM_PREFIX = "The derivation needs more memory"


# ---------------------------------------------------------------------------------------------
# inside a worker


def _limit_memory(memory_mb: int) -> None:
    if memory_mb <= 0:
        return
    try:
        import resource

        limit = int(memory_mb) * 1024 * 1024
        _, hard = resource.getrlimit(resource.RLIMIT_AS)
        if hard != resource.RLIM_INFINITY:
            limit = min(limit, hard)
        resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    except (ImportError, ValueError, OSError) as exc:  # pragma: no cover - non-POSIX
        print(f"lagrangelab worker: no memory limit ({exc})", file=sys.stderr)


def _worker_main(conn: Any, memory_mb: int) -> None:
    """Serve jobs from ``conn`` until it closes or a ``None`` job arrives."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is for the server, which stops us
    _limit_memory(memory_mb)
    for name in PRELOAD:
        __import__(name)
    from lagrangelab.app.step_printer import StepPrinter
    from lagrangelab.app.warmup import warm_printer, warm_worker

    warm_worker()  # (a fork's own pages and memory for a job's code paths, before it is ready)
    printer = StepPrinter()
    worker = WorkerContext(conn, printer)
    warm_printer(printer)
    try:
        conn.send_bytes(pickle.dumps(("ready",)))
    except (OSError, EOFError):
        return
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        gc.disable()  # (until the answer is sent: see _collect_after_job)
        try:
            if not _serve_one(conn, worker, job):
                return
        finally:
            gc.enable()
        _collect_after_job()


def _serve_one(conn: Any, worker: WorkerContext, job: Any) -> bool:
    """Run ``job`` and send its answer (or its error); False when the worker must stop."""
    buffers: list[pickle.PickleBuffer] = []  # (a result's large bytes, sent beside its pickle: result_transfer)
    try:
        fn, args = job
        result = fn(worker, *args)
        payload, buffers = result_transfer.dumps(("ok", result))
    except ModelError as err:
        payload = pickle.dumps(("model_error", err.code, err.message, err.where))
    except MemoryError:
        _report_and_exit(conn, ("model_error", "too_large", _OOM_PREFIX + " than this server allows a model.", "model"))
        return False
    except RecursionError:
        payload = pickle.dumps(("model_error", "too_large", "The expressions are nested too deeply to process.", "model"))
    except Exception as exc:  # noqa: BLE001 - reported to the caller as a 422
        payload = pickle.dumps(("error", type(exc).__name__, str(exc)[:300]))
    try:
        result_transfer.send(conn, payload, buffers)
    except MemoryError:
        _report_and_exit(conn, ("model_error", "too_large", _OOM_PREFIX + " for its result than this server allows.", "model"))
        return False
    except (OSError, EOFError):
        return False
    return True


def _collect_after_job() -> None:
    """Collect the garbage of the job just answered, now that the caller has its answer.

    A derivation runs with the collector paused (``collector_paused``); its objects, all of them
    still young, were walked by the first collection after it, which the first allocation after
    the pause set off: on the request's path, in the job's return or the next job's start
    (planar n = 5: 10-33 ms of the worker's CPU; n = 2: 2-5 ms). Here, when a collection is
    due (more new objects than the collector's first threshold: a small job, an answer check,
    leaves it for a later one), the young generations are walked once the answer is sent, and
    every ``gc.get_threshold()[2]``-th time the whole heap."""
    young, _, old = gc.get_count()
    first, _, third = gc.get_threshold()
    if young > first:
        gc.collect(2 if old >= third else 1)


def _report_and_exit(conn: Any, message: tuple) -> None:
    with contextlib.suppress(BaseException):  # out of memory: the exit code tells the server
        conn.send_bytes(pickle.dumps(message))
    os._exit(_EXIT_OUT_OF_MEMORY)


# ---------------------------------------------------------------------------------------------
# in the server


@dataclass
class _Worker:
    proc: Any
    conn: Any
    jobs: int = 0
    #: the derivation keys this worker made or was sent, most recent last (it keeps as many:
    #: :data:`~lagrangelab.app.jobs.KEPT_DERIVATIONS`; one it has forgotten since answers KeyError)
    holds: dict[str, None] = field(default_factory=dict)

    def hold(self, key: str) -> None:
        """``key`` as the most recent of :attr:`holds` (the oldest past the worker's own count dropped)."""
        self.holds.pop(key, None)
        self.holds[key] = None
        while len(self.holds) > KEPT_DERIVATIONS:
            self.holds.pop(next(iter(self.holds)))


class WorkerPool:
    """A fixed number of worker processes; :meth:`run` executes one job with limits.

    ``size`` workers are started lazily (on the first job, or by :meth:`start`). At most
    ``max_queued`` callers wait for a free worker; more are refused at once (``timeout``,
    "the server is busy"). Thread-safe; call :meth:`run` from a worker thread, never from the
    event loop.
    """

    def __init__(self, size: int = 2, timeout_s: float = 30.0, memory_mb: int = 2048,
                 max_queued: int = 32, method: str | None = None) -> None:
        if size < 1:
            raise ValueError("a worker pool needs at least one worker")
        self.size = size
        self.timeout_s = timeout_s
        self.memory_mb = memory_mb
        self.max_queued = max_queued
        if method is None:
            method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        self.method = method
        self._ctx = mp.get_context(method)
        self._idle: list[_Worker] = []
        self._all: list[_Worker] = []
        self._cond = threading.Condition()
        self._waiting = 0
        self._started = False
        self._closed = False
        #: counters for /api/health-like diagnostics and the tests
        self.stats = {"jobs": 0, "timeouts": 0, "out_of_memory": 0, "restarts": 0, "refused": 0}

    # ---- lifecycle ----------------------------------------------------------------------------
    def start(self) -> None:
        """Start the workers (idempotent)."""
        with self._cond:
            if self._started or self._closed:
                return
            self._started = True
        if self.method == "forkserver":
            self._ctx.set_forkserver_preload(PRELOAD)
        with _environment(WORKER_ENV):
            if self.method == "forkserver":
                from multiprocessing import forkserver

                forkserver.ensure_running()
            workers = [self._spawn() for _ in range(self.size)]
        for w in workers:
            _await_ready(w, READY_TIMEOUT_S)
        with self._cond:
            self._all.extend(workers)
            self._idle.extend(workers)
            self._cond.notify_all()

    def _spawn(self) -> _Worker:
        parent, child = self._ctx.Pipe(duplex=True)
        proc = self._ctx.Process(target=_worker_main, args=(child, self.memory_mb), daemon=True,  # type: ignore[attr-defined]  # typeshed: get_context(str) -> BaseContext
                                 name="lagrangelab-worker")
        with _environment(WORKER_ENV):
            proc.start()
        child.close()
        return _Worker(proc, parent)

    def close(self, timeout_s: float = 3.0) -> None:
        """Stop every worker: idle ones are asked to exit, busy ones are killed."""
        with self._cond:
            self._closed = True
            workers, self._all, self._idle = list(self._all), [], []
            self._cond.notify_all()
        for w in workers:
            with contextlib.suppress(OSError, ValueError):
                w.conn.send(None)
        deadline = time.monotonic() + timeout_s
        for w in workers:
            w.proc.join(max(0.0, deadline - time.monotonic()))
            if w.proc.is_alive():
                w.proc.kill()
                w.proc.join(1.0)
            w.conn.close()

    @property
    def pids(self) -> list[int]:
        with self._cond:
            return [w.proc.pid for w in self._all]

    # ---- running a job ------------------------------------------------------------------------
    def run(self, fn: Callable[..., Any], args: tuple = (), *, timeout_s: float | None = None,
            on_message: Callable[[str, Any], None] | None = None, key: str | None = None) -> Any:
        """Run ``fn(send, *args)`` in a worker and return its result.

        Raises the job's :class:`ModelError`; ``timeout`` past ``timeout_s`` (the worker is
        killed and replaced) or when no worker frees up in that time; ``too_large`` when the
        worker runs out of memory or dies; ``bad_shape`` for another exception in the job.
        ``key``: the derivation the job makes or reads; an idle worker that holds it is taken
        first (a part or an answer check of the Panda sent to the other worker waited seconds
        for its 36 MB derivation to be sent and unpickled), and a worker that ran the job
        without error holds it after.
        """
        limit = self.timeout_s if timeout_s is None else timeout_s
        self.start()
        deadline = time.monotonic() + limit
        worker = self._acquire(deadline, limit, key)
        deadline = time.monotonic() + limit  # the job's own time starts now
        healthy = False
        try:
            self.stats["jobs"] += 1
            worker.jobs += 1
            worker.conn.send((fn, args))
            result, error, healthy = self._wait(worker, deadline, limit, on_message)
            if key is not None:
                if error is None:
                    worker.hold(key)
                elif getattr(error, "exception_name", "") == "KeyError":  # (it has forgotten it since)
                    worker.holds.pop(key, None)
        finally:
            self._release(worker, healthy)
        if error is not None:
            raise error
        return result

    def _acquire(self, deadline: float, limit: float, key: str | None = None) -> _Worker:
        with self._cond:
            if self._closed:
                raise _transient(ModelError("timeout", "The server is shutting down; try again shortly.", "model"))
            if not self._idle and self._waiting >= self.max_queued:
                self.stats["refused"] += 1
                raise _transient(ModelError("timeout", "The server is busy deriving other models; try again in a minute.", "model"))
            self._waiting += 1
            try:
                while not self._idle:
                    remaining = deadline - time.monotonic()
                    if remaining <= 0 or self._closed:
                        self.stats["refused"] += 1
                        raise _transient(ModelError(
                            "timeout",
                            f"The server was busy for {limit:g} s deriving other models; try again in a minute.",
                            "model",
                        ))
                    self._cond.wait(remaining)
                holder = next((w for w in reversed(self._idle) if key in w.holds), None) if key else None
                if holder is not None:
                    self._idle.remove(holder)
                    return holder
                return self._idle.pop()
            finally:
                self._waiting -= 1

    def _wait(self, worker: _Worker, deadline: float, limit: float,
              on_message: Callable[[str, Any], None] | None) -> tuple[Any, ModelError | None, bool]:
        """(result, error, worker still usable) once the job ends."""
        conn = worker.conn
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self.stats["timeouts"] += 1
                err = ModelError(
                    "timeout",
                    f"The derivation took longer than {limit:g} s, this server's limit; try a smaller model.",
                    "model",
                )
                return None, err, False
            try:
                ready = conn.poll(min(remaining, 0.25))
                if not ready:
                    if not worker.proc.is_alive():
                        raise EOFError
                    continue
                message = pickle.loads(conn.recv_bytes())
                if message[0] == "out_of_band":  # (the result's large bytes in a file: result_transfer)
                    message = result_transfer.receive(conn, message[1])
            except (EOFError, OSError):
                worker.proc.join(1.0)
                code = worker.proc.exitcode
                self.stats["out_of_memory"] += 1
                reason = "ran out of memory" if code in (_EXIT_OUT_OF_MEMORY, -signal.SIGKILL) else f"stopped (exit code {code})"
                return None, ModelError("too_large", f"The derivation {reason}; try a smaller model.", "model"), False
            kind = message[0]
            if kind == "ready":  # a replacement worker that had not said so yet
                continue
            if kind == "msg":
                if on_message is not None:
                    on_message(message[1], message[2])
                continue
            if kind == "ok":
                return message[1], None, True
            if kind == "model_error":
                _, code, text, where = message
                usable = not text.startswith(_OOM_PREFIX)
                if not usable:
                    self.stats["out_of_memory"] += 1
                return None, ModelError(code, text, where), usable
            _, name, text = message
            if name != "KeyError":
                log.warning("a job failed in worker %s: %s: %s", worker.proc.pid, name, text)
            err = ModelError("bad_shape", f"The request could not be processed ({name}).", "model")
            err.exception_name = name  # type: ignore[attr-defined]
            return None, err, True

    def _release(self, worker: _Worker, healthy: bool) -> None:
        if healthy and worker.proc.is_alive():
            with self._cond:
                if not self._closed:
                    self._idle.append(worker)
                    self._cond.notify()
                    return
        # a worker that timed out, ran out of memory or died is replaced
        with contextlib.suppress(OSError, ValueError, AttributeError):
            worker.proc.kill()
        worker.proc.join(2.0)
        worker.conn.close()
        with self._cond:
            if worker in self._all:
                self._all.remove(worker)
            if self._closed:
                return
        self.stats["restarts"] += 1
        replacement = self._spawn()
        with self._cond:
            if self._closed:
                replacement.proc.kill()
                return
            self._all.append(replacement)
            self._idle.append(replacement)
            self._cond.notify()


def _await_ready(worker: _Worker, timeout_s: float) -> None:
    """Wait until ``worker`` says it is ready (its imports done), at most ``timeout_s``; a worker
    that does not (or died) is left to the job loop, which replaces a dead one."""
    with contextlib.suppress(EOFError, OSError):
        if worker.conn.poll(timeout_s):
            message = pickle.loads(worker.conn.recv_bytes())
            if message[0] != "ready":  # pragma: no cover - the loop's first message is always this
                log.warning("worker %s said %r before it was ready", worker.proc.pid, message[0])


def _transient(err: ModelError) -> ModelError:
    """Mark an error that says nothing about the model (the server was busy)."""
    err.transient = True  # type: ignore[attr-defined]
    return err


class _environment:
    """Temporarily set environment variables (for the processes started inside)."""

    _lock = threading.RLock()

    def __init__(self, values: dict[str, str]) -> None:
        self.values = values
        self.saved: dict[str, str | None] = {}

    def __enter__(self) -> None:
        self._lock.acquire()
        self.saved = {k: os.environ.get(k) for k in self.values}
        os.environ.update(self.values)

    def __exit__(self, *exc: object) -> None:
        for k, v in self.saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        self._lock.release()
