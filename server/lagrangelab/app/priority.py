"""Derivations someone waits for before those made in the background.

At start-up the server derives every built-in and lesson model in a background thread (the
warming, :func:`lagrangelab.api.lifespan.warm_all`), on the same workers and cores a person's
request needs. Measured on a fresh server (2 cores): a renamed six-axis arm posted as soon as
``/api/health`` answered took 0.93-1.18 s, against 0.59-0.63 s once the warming was done, for
the same 0.5 s derivation in the worker: the warming's derivations and their step printers
shared the two cores with it.

:class:`Priority` lets background work wait its turn: a derivation made in the foreground (a
request) counts itself while it runs (:meth:`Priority.deriving`), and one made in a thread marked
background (:meth:`Priority.background`) starts only when none is running (:meth:`Priority.turn`).
A background derivation already running is not interrupted: a request that arrives during it
shares the cores with that one derivation only. No web imports here.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

__all__ = ["Priority"]


class Priority:
    """Foreground derivations in flight, and background threads waiting for there to be none."""

    def __init__(self) -> None:
        self._running = 0
        self._waiting = 0
        self._changed = threading.Condition()
        self._local = threading.local()

    @contextlib.contextmanager
    def background(self) -> Iterator[None]:
        """The block's derivations (in this thread) are background work: each waits its turn."""
        was = self.in_background()
        self._local.background = True
        try:
            yield
        finally:
            self._local.background = was

    def in_background(self) -> bool:
        return bool(getattr(self._local, "background", False))

    def turn(self) -> None:
        """In a background thread: return once no foreground derivation is running (at once in
        the foreground)."""
        if not self.in_background():
            return
        with self._changed:
            self._waiting += 1
            try:
                self._changed.wait_for(lambda: self._running == 0)
            finally:
                self._waiting -= 1

    @contextlib.contextmanager
    def deriving(self) -> Iterator[None]:
        """Around one derivation: a foreground one is counted while it runs."""
        if self.in_background():
            yield
            return
        with self._changed:
            self._running += 1
        try:
            yield
        finally:
            with self._changed:
                self._running -= 1
                self._changed.notify_all()

    @property
    def running(self) -> int:
        """Foreground derivations in flight."""
        return self._running

    @property
    def waiting(self) -> int:
        """Background threads waiting for their turn."""
        return self._waiting
