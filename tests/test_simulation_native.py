"""Single runs through the numba loop, and the disk cache that keeps it across restarts.

A single run (or a batch smaller than ``BATCH_JIT_MIN``) takes the numba-compiled loop of
``loops.batch_source`` when it is ready or pays for itself (``loop_choice.single_run_loop``);
it must give what the generated Python loop gives, to 1e-12, for a planar and a spatial arm. The
compiled module lives in the service's cache folder (``native.NativeCache``): a second process
loads it from numba's cache there instead of compiling; a background process can compile it
while a run takes the Python loop; and when numba refuses the code, the Python loop runs.
No timing is asserted.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lagrangelab.app.composition import build_service
from lagrangelab.app.config import Settings
from lagrangelab.app.service import ModelService
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.numeric import loop_choice, native, simulation
from lagrangelab.core.numeric.loop_choice import DEFAULT_POLICY, PYTHON_LOOP
from lagrangelab.core.numeric.native import LoopSource, NativeCache

ROBOTS = Path(__file__).resolve().parents[1] / "server" / "lagrangelab" / "core" / "model" / "robots"


def _service(folder: Path | None, background: bool = False) -> ModelService:
    return build_service(Settings(jit_cache_dir=str(folder) if folder is not None else "off", jit_background=background))


def _key(num, inputs: list[str] | None = None, method: str = "rk4") -> tuple:
    return loop_choice.native_key(method, simulation.parse_inputs(num, inputs), None, False)


def _python_run(num, *args, **kw) -> dict:
    return simulation.simulate(num, *args, **kw, policy=PYTHON_LOOP)


def _same(a: dict, b: dict) -> None:
    for name in ("q", "qdot", "inputs"):
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["energy"], b["energy"], rtol=1e-12, atol=1e-12)


ELBOW = import_urdf((ROBOTS / "elbow_arm.urdf").read_text(), "numeric")[0]


@pytest.mark.parametrize(("model", "q0", "inputs", "method"), [
    ("two_link_arm", [-1.2, 0.4], ["-5*(q1 - 0.3) - q1_dot + sin(t)", "-2*q2 - 0.5*q2_dot"], "rk4"),
    ("two_link_arm", [-1.2, 0.4], ["cos(2*t)", "0"], "semi_implicit_euler"),
    (ELBOW, [0.3, -0.4, 0.8], None, "rk4"),
], ids=["two-link-rk4", "two-link-semi-implicit", "elbow-arm-rk4"])
def test_the_compiled_single_run_equals_the_python_loop(model, q0, inputs, method, tmp_path: Path) -> None:
    num = _service(tmp_path).numeric(model)
    n = len(q0)
    u = simulation.parse_inputs(num, inputs)
    assert loop_choice.native_loop(num, method, u, None, False, compile_now=True), "numba refused the loop"
    kw = dict(t_final=1.0, dt=0.001, integrator=method, samples=101)
    compiled = simulation.simulate(num, q0, [0.2] * n, inputs, **kw)
    assert num.core.compiled_batch[_key(num, inputs, method)], "the compiled loop was not used"
    _same(compiled, _python_run(num, q0, [0.2] * n, inputs, **kw))


def _app_counting_thread_hops(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Any, list[object]]:
    """An app of its own (no worker pool, its own compiled-loop cache) and the list of the
    functions its simulate route has handed to a worker thread."""
    from lagrangelab.api.app import create_app
    from lagrangelab.api.routes import simulate as route

    hops: list[object] = []
    real = route.run_in_threadpool

    async def counted(fn, *args, **kw):
        hops.append(fn)
        return await real(fn, *args, **kw)

    monkeypatch.setattr(route, "run_in_threadpool", counted)
    return create_app(Settings(workers=0, data_dir=str(tmp_path / "data"), jit_cache_dir=str(tmp_path / "jit"))), hops


def test_the_loop_is_kept_in_the_cache_folder_and_a_new_process_loads_it(tmp_path: Path) -> None:
    eager = replace(DEFAULT_POLICY, background_min_s=0.0)  # the short runs below count as long
    num = _service(tmp_path).numeric("two_link_arm")
    inputs = ["0.25*sin(5*t)", "0"]  # an input of its own: a module no other test compiled
    u = simulation.parse_inputs(num, inputs)
    src = loop_choice.loop_source_for(num, "rk4", u, None, False)
    assert loop_choice.native_loop(num, "rk4", u, None, False, compile_now=True)
    path = tmp_path / f"{src.name}.py"
    assert path.read_text() == src.text and (tmp_path / f"{src.name}.ready").exists()
    assert list((tmp_path / "__pycache__").glob(f"{src.name}._run_batch-*.nbi"))
    assert oct(tmp_path.stat().st_mode & 0o777) == oct(tmp_path.stat().st_mode & 0o755)  # ours, not world-writable
    # another service on the same folder (a restarted server) finds it ready, compiles nothing
    other = _service(tmp_path).numeric("two_link_arm")
    assert other.native.ready(src)
    run = simulation.simulate(other, [0.1, 0.2], [0.0, 0.0], inputs, t_final=0.5, dt=0.001, policy=eager)
    assert other.core.compiled_batch[_key(other, inputs)]
    _same(run, _python_run(other, [0.1, 0.2], [0.0, 0.0], inputs, t_final=0.5, dt=0.001))
    # a fresh process loads the module from numba's cache beside it
    code = ("import importlib.util, sys; name, path = sys.argv[1:3]; spec = importlib.util.spec_from_file_location(name, path); "
            "m = importlib.util.module_from_spec(spec); sys.modules[name] = m; spec.loader.exec_module(m); "
            "print(sum(m._run_batch.stats.cache_hits.values()), sum(m._run_batch.stats.cache_misses.values()))")
    out = subprocess.run([sys.executable, "-c", code, src.name, str(path)], capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.split() == ["1", "0"], out.stdout + out.stderr


@pytest.mark.slow  # the child imports numba and compiles: 4 s on a quiet box, 10 s on a busy one
def test_a_long_run_compiles_in_the_background_and_the_next_run_loads_it(tmp_path: Path) -> None:
    service = _service(tmp_path, background=True)
    num = service.numeric("two_link_arm")
    inputs = ["0.5*cos(3*t)", "-q2"]
    eager = replace(DEFAULT_POLICY, background_min_s=0.0)  # this short run counts as long
    first = simulation.simulate(num, [0.3, 0.1], [0.0, 0.0], inputs, t_final=0.5, dt=0.001, policy=eager)
    assert not num.core.compiled_batch.get(_key(num, inputs)), "the first run must not wait for a compile"
    assert service.native.running(), "no background compile was started"
    assert service.native.wait(timeout_s=300)
    native.warm_numba()
    second = simulation.simulate(num, [0.3, 0.1], [0.0, 0.0], inputs, t_final=0.5, dt=0.001, policy=eager)
    assert num.core.compiled_batch[_key(num, inputs)], "the next run did not load the compiled loop"
    _same(first, second)


def test_a_compile_is_done_in_the_request_only_when_it_pays_and_fits_the_time_limit(tmp_path: Path) -> None:
    num = _service(tmp_path).numeric("two_link_arm")
    inputs = ["0.1*t", "0"]
    slow = replace(DEFAULT_POLICY, python_step_s_per_line=1.0)  # the Python loop would take ages
    ref = _python_run(num, [0.3, 0.1], [0.0, 0.0], inputs, t_final=0.2, dt=0.001)  # (builds the Python loop)
    # the compile does not fit this limit. The limit is the whole request's wall-clock budget, so
    # what the request would do before the loop is done first (the Python loop above, the numba
    # module's text printed here): the ten steps left fit it many times over on a loaded machine
    loop_choice.loop_source_for(num, "rk4", simulation.parse_inputs(num, inputs), None, False)
    short = simulation.SimulationLimits(max_seconds=0.5)
    simulation.simulate(num, [0.3, 0.1], [0.0, 0.0], inputs, t_final=0.01, dt=0.001, limits=short, policy=slow)
    assert not num.core.compiled_batch.get(_key(num, inputs))
    run = simulation.simulate(num, [0.3, 0.1], [0.0, 0.0], inputs, t_final=0.2, dt=0.001, policy=slow)  # 30 s: it fits
    assert num.core.compiled_batch[_key(num, inputs)]
    _same(run, ref)


@pytest.mark.parametrize("folder", [True, False], ids=["disk-cache", "in-memory"])
def test_a_loop_numba_refuses_falls_back_to_the_python_loop(folder: bool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    made = loop_choice.loop_source

    def refused(*args, **kw) -> LoopSource:  # the real module plus a line numba cannot type
        src = made(*args, **kw)
        text = src.text + "\n\n@numba.njit(cache=True)\ndef _refused(x):\n    return x.no_such_attribute\n\n\n_refused(1.0)\n"
        return LoopSource(text, src.name + ("d" if folder else "m") + "refused", src.lines, src.energies)

    monkeypatch.setattr(loop_choice, "loop_source", refused)
    num = _service(tmp_path if folder else None).numeric("two_link_arm")
    inputs = ["0.2", "0.1"]
    u = simulation.parse_inputs(num, inputs)
    assert loop_choice.native_loop(num, "rk4", u, None, False, compile_now=True) is None
    assert num.core.compiled_batch[_key(num, inputs)] is False  # remembered: not tried again
    slow = replace(DEFAULT_POLICY, python_step_s_per_line=1.0)
    single = simulation.simulate(num, [0.3, 0.1], [0.0, 0.0], inputs, t_final=0.2, dt=0.001, policy=slow)
    _same(single, _python_run(num, [0.3, 0.1], [0.0, 0.0], inputs, t_final=0.2, dt=0.001))
    B = DEFAULT_POLICY.batch_min
    batch = simulation.simulate(num, [[0.3, 0.1]] * B, [[0.0, 0.0]] * B, inputs, t_final=0.2, dt=0.001)  # the numpy loop
    np.testing.assert_allclose(batch["q"][B - 1], single["q"], rtol=0, atol=1e-12)


def test_a_refusal_in_the_background_process_is_remembered(tmp_path: Path) -> None:
    cache = NativeCache(tmp_path, background=True)
    src = LoopSource("import numba\n\n@numba.njit('float64(float64)', cache=True)\ndef _run_batch(x):\n    return x.nope\n",
                     "lagrangelab_loop_test_refused", 1, False)
    assert cache.start_background(src)
    assert cache.wait(timeout_s=300)
    assert cache.refused(src) and not cache.ready(src)
    assert "nope" in (tmp_path / f"{src.name}.failed").read_text()
    assert not cache.start_background(src) and cache.build(src) is None


def test_the_cache_folder_setting(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert Settings(jit_cache_dir="off").jit_cache_path() is None
    assert Settings(jit_cache_dir=str(tmp_path)).jit_cache_path() == tmp_path.resolve()
    monkeypatch.delenv("LAGRANGELAB_JIT_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert Settings().jit_cache_path() == tmp_path / "xdg" / "lagrangelab" / "numba"
    assert Settings.from_env({"LAGRANGELAB_JIT_BACKGROUND": "1"}).jit_background
    assert not Settings().jit_background  # on by default for `serve` only
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o777)  # others could plant code in it: not used
    assert NativeCache(shared).directory is None
    assert NativeCache(tmp_path / "private", background=True).directory == (tmp_path / "private").resolve()


def _short_policy(num, runs_to_add_up: float, **kw):
    """A policy under which one run of 200 steps is short, and ``runs_to_add_up`` of them are not."""
    kernel = num.kernel("math", extra=False, stabilized=False)
    run_s = 200 * (len(kernel.pre) + len(kernel.lines)) * DEFAULT_POLICY.python_step_s_per_line
    return replace(DEFAULT_POLICY, background_min_s=runs_to_add_up * run_s, **kw)


def test_short_runs_of_one_loop_add_up_to_the_compiled_loop(tmp_path: Path) -> None:
    """Fifty students running the same short simulation: the first runs take the Python loop;
    once they together cost what loading the compiled loop does, it is loaded (here it is ready,
    as after a restart) and gives what the Python loop gives."""
    num = _service(tmp_path).numeric("two_link_arm")
    inputs = ["0.3*sin(t)", "-0.1*q2_dot"]
    assert loop_choice.native_loop(num, "rk4", simulation.parse_inputs(num, inputs), None, False, compile_now=True)
    other = _service(tmp_path).numeric("two_link_arm")  # another service: ready in the folder, not on its core
    native.warm_numba()
    policy = _short_policy(other, 2.5)
    kw = dict(t_final=0.2, dt=0.001, policy=policy)
    runs = [simulation.simulate(other, [0.2, -0.1], [0.0, 0.3], inputs, **kw) for _ in range(2)]
    assert not other.core.compiled_batch.get(_key(other, inputs)), "a short run loaded the loop at once"
    runs.append(simulation.simulate(other, [0.2, -0.1], [0.0, 0.3], inputs, **kw))
    assert other.core.compiled_batch[_key(other, inputs)], "the short runs never added up"
    for run in runs:
        _same(run, _python_run(other, [0.2, -0.1], [0.0, 0.3], inputs, t_final=0.2, dt=0.001))


def test_short_runs_start_a_background_compile_once_they_cost_one(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Short runs never compile in the request; a background compile starts only when their
    Python loops together have cost as much as the compile is estimated to."""
    service = _service(tmp_path, background=True)
    num = service.numeric("two_link_arm")
    started: list[str] = []
    monkeypatch.setattr(service.native, "start_background", lambda src: started.append(src.name) or True)
    kernel = num.kernel("math", extra=False, stabilized=False)
    lines = len(kernel.pre) + len(kernel.lines)
    run_s = 200 * lines * DEFAULT_POLICY.python_step_s_per_line
    # loading pays after 2 runs, a compile (estimated at 4.5 runs) only after 5
    policy = replace(_short_policy(num, 1.5), compile_s=4.5 * run_s, compile_s_per_line=0.0, numba_first_use_s=0.0)
    inputs = ["0.05*cos(7*t)", "0"]
    for k in range(1, 7):
        simulation.simulate(num, [0.1, 0.1], [0.0, 0.0], inputs, t_final=0.2, dt=0.001, policy=policy)
        assert not num.core.compiled_batch.get(_key(num, inputs)), "a short run compiled in the request"
        assert bool(started) == (k >= 5), (k, started)


def test_a_plain_run_with_its_loop_in_memory_is_answered_without_a_thread(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A class running the lesson's simulation: once its compiled loop is loaded, a plain run
    (one state, no inputs, default parameters) is answered on the event loop, the same numbers
    as through the worker thread; anything else still goes to a thread. (A model no other test
    runs with zero inputs: the loaded loop stays in this process.)"""
    from fastapi.testclient import TestClient

    app, hops = _app_counting_thread_hops(tmp_path, monkeypatch)
    plain = {"model": "two_link_point_masses", "q0": [0.4, -0.2], "qdot0": [0.1, 0.0], "t_final": 1.0, "dt": 0.001, "samples": 11}
    with TestClient(app) as client:
        first = client.post("/api/simulate", json=plain)
        assert first.status_code == 200 and len(hops) == 1  # nothing compiled yet: a thread
        num = app.state.service.cached_numeric("two_link_point_masses")
        assert loop_choice.native_loop(num, "rk4", simulation.parse_inputs(num, None), None, False, compile_now=True)
        quick = client.post("/api/simulate", json=plain)
        assert quick.status_code == 200 and len(hops) == 1, "the plain run went to a thread"
        threaded = client.post("/api/simulate", json=plain | {"inputs": ["0", "0"]})  # inputs: a thread, the same loop
        assert len(hops) == 2
        for name in ("q", "qdot", "energy"):
            np.testing.assert_allclose(quick.json()[name], threaded.json()[name], rtol=0, atol=1e-12)
            np.testing.assert_allclose(quick.json()[name], first.json()[name], rtol=0, atol=1e-12)
        for other in ({"q0": [[0.4, -0.2]], "qdot0": [[0.1, 0.0]]}, {"params": {"m1": 2.0}}, {"integrator": "dop853"},
                      {"dt": 0.3}):
            client.post("/api/simulate", json=plain | other)
        assert len(hops) == 6
        bad = client.post("/api/simulate", json=plain | {"q0": [0.4]})  # a bad shape on the fast path: the same 422
        assert bad.status_code == 422 and bad.json()["detail"]["where"] == "q0"


def test_the_workbench_run_on_its_python_loop_is_answered_without_a_thread(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The workbench's default simulation (its model posted as JSON, 5 s at dt 0.01, RK4): a
    Python loop of about half a millisecond, which holds the GIL wherever it runs. Once that loop
    is built (by the first run, in a thread) the same run is answered on the event loop, the same
    numbers; a long one (30,000 steps: tens of ms of Python) still goes to a thread."""
    from fastapi.testclient import TestClient

    app, hops = _app_counting_thread_hops(tmp_path, monkeypatch)
    with TestClient(app) as client:
        model = client.get("/api/models/pendulum").json()
        model["parameters"]["m"] = 1.25  # a model no other test runs: nothing of it compiled in this process
        run = {"model": model, "q0": [0.5], "qdot0": [0.0], "t_final": 5, "dt": 0.01, "integrator": "rk4", "samples": 800}
        first = client.post("/api/simulate", json=run)
        assert first.status_code == 200 and len(hops) == 1  # the Python loop is built in a thread
        num = app.state.service.cached_numeric(model)
        assert not num.core.compiled_batch, "a compiled loop was loaded: this tests the Python loop"
        quick = client.post("/api/simulate", json=run)
        assert quick.status_code == 200 and len(hops) == 1, "the short Python-loop run went to a thread"
        assert quick.json() == first.json() and len(quick.json()["t"]) == 501
        long = client.post("/api/simulate", json=run | {"t_final": 300, "samples": 11})
        assert long.status_code == 200 and len(hops) == 2


def test_a_short_inverse_dynamics_is_answered_without_a_thread_and_a_long_one_in_one(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A plain inverse dynamics (default parameters, JSON) whose last run was short (at most
    ``quick_calls.QUICK_CALL_S`` of CPU; raised here so that the first run, which builds the
    model's numerics, counts as short on a loaded machine) is answered on the event loop, the same
    numbers as the first run in a thread; a call never seen and one with parameters go to a
    thread, and at the real bound a long one (50,001 samples) goes to a thread every time."""
    from fastapi.testclient import TestClient

    from lagrangelab.api import quick_calls

    app, hops = _app_counting_thread_hops(tmp_path, monkeypatch)
    real_bound = quick_calls.QUICK_CALL_S
    monkeypatch.setattr(quick_calls, "QUICK_CALL_S", 10.0)
    with TestClient(app) as client:
        model = client.get("/api/models/pendulum").json()
        model["parameters"]["m"] = 1.75  # a model of its own: no other test's runs recorded
        run = {"model": model, "trajectory": ["0.8*sin(2*t)"], "t_final": 2, "dt": 0.01, "samples": 201}
        first = client.post("/api/inverse-dynamics", json=run)
        assert first.status_code == 200 and len(hops) == 1  # never run: a thread
        quick = client.post("/api/inverse-dynamics", json=run)
        assert quick.status_code == 200 and len(hops) == 1, "the short inverse dynamics went to a thread"
        assert quick.json() == first.json()
        assert client.post("/api/inverse-dynamics", json=run | {"params": {"m": 2.0}}).status_code == 200
        assert len(hops) == 2  # parameters: a thread
        bad = client.post("/api/inverse-dynamics", json=run | {"trajectory": ["t", "t"]})
        assert bad.status_code == 422 and bad.json()["detail"]["where"] == "trajectory" and len(hops) == 3
        monkeypatch.setattr(quick_calls, "QUICK_CALL_S", real_bound)
        long = run | {"t_final": 50, "dt": 0.001, "samples": None}
        for _ in range(2):
            r = client.post("/api/inverse-dynamics", json=long)
            assert r.status_code == 200 and len(r.json()["t"]) == 50_001
        assert len(hops) == 5, "the long inverse dynamics was answered on the event loop"
