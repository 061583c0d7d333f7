"""The numeric engine's side of the registered extensions, keyed by their names.

:mod:`lagrangelab.core.symbolic.extensions` names, for each extension, the form a simulation
runs in (built by :data:`.form.FORMS`) and the columns of what it adds to an answer; this
module holds the numeric functions that go with those names, so the simulator, inverse
dynamics and the routes ask the registry and never test a derivation for its optional parts:

- :data:`STARTS`: form name → the reader of a run's initial state in that form (the
  coordinates' own (q0, q̇0) need none);
- :data:`SAMPLE_VIEWS`: extension name → the arrays it adds to the samples of a motion given
  in coordinates (the speeds: ν and the forces dual to them).

A new extension registers its entries here (or a test does, with ``monkeypatch.setitem``)
without any change to the code that uses them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from lagrangelab.core.numeric.compiled import NumericModel
from lagrangelab.core.numeric.speed_states import speed_state, speed_view
from lagrangelab.core.symbolic.extensions import SpeedsExtension, applied

__all__ = ["STARTS", "SAMPLE_VIEWS", "StartReader", "SampleView", "start_reader", "sample_views"]

#: (num, q0, nu0, qdot0) → (q0, v0) as lists, in the form of ``num``
StartReader = Callable[[NumericModel, Any, Any, Any], tuple[list, list]]
#: (num, Q, Q̇, τ) of sampled motion → extra result arrays by key
SampleView = Callable[[NumericModel, np.ndarray, np.ndarray, np.ndarray], dict[str, np.ndarray]]

#: form name -> the reader of an initial state in that form
STARTS: dict[str, StartReader] = {SpeedsExtension.simulator_form: speed_state}

#: extension name -> the arrays it adds to sampled motion in coordinates
SAMPLE_VIEWS: dict[str, SampleView] = {SpeedsExtension.name: speed_view}


def start_reader(form: str) -> StartReader | None:
    """The reader of an initial state in the form called ``form`` (None: q0 and q̇0 as given)."""
    return STARTS.get(form)


def sample_views(num: NumericModel, Q: np.ndarray, V: np.ndarray, tau: np.ndarray) -> dict[str, np.ndarray]:
    """The arrays every extension that applied to ``num``'s model adds to these samples."""
    out: dict[str, np.ndarray] = {}
    for ext, _ in applied(num.derivation):
        view = SAMPLE_VIEWS.get(ext.name)
        if view is not None:
            out |= view(num, Q, V, tau)
    return out
