"""The symbolic core of Lagrange Lab: models, derivations, checks and numerics.

Imports sympy, numpy, scipy and (lazily, for batch loops) numba; never the web layer or the 3D scene.
"""

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.builtin import builtin_data, builtin_ids, load_builtin, planar_arm
from lagrangelab.core.model.expressions import parse_expression
from lagrangelab.core.model.model import Model, load_model, model_key
from lagrangelab.core.symbolic.derivation import STEP_IDS, Derivation, Step, derive_equations

__all__ = [
    "Derivation", "Model", "ModelError", "Step", "STEP_IDS", "builtin_data", "builtin_ids",
    "derive_equations", "load_builtin", "load_model", "model_key", "parse_expression", "planar_arm",
]
