"""Classes and their students: join codes, names, resume keys, the class settings.

A join code is 8 characters from an alphabet without look-alikes (no I, O, 0, 1), read back in
any case and with spaces or dashes (``k7qm-3xwp`` is ``K7QM3XWP``). A student is a name in one
class: stored as given (markup included; every page shows it as text), unique in the class after
folding case, width and spacing, at most :data:`MAX_NAME` characters, without control or
bidirectional-override characters. Joining gives a resume key (``ABCD-EFGH-JKLM-NPQR``, 80
random bits, stored as a hash) that signs the same student in on another device.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import unicodedata

from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError

from lagrangelab.classes.database import Database
from lagrangelab.classes.errors import ClassError
from lagrangelab.classes.schema import Classroom, Student, utcnow

__all__ = ["ALPHABET", "MAX_ATTEMPTS_LIMIT", "MAX_NAME", "MAX_TITLE", "Roster", "clean_text", "normalize_code"]

ALPHABET = "ABCDEFGHJKLMNPQRSTUVWXYZ23456789"
CODE_LENGTH = 8
MAX_NAME = 60
MAX_TITLE = 200
MAX_ATTEMPTS_LIMIT = 1000
_BIDI = {chr(c) for c in (*range(0x202A, 0x202F), *range(0x2066, 0x206A))}


def clean_text(value: object, field: str, limit: int) -> str:
    """``value`` stripped; ``too_large`` past ``limit`` characters, ``bad_shape`` when empty or
    holding a control or bidirectional-override character (markup is allowed: it is text)."""
    if not isinstance(value, str):
        raise ClassError("bad_shape", f"'{field}' must be a string.", field)
    text = value.strip()
    if len(text) > limit:
        raise ClassError("too_large", f"'{field}' has at most {limit} characters (this one has {len(text)}).", field)
    if not text:
        raise ClassError("bad_shape", f"'{field}' must not be empty.", field)
    bad = next((ch for ch in text if unicodedata.category(ch) == "Cc" or ch in _BIDI), None)
    if bad is not None:
        raise ClassError("bad_shape", f"'{field}' must not contain the character U+{ord(bad):04X}.", field)
    return text


def name_key(name: str) -> str:
    """The form two names are compared in: NFKC, case-folded, spaces collapsed."""
    return " ".join(unicodedata.normalize("NFKC", name).casefold().split())


def normalize_code(code: object) -> str:
    """A join code as stored: upper case, without spaces and dashes ("" if it cannot be one)."""
    if not isinstance(code, str) or len(code) > 64:
        return ""
    return "".join(ch for ch in code.upper() if ch not in " -\t")


def _random(n: int) -> str:
    return "".join(secrets.choice(ALPHABET) for _ in range(n))


def _resume_key() -> str:
    return "-".join(_random(4) for _ in range(4))


def _unknown_class() -> ClassError:
    return ClassError("unknown_class", "There is no class with this code; check it with your instructor.", "code")


def _digest(key: str) -> str:
    return hashlib.sha256(normalize_code(key).encode()).hexdigest()


class Roster:
    """The classes and students of one database."""

    def __init__(self, db: Database) -> None:
        self.db = db

    # ---- classes ---------------------------------------------------------------------------
    def create_class(self, instructor_id: int, title: str) -> Classroom:
        """A new class with a fresh join code."""
        title = clean_text(title, "title", MAX_TITLE)
        for _ in range(8):
            try:
                with self.db.write() as s:
                    classroom = Classroom(code=_random(CODE_LENGTH), title=title, instructor_id=instructor_id)
                    s.add(classroom)
                return classroom
            except IntegrityError:  # the code was taken (about 1 in 10^12): draw another
                continue
        raise ClassError("unavailable", "Could not draw a free join code; try again.")

    def find_class(self, code: str) -> Classroom:
        """The class of a join code; ``unknown_class`` (404) if there is none."""
        key = normalize_code(code)
        with self.db.read() as s:
            classroom = s.scalars(select(Classroom).where(Classroom.code == key)).first() if key else None
        if classroom is None:
            raise _unknown_class()
        return classroom

    def class_of(self, instructor_id: int, code: str) -> Classroom:
        """The instructor's own class ``code``; another instructor's is ``unknown_class`` too."""
        try:
            classroom = self.find_class(code)
        except ClassError as err:
            if err.code != "unknown_class":
                raise
            classroom = None
        if classroom is None or classroom.instructor_id != instructor_id:
            raise ClassError("unknown_class", "You have no class with this code.", "code")
        return classroom

    def classes_of(self, instructor_id: int) -> list[tuple[Classroom, int]]:
        """The instructor's classes, newest first, each with its number of students."""
        with self.db.read() as s:
            counts = (select(Student.class_id, func.count().label("n")).group_by(Student.class_id).subquery())
            rows = s.execute(select(Classroom, func.coalesce(counts.c.n, 0))
                             .outerjoin(counts, counts.c.class_id == Classroom.id)
                             .where(Classroom.instructor_id == instructor_id)
                             .order_by(Classroom.created_at.desc(), Classroom.id.desc())).all()
        return [(c, int(n)) for c, n in rows]

    def update_settings(self, instructor_id: int, code: str, changes: dict) -> Classroom:
        """Set ``max_attempts`` (None: no limit, else 1..1000) and/or ``hint_after`` (0..1000)."""
        classroom = self.class_of(instructor_id, code)
        if "max_attempts" in changes:
            value = changes["max_attempts"]
            if value is not None and not (isinstance(value, int) and 1 <= value <= MAX_ATTEMPTS_LIMIT):
                raise ClassError("bad_shape", f"'max_attempts' is null (no limit) or 1 to {MAX_ATTEMPTS_LIMIT}.", "max_attempts")
        if "hint_after" in changes:
            value = changes["hint_after"]
            if not (isinstance(value, int) and 0 <= value <= MAX_ATTEMPTS_LIMIT):
                raise ClassError("bad_shape", f"'hint_after' is 0 (hints at once) to {MAX_ATTEMPTS_LIMIT}.", "hint_after")
        with self.db.write() as s:
            row = s.get(Classroom, classroom.id)
            for key in ("max_attempts", "hint_after"):
                if key in changes:
                    setattr(row, key, changes[key])
            row.revision += 1
        return row

    # ---- students --------------------------------------------------------------------------
    def join(self, code: str, name: str, resume_key: str | None) -> tuple[Classroom, Student, str | None]:
        """(class, student, new resume key or None when resumed). A new name joins; a name in
        the class already needs its resume key (``name_taken``, 409, otherwise). One write
        transaction: the class, the name and the new student."""
        key_code = normalize_code(code)
        new_key = _resume_key()
        try:
            with self.db.write() as s:
                classroom = s.scalars(select(Classroom).where(Classroom.code == key_code)).first() if key_code else None
                if classroom is None:
                    raise _unknown_class()
                name = clean_text(name, "name", MAX_NAME)
                existing = s.scalars(select(Student).where(Student.class_id == classroom.id,
                                                           Student.name_key == name_key(name))).first()
                if existing is None:
                    student = Student(id=secrets.token_hex(6), class_id=classroom.id, name=name, name_key=name_key(name),
                                      resume_hash=_digest(new_key))
                    s.add(student)
        except IntegrityError:  # the same name joined a moment ago on PostgreSQL (perhaps on another replica)
            return self._rejoin(code, name, resume_key)
        if existing is not None:
            return classroom, self._resume(existing, resume_key), None
        return classroom, student, new_key

    def _rejoin(self, code: str, name: str, resume_key: str | None) -> tuple[Classroom, Student, None]:
        classroom = self.find_class(code)
        with self.db.read() as s:
            existing = s.scalars(select(Student).where(Student.class_id == classroom.id,
                                                       Student.name_key == name_key(name))).first()
        if existing is None:
            raise ClassError("unavailable", "Joining collided with another request; try again.")
        return classroom, self._resume(existing, resume_key), None

    @staticmethod
    def _resume(student: Student, resume_key: str | None) -> Student:
        if resume_key and hmac.compare_digest(_digest(resume_key), student.resume_hash):
            return student
        raise ClassError("name_taken", "Someone in this class has this name already; choose another, or give your "
                                       "resume key to continue as them.", "name")

    def student(self, student_id: str) -> tuple[Student, Classroom] | None:
        with self.db.read() as s:
            row = s.execute(select(Student, Classroom).join(Classroom, Classroom.id == Student.class_id)
                            .where(Student.id == student_id)).first()
        return (row[0], row[1]) if row else None

    def touch(self, student: Student, every_s: float = 60.0) -> None:
        """Set ``last_seen`` to now, at most once a minute (a write per request would be waste)."""
        now = utcnow()
        if (now - student.last_seen).total_seconds() < every_s:
            return
        with self.db.write() as s:
            row = s.get(Student, student.id)
            if row is not None:
                row.last_seen = now
        student.last_seen = now
