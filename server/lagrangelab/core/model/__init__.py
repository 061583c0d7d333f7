"""Models as data: the model format (JSON → a validated symbolic :class:`Model`), the safe
expression parser, and the built-in models (``models/*.json``).

The names below are imported on first use (PEP 562): :mod:`.limits` alone imports no sympy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lagrangelab.core.model.builtin import builtin_data, builtin_ids, load_builtin, planar_arm
    from lagrangelab.core.model.expressions import parse_expression
    from lagrangelab.core.model.model import Model, ModelLimits, Speeds, load_model, model_key

_WHERE = {
    "builtin_data": "builtin", "builtin_ids": "builtin", "load_builtin": "builtin", "planar_arm": "builtin",
    "parse_expression": "expressions",
    "Model": "model", "ModelLimits": "model", "Speeds": "model", "load_model": "model", "model_key": "model",
}

__all__ = ["Model", "ModelLimits", "Speeds", "builtin_data", "builtin_ids", "load_builtin", "load_model",
           "model_key", "parse_expression", "planar_arm"]


def __getattr__(name: str) -> Any:
    """``lagrangelab.core.model.<name>``: imported from its module the first time it is asked for."""
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
    globals()[name] = value
    return value
