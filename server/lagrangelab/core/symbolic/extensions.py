"""Optional parts of a derivation, as registered extensions.

Every model gets the steps of :mod:`.steps`. An :class:`Extension` adds more for the models its
structure fits (never by a model's name): it says whether it :meth:`~Extension.applies` to a
model, derives its result from the finished generic derivation, makes the steps a student reads
and names its check targets. :data:`EXTENSIONS` lists them in the order they run (a later one may
read an earlier one's result); the derivation keeps each result in ``d.extensions[name]``.

An extension also says, by name only, what the layers above do with the models it applied to:
the first-order form a simulation integrates (:attr:`~Extension.simulator_form`, e.g.
``"speeds"``), the scene that draws them (:meth:`~Extension.scene_kind`), the column names of
the result arrays it adds (:meth:`~Extension.output_columns`) and the aliases of result keys
(:attr:`~Extension.output_aliases`). The layers above keep their own adapters keyed by those
names (``core.numeric.form.FORMS``, ``scene.hub.SCENE_SESSIONS``, ``core.output.sections``), so
the symbolic layer imports none of them, and they ask this module
(:func:`simulator_form`, :func:`scene_kind`, :func:`output_columns`, :func:`output_aliases`,
:func:`result_of`) instead of testing the derivation for its optional parts.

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

__all__ = ["Extension", "SpeedsExtension", "PlanarBodyExtension", "EXTENSIONS", "COORDINATES", "extension_targets",
           "run_extension", "applied", "result_of", "simulator_form", "simulator_forms", "scene_kind", "output_columns",
           "output_aliases"]

#: the name of the form every model has: its coordinates, v = q̇
COORDINATES = "coordinates"


class Extension(Protocol):
    """What an optional part of the derivation provides."""

    @property
    def name(self) -> str:
        """Its key in ``Derivation.extensions`` and in the output layer's JSON sections."""

    @property
    def target_names(self) -> tuple[str, ...]:
        """The check targets it adds, as :data:`.check.TARGETS` lists them (``name:k`` for a list)."""

    @property
    def simulator_form(self) -> str | None:
        """The name of the first-order form a simulation of these models runs in (None: the
        coordinates, or what an earlier extension chose)."""

    @property
    def output_aliases(self) -> tuple[tuple[str, str], ...]:
        """Result keys of a simulation given under another name as well: (alias, key) pairs."""

    def applies(self, model: Model) -> bool:
        """Whether the model's structure fits (cheap: read from the model alone)."""

    def derive(self, d: Derivation) -> Any | None:
        """Its result from the generic derivation ``d`` (None: the structure does not fit after all)."""

    def steps(self, d: Derivation, result: Any) -> list[Step]:
        """The steps a student reads (``d.extensions[name]`` already holds ``result``)."""

    def targets(self, result: Any) -> dict[str, Any]:
        """Its check targets: name → an expression, or a list of them (indexed ``name:k``)."""

    def scene_kind(self, d: Derivation, result: Any) -> str | None:
        """The name of the scene that draws ``d`` (None: no opinion, the generic scenes)."""

    def output_columns(self, d: Derivation, result: Any) -> dict[str, list[str]]:
        """Column names of the result arrays a numeric answer gains with this extension, by key."""


class SpeedsExtension:
    """The equations in the speeds a model declares (:mod:`.speeds`)."""

    name = "speeds"
    target_names = ("speed_equation:k",)
    simulator_form = "speeds"
    output_aliases = ()

    def applies(self, model: Model) -> bool:
        return model.speeds is not None

    def derive(self, d: Derivation) -> SpeedsResult:
        return derive_speeds(d)

    def steps(self, d: Derivation, result: SpeedsResult) -> list[Step]:
        return speed_steps(d)

    def targets(self, result: SpeedsResult) -> dict[str, Any]:
        return {"speed_equation": list(result.equations)}

    def scene_kind(self, d: Derivation, result: SpeedsResult) -> str | None:
        return None

    def output_columns(self, d: Derivation, result: SpeedsResult) -> dict[str, list[str]]:
        """``nu``: every speed ν; ``wrench``: the forces dual to them (w = Pᵀ τ)."""
        return {"nu": [str(s) for s in result.nu], "wrench": [str(s) for s in result.inputs]}


class PlanarBodyExtension:
    """The lecture's commentary on a floating planar body in body-frame speeds (:mod:`.planar_body`, its steps in :mod:`.planar_body_steps`)."""

    name = "planar_body"
    target_names = ("body_frame_equation:k", "reduced_equation:k", "lateral_force")
    simulator_form = None
    #: the coordinates of a planar body are its pose (X, Y, ψ)
    output_aliases = (("pose", "q"),)
    #: the scene of a free floating body, and of one on wheels with no side slip (Kane's speeds)
    FREE, NO_SIDE_SLIP = "free_planar_body", "planar_body_no_side_slip"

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

    def scene_kind(self, d: Derivation, result: BodyFrameCommentary) -> str | None:
        if d.constraint_matrix is None:
            return self.FREE
        return self.NO_SIDE_SLIP if result.reduced is not None else None

    def output_columns(self, d: Derivation, result: BodyFrameCommentary) -> dict[str, list[str]]:
        return {}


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


def applied(d: Derivation) -> list[tuple[Extension, Any]]:
    """(extension, result) of every registered extension that applied to ``d``, in order."""
    return [(ext, d.extensions[ext.name]) for ext in EXTENSIONS if d.extensions.get(ext.name) is not None]


def result_of(d: Derivation, name: str) -> Any | None:
    """The result of the extension called ``name`` for ``d`` (None: it did not apply); for the
    adapters of one extension (its numeric form, its scene), which know what it holds."""
    return d.extensions.get(name)


def simulator_forms(d: Derivation) -> list[str]:
    """The names of the forms ``d`` can be simulated in: its coordinates, then each extension's."""
    return [COORDINATES, *(ext.simulator_form for ext, _ in applied(d) if ext.simulator_form is not None)]


def simulator_form(d: Derivation) -> str:
    """The form a simulation of ``d`` runs in: the last applied extension's, else the coordinates."""
    return simulator_forms(d)[-1]


def scene_kind(d: Derivation) -> str | None:
    """The scene the last applied extension with an opinion names for ``d`` (None: the generic ones)."""
    kind = None
    for ext, result in applied(d):
        kind = ext.scene_kind(d, result) or kind
    return kind


def output_columns(d: Derivation) -> dict[str, list[str]]:
    """Column names of the extra result arrays of ``d``'s numeric answers, by result key."""
    out: dict[str, list[str]] = {}
    for ext, result in applied(d):
        out |= ext.output_columns(d, result)
    return out


def output_aliases(d: Derivation) -> dict[str, str]:
    """Result keys a simulation of ``d`` also gives under another name (alias → key)."""
    out: dict[str, str] = {}
    for ext, _ in applied(d):
        out |= dict(ext.output_aliases)
    return out
