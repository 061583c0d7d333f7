"""The size limits a model and its expressions are read under (a class server may lower them).

Plain records with no sympy: the server's settings (:mod:`lagrangelab.app.config`) take their
defaults from here, so a command that only reads settings (the class database's) does not import
the engine.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DEFAULT_LIMITS", "DEFAULT_MODEL_LIMITS", "ExpressionLimits", "ModelLimits"]


@dataclass(frozen=True)
class ExpressionLimits:
    """Bounds on one expression string; past them the parser answers ``too_large``."""

    max_length: int = 4000
    max_depth: int = 40
    max_nodes: int = 600
    max_exponent: int = 64
    max_integer_digits: int = 30
    #: most decimal digits of a number produced by a power of numbers (``7**64`` has 55)
    max_power_digits: int = 200


DEFAULT_LIMITS = ExpressionLimits()


@dataclass(frozen=True)
class ModelLimits:
    """Size limits for one model (a class server may lower them)."""

    max_coordinates: int = 12
    max_bodies: int = 12
    max_parameters: int = 64
    max_inputs: int = 12
    max_forces: int = 24
    max_constraints: int = 6
    expression: ExpressionLimits = ExpressionLimits()


DEFAULT_MODEL_LIMITS = ModelLimits()
