"""What the routes call: :class:`ClassService`, one per app, built by :func:`build_class_service`.

Each method takes who asks (a :class:`~.identity.Joined` student, or None for anyone who has not
joined: ``api/deps.py: StudentDep`` resolves the cookie, no method sees one) and the body's
fields, and returns what the contract answers (plain JSON-ready values) or raises
:class:`~.errors.ClassError`. Every rule of answering (attempt limits, hints, worked solutions,
concept checks) is here or in :mod:`.limits`; the routes (``api/routes/classes.py``,
``check.py``, ``reveal.py``, ``lessons.py``) only move bodies and identities in and out, and
open or close the session cookies. The instructor's side is :class:`~.teaching.Teaching`
(:attr:`ClassService.teaching`, ``api/deps.py: TeachingDep``).
"""

from __future__ import annotations

import logging
import secrets
from collections.abc import Mapping
from typing import Any

from lagrangelab.app.config import Settings
from lagrangelab.app.service import ModelService
from lagrangelab.classes.accounts import Accounts
from lagrangelab.classes.database import Database, open_database
from lagrangelab.classes.errors import ClassError
from lagrangelab.classes.exercises import Exercise, ExerciseCatalog
from lagrangelab.classes.identity import Joined
from lagrangelab.classes.limits import Tally, TriesTokens, hint_due, solution_due
from lagrangelab.classes.progress import Progress
from lagrangelab.classes.roster import Roster, normalize_code
from lagrangelab.classes.schema import Classroom, Student
from lagrangelab.classes.sessions import Sessions, load_secret
from lagrangelab.classes.teaching import Teaching
from lagrangelab.classes.variants import values_for
from lagrangelab.core.errors import ModelError
from lagrangelab.lessons.loader import LessonStore

__all__ = ["ClassService", "build_class_service", "open_database"]

log = logging.getLogger("lagrangelab.classes")


def build_class_service(settings: Settings, checker: ModelService, lessons: LessonStore) -> ClassService:
    """The class service of an app: its database, its secret key, the app's checker and lessons."""
    db = open_database(settings)
    secret = load_secret(settings)
    return ClassService(db, Sessions(db, secret), checker, ExerciseCatalog(lessons), secret=secret)


def _class_json(c: Classroom, **extra: Any) -> dict[str, Any]:
    return {"code": c.code, "title": c.title, "max_attempts": c.max_attempts, "hint_after": c.hint_after, **extra}


def _student_json(st: Student) -> dict[str, Any]:
    out: dict[str, Any] = {"id": st.id, "name": st.name}
    return out | ({"student_number": st.student_number} if st.student_number else {})


def _answering(classroom: Classroom) -> None:
    """An archived class records no more answers (403 ``class_archived``)."""
    if classroom.archived_at is not None:
        raise ClassError("class_archived", "This class is archived: it records no more answers.", "exercise")


def _resume_key_text(key: str) -> str:
    plain = normalize_code(key)
    return "-".join(plain[i:i + 4] for i in range(0, len(plain), 4))


class ClassService:
    """Students joining and answering, instructors signing in and reading their classes."""

    def __init__(self, db: Database, sessions: Sessions, checker: ModelService, exercises: ExerciseCatalog,
                 secret: str | None = None) -> None:
        self.db = db
        #: the server's secret key: students' variant numbers and anonymous tries tokens are keyed by it
        self.secret = secret or secrets.token_urlsafe(32)
        self.tries = TriesTokens(self.secret)
        self.sessions = sessions
        self.checker = checker
        self.exercises = exercises
        self.accounts = Accounts(db)
        self.roster = Roster(db)
        self.progress = Progress(db)
        #: the instructors' side, over the same database parts
        self.teaching = Teaching(exercises, self.accounts, self.roster, self.progress,
                                 variants=lambda sid, exercise: values_for(self.secret, sid, exercise))

    def start(self) -> None:
        """Migrate the database (the app's start-up calls this)."""
        self.db.ready()

    def close(self) -> None:
        self.db.dispose()

    # ---- students --------------------------------------------------------------------------
    def join(self, code: str, name: str, resume_key: str | None = None,
             progress: Mapping[str, Mapping[str, Mapping[str, Any]]] | None = None,
             *, address: str | None = None, student_number: str | None = None) -> tuple[dict[str, Any], Joined]:
        """Join (or, with the resume key, rejoin) a class: (the answer, the student now joined:
        the caller opens their session).
        ``progress`` is the browser's ``{slug: {exercise id: {"answer"}}}``: each answer is
        checked again here (against the student's own numbers of a variant exercise), and only
        those found right are stored (a "solved" flag is ignored). ``address`` counts wrong
        codes and resume keys (the throttle); ``student_number`` is what the class may require."""
        classroom, student, new_key = self.roster.join(code, name, resume_key, address=address,
                                                       student_number=student_number)
        answer: dict[str, Any] = {
            "student": _student_json(student),
            "class": _class_json(classroom, solution_after=classroom.solution_after),
            "resume_key": new_key or _resume_key_text(resume_key or ""),
        }
        if progress:
            answer["imported"] = self._import(student, classroom, progress)
        return answer, Joined(student, classroom)

    def _import(self, student: Student, classroom: Classroom,
                progress: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> dict[str, bool]:
        catalog = self.exercises.current()
        done = self.progress.of_student(student.id)
        imported: dict[str, bool] = {}
        for entries in progress.values():
            for eid, entry in entries.items():
                exercise = catalog.by_id.get(eid)
                answer = entry.get("answer") if isinstance(entry, Mapping) else None
                if eid in imported or exercise is None or exercise.kind != "exercise" or not isinstance(answer, str):
                    imported.setdefault(eid, False)
                    continue
                if done.get(eid, {}).get("solved"):
                    imported[eid] = True
                    continue
                try:
                    values = values_for(self.secret, student.id, exercise)
                    result = self.checker.check_answer(exercise.model, exercise.target, answer, dict(values) or None)
                    if result.correct:
                        self.progress.record(student, eid, answer, True, result.kind, limit=classroom.max_attempts,
                                             source="import", read_as=result.read_as, variant=values or None,
                                             slug=exercise.slug)
                    imported[eid] = result.correct
                except (ModelError, ClassError) as err:
                    if isinstance(err, ClassError) and err.code == "unavailable":
                        raise
                    imported[eid] = False
        return imported

    def joined(self, student_id: str | None) -> Joined | None:
        """The joined student ``student_id`` (a session's subject) and their class: the one merged
        into, if merged; None for no id or a removed student."""
        found = self.roster.student(student_id) if student_id else None
        return Joined(*found) if found else None

    def variants(self, student_id: str | None) -> dict[str, dict[str, float]]:
        """``{exercise id: {name: value}}`` of every exercise with a variant: the student's own
        numbers, or the defaults for None (anonymous)."""
        return {e.id: dict(values_for(self.secret, student_id, e)) for e in self.exercises.current().exercises if e.variant}

    def me(self, found: Joined | None) -> dict[str, Any]:
        """The signed-in student's class, own progress and own numbers; ``not_joined`` (401)
        without one."""
        if found is None:
            raise ClassError("not_joined", "You have not joined a class in this browser.")
        student, classroom = found
        self.roster.touch(student)
        return {"student": _student_json(student), "class": _class_json(classroom, solution_after=classroom.solution_after),
                "progress": self.progress.of_student(student.id), "variants": self.variants(student.id)}

    def reveal(self, found: Joined | None, exercise_id: str) -> bool:
        """``POST /api/reveal``: a joined student opens the derivation gated by ``exercise_id``
        before attempting it; stored (True) for a joined student, nothing for anyone else (False).
        ``unknown_exercise`` (404) for an id that is not an exercise of the course."""
        exercise = self.exercises.current().get(exercise_id)
        if exercise.kind != "exercise":
            raise ClassError("unknown_exercise", f"'{exercise.id}' is a concept check, not an exercise; "
                                                 "only an exercise gates a derivation.", "exercise")
        if found is None:
            return False
        self.progress.reveal(found[0], exercise.id)
        self.roster.touch(found[0])
        return True

    def _same(self, field: str, given: Any, own: Any) -> bool:
        """The request's model or target is the exercise's: equal, or (a model) the same content
        once loaded (a posted copy of the lesson's model file, its defaults filled in)."""
        if given == own:
            return True
        if field != "model":
            return False
        try:
            return self.checker.load(given)[0] == self.checker.load(own)[0]
        except Exception:  # noqa: BLE001 - a model that does not load is simply not the exercise's
            return False

    def check(self, found: Joined | None, answer: str, exercise_id: str | None = None,
              model: Any = None, target: str | None = None, tries_token: str | None = None) -> dict[str, Any]:
        """``POST /api/check``. With ``exercise_id`` the model and target are the exercise's
        (others in the request are a 422) and a joined student's attempt is stored before the
        result is returned (``"recorded": true``). A joined student's free-form check (``model``
        + ``target``, no exercise) of an exercise's own question is an attempt at that exercise
        (``"exercise"`` names it). Hints and worked solutions follow :mod:`.limits`."""
        if exercise_id is None:
            for field, value in (("model", model), ("target", target)):
                if value is None:
                    raise ClassError("bad_shape", f"'{field}' is required (or give 'exercise').", field)
            own = self.exercises.current().find(model, target, lambda g, o: self._same("model", g, o)) if found else None
            if own is None or found is None:
                result = self.checker.check_answer(model, target, answer)
                return {"correct": result.correct, "feedback": result.feedback, "kind": result.kind,
                        "read_as": result.read_as, "recorded": False}
            return self._attempt(found, own, answer) | {"exercise": own.id}
        exercise = self.exercises.current().get(exercise_id)
        if exercise.kind == "concept":
            raise ClassError("bad_shape", f"'{exercise.id}' is a concept check: answer it with POST /api/concept-check.", "exercise")
        for field, given, own_value in (("model", model, exercise.model), ("target", target, exercise.target)):
            if given is not None and not self._same(field, given, own_value):
                raise ClassError("bad_shape", f"Exercise '{exercise.id}' is about {field} '{own_value}'; leave "
                                              f"'{field}' out or send that one.", field)
        if found is None:
            return self._anonymous(exercise, answer, tries_token)
        return self._attempt(found, exercise, answer)

    def _result(self, exercise: Exercise, answer: str, values: Mapping[str, float]) -> dict[str, Any]:
        result = self.checker.check_answer(exercise.model, exercise.target, answer, dict(values) or None)
        out = {"correct": result.correct, "feedback": result.feedback, "kind": result.kind, "read_as": result.read_as,
               "recorded": False}
        return out | ({"variant": dict(values)} if values else {})

    def _anonymous(self, exercise: Exercise, answer: str, tries_token: str | None) -> dict[str, Any]:
        """An anonymous check: the exercise's defaults, and the wrong tries proven by the token."""
        out = self._result(exercise, answer, values_for(self.secret, None, exercise))
        wrong = self.tries.wrong(tries_token, exercise.id) + (0 if out["correct"] else 1)
        tally = Tally(wrong, wrong)
        out |= {"tries_token": self.tries.issue(exercise.id, wrong), "wrong": wrong,
                "hint_available": hint_due(None, tally) == 0}
        return out | self._solution(None, exercise, tally)

    def _attempt(self, found: Joined, exercise: Exercise, answer: str) -> dict[str, Any]:
        """A joined student's attempt: checked against their own numbers, stored, then answered."""
        student, classroom = found
        _answering(classroom)
        limit = classroom.max_attempts
        before, wrong = self.progress.tally(student.id, exercise.id)
        if limit is not None and before >= limit:
            raise ClassError("no_attempts_left", f"You have used all {limit} attempts at this exercise.", "exercise")
        values = values_for(self.secret, student.id, exercise)
        out = self._result(exercise, answer, values)
        attempts, solved = self.progress.record(student, exercise.id, answer, out["correct"], out["kind"], limit=limit,
                                                read_as=out["read_as"], variant=values or None, slug=exercise.slug)
        self.roster.touch(student)
        tally = Tally(attempts, wrong + (0 if out["correct"] else 1))
        out |= {"recorded": True, "attempts": attempts, "solved": solved,
                "attempts_left": None if limit is None else max(0, limit - attempts),
                "hint_available": hint_due(classroom, tally) == 0}
        return out | self._solution(classroom, exercise, tally)

    def _solution(self, classroom: Classroom | None, exercise: Exercise, tally: Tally) -> dict[str, Any]:
        """``{"solution": html}`` when the class's rule (or the anonymous one) allows it."""
        if not solution_due(classroom, tally):
            return {}
        html = self.exercises.secret(exercise.id).get("solution_html")
        return {"solution": html} if html else {}

    def hint(self, found: Joined | None, exercise_id: str, tries_token: str | None = None) -> dict[str, Any]:
        """``POST /api/hint``: ``{"exercise", "hint"}`` (HTML) once the rule of :mod:`.limits`
        allows it, else 403 ``not_yet`` naming how many more attempts it takes."""
        exercise = self.exercises.current().get(exercise_id)
        html = self.exercises.secret(exercise.id).get("hint_html") if exercise.kind == "exercise" else None
        if not html:
            raise ClassError("bad_shape", f"Exercise '{exercise.id}' has no hint.", "exercise")
        if found is None:
            wrong = self.tries.wrong(tries_token, exercise.id)
            due = hint_due(None, Tally(wrong, wrong))
            what = "wrong " + ("try" if due == 1 else "tries")
        else:
            due = hint_due(found[1], Tally(*self.progress.tally(found[0].id, exercise.id)))
            what = "recorded " + ("attempt" if due == 1 else "attempts")
        if due:
            raise ClassError("not_yet", f"The hint opens after {due} more {what} at this exercise.", "exercise")
        return {"exercise": exercise.id, "hint": html}

    def answer_concept(self, found: Joined | None, concept_id: str, choice: int) -> dict[str, Any]:
        """``POST /api/concept-check``: is ``choice`` (0-based) the right one of concept check
        ``concept_id``? ``{"correct", "explanation"}`` either way (the right choice and the
        explanations stay on the server), a joined student's answer recorded first.
        ``unknown_lesson`` (404) for an unknown id, ``bad_shape`` (422) for a choice it lacks."""
        _, _, secret = self.exercises.lessons.library().concept(concept_id)
        explanations = secret.get("explanations_html", [])
        if not 0 <= choice < len(explanations):
            raise ModelError("bad_shape", f"Concept check '{concept_id}' has {len(explanations)} choices; "
                                          f"'choice' is 0-based, from 0 to {len(explanations) - 1}.", "choice")
        correct = choice == secret.get("correct")
        recorded = self._record_choice(found, concept_id, choice, correct)
        return {"correct": correct, "explanation": explanations[choice]} | recorded

    def _record_choice(self, found: Joined | None, concept_id: str, choice: int, correct: bool) -> dict[str, Any]:
        """A joined student's answer to a concept check, stored before it is returned (like an
        exercise's: it counts in the grid, the CSV and the wrong answers, scored by the first
        choice: ``"first_correct"``); nothing for anyone else."""
        if found is None:
            return {}
        student, classroom = found
        _answering(classroom)
        concept = self.exercises.current().get(concept_id)
        limit = classroom.max_attempts
        before, _ = self.progress.tally(student.id, concept.id)
        if limit is not None and before >= limit:
            raise ClassError("no_attempts_left", f"You have used all {limit} attempts at this question.", "id")
        attempts, solved = self.progress.record(student, concept.id, f"choice {choice + 1}", correct,
                                                "correct" if correct else "different", limit=limit,
                                                read_as=f"choice {choice + 1}", slug=concept.slug)
        self.roster.touch(student)
        first = correct if before == 0 else self.progress.first_correct(student.id, concept.id)
        return {"recorded": True, "attempts": attempts, "solved": solved, "first_correct": bool(first),
                "attempts_left": None if limit is None else max(0, limit - attempts)}
