"""Attempts and what they add up to: a student's progress, the instructor's grid, wrong answers.

An attempt is written, and its transaction committed, before the check's result goes back to
the student (:meth:`Progress.record`); on SQLite the commit is fsynced (``database.py``), so an
answer shown as recorded survives a crash of the server or of the machine.

The grid's change cursor (:meth:`Progress.cursor`) is made of counts that only grow (students,
attempts) and the class's settings revision. A new attempt changes it whichever replica stored
it and in whatever order concurrent transactions commit, which a "largest id seen" cursor would
not guarantee on PostgreSQL (ids are drawn before commit). It is read before the grid in the
same transaction, so the grid returned is never older than its cursor.
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from collections.abc import Mapping
from datetime import datetime
from typing import Any

from sqlalchemy import case, func, select
from sqlalchemy.orm import Session

from lagrangelab.classes.database import Database
from lagrangelab.classes.errors import ClassError
from lagrangelab.classes.schema import Assignment, Attempt, Classroom, Reveal, Student, utcnow

__all__ = ["MAX_WRONG_ANSWERS", "Progress", "iso", "normalize_answer", "score_cell", "student_row"]

MAX_WRONG_ANSWERS = 50


def iso(when: datetime | None) -> str | None:
    """A stored (naive UTC) time as ISO 8601 with ``Z``."""
    return None if when is None else when.isoformat(timespec="seconds") + "Z"


def normalize_answer(answer: str) -> str:
    """The form in which equal wrong answers are grouped: without any whitespace."""
    return "".join(answer.split())


_SOLVED = func.sum(case((Attempt.correct, 1), else_=0))


def score_cell(kind: str, attempts: list[Any], revealed: bool = False) -> dict[str, Any]:
    """One student's cell for one item, from their attempts ``(correct, late, created_at)`` in
    time order. The scoring rule, in one place: an exercise scores 1 once any attempt is right
    (``solved``); a concept check scores its first attempt only (``score`` 1 when that one was
    right). ``on_time`` is the score counting only attempts made before the due time;
    ``first_correct`` the time of the first right attempt; ``late`` whether any attempt was late.

    >>> from datetime import datetime
    >>> t = datetime(2027, 1, 1)
    >>> score_cell("concept", [(False, False, t), (True, False, t)])["score"]
    0
    >>> cell = score_cell("exercise", [(False, False, t), (True, True, t)])
    >>> cell["score"], cell["on_time"], cell["late"], cell["first_correct"]
    (1, 0, True, '2027-01-01T00:00:00Z')
    """
    first_right = next((at for correct, _, at in attempts if correct), None)
    if kind == "concept":
        score = int(bool(attempts) and bool(attempts[0][0]))
        on_time = int(score == 1 and not attempts[0][1])
    else:
        score = int(first_right is not None)
        on_time = int(any(correct and not late for correct, late, _ in attempts))
    return {"attempts": len(attempts), "solved": first_right is not None, "score": score, "on_time": on_time,
            "late": any(late for _, late, _ in attempts), "revealed": revealed, "first_correct": iso(first_right)}


def student_row(student: Student, cells: Mapping[str, Mapping[str, Any]], items: Mapping[str, str]) -> dict[str, Any]:
    """A student's row of the grid: ``solved`` counts exercises solved (what the student's own
    page counts), ``concepts_correct`` concept checks right at the first attempt."""
    exercises = sum(c["score"] for eid, c in cells.items() if items.get(eid) == "exercise")
    concepts = sum(c["score"] for eid, c in cells.items() if items.get(eid) == "concept")
    return {
        "id": student.id, "name": student.name, "student_number": student.student_number,
        "solved": exercises, "exercises_solved": exercises, "concepts_correct": concepts,
        "attempts": sum(c["attempts"] for c in cells.values()),
        "joined": iso(student.created_at), "last_seen": iso(student.last_seen),
        "removed": student.removed_at is not None, "merged_into": student.merged_into,
    }


class Progress:
    """The attempts of one database."""

    def __init__(self, db: Database) -> None:
        self.db = db

    # ---- a student -------------------------------------------------------------------------
    def attempts(self, student_id: str, exercise_id: str) -> int:
        with self.db.read() as s:
            return s.scalar(select(func.count()).select_from(Attempt)
                            .where(Attempt.student_id == student_id, Attempt.exercise_id == exercise_id)) or 0

    def record(self, student: Student, exercise_id: str, answer: str, correct: bool, kind: str, *,
               limit: int | None = None, source: str = "answer", read_as: str | None = None,
               variant: Mapping[str, float] | None = None, slug: str | None = None) -> tuple[int, bool]:
        """Store one checked answer (committed when this returns): (attempts at this exercise
        now, solved now). Past ``limit`` attempts nothing is stored (``no_attempts_left``).
        ``read_as`` is the answer as the checker read it, ``variant`` the student's own numbers;
        the attempt is marked ``late`` when the lesson ``slug`` is assigned to the class with a
        due time already past."""
        now = utcnow()

        def store(s: Session) -> tuple[int, bool]:
            # the student's row, locked on PostgreSQL: one student's concurrent answers count in turn
            # (SQLite's writer lock already makes every write wait its turn)
            if not self.db.is_sqlite:
                s.execute(select(Student.id).where(Student.id == student.id).with_for_update())
            done, solved = s.execute(
                select(func.count(), func.coalesce(_SOLVED, 0)).where(
                    Attempt.student_id == student.id, Attempt.exercise_id == exercise_id)).one()
            if limit is not None and done >= limit:
                raise ClassError("no_attempts_left", f"You have used all {limit} attempts at this exercise.", "exercise")
            due = s.scalar(select(Assignment.due_at).where(Assignment.class_id == student.class_id,
                                                            Assignment.slug == slug)) if slug else None
            s.add(Attempt(student_id=student.id, class_id=student.class_id, exercise_id=exercise_id,
                          answer=answer, correct=correct, kind=kind, source=source, created_at=now,
                          read_as=read_as, variant=json.dumps(dict(variant), sort_keys=True) if variant else None,
                          late=due is not None and now > due))
            s.flush()  # (a later answer of the same student in the same commit counts this one)
            return done + 1, bool(solved) or correct

        return self.db.write_together(store)  # one commit with the other answers arriving now

    def tally(self, student_id: str, exercise_id: str) -> tuple[int, int]:
        """(attempts, of which wrong) of ``student_id`` at ``exercise_id``."""
        with self.db.read() as s:
            n, right = s.execute(select(func.count(), func.coalesce(_SOLVED, 0)).where(
                Attempt.student_id == student_id, Attempt.exercise_id == exercise_id)).one()
        return int(n), int(n) - int(right)

    def first_correct(self, student_id: str, item_id: str) -> bool:
        """Whether the student's FIRST attempt at ``item_id`` (the earliest stored) was right:
        a concept check scores by it (:func:`score_cell`)."""
        with self.db.read() as s:
            return bool(s.scalar(select(Attempt.correct).where(Attempt.student_id == student_id,
                                                               Attempt.exercise_id == item_id)
                                 .order_by(Attempt.id).limit(1)))

    def reveal(self, student: Student, exercise_id: str) -> None:
        """Store that ``student`` opened the derivation that shows ``exercise_id``'s answer before
        attempting it (the instructor sees it as "revealed")."""
        with self.db.write() as s:
            s.add(Reveal(student_id=student.id, class_id=student.class_id, exercise_id=exercise_id, created_at=utcnow()))

    def revealed(self, student_id: str) -> set[str]:
        """The exercises whose gated derivation ``student_id`` opened before attempting them."""
        with self.db.read() as s:
            return set(s.scalars(select(Reveal.exercise_id).where(Reveal.student_id == student_id)).all())

    def of_student(self, student_id: str) -> dict[str, dict[str, Any]]:
        """``{exercise id: {"attempts", "solved", "solved_at"}}`` for every exercise tried."""
        first_solved = func.min(case((Attempt.correct, Attempt.created_at), else_=None))
        with self.db.read() as s:
            rows = s.execute(select(Attempt.exercise_id, func.count(), first_solved)
                             .where(Attempt.student_id == student_id).group_by(Attempt.exercise_id)).all()
        return {eid: {"attempts": n, "solved": at is not None, "solved_at": iso(at)} for eid, n, at in rows}

    # ---- a class ---------------------------------------------------------------------------
    @staticmethod
    def _cursor(s: Any, classroom: Classroom) -> str:
        revision = s.scalar(select(Classroom.revision).where(Classroom.id == classroom.id)) or 0
        students = s.scalar(select(func.count()).select_from(Student).where(Student.class_id == classroom.id)) or 0
        attempts, last = s.execute(select(func.count(), func.coalesce(func.max(Attempt.id), 0))
                                   .where(Attempt.class_id == classroom.id)).one()
        reveals = s.scalar(select(func.count()).select_from(Reveal).where(Reveal.class_id == classroom.id)) or 0
        return f"{revision}.{students}.{attempts}.{last}.{reveals}"

    def cursor(self, classroom: Classroom) -> str:
        """A string that changes whenever the class's grid or settings change."""
        with self.db.read() as s:
            return self._cursor(s, classroom)

    def grid(self, classroom: Classroom, items: Mapping[str, str], *, removed: bool = False) -> dict[str, Any]:
        """The students × items grid and its cursor. ``items`` is ``{id: "exercise" | "concept"}``
        in course order (attempts at ids outside it are left out); each cell is
        :func:`score_cell`'s. Removed (and merged) students are left out unless ``removed``."""
        with self.db.read() as s:
            cursor = self._cursor(s, classroom)  # first: the rows read below are at least this new
            query = select(Student).where(Student.class_id == classroom.id)
            if not removed:
                query = query.where(Student.removed_at.is_(None))
            students = s.scalars(query.order_by(Student.created_at, Student.id)).all()
            rows = s.execute(select(Attempt.student_id, Attempt.exercise_id, Attempt.correct, Attempt.late,
                                    Attempt.created_at)
                             .where(Attempt.class_id == classroom.id)
                             .order_by(Attempt.created_at, Attempt.id)).all()
            reveals = s.execute(select(Reveal.student_id, Reveal.exercise_id)
                                .where(Reveal.class_id == classroom.id)).all()
        tried: dict[str, dict[str, list[Any]]] = defaultdict(lambda: defaultdict(list))
        for sid, eid, *attempt in rows:
            if eid in items:
                tried[sid][eid].append(attempt)
        opened = {(sid, eid) for sid, eid in reveals}
        cells = {st.id: {eid: score_cell(items[eid], attempts, (st.id, eid) in opened)
                         for eid, attempts in tried.get(st.id, {}).items()} for st in students}
        return {"cursor": cursor, "students": [student_row(st, cells[st.id], items) for st in students],
                "cells": cells}

    def wrong_answers(self, classroom: Classroom, exercise_id: str) -> dict[str, Any]:
        """One exercise in a class: attempts, students who solved it, and the wrong answers
        grouped (whitespace ignored), most frequent first, with the kind of difference, the
        count of each kind, who gave them and with which variant."""
        with self.db.read() as s:
            rows = s.execute(select(Attempt.student_id, Attempt.answer, Attempt.correct, Attempt.kind,
                                    Attempt.variant, Student.name)
                             .join(Student, Student.id == Attempt.student_id)
                             .where(Attempt.class_id == classroom.id, Attempt.exercise_id == exercise_id)
                             .order_by(Attempt.created_at, Attempt.id)).all()
        groups: dict[str, dict[str, Any]] = {}
        for sid, answer, correct, kind, variant, name in rows:
            if correct:
                continue
            g = groups.setdefault(normalize_answer(answer), {"answer": answer, "count": 0, "kinds": Counter(), "who": {},
                                                             "variants": {}})
            g["count"] += 1
            g["kinds"][kind] += 1
            g["who"].setdefault(sid, name)
            if variant:
                g["variants"].setdefault(sid, json.loads(variant))
        ranked = sorted(groups.values(), key=lambda g: (-g["count"], g["answer"]))[:MAX_WRONG_ANSWERS]
        return {
            "attempts": len(rows),
            "solved": len({r[0] for r in rows if r[2]}),
            "students": len({r[0] for r in rows}),
            "wrong_answers": [{
                "answer": g["answer"], "count": g["count"], "kind": g["kinds"].most_common(1)[0][0],
                "students": len(g["who"]), "by_kind": dict(g["kinds"].most_common()),
                "who": [{"id": sid, "name": name} for sid, name in g["who"].items()],
                "variants": [{"id": sid, "variant": v} for sid, v in g["variants"].items()],
            } for g in ranked],
        }

    def history(self, student_id: str) -> tuple[list[Attempt], list[Reveal]]:
        """Every attempt of a student (time order) and every derivation they revealed."""
        with self.db.read() as s:
            attempts = s.scalars(select(Attempt).where(Attempt.student_id == student_id)
                                 .order_by(Attempt.created_at, Attempt.id)).all()
            reveals = s.scalars(select(Reveal).where(Reveal.student_id == student_id)
                                .order_by(Reveal.created_at, Reveal.id)).all()
        return list(attempts), list(reveals)
