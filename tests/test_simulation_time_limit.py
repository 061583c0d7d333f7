"""A simulation's time limit counts the integration, not the generation and compilation of its
code (issue 23: a newly imported arm's first run was refused "at t = 0 s" after its compile),
and the refusal says that the integration ran out.

Compiling a large model takes long for real; here the clock is moved on by 1000 s while the
loop's code compiles (``time.perf_counter`` and the compile step patched), so the outcome is
decided by what the limit counts, not by how fast this machine is.
"""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

from lagrangelab.app.composition import build_service
from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric import rhs
from lagrangelab.core.numeric.loop_choice import PYTHON_LOOP
from lagrangelab.core.numeric.requests import SimulationLimits
from lagrangelab.core.numeric.simulation import simulate

_fresh = itertools.count()


def _pendulum() -> dict:
    """A pendulum no other test has compiled (its name is new), so its loop is compiled here."""
    return {"name": f"limit_pendulum_{next(_fresh)}", "title": "pendulum", "coordinates": ["th"],
            "parameters": {"m": 1.0, "l": 0.7, "g": 9.81},
            "bodies": [{"name": "bob", "mass": "m", "com": ["l*sin(th)", "-l*cos(th)", "0"]}], "gravity": ["0", "-g", "0"]}


@pytest.fixture
def slow_compile(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Every compile of generated code moves the clock on by 1000 s; the list counts them."""
    real_clock, real_compile = time.perf_counter, rhs.compile_source
    offset, compiles = [0.0], []

    def compile_source(*args, **kw):
        out = real_compile(*args, **kw)
        offset[0] += 1000.0
        compiles.append(1)
        return out

    monkeypatch.setattr(time, "perf_counter", lambda: real_clock() + offset[0])
    monkeypatch.setattr(rhs, "compile_source", compile_source)
    return compiles


@pytest.mark.parametrize("integrator", ["rk4", "dop853"])
def test_the_compile_does_not_count_against_the_time_limit(slow_compile: list[int], integrator: str) -> None:
    num = build_service().numeric(_pendulum())
    limits = SimulationLimits(max_seconds=30.0)
    out = simulate(num, [0.4], [0.0], t_final=0.5, dt=0.001, integrator=integrator, limits=limits, policy=PYTHON_LOOP)
    assert slow_compile, "the loop's code was not compiled in this run"
    omega = np.sqrt(9.81 / 0.7)  # small-angle check that it really integrated: th ≈ 0.4 cos(ωt)
    assert out["q"][-1, 0] == pytest.approx(0.4 * np.cos(omega * 0.5), abs=0.02)


def test_an_integration_that_runs_out_says_so(slow_compile: list[int]) -> None:
    num = build_service().numeric(_pendulum())
    with pytest.raises(ModelError) as err:
        simulate(num, [0.4], [0.0], t_final=10.0, dt=0.001, limits=SimulationLimits(max_seconds=0.0), policy=PYTHON_LOOP)
    assert err.value.code == "timeout"
    message = err.value.message
    assert "integration ran out of time" in message and "stopped at t = 0 s" in message
    assert "not counting the 1e+03 s spent generating and compiling its code" in message
