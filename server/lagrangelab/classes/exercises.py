"""The course's exercises, as the server knows them: id → lesson, model and target.

They are the ``exercise`` blocks of the lessons (``GET /api/lessons/{slug}``), in course order.
A recorded answer is checked against the model and target of its exercise here, never against
what the browser sends, so answering an easier question cannot mark an exercise solved. The
catalog follows the lesson store: edit a lesson and the next request sees its exercises.
"""

from __future__ import annotations

import functools
import logging
import threading
from dataclasses import dataclass
from typing import Any

from lagrangelab.classes.errors import ClassError
from lagrangelab.lessons.loader import LessonLibrary, LessonStore

__all__ = ["Catalog", "Exercise", "ExerciseCatalog"]

log = logging.getLogger("lagrangelab.classes")


@dataclass(frozen=True)
class Exercise:
    id: str
    slug: str
    model: Any  #: a built-in model id, or the model of a lesson's model file (None: a concept check)
    target: str | None
    kind: str = "exercise"  #: "exercise" (a typed answer) or "concept" (a chosen option)


@dataclass(frozen=True)
class Catalog:
    """The exercises of one reading of the lessons, in course order."""

    exercises: tuple[Exercise, ...]

    @property
    def ids(self) -> list[str]:
        return [e.id for e in self.exercises]

    @functools.cached_property
    def by_id(self) -> dict[str, Exercise]:
        return {e.id: e for e in self.exercises}

    def get(self, exercise_id: str) -> Exercise:
        """The exercise ``exercise_id``; ``unknown_exercise`` (404) if the course has none."""
        exercise = self.by_id.get(exercise_id) if isinstance(exercise_id, str) else None
        if exercise is not None:
            return exercise
        raise ClassError("unknown_exercise", f"The course has no exercise '{str(exercise_id)[:80]}'.", "exercise")

    @classmethod
    def of(cls, library: LessonLibrary) -> Catalog:
        seen: dict[str, Exercise] = {}
        for lesson in library.ordered():
            for block in lesson.blocks:
                if block.get("kind") == "concept" and block.get("id"):
                    exercise = Exercise(block["id"], lesson.slug, None, None, "concept")
                elif block.get("kind") != "exercise" or not block.get("model") or not block.get("target"):
                    continue
                else:
                    model = block["model"] if isinstance(block["model"], dict) else str(block["model"])  # an id or a model file's model
                    exercise = Exercise(block["id"], lesson.slug, model, str(block["target"]))
                if exercise.id in seen:
                    log.error("exercise id %r is used in %s and %s; answers go to the first", exercise.id,
                              seen[exercise.id].slug, lesson.slug)
                    continue
                seen[exercise.id] = exercise
        return cls(tuple(seen.values()))


class ExerciseCatalog:
    """The catalog of a lesson store, rebuilt when the store re-reads its files."""

    def __init__(self, lessons: LessonStore) -> None:
        self.lessons = lessons
        self._lock = threading.Lock()
        self._library: LessonLibrary | None = None
        self._catalog = Catalog(())

    def current(self) -> Catalog:
        library = self.lessons.library()
        with self._lock:
            if library is not self._library:
                self._catalog, self._library = Catalog.of(library), library
            return self._catalog
