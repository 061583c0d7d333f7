"""The lessons: Markdown files with YAML front matter and live blocks, ordered by an index file.

``lessons/index.yaml`` lists the slugs in course order; each ``lessons/*.md`` starts with front
matter (``slug``, ``title``, ``summary``, ``models``, ``goals``) and holds Markdown with ``$…$``
and ``$$…$$`` math and fenced *directives* (``derive``, ``exercise``, ``plot``, ``scene``,
``note``, ``concept``, ``figure``) whose bodies are YAML. See ``docs/lessons-format.md``. A page
with ``kind: reference`` in its front matter (the notation page) is served in the course but not
numbered; ``prerequisites`` lists what a lesson builds on (Markdown, linked on the page).

What a student must earn stays on the server: an exercise's ``answer`` and ``solution`` and a
concept check's correct choice and explanations are read into :attr:`Lesson.secrets` (by block
id), never into the served blocks; :meth:`LessonLibrary.concept` and
:meth:`LessonLibrary.exercise` look them up for the answer-checking endpoints.

Reading a folder never raises for a problem in a lesson: every problem becomes a
:class:`LessonError` with the file and the line, collected in :attr:`LessonLibrary.errors`
(and on the lesson concerned), so an instructor sees all of them at once. The math is kept as
TeX for KaTeX in the browser (``<span class="math inline">``, ``<div class="math display">``)
and each directive becomes a placeholder ``<div class="live" data-kind=… data-id=…>`` plus an
entry of :attr:`Lesson.blocks`.

The parts, one concept each: :mod:`.spec` (what a file may say), :mod:`.markdown` (Markdown with
math), :mod:`.records` (:class:`Lesson`, :class:`LessonError`), :mod:`.reader` (one file, with the
checks of each directive in :mod:`.exercise_blocks`, :mod:`.plot_blocks`, :mod:`.page_blocks` on
:mod:`.reader_base`) and :mod:`.library` (:class:`LessonLibrary`). This module reads the folder
(:func:`load_lessons`, :class:`LessonStore`) and keeps the public names.

No web imports here: the API, the pages and ``python -m lagrangelab.lessons.loader`` share this module.
"""

from __future__ import annotations

import logging
import math
import os
import re
import sys
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import yaml

from lagrangelab.app.resources import lessons_dir
from lagrangelab.core.model.builtin import builtin_ids
from lagrangelab.lessons.library import LessonLibrary
from lagrangelab.lessons.markdown import render_markdown
from lagrangelab.lessons.reader import LessonReader
from lagrangelab.lessons.records import Lesson, LessonError
from lagrangelab.lessons.spec import (
    DIRECTIVES,
    FIGURES_DIR,  # noqa: F401 (re-exported: the figures the pages may show)
    SLUG_RE,
    yaml_line,
    yaml_message,
)

__all__ = [
    "LessonError", "Lesson", "LessonLibrary", "LessonStore", "load_lessons", "render_markdown",
    "DEFAULT_FOLDER", "DIRECTIVES", "SLUG_RE",
]

log = logging.getLogger("lagrangelab.lessons.loader")

#: The lessons folder (the repository's ``lessons/``, or the installed package's copy; see
#: :mod:`lagrangelab.app.resources`); ``LAGRANGELAB_LESSONS`` overrides it.
DEFAULT_FOLDER = lessons_dir()


def _read_index(folder: Path, rel: Callable[[Path], str], errors: list[LessonError]) -> list[tuple[str, int]]:
    path = folder / "index.yaml"
    if not path.exists():
        errors.append(LessonError(rel(path), 1, "There is no index.yaml: it must list the lesson slugs in order."))
        return []
    text = path.read_text(encoding="utf-8")
    try:
        data = yaml.safe_load(text) or {}
    except yaml.YAMLError as err:
        errors.append(LessonError(rel(path), yaml_line(err, 1), f"index.yaml is not valid YAML: {yaml_message(err)}."))
        return []
    items = data.get("lessons") if isinstance(data, dict) else None
    if not isinstance(items, list):
        errors.append(LessonError(rel(path), 1, "index.yaml must have a key 'lessons:' with a list of slugs."))
        return []
    lines = text.split("\n")
    out = []
    for item in items:
        line = next((j + 1 for j, t in enumerate(lines) if re.match(rf"^\s*-\s*{re.escape(str(item))}\s*(#.*)?$", t)), 1)
        if not isinstance(item, str) or not SLUG_RE.match(item):
            errors.append(LessonError(rel(path), line, f"{item!r} is not a lesson slug (lowercase words joined by '-')."))
            continue
        out.append((item, line))
    return out


def _unique_ids(ordered: list[Lesson], errors: list[LessonError]) -> None:
    """An author's ids are unique across the course: the later of two is reported and unserved."""
    first: dict[str, tuple[Lesson, int]] = {}
    for lesson in ordered:
        for bid, line in list(lesson.stable_ids.items()):
            if bid in first:
                other, other_line = first[bid]
                err = LessonError(lesson.file, line, f"The id '{bid}' is also used by {other.file}:{other_line}; "
                                                     "exercise and concept-check ids must be unique across the course.")
                errors.append(err)
                lesson.errors.append(err)
                del lesson.stable_ids[bid]
                block = next(b for b in lesson.blocks if b["id"] == bid)
                block["error"] = err.message
            else:
                first[bid] = (lesson, line)


def load_lessons(folder: str | Path | None = None, models: Iterable[str] | None = None) -> LessonLibrary:
    """Read ``folder`` (default :data:`DEFAULT_FOLDER` or ``$LAGRANGELAB_LESSONS``).

    ``models``: the known model ids (default :func:`builtin_ids` at call time).
    """
    folder = Path(folder or os.environ.get("LAGRANGELAB_LESSONS") or DEFAULT_FOLDER).resolve()
    known = set(models if models is not None else builtin_ids())
    base = folder.parent

    def rel(p: Path) -> str:
        try:
            return str(p.resolve().relative_to(base))
        except ValueError:
            return str(p)

    errors: list[LessonError] = []
    if not folder.is_dir():
        errors.append(LessonError(str(folder), 0, "The lessons folder does not exist."))
        return LessonLibrary(folder, {}, errors)
    index = _read_index(folder, rel, errors)
    order = {slug: i + 1 for i, (slug, _) in enumerate(index)}
    lessons: dict[str, Lesson] = {}
    deferred: list[dict[str, Any]] = []
    for path in sorted(folder.glob("*.md")):
        if path.name.lower() == "readme.md":
            continue
        reader = LessonReader(path, rel(path), known)
        lesson = reader.read(0)
        errors.extend(reader.errors)
        if lesson is None:
            continue
        if lesson.slug in lessons:
            err = LessonError(lesson.file, 1, f"Slug '{lesson.slug}' is also used by {lessons[lesson.slug].file}.")
            errors.append(err)
            continue
        if lesson.slug not in order:
            errors.append(LessonError(lesson.file, 1, f"Lesson '{lesson.slug}' is not listed in index.yaml, so it is not served; add it there."))
            continue
        lesson.position = order[lesson.slug]
        lessons[lesson.slug] = lesson
        deferred.extend(reader.deferred)
    number = 0
    for lesson in sorted(lessons.values(), key=lambda les: les.position):
        if lesson.kind == "lesson":  # lessons are numbered 1, 2, ... in index order; reference pages 0
            number += 1
            lesson.order = number
    _unique_ids(sorted(lessons.values(), key=lambda les: les.position), errors)
    for slug, line in index:
        if slug not in lessons:
            errors.append(LessonError(rel(folder / "index.yaml"), line,
                                      f"index.yaml lists '{slug}' but no lesson with that slug could be read."))
    if len({s for s, _ in index}) != len(index):
        dup = [s for s, _ in index if [x for x, _ in index].count(s) > 1]
        errors.append(LessonError(rel(folder / "index.yaml"), 1, f"index.yaml lists {dup[0]!r} more than once."))
    return LessonLibrary(folder, lessons, errors, deferred)


#: how often, at most, :meth:`LessonStore.library` looks at the files again, in seconds
RECHECK_S = 1.0


class LessonStore:
    """A library that reloads itself when a file of its folder changes (no restart needed).

    The files are looked at (a stat each) at most once every ``recheck_s`` seconds, not at every
    call: every page, recorded answer and progress read asks for the library, and the 31 stats
    of the course's files were 9 % of the server's samples under ``bench/load.py``'s class load. An
    edit is seen by the first request after that (0 looks at every call)."""

    def __init__(self, folder: str | Path | None = None, models: Callable[[], Iterable[str]] = builtin_ids,
                 recheck_s: float = RECHECK_S) -> None:
        self.folder = Path(folder or os.environ.get("LAGRANGELAB_LESSONS") or DEFAULT_FOLDER).resolve()
        self.models = models
        self.recheck_s = recheck_s
        self._lock = threading.Lock()
        self._library: LessonLibrary | None = None
        self._signature: tuple = ()
        self._looked = -math.inf  # (time.monotonic() of the last look at the files)

    def _stat(self) -> tuple:
        """(name, mtime, size) of each lesson, index and model file: compared at most once a
        ``recheck_s``, and read with ``os.scandir`` (a stat per file, no path objects)."""
        out: list[tuple[str, int, int]] = []
        for folder, suffixes in ((self.folder, (".md", ".yaml", ".json")), (self.folder / "models", (".json",))):
            try:
                with os.scandir(folder) as entries:
                    for entry in entries:
                        if entry.name.endswith(suffixes):
                            try:
                                st = entry.stat()
                            except OSError:
                                continue
                            out.append((entry.path, st.st_mtime_ns, st.st_size))
            except OSError:
                if folder == self.folder:
                    return ()
        return tuple(sorted(out))

    def library(self) -> LessonLibrary:
        """The current library (re-read when a lesson file or the index changed, as seen at
        most ``recheck_s`` seconds ago)."""
        now = time.monotonic()
        if self._library is not None and now - self._looked < self.recheck_s:
            return self._library
        signature = self._stat()
        self._looked = now
        with self._lock:
            if self._library is None or signature != self._signature:
                self._library = load_lessons(self.folder, self.models())
                self._signature = signature
                for err in self._library.errors:
                    log.error("lesson problem: %s", err)
                log.info("loaded %d lessons from %s (%d problems)", len(self._library.lessons),
                         self.folder, len(self._library.errors))
            return self._library


def main(argv: list[str] | None = None) -> int:
    """``python -m lagrangelab.lessons.loader [FOLDER] [--derive]``: list every problem, exit 1 if any.

    With ``--derive`` the non-standard step ids are checked against the real derivations.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    derive = "--derive" in args
    args = [a for a in args if a != "--derive"]
    if derive:
        from lagrangelab.app.composition import (
            build_service,  # (it registers the mobile robots' own steps)
        )

        service = build_service()
        lib = load_lessons(args[0] if args else None)
        lib.check_steps(lambda m: {s["id"]: [e["lhs"] for e in s["equations"]]
                                   for s in service.derive_json(m)["steps"]})
        lib.check_gates(service.derive)
    else:
        lib = load_lessons(args[0] if args else None)
    for les in lib.ordered():
        blocks = ", ".join(f"{b['kind']}" for b in les.blocks)
        print(f"{les.order:2d}. {les.slug}: {les.title} [{blocks}]")
    for err in lib.errors:
        print(f"{err.file}:{err.line}: {err.message}", file=sys.stderr)
    if lib.deferred:
        print(f"({len(lib.deferred)} model-specific step ids not checked; run with --derive)", file=sys.stderr)
    return 1 if lib.errors else 0


if __name__ == "__main__":
    raise SystemExit(main())
