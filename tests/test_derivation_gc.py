"""The derivation runs with Python's cyclic garbage collector paused (its walks of a heap of
millions of long-lived nodes were 40% of a 9-coordinate arm's derivation) and leaves it as it
found it."""

from __future__ import annotations

import gc

from lagrangelab.core.model.builtin import load_builtin
from lagrangelab.core.symbolic.derivation import collector_paused, derive_equations


def test_collector_paused_while_deriving_and_restored_after():
    seen: list[bool] = []
    assert gc.isenabled()
    d = derive_equations(load_builtin("pendulum"), on_step=lambda st: seen.append(gc.isenabled()))
    assert seen and not any(seen) and gc.isenabled() and d.equations
    gc.disable()
    try:
        derive_equations(load_builtin("pendulum"))
        assert not gc.isenabled()  # a caller's own pause is kept
    finally:
        gc.enable()


def test_nested_pauses_end_with_the_outermost():
    with collector_paused():
        with collector_paused():
            assert not gc.isenabled()
        assert not gc.isenabled()
    assert gc.isenabled()
