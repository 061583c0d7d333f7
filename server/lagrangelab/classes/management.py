"""Managing a class: its students (rename, number, remove, a new resume key, merge a duplicate),
its join code (rotate) and its co-instructors.

Every change bumps the class's ``revision``, so the grid's cursor changes and a watching page
redraws. A removed student keeps their attempts (the grid hides them unless asked; the CSV
leaves them out); their sessions end and their resume key stops working. A merge moves the
duplicate's attempts and reveals to the original and marks the duplicate ``merged_into`` and
removed. Students of another class are ``unknown_student``, as ids that do not exist.
"""

from __future__ import annotations

from typing import Any, cast

from sqlalchemy import CursorResult, delete, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from lagrangelab.classes.accounts import normalize_email
from lagrangelab.classes.database import Database
from lagrangelab.classes.errors import ClassError
from lagrangelab.classes.roster import (
    CODE_LENGTH,
    MAX_NAME,
    _digest,
    _random,
    _resume_key,
    clean_text,
    name_key,
)
from lagrangelab.classes.schema import (
    Attempt,
    ClassInstructor,
    Classroom,
    Instructor,
    Reveal,
    Student,
    utcnow,
)
from lagrangelab.classes.sessions import STUDENT, end_sessions

__all__ = ["MAX_STUDENT_NUMBER", "Management"]

MAX_STUDENT_NUMBER = 254  #: a student number or an e-mail address


def _unknown_student(student_id: object) -> ClassError:
    return ClassError("unknown_student", f"This class has no student '{str(student_id)[:40]}'.", "student")


def _bump(s: Session, classroom: Classroom) -> None:
    s.execute(update(Classroom).where(Classroom.id == classroom.id).values(revision=Classroom.revision + 1))


def _student(s: Session, classroom: Classroom, student_id: object) -> Student:
    row = s.get(Student, student_id) if isinstance(student_id, str) and len(student_id) <= 16 else None
    if row is None or row.class_id != classroom.id:
        raise _unknown_student(student_id)
    return row


class Management:
    """Changes an instructor makes to one of their classes (the caller has checked the class is theirs)."""

    def __init__(self, db: Database) -> None:
        self.db = db

    # ---- students --------------------------------------------------------------------------
    def student(self, classroom: Classroom, student_id: str) -> Student:
        """The student ``student_id`` of the class (removed ones too); ``unknown_student`` (404)."""
        with self.db.read() as s:
            return _student(s, classroom, student_id)

    def merged_from(self, student: Student) -> list[str]:
        """The ids of the duplicates merged into ``student``, in the order they joined."""
        with self.db.read() as s:
            return list(s.scalars(select(Student.id).where(Student.merged_into == student.id)
                                  .order_by(Student.created_at, Student.id)).all())

    def edit_student(self, classroom: Classroom, student_id: str, changes: dict[str, Any]) -> Student:
        """Rename (``name``: the joining rules; 409 ``name_taken`` if another student of the class
        has it) and/or set ``student_number`` (a string, or None to clear it)."""
        name = clean_text(changes["name"], "name", MAX_NAME) if "name" in changes else None
        number = changes.get("student_number")
        if number is not None:
            number = clean_text(number, "student_number", MAX_STUDENT_NUMBER)
            if classroom.student_id_rule == "email":
                try:
                    number = normalize_email(number)
                except ClassError as err:
                    raise ClassError(err.code, err.message, "student_number") from None
        try:
            with self.db.write() as s:
                row = _student(s, classroom, student_id)
                if name is not None:
                    taken = s.scalar(select(Student.id).where(Student.class_id == classroom.id, Student.id != row.id,
                                                              Student.name_key == name_key(name)))
                    if taken is not None:
                        raise ClassError("name_taken", "Another student of this class has this name.", "name")
                    row.name, row.name_key = name, name_key(name)
                if "student_number" in changes:
                    row.student_number = number
                _bump(s, classroom)
        except IntegrityError:  # the same name joined a moment ago
            raise ClassError("name_taken", "Another student of this class has this name.", "name") from None
        return row

    def remove(self, classroom: Classroom, student_id: str) -> Student:
        """Remove a student: attempts kept, sessions ended, the resume key no longer works."""
        with self.db.write() as s:
            row = _student(s, classroom, student_id)
            row.removed_at = row.removed_at or utcnow()
            row.resume_hash = "removed"  # no digest equals it: resuming is refused
            _bump(s, classroom)
        end_sessions(self.db, STUDENT, row.id)
        return row

    def new_resume_key(self, classroom: Classroom, student_id: str) -> str:
        """A new resume key for the student (the old one stops working; their sessions end)."""
        key = _resume_key()
        with self.db.write() as s:
            row = _student(s, classroom, student_id)
            if row.removed_at is not None:
                raise ClassError("unknown_student", "This student was removed from the class.", "student")
            row.resume_hash = _digest(key)
        end_sessions(self.db, STUDENT, row.id)
        return key

    def merge(self, classroom: Classroom, duplicate_id: str, original_id: str) -> Student:
        """Move the duplicate's attempts and reveals to the original (same class only); the
        duplicate is marked ``merged_into`` and removed. Returns the original."""
        if duplicate_id == original_id:
            raise ClassError("bad_shape", "A student cannot be merged into themselves.", "into")
        with self.db.write() as s:
            duplicate = _student(s, classroom, duplicate_id)
            try:
                original = _student(s, classroom, original_id)
            except ClassError:
                raise ClassError("unknown_student", f"This class has no student '{str(original_id)[:40]}'.", "into") from None
            if original.removed_at is not None:
                raise ClassError("bad_shape", "Merge into a student who is still in the class.", "into")
            for table in (Attempt, Reveal):
                s.execute(update(table).where(table.student_id == duplicate.id).values(student_id=original.id))
            duplicate.merged_into, duplicate.removed_at = original.id, duplicate.removed_at or utcnow()
            duplicate.resume_hash = "removed"
            original.last_seen = max(original.last_seen, duplicate.last_seen)
            _bump(s, classroom)
        end_sessions(self.db, STUDENT, duplicate.id)
        return original

    # ---- the class -------------------------------------------------------------------------
    def rotate_code(self, classroom: Classroom) -> str:
        """A new join code for the class; the old one is unknown from now on."""
        for _ in range(8):
            code = _random(CODE_LENGTH)
            try:
                with self.db.write() as s:
                    s.execute(update(Classroom).where(Classroom.id == classroom.id)
                              .values(code=code, revision=Classroom.revision + 1))
                return code
            except IntegrityError:  # taken (about 1 in 10^12): draw another
                continue
        raise ClassError("unavailable", "Could not draw a free join code; try again.")

    def instructors(self, classroom: Classroom) -> list[dict[str, str]]:
        """The owner, then the co-instructors in the order they were added: ``{"email", "role"}``."""
        with self.db.read() as s:
            owner = s.scalar(select(Instructor.email).where(Instructor.id == classroom.instructor_id))
            co = s.scalars(select(Instructor.email).join(ClassInstructor, ClassInstructor.instructor_id == Instructor.id)
                           .where(ClassInstructor.class_id == classroom.id)
                           .order_by(ClassInstructor.created_at, ClassInstructor.id)).all()
        return [{"email": owner or "", "role": "owner"}, *({"email": e, "role": "co-instructor"} for e in co)]

    def add_instructor(self, classroom: Classroom, email: str) -> list[dict[str, str]]:
        """Give an existing instructor account the same rights on this class (404
        ``unknown_instructor`` if there is none); adding one twice changes nothing."""
        address = normalize_email(email)
        with self.db.write() as s:
            instructor = s.scalars(select(Instructor).where(Instructor.email == address)).first()
            if instructor is None:
                raise ClassError("unknown_instructor", f"There is no instructor account {address}; "
                                                       "the server's administrator makes one.", "email")
            present = instructor.id == classroom.instructor_id or s.scalar(
                select(ClassInstructor.id).where(ClassInstructor.class_id == classroom.id,
                                                 ClassInstructor.instructor_id == instructor.id)) is not None
            if not present:
                s.add(ClassInstructor(class_id=classroom.id, instructor_id=instructor.id))
        return self.instructors(classroom)

    def remove_instructor(self, classroom: Classroom, email: str) -> list[dict[str, str]]:
        """Take a co-instructor off the class (the owner cannot be; 404 ``unknown_instructor``
        for an address that is not a co-instructor of the class)."""
        address = (email or "").strip().lower()
        with self.db.write() as s:
            instructor = s.scalars(select(Instructor).where(Instructor.email == address)).first()
            if instructor is not None and instructor.id == classroom.instructor_id:
                raise ClassError("bad_shape", "The class's owner cannot be removed from it.", "email")
            gone = cast("CursorResult[Any]", s.execute(delete(ClassInstructor).where(
                ClassInstructor.class_id == classroom.id,
                ClassInstructor.instructor_id == (instructor.id if instructor else -1)))).rowcount
            if not gone:
                raise ClassError("unknown_instructor", f"{address[:254]} is not a co-instructor of this class.", "email")
        return self.instructors(classroom)
