"""Heavy work never blocks: the worker pool's limits, and the server staying responsive.

The pool is exercised directly (a time limit kills and replaces the worker; a memory limit
turns an allocation into ``too_large``; a job's own ModelError leaves the worker alive), then
through a real uvicorn server: while a 12-link arm is being derived as a custom model,
``/api/health`` and a cached derivation answer, and the 12-link request ends in a 422 ``timeout``.
Server-sent events stream steps from the worker as they complete.

No assertion reads a clock: each test checks what happened (which error, which worker, which
requests were answered while another was still pending). The pools' own limits are generous
hang guards, except where the limit is what a test is about; there the work on either side of it
is far from it: the 12-link arm's D'Alembert step alone takes half a minute on a quiet machine (a
minute loaded) against the server's 5 s, the two-link arm that must finish derives in 0.1 s.
"""

from __future__ import annotations

import json
import pickle
import threading
import time
from pathlib import Path

import httpx
import pytest

from lagrangelab.app import config
from lagrangelab.app.service import ModelService
from lagrangelab.app.workers import WorkerContext, WorkerPool, check_job, derive_job
from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.builtin import builtin_data, planar_arm
from lagrangelab.core.model.model import DEFAULT_MODEL_LIMITS, load_model, model_key
from lagrangelab.core.output.outline import Display
from lagrangelab.core.symbolic.derivation import STEP_IDS
from live_server import serve

# ---- jobs (module level: the worker imports them by name) ----------------------------------------


def sleep_job(send, seconds: float) -> str:
    send("note", "sleeping")
    time.sleep(seconds)
    return "woke"


def wait_for_file_job(send, path: str) -> str:
    """Tell the caller it runs, then hold the worker until ``path`` exists (at most 10 minutes)."""
    send("note", "started")
    for _ in range(60_000):
        if Path(path).exists():
            return "released"
        time.sleep(0.01)
    return "never released"


def allocate_job(send, megabytes: int) -> int:
    block = bytearray(megabytes * 1024 * 1024)
    return len(block)


def failing_job(send) -> None:
    raise ModelError("bad_shape", "This job always fails.", "model.x")


def crash_job(send) -> None:
    import os

    os._exit(7)


#: the pools' time limit when the limit is not under test: it only stops a hung job (a replacement
#: worker's start counts against it, and on a loaded machine that can take seconds)
HANG_GUARD_S = 300.0


@pytest.fixture(scope="module")
def pool():
    p = WorkerPool(size=1, timeout_s=HANG_GUARD_S, memory_mb=1024)
    p.start()
    yield p
    p.close()


def test_time_limit_kills_and_replaces_the_worker(pool):
    before = pool.pids
    with pytest.raises(ModelError) as err:
        pool.run(sleep_job, (120,), timeout_s=1.0)  # without the limit: "woke", two minutes later
    assert err.value.code == "timeout" and "longer than 1 s" in err.value.message
    assert pool.stats["timeouts"] == 1
    assert pool.pids != before and len(pool.pids) == 1
    assert pool.run(sleep_job, (0,)) == "woke"  # the replacement works


def test_memory_limit_is_too_large_and_the_worker_is_replaced(pool):
    before = pool.pids
    with pytest.raises(ModelError) as err:
        pool.run(allocate_job, (4000,))
    assert err.value.code == "too_large"
    assert pool.pids != before
    assert pool.run(allocate_job, (10,)) == 10 * 1024 * 1024


def test_job_errors_come_back_and_the_worker_stays(pool):
    before = pool.pids
    with pytest.raises(ModelError) as err:
        pool.run(failing_job)
    assert (err.value.code, err.value.where) == ("bad_shape", "model.x")
    assert pool.pids == before


def test_a_crashing_worker_is_replaced(pool):
    with pytest.raises(ModelError) as err:
        pool.run(crash_job)
    assert err.value.code == "too_large"
    assert pool.run(sleep_job, (0,)) == "woke"


def warm_state_job(worker) -> tuple[bool, int, bool]:
    import sys

    from lagrangelab.app.warmup import warmed_here

    return warmed_here(), len(worker.derivations), "lagrangelab.app.print_ahead" in sys.modules


def test_a_started_worker_warmed_up_in_its_own_process_and_kept_nothing_of_it(pool):
    """The warm-up (a derivation job) ran after the worker's fork, so its first job finds the
    job's code imported and its pages its own; nothing of the warm-up is kept."""
    assert pool.run(warm_state_job) == (True, 0, True)


def gc_state_job(send, allocate: int) -> tuple[bool, int]:
    import gc

    kept = [[] for _ in range(allocate)]  # (young objects alive when the job returns)
    return gc.isenabled(), gc.get_count()[0] - len(kept) + allocate


def test_a_job_runs_with_the_collector_paused_and_its_objects_are_collected_after_the_answer(pool):
    """The collection a job's objects call for comes after its answer is sent, not in the
    job's return or at the next job's start."""
    paused, young = pool.run(gc_state_job, (50_000,))
    assert not paused and young >= 50_000
    paused, young = pool.run(gc_state_job, (0,))
    assert not paused and young < 1_000  # (collected between the two jobs)


def test_progress_messages_arrive_before_the_result(pool):
    got: list[tuple[str, object]] = []
    model = load_model(builtin_data("pendulum"), DEFAULT_MODEL_LIMITS)  # the server validates it, once
    text, blob, work = pool.run(derive_job, (model_key(model.data), pickle.dumps(model), ("step_json",)),
                                on_message=lambda kind, data: got.append((kind, json.loads(data) if kind == "step_text" else data)))
    d, js = pickle.loads(blob), json.loads(text)
    assert {kind for kind, _ in got} == {"step_text"}  # (each step's JSON text, as printed)
    assert work == {"serialized": 1, "pickled": 1}
    assert [s["id"] for s in js["steps"]] == [data["id"] for _, data in got]  # streamed as sent
    assert [data["id"] for _, data in got] == [s.id for s in d.steps]
    assert {data["id"] for _, data in got} <= set(STEP_IDS)
    # independent check of the result: the pendulum's equation is m l² θ̈ + m g l sin θ
    import sympy as sp

    m, l, g, th, thdd = sp.symbols("m l g theta theta_ddot", real=True)
    assert sp.simplify(d.equations[0] - (m * l**2 * thdd + m * g * l * sp.sin(th))) == 0
    assert js["coordinates"] == ["theta"]


def test_a_full_queue_is_refused_at_once(tmp_path: Path):
    """With no room to wait, a second job is refused while the first still holds the only worker
    (it does not wait for the worker to free up)."""
    p = WorkerPool(size=1, timeout_s=HANG_GUARD_S, memory_mb=0, max_queued=0)
    release = tmp_path / "release"
    started = threading.Event()
    results: list[str] = []
    try:
        busy = threading.Thread(target=lambda: results.append(
            p.run(wait_for_file_job, (str(release),), on_message=lambda kind, data: started.set())))
        busy.start()
        assert started.wait(HANG_GUARD_S), "the first job never started"
        with pytest.raises(ModelError) as err:
            p.run(sleep_job, (0,))
        assert err.value.code == "timeout" and "busy" in err.value.message
        assert busy.is_alive() and results == []  # refused while the first job was still running
        assert p.stats["refused"] == 1
        release.touch()
        busy.join(HANG_GUARD_S)
        assert results == ["released"]
    finally:
        release.touch()
        p.close()


def test_a_worker_keeps_the_derivations_it_was_sent_for_checking(service: ModelService):
    """The check cache is the worker's own (built by its loop), not a module's: a new worker
    asks for the derivation again (KeyError), the same one answers from what it kept."""
    sent: list[tuple] = []

    class Pipe:
        send = staticmethod(sent.append)

    d = service.derive("pendulum")
    key, blob = model_key(d.model.data), pickle.dumps(d)
    target, right = "mass_matrix:1,1", "m*l**2"
    worker = WorkerContext(Pipe())
    with pytest.raises(KeyError):
        check_job(worker, key, None, target, right)
    assert check_job(worker, key, blob, target, right).correct
    assert check_job(worker, key, None, target, right).correct  # kept
    with pytest.raises(KeyError):
        check_job(WorkerContext(Pipe()), key, None, target, right)
    for i in range(40):
        worker.keep(f"other{i}", Display.of(d))
    assert len(worker.derivations) == 32 and key not in worker.derivations
    worker("note", 1)
    assert sent == [("msg", "note", 1)]


# ---- through a real server -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def live_app():
    from lagrangelab.api.app import create_app

    app = create_app(config.Settings(workers=2, derive_timeout_s=5.0, check_timeout_s=3.0, worker_memory_mb=2048,
                                     log_requests=False))  # its own service: these limits stay with it
    try:
        with serve(app) as port:
            app.state.test_url = f"http://127.0.0.1:{port}"
            yield app
    finally:
        assert app.state.service.pool is None  # the lifespan took the pool down


@pytest.fixture(scope="module")
def server(live_app) -> str:
    return live_app.state.test_url


def _wait_until(condition, what: str) -> None:
    """Poll ``condition`` (a hang guard of a minute, never a measurement)."""
    for _ in range(6000):
        if condition():
            return
        time.sleep(0.01)
    raise AssertionError(f"never happened: {what}")


def test_server_stays_responsive_while_a_twelve_link_arm_is_derived(live_app, server):
    """Health and a cached derivation are answered while the 12-link derivation is still pending
    (a blocked server would answer them only after it); the 12-link request ends in ``timeout``,
    and asked again it is refused without occupying a worker."""
    pool = live_app.state.service.pool
    with httpx.Client(base_url=server, timeout=60) as c:
        assert c.post("/api/derive", json={"model": "two_link_arm"}).status_code == 200  # now cached
        heavy = planar_arm(12)
        heavy["name"] = "student_twelve_link"
        result: dict = {}
        jobs_before = pool.stats["jobs"]

        def derive_heavy() -> None:
            with httpx.Client(base_url=server, timeout=120) as h:
                r = h.post("/api/derive", json={"model": heavy})
            result.update(status=r.status_code, body=r.json())

        worker = threading.Thread(target=derive_heavy)
        worker.start()
        _wait_until(lambda: pool.stats["jobs"] > jobs_before, "the 12-link derivation reached a worker")
        answered_while_pending = 0
        for _ in range(10):
            assert c.get("/api/health").status_code == 200
            assert c.post("/api/derive", json={"model": "two_link_arm"}).status_code == 200
            if not worker.is_alive():
                break
            answered_while_pending += 1
        assert answered_while_pending >= 3, "health and the cached derivation waited for the 12-link arm"
        assert pool.stats["jobs"] == jobs_before + 1  # the cached derivation needed no worker
        worker.join(120)
        assert result["status"] == 422 and result["body"]["detail"]["error"] == "timeout", result
        assert pool.stats["timeouts"] >= 1
        # asked again, the same model is refused at once instead of occupying a worker again
        again = c.post("/api/derive", json={"model": heavy})
        assert again.status_code == 422 and again.json()["detail"]["error"] == "timeout"
        assert pool.stats["jobs"] == jobs_before + 1


def _sse(text: str) -> list[tuple[str, dict]]:
    events = []
    for block in text.strip().split("\n\n"):
        lines = [ln for ln in block.splitlines() if not ln.startswith(":")]
        if not lines:
            continue
        name = lines[0].removeprefix("event: ")
        events.append((name, json.loads(lines[1].removeprefix("data: "))))
    return events


def test_stream_of_a_custom_model_reports_each_step_from_the_worker(server):
    model = builtin_data("two_link_arm")
    model["name"] = "streamed_arm"
    model["parameters"]["m2"] = 2.5  # new content: not cached
    chunks: list[str] = []
    with (httpx.Client(base_url=server, timeout=60) as c,
          c.stream("POST", "/api/derive", params={"stream": "true"}, json={"model": model}) as r):
        assert r.status_code == 200
        assert r.headers["content-type"].startswith("text/event-stream")
        for chunk in r.iter_text():
            chunks.append(chunk)
    events = _sse("".join(chunks))
    names = [n for n, _ in events]
    assert names[-1] == "done" and names.count("step") >= 15
    steps = [d for n, d in events if n == "step"]
    assert [s["index"] for s in steps] == list(range(1, len(steps) + 1))
    assert [s["id"] for s in steps] == [i for i in STEP_IDS if i in {s["id"] for s in steps}]
    done = events[-1][1]
    assert done["parameters"]["m2"] == 2.5 and len(done["steps"]) == len(steps)
    # each event is the step as the answer holds it (the worker's text, written in unparsed)
    assert [{k: v for k, v in s.items() if k not in ("index", "total")} for s in steps] == done["steps"]
    assert {s["total"] for s in steps} == {len(STEP_IDS)}
    # the JSON route now answers from the cache with the same derivation
    with httpx.Client(base_url=server, timeout=10) as c:
        assert c.post("/api/derive", json={"model": model}).json()["mass_matrix"] == done["mass_matrix"]


def test_stream_past_the_time_limit_ends_with_a_timeout_event(server):
    heavy = planar_arm(12)  # an 8-link arm (12 s loaded, with its JSON) came close to the 5 s limit
    heavy["name"] = "streamed_twelve_link"
    with httpx.Client(base_url=server, timeout=60) as c:
        r = c.post("/api/derive", params={"stream": "true"}, json={"model": heavy})
    events = _sse(r.text)
    assert events[0][0] == "step"  # the first steps did arrive before the limit
    assert events[-1][0] == "error" and events[-1][1]["detail"]["error"] == "timeout"


def test_invalid_model_is_a_4xx_before_the_stream_starts(server):
    with httpx.Client(base_url=server, timeout=10) as c:
        r = c.post("/api/derive", params={"stream": "true"}, json={"model": {"coordinates": ["q1"], "bodies": "x"}})
    assert r.status_code == 422 and r.json()["detail"]["where"] == "model.bodies"


def test_an_answer_that_would_expand_for_minutes_is_a_timeout(live_app, server):
    """``(q1 + ... + g)**64`` minus M11 expands to ~10^11 terms; in-process it never returned."""
    hostile = "(q1 + q2 + m1 + m2 + l1 + lc1 + lc2 + I1 + I2 + g)**64"
    with httpx.Client(base_url=server, timeout=60) as c:
        right = "I1 + I2 + lc1**2*m1 + m2*(l1**2 + 2*l1*lc2*cos(q2) + lc2**2)"
        ok = c.post("/api/check", json={"model": "two_link_arm", "target": "mass_matrix:1,1", "answer": right})
        assert ok.status_code == 200 and ok.json()["correct"] is True
        timeouts = live_app.state.service.pool.stats["timeouts"]
        r = c.post("/api/check", json={"model": "two_link_arm", "target": "mass_matrix:1,1", "answer": hostile})
        assert r.status_code == 422, r.text
        assert r.json()["detail"] == {"error": "timeout", "where": "answer", "message": r.json()["detail"]["message"]}
        assert live_app.state.service.pool.stats["timeouts"] == timeouts + 1  # the pool's limit cut it
        assert c.get("/api/health").status_code == 200
        wrong = c.post("/api/check", json={"model": "two_link_arm", "target": "mass_matrix:1,1", "answer": "-(" + right + ")"})
        assert wrong.status_code == 200 and wrong.json()["kind"] == "sign"


def test_a_builtin_is_derived_under_its_own_time_limit() -> None:
    """Built-ins (trusted files, the 6-DOF arm about a minute) get ``builtin_derive_timeout_s``;
    a posted model, even with a built-in's content renamed, the pool's ``derive_timeout_s``."""
    from lagrangelab.app.composition import build_service

    seen: list[float | None] = []

    class RecordingPool:
        def run(self, fn, args=(), *, timeout_s=None, on_message=None, key=None):
            seen.append(timeout_s)
            return fn(WorkerContext(None), *args)  # a worker's context, no pipe (nothing is streamed)

    svc = build_service(config.Settings(builtin_derive_timeout_s=123.0))
    svc.use_pool(RecordingPool())
    svc.derive("pendulum")
    svc.derive(builtin_data("pendulum") | {"name": "my_pendulum"})
    assert seen == [123.0, None]


def test_a_job_on_a_derivation_goes_to_the_worker_that_holds_it() -> None:
    """With two workers, every part and answer check of a derived model runs in the worker that
    derived it (never KeyError, so its derivation is never sent and unpickled again), while it is
    idle; a worker that does not hold it answers KeyError and then holds it once sent."""
    from lagrangelab.app.workers import display_job

    p = WorkerPool(size=2, timeout_s=HANG_GUARD_S, memory_mb=1024)
    try:
        p.start()
        model = load_model(builtin_data("pendulum"), DEFAULT_MODEL_LIMITS)
        key = model_key(model.data)
        _, blob, _ = p.run(derive_job, (key, pickle.dumps(model), ()), key=key)
        for _ in range(6):  # (without the key, the other worker is taken about every other time)
            text, _ = p.run(display_job, (key, None, "outline"), key=key)
            assert json.loads(text)["coordinates"] == ["theta"]
        # the holder busy in another thread: the idle one does not hold it, and says so
        started, done = threading.Event(), threading.Event()
        thread = threading.Thread(target=lambda: (p.run(sleep_job, (1,), key=key, on_message=lambda *_: started.set()),
                                                  done.set()))
        thread.start()
        try:
            assert started.wait(HANG_GUARD_S)  # (the holder is busy: its job has begun)
            with pytest.raises(ModelError) as err:
                p.run(display_job, (key, None, "outline"), key=key)
            assert getattr(err.value, "exception_name", "") == "KeyError"
        finally:
            thread.join()
        assert done.is_set()
        text, _ = p.run(display_job, (key, blob, "outline"), key=key)  # (sent: now both hold it)
        assert json.loads(text)["coordinates"] == ["theta"]
    finally:
        p.close()
