"""GET /api/lessons, GET /api/lessons/{slug}, GET /api/lesson-errors and POST /api/concept-check.

The lessons are read from ``lessons/`` (or ``$LAGRANGELAB_LESSONS``) by the app's
:class:`~lagrangelab.lessons.loader.LessonStore` (``app.state.lessons``), and re-read when a file
changes, so an instructor edits Markdown and reloads the page. Slugs come only from the files
read; a request's slug is never used as a path.

A concept check's right choice and its explanations stay on the server (the lesson JSON has the
choices' texts only); ``POST /api/concept-check`` answers one choice with ``{"correct",
"explanation"}``, keyed by the check's course-wide ``id`` so that a class server can record it.
"""

from __future__ import annotations

import functools
from typing import Any

from fastapi import APIRouter

from lagrangelab.api.deps import ClassesDep, LessonsDep, ServiceDep, StudentDep
from lagrangelab.api.one_hop import OneHopRoute
from lagrangelab.api.schemas import ConceptCheckRequest
from lagrangelab.app.service import ModelService

router = APIRouter(prefix="/api", tags=["lessons"], route_class=OneHopRoute)


def steps_shown(service: ModelService, model: str) -> dict[str, list[str]]:
    """Step id → the left-hand sides it shows, from the model's (cached) derivation."""
    return {s["id"]: [e["lhs"] for e in s["equations"]] for s in service.derive_json(model)["steps"]}


@router.get("/lessons")
def read_lessons(lessons: LessonsDep) -> list[dict[str, Any]]:
    """The lessons in course order: slug, title, summary, order (and exercise ids, problems)."""
    return [lesson.summary_json() for lesson in lessons.library().ordered()]


@router.get("/lesson-errors")
def read_lesson_errors(lessons: LessonsDep) -> dict[str, Any]:
    """Every problem found in the lesson files, with file and line (empty when all is well)."""
    library = lessons.library()
    return {"folder": library.folder.name, "errors": [e.as_dict() for e in library.errors],
            "unchecked_blocks": len(library.deferred)}


@router.get("/lessons/{slug}/notes/{note_id}")
def read_gated_note(slug: str, note_id: str, lessons: LessonsDep) -> dict[str, Any]:
    """The text of a note that gives an exercise's answer away (``gate``): the page asks for it
    once the student has attempted that exercise or revealed it. 404 ``unknown_lesson`` for a
    lesson without such a note."""
    block, html = lessons.library().note(slug, note_id)
    return {"id": block["id"], "gate": block["gate"], "text_html": html}


@router.get("/lessons/{slug:path}")
def read_lesson(slug: str, lessons: LessonsDep, service: ServiceDep) -> dict[str, Any]:
    """One lesson: its rendered HTML (math left as TeX for KaTeX) and its live blocks."""
    library = lessons.library()
    lesson = library.get(slug)  # unknown_lesson (404) for anything that is not a served slug
    library.check_steps(functools.partial(steps_shown, service), slug)  # model-specific steps
    library.check_gates(service.derive, slug)  # derive blocks that show an exercise's answer
    return lesson.to_json()


@router.post("/concept-check")
def create_concept_check(body: ConceptCheckRequest, classes: ClassesDep, student: StudentDep) -> dict[str, Any]:
    """Is ``choice`` the right answer of concept check ``id``? The explanation of that choice
    (HTML, TeX left for KaTeX) comes back either way; a joined student's answer is recorded
    first (``"recorded": true``; ``"first_correct"``: a concept check scores its first choice)."""
    return classes.answer_concept(student.joined(), body.id, body.choice)
