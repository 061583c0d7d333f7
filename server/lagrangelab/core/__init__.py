"""The symbolic core of Lagrange Lab: models, derivations, checks and numerics.

Imports sympy, numpy, scipy and (lazily, for batch loops) numba; never the web layer or the 3D scene.
The names below are imported on first use (PEP 562), so ``import lagrangelab.core.model.limits``
(the server's settings) does not import the engine.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lagrangelab.core.errors import ModelError
    from lagrangelab.core.model.builtin import builtin_data, builtin_ids, load_builtin, planar_arm
    from lagrangelab.core.model.expressions import parse_expression
    from lagrangelab.core.model.model import Model, load_model, model_key
    from lagrangelab.core.symbolic.derivation import STEP_IDS, Derivation, Step, derive_equations

_WHERE = {
    "ModelError": "lagrangelab.core.errors",
    "builtin_data": "lagrangelab.core.model.builtin", "builtin_ids": "lagrangelab.core.model.builtin",
    "load_builtin": "lagrangelab.core.model.builtin", "planar_arm": "lagrangelab.core.model.builtin",
    "parse_expression": "lagrangelab.core.model.expressions",
    "Model": "lagrangelab.core.model.model", "load_model": "lagrangelab.core.model.model",
    "model_key": "lagrangelab.core.model.model",
    "STEP_IDS": "lagrangelab.core.symbolic.derivation", "Derivation": "lagrangelab.core.symbolic.derivation",
    "Step": "lagrangelab.core.symbolic.derivation", "derive_equations": "lagrangelab.core.symbolic.derivation",
}

__all__ = [
    "Derivation", "Model", "ModelError", "Step", "STEP_IDS", "builtin_data", "builtin_ids",
    "derive_equations", "load_builtin", "load_model", "model_key", "parse_expression", "planar_arm",
]


def __getattr__(name: str) -> Any:
    """``lagrangelab.core.<name>``: imported from its module the first time it is asked for."""
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_WHERE[name]), name)
    globals()[name] = value
    return value
