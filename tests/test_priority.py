"""The start-up warming waits while a request derives (``app/priority.py``): a background
derivation starts only once no foreground one runs; a foreground one never waits for the
background; the service's warming is background work."""

from __future__ import annotations

import threading
import time

from lagrangelab.app.priority import Priority
from lagrangelab.app.service import ModelService


def _until(condition, timeout_s: float = 60.0) -> None:
    """Poll ``condition`` until it holds (a deadline, not a fixed sleep)."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out waiting"
        time.sleep(0.005)


def test_background_work_waits_for_the_foreground_to_finish() -> None:
    priority = Priority()
    order: list[str] = []

    def background() -> None:
        with priority.background():
            priority.turn()
            with priority.deriving():
                order.append("background")

    with priority.deriving():
        thread = threading.Thread(target=background)
        thread.start()
        _until(lambda: priority.waiting == 1)
        order.append("foreground")
    thread.join(timeout=60)
    assert order == ["foreground", "background"] and priority.running == 0 and priority.waiting == 0


def test_the_foreground_never_waits_for_the_background() -> None:
    priority = Priority()
    inside = threading.Event()
    release = threading.Event()

    def background() -> None:
        with priority.background(), priority.deriving():
            inside.set()
            release.wait(60)

    thread = threading.Thread(target=background)
    thread.start()
    assert inside.wait(60)
    assert priority.running == 0  # (background work is not counted)
    priority.turn()  # returns at once in the foreground
    with priority.deriving():
        assert priority.running == 1
    release.set()
    thread.join(timeout=60)


def test_the_warming_waits_while_a_request_derives() -> None:
    service = ModelService()
    done: dict[str, float] = {}
    with service.priority.deriving():  # (a request's derivation in flight)
        thread = threading.Thread(target=lambda: done.update(service.warm(["pendulum"])))
        thread.start()
        _until(lambda: service.priority.waiting == 1)
        assert service.cached("pendulum") is None
    thread.join(timeout=120)
    assert "pendulum" in done and service.cached("pendulum") is not None


def test_background_marks_the_block_of_its_own_thread_only() -> None:
    service = ModelService()
    with service.background():  # (this thread's derivations are background work)
        assert service.priority.in_background()
    assert not service.priority.in_background()
    service.derive("pendulum")  # (a foreground derivation: counted while it runs, then not)
    assert service.priority.running == 0 and service.cached("pendulum") is not None
