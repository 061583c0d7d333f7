"""The course as read: every lesson of a folder in course order, the problems found, the
look-ups of the answer-checking endpoints, and the checks that need derivations (a derive
block's step and equations, and the gating of derivations that show an exercise's answer)."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lagrangelab.core.errors import ModelError
from lagrangelab.lessons.gating import gate_problems
from lagrangelab.lessons.records import Lesson, LessonError
from lagrangelab.lessons.spec import SLUG_RE, suggest

log = logging.getLogger("lagrangelab.lessons.loader")

@dataclass
class LessonLibrary:
    """All lessons of a folder in course order, and every problem found reading them."""

    folder: Path
    lessons: dict[str, Lesson]
    errors: list[LessonError]
    deferred: list[dict[str, Any]] = field(default_factory=list)
    _gate_lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    def ordered(self) -> list[Lesson]:
        """The pages in index order (reference pages among them)."""
        return sorted(self.lessons.values(), key=lambda les: les.position)

    def numbered(self) -> list[Lesson]:
        """The lessons proper, in order (reference pages left out)."""
        return [les for les in self.ordered() if les.kind == "lesson"]

    def references(self) -> list[Lesson]:
        """The reference pages (the notation page), linked from every lesson."""
        return [les for les in self.ordered() if les.kind == "reference"]

    def _find(self, kind: str, block_id: str, what: str) -> tuple[Lesson, dict[str, Any], dict[str, Any]]:
        if isinstance(block_id, str):
            for lesson in self.lessons.values():
                if block_id in lesson.stable_ids:
                    block = next((b for b in lesson.blocks if b["id"] == block_id), None)
                    if block is not None and block["kind"] == kind and "error" not in block:
                        return lesson, block, lesson.secrets.get(block_id, {})
        # the contract's 404 for lesson content that does not exist (no new error code)
        raise ModelError("unknown_lesson", f"There is no {what} '{str(block_id)[:80]}' in the course.", "id")

    def concept(self, concept_id: str) -> tuple[Lesson, dict[str, Any], dict[str, Any]]:
        """(lesson, served block, secrets) of the concept check ``concept_id`` (``unknown_lesson`` if none)."""
        return self._find("concept", concept_id, "concept check")

    def exercise(self, exercise_id: str) -> tuple[Lesson, dict[str, Any], dict[str, Any]]:
        """(lesson, served block, secrets) of the exercise with the given ``id`` (``unknown_lesson`` if none)."""
        return self._find("exercise", exercise_id, "exercise")

    def note(self, slug: str, note_id: str) -> tuple[dict[str, Any], str]:
        """(served block, HTML) of the gated note ``note_id`` of lesson ``slug``
        (``unknown_lesson`` if the lesson has no gated note of that id)."""
        lesson = self.get(slug)
        block = next((b for b in lesson.blocks if b["id"] == note_id and b["kind"] == "note" and b.get("gate")), None)
        if block is None:
            raise ModelError("unknown_lesson", f"Lesson '{slug}' has no gated note '{str(note_id)[:80]}'.", "id")
        return block, lesson.secrets[note_id]["text_html"]

    def get(self, slug: str) -> Lesson:
        """The lesson ``slug`` (``ModelError('unknown_lesson')`` if there is none)."""
        if not isinstance(slug, str) or not SLUG_RE.match(slug) or slug not in self.lessons:
            raise ModelError("unknown_lesson", f"There is no lesson '{str(slug)[:80]}'.", "slug")
        return self.lessons[slug]

    def check_steps(self, steps_of: Callable[[str], Any], slug: str | None = None) -> list[LessonError]:
        """Check derive blocks against the model's actual derivation.

        ``steps_of(model)`` returns the step ids of the model's derivation, or a mapping step id
        → the left-hand sides it shows (then the blocks' ``equations`` are checked too); only
        blocks with a non-standard step id or an ``equations`` list are checked. New problems are
        added to :attr:`errors`, to the lesson and to the block (``block["error"]``).
        """
        found = []
        for item in list(self.deferred):
            lesson = next((les for les in self.lessons.values() if les.file == item["file"]), None)
            if slug is not None and (lesson is None or lesson.slug != slug):
                continue
            self.deferred.remove(item)
            block = item["block"]
            missing: list[str] = []
            try:
                steps = steps_of(item["model"])
            except ModelError as err:
                msg = f"Cannot derive {_name(item['model'])} to check step '{item['step']}': {err.message}"
            else:
                block["step_checked"] = True
                shown = steps.get(item["step"]) if isinstance(steps, dict) else None
                missing = [e for e in item["equations"] if shown is not None and e not in shown]
                if item["step"] in steps and not missing:
                    continue
                if missing:
                    msg = (f"Step '{item['step']}' of {_name(item['model'])} shows no equation "
                           f"{', '.join(repr(e) for e in missing)}; it shows {', '.join(shown) or 'none'}.")
                else:
                    msg = (f"Unknown step '{item['step']}' for {_name(item['model'])}"
                           f"{suggest(item['step'], steps)}; its derivation has: {', '.join(steps)}.")
            err_ = LessonError(item["file"], item["equations_line"] if missing else item["line"], msg)
            block["error"] = msg
            found.append(err_)
            self.errors.append(err_)
            if lesson is not None:
                lesson.errors.append(err_)
            log.error("%s", err_)
        return found


    def check_gates(self, derivation_of: Callable[[Any], Any], slug: str | None = None) -> list[LessonError]:
        """Derive it yourself first: find the derive blocks that show an exercise's answer
        (:mod:`.gating`), gate those after their exercise, and refuse (``block["error"]``, a
        problem with file and line) those before it without ``gate``. ``derivation_of(model)``
        derives a model; each lesson is gated once per reading (run :meth:`check_steps` first)."""
        found = []
        with self._gate_lock:
            for lesson in self.ordered():
                if lesson.gated or (slug is not None and lesson.slug != slug):
                    continue
                lesson.gated = True
                problems = gate_problems(lesson.blocks, lesson.secrets, lesson.stable_ids, derivation_of,
                                         lambda b, les=lesson: les.gate_lines.get(b["id"], b["line"]))
                for block, (line, message) in problems:
                    err = LessonError(lesson.file, line, message)
                    block["error"] = message
                    block.pop("gate", None)
                    found.append(err)
                    self.errors.append(err)
                    lesson.errors.append(err)
                    log.error("%s", err)
        return found


def _name(model: Any) -> str:
    return str(model.get("name", "the model file")) if isinstance(model, dict) else str(model)

