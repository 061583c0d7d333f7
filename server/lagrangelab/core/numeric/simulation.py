"""Forward simulation and inverse dynamics of a compiled model: the entry points, gathered.

Forward dynamics integrates

.. math:: M(q)\\,\\ddot q + h(q, \\dot q, t, u) = \\tau(u), \\qquad u = u(t, q, \\dot q)

(with :math:`A^\\top\\lambda` added on the right and :math:`A\\ddot q + \\dot A\\dot q = 0` for a
constrained model) from (q0, q̇0) and samples it at t_k = k·dt, k = 0..N, N = t_final/dt. The
inputs are expression strings of t, the coordinates, the rates and the parameters, parsed by
the safe parser. Inverse dynamics evaluates :math:`\\tau = M(q)\\ddot q + h(q, \\dot q, t)` along a
prescribed trajectory q*(t) whose derivatives are taken symbolically.

The work is split by concern, one module each:

* :mod:`.requests`: reading a request (time grid, initial states, inputs, options, limits);
  :mod:`.starts`: whether a run may start (on its constraints, an invertible constant M);
* :mod:`.rhs`: the right-hand side v̇ = a(t, q, v), on arrays or as generated stage code;
* :mod:`.integrators`: one object per method in a registry; :mod:`.loops`: the generated loops;
* :mod:`.loop_choice`: numba's compiled loop or the generated Python loop (:class:`LoopPolicy`);
* :mod:`.driver`: one run of a method over a batch of states; :mod:`.forward`: :func:`simulate`;
* :mod:`.inverse`: :func:`inverse_dynamics`; :mod:`.speed_states`: models in speeds;
  :mod:`.output`: JSON and CSV.

By default the models run through generated code: one Python function per (model, inputs,
integrator) holds the whole fixed-step loop, the model's cse'd M, h (and A, Ȧq̇) and an unrolled
LDLᵀ solve. The same step code compiled by numba (:mod:`.native`) runs large batches, and single
runs once it is compiled (in memory or in the service's cache folder) or worth compiling; the
two agree to rounding. ``fast=False`` uses the straightforward path instead: lambdified
functions on arrays and ``np.linalg.solve`` of the (KKT) system every stage; the tests hold the
two to 1e-9.

>>> from lagrangelab.app.composition import build_service
>>> r = simulate(build_service().numeric("mass_spring_damper"), [1.0], [0.0], t_final=1.0, dt=0.5)
>>> r["t"].tolist()
[0.0, 0.5, 1.0]
"""

from __future__ import annotations

from lagrangelab.core.numeric.forward import DOP853_ATOL, DOP853_RTOL, simulate
from lagrangelab.core.numeric.inverse import inverse_dynamics
from lagrangelab.core.numeric.loop_choice import (
    DEFAULT_POLICY,
    PYTHON_LOOP,
    LoopPolicy,
    compiled_loop_in_memory,
    quick_loop_in_memory,
)
from lagrangelab.core.numeric.output import csv_text, inverse_dynamics_csv, to_csv, to_json
from lagrangelab.core.numeric.requests import (
    DEFAULT_LIMITS,
    SimulationLimits,
    parse_inputs,
    sample_indices,
    time_steps,
)
from lagrangelab.core.numeric.rhs import GeneralizedForce
from lagrangelab.core.numeric.speed_states import speed_state, speed_view

__all__ = [
    "SimulationLimits",
    "DEFAULT_LIMITS",
    "LoopPolicy",
    "DEFAULT_POLICY",
    "PYTHON_LOOP",
    "BATCH_JIT_MIN",
    "GeneralizedForce",
    "DOP853_RTOL",
    "DOP853_ATOL",
    "simulate",
    "compiled_loop_in_memory",
    "quick_loop_in_memory",
    "inverse_dynamics",
    "time_steps",
    "sample_indices",
    "parse_inputs",
    "speed_state",
    "speed_view",
    "to_json",
    "to_csv",
    "inverse_dynamics_csv",
    "csv_text",
]

#: the smallest batch run as one numba loop by default (the benchmark reads it)
BATCH_JIT_MIN = DEFAULT_POLICY.batch_min
