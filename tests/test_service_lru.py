"""The service's LRU caches are shared by request threads: each operation holds the cache's lock."""

from __future__ import annotations

import sys
import threading

from lagrangelab.app.lru import LRU as _LRU


def test_lru_operations_are_atomic_under_threads() -> None:
    cache = _LRU(16)
    errors: list[BaseException] = []

    def hammer(seed: int) -> None:
        try:
            for i in range(5000):
                key = str((seed * 7 + i) % 40)
                cache.put(key, i)
                cache.get(str((seed + i) % 40))
                if i % 5 == 0:
                    cache.pop(str(i % 40))
                if i % 997 == 0:
                    cache.clear()
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=hammer, args=(k,)) for k in range(6)]
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads often: the unlocked OrderedDict failed this at once
    try:
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
    assert errors == [] and len(cache) <= 16
    cache.put("a", 1)
    assert cache.get("a") == 1 and "a" in cache and cache.pop("a") == 1 and cache.get("a") is None


def test_lru_forgets_the_least_recently_used_entry() -> None:
    cache = _LRU(2)
    cache.put("a", 1)
    cache.put("b", 2)
    assert cache.get("a") == 1  # now "b" is the oldest
    cache.put("c", 3)
    assert cache.get("b") is None and cache.get("a") == 1 and cache.get("c") == 3
    cache.clear()
    assert len(cache) == 0


def test_a_checked_answer_is_remembered_and_its_copy_is_the_callers(monkeypatch) -> None:
    """The same answer to the same target is checked once (a class sends the same few answers);
    another answer, target or variant is checked anew, and a refusal is never remembered."""
    import pytest

    from lagrangelab.app import service as service_module
    from lagrangelab.app.composition import build_service
    from lagrangelab.app.config import Settings
    from lagrangelab.core.errors import ModelError

    svc = build_service(Settings(workers=0))
    calls: list[tuple] = []
    real = service_module.check_answer

    def counted(d, target, answer, values=None):
        calls.append((target, answer, values))
        return real(d, target, answer, values)

    monkeypatch.setattr(service_module, "check_answer", counted)
    right = "m*l**2*theta_dot**2/2"
    first = svc.check_answer("pendulum", "kinetic_energy", right)
    first.feedback = "changed by the caller"
    again = svc.check_answer("pendulum", "kinetic_energy", right)
    assert again.correct and again.feedback != "changed by the caller" and len(calls) == 1
    assert not svc.check_answer("pendulum", "kinetic_energy", "m*l**2*theta_dot**2").correct
    assert svc.check_answer("pendulum", "kinetic_energy", right, {"m": 2.0}) is not None
    assert len(calls) == 3
    for _ in range(2):
        with pytest.raises(ModelError):
            svc.check_answer("pendulum", "kinetic_energy", "m*(")
    assert len(calls) == 5
