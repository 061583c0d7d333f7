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
import re
import secrets
import unicodedata
from typing import Any

from sqlalchemy import func, or_, select
from sqlalchemy.exc import IntegrityError

from lagrangelab.classes.database import Database
from lagrangelab.classes.errors import ClassError
from lagrangelab.classes.schema import ClassInstructor, Classroom, Student, utcnow
from lagrangelab.classes.throttle import Throttle

__all__ = ["ALPHABET", "MAX_ATTEMPTS_LIMIT", "MAX_NAME", "MAX_TITLE", "Roster", "check_student_number", "clean_text",
           "name_key", "normalize_code"]

ALPHABET = "ABCDEFGHJKLMNPQRSTUVWXYZ23456789"
_NUMBER_RE = re.compile(r"^[A-Za-z0-9](?:[A-Za-z0-9-]{0,38}[A-Za-z0-9])?$")
_EMAIL_RE = re.compile(r"^[^@\s]+@[^@\s]+\.[^@\s]+$")
CODE_LENGTH = 8
MAX_NAME = 60
MAX_TITLE = 200
MAX_ATTEMPTS_LIMIT = 1000
#: Unicode categories a name or a title may not hold: controls, format characters (zero-width
#: space and joiners, the BOM, the soft hyphen, bidirectional controls), private use,
#: surrogates and unassigned code points. Invisible, they make look-alikes of other names.
BAD_CATEGORIES = {"Cc": "a control character", "Cf": "an invisible formatting character",
                  "Co": "a private-use character", "Cs": "a surrogate", "Cn": "an unassigned code point"}

#: Lower-case Cyrillic and Greek letters that look like Latin ones (after case folding), and
#: what they read as: the confusables skeleton of :func:`name_key`, after Unicode's
#: confusables.txt for these scripts.
_LOOKALIKES = str.maketrans({
    # Cyrillic
    "а": "a", "в": "b", "е": "e", "ё": "e", "з": "3", "һ": "h", "і": "i", "ї": "i", "ј": "j", "к": "k",
    "м": "m", "н": "h", "о": "o", "п": "n", "р": "p", "с": "c", "т": "t", "у": "y", "х": "x", "ѕ": "s",
    "ԁ": "d", "ԛ": "q", "ԝ": "w", "ү": "y", "ӏ": "l", "ɡ": "g",
    # Greek
    "α": "a", "β": "b", "ε": "e", "ζ": "z", "η": "h", "ι": "i", "κ": "k", "μ": "m", "ν": "v", "ο": "o",
    "ρ": "p", "τ": "t", "υ": "u", "χ": "x", "ω": "w", "γ": "y", "ϲ": "c", "ϳ": "j",
})


def clean_text(value: object, field: str, limit: int) -> str:
    """``value`` stripped; ``too_large`` past ``limit`` characters, ``bad_shape`` when empty or
    holding a character of :data:`BAD_CATEGORIES` (named in the message; markup is allowed:
    it is text)."""
    if not isinstance(value, str):
        raise ClassError("bad_shape", f"'{field}' must be a string.", field)
    text = value.strip()
    if len(text) > limit:
        raise ClassError("too_large", f"'{field}' has at most {limit} characters (this one has {len(text)}).", field)
    if not text:
        raise ClassError("bad_shape", f"'{field}' must not be empty.", field)
    bad = next((ch for ch in text if unicodedata.category(ch) in BAD_CATEGORIES), None)
    if bad is not None:
        what = BAD_CATEGORIES[unicodedata.category(bad)]
        label = unicodedata.name(bad, "") or "no name"
        raise ClassError("bad_shape", f"'{field}' must not contain U+{ord(bad):04X} ({label}), {what}; "
                                      "type the name again without it.", field)
    return text


def name_key(name: str) -> str:
    """The form two names are compared in: NFKC, case-folded, spaces collapsed, and Cyrillic or
    Greek look-alikes read as the Latin letters they resemble ("Аna" with a Cyrillic А is "ana")."""
    return legacy_name_key(name).translate(_LOOKALIKES)


def legacy_name_key(name: str) -> str:
    """The key names were stored under before the look-alike skeleton (still found on rejoining)."""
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


def _open_for(classroom: Classroom) -> None:
    if classroom.archived_at is not None:
        raise ClassError("class_archived", "This class is archived: it takes no new students or answers.", "code")


def check_student_number(rule: str | None, value: object) -> str | None:
    """The student number or e-mail a class asks for on joining (``student_id_rule``): ``number``
    is 1 to 40 letters and digits (``-`` allowed inside), ``email`` an e-mail address; None when
    the class asks for none (what was sent is then ignored)."""
    if rule is None:
        return None
    what = "your student number" if rule == "number" else "your e-mail address"
    text = value.strip() if isinstance(value, str) else ""
    if not text:
        raise ClassError("bad_shape", f"This class asks for {what} when joining ('student_number').", "student_number")
    if rule == "number" and not _NUMBER_RE.match(text):
        raise ClassError("bad_shape", "'student_number' is 1 to 40 letters and digits (a '-' allowed between them).",
                         "student_number")
    if rule == "email" and (len(text) > 254 or not _EMAIL_RE.match(text)):
        raise ClassError("bad_shape", "'student_number' must be an e-mail address such as name@school.edu.", "student_number")
    return text.lower() if rule == "email" else text


def _unknown_class() -> ClassError:
    return ClassError("unknown_class", "There is no class with this code; check it with your instructor.", "code")


def _digest(key: str) -> str:
    return hashlib.sha256(normalize_code(key).encode()).hexdigest()


#: the student id rules a class may set: what a student gives on joining besides a name
STUDENT_ID_RULES = (None, "number", "email")


def _check_settings(changes: dict) -> None:
    """``bad_shape`` naming the first setting in ``changes`` out of its range."""
    def count(key: str, low: int, nullable: bool, meaning: str) -> None:
        value = changes[key]
        ok = (value is None and nullable) or (isinstance(value, int) and not isinstance(value, bool)
                                               and low <= value <= MAX_ATTEMPTS_LIMIT)
        if not ok:
            raise ClassError("bad_shape", f"'{key}' is {meaning} to {MAX_ATTEMPTS_LIMIT}.", key)

    rules = {"max_attempts": (1, True, "null (no limit) or 1"), "hint_after": (0, False, "0 (hints at once)"),
             "solution_after": (0, True, "null (when the attempts run out) or 0")}
    for key, (low, nullable, meaning) in rules.items():
        if key in changes:
            count(key, low, nullable, meaning)
    for key in ("join_open", "archived"):
        if key in changes and not isinstance(changes[key], bool):
            raise ClassError("bad_shape", f"'{key}' is true or false.", key)
    if "student_id_rule" in changes and changes["student_id_rule"] not in STUDENT_ID_RULES:
        raise ClassError("bad_shape", "'student_id_rule' is null, \"number\" or \"email\".", "student_id_rule")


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
        """Class ``code`` if ``instructor_id`` owns it or co-teaches it; any other class is
        ``unknown_class`` too (its existence is not revealed)."""
        try:
            classroom = self.find_class(code)
        except ClassError as err:
            if err.code != "unknown_class":
                raise
            classroom = None
        if classroom is None or self.role(instructor_id, classroom) is None:
            raise ClassError("unknown_class", "You have no class with this code.", "code")
        return classroom

    def role(self, instructor_id: int, classroom: Classroom) -> str | None:
        """``"owner"``, ``"co-instructor"`` or None: what ``instructor_id`` is to the class."""
        if classroom.instructor_id == instructor_id:
            return "owner"
        with self.db.read() as s:
            row = s.scalar(select(ClassInstructor.id).where(ClassInstructor.class_id == classroom.id,
                                                            ClassInstructor.instructor_id == instructor_id))
        return "co-instructor" if row is not None else None

    def classes_of(self, instructor_id: int) -> list[tuple[Classroom, int, str]]:
        """The classes the instructor owns or co-teaches, newest first, each with its number of
        students (removed ones left out) and the instructor's role (``owner``, ``co-instructor``)."""
        with self.db.read() as s:
            counts = (select(Student.class_id, func.count().label("n")).where(Student.removed_at.is_(None))
                      .group_by(Student.class_id).subquery())
            co = select(ClassInstructor.class_id).where(ClassInstructor.instructor_id == instructor_id)
            rows = s.execute(select(Classroom, func.coalesce(counts.c.n, 0))
                             .outerjoin(counts, counts.c.class_id == Classroom.id)
                             .where(or_(Classroom.instructor_id == instructor_id, Classroom.id.in_(co)))
                             .order_by(Classroom.created_at.desc(), Classroom.id.desc())).all()
        return [(c, int(n), "owner" if c.instructor_id == instructor_id else "co-instructor") for c, n in rows]

    def update_settings(self, instructor_id: int, code: str, changes: dict) -> Classroom:
        """Set ``max_attempts`` (None: no limit, else 1..1000), ``hint_after`` (0..1000),
        ``solution_after`` (None: when the attempts run out, else 0..1000 wrong attempts),
        ``join_open`` (bool), ``student_id_rule`` (None, ``number``, ``email``) and/or
        ``archived`` (bool: sets or clears ``archived_at``)."""
        classroom = self.class_of(instructor_id, code)
        _check_settings(changes)
        with self.db.write() as s:
            row = s.get(Classroom, classroom.id)
            if row is None:  # deleted since class_of found it
                raise _unknown_class()
            for key in ("max_attempts", "hint_after", "solution_after", "join_open", "student_id_rule"):
                if key in changes:
                    setattr(row, key, changes[key])
            if "archived" in changes:
                row.archived_at = (row.archived_at or utcnow()) if changes["archived"] else None
            row.revision += 1
        return row

    # ---- students --------------------------------------------------------------------------
    def join(self, code: str, name: str, resume_key: str | None, *, address: str | None = None,
             student_number: str | None = None) -> tuple[Classroom, Student, str | None]:
        """(class, student, new resume key or None when resumed). A new name joins; a name in
        the class already needs its resume key (``name_taken``, 409, otherwise). Wrong join
        codes (per address) and wrong resume keys (per name and per address) are throttled
        (429 ``too_many_attempts``). An archived class is 403 ``class_archived``; a closed join
        code (``join_open`` false) lets only known students resume (403 ``join_closed``); a class
        with a ``student_id_rule`` needs ``student_number`` from a new student. One write
        transaction: the class, the name and the new student."""
        throttle = Throttle(self.db)
        throttle.check("join", address, None)
        key_code = normalize_code(code)
        new_key = _resume_key()
        name = clean_text(name, "name", MAX_NAME)
        try:
            with self.db.write() as s:
                classroom = s.scalars(select(Classroom).where(Classroom.code == key_code)).first() if key_code else None
                if classroom is None:
                    break_in = True
                else:
                    break_in = False
                    _open_for(classroom)
                    existing = self._named(s, classroom, name)
                    if existing is None:
                        if not classroom.join_open:
                            raise ClassError("join_closed", "This class is not taking new students; ask your "
                                                            "instructor (students who joined can still resume).", "code")
                        number = check_student_number(classroom.student_id_rule, student_number)
                        student = Student(id=secrets.token_hex(6), class_id=classroom.id, name=name, name_key=name_key(name),
                                          resume_hash=_digest(new_key), student_number=number)
                        s.add(student)
        except IntegrityError:  # the same name joined a moment ago on PostgreSQL (perhaps on another replica)
            return self._rejoin(code, name, resume_key, address)
        if break_in:
            throttle.add("join", address, key_code[:64])
            raise _unknown_class()
        assert classroom is not None  # found: no break-in
        if existing is not None:
            return classroom, self._resume(existing, resume_key, address), None
        return classroom, student, new_key

    @staticmethod
    def _named(s: Any, classroom: Classroom, name: str) -> Student | None:
        """The student of ``classroom`` whose name reads as ``name`` (by :func:`name_key`, or by
        the key of a name stored before the look-alike skeleton)."""
        keys = {name_key(name), legacy_name_key(name)}
        return s.scalars(select(Student).where(Student.class_id == classroom.id, Student.name_key.in_(keys))
                         .order_by(Student.created_at)).first()

    def _rejoin(self, code: str, name: str, resume_key: str | None, address: str | None) -> tuple[Classroom, Student, None]:
        classroom = self.find_class(code)
        with self.db.read() as s:
            existing = self._named(s, classroom, name)
        if existing is None:
            raise ClassError("unavailable", "Joining collided with another request; try again.")
        return classroom, self._resume(existing, resume_key, address), None

    def _resume(self, student: Student, resume_key: str | None, address: str | None) -> Student:
        """``student`` when ``resume_key`` is theirs: the student they were merged into, if
        they were; ``unknown_student`` (404) once removed. A wrong key is counted (throttle)."""
        if not resume_key:
            raise ClassError("name_taken", "Someone in this class has this name already; choose another, or give your "
                                           "resume key to continue as them.", "name")
        throttle = Throttle(self.db)
        who = f"{student.class_id}:{student.id}"
        throttle.check("resume", address, who)
        if not hmac.compare_digest(_digest(resume_key), student.resume_hash):
            throttle.add("resume", address, who)
            raise ClassError("name_taken", "Someone in this class has this name already and this resume key is not "
                                           "theirs; check the key, or choose another name.", "resume_key")
        return self._current(student)

    def _current(self, student: Student) -> Student:
        """The student that ``student`` is now: itself, or the one it was merged into (followed
        a few steps); ``unknown_student`` when removed."""
        for _ in range(8):
            if student.removed_at is not None:
                raise ClassError("unknown_student", "Your instructor removed you from this class; ask them if this "
                                                    "is a mistake.", "resume_key")
            if not student.merged_into:
                return student
            with self.db.read() as s:
                target = s.get(Student, student.merged_into)
            if target is None:
                break
            student = target
        raise ClassError("unknown_student", "This student was merged into one that no longer exists; ask your instructor.",
                         "resume_key")

    def student(self, student_id: str) -> tuple[Student, Classroom] | None:
        with self.db.read() as s:
            row = s.execute(select(Student, Classroom).join(Classroom, Classroom.id == Student.class_id)
                            .where(Student.id == student_id)).first()
        if not row:
            return None
        try:
            student = self._current(row[0])
        except ClassError:  # removed: the session no longer signs anyone in
            return None
        return student, row[1]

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
