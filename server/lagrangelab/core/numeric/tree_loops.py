"""The loops of the recursive path over a tree's arrays (:mod:`.tree_kernels`), compiled by numba once.

A stage's accelerations (:func:`forward_dynamics`): without constraints the articulated-body
algorithm, q̈ = FD(q, q̇, τ). With m holonomic constraints whose rows are constant,
c(q) = A q + c₀ = 0 (a URDF's mimic joint: q_b − k q_a − c), the KKT system the symbolic path
solves (:meth:`.compiled.NumericModel.accelerations`, with Ȧ = 0)

.. math:: M\\ddot q + h = \\tau + A^\\top\\lambda, \\qquad A\\ddot q = -2\\omega A\\dot q - \\omega^2 c(q)

(ω: Baumgarte's, 0 for none), without forming M: y = M⁻¹(τ − h) by ABA, X = M⁻¹Aᵀ by one
force-only pass per row over ABA's articulated inertias (:func:`.tree_kernels.aba_solve`), then
(A X) λ = −2ω A q̇ − ω² c(q) − A y by Cholesky and q̈ = y + X λ. A pivot of ABA (or of A X:
dependent rows) at or below ``pivot`` times its own scale is singular.

* :func:`accel_batch`: v̇ (and λ) of each state of a batch, τ = u(t, q, q̇) − B q̇;
* :func:`rk4_loop`: the classical RK4 over a batch of states with the inputs u(t, q, q̇)
  evaluated by :func:`.tree_kernels.eval_inputs` from a postfix program (:mod:`.tree_inputs`),
  the damping force −B q̇ added: τ = u − B q̇.

A singular pivot (a massless link at the tip) is reported as status 2, a non-finite state (the
step's or one of its stages') as diverged (status 1), with the time in ``tfail``. The kernels of
:mod:`.tree_kernels` are reexported, so this module is the recursive path's one namespace.
"""

from __future__ import annotations

import math

import numpy as np

from lagrangelab.core.numeric.tree_kernels import (
    _inline,
    _jit,
    aba,
    aba_solve,
    crba,
    energies,
    eval_inputs,
    rnea,
    workspace,
)

__all__ = ["aba", "aba_solve", "rnea", "crba", "energies", "eval_inputs", "workspace", "constraint_workspace", "forward_dynamics",
           "accel_batch", "rk4_loop"]


@_jit
def constraint_workspace(m, n):
    """The KKT scratch of ``m`` constraint rows on ``n`` coordinates: Xᵀ = (M⁻¹Aᵀ)ᵀ (m×n), A X
    and its Cholesky factor (m×m)."""
    k = max(m, 1)
    return np.empty((k, n)), np.empty((k, k)), np.empty((k, k))


@_inline
def _cholesky(A, L, n, pivot):
    """L Lᵀ = A (its lower triangle); False when a pivot is not above ``pivot`` times A_jj."""
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > pivot * max(abs(A[j, j]), 1e-300):
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
    return True


@_inline
def _solve(L, n, b):
    """b ← (L Lᵀ)⁻¹ b in place."""
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * b[k]
        b[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= L[k, i] * b[k]
        b[i] = s / L[i, i]


@_jit
def forward_dynamics(parent, jtype, axis, Rfix, pfix, inertia, gravity, qidx, crow, c0, w2, ww, q, qd, tau, qdd, lam, pivot, ws, cws):
    """q̈ into ``qdd`` (and λ into ``lam``) under the constant rows ``crow`` (A, m×n) and ``c0``
    of c(q) = A q + c₀ (m = 0: :func:`.tree_kernels.aba` alone); ``w2``, ``ww``: 2ω and ω².
    The unconstrained y = M⁻¹(τ − h) by ABA, X = M⁻¹Aᵀ by :func:`.tree_kernels.aba_solve`
    from its articulated inertias, then (A X) λ = −2ω A q̇ − ω² c(q) − A y and q̈ = y + X λ.
    Returns 1.0, or −1.0 at a singular pivot (of ABA, or of A X: dependent rows; λ = nan)."""
    status = aba(parent, jtype, axis, Rfix, pfix, inertia, gravity, qidx, q, qd, tau, qdd, pivot, ws)
    m = crow.shape[0]
    if m == 0:
        return status
    n = q.shape[0]
    Xt, S, LS = cws
    for k in range(m):
        aba_solve(parent, jtype, axis, qidx, crow, k, Xt, k, ws)
    for a in range(m):
        e = -ww * c0[a]
        for i in range(n):
            e -= crow[a, i] * (qdd[i] + w2 * qd[i] + ww * q[i])
        lam[a] = e
        for b in range(m):
            s = 0.0
            for i in range(n):
                s += crow[a, i] * Xt[b, i]
            S[a, b] = s
    if status < 0 or not _cholesky(S, LS, m, pivot):
        for a in range(m):
            lam[a] = math.nan
        return -1.0
    _solve(LS, m, lam)
    for i in range(n):
        s = qdd[i]
        for k in range(m):
            s += Xt[k, i] * lam[k]
        qdd[i] = s
    return 1.0


@_jit
def _stage(parent, jtype, axis, Rfix, pfix, inertia, gravity, qidx, damping, crow, c0, w2, ww, code, args, consts, t, q, qd,
           u, tau, stack, qdd, lam, pivot, ws, cws):
    """τ = u(t, q, q̇) − B q̇ and q̈ into ``qdd`` (:func:`forward_dynamics`): its status, or −2.0
    (and nothing computed) when the stage's state is not finite (a diverging run: the pivots of a
    non-finite q are undefined, which is no singular M)."""
    n = q.shape[0]
    for i in range(n):
        if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
            return -2.0
    eval_inputs(code, args, consts, n, t, q, qd, u, stack)
    for i in range(n):
        s = u[i]
        for j in range(n):
            s -= damping[i, j] * qd[j]
        tau[i] = s
    return forward_dynamics(parent, jtype, axis, Rfix, pfix, inertia, gravity, qidx, crow, c0, w2, ww, q, qd, tau, qdd, lam, pivot, ws, cws)


@_jit
def accel_batch(parent, jtype, axis, Rfix, pfix, inertia, gravity, qidx, damping, crow, c0, w2, ww, code, args, consts, T, Q, V, A,
                Lam, pivot):
    """v̇ of each row (B, n) into A and λ into Lam (B, m); returns the index of a singular row, or −1."""
    B, n = Q.shape
    u = np.empty(n)
    tau = np.empty(n)
    stack = np.empty(64)
    ws = workspace(parent.shape[0])
    cws = constraint_workspace(crow.shape[0], n)
    bad = -1
    for b in range(B):
        if _stage(parent, jtype, axis, Rfix, pfix, inertia, gravity, qidx, damping, crow, c0, w2, ww, code, args, consts, T[b], Q[b], V[b],
                  u, tau, stack, A[b], Lam[b], pivot, ws, cws) < 0 and bad < 0:
            bad = b
    return bad


@_jit
def rk4_loop(parent, jtype, axis, Rfix, pfix, inertia, mass, com, gravity, qidx, damping, v_fixed, crow, c0, w2, ww,
             code, args, consts, Y0, dt, k_from, k_to, keep, out, status, tfail, pivot):
    """RK4 of each row of Y0 = (q, q̇) from step ``k_from`` to step ``k_to`` (Y0 then holds the
    state at ``k_to``), rows whose ``status`` is not 0 left alone; the states at the step indices
    ``keep`` (ascending) from ``k_from`` to ``k_to`` into out[b, s, :2n], (K, V) into
    out[b, s, 2n:2n+2] and the multipliers λ of the m constraint rows into out[b, s, 2n+2:] (the
    first stage of a step is at the kept state: its λ, no evaluation more; at ``k_to``, one). The
    caller runs a long integration in chunks, reading its clock between them. (A constant row's
    c(q) and A q̇ are linear invariants, which every Runge-Kutta step keeps to rounding.)"""
    B = Y0.shape[0]
    n = Y0.shape[1] // 2
    m = crow.shape[0]
    u = np.empty(n)
    tau = np.empty(n)
    lam = np.empty(max(crow.shape[0], 1))
    stack = np.empty(64)
    q = np.empty(n)
    v = np.empty(n)
    sq = np.empty(n)
    sv = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    h2 = dt / 2.0
    h6 = dt / 6.0
    ws = workspace(parent.shape[0])
    cws = constraint_workspace(crow.shape[0], n)
    first = np.searchsorted(keep, k_from)
    for b in range(B):
        if status[b] != 0:
            continue
        for i in range(n):
            q[i] = Y0[b, i]
            v[i] = Y0[b, n + i]
        s = first
        for step in range(k_from, k_to + 1):
            if s < keep.shape[0] and keep[s] == step:
                for i in range(n):
                    out[b, s, i] = q[i]
                    out[b, s, n + i] = v[i]
                kv = energies(parent, jtype, axis, Rfix, pfix, inertia, mass, com, gravity, qidx, q, v, v_fixed, ws)
                out[b, s, 2 * n] = kv[0]
                out[b, s, 2 * n + 1] = kv[1]
                s += 1
                if m and step == k_to:  # (no step from here: λ of its own)
                    _stage(parent, jtype, axis, Rfix, pfix, inertia, gravity, qidx, damping, crow, c0, w2, ww, code, args, consts,
                           step * dt, q, v, u, tau, stack, k1, lam, pivot, ws, cws)
                    for a in range(m):
                        out[b, s - 1, 2 * n + 2 + a] = lam[a]
            if step == k_to:
                break
            t = step * dt
            ok = _stage(parent, jtype, axis, Rfix, pfix, inertia, gravity, qidx, damping, crow, c0, w2, ww, code, args, consts, t, q, v,
                        u, tau, stack, k1, lam, pivot, ws, cws)
            if m and s > first and keep[s - 1] == step:
                for a in range(m):
                    out[b, s - 1, 2 * n + 2 + a] = lam[a]
            for i in range(n):
                sq[i] = q[i] + h2 * v[i]
                sv[i] = v[i] + h2 * k1[i]
            ok = min(ok, _stage(parent, jtype, axis, Rfix, pfix, inertia, gravity, qidx, damping, crow, c0, w2, ww, code, args, consts,
                                t + h2, sq, sv, u, tau, stack, k2, lam, pivot, ws, cws))
            for i in range(n):
                sq[i] = q[i] + h2 * (v[i] + h2 * k1[i])
                sv[i] = v[i] + h2 * k2[i]
            ok = min(ok, _stage(parent, jtype, axis, Rfix, pfix, inertia, gravity, qidx, damping, crow, c0, w2, ww, code, args, consts,
                                t + h2, sq, sv, u, tau, stack, k3, lam, pivot, ws, cws))
            for i in range(n):
                sq[i] = q[i] + dt * (v[i] + h2 * k2[i])
                sv[i] = v[i] + dt * k3[i]
            ok = min(ok, _stage(parent, jtype, axis, Rfix, pfix, inertia, gravity, qidx, damping, crow, c0, w2, ww, code, args, consts,
                                t + dt, sq, sv, u, tau, stack, k4, lam, pivot, ws, cws))
            if ok < 0:
                status[b] = 1 if ok < -1.5 else 2
                tfail[b] = t
                break
            finite = True
            for i in range(n):
                v2 = v[i] + h2 * k1[i]
                v3 = v[i] + h2 * k2[i]
                v4 = v[i] + dt * k3[i]
                q[i] = q[i] + h6 * (v[i] + 2.0 * (v2 + v3) + v4)
                v[i] = v[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
                if not (math.isfinite(q[i]) and math.isfinite(v[i])):
                    finite = False
            if not finite:
                status[b] = 1
                tfail[b] = (step + 1) * dt
                break
        for i in range(n):
            Y0[b, i] = q[i]
            Y0[b, n + i] = v[i]
