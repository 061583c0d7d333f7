"""A derivation's steps printed by the worker's printer process give the same answer, byte for byte.

``derive_job`` (what a worker runs for a cold ``POST /api/derive``) sends the completed steps to
its printer process (:mod:`lagrangelab.app.step_printer`, forked here from the test process)
while it derives the next ones (:mod:`lagrangelab.app.print_ahead`) and takes their texts back.
Here a batch is sent after every step (no CPU threshold) and waited for, and the answer is
compared with the derivation printed in one go in this process (``derivation_text``), the
steps' ``seconds`` blanked: they are timings. A printer that fails or dies leaves its steps to
the worker; a step made again (a ring's derivation retried on trees) is not taken from a batch
that printed another.
"""

from __future__ import annotations

import json
import pickle
import re

import pytest

from lagrangelab.app import print_ahead, step_printer
from lagrangelab.app.print_ahead import PrintAhead
from lagrangelab.app.step_printer import StepPrinter
from lagrangelab.app.workers import derive_job
from lagrangelab.core.model.builtin import builtin_data, planar_arm
from lagrangelab.core.model.model import load_model
from lagrangelab.core.output.forms import Printers
from lagrangelab.core.output.printed_steps import step_text
from lagrangelab.core.output.serialize import derivation_text
from lagrangelab.core.symbolic.derivation import derive_equations
from lagrangelab.core.symbolic.records import Equation, Step

pytestmark = pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="no os.fork here")


@pytest.fixture
def printer() -> object:
    """A step printer of this test's own (forked at its first job, after the test's patches)."""
    out = StepPrinter()
    yield out
    out.kill()


class _Worker:
    """What derive_job needs of a WorkerContext: the messages it sends are kept."""

    def __init__(self, printer: StepPrinter | None = None) -> None:
        self.sent: list[tuple[str, object]] = []
        self.printer = printer

    def keep(self, key: str, display: object) -> None:
        self.display = display

    def __call__(self, kind: str, data: object) -> None:
        self.sent.append((kind, data))


def _timeless(text: bytes) -> bytes:
    return re.sub(rb'"seconds":[-0-9.e]+', b'"seconds":0', text)


def _print_after_every_step(monkeypatch: pytest.MonkeyPatch) -> list[PrintAhead]:
    """Every PrintAhead made from now on sends a batch after every step (no CPU threshold,
    however busy the machine is) and waits for the printer's answer; the list of them, as made."""
    made: list[PrintAhead] = []
    init, pays = PrintAhead.__init__, PrintAhead._print_ahead_when_it_pays

    def counted(self: PrintAhead, *args: object, **kwargs: object) -> None:
        init(self, *args, **kwargs)
        made.append(self)

    def waited(self: PrintAhead) -> None:
        pays(self)
        if self._job is not None:
            self._take(self._job.answers(block=True), None)

    monkeypatch.setattr(print_ahead, "MIN_STEP_SECONDS", 0.0)
    monkeypatch.setattr(print_ahead, "core_free", lambda mine=False: True)  # (however busy the machine is)
    monkeypatch.setattr(PrintAhead, "__init__", counted)
    monkeypatch.setattr(PrintAhead, "_print_ahead_when_it_pays", waited)
    return made


def _answer(data: dict, monkeypatch: pytest.MonkeyPatch, printer: StepPrinter) -> tuple[bytes, bytes, int]:
    made = _print_after_every_step(monkeypatch)
    text, _, _ = derive_job(_Worker(printer), "key", pickle.dumps(load_model(data)), ())
    reference = derivation_text(derive_equations(load_model(data)))
    return text, reference, sum(a.batches for a in made)


@pytest.mark.parametrize("name", ["planar_3", "cart_pole", "elbow_arm", "mobile_robot"])
def test_an_answer_printed_by_the_printer_is_the_answer_printed_here(name: str, monkeypatch: pytest.MonkeyPatch,
                                                                    printer: StepPrinter) -> None:
    data = planar_arm(3) if name == "planar_3" else builtin_data(name)
    text, reference, batches = _answer(data, monkeypatch, printer)
    assert batches >= 2 and printer.started == 1
    assert _timeless(text) == _timeless(reference)
    assert json.loads(text)["model"] == json.loads(reference)["model"]


def test_a_printer_that_fails_leaves_its_steps_to_the_worker(monkeypatch: pytest.MonkeyPatch, printer: StepPrinter) -> None:
    def broken(*_: object) -> None:
        raise RuntimeError("the printer could not print")

    monkeypatch.setattr(step_printer, "print_steps", broken)  # (before the printer is forked)
    text, reference, batches = _answer(planar_arm(2), monkeypatch, printer)
    assert batches == 1  # (a batch failed: the worker prints the rest itself)
    assert _timeless(text) == _timeless(reference)


def test_a_printer_that_dies_leaves_its_steps_to_the_worker_and_the_next_job_forks_another(
        monkeypatch: pytest.MonkeyPatch, printer: StepPrinter) -> None:
    """The printer killed after the first batch: the worker prints every step it had sent and
    the rest; the next job forks a new printer, which prints its steps."""
    import os
    import signal

    made = _print_after_every_step(monkeypatch)
    send = step_printer.PrinterJob.send

    def killing(self: step_printer.PrinterJob, steps: list) -> bool:
        ok = send(self, steps)
        if self.printer.pid is not None and len(self.sent) == len(steps):  # (its first batch)
            os.kill(self.printer.pid, signal.SIGKILL)
        return ok

    monkeypatch.setattr(step_printer.PrinterJob, "send", killing)
    worker = _Worker(printer)
    text, _, _ = derive_job(worker, "key", pickle.dumps(load_model(planar_arm(3))), ())
    reference = derivation_text(derive_equations(load_model(planar_arm(3))))
    assert _timeless(text) == _timeless(reference)
    assert made[0].batches == 1 and printer.pid is None
    monkeypatch.setattr(step_printer.PrinterJob, "send", send)
    text, _, _ = derive_job(worker, "key2", pickle.dumps(load_model(planar_arm(3))), ())
    assert _timeless(text) == _timeless(reference)
    assert printer.started == 2 and made[1].batches >= 2


def test_one_printer_serves_every_job_of_its_worker(monkeypatch: pytest.MonkeyPatch, printer: StepPrinter) -> None:
    made = _print_after_every_step(monkeypatch)
    worker = _Worker(printer)
    for data in (planar_arm(2), builtin_data("cart_pole"), planar_arm(3)):
        text, _, _ = derive_job(worker, "key", pickle.dumps(load_model(data)), ())
        assert _timeless(text) == _timeless(derivation_text(derive_equations(load_model(data))))
    assert printer.started == 1 and all(a.batches >= 2 for a in made)


def test_nothing_is_sent_to_the_printer_while_every_core_is_busy(monkeypatch: pytest.MonkeyPatch, printer: StepPrinter) -> None:
    """A printer that would share the worker's core is sent nothing: the worker prints every
    step itself, the same answer."""
    made = _print_after_every_step(monkeypatch)
    monkeypatch.setattr(print_ahead, "core_free", lambda mine=False: False)
    text, _, _ = derive_job(_Worker(printer), "key", pickle.dumps(load_model(planar_arm(3))), ())
    assert made and sum(a.batches for a in made) == 0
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
    assert print_ahead.core_free(mine=True)  # (one of those running is the printer, busy with this job)
    loadavg(cores + 1)
    assert not print_ahead.core_free(mine=True)
    loadavg(None)
    assert print_ahead.core_free()


def test_a_step_made_again_is_not_taken_from_the_printer(monkeypatch: pytest.MonkeyPatch, printer: StepPrinter) -> None:
    import sympy as sp

    monkeypatch.setattr(print_ahead, "core_free", lambda mine=False: True)

    x = sp.Symbol("x")
    first = Step("kinematics", "Kinematics", "", [Equation.named("r", sp.sin(x))])
    again = Step("kinematics", "Kinematics", "", [Equation.named("r", sp.cos(x))])
    ahead = PrintAhead(Printers({}), printer, min_step_seconds=0.0)
    ahead.add(first)
    assert ahead.batches == 1 and ahead._job is not None
    ahead._take(ahead._job.answers(block=True), None)  # (printed by the printer, not claimed back)
    assert ahead.finish([again]) == {}
    assert set(ahead.finish([first])) == {"kinematics"}



def test_a_streamed_derivation_sends_each_step_printed_ahead_in_order(monkeypatch: pytest.MonkeyPatch,
                                                                      printer: StepPrinter) -> None:
    """``?stream=true``: each step's event carries the text the printer printed, in the
    derivation's order, the first one printed at once (before any batch); the answer is the same."""
    made = _print_after_every_step(monkeypatch)

    class Recorder(_Worker):
        batches_at_first = -1

        def __call__(self, kind: str, data: object) -> None:
            if not self.sent:
                self.batches_at_first = made[0].batches
            super().__call__(kind, data)

    worker = Recorder(printer)
    text, _, _ = derive_job(worker, "key", pickle.dumps(load_model(planar_arm(3))), ("step_json",))
    d = derive_equations(load_model(planar_arm(3)))
    printers = Printers.for_model(d.model)
    assert [kind for kind, _ in worker.sent] == ["step_text"] * len(d.steps)
    assert [_timeless(t) for _, t in worker.sent] == [_timeless(step_text(s, printers)) for s in d.steps]  # type: ignore[arg-type]
    assert worker.batches_at_first == 0 and made[0].batches >= 2
    assert _timeless(text) == _timeless(derivation_text(d))


def _deferred_paths(node: object) -> list[str]:
    if isinstance(node, dict):
        own = [node["deferred"]] if isinstance(node.get("deferred"), str) else []
        return own + [p for v in node.values() for p in _deferred_paths(v)]
    if isinstance(node, list):
        return [p for v in node for p in _deferred_paths(v)]
    return []


def test_an_outline_printed_by_the_printer_is_the_outline_printed_here(monkeypatch: pytest.MonkeyPatch,
                                                                       printer: StepPrinter) -> None:
    """``"detail": "outline"``: the same outline (the printer's printers made from the recipe of
    the worker's outline printers), and a part of a step the printer printed is the same part
    (its maker made again where the derivation is, when it is asked for)."""
    from lagrangelab.core.output.outline import Display

    made = _print_after_every_step(monkeypatch)
    worker = _Worker(printer)
    text, _, _ = derive_job(worker, "key", pickle.dumps(load_model(planar_arm(4))), (), "outline")
    reference = Display.of(derive_equations(load_model(planar_arm(4))))
    assert _timeless(text) == _timeless(reference.text("outline"))
    outline = json.loads(text)
    in_steps = [p for s in outline["steps"] for p in _deferred_paths(s)]
    elsewhere = [p for k, v in outline.items() if k != "steps" for p in _deferred_paths(v)]
    assert in_steps and elsewhere
    for path in (in_steps[0], in_steps[-1], elsewhere[0]):
        assert worker.display.part(path) == reference.part(path)  # type: ignore[attr-defined]
    assert made[0].batches >= 2


def test_the_worker_and_the_printer_share_the_last_steps(tmp_path: object, monkeypatch: pytest.MonkeyPatch,
                                                          printer: StepPrinter) -> None:
    """At the end the worker prints the steps sent and not printed yet from the last back while
    the printer prints them from the first on, each step claimed once; the texts are the same
    as printed here. (The printer waits until the worker has claimed one, the worker until the
    printer has: both print some, however loaded the machine is.)"""
    import time
    from pathlib import Path

    stole, took_one = Path(str(tmp_path)) / "stole", Path(str(tmp_path)) / "took_one"

    def wait_for(path: Path) -> None:
        deadline = time.monotonic() + 120
        while not path.exists() and time.monotonic() < deadline:
            time.sleep(0.01)

    real_print_steps, real_step_text = step_printer.print_steps, print_ahead.step_text

    def printer_prints(steps: list, printers: Printers, take: object) -> object:  # (runs in the printer)
        wait_for(stole)

        def took(i: int) -> bool:
            ok = take(i)  # type: ignore[operator]
            if i == 0 and ok:
                took_one.touch()
            return ok

        return real_print_steps(steps, printers, took)

    here: list[str] = []

    def worker_prints(step: Step, printers: Printers) -> bytes:
        here.append(step.id)
        if len(here) == 1:
            stole.touch()
            wait_for(took_one)
        return real_step_text(step, printers)

    monkeypatch.setattr(step_printer, "print_steps", printer_prints)  # (before the printer is forked)
    d = derive_equations(load_model(planar_arm(3)))
    printers = Printers.for_model(d.model)
    ahead = PrintAhead(printers, printer, min_step_seconds=float("inf"))
    for step in d.steps:
        ahead.add(step)
    monkeypatch.setattr(print_ahead, "step_text", worker_prints)
    ahead._job = printer.job(printers)  # (one batch holds every step, as the last ones often do)
    assert ahead._job is not None and ahead._job.send(ahead._waiting)
    ahead._waiting = []
    texts = ahead.finish(d.steps)
    assert took_one.exists() and 1 <= len(here) <= len(d.steps) - 1
    assert [i for i, s in enumerate(d.steps) if s.id in here] == list(range(len(d.steps) - len(here), len(d.steps)))
    reference = Printers.for_model(d.model)
    assert {k: _timeless(v) for k, v in texts.items()} == {s.id: _timeless(step_text(s, reference)) for s in d.steps}


@pytest.mark.parametrize("free", [True, False])
def test_the_steps_left_at_the_end_go_to_the_printer_as_a_last_batch(free: bool, monkeypatch: pytest.MonkeyPatch,
                                                                       printer: StepPrinter) -> None:
    """A small model's steps come faster than a batch pays (none sent while it derives): at the
    end they are sent as one batch, which the printer prints from the first on while the worker
    prints from the last back, when a core is free for it; otherwise the worker prints them all.
    The texts are the same either way; a single step left is printed here."""
    monkeypatch.setattr(print_ahead, "core_free", lambda mine=False: free)
    d = derive_equations(load_model(planar_arm(2)))
    ahead = PrintAhead(Printers.for_model(d.model), printer, min_step_seconds=float("inf"))
    for step in d.steps:
        ahead.add(step)
    assert ahead.batches == 0
    texts = ahead.finish(d.steps)
    assert ahead.batches == int(free) and printer.started == int(free)
    reference = Printers.for_model(d.model)
    assert {k: _timeless(v) for k, v in texts.items()} == {s.id: _timeless(step_text(s, reference)) for s in d.steps}
    one = PrintAhead(Printers.for_model(d.model), printer, min_step_seconds=float("inf"))
    one.add(d.steps[0])
    assert set(one.finish(d.steps[:1])) == {d.steps[0].id} and one.batches == 0


def test_the_answer_takes_what_the_printer_printed_without_making_display_forms(monkeypatch: pytest.MonkeyPatch,
                                                                                printer: StepPrinter) -> None:
    """Every step printed by the printer (a spatial arm, whose display forms are held unmade):
    the answer's top level (the equations, C, the Christoffel symbols: the same display forms
    the steps show) takes the printer's texts, and the worker makes none of its display forms,
    which only the printer made (on its copies) to print them."""
    from lagrangelab.core.output.printed_steps import held_values
    from lagrangelab.core.symbolic.shown import Shown, ShownMatrix

    _print_after_every_step(monkeypatch)
    worker = _Worker(printer)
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


def test_steps_ready_early_are_printed_while_dalembert_is_derived(monkeypatch: pytest.MonkeyPatch,
                                                                   printer: StepPrinter) -> None:
    """In a worker, the steps ready before D'Alembert's are printed by the printer while it is
    derived (here each batch waited for): by the time it is shown they are printed, once each."""
    made = _print_after_every_step(monkeypatch)
    printed_by_then: list[set[str]] = []
    add = PrintAhead.add

    def recorded(self: PrintAhead, step: Step) -> None:
        if step.id == "dalembert":
            printed_by_then.append(set(self.printed))
        add(self, step)

    monkeypatch.setattr(PrintAhead, "add", recorded)
    text, _, _ = derive_job(_Worker(printer), "key", pickle.dumps(load_model(planar_arm(3))), ())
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
