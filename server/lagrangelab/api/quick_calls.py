"""Which plain calls are short enough to answer on the event loop, by what their last run cost.

A sync route's call goes to a worker thread and back: on a busy 2-core server that hop costs
more than a call of a few milliseconds (the thread must be woken, then the event loop), while a
call in Python holds the GIL wherever it runs. A thread only lets the event loop in every
``sys.getswitchinterval()`` (5 ms) anyway, so a call of at most :data:`QUICK_CALL_S` of CPU holds
the loop no longer on the loop itself than beside it.

How long a call will take is what its last run took: :class:`CallTimes` keeps, per numeric model
(weakly: a model the service's cache drops takes its times with it) and per call (the request's
fields that set the work), the CPU seconds of the thread that ran it (``time.thread_time``:
what the call cost, not what the machine's other load did to its wall time). A call never seen
goes to a thread; one whose last run was short is answered on the loop (and timed there too: one
that turned long goes back to a thread the next time).
"""

from __future__ import annotations

import time
import weakref
from collections.abc import Callable, Hashable
from typing import Any

__all__ = ["QUICK_CALL_S", "CallTimes", "timed"]

#: the most CPU seconds a call's last run may have taken for the next one to run on the event loop
QUICK_CALL_S = 5e-3


def timed(fn: Callable[..., Any], *args: Any) -> tuple[Any, float]:
    """``fn(*args)`` and the CPU seconds of this thread it took."""
    t0 = time.thread_time()
    out = fn(*args)
    return out, time.thread_time() - t0


class CallTimes:
    """The CPU seconds of the last run of each call, by numeric model (at most ``per_model``
    calls each; the oldest recorded first dropped)."""

    def __init__(self, per_model: int = 64) -> None:
        self.per_model = per_model
        self._times: weakref.WeakKeyDictionary[Any, dict[Hashable, float]] = weakref.WeakKeyDictionary()

    def quick(self, num: Any, call: Hashable) -> bool:
        """Whether the last run of ``call`` on ``num`` took at most :data:`QUICK_CALL_S` (False:
        never run)."""
        seconds = self._times.get(num, {}).get(call)
        return seconds is not None and seconds <= QUICK_CALL_S

    def record(self, num: Any, call: Hashable, seconds: float) -> None:
        """``call`` on ``num`` took ``seconds`` of CPU."""
        times = self._times.setdefault(num, {})
        times.pop(call, None)
        while len(times) >= self.per_model:
            times.pop(next(iter(times)))
        times[call] = seconds
