"""GET /api/lessons, GET /api/lessons/{slug} and GET /api/lesson-errors.

The lessons are read from ``lessons/`` (or ``$LAGRANGELAB_LESSONS``) by
:mod:`lagrangelab.lessons`, and re-read when a file changes, so an instructor edits Markdown
and reloads the page. Slugs come only from the files read; a request's slug is never used as a
path.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter

from ...lessons import LessonStore
from ...service import service

router = APIRouter(prefix="/api", tags=["lessons"])

store = LessonStore()


def use_folder(folder: str | Path | None) -> LessonStore:
    """Serve the lessons of ``folder`` (tests and instructors' own courses); returns the store."""
    global store
    store = LessonStore(folder)
    return store


def steps_shown(model: str) -> dict[str, list[str]]:
    """Step id → the left-hand sides it shows, from the model's (cached) derivation."""
    return {s["id"]: [e["lhs"] for e in s["equations"]] for s in service.derive_json(model)["steps"]}


@router.get("/lessons")
def read_lessons() -> list[dict[str, Any]]:
    """The lessons in course order: slug, title, summary, order (and exercise ids, problems)."""
    return [lesson.summary_json() for lesson in store.library().ordered()]


@router.get("/lesson-errors")
def read_lesson_errors() -> dict[str, Any]:
    """Every problem found in the lesson files, with file and line (empty when all is well)."""
    library = store.library()
    return {"folder": library.folder.name, "errors": [e.as_dict() for e in library.errors],
            "unchecked_blocks": len(library.deferred)}


@router.get("/lessons/{slug:path}")
def read_lesson(slug: str) -> dict[str, Any]:
    """One lesson: its rendered HTML (math left as TeX for KaTeX) and its live blocks."""
    library = store.library()
    lesson = library.get(slug)  # unknown_lesson (404) for anything that is not a served slug
    library.check_steps(steps_shown, slug)  # model-specific steps, against the real derivation
    return lesson.to_json()
