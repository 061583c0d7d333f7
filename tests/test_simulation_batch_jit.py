"""Large batches run as one numba-compiled loop; it must give exactly what single runs give.

Batches of at least ``BATCH_JIT_MIN`` states of a small model are integrated by the same
generated step code compiled with numba (see ``integrators.batch_source``). Checked here
against single runs (the fused scalar loop) and against the numpy-vectorized batch path, for
every fixed-step integrator, with inputs; and failures found inside the compiled loop surface
as the contract's errors.
"""

from __future__ import annotations

import numpy as np
import pytest

from lagrangelab.mechanics import simulation
from lagrangelab.mechanics.errors import ModelError
from lagrangelab.service import service

B = simulation.BATCH_JIT_MIN + 8


def _states(n: int, seed: int = 1) -> tuple[list, list]:
    rng = np.random.default_rng(seed)
    return (0.4 * rng.standard_normal((B, n))).tolist(), (0.3 * rng.standard_normal((B, n))).tolist()


@pytest.mark.parametrize("method", ["euler", "semi_implicit_euler", "rk4"])
def test_jit_batch_equals_single_runs_and_the_numpy_batch(method: str, monkeypatch: pytest.MonkeyPatch) -> None:
    num = service.numeric("two_link_arm")
    Q0, V0 = _states(2)
    inputs = ["-5*(q1 - 0.3) - q1_dot + sin(t)", "-2*q2 - 0.5*q2_dot"]
    kw = dict(t_final=0.3, dt=0.001, integrator=method, samples=31)
    batch = simulation.simulate(num, Q0, V0, inputs, **kw)
    jitted = [k for k, v in num._compiled.items() if k[0] == "batch" and k[1] == method and v]
    assert jitted, "the numba loop was not used for a large batch of a small model"
    for b in (0, 17, B - 1):
        single = simulation.simulate(num, Q0[b], V0[b], inputs, **kw)
        assert np.allclose(batch["q"][b], single["q"], rtol=0, atol=1e-12)
        assert np.allclose(batch["qdot"][b], single["qdot"], rtol=0, atol=1e-12)
        assert np.allclose(batch["energy"][b], single["energy"], rtol=1e-12, atol=1e-12)
    monkeypatch.setattr(simulation, "BATCH_JIT_MIN", 10**9)  # force the numpy-vectorized path
    numpy_batch = simulation.simulate(num, Q0, V0, inputs, **kw)
    assert np.allclose(batch["q"], numpy_batch["q"], rtol=0, atol=1e-12)


def test_divergence_inside_the_compiled_loop_is_reported_with_its_time() -> None:
    # k < 0 makes the spring push away: x grows like exp(1000 t) and overflows
    num = service.numeric("mass_spring_damper", {"k": -1e6})
    Q0, V0 = _states(1)
    with pytest.raises(ModelError) as err:
        simulation.simulate(num, Q0, V0, t_final=2.0, dt=0.001, integrator="rk4")
    assert err.value.code == "diverged"
    assert "t = " in err.value.message
