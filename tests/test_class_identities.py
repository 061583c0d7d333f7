"""The class services take identities, not cookies: ``api/deps.py`` resolves the cookies.

``StudentDep`` gives a :class:`~lagrangelab.classes.identity.Joined` (or None), ``InstructorDep``
an instructor id (or 401 ``not_signed_in``); the methods of ``ClassService`` and ``Teaching`` are
called here directly with those, no cookie anywhere, and answer as the endpoints do. The concept
check's rule (the right choice, the range of choices) is the service's, not the route's.
"""

from __future__ import annotations

import inspect

import pytest

from classroom import RIGHT, WRONG, error, joined, new_class, signed_in, with_cookie
from lagrangelab.api.cookies import INSTRUCTOR_COOKIE, STUDENT_COOKIE
from lagrangelab.classes.errors import ClassError
from lagrangelab.classes.identity import Joined
from lagrangelab.classes.service import ClassService
from lagrangelab.classes.teaching import Teaching
from lagrangelab.core.errors import ModelError

EXERCISE = "l01-pendulum-torque"
CONCEPT = "l03-independent"


def _public_methods(cls: type) -> list[tuple[str, inspect.Signature]]:
    return [(name, inspect.signature(fn)) for name, fn in inspect.getmembers(cls, inspect.isfunction)
            if not name.startswith("_")]


def test_no_service_method_takes_a_cookie():
    for cls in (ClassService, Teaching):
        for name, sig in _public_methods(cls):
            assert not any("cookie" in p for p in sig.parameters), f"{cls.__name__}.{name}{sig}"
    # the instructor's methods are Teaching's own, not reached through the students' service
    assert "__getattr__" not in vars(ClassService)


def test_a_joined_identity_answers_without_a_cookie(class_app):
    classes: ClassService = class_app.state.classes
    code = new_class(class_app)
    c = joined(class_app, code, "Ada")
    sid = c.get("/api/me").json()["student"]["id"]
    ada = classes.joined(sid)
    assert isinstance(ada, Joined) and ada.student.id == sid and ada.classroom.code == code
    wrong = classes.check(ada, WRONG[EXERCISE][0], EXERCISE)
    assert wrong["recorded"] is True and wrong["attempts"] == 1 and wrong["correct"] is False
    assert classes.check(ada, RIGHT[EXERCISE], EXERCISE)["solved"] is True
    # the same record the endpoint reads with the cookie
    assert c.get("/api/me").json()["progress"][EXERCISE]["attempts"] == 2
    assert classes.me(ada)["student"]["name"] == "Ada"
    assert classes.reveal(ada, "l03-pendulum-kinetic") is True
    # nobody joined: nothing is recorded, and /api/me's refusal
    assert classes.check(None, RIGHT[EXERCISE], EXERCISE)["recorded"] is False
    assert classes.reveal(None, "l03-pendulum-kinetic") is False
    with pytest.raises(ClassError) as err:
        classes.me(None)
    assert err.value.code == "not_joined"
    assert classes.joined(None) is None and classes.joined("nobody") is None


def test_a_removed_student_is_no_identity(class_app):
    classes: ClassService = class_app.state.classes
    code = new_class(class_app)
    c = joined(class_app, code, "Ada")
    sid = c.get("/api/me").json()["student"]["id"]
    assert signed_in(class_app).request("DELETE", f"/api/instructor/classes/{code}/students/{sid}", json={}).status_code == 200
    assert classes.joined(sid) is None
    assert error(c.get("/api/me")) == (401, "not_joined")


def test_the_concept_check_rule_is_the_services(class_app):
    classes: ClassService = class_app.state.classes
    right = classes.exercises.lessons.library().concept(CONCEPT)[2]["correct"]
    answer = classes.answer_concept(None, CONCEPT, right)
    assert answer["correct"] is True and answer["explanation"] and "recorded" not in answer
    with pytest.raises(ModelError) as err:
        classes.answer_concept(None, CONCEPT, 99)
    assert err.value.code == "bad_shape" and err.value.where == "choice"
    code = new_class(class_app)
    c = joined(class_app, code, "Ada")
    ada = classes.joined(c.get("/api/me").json()["student"]["id"])
    recorded = classes.answer_concept(ada, CONCEPT, right)
    assert recorded["recorded"] is True and recorded["first_correct"] is True
    r = c.post("/api/concept-check", json={"id": CONCEPT, "choice": 99})
    assert error(r) == (422, "bad_shape") and r.json()["detail"]["where"] == "choice"


def test_teaching_takes_the_instructor_id(class_app):
    classes: ClassService = class_app.state.classes
    code = new_class(class_app)
    teacher = classes.accounts.find("prof@example.edu")
    rival = new_class(class_app, "rival@example.edu", "Rival's class")
    teaching = classes.teaching
    assert teaching.whoami(teacher.id) == {"instructor": {"email": "prof@example.edu"}}
    assert [c["code"] for c in teaching.classes(teacher.id)] == [code]
    assert teaching.grid(teacher.id, code)["class"]["code"] == code
    with pytest.raises(ClassError) as err:
        teaching.grid(teacher.id, rival)
    assert err.value.code == "unknown_class"
    with pytest.raises(ClassError) as err:
        teaching.whoami(10**6)  # a session whose account is gone
    assert err.value.code == "not_signed_in"


def test_signing_in_and_out_open_and_close_the_session(class_app):
    code = new_class(class_app)
    teacher = signed_in(class_app, login=True)
    cookie = teacher.cookies[INSTRUCTOR_COOKIE]
    assert teacher.get("/api/instructor/me").status_code == 200
    assert teacher.post("/api/instructor/logout", json={}).json() == {"signed_out": True}
    # the session itself is closed, not only the cookie cleared
    assert error(with_cookie(class_app, INSTRUCTOR_COOKIE, cookie).get("/api/instructor/me")) == (401, "not_signed_in")
    c = joined(class_app, code, "Ada")
    cookie = c.cookies[STUDENT_COOKIE]
    assert c.post("/api/class/leave", json={}).json() == {"left": True}
    assert error(with_cookie(class_app, STUDENT_COOKIE, cookie).get("/api/me")) == (401, "not_joined")


def test_a_request_without_a_class_cookie_opens_no_database_transaction(class_app):
    """Most requests come from visitors: who asks is known without the class database (the
    student dependency answers None on the event loop) and nothing they do reads or writes it."""
    db = class_app.state.classes.db
    visitor = with_cookie(class_app, "unrelated", "1")
    slug = visitor.get("/api/lessons").json()[0]["slug"]
    before = db.transactions
    for method, url, body in (
        ("GET", "/", None), ("GET", f"/lessons/{slug}", None),
        ("POST", "/api/derive", {"model": "pendulum"}),
        ("POST", "/api/evaluate", {"model": "pendulum", "q": [0.3], "qdot": [0.0]}),
        ("POST", "/api/check", {"model": "pendulum", "target": "kinetic_energy", "answer": "m*l**2*theta_dot**2/2"}),
        ("POST", "/api/check", {"exercise": EXERCISE, "answer": RIGHT[EXERCISE]}),
        ("GET", "/api/me", None),
    ):
        r = visitor.request(method, url, json=body)
        assert r.status_code in (200, 401), (url, r.text)
    assert db.transactions == before
    student = joined(class_app, new_class(class_app), "Ada")  # (the counter counts: a joined student's check is stored)
    counted = db.transactions
    assert student.post("/api/check", json={"exercise": EXERCISE, "answer": RIGHT[EXERCISE]}).json()["recorded"] is True
    assert db.transactions > counted
