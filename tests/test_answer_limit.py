"""The server's limit on the size of a full answer (``--max-answer-mb``, issue 23).

A full answer estimated past the limit is refused with 422 ``too_large`` at once (the
derivation done, nothing printed), naming the estimated size, the limit and ``"detail":
"outline"``; the outline of the same model then answers from the cached derivation (no
second derivation); a stream gets the refusal as its ``error`` event; the CLI is not limited.
The limit is lowered on small models so that they exceed it. The estimate itself is checked
against the printed answers' real sizes.
"""

from __future__ import annotations

import json
import re
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient

from lagrangelab.api.app import create_app
from lagrangelab.app import config
from lagrangelab.app.composition import build_service
from lagrangelab.app.config import Settings
from lagrangelab.cli import main as cli_main
from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.builtin import builtin_data, planar_arm
from lagrangelab.core.model.model import load_model
from lagrangelab.core.output.answer_size import AnswerLimit, AnswerSize
from lagrangelab.core.output.printed_steps import held_values
from lagrangelab.core.output.serialize import derivation_text
from lagrangelab.core.symbolic.derivation import derive_equations
from lagrangelab.core.symbolic.shown import Shown
from live_server import serve

#: a limit (MB) that the planar three- and four-link arms' full answers (188 kB, 557 kB) are past
#: and their outlines (the three-link arm's is its full answer) are not refused by
LOW_MB = 0.1


def _posted(n: int, name: str) -> dict[str, Any]:
    """A planar n-link arm posted as a custom model (its own cache key: ``name``)."""
    return planar_arm(n) | {"name": name}


@pytest.mark.parametrize("data", [planar_arm(2), planar_arm(4), builtin_data("double_pendulum"), builtin_data("elbow_arm")],
                         ids=["planar2", "planar4", "double_pendulum", "elbow_arm"])
def test_the_estimate_is_close_to_the_printed_answer(data: dict[str, Any]) -> None:
    d = derive_equations(load_model(data))
    real = len(derivation_text(d))
    estimate = AnswerSize(d.model).answer_bytes(d)
    assert 0.95 * real <= estimate <= 1.15 * real, (estimate, real)


def test_the_limit_is_a_setting_with_its_flag_and_variable(monkeypatch: pytest.MonkeyPatch) -> None:
    assert Settings().max_answer_bytes() == 256_000_000
    assert Settings.from_env({"LAGRANGELAB_MAX_ANSWER_MB": "0.5"}).max_answer_bytes() == 500_000
    assert Settings.from_env({"LAGRANGELAB_MAX_ANSWER_MB": "0"}).max_answer_bytes() is None
    with pytest.raises(ValueError, match="max answer"):
        Settings(max_answer_mb=-1).validated()
    assert build_service(Settings(max_answer_mb=2)).max_answer_bytes == 2_000_000
    seen: dict[str, Any] = {}
    import uvicorn

    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: seen.update(app=app))
    before = config.get_settings()
    assert cli_main(["serve", "--max-answer-mb", "3", "--no-warm-builtins"]) == 0
    assert seen["app"].state.settings.max_answer_mb == 3.0
    assert seen["app"].state.service.max_answer_bytes == 3_000_000
    assert config.get_settings() is before


def _refusal(body: dict[str, Any]) -> dict[str, Any]:
    detail = body["detail"]
    assert (detail["error"], detail["where"]) == ("too_large", "detail"), detail
    assert "over this server's limit of 100 kB" in detail["message"]
    assert '"detail": "outline"' in detail["message"]
    return detail


def test_without_a_pool_the_full_answer_is_refused_and_the_outline_answers() -> None:
    service = build_service(Settings(workers=0, max_answer_mb=LOW_MB))
    with TestClient(create_app(Settings(workers=0, max_answer_mb=LOW_MB), service=service)) as client:
        model = _posted(3, "answer_limit_in_process")
        r = client.post("/api/derive", json={"model": model})
        assert r.status_code == 422
        message = _refusal(r.json())["message"]
        assert re.search(r"about 19\d kB of JSON", message), message  # (188 kB printed; the estimate within 3 %)
        assert service.stats["derivations"] == 1 and service.stats["serialized"] == 0
        r = client.post("/api/derive", json={"model": model})  # refused again, at once
        assert r.status_code == 422 and service.stats["derivations"] == 1
        r = client.post("/api/derive", json={"model": model, "detail": "outline"})
        assert r.status_code == 200 and r.json()["coordinates"] == ["q1", "q2", "q3"]
        assert service.stats["derivations"] == 1 and service.stats["serialized"] == 0
        events = _events(client.post("/api/derive?stream=true", json={"model": _posted(3, "answer_limit_in_process_stream")}).text)
        kinds = [kind for kind, _ in events]
        assert kinds[-1] == "error" and "done" not in kinds and 1 <= kinds.count("step") < 18
        _refusal(events[-1][1])
        assert service.stats["derivations"] == 2 and service.stats["serialized"] == 0
        small = {"name": "answer_limit_small", "coordinates": ["x"], "parameters": {"m": 1.0},
                 "bodies": [{"mass": "m", "com": ["x", "0", "0"]}]}
        assert client.post("/api/derive", json={"model": small}).status_code == 200  # within the limit


def _events(text: str) -> list[tuple[str, Any]]:
    out = []
    for block in text.split("\n\n"):
        lines = [ln for ln in block.split("\n") if ln and not ln.startswith(":")]
        if lines:
            out.append((lines[0].removeprefix("event: "), json.loads(lines[1].removeprefix("data: "))))
    return out


def test_over_http_with_workers_the_refusal_the_outline_and_the_stream() -> None:
    settings = Settings(workers=1, max_answer_mb=LOW_MB, log_requests=False)
    app = create_app(settings)
    service = app.state.service
    with serve(app) as port, httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=120) as http:
        model = _posted(4, "answer_limit_pool")
        r = http.post("/api/derive", json={"model": model})
        assert r.status_code == 422
        _refusal(r.json())
        assert service.stats["derivations"] == 1 and service.stats["serialized"] == 0
        r = http.post("/api/derive", json={"model": model, "detail": "outline"})
        assert r.status_code == 200 and len(r.json()["steps"]) == 18
        assert service.stats["derivations"] == 1 and service.stats["outlined"] == 1
        # the stream of the same model (derived): its error event, no step, no done
        events = _events(http.post("/api/derive?stream=true", json={"model": model}).text)
        assert [kind for kind, _ in events] == ["error"]
        _refusal(events[0][1])
        # a cold stream: the steps the limit allows, then the refusal as its error event
        events = _events(http.post("/api/derive?stream=true", json={"model": _posted(4, "answer_limit_stream")}).text)
        kinds = [kind for kind, _ in events]
        assert kinds[-1] == "error" and "done" not in kinds and set(kinds[:-1]) <= {"step"}
        _refusal(events[-1][1])
        assert service.stats["derivations"] == 2 and service.stats["serialized"] == 0
        # the outline, and a model within the limit, in full
        assert http.post("/api/derive", json={"model": _posted(4, "answer_limit_stream"), "detail": "outline"}).status_code == 200
        r = http.post("/api/derive", json={"model": _posted(2, "answer_limit_within")})
        assert r.status_code == 200 and r.json()["coordinates"] == ["q1", "q2"]
        assert service.stats["derivations"] == 3 and service.stats["serialized"] == 1


def test_the_cli_is_not_limited(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("LAGRANGELAB_MAX_ANSWER_MB", "0.001")
    config.get_settings.cache_clear()
    try:
        assert cli_main(["derive", "double_pendulum", "--json"]) == 0
    finally:
        config.get_settings.cache_clear()
    assert json.loads(capsys.readouterr().out)["model"] == "double_pendulum"


def test_a_service_without_a_limit_prints_everything() -> None:
    service = build_service(Settings(max_answer_mb=0))
    assert service.max_answer_bytes is None
    assert json.loads(service.derive_json_bytes(_posted(3, "answer_limit_none")))["coordinates"] == ["q1", "q2", "q3"]
    service.max_answer_bytes = 100_000  # (lowered now: the cached answer was printed within no limit)
    with pytest.raises(ModelError) as err:
        service.derive_json_bytes(_posted(3, "answer_limit_none_2"))
    assert err.value.code == "too_large"


def test_printing_ahead_stops_at_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """Past the limit the worker stops printing steps: the printer still printing for it is
    killed and reaped, and no step added afterwards is printed or sent. (The printer here never
    finishes a batch, so that it is busy when the limit is met.)"""
    import os
    import time

    from lagrangelab.app import print_ahead, step_printer
    from lagrangelab.app.print_ahead import PrintAhead
    from lagrangelab.app.step_printer import StepPrinter
    from lagrangelab.core.output.serialize import Printers

    monkeypatch.setattr(print_ahead, "core_free", lambda mine=False: True)  # (however busy the machine is)
    monkeypatch.setattr(step_printer, "print_steps", lambda *_: time.sleep(3600))  # (in the printer, forked below)
    printer = StepPrinter()
    try:
        model = load_model(planar_arm(3))
        printed: list[bytes] = []
        ahead = PrintAhead(Printers.for_model(model), printer, min_step_seconds=0.0, on_printed=printed.append)
        d = derive_equations(model, on_step=ahead.add)
        batches, pid = ahead.batches, printer.pid
        assert batches >= 1 and pid is not None
        ahead.stop()
        assert printer.pid is None
        with pytest.raises(ChildProcessError):  # (reaped: no such child any more)
            os.waitpid(pid, os.WNOHANG)
        sent = len(printed)
        ahead.add(d.steps[-1])
        assert (ahead.batches, len(printed)) == (batches, sent)
    finally:
        printer.kill()


def test_the_estimate_prints_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    """The estimate writes the answer's skeleton with printers that print nothing: no LaTeX or
    sympy text is made (a printing path that bypassed them would print the whole answer)."""
    from lagrangelab.core.output import memo_printers

    d = derive_equations(load_model(planar_arm(3)))

    def refuse(*args: Any, **kwargs: Any) -> str:
        raise AssertionError("the estimate printed an expression")

    monkeypatch.setattr(memo_printers.MemoLatex, "doprint", refuse)
    monkeypatch.setattr(memo_printers.MemoStr, "doprint", refuse)
    assert AnswerSize(d.model).answer_bytes(d) > 100_000


def test_a_small_answer_is_not_estimated_past_dalembert(monkeypatch: pytest.MonkeyPatch) -> None:
    """Under the default limit a planar arm's answer is found far below it at D'Alembert's step:
    neither the later steps nor the whole answer are estimated (the estimate costs 10-15 % of a
    small derivation); with a limit its steps up to there could reach, everything is estimated."""
    from lagrangelab.core.output import answer_size
    from lagrangelab.core.output.answer_size import GATE_FACTOR, GATE_STEP, AnswerLimit

    d = derive_equations(load_model(planar_arm(3)))
    estimated: list[str] = []
    original = answer_size.AnswerSize.step_bytes
    monkeypatch.setattr(answer_size.AnswerSize, "step_bytes",
                        lambda self, step: estimated.append(step.id) or original(self, step))
    monkeypatch.setattr(answer_size.AnswerSize, "answer_bytes", lambda self, d: pytest.fail("estimated the whole answer"))
    limit = AnswerLimit(d.model, 256 * 10**6)
    assert all(limit.step(s) for s in d.steps) and limit.check(d) is None
    assert estimated == [s.id for s in d.steps][: [s.id for s in d.steps].index(GATE_STEP) + 1]
    # a derivation made before (the full answer asked after an outline): the same gate
    estimated.clear()
    assert AnswerLimit(d.model, 256 * 10**6).check(d) is None and estimated[-1] == GATE_STEP
    # a limit the steps up to D'Alembert's, times the factor, are over: estimated to the end
    steps_so_far = sum(original(answer_size.AnswerSize(d.model), s) for s in d.steps[: len(estimated)])
    monkeypatch.undo()
    tight = AnswerLimit(d.model, steps_so_far * GATE_FACTOR - 1)
    assert all(tight.step(s) for s in d.steps) and not tight.small
    assert tight.check(d) is None  # (the answer, 0.19 MB, is under it all the same)


def test_a_refused_answer_makes_no_display_form_and_its_estimate_is_close() -> None:
    """The six-axis arm computes in the polynomial ring with numeric parameters: its display forms
    are held unmade (``core/symbolic/shown.py``), and the estimate reads their lengths from
    their ring elements. Refused under a limit below its answer (4.7 MB), it has made none; the
    estimate is within a few % of the answer printed afterwards."""
    d = derive_equations(load_model(builtin_data("six_axis_arm")))
    forms = [v for v in held_values(d.steps) if isinstance(v, Shown)]
    assert len(forms) > 100 and not any(f.made for f in forms)
    limit = AnswerLimit(d.model, 1_000_000)
    for step in d.steps:
        if not limit.step(step):
            break
    refusal = limit.check(d)
    assert refusal is not None and refusal.estimated_bytes > 1_000_000
    assert not any(f.made for f in forms)
    real = len(derivation_text(d))
    assert 0.97 * real <= refusal.estimated_bytes <= 1.03 * real, (refusal.estimated_bytes, real)
