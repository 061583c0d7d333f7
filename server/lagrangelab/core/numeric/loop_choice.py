"""Which compiled loop runs a fixed-step integration: numba's batch loop or the generated Python loop.

A batch of at least :attr:`LoopPolicy.batch_min` states runs the numba loop (compiled now if
need be). A smaller run takes it when it pays (:func:`single_run_loop`), estimated from the
length of the stage code: a Python loop costs about

.. math:: t_{py} \\approx N \\cdot L \\cdot 1.1\\,\\mu s/10, \\qquad t_{compile} \\approx 0.6\\,s + 7.5\\,ms \\cdot L

for N steps of L lines. Otherwise the Python loop runs, while (when the service allows it) a
background process compiles the numba loop for the next runs. Short runs of one loop add up:
once they have cost :attr:`LoopPolicy.background_min_s` they load its compiled loop when it is
ready, and once they have cost a compile, it is compiled in the background. The loops are cached on the
model's core by :func:`native_key`; their modules live in the model's :class:`.native.NativeCache`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.numeric.compiled import NumericModel
from lagrangelab.core.numeric.integrators import IntegrationFailure
from lagrangelab.core.numeric.native import LoopSource, NativeCache, loop_source, numba_loaded
from lagrangelab.core.numeric.rhs import (
    GeneralizedForce,
    compiled_function_in_memory,
    energy_lines,
    runtime_count,
    runtime_values,
    stage_lines,
)

__all__ = [
    "LoopPolicy",
    "DEFAULT_POLICY",
    "PYTHON_LOOP",
    "BatchLoop",
    "native_key",
    "loop_source_for",
    "native_loop",
    "single_run_loop",
    "run_batch_loop",
    "compiled_loop_in_memory",
    "quick_loop_in_memory",
    "QUICK_STEPS_TIMES_N",
    "QUICK_PYTHON_S",
]

#: the numba stage uses the angle-sum recurrences for models of at most this many coordinates.
#: They are a second kernel, with its own cse, and a single run prints the numba module when it
#: first falls back to the Python loop: that cse made a cold three-link request up to twice as
#: long on the busy box. So none: the module is printed from the Python loop's kernel, cached
#: already. Measured in one process, 1000 states x 200 RK4 steps: two links 0.056 s with or
#: without them, three links 0.100 s with, 0.122 s without (at six links they compiled 40 %
#: slower and ran no faster).
BATCH_SUMS_MAX_N = 0
#: the numba batch loop computes K and V at each kept sample: their code pasted into the loop
#: when it is at most this long (two links: 9 lines, three: 26, four: 54), else as a function of
#: its own that the loop calls (a six-link arm's 132 lines pasted in made the loop's compile 2.6x
#: longer, 3 s to 7.8 s; apart they add 1.5 s once per model)
BATCH_ENERGY_MAX_LINES = 60
#: the longest stage code (:func:`.loops.stage_source`) handed to numba: planar arms up to ten links
#: fit (703 lines; its one-time compile, the stage and the loop, about 4.4 s; 1.5 s at six links)
BATCH_JIT_MAX_LINES = 800


@dataclass(frozen=True)
class LoopPolicy:
    """When a run takes the numba loop (the tests and the benchmark pass their own)."""

    #: batches at least this large run as one numba-compiled loop over the states (smaller ones,
    #: and everything when numba cannot compile the model, use the numpy-vectorized loop)
    batch_min: int = 32
    #: single runs (and smaller batches) may run the numba loop (False: always the Python loop)
    single_runs: bool = True
    #: a run whose Python loop would take less than this uses a numba loop only when it is in
    #: memory already; longer ones may load one, compile one, or start a background compile
    background_min_s: float = 0.02
    #: a Python loop's cost per step and line of stage code (two links: 3.5 µs a step for 34
    #: lines, six links 35 µs for 313; measured on the 2-core box)
    python_step_s_per_line: float = 1.1e-7
    #: numba's compile of a loop module: a fixed part and a part per line of stage code (two
    #: links 0.7 s, six links 3.0 s in a process that has used numba before)
    compile_s: float = 0.6
    compile_s_per_line: float = 7.5e-3
    #: numba's first use in a process (LLVM's set-up), which a load from the disk cache pays too
    numba_first_use_s: float = 0.5
    #: a tree model whose structure allows it runs on the recursive path (:mod:`.tree_path`),
    #: compiled once for every model (False: the model's own loops, as before)
    tree: bool = True
    #: ... except a batch of at least ``batch_min`` states and this many state-steps of a tree of
    #: at most ``tree_own_batch_max_n`` coordinates: its own numba loop, printed and compiled now.
    #: Printing its stage code is what deciding costs: 1.7 s (two joints) to 3.9 s (four) with the
    #: compile, 29 s at six, minutes for the Panda, which is refused as too long after all; once
    #: compiled it runs 70-180x faster than the recursive path (0.08-0.76 µs per RK4 state-step
    #: against 15-20 µs; 1000 states x 1000 steps, loaded 2-core box, docs/performance.md "Branch h63")
    tree_own_batch_max_n: int = 4
    tree_own_batch_min_state_steps: int = 200_000

    def compile_estimate(self, src: LoopSource) -> float:
        """Seconds numba is expected to take compiling ``src`` here (with its first use)."""
        return self.compile_s + self.compile_s_per_line * src.lines + (0.0 if numba_loaded() else self.numba_first_use_s)


DEFAULT_POLICY = LoopPolicy()
#: every fixed-step run in the generated Python loop (the benchmark's and the tests' reference)
PYTHON_LOOP = LoopPolicy(batch_min=2**62, single_runs=False, tree=False)


@dataclass(frozen=True)
class BatchLoop:
    """A numba-compiled :func:`.loops.batch_source` loop; ``energies``: it also stores
    K and V at each kept sample."""

    run: Any
    energies: bool


def native_key(method: str, u_exprs: list[sp.Expr], f: GeneralizedForce | None, stab: bool) -> tuple:
    """The key of a numba loop (and of its printed module) in the core's caches."""
    return ("batch", method, "math", tuple(map(sp.srepr, u_exprs)), None if f is None else f.cache_key(), stab)


def loop_source_for(num: NumericModel, method: str, u_exprs: list[sp.Expr], f: GeneralizedForce | None,
                    stab: bool) -> LoopSource | None:
    """The numba loop's module text (:func:`.native.loop_source`), printed once per key; None
    for a state in speeds and for stage code longer than BATCH_JIT_MAX_LINES (numba's compile
    time grows with the code and cannot be interrupted)."""

    def build() -> Any:
        if num.form.rates is not None:
            return False
        sums = True if num.n <= BATCH_SUMS_MAX_N else None
        pre, body, _ = stage_lines(num, u_exprs, f, "math", stab, sums=sums)
        if len(pre) + len(body) > BATCH_JIT_MAX_LINES:
            return False
        energy = num.core.once(num.core.sources, ("energy-lines",), lambda: energy_lines(num))  # (a cse of K: once per model)
        # a long K pasted into the loop would lengthen its compile: then a function apart (a
        # six-link arm's 132 lines pasted in made the compile 2.6x longer)
        return loop_source(method, num.n, body, pre, runtime_count(num, stab, f), energy, len(energy) > BATCH_ENERGY_MAX_LINES)

    return num.core.once(num.core.sources, native_key(method, u_exprs, f, stab), build) or None


def native_cache(num: NumericModel) -> NativeCache:
    """The service's cache of compiled loops; without one, a cache in memory (it holds no state of
    its own: modules are imported once per process, refusals remembered in the core)."""
    return num.native if num.native is not None else NativeCache(None)


def native_loop(num: NumericModel, method: str, u_exprs: list[sp.Expr], f: GeneralizedForce | None, stab: bool,
                compile_now: bool, deadline: float = math.inf, policy: LoopPolicy = DEFAULT_POLICY) -> BatchLoop | None:
    """The numba loop of this key: from memory, else from the disk cache, else (``compile_now``,
    and the estimated compile fits twice before ``deadline``: it cannot be interrupted) compiled
    in this process; None when it is not there (or numba refuses the model)."""
    cache = num.core.compiled_batch
    key = native_key(method, u_exprs, f, stab)
    hit = cache.get(key)
    if hit is not None:
        return hit or None
    src = loop_source_for(num, method, u_exprs, f, stab)
    if src is None:
        cache[key] = False
        return None
    native = native_cache(num)
    if compile_now and not native.ready(src) and time.perf_counter() + 2 * policy.compile_estimate(src) > deadline:
        return None

    def build() -> Any:
        module = native.build(src) if compile_now else native.load(src)
        if module is None:
            return False if compile_now else None  # (None: not ready yet, try again next time)
        kv = getattr(module, "_kv", None)
        if kv is not None:  # the model's K and V as a compiled function apart (a long K)
            cache.setdefault(("energy",), kv)
        return BatchLoop(module._run_batch, src.energies)

    return num.core.once(cache, key, build) or None


def single_run_loop(num: NumericModel, method: str, steps: int, u_exprs: list[sp.Expr], f: GeneralizedForce | None,
                    stab: bool, deadline: float, policy: LoopPolicy = DEFAULT_POLICY) -> BatchLoop | None:
    """The numba loop for a run too small for the batch rule, when it pays; else None (the
    Python loop).

    * Compiled already, in memory: always. On disk: loaded (tens of ms) unless numba has not
      been used in this process yet and its set-up would cost more than this run's Python loop,
      and earlier runs have not yet spent that much in Python loops (rent until it pays to buy:
      the cache's :attr:`.native.NativeCache.python_seconds`).
    * Otherwise compiled now when the Python loop would take longer than the compile and the
      compile fits the time limit (it cannot be interrupted).
    * Otherwise the Python loop, while a background process compiles the loop for the next
      runs, when the service allows it.

    A short run (its Python loop under :attr:`LoopPolicy.background_min_s`) takes the Python loop
    until the short runs of the same loop key have together spent that long (a class running
    the same two-second simulation fifty times: 4.5 ms of CPU each in Python, 0.1 ms compiled);
    then it loads the compiled loop when it is ready (a restarted server: from the disk cache),
    and once they have spent as long as a compile would take, a background process compiles
    it. Rent until buying pays; never a compile in the request for a short run.
    """
    hit = num.core.compiled_batch.get(native_key(method, u_exprs, f, stab))
    if hit is not None:
        return hit or None
    if num.form.rates is not None:  # (a state in speeds: no numba loop)
        return None
    kernel = num.kernel("math", extra=f is not None, stabilized=stab)  # the Python loop's, built now or before
    run_s = steps * (len(kernel.pre) + len(kernel.lines)) * policy.python_step_s_per_line
    spent = run_s  # what the Python loops of this key have cost: the rent a compiled loop saves
    short = run_s < policy.background_min_s
    if short:  # a short run: the Python loop until the short runs of this loop add up
        key = native_key(method, u_exprs, f, stab)
        spent = num.core.short_run_seconds[key] = num.core.short_run_seconds.get(key, 0.0) + run_s
        if spent < policy.background_min_s:
            return None
    src = loop_source_for(num, method, u_exprs, f, stab)
    if src is None:
        return None
    native = native_cache(num)
    first_use = 0.0 if numba_loaded() else policy.numba_first_use_s
    if native.ready(src) and (spent >= first_use or native.python_seconds >= first_use):
        loop = native_loop(num, method, u_exprs, f, stab, compile_now=False, policy=policy)
        if loop is not None:
            return loop
    compile_s = policy.compile_estimate(src)
    if not short and run_s > compile_s:
        return native_loop(num, method, u_exprs, f, stab, compile_now=True, deadline=deadline, policy=policy)
    if not short or spent > compile_s:  # (short runs: once together they have cost a compile)
        native.start_background(src)
    native.python_seconds += run_s
    return None


#: a single run of at most this many steps × coordinates in a compiled loop already in memory
#: takes well under a millisecond (two links, 2000 RK4 steps: 0.1 ms): short enough to run
#: where it is asked, without handing it to another thread (:func:`compiled_loop_in_memory`)
QUICK_STEPS_TIMES_N = 20_000


def compiled_loop_in_memory(num: NumericModel, method: str, steps: int) -> bool:
    """Whether one state of ``num`` with no inputs, no added force and no stabilization runs
    ``steps`` steps of fixed-step ``method`` in a numba loop already compiled and loaded here,
    and is short (at most :data:`QUICK_STEPS_TIMES_N` steps × coordinates)."""
    if steps * num.n > QUICK_STEPS_TIMES_N or num.form.rates is not None or num.n_constraints:
        return False
    zeros = [sp.Integer(0)] * len(num.form.inputs)
    return bool(num.core.compiled_batch.get(native_key(method, zeros, None, False)))


#: a single run whose generated Python loop is expected to take at most this long (steps × lines
#: × :attr:`LoopPolicy.python_step_s_per_line`; the workbench's pendulum, 500 RK4 steps of 10
#: lines: 0.55 ms, measured 0.5-0.6 ms) is as short as a compiled one: it holds the GIL wherever
#: it runs, so a worker thread would only add the hop (:func:`quick_loop_in_memory`)
QUICK_PYTHON_S = 1e-3


def quick_loop_in_memory(num: NumericModel, method: str, steps: int, policy: LoopPolicy = DEFAULT_POLICY) -> bool:
    """Whether one plain run (one state, no inputs, no added force, no stabilization) of
    ``steps`` steps of fixed-step ``method`` is short and its loop is in memory: the compiled one
    (:func:`compiled_loop_in_memory`), or the generated Python loop when no compiled one is
    loaded and its estimate is under :data:`QUICK_PYTHON_S`. Builds nothing. (Such a run may still,
    once per loop, load the compiled loop from the disk cache when the short runs have paid their
    rent, tens of ms, or start its background compile: :func:`single_run_loop`.)"""
    if compiled_loop_in_memory(num, method, steps):
        return True
    if num.form.rates is not None or num.n_constraints:
        return False
    zeros = [sp.Integer(0)] * len(num.form.inputs)
    if num.core.compiled_batch.get(native_key(method, zeros, None, False)) is not None:
        return False  # (compiled but too long, or refused by numba)
    kernel = num.core.cached_kernel("math", extra=False, stabilized=False)
    if kernel is None or compiled_function_in_memory(num, "loop", method, "math", zeros, None, False) is None:
        return False
    return steps * (len(kernel.pre) + len(kernel.lines)) * policy.python_step_s_per_line <= QUICK_PYTHON_S


def run_batch_loop(num: NumericModel, loop: BatchLoop, Q0: np.ndarray, V0: np.ndarray, dt: float, steps: int,
                   idx: np.ndarray, f: GeneralizedForce | None, stab: float) -> tuple[np.ndarray, np.ndarray, np.ndarray | None] | None:
    """The fixed-step loop compiled by numba, run state by state: the kept states (B, S, n)
    twice and, per sample, (K, V) when the loop stores them.

    Returns None when numba refuses the generated code at its first call (the caller then uses
    another path; the refusal is remembered). The work is bounded by the request limits
    (batch × steps), so the compiled loop needs no clock.
    """
    B, n = Q0.shape
    Y0 = np.ascontiguousarray(np.concatenate([Q0, V0], axis=1), dtype=np.float64)
    keepk = np.asarray(idx, dtype=np.int64)
    out = np.empty((B, keepk.size, 2 * n + 2))  # the states, then K and V (if the loop has them)
    status = np.zeros(B, dtype=np.int64)
    tfail = np.zeros(B)
    try:
        loop.run(Y0, float(dt), int(steps), keepk, out, status, tfail, np.array(runtime_values(num, stab, f), dtype=np.float64))
    except Exception:  # noqa: BLE001 - a typing failure shows at the first call: fall back
        batch_loops = num.core.compiled_batch
        for k in [k for k, v in batch_loops.items() if v is loop]:
            batch_loops[k] = False
        return None
    bad = np.flatnonzero(status)
    if bad.size:
        b = bad[np.argmin(tfail[bad])]
        raise IntegrationFailure("singular" if status[b] == 2 else "diverged", tfail[b], 0.0)
    return out[:, :, :n], out[:, :, n:2 * n], out[:, :, 2 * n:] if loop.energies else None
