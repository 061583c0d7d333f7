"""The class database: migrations, SQLite's settings, concurrent writers, the secret key, the CLI.

The Alembic migrations must build exactly the tables of ``classes/schema.py`` (on SQLite and
PostgreSQL); SQLite runs in WAL mode with ``synchronous=FULL`` and a busy timeout, so many
request threads writing at once all succeed; the secret key is generated once, mode 0600; the
CLI's ``instructor add``, ``class create`` and ``db upgrade`` work on the server's database.
"""

from __future__ import annotations

import os
import stat
import subprocess
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from fastapi.testclient import TestClient
from sqlalchemy import func, inspect, select

from classroom import PASSWORD, add_instructor, client, error
from cli_process import CliProcess
from lagrangelab.api.app import create_app
from lagrangelab.app.config import DEFAULT_DATA_DIR, Settings
from lagrangelab.classes.database import SQLITE_FILE, Database, database_url
from lagrangelab.classes.progress import Progress
from lagrangelab.classes.roster import Roster
from lagrangelab.classes.schema import Attempt, Base
from lagrangelab.classes.sessions import SECRET_FILE, load_secret

ROOT = Path(__file__).resolve().parents[1]


def test_the_migrations_build_the_schema(database_url):
    db = Database(database_url)
    assert db.upgrade() == db.upgrade() == "0002"  # idempotent
    with db.engine.connect() as conn:
        assert compare_metadata(MigrationContext.configure(conn), Base.metadata) == []
        assert set(inspect(conn).get_table_names()) >= {"instructors", "classes", "students", "attempts", "sessions",
                                                        "login_attempts", "alembic_version", "class_instructors",
                                                        "assignments", "reveals"}
    db.dispose()


def test_sqlite_is_opened_for_durable_concurrent_writes(tmp_path):
    db = Database(f"sqlite:///{tmp_path / 'c.sqlite3'}")
    db.ready()
    with db.engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA synchronous").scalar() == 2  # FULL
        assert conn.exec_driver_sql("PRAGMA busy_timeout").scalar() >= 10_000
        assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
    db.dispose()


def test_many_threads_writing_at_once_all_succeed(tmp_path):
    """Writers wait for SQLite's lock (busy timeout, BEGIN IMMEDIATE) instead of failing."""
    db = Database(f"sqlite:///{tmp_path / 'c.sqlite3'}")
    db.ready()
    roster, progress = Roster(db), Progress(db)
    with db.write() as s:
        from lagrangelab.classes.schema import Instructor

        teacher = Instructor(email="t@example.edu", password_hash="x")
        s.add(teacher)
    code = roster.create_class(teacher.id, "Load").code
    students = [roster.join(code, f"student {i}", None)[1] for i in range(12)]
    failures: list[BaseException] = []

    def answer(student) -> None:
        try:
            for k in range(25):
                progress.record(student, "l01-pendulum-torque", str(k), False, "different")
                progress.of_student(student.id)  # a read between writes: a read-then-write transaction
        except BaseException as exc:  # noqa: BLE001 - collected and asserted below
            failures.append(exc)

    threads = [threading.Thread(target=answer, args=(st,)) for st in students]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert failures == []
    with db.read() as s:
        assert s.scalar(select(func.count()).select_from(Attempt)) == 12 * 25
    db.dispose()


def test_answers_arriving_together_share_one_commit_and_each_error_stays_its_own(tmp_path):
    """Group commit (``Database.write_together``): answers waiting while another commit runs are
    committed together, once; every one is stored and counted in turn (the same student's two
    answers are attempts 1 and 2), and an answer refused (past the limit) is refused alone."""
    import time

    from lagrangelab.classes.errors import ClassError
    from lagrangelab.classes.schema import Instructor

    db = Database(f"sqlite:///{tmp_path / 'c.sqlite3'}")
    db.ready()
    roster, progress = Roster(db), Progress(db)
    with db.write() as s:
        teacher = Instructor(email="t@example.edu", password_hash="x")
        s.add(teacher)
    code = roster.create_class(teacher.id, "Load").code
    students = [roster.join(code, f"student {i}", None)[1] for i in range(6)]
    progress.record(students[5], "l01-pendulum-torque", "0", False, "different", limit=1)  # its one attempt
    answers = [(st, None) for st in students[:5]] + [(students[0], None), (students[5], 1)]
    results: dict[int, object] = {}

    def answer(k: int) -> None:
        student, limit = answers[k]
        try:
            results[k] = progress.record(student, "l01-pendulum-torque", str(k), False, "different", limit=limit)
        except ClassError as exc:
            results[k] = exc.code

    before = db.transactions
    with db._group_turn:  # a commit in progress: the answers queue behind it
        threads = [threading.Thread(target=answer, args=(k,)) for k in range(len(answers))]
        for t in threads:
            t.start()
        deadline = time.monotonic() + 60
        while len(db._waiting) < len(answers) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert len(db._waiting) == len(answers)
    for t in threads:
        t.join()
    assert db.transactions - before == 1  # one commit for all seven
    assert results[6] == "no_attempts_left"
    assert sorted(results[k] for k in (0, 5)) == [(1, False), (2, False)]  # the same student: counted in turn
    assert all(results[k] == (1, False) for k in range(1, 5))
    with db.read() as s:
        assert s.scalar(select(func.count()).select_from(Attempt)) == 1 + 6
    db.dispose()


def test_the_data_dir_holds_the_database_and_a_private_secret_key(tmp_path):
    settings = Settings(data_dir=str(tmp_path / "data"))
    url = database_url(settings)
    assert url == f"sqlite:///{tmp_path / 'data' / SQLITE_FILE}"
    assert stat.S_IMODE((tmp_path / "data").stat().st_mode) == 0o700
    Database(url).ready()
    for name in (SQLITE_FILE, SQLITE_FILE + "-wal"):
        assert stat.S_IMODE((tmp_path / "data" / name).stat().st_mode) == 0o600, name
    key = load_secret(settings)
    path = tmp_path / "data" / SECRET_FILE
    assert stat.S_IMODE(path.stat().st_mode) == 0o600 and len(key) >= 32
    assert load_secret(settings) == key  # generated once, then read
    path.chmod(0o644)
    assert load_secret(settings) == key and stat.S_IMODE(path.stat().st_mode) == 0o600  # tightened
    assert load_secret(Settings(data_dir=str(tmp_path / "data"), secret_key="given" * 8)) == "given" * 8
    assert Settings(data_dir="").data_path() == Path(os.environ.get("LAGRANGELAB_DATA_DIR") or DEFAULT_DATA_DIR).resolve()


def test_an_app_used_without_its_lifespan_migrates_on_first_use(tmp_path, service, lessons):
    app = create_app(Settings(workers=0, data_dir=str(tmp_path)), service=service, lessons=lessons)
    c = TestClient(app)  # no `with`: the lifespan does not run
    assert error(c.get("/api/me")) == (401, "not_joined")
    assert error(c.post("/api/class/join", json={"code": "ABCDEFGH", "name": "Ada"})) == (404, "unknown_class")
    assert (tmp_path / SQLITE_FILE).exists()


def test_an_unreachable_database_is_a_503_in_the_contract_shape(tmp_path, service, lessons):
    url = "postgresql+psycopg://nobody@127.0.0.1:1/none?connect_timeout=2"
    app = create_app(Settings(workers=0, data_dir=str(tmp_path), database_url=url), service=service, lessons=lessons)
    r = TestClient(app).post("/api/class/join", json={"code": "ABCDEFGH", "name": "Ada"})
    assert error(r) == (503, "unavailable")


# ---- the CLI ----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def cli() -> Iterator[Callable[..., subprocess.CompletedProcess]]:
    """``cli(*args, stdin=, env=)``: ``lagrangelab *args`` as a process of its own (forked from
    one that has imported the CLI once: tests/cli_process.py), its code and output."""
    with CliProcess(ROOT) as runner:
        yield runner.run


@pytest.mark.slow
def test_the_cli_sets_up_a_class(cli, database_url, tmp_path, service, lessons):
    where = ["--data-dir", str(tmp_path)] if database_url.startswith("sqlite") else ["--database-url", database_url]
    if database_url.startswith("sqlite"):
        database_url = f"sqlite:///{tmp_path / SQLITE_FILE}"
    r = cli("db", "upgrade", *where)
    assert r.returncode == 0, r.stderr
    assert "revision 0002" in r.stdout
    r = cli("instructor", "add", "Prof@Example.edu", "--password-stdin", *where, stdin="too short\n")
    assert r.returncode == 1 and "at least 10 characters" in r.stderr
    r = cli("instructor", "add", "Prof@Example.edu", "--password-stdin", *where, stdin=PASSWORD + "\n")
    assert r.returncode == 0, r.stderr
    assert "database: " in r.stderr and "password" not in r.stderr.split("database: ")[1]  # no secret echoed
    r = cli("instructor", "add", "prof@example.edu", "--password-stdin", *where, stdin=PASSWORD + "\n")
    assert r.returncode == 1 and "already" in r.stderr
    r = cli("class", "create", "Robot <b>dynamics</b>", "--instructor", "nobody@example.edu", *where)
    assert r.returncode == 1 and "no instructor" in r.stderr
    r = cli("class", "create", "Robot <b>dynamics</b>", "--instructor", "PROF@example.edu", *where)
    assert r.returncode == 0, r.stderr
    code = r.stdout.strip().splitlines()[-1]
    assert len(code) == 8 and code.isalnum() and code.isupper()
    # the server on the same database knows the instructor (with that password) and the class
    settings = Settings(workers=0, database_url=database_url, data_dir=str(tmp_path))
    app = create_app(settings, service=service, lessons=lessons)
    with TestClient(app) as c:
        assert c.post("/api/instructor/login", json={"email": "prof@example.edu", "password": PASSWORD}).status_code == 200
        assert [(k["code"], k["title"]) for k in c.get("/api/instructor/classes").json()] == [(code, "Robot <b>dynamics</b>")]
        assert c.post("/api/class/join", json={"code": code, "name": "Ada"}).status_code == 200
        r = cli("class", "list", "--instructor", "prof@example.edu", *where)
        assert r.returncode == 0 and code in r.stdout and "1 students" in r.stdout
        # a new password from the CLI ends the instructor's sessions
        r = cli("instructor", "set-password", "prof@example.edu", "--password-stdin", *where, stdin="another long password\n")
        assert r.returncode == 0, r.stderr
        assert error(c.get("/api/instructor/classes")) == (401, "not_signed_in")
        assert c.post("/api/instructor/login", json={"email": "prof@example.edu", "password": "another long password"}).status_code == 200


def test_cli_flags_fall_back_to_the_environment(cli, tmp_path):
    r = cli("db", "upgrade", env={"LAGRANGELAB_DATA_DIR": str(tmp_path / "from-env")})
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "from-env" / SQLITE_FILE).exists()
    r = cli("instructor", "add", "a@example.edu", "--data-dir", str(tmp_path))
    assert r.returncode == 2 and "--password-stdin" in r.stderr


def test_an_instructor_added_in_code_can_sign_in(class_app):
    add_instructor(class_app, "x@example.edu")
    assert class_app.state.classes.accounts.authenticate("X@example.edu ", PASSWORD, "1.2.3.4").email == "x@example.edu"


@pytest.mark.slow
def test_db_copy_moves_a_class_from_sqlite_to_postgresql(cli, tmp_path, postgres, service, lessons):
    source_dir = tmp_path / "sqlite"
    r = cli("instructor", "add", "prof@example.edu", "--password-stdin", "--data-dir", str(source_dir), stdin=PASSWORD + "\n")
    assert r.returncode == 0, r.stderr
    code = cli("class", "create", "Moving", "--instructor", "prof@example.edu", "--data-dir", str(source_dir)).stdout.split()[-1]
    db = Database(database_url(Settings(data_dir=str(source_dir))))
    roster, progress = Roster(db), Progress(db)
    ada = roster.join(code, "Ada", None)[1]
    for answer in ("1", "2", "3"):
        progress.record(ada, "l01-pendulum-torque", answer, False, "different")
    db.dispose()

    url = postgres.new_database()
    r = cli("db", "copy", "--to", url, "--data-dir", str(source_dir))
    assert r.returncode == 0, r.stderr
    assert "1 instructors, 1 classes, 0 assignments, 0 class_instructors, 1 students, 3 attempts, 0 reveals copied" in r.stdout
    r = cli("db", "copy", "--to", url, "--data-dir", str(source_dir))
    assert r.returncode == 2 and "empty database" in r.stderr  # never into one that has data
    app = create_app(Settings(workers=0, database_url=url, data_dir=str(tmp_path / "pg")), service=service, lessons=lessons)
    with TestClient(app) as c:
        assert c.post("/api/instructor/login", json={"email": "prof@example.edu", "password": PASSWORD}).status_code == 200
        grid = c.get(f"/api/instructor/classes/{code}").json()
        assert [(s["name"], s["attempts"]) for s in grid["students"]] == [("Ada", 3)]
        bob = client(app)
        assert bob.post("/api/class/join", json={"code": code, "name": "Bob"}).status_code == 200
        assert bob.post("/api/check", json={"exercise": "l01-pendulum-torque", "answer": "4"}).json()["recorded"]  # new ids
        assert c.post("/api/instructor/classes", json={"title": "After the move"}).status_code == 201
