"""The tables of the class server (SQLAlchemy 2, typed ORM).

Times are naive UTC (:func:`utcnow`), the same on SQLite and PostgreSQL. The migrations in
``migrations/versions`` create exactly these tables; ``tests/test_classes_storage.py`` compares
the two.

* ``instructors``: an e-mail (lower case) and an argon2 hash;
* ``classes``: a title, a join ``code``, its instructor, the settings ``max_attempts`` (None: no
  limit) and ``hint_after``, and ``revision`` (bumped by each change of settings: the grid's
  change cursor reads it);
* ``students``: an opaque ``id``, the name as given, ``name_key`` (the name folded, unique in a
  class), the hash of the resume key, ``last_seen``;
* ``attempts``: one checked answer of a student to an exercise, stored before its result is
  returned; ``source`` is ``answer`` or ``import`` (browser progress re-checked on joining);
* ``sessions``: the hash of a cookie's token, its kind (``student``, ``instructor``), whom it
  signs in, and when it expires;
* ``login_attempts``: sign-ins of the last hour, by address and e-mail (the throttle).
"""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy import ForeignKey, Index, MetaData, String, Text, UniqueConstraint
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

__all__ = ["Attempt", "Base", "Classroom", "Instructor", "LoginAttempt", "SessionRow", "Student", "utcnow"]


def utcnow() -> datetime:
    """Now, as naive UTC (how every time is stored)."""
    return datetime.now(UTC).replace(tzinfo=None)


class Base(DeclarativeBase):
    # the names the migrations give (uq_instructors_email, ix_classes_instructor_id)
    metadata = MetaData(naming_convention={"ix": "ix_%(column_0_label)s", "uq": "uq_%(table_name)s_%(column_0_name)s"})


class Instructor(Base):
    __tablename__ = "instructors"

    id: Mapped[int] = mapped_column(primary_key=True)
    email: Mapped[str] = mapped_column(String(254), unique=True)
    password_hash: Mapped[str] = mapped_column(String(255))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Classroom(Base):
    __tablename__ = "classes"

    id: Mapped[int] = mapped_column(primary_key=True)
    code: Mapped[str] = mapped_column(String(16), unique=True)
    title: Mapped[str] = mapped_column(String(255))
    instructor_id: Mapped[int] = mapped_column(ForeignKey("instructors.id", ondelete="CASCADE"), index=True)
    max_attempts: Mapped[int | None] = mapped_column(default=None)
    hint_after: Mapped[int] = mapped_column(default=0)
    revision: Mapped[int] = mapped_column(default=0)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Student(Base):
    __tablename__ = "students"
    __table_args__ = (UniqueConstraint("class_id", "name_key", name="uq_students_class_name"),)

    id: Mapped[str] = mapped_column(String(16), primary_key=True)
    class_id: Mapped[int] = mapped_column(ForeignKey("classes.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(255))
    name_key: Mapped[str] = mapped_column(String(255))
    resume_hash: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    last_seen: Mapped[datetime] = mapped_column(default=utcnow)


class Attempt(Base):
    __tablename__ = "attempts"
    __table_args__ = (
        Index("ix_attempts_student_exercise", "student_id", "exercise_id"),
        Index("ix_attempts_class_exercise", "class_id", "exercise_id"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    student_id: Mapped[str] = mapped_column(ForeignKey("students.id", ondelete="CASCADE"))
    class_id: Mapped[int] = mapped_column(ForeignKey("classes.id", ondelete="CASCADE"))
    exercise_id: Mapped[str] = mapped_column(String(80))
    answer: Mapped[str] = mapped_column(Text)
    correct: Mapped[bool]
    kind: Mapped[str] = mapped_column(String(20))
    source: Mapped[str] = mapped_column(String(10), default="answer")
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class SessionRow(Base):
    __tablename__ = "sessions"

    token_hash: Mapped[str] = mapped_column(String(64), primary_key=True)
    kind: Mapped[str] = mapped_column(String(12))
    subject: Mapped[str] = mapped_column(String(32), index=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    expires_at: Mapped[datetime] = mapped_column(index=True)


class LoginAttempt(Base):
    __tablename__ = "login_attempts"
    __table_args__ = (
        Index("ix_login_attempts_address_at", "address", "at"),
        Index("ix_login_attempts_email_at", "email", "at"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    address: Mapped[str] = mapped_column(String(64))
    email: Mapped[str] = mapped_column(String(254))
    at: Mapped[datetime] = mapped_column(index=True, default=utcnow)
