"""Optional parts of a derivation, as registered extensions.

Every model gets the steps of :mod:`.steps`. An :class:`Extension` adds more for the models its
structure fits (never by a model's name): it says whether it :meth:`~Extension.applies` to a
model, derives its result from the finished generic derivation, makes the steps a student reads
and names its check targets. :data:`EXTENSIONS` lists them in the order they run (a later one may
read an earlier one's result); the derivation keeps each result in ``d.extensions[name]``.

Each extension's JSON section is written by the output layer (``core.output.sections``, keyed by
the same name), since the symbolic layer does not import the output layer.
"""

from __future__ import annotations

from typing import Any, Protocol

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.model import Model
from lagrangelab.core.symbolic.planar_body import (
    BodyFrameCommentary,
    body_frame_commentary,
    planar_body,
)
from lagrangelab.core.symbolic.planar_body_steps import planar_body_steps
from lagrangelab.core.symbolic.records import Derivation, Step
from lagrangelab.core.symbolic.speeds import SpeedsResult, derive_speeds, speed_steps

__all__ = ["Extension", "SpeedsExtension", "PlanarBodyExtension", "EXTENSIONS", "extension_targets", "run_extension"]


class Extension(Protocol):
    """What an optional part of the derivation provides."""

    #: its key in ``Derivation.extensions`` and in the output layer's JSON sections
    name: str
    #: the check targets it adds, as :data:`.check.TARGETS` lists them (``name:k`` for a list)
    target_names: tuple[str, ...]

    def applies(self, model: Model) -> bool:
        """Whether the model's structure fits (cheap: read from the model alone)."""

    def derive(self, d: Derivation) -> Any | None:
        """Its result from the generic derivation ``d`` (None: the structure does not fit after all)."""

    def steps(self, d: Derivation, result: Any) -> list[Step]:
        """The steps a student reads (``d.extensions[name]`` already holds ``result``)."""

    def targets(self, result: Any) -> dict[str, Any]:
        """Its check targets: name → an expression, or a list of them (indexed ``name:k``)."""


class SpeedsExtension:
    """The equations in the speeds a model declares (:mod:`.speeds`)."""

    name = "speeds"
    target_names = ("speed_equation:k",)

    def applies(self, model: Model) -> bool:
        return model.speeds is not None

    def derive(self, d: Derivation) -> SpeedsResult:
        return derive_speeds(d)

    def steps(self, d: Derivation, result: SpeedsResult) -> list[Step]:
        return speed_steps(d)

    def targets(self, result: SpeedsResult) -> dict[str, Any]:
        return {"speed_equation": list(result.equations)}


class PlanarBodyExtension:
    """The lecture's commentary on a floating planar body in body-frame speeds (:mod:`.planar_body`, its steps in :mod:`.planar_body_steps`)."""

    name = "planar_body"
    target_names = ("body_frame_equation:k", "body_frame_momentum:k", "reduced_equation:k", "lateral_force")

    def applies(self, model: Model) -> bool:
        if model.speeds is None:
            return False
        try:
            planar_body(model)
        except ModelError:
            return False
        return True

    def derive(self, d: Derivation) -> BodyFrameCommentary | None:
        return body_frame_commentary(d)

    def steps(self, d: Derivation, result: BodyFrameCommentary) -> list[Step]:
        return planar_body_steps(d, result)

    def targets(self, result: BodyFrameCommentary) -> dict[str, Any]:
        return result.targets()


#: the registered extensions, in the order they run
EXTENSIONS: tuple[Extension, ...] = (SpeedsExtension(), PlanarBodyExtension())


def run_extension(ext: Extension, d: Derivation) -> list[Step]:
    """Derive ``ext``'s result for ``d``, keep it in ``d.extensions`` and return its steps."""
    if not ext.applies(d.model):
        return []
    result = ext.derive(d)
    if result is None:
        return []
    d.extensions[ext.name] = result
    return ext.steps(d, result)


def extension_targets(d: Derivation) -> dict[str, Any]:
    """The check targets of every extension that applied to ``d``."""
    out: dict[str, Any] = {}
    for ext in EXTENSIONS:
        result = d.extensions.get(ext.name)
        if result is not None:
            out |= ext.targets(result)
    return out
