"""Instructors: accounts made from the CLI, argon2 password hashes, and a sign-in throttle.

Passwords are hashed with argon2id (``argon2-cffi``'s defaults, RFC 9106's low-memory profile);
a hash made with older parameters is renewed at the next sign-in. A wrong e-mail costs the same
hash as a wrong password and gets the same answer (``bad_credentials``), so neither the answer
nor its timing tells which e-mails have accounts.

The throttle (``throttle.py``, scope ``login``) counts sign-ins per e-mail and per address over
the last minute in the database (``login_attempts``), so it holds across replicas on one
PostgreSQL. Each attempt is stored and committed *before* the password is checked and deleted
again when it succeeds: two replicas racing cannot both see "9 so far", so past
:data:`MAX_FAILURES` failures a minute at one account every further sign-in to it is 429
``too_many_attempts`` with ``Retry-After`` (a refused one counts too, so hammering keeps it
closed). One address may fail far more often (200 a minute: a classroom behind one NAT), so one
person's typos never lock out a colleague's account.
"""

from __future__ import annotations

import functools
import re
from typing import TypeGuard

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError
from sqlalchemy import select

from lagrangelab.classes.database import Database
from lagrangelab.classes.errors import ClassError
from lagrangelab.classes.schema import Instructor
from lagrangelab.classes.throttle import LIMITS, Throttle

__all__ = ["MAX_FAILURES", "MIN_PASSWORD", "Accounts", "check_password", "normalize_email"]

MIN_PASSWORD = 10
MAX_PASSWORD = 1024
MAX_EMAIL = 254
MAX_FAILURES = LIMITS["login"].per_key
_EMAIL_RE = re.compile(r"^[^@\s]+@[^@\s]+$")

_hasher = PasswordHasher()


@functools.cache
def _dummy_hash() -> str:
    """A hash to verify against when the e-mail is unknown (the same work as a real one)."""
    return _hasher.hash("no account has this password")


def normalize_email(email: str) -> str:
    """``email`` stripped and in lower case; ``bad_shape`` unless it looks like one."""
    value = email.strip().lower() if isinstance(email, str) else ""
    if len(value) > MAX_EMAIL:
        raise ClassError("too_large", f"An e-mail address has at most {MAX_EMAIL} characters.", "email")
    if not _EMAIL_RE.match(value):
        raise ClassError("bad_shape", "Give an e-mail address such as name@school.edu.", "email")
    return value


def check_password(password: str) -> str:
    if not isinstance(password, str) or len(password) < MIN_PASSWORD:
        raise ClassError("bad_shape", f"A password has at least {MIN_PASSWORD} characters.", "password")
    if len(password) > MAX_PASSWORD:
        raise ClassError("too_large", f"A password has at most {MAX_PASSWORD} characters.", "password")
    return password


class Accounts:
    """The instructors of one database."""

    def __init__(self, db: Database) -> None:
        self.db = db

    def add(self, email: str, password: str) -> Instructor:
        """A new instructor; ``bad_shape`` if the e-mail has one already."""
        email = normalize_email(email)
        digest = _hasher.hash(check_password(password))
        with self.db.write() as s:
            if s.scalars(select(Instructor).where(Instructor.email == email)).first() is not None:
                raise ClassError("bad_shape", f"There is an instructor {email} already.", "email")
            instructor = Instructor(email=email, password_hash=digest)
            s.add(instructor)
        return instructor

    def set_password(self, email: str, password: str) -> Instructor:
        email = normalize_email(email)
        digest = _hasher.hash(check_password(password))
        with self.db.write() as s:
            instructor = s.scalars(select(Instructor).where(Instructor.email == email)).first()
            if instructor is None:
                raise ClassError("bad_credentials", f"There is no instructor {email}.", "email")
            instructor.password_hash = digest
        return instructor

    def find(self, email: str) -> Instructor | None:
        email = normalize_email(email)
        with self.db.read() as s:
            return s.scalars(select(Instructor).where(Instructor.email == email)).first()

    def get(self, instructor_id: int) -> Instructor | None:
        with self.db.read() as s:
            return s.get(Instructor, instructor_id)

    def authenticate(self, email: str, password: str, address: str) -> Instructor:
        """The instructor whose e-mail and password these are; ``too_many_attempts`` (429, with
        ``retry_after``) past the throttle, ``bad_credentials`` (401) otherwise."""
        email = (email or "").strip().lower()[:MAX_EMAIL]
        throttle = Throttle(self.db)
        attempt = throttle.add("login", address, email)
        throttle.check("login", address, email, including=1)
        with self.db.read() as s:
            instructor = s.scalars(select(Instructor).where(Instructor.email == email)).first()
        if not self._verify(instructor, password):
            raise ClassError("bad_credentials", "The e-mail or the password is wrong.")
        throttle.forget(attempt)
        if _hasher.check_needs_rehash(instructor.password_hash):
            with self.db.write() as s:
                row = s.get(Instructor, instructor.id)
                if row is not None:
                    row.password_hash = _hasher.hash(password)
        return instructor

    @staticmethod
    def _verify(instructor: Instructor | None, password: str) -> TypeGuard[Instructor]:
        password = password if isinstance(password, str) else ""
        try:
            _hasher.verify(instructor.password_hash if instructor else _dummy_hash(), password[:MAX_PASSWORD])
        except (VerificationError, InvalidHashError):
            return False
        return instructor is not None


