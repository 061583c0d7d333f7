"""``kill -9`` of the server while 20 students answer loses no attempt it acknowledged.

A real ``lagrangelab serve`` on SQLite in a temporary data dir; 20 clients join a class and
answer exercises as fast as they get answers, each answer unique. Once at least 150 answers came
back ``"recorded": true`` the server gets SIGKILL in the middle of the traffic; it is started
again on the same data dir, and every acknowledged answer must be in the database (and the
students can carry on with their resume keys).
"""

from __future__ import annotations

import threading

import httpx
import pytest
from sqlalchemy import select

from classroom import PASSWORD
from lagrangelab.classes.accounts import Accounts
from lagrangelab.classes.database import SQLITE_FILE, Database
from lagrangelab.classes.roster import Roster
from lagrangelab.classes.schema import Attempt
from server_process import ServerProcess

pytestmark = pytest.mark.slow

STUDENTS = 20
KILL_AFTER = 150
EXERCISES = ["l01-pendulum-torque", "l03-pendulum-kinetic", "l05-pendulum-dldq", "l06-pendulum-holding"]


def test_kill_9_loses_no_acknowledged_attempt(tmp_path):
    db = Database(f"sqlite:///{tmp_path / SQLITE_FILE}")
    db.ready()
    teacher = Accounts(db).add("prof@example.edu", PASSWORD)
    code = Roster(db).create_class(teacher.id, "Durability").code
    db.dispose()

    server = ServerProcess("--data-dir", str(tmp_path), log=tmp_path / "server.log").start()
    acknowledged: list[tuple[str, str]] = []  # (student id, answer)
    keys: dict[int, tuple[str, str]] = {}  # student number -> (id, resume key)
    lock = threading.Lock()
    enough = threading.Event()
    ready = threading.Barrier(STUDENTS + 1)

    def student(i: int) -> None:
        with httpx.Client(base_url=server.base, timeout=30) as c:
            joined = c.post("/api/class/join", json={"code": code, "name": f"student {i}"}).json()
            keys[i] = (joined["student"]["id"], joined["resume_key"])
            ready.wait()
            n = 0
            while True:
                answer = str(100_000 * (i + 1) + n)  # unique, parses, is wrong
                try:
                    r = c.post("/api/check", json={"exercise": EXERCISES[n % len(EXERCISES)], "answer": answer})
                except httpx.HTTPError:
                    return  # the server is gone
                if r.status_code == 200 and r.json()["recorded"] is True:
                    with lock:
                        acknowledged.append((joined["student"]["id"], answer))
                        if len(acknowledged) >= KILL_AFTER:
                            enough.set()
                n += 1

    try:
        threads = [threading.Thread(target=student, args=(i,), daemon=True) for i in range(STUDENTS)]
        for t in threads:
            t.start()
        ready.wait(timeout=60)
        assert enough.wait(timeout=120), f"only {len(acknowledged)} answers recorded"
        server.kill()  # mid-traffic: requests are in flight in every thread
        for t in threads:
            t.join(timeout=60)
        assert not any(t.is_alive() for t in threads)
        with lock:
            seen = list(acknowledged)
        assert len(seen) >= KILL_AFTER

        again = ServerProcess("--data-dir", str(tmp_path), log=tmp_path / "server.log").start()
        try:
            db = Database(f"sqlite:///{tmp_path / SQLITE_FILE}")
            with db.read() as s:
                stored = {tuple(row) for row in s.execute(select(Attempt.student_id, Attempt.answer))}
            db.dispose()
            lost = [a for a in seen if a not in stored]
            assert lost == [], f"{len(lost)} of {len(seen)} acknowledged attempts are missing"
            # the restarted server serves the same class: a student resumes and sees their attempts
            sid, key = keys[0]
            with httpx.Client(base_url=again.base, timeout=30) as c:
                r = c.post("/api/class/join", json={"code": code, "name": "student 0", "resume_key": key})
                assert r.status_code == 200 and r.json()["student"]["id"] == sid
                attempts = sum(e["attempts"] for e in c.get("/api/me").json()["progress"].values())
                assert attempts >= sum(1 for who, _ in seen if who == sid)
        finally:
            again.stop()
    finally:
        server.kill()

