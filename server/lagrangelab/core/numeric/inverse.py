"""Inverse dynamics: the torques a prescribed motion needs, and their open-loop replay.

.. math:: \\tau(t) = M(q^*)\\,\\ddot q^* + h(q^*, \\dot q^*, t), \\qquad h = C(q, \\dot q)\\dot q + g(q) + \\partial D/\\partial\\dot q - Q

along q*(t), whose derivatives are taken symbolically (no finite-difference error).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.compiled import NumericModel
from lagrangelab.core.numeric.extension_adapters import sample_views
from lagrangelab.core.numeric.forward import simulate
from lagrangelab.core.numeric.integrators import ROUND_TRIP
from lagrangelab.core.numeric.requests import (
    DEFAULT_LIMITS,
    SimulationLimits,
    read_gains,
    sample_indices,
    time_steps,
)
from lagrangelab.core.numeric.rhs import GeneralizedForce
from lagrangelab.core.numeric.trajectories import Trajectory, trajectory_of

__all__ = ["inverse_dynamics"]

#: the round trip's feedback gains inside the generated code (run-time values, like parameters)
_KP, _KD = sp.Symbol("_kp", real=True), sp.Symbol("_kd", real=True)


def inverse_dynamics(
    num: NumericModel,
    trajectory: Sequence[Any],
    *,
    t_final: float,
    dt: float,
    round_trip: bool = False,
    integrator: str = "rk4",
    samples: int | None = None,
    limits: SimulationLimits = DEFAULT_LIMITS,
    plant: NumericModel | None = None,
    feedback: tuple[float, float] | None = None,
) -> dict[str, Any]:
    """τ(t) = M(q*) q̈* + C(q*, q̇*) q̇* + g(q*) + ∂D/∂q̇ − Q along q*(t), sampled at t_k = k·dt.

    ``trajectory`` holds one expression of t (and the parameters) per coordinate; q̇* and q̈* are
    its symbolic time derivatives. For a model whose inputs act through forces, ``tau`` is the
    generalized force the trajectory needs.

    ``round_trip`` replays τ(t) open loop: it integrates the forward dynamics with the exact
    τ*(t) from q*(0), q̇*(0) and reports the largest |q − q*| over the samples. The replay
    drifts, and that is expected: τ* is a feedforward signal with no feedback, so every
    deviation — the integrator's truncation error (O(dt⁴) per unit time for rk4, the tolerance
    for dop853) and floating-point rounding — stays in the state, and the forward dynamics
    propagate it. Where the unforced motion is unstable (a link held above its pivot, the
    chaotic double pendulum) nearby trajectories separate exponentially, so the error grows
    with t_final even when each step is accurate. Only feedback (a controller acting on q − q*)
    would pull the state back.

    Two options make the round trip the classroom experiment on feed-forward control:

    * ``plant``: the robot the torques are sent to, the same model at other parameter values
      (a heavier payload, a longer link). τ* stays computed with ``num``'s values, so the
      replay shows what a model error does to open-loop control.
    * ``feedback`` = (k_p, k_d): a PD law on the tracking error added to the feed-forward,

      .. math:: \\tau = \\tau^*(t) + k_p\\,(q^*(t) - q) + k_d\\,(\\dot q^*(t) - \\dot q),

      the same gains on every coordinate. ``round_trip.tau`` is then the torque actually applied.
    """
    m = num.derivation.model
    if num.n_constraints:
        raise ModelError("bad_shape", "Inverse dynamics of a constrained model is not defined by τ alone (the multipliers are unknown).", "model.constraints")
    if not isinstance(trajectory, (list, tuple)) or len(trajectory) != num.n:
        raise ModelError("bad_shape", f"'trajectory' must have {num.n} expressions of t, one per coordinate ({', '.join(m.coordinate_names)}).", "trajectory")
    steps = time_steps(t_final, dt, limits)
    T = sample_indices(steps, samples) * float(dt)
    traj = trajectory_of(num, trajectory)
    Q, V, A = _sampled(num, traj, T)
    U0 = np.zeros((len(T), num.n_inputs))
    with np.errstate(all="ignore"):
        tau = np.einsum("bij,bj->bi", num.mass_matrices(Q), A) + num.biases(T, Q, V, U0)
    if not np.all(np.isfinite(tau)):
        raise ModelError("diverged", "The required torques are not finite along this trajectory.", "trajectory")
    out: dict[str, Any] = {"t": T, "q": Q, "qdot": V, "qddot": A, "tau": tau}
    if (plant is not None or feedback is not None) and not round_trip:
        raise ModelError("bad_shape", "'plant_params' and 'feedback' change the round trip; set 'round_trip': true.",
                         "plant_params" if plant is not None else "feedback")
    if round_trip:
        out["round_trip"] = _round_trip(num, traj, (Q, V, tau), t_final=t_final, dt=float(dt), integrator=integrator,
                                        samples=samples, limits=limits, plant=plant, feedback=feedback)
    out |= sample_views(num, Q, V, tau)  # what the extensions add (a model in speeds: ν, w)
    if round_trip:
        rt = out["round_trip"]
        rt |= sample_views(num, rt["q"], rt["qdot"], rt["tau"])
    return out


def _sampled(num: NumericModel, traj: Trajectory, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Q, V, A) of the trajectory at the sample times; a non-finite value names its coordinate
    (checked on every call: it depends on the times)."""
    n = num.n
    with np.errstate(all="ignore"):
        cols = [np.broadcast_to(np.asarray(c, dtype=float), T.shape) for c in traj.f(T)]
    Y = np.stack(cols, axis=-1)
    if not np.all(np.isfinite(Y)):
        row, col = np.argwhere(~np.isfinite(Y))[0]
        raise ModelError("bad_shape", f"The trajectory or its derivatives are not finite at t = {T[row]:.6g} s.", f"trajectory[{col % n}]")
    return Y[:, :n], Y[:, n:2 * n], Y[:, 2 * n:]


def _round_trip(num: NumericModel, traj: Trajectory, wanted: tuple[np.ndarray, np.ndarray, np.ndarray], *,
                t_final: float, dt: float, integrator: str, samples: int | None, limits: SimulationLimits,
                plant: NumericModel | None, feedback: Any) -> dict[str, Any]:
    """The replay of τ*(t) (plus the PD ``feedback``) on ``plant`` from q*(0), q̇*(0): its q, q̇,
    the torque it applied and the largest |q − q*|."""
    if integrator not in ROUND_TRIP:
        raise ModelError("bad_shape", "The round trip replays τ with 'rk4' or 'dop853'.", "integrator")
    if plant is not None and plant.core is not num.core:
        raise ModelError("bad_shape", "The plant must be the same model (other parameter values only).", "plant_params")
    Q, V, tau = wanted
    force, gains = _replay_force(num, traj, feedback)
    sim = simulate(plant or num, Q[0].tolist(), V[0].tolist(), None, t_final=t_final, dt=dt, integrator=integrator,
                   samples=samples, limits=limits, generalized_force=force)
    applied = tau if gains is None else tau + gains[0] * (Q - sim["q"]) + gains[1] * (V - sim["qdot"])
    return {"q": sim["q"], "qdot": sim["qdot"], "tau": applied, "max_error": float(np.max(np.abs(sim["q"] - Q)))}


def _replay_force(num: NumericModel, traj: Trajectory, feedback: Any) -> tuple[GeneralizedForce, tuple[float, float] | None]:
    """τ*(t) as a generalized force, built once per trajectory and model values (the
    trajectory's expressions already hold those values); the gains are run-time values of the
    generated code, so neither a new plant nor new gains recompile anything."""
    m, qs, vs, accs = num.derivation.model, traj.qs, traj.vs, traj.accs
    wanted = ("round_trip", traj.key, num.pvals)

    def feed_forward() -> tuple[sp.Expr, ...]:
        along = {qi: e for qi, e in zip(m.q, qs)} | {vi: e for vi, e in zip(m.qd, vs)} | {ui: sp.Integer(0) for ui in m.inputs}
        along |= {k: sp.Float(v) for k, v in num.params.items()}
        tau_sym = num.derivation.mass_matrix.xreplace(along) * sp.Matrix(accs) + num.derivation.bias_vector.xreplace(along)
        return tuple(tau_sym)

    tau_t = num.core.once(num.core.feed_forward, wanted, feed_forward, limit=16)
    if feedback is None:
        return GeneralizedForce(tau_t, key=wanted), None
    kp, kd = read_gains(feedback)
    pd = tuple(f + _KP * (qs[i] - m.q[i]) + _KD * (vs[i] - m.qd[i]) for i, f in enumerate(tau_t))
    return GeneralizedForce(pd, key=(wanted, "pd"), symbols=(_KP, _KD), values=(kp, kd)), (kp, kd)
