"""Models as data: the model format (JSON → a validated symbolic :class:`Model`), the safe
expression parser, and the built-in models (``models/*.json``)."""

from lagrangelab.core.model.builtin import builtin_data, builtin_ids, load_builtin, planar_arm
from lagrangelab.core.model.expressions import parse_expression
from lagrangelab.core.model.model import Model, ModelLimits, Speeds, load_model, model_key

__all__ = ["Model", "ModelLimits", "Speeds", "builtin_data", "builtin_ids", "load_builtin", "load_model",
           "model_key", "parse_expression", "planar_arm"]
