"""The records of the course: a lesson ready to serve, and a problem found in a lesson file."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lagrangelab.lessons.markdown import render_inline


class LessonError(Exception):
    """A problem in a lesson file: ``file`` (relative path), 1-based ``line``, ``message``."""

    def __init__(self, file: str, line: int, message: str) -> None:
        super().__init__(f"{file}:{line}: {message}")
        self.file = file
        self.line = line
        self.message = message

    def as_dict(self) -> dict[str, Any]:
        return {"file": self.file, "line": self.line, "message": self.message}

    def __eq__(self, other: object) -> bool:
        return isinstance(other, LessonError) and self.as_dict() == other.as_dict()

    def __hash__(self) -> int:
        return hash((self.file, self.line, self.message))


@dataclass
class Lesson:
    """One lesson, ready to serve; ``blocks`` are the live blocks in page order."""

    slug: str
    title: str
    summary: str
    order: int
    goals: list[str]
    models: list[str]
    html: str
    blocks: list[dict[str, Any]]
    file: str
    errors: list[LessonError] = field(default_factory=list)
    #: "lesson" (numbered) or "reference" (served in the course, not numbered: the notation page)
    kind: str = "lesson"
    #: what the lesson builds on, as HTML items (Markdown in the front matter)
    prerequisites_html: list[str] = field(default_factory=list)
    #: the place in index.yaml (1-based); ``order`` is the lesson's number, 0 for a reference page
    position: int = 0
    #: block id → what is never served: an exercise's ``answer``, ``solution_html`` (and
    #: ``model``, ``target``), a concept check's ``correct`` index, ``explanations_html``, ``claims``
    secrets: dict[str, dict[str, Any]] = field(default_factory=dict, repr=False)
    #: the ids an author gave (exercise and concept ``id``) → the line of their block: unique
    #: across the course, so that progress, answers and solutions can be keyed by them alone
    stable_ids: dict[str, int] = field(default_factory=dict, repr=False)
    #: derive block id → the line of its ``gate`` key (the fence line without one)
    gate_lines: dict[str, int] = field(default_factory=dict, repr=False)
    #: have the derive blocks been gated against the derivations (:meth:`LessonLibrary.check_gates`)?
    gated: bool = field(default=False, repr=False)

    def summary_json(self) -> dict[str, Any]:
        """The ``GET /api/lessons`` entry (contract fields plus exercises, concept checks, errors)."""
        return {
            "slug": self.slug, "title": self.title, "summary": self.summary, "order": self.order,
            "kind": self.kind,
            "exercises": [b["id"] for b in self.blocks if b["kind"] == "exercise"],
            "concepts": [b["id"] for b in self.blocks if b["kind"] == "concept"],
            "errors": [e.as_dict() for e in self.errors],
        }

    def to_json(self) -> dict[str, Any]:
        """The ``GET /api/lessons/{slug}`` answer."""
        return {
            "slug": self.slug, "title": self.title, "summary": self.summary, "order": self.order,
            "kind": self.kind, "prerequisites_html": self.prerequisites_html,
            "goals": self.goals, "goals_html": [render_inline(g) for g in self.goals],
            "models": self.models, "html": self.html, "blocks": self.blocks,
            "errors": [e.as_dict() for e in self.errors],
        }

