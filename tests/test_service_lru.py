"""The service's LRU caches are shared by request threads: each operation holds the cache's lock."""

from __future__ import annotations

import sys
import threading

from lagrangelab.app.service import _LRU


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
