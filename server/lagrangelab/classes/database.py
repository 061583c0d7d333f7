"""The class database: an SQLAlchemy engine, read and write transactions, the schema migration.

The default is an embedded SQLite file, ``<data dir>/lagrangelab.sqlite3``; ``--database-url``
(``LAGRANGELAB_DATABASE_URL``) names another, e.g. ``postgresql+psycopg://user:pw@host/db``.

SQLite is opened for a server with many request threads:

* ``journal_mode=WAL``: readers (the instructor's grid) never wait for the writer, nor it for them;
* ``synchronous=FULL``: each commit is fsynced to the WAL before it returns. ``NORMAL`` would
  already keep every acknowledged write through a ``kill -9`` of the server (the WAL is written
  to the operating system at commit, and the file survives the process), but not through a power
  cut or a kernel crash, where the last commits may still sit in the page cache. An attempt a
  student saw as recorded must survive both. Answers arriving together share one commit
  (:meth:`Database.write_together`, a group commit): one fsync for all of them, where one each,
  in turn, kept the fiftieth student of a class answering at once waiting for most of a second
  (``bench/load.py`` measures it);
* a busy timeout (:data:`BUSY_TIMEOUT_S`), so concurrent writers wait for the lock instead of
  failing, and write transactions that start with ``BEGIN IMMEDIATE``: they take the write lock
  first, so a transaction that reads and then writes never fails half-way on a lock it cannot
  upgrade (``SQLITE_BUSY_SNAPSHOT``, which no timeout waits out).

PostgreSQL runs at its default ``READ COMMITTED``; the migration at start-up holds an advisory
lock, so replicas starting together migrate once. Errors of the database itself (unreachable,
locked past the timeout) become :class:`~.errors.ClassError` ``unavailable`` (503).
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from sqlalchemy import Engine, Integer, create_engine, event, func, select, text
from sqlalchemy.engine import URL, make_url
from sqlalchemy.exc import OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout
from sqlalchemy.orm import Session, sessionmaker

from lagrangelab.app.config import Settings
from lagrangelab.classes.errors import ClassError

__all__ = ["BUSY_TIMEOUT_S", "MIGRATIONS", "SQLITE_FILE", "Database", "database_url", "open_database"]

log = logging.getLogger("lagrangelab.classes")

SQLITE_FILE = "lagrangelab.sqlite3"
BUSY_TIMEOUT_S = 20.0
MIGRATIONS = Path(__file__).resolve().parent / "migrations"
T = TypeVar("T")
#: PostgreSQL advisory lock held while migrating (any constant; "LLAB" in ASCII)
MIGRATION_LOCK = 0x4C4C4142


def database_url(settings: Settings) -> str:
    """``settings.database_url``, or the SQLite file in the data dir (the folder made with mode
    0700, the file with 0600: it holds password hashes; SQLite gives its ``-wal`` and ``-shm``
    files the same mode)."""
    if settings.database_url:
        return settings.database_url
    folder = settings.data_path()
    folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    path = folder / SQLITE_FILE
    if not path.exists():
        os.close(os.open(path, os.O_WRONLY | os.O_CREAT, 0o600))  # an empty file is an empty database
    return URL.create("sqlite", database=str(path)).render_as_string()


def open_database(settings: Settings) -> Database:
    """The class database of ``settings`` (not yet migrated: :meth:`Database.ready` does it)."""
    return Database(database_url(settings))


class Database:
    """One engine and its two kinds of transaction: :meth:`read` and :meth:`write`."""

    def __init__(self, url: str) -> None:
        self.url = make_url(url)
        self.is_sqlite = self.url.get_backend_name() == "sqlite"
        self.engine = _sqlite_engine(self.url) if self.is_sqlite else create_engine(
            self.url, pool_pre_ping=True, pool_size=10, max_overflow=30, pool_timeout=BUSY_TIMEOUT_S)
        writer: Engine = self.engine.execution_options(sqlite_begin="BEGIN IMMEDIATE") if self.is_sqlite else self.engine
        self._reads = sessionmaker(self.engine, expire_on_commit=False)
        self._writes = sessionmaker(writer, expire_on_commit=False)
        self._ready = False
        self._lock = threading.Lock()
        #: transactions opened (reads and writes): a request without a class cookie opens none
        self.transactions = 0
        self._writer_turn = threading.Lock() if self.is_sqlite else contextlib.nullcontext()
        #: work waiting for a shared commit (:meth:`write_together`), and whose turn it is to commit it
        self._waiting: list[_Work] = []
        self._waiting_lock = threading.Lock()
        # on SQLite the writer lock itself (a shared commit is one more writer); else a lock of its own
        self._group_turn = self._writer_turn if isinstance(self._writer_turn, type(self._lock)) else threading.Lock()

    def describe(self) -> str:
        """The URL without its password (for logs and the CLI)."""
        return self.url.render_as_string(hide_password=True)

    # ---- transactions ----------------------------------------------------------------------
    @contextlib.contextmanager
    def read(self) -> Iterator[Session]:
        """A transaction that only reads (never waits for a writer on SQLite)."""
        self.ready()
        self.transactions += 1
        with _unavailable_on_failure(), self._reads() as session, session.begin():
            yield session

    @contextlib.contextmanager
    def write(self) -> Iterator[Session]:
        """A transaction that writes, committed (durably) when the block ends without error.

        On SQLite the writers of this process queue on a lock of their own first: a waiting
        thread then starts the moment the previous one commits, where SQLite's busy handler
        would poll with sleeps of up to 100 ms (other processes, the CLI, still meet that)."""
        self.ready()
        self.transactions += 1
        with self._writer_turn, _unavailable_on_failure(), self._writes() as session, session.begin():
            yield session

    def write_together(self, work: Callable[[Session], T]) -> T:
        """``work(session)`` in a write transaction shared with the work other threads are waiting
        to commit at that moment (a group commit): one commit, one fsync, for all of them, each in
        a savepoint of its own, so that an error of one (rolled back to its savepoint) is only its
        caller's. Returns ``work``'s result once the commit is durable, or raises its error (or
        the commit's, for every one of them).

        Fifty students answering at once queued one fsync each behind the writer lock (4-8 ms
        each here: most of a second for the last); together they wait for a few."""
        mine = _Work(work)
        with self._waiting_lock:
            self._waiting.append(mine)
        with self._group_turn:
            if not mine.done.is_set():  # (else a thread before us committed it with its own)
                with self._waiting_lock:
                    batch, self._waiting = self._waiting, []
                self._commit_together(batch)
        mine.done.wait()
        if mine.error is not None:
            raise mine.error
        return mine.result

    def _commit_together(self, batch: list[_Work]) -> None:
        self.ready()
        self.transactions += 1
        try:
            with _unavailable_on_failure(), self._writes() as session, session.begin():
                if len(batch) == 1:  # alone: its error rolls the transaction back, no savepoint needed
                    batch[0].result = batch[0].work(session)
                    return
                for item in batch:
                    try:
                        with session.begin_nested():
                            item.result = item.work(session)
                    except Exception as exc:  # noqa: BLE001 - the caller's own error, raised in its thread
                        item.error = exc
        except Exception as exc:  # noqa: BLE001 - the commit failed: nothing of the batch is stored
            for item in batch:
                item.error, item.result = exc, None
        finally:
            for item in batch:
                item.done.set()

    # ---- schema ----------------------------------------------------------------------------
    def ready(self) -> None:
        """Migrate the schema to the newest revision once per process (the app's start-up does
        it first; this covers an app used without its lifespan)."""
        if self._ready:
            return
        with self._lock:
            if not self._ready:
                with _unavailable_on_failure():
                    self.upgrade()
                self._ready = True

    def upgrade(self) -> str:
        """Run the Alembic migrations up to ``head`` (idempotent); returns the revision."""
        from alembic import command
        from alembic.config import Config
        from alembic.runtime.migration import MigrationContext

        config = Config()
        config.set_main_option("script_location", str(MIGRATIONS))
        writer = self.engine.execution_options(sqlite_begin="BEGIN IMMEDIATE") if self.is_sqlite else self.engine
        with writer.begin() as conn:  # one transaction: on SQLite the write lock, on PostgreSQL a lock
            if not self.is_sqlite:
                conn.execute(text("SELECT pg_advisory_xact_lock(:key)"), {"key": MIGRATION_LOCK})
            config.attributes["connection"] = conn
            command.upgrade(config, "head")
            revision = MigrationContext.configure(conn).get_current_revision() or ""
        log.info("class database %s at revision %s", self.describe(), revision)
        return revision

    def dispose(self) -> None:
        self.engine.dispose()

    def copy_to(self, target: Database) -> dict[str, int]:
        """Copy every instructor, class, student and attempt into ``target`` (migrated, empty):
        how SQLite moves to PostgreSQL. Sessions and sign-in failures stay behind (everyone signs
        in again); ids are kept, and PostgreSQL's id sequences are moved past them."""
        from lagrangelab.classes.schema import Base

        target.ready()
        tables = [t for t in Base.metadata.sorted_tables if t.name not in ("sessions", "login_attempts")]
        counts: dict[str, int] = {}
        with self.engine.connect() as source, target.engine.begin() as sink:
            for table in tables:
                if sink.execute(select(func.count()).select_from(table)).scalar():
                    raise ValueError(f"{target.describe()} has {table.name} already; copy into an empty database")
            for table in tables:
                rows = [dict(r._mapping) for r in source.execute(select(table))]
                if rows:
                    sink.execute(table.insert(), rows)
                counts[table.name] = len(rows)
                if not target.is_sqlite and "id" in table.c and isinstance(table.c.id.type, Integer):
                    sink.execute(text(f"SELECT setval(pg_get_serial_sequence('{table.name}', 'id'), "
                                      f"(SELECT COALESCE(MAX(id), 0) + 1 FROM {table.name}), false)"))
        return counts


class _Work:
    """One thread's part of a shared commit: what to run, and what came of it."""

    def __init__(self, work: Callable[[Session], Any]) -> None:
        self.work = work
        self.result: Any = None
        self.error: BaseException | None = None
        self.done = threading.Event()


@contextlib.contextmanager
def _unavailable_on_failure() -> Iterator[None]:
    try:
        yield
    except (OperationalError, PoolTimeout) as exc:
        log.error("class database error: %s", exc)
        raise ClassError("unavailable", "The class database did not answer in time; try again in a moment.") from None


def _sqlite_engine(url: URL) -> Engine:
    engine = create_engine(url, connect_args={"timeout": BUSY_TIMEOUT_S, "check_same_thread": False},
                           pool_size=8, max_overflow=40, pool_timeout=BUSY_TIMEOUT_S)

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        dbapi_connection.isolation_level = None  # the driver starts no transactions: _on_begin does
        cursor = dbapi_connection.cursor()
        for pragma in ("journal_mode=WAL", "synchronous=FULL", f"busy_timeout={int(BUSY_TIMEOUT_S * 1000)}",
                       "foreign_keys=ON"):
            cursor.execute(f"PRAGMA {pragma}")
        cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn: Any) -> None:
        conn.exec_driver_sql(conn.get_execution_options().get("sqlite_begin", "BEGIN"))

    return engine
