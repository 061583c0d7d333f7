"""What the mobile-robot scenes draw of a floating planar body, from the model's own structure.

- :class:`BodyOffset`: the body-frame offset r_BC of the centre of mass C from the reference
  point B, as the planar-body extension found it (its result's ``result.body.r_bc``, i.e.
  Rᵀ(r_C − r_B) of the model's own centre of mass), compiled in the parameters; which
  parameters move C and which set the mass and the inertia follow from the free symbols of
  those expressions, never from their names.
- :func:`wheels_of`: the wheels' track and radius from the model's ``scene.wheels`` (None when
  the model gives none).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.expressions import parse_expression
from lagrangelab.core.symbolic.extensions import PlanarBodyExtension, result_of
from lagrangelab.core.symbolic.planar_body import BodyFrameCommentary
from lagrangelab.scene.geometry import scene_field

__all__ = ["BodyOffset", "Wheels", "wheels_of"]


def _used(model: Any, *exprs: Any) -> list[str]:
    """Names of the model's parameters that occur in ``exprs`` (the model's order)."""
    free: set[sp.Symbol] = set()
    for e in exprs:
        free |= sp.sympify(e).free_symbols
    return [str(s) for s in model.parameters if s in free]


def _compiled(model: Any, exprs: list[Any]) -> Callable[[dict[str, float]], np.ndarray]:
    symbols = list(model.parameters)
    f = sp.lambdify(symbols, sp.Matrix(exprs), modules="numpy")

    def at(values: dict[str, float]) -> np.ndarray:
        args = [float(values.get(str(s), model.parameters[s])) for s in symbols]
        return np.asarray(f(*args), dtype=float).reshape(-1)

    return at


class BodyOffset:
    """r_BC(p) of a derivation's floating planar body (body frame, metres)."""

    def __init__(self, derivation: Any) -> None:
        bf: BodyFrameCommentary | None = result_of(derivation, PlanarBodyExtension.name)
        if bf is None:
            raise ModelError("bad_shape", "This scene needs a floating planar body in body-frame speeds.", "model.speeds")
        body = bf.result.body
        model = derivation.model
        self._at = _compiled(model, [body.r_bc[0], body.r_bc[1]])
        #: parameters that move C in the body (their sliders get a ± range around B)
        self.offset_names = _used(model, body.r_bc[0], body.r_bc[1])
        #: parameters of the body's mass and yaw inertia
        self.inertial_names = [n for n in _used(model, body.mass, body.inertia) if n not in self.offset_names]

    def at(self, values: dict[str, float]) -> np.ndarray:
        """(x_BC, y_BC) at these parameter values (the model's defaults for names not given)."""
        return self._at(values)


class Wheels:
    """The two wheels on the axle through B: ``track`` (distance between them) and ``radius``."""

    def __init__(self, model: Any, track: str, radius: str) -> None:
        allowed = {str(s): s for s in model.parameters}
        self._at = _compiled(model, [parse_expression(track, allowed, "model.scene.wheels.track"),
                                     parse_expression(radius, allowed, "model.scene.wheels.radius")])

    def at(self, values: dict[str, float]) -> tuple[float, float]:
        """(half-track b, radius ρ) at these parameter values."""
        track, radius = self._at(values)
        return 0.5 * float(track), float(radius)


def wheels_of(model: Any) -> Wheels | None:
    """The model's wheels (``scene.wheels``), or None."""
    f = scene_field(model)
    if f is None or f.wheel_track is None or f.wheel_radius is None:
        return None
    return Wheels(model, f.wheel_track, f.wheel_radius)
