"""Sessions: a random token in a signed cookie, and the token's hash as a row.

The cookie value is ``itsdangerous``-signed (with the secret key and a salt per kind of
session) and carries 256 random bits; the database keeps only their SHA-256, with whom they sign
in and until when. So a session made on one replica is valid on another that shares the database
and the secret key, and one that is closed (sign-out, a new sign-in from the same browser) is
gone everywhere. Every sign-in and every join issues a new token and deletes the one the browser
presented, so a token planted before (session fixation) never becomes a signed-in session.

The secret key is ``--secret-key`` (``LAGRANGELAB_SECRET_KEY``) or, when neither is set, the file
``<data dir>/secret_key``, generated once with mode 0600.
"""

from __future__ import annotations

import hashlib
import logging
import os
import secrets
from datetime import timedelta
from pathlib import Path

from itsdangerous import BadSignature, URLSafeTimedSerializer
from sqlalchemy import delete, select

from lagrangelab.app.config import Settings
from lagrangelab.classes.database import Database
from lagrangelab.classes.schema import SessionRow, utcnow

__all__ = ["INSTRUCTOR", "LIFETIME_S", "SECRET_FILE", "STUDENT", "Sessions", "end_sessions", "load_secret"]

log = logging.getLogger("lagrangelab.classes")

STUDENT = "student"
INSTRUCTOR = "instructor"
#: How long a session lasts: a student's for a term, an instructor's for a working day.
LIFETIME_S = {STUDENT: 180 * 86400, INSTRUCTOR: 12 * 3600}
SECRET_FILE = "secret_key"


def load_secret(settings: Settings) -> str:
    """``settings.secret_key``, else the data dir's key file (made now if there is none)."""
    if settings.secret_key:
        return settings.secret_key
    folder = settings.data_path()
    folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    path = folder / SECRET_FILE
    if not path.exists():
        _create_secret(path)
    mode = path.stat().st_mode & 0o777
    if mode & 0o077:
        log.warning("%s was readable by others (mode %o); setting it to 0600", path, mode)
        path.chmod(0o600)
    key = path.read_text(encoding="ascii").strip()
    if len(key) < 32:
        raise ValueError(f"{path} holds no usable key (fewer than 32 characters); delete it to make a new one")
    return key


def _create_secret(path: Path) -> None:
    """Write a new key to ``path`` atomically (mode 0600); a concurrent creator's key wins if it
    was first, so every process ends up with the same key."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        with os.fdopen(fd, "w", encoding="ascii") as fh:
            fh.write(secrets.token_urlsafe(48) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        try:
            os.link(tmp, path)  # fails if another process made the key first
            log.info("generated the session secret key in %s", path)
        except FileExistsError:
            pass
    finally:
        tmp.unlink(missing_ok=True)


def _digest(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


class Sessions:
    """Open, resolve and close the sessions of one database, signed with one secret."""

    def __init__(self, db: Database, secret: str) -> None:
        self.db = db
        self._signers = {kind: URLSafeTimedSerializer(secret, salt=f"lagrangelab.session.{kind}")
                         for kind in (STUDENT, INSTRUCTOR)}

    def _token(self, kind: str, cookie: str | None) -> str | None:
        if not cookie or len(cookie) > 512:
            return None
        try:
            token = self._signers[kind].loads(cookie, max_age=LIFETIME_S[kind])
        except BadSignature:  # (SignatureExpired is one)
            return None
        return token if isinstance(token, str) else None

    def open(self, kind: str, subject: str, replacing: str | None = None) -> str:
        """A new session for ``subject``: its cookie value. The session of ``replacing`` (the
        cookie the browser sent, if any) is closed, and expired sessions are swept."""
        token = secrets.token_urlsafe(32)
        now = utcnow()
        old = self._token(kind, replacing)
        with self.db.write() as s:
            if old is not None:
                s.execute(delete(SessionRow).where(SessionRow.token_hash == _digest(old)))
            s.execute(delete(SessionRow).where(SessionRow.expires_at < now))
            s.add(SessionRow(token_hash=_digest(token), kind=kind, subject=subject, created_at=now,
                             expires_at=now + timedelta(seconds=LIFETIME_S[kind])))
        return self._signers[kind].dumps(token)

    def signed(self, kind: str, cookie: str | None) -> bool:
        """Whether ``cookie`` carries this server's signature for ``kind``, unexpired (no
        database read: a cookie that does not may be refused at once)."""
        return self._token(kind, cookie) is not None

    def subject(self, kind: str, cookie: str | None) -> str | None:
        """Whom ``cookie`` signs in (None: no cookie, a bad signature, closed or expired)."""
        token = self._token(kind, cookie)
        if token is None:
            return None
        with self.db.read() as s:
            row = s.scalars(select(SessionRow).where(SessionRow.token_hash == _digest(token))).first()
        if row is None or row.kind != kind or row.expires_at < utcnow():
            return None
        return row.subject

    def close(self, kind: str, cookie: str | None) -> None:
        """End the session of ``cookie`` (nothing happens for an unknown one)."""
        token = self._token(kind, cookie)
        if token is not None:
            with self.db.write() as s:
                s.execute(delete(SessionRow).where(SessionRow.token_hash == _digest(token)))


def end_sessions(db: Database, kind: str, subject: str) -> None:
    """End every session of ``subject`` (after a new password; needs no key)."""
    with db.write() as s:
        s.execute(delete(SessionRow).where(SessionRow.kind == kind, SessionRow.subject == subject))
