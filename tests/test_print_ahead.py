"""A derivation's steps printed in forks of the deriving worker give the same answer, byte for byte.

``derive_job`` (what a worker runs for a cold ``POST /api/derive``) prints the completed steps
in a fork while it derives the next ones (:mod:`lagrangelab.app.print_ahead`) and takes their
texts back. Here a fork is made after every step (no CPU threshold), and the answer is compared
with the derivation printed in one go in this process (``derivation_text``), the steps'
``seconds`` blanked: they are timings. A fork that fails leaves its steps to the worker; a step
made again (a ring's derivation retried on trees) is not taken from a fork that printed another.
"""

from __future__ import annotations

import json
import pickle
import re

import pytest

from lagrangelab.app import print_ahead
from lagrangelab.app.print_ahead import PrintAhead
from lagrangelab.app.workers import derive_job
from lagrangelab.core.model.builtin import builtin_data, planar_arm
from lagrangelab.core.model.model import load_model
from lagrangelab.core.output.forms import Printers
from lagrangelab.core.output.printed_steps import step_text
from lagrangelab.core.output.serialize import derivation_text
from lagrangelab.core.symbolic.derivation import derive_equations
from lagrangelab.core.symbolic.records import Equation, Step

pytestmark = pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="no os.fork here")


class _Worker:
    """What derive_job needs of a WorkerContext: the messages it sends are kept."""

    def __init__(self) -> None:
        self.sent: list[tuple[str, object]] = []

    def keep(self, key: str, display: object) -> None:
        self.display = display

    def __call__(self, kind: str, data: object) -> None:
        self.sent.append((kind, data))


def _timeless(text: bytes) -> bytes:
    return re.sub(rb'"seconds":[-0-9.e]+', b'"seconds":0', text)


def _fork_after_every_step(monkeypatch: pytest.MonkeyPatch) -> list[PrintAhead]:
    """Every PrintAhead made from now on forks after every step (no CPU threshold; each step
    waits for the running fork, however loaded the machine is); the list of them, as made."""
    made: list[PrintAhead] = []
    init, collect = PrintAhead.__init__, PrintAhead._collect

    def counted(self: PrintAhead, *args: object, **kwargs: object) -> None:
        init(self, *args, **kwargs)
        made.append(self)

    def waited(self: PrintAhead, block: bool) -> bool:
        return collect(self, True)

    monkeypatch.setattr(print_ahead, "MIN_STEP_SECONDS", 0.0)
    monkeypatch.setattr(print_ahead, "core_free", lambda: True)  # (however busy the machine is)
    monkeypatch.setattr(PrintAhead, "__init__", counted)
    monkeypatch.setattr(PrintAhead, "_collect", waited)
    return made


def _answer(data: dict, monkeypatch: pytest.MonkeyPatch) -> tuple[bytes, bytes, int]:
    forks = _fork_after_every_step(monkeypatch)
    text, _, _ = derive_job(_Worker(), "key", pickle.dumps(load_model(data)), ())
    reference = derivation_text(derive_equations(load_model(data)))
    return text, reference, sum(a.forks for a in forks)


@pytest.mark.parametrize("name", ["planar_3", "cart_pole", "elbow_arm", "mobile_robot"])
def test_an_answer_printed_in_forks_is_the_answer_printed_here(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    data = planar_arm(3) if name == "planar_3" else builtin_data(name)
    text, reference, forks = _answer(data, monkeypatch)
    assert forks >= 2
    assert _timeless(text) == _timeless(reference)
    assert json.loads(text)["model"] == json.loads(reference)["model"]


def test_a_fork_that_fails_leaves_its_steps_to_the_worker(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*_: object) -> None:
        raise RuntimeError("the fork could not print")

    monkeypatch.setattr(print_ahead, "print_steps", broken)
    text, reference, forks = _answer(planar_arm(2), monkeypatch)
    assert forks >= 2
    assert _timeless(text) == _timeless(reference)


def test_no_fork_is_made_while_every_core_is_busy(monkeypatch: pytest.MonkeyPatch) -> None:
    """A fork that would share the worker's core is not made: the worker prints every step
    itself, the same answer."""
    made = _fork_after_every_step(monkeypatch)
    monkeypatch.setattr(print_ahead, "core_free", lambda: False)
    text, _, _ = derive_job(_Worker(), "key", pickle.dumps(load_model(planar_arm(3))), ())
    assert made and sum(a.forks for a in made) == 0
    assert _timeless(text) == _timeless(derivation_text(derive_equations(load_model(planar_arm(3)))))


def test_a_core_is_free_when_fewer_tasks_run_than_cores(tmp_path: object, monkeypatch: pytest.MonkeyPatch) -> None:
    """``/proc/loadavg``'s fourth field, the tasks running now (this one among them), against
    the cores this process may use; where it cannot be read, a core is taken to be free."""
    import builtins
    import io
    import os

    if not hasattr(os, "sched_getaffinity"):
        pytest.skip("no sched_getaffinity here")
    cores = len(os.sched_getaffinity(0))
    real_open = builtins.open

    def loadavg(running: int | None) -> None:
        def fake(path: object, *args: object, **kwargs: object) -> object:
            if path != "/proc/loadavg":
                return real_open(path, *args, **kwargs)  # type: ignore[call-overload]
            if running is None:
                raise FileNotFoundError(path)
            return io.BytesIO(f"0.50 0.40 0.30 {running}/300 4242\n".encode())
        monkeypatch.setattr(builtins, "open", fake)

    loadavg(cores - 1)
    assert print_ahead.core_free()
    loadavg(cores)
    assert not print_ahead.core_free()
    loadavg(None)
    assert print_ahead.core_free()


def test_a_step_made_again_is_not_taken_from_the_fork(monkeypatch: pytest.MonkeyPatch) -> None:
    import sympy as sp

    monkeypatch.setattr(print_ahead, "core_free", lambda: True)

    x = sp.Symbol("x")
    first = Step("kinematics", "Kinematics", "", [Equation.named("r", sp.sin(x))])
    again = Step("kinematics", "Kinematics", "", [Equation.named("r", sp.cos(x))])
    ahead = PrintAhead(Printers({}), min_step_seconds=0.0)
    ahead.add(first)
    assert ahead.forks == 1
    assert ahead.finish([again]) == {}
    assert set(ahead.finish([first])) == {"kinematics"}



def test_a_streamed_derivation_sends_each_step_printed_ahead_in_order(monkeypatch: pytest.MonkeyPatch) -> None:
    """``?stream=true``: each step's event carries the text a fork printed, in the derivation's
    order, the first one printed at once (before any fork); the answer is the same."""
    made = _fork_after_every_step(monkeypatch)

    class Recorder(_Worker):
        forks_at_first = -1

        def __call__(self, kind: str, data: object) -> None:
            if not self.sent:
                self.forks_at_first = made[0].forks
            super().__call__(kind, data)

    worker = Recorder()
    text, _, _ = derive_job(worker, "key", pickle.dumps(load_model(planar_arm(3))), ("step_json",))
    d = derive_equations(load_model(planar_arm(3)))
    printers = Printers.for_model(d.model)
    assert [kind for kind, _ in worker.sent] == ["step_text"] * len(d.steps)
    assert [_timeless(t) for _, t in worker.sent] == [_timeless(step_text(s, printers)) for s in d.steps]  # type: ignore[arg-type]
    assert worker.forks_at_first == 0 and made[0].forks >= 2
    assert _timeless(text) == _timeless(derivation_text(d))


def _deferred_paths(node: object) -> list[str]:
    if isinstance(node, dict):
        own = [node["deferred"]] if isinstance(node.get("deferred"), str) else []
        return own + [p for v in node.values() for p in _deferred_paths(v)]
    if isinstance(node, list):
        return [p for v in node for p in _deferred_paths(v)]
    return []


def test_an_outline_printed_in_forks_is_the_outline_printed_here(monkeypatch: pytest.MonkeyPatch) -> None:
    """``"detail": "outline"``: the same outline, and a part of a step a fork printed is the same
    part (its maker made again where the derivation is, when it is asked for)."""
    from lagrangelab.core.output.outline import Display

    monkeypatch.setattr(print_ahead, "MIN_STEP_SECONDS", 0.0)
    monkeypatch.setattr(print_ahead, "core_free", lambda: True)
    worker = _Worker()
    text, _, _ = derive_job(worker, "key", pickle.dumps(load_model(planar_arm(4))), (), "outline")
    reference = Display.of(derive_equations(load_model(planar_arm(4))))
    assert _timeless(text) == _timeless(reference.text("outline"))
    outline = json.loads(text)
    in_steps = [p for s in outline["steps"] for p in _deferred_paths(s)]
    elsewhere = [p for k, v in outline.items() if k != "steps" for p in _deferred_paths(v)]
    assert in_steps and elsewhere
    for path in (in_steps[0], in_steps[-1], elsewhere[0]):
        assert worker.display.part(path) == reference.part(path)  # type: ignore[attr-defined]


def test_the_worker_and_the_last_fork_share_its_steps(tmp_path: object, monkeypatch: pytest.MonkeyPatch) -> None:
    """At the end the worker prints the last fork's steps from the last back while the fork
    prints them from the first on, each step claimed once; the texts are the same as printed
    here. (The fork waits until the worker has claimed one, the worker until the fork has:
    both print some, however loaded the machine is.)"""
    import time
    from pathlib import Path

    stole, forked = Path(str(tmp_path)) / "stole", Path(str(tmp_path)) / "forked"

    def wait_for(path: Path) -> None:
        deadline = time.monotonic() + 120
        while not path.exists() and time.monotonic() < deadline:
            time.sleep(0.01)

    real_print_steps, real_step_text = print_ahead.print_steps, print_ahead.step_text

    def fork_prints(steps: list, printers: Printers, take: object) -> object:  # (runs in the fork)
        wait_for(stole)

        def took(i: int) -> bool:
            ok = take(i)  # type: ignore[operator]
            if i == 0 and ok:
                forked.touch()
            return ok

        return real_print_steps(steps, printers, took)

    here: list[str] = []

    def worker_prints(step: Step, printers: Printers) -> bytes:
        here.append(step.id)
        if len(here) == 1:
            stole.touch()
            wait_for(forked)
        return real_step_text(step, printers)

    d = derive_equations(load_model(planar_arm(3)))
    printers = Printers.for_model(d.model)
    ahead = PrintAhead(printers, min_step_seconds=float("inf"))
    for step in d.steps:
        ahead.add(step)
    monkeypatch.setattr(print_ahead, "print_steps", fork_prints)
    monkeypatch.setattr(print_ahead, "step_text", worker_prints)
    ahead._start(ahead._waiting)  # (one fork holds every step, as the last one often does)
    ahead._waiting = []
    texts = ahead.finish(d.steps)
    assert forked.exists() and 1 <= len(here) <= len(d.steps) - 1
    assert [i for i, s in enumerate(d.steps) if s.id in here] == list(range(len(d.steps) - len(here), len(d.steps)))
    reference = Printers.for_model(d.model)
    assert {k: _timeless(v) for k, v in texts.items()} == {s.id: _timeless(step_text(s, reference)) for s in d.steps}


def test_the_answer_takes_what_forks_printed_without_making_display_forms(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every step printed in a fork (a spatial arm, whose display forms are held unmade): the answer's top level (the equations, C, the Christoffel
    symbols: the same display forms the steps show) takes the forks' texts, and the worker makes
    none of its display forms, which only the forks made to print them."""
    from lagrangelab.core.output.printed_steps import held_values
    from lagrangelab.core.symbolic.shown import Shown, ShownMatrix

    _fork_after_every_step(monkeypatch)
    worker = _Worker()
    text, _, _ = derive_job(worker, "key", pickle.dumps(load_model(builtin_data("six_axis_arm"))), ())
    d = worker.display.derivation  # type: ignore[attr-defined]
    forms = [v for v in held_values(d.steps) if isinstance(v, Shown)]
    matrices = [v for v in held_values(d.steps) if isinstance(v, ShownMatrix)]
    assert len(forms) >= 10 and matrices
    assert not any(f.made for f in forms)
    assert _timeless(text) == _timeless(derivation_text(derive_equations(load_model(builtin_data("six_axis_arm")))))


def test_a_step_computed_before_those_shown_ahead_of_it_is_ready_then() -> None:
    """The derivation computes K, M, the Christoffel symbols, C and g before D'Alembert's step
    (whose check uses M and C) but shows them after it: each is handed to ``on_ready`` when it
    is computed, before D'Alembert's step is shown, and is the object ``on_step`` gets later."""
    events: list[tuple[str, str, int]] = []
    d = derive_equations(load_model(planar_arm(3)), on_step=lambda s: events.append(("step", s.id, id(s))),
                         on_ready=lambda s: events.append(("ready", s.id, id(s))))
    ready = [(i, sid, oid) for i, (kind, sid, oid) in enumerate(events) if kind == "ready"]
    shown_at = {sid: (i, oid) for i, (kind, sid, oid) in enumerate(events) if kind == "step"}
    assert [sid for _, sid, _ in ready] == ["kinetic_energy", "mass_matrix", "christoffel", "coriolis", "gravity"]
    assert all(i < shown_at["dalembert"][0] and shown_at[sid][1] == oid for i, sid, oid in ready)
    assert [s.id for s in d.steps] == [sid for kind, sid, _ in events if kind == "step"]


def test_steps_ready_early_are_printed_while_dalembert_is_derived(monkeypatch: pytest.MonkeyPatch) -> None:
    """In a worker, the steps ready before D'Alembert's are printed in forks while it is derived
    (here each fork waited for): by the time it is shown they are printed, once each."""
    made = _fork_after_every_step(monkeypatch)
    printed_by_then: list[set[str]] = []
    add = PrintAhead.add

    def recorded(self: PrintAhead, step: Step) -> None:
        if step.id == "dalembert":
            printed_by_then.append(set(self.printed))
        add(self, step)

    monkeypatch.setattr(PrintAhead, "add", recorded)
    text, _, _ = derive_job(_Worker(), "key", pickle.dumps(load_model(planar_arm(3))), ())
    assert printed_by_then and {"kinetic_energy", "mass_matrix", "coriolis"} <= printed_by_then[0]
    assert len(made[0]._queued) == len({id(s) for s in made[0]._queued}) == len(json.loads(text)["steps"])
    assert _timeless(text) == _timeless(derivation_text(derive_equations(load_model(planar_arm(3)))))


def test_a_step_ready_from_a_derivation_given_up_is_not_printed() -> None:
    """A step ready before the ring's derivation was given up (derived again on trees) is
    neither printed at the end nor taken for the step of its id derived again."""
    import sympy as sp

    x = sp.Symbol("x")
    first = Step("mass_matrix", "Mass matrix", "", [Equation.named("M", sp.sin(x))])
    again = Step("mass_matrix", "Mass matrix", "", [Equation.named("M", sp.cos(x))])
    ahead = PrintAhead(Printers({}), min_step_seconds=float("inf"))
    ahead.ready(first)
    assert ahead.finish([]) == {} and "mass_matrix" not in ahead.printed
    ahead = PrintAhead(Printers({}), min_step_seconds=float("inf"))
    ahead.ready(first)
    ahead.ready(again)
    ahead.add(again)
    assert ahead.finish([again]) == {"mass_matrix": step_text(again, Printers({}))}
