"""GET /api/lessons, GET /api/lessons/{slug} and GET /api/lesson-errors.

The lessons are read from ``lessons/`` (or ``$LAGRANGELAB_LESSONS``) by the app's
:class:`~lagrangelab.lessons.loader.LessonStore` (``app.state.lessons``), and re-read when a file
changes, so an instructor edits Markdown and reloads the page. Slugs come only from the files
read; a request's slug is never used as a path.
"""

from __future__ import annotations

import functools
from typing import Any

from fastapi import APIRouter

from lagrangelab.api.deps import LessonsDep, ServiceDep
from lagrangelab.app.service import ModelService

router = APIRouter(prefix="/api", tags=["lessons"])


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


@router.get("/lessons/{slug:path}")
def read_lesson(slug: str, lessons: LessonsDep, service: ServiceDep) -> dict[str, Any]:
    """One lesson: its rendered HTML (math left as TeX for KaTeX) and its live blocks."""
    library = lessons.library()
    lesson = library.get(slug)  # unknown_lesson (404) for anything that is not a served slug
    library.check_steps(functools.partial(steps_shown, service), slug)  # model-specific steps
    return lesson.to_json()
