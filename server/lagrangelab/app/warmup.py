"""Run once in every derivation worker (the last module of ``workers.PRELOAD``): derive and
print a one-joint arm, so that the first model a worker is sent finds the derivation's and the
printers' code paths (their lazy imports, sympy's first uses) already taken.

Under the ``forkserver`` start method this runs in the fork server, once, and every worker is a
fork of a warm process; under ``spawn`` it runs in each worker as it starts. sympy's cache is
cleared afterwards, so no expression of the warm-up is kept. Best effort: a failure is logged
and the worker starts cold.
"""

from __future__ import annotations

import logging

__all__ = ["warm_up"]

log = logging.getLogger("lagrangelab.app.warmup")


def warm_up() -> None:
    """Derive ``planar_arm(1)`` and print its derivation JSON, then clear sympy's cache."""
    try:
        from sympy.core.cache import clear_cache

        from lagrangelab.core.model.builtin import planar_arm
        from lagrangelab.core.model.model import load_model
        from lagrangelab.core.output.serialize import derivation_text
        from lagrangelab.core.symbolic.derivation import derive_equations

        derivation_text(derive_equations(load_model(planar_arm(1))))
        clear_cache()
    except Exception as exc:  # noqa: BLE001 - warming is best effort
        log.warning("the worker warm-up failed: %s", exc)


warm_up()
