"""Recursive O(n) dynamics of a kinematic tree over arrays, written once and compiled by numba once.

The functions take a tree as arrays (:class:`.tree_model.TreeArrays`: parents, joint types
and axes, fixed placements, inertias), never as code, so numba compiles them once for every
model (``cache=True``: kept on disk beside this module, or in numba's user cache) and the first
run of any arm is fast. Spatial vectors are (ω, v) in each body's frame (Featherstone's
convention). Body i's frame is placed in its parent's by the fixed rotation R_i and offset p_i
and then moved by its joint: revolute about the unit axis a_i (R_i R_a(q)), prismatic along it
(offset p_i + R_i a_i q). With E = (R_i R_j)ᵀ and r the offset,

.. math:: {}^iX_{\\lambda(i)} = \\begin{bmatrix} E & 0 \\\\ -E[r]_\\times & E \\end{bmatrix},\\qquad
          S_i = (a_i, 0) \\text{ (revolute) or } (0, a_i) \\text{ (prismatic)}

* :func:`aba`: the articulated-body algorithm, q̈ = FD(q, q̇, τ) (Featherstone 2008, table 7.1):
  v_i = X v_λ + S q̇_i, c_i = v_i ×ₘ S q̇_i, p_i = v_i ×* I_i v_i; inwards U = I^A S,
  D = Sᵀ U, u = τ − Sᵀ p^A, I^A_λ += Xᵀ(I^A − U Uᵀ/D)X, p^A_λ += Xᵀ(p^A + I^a c + U u/D);
  outwards a_i = X a_λ + c_i, q̈_i = (u − Uᵀ a_i)/D, a_i += S q̈_i, from a_0 = −g.
* :func:`rnea`: τ = ID(q, q̇, q̈) by recursive Newton-Euler (h = ID(q, q̇, 0)).
* :func:`crba`: M(q) by the composite-rigid-body algorithm.
* :func:`energies`: K = ½ Σ vᵢᵀ Iᵢ vᵢ and V = −Σ mᵢ gᵀ r_ci (+ the part fixed to the world).
* :func:`aba_solve`: x = M⁻¹ b after an :func:`aba` call, from the articulated inertias it left
  in its workspace (I^A_i, U_i, D_i do not depend on q̇ or τ): ABA's passes with q̇ = 0, g = 0,
  τ = b, u_i = b_i − Sᵀ p^A_i, p^A_λ += Xᵀ(p^A_i + U_i u_i/D_i); a_i = X a_λ,
  x_i = (u_i − U_iᵀ a_i)/D_i, a_i += S x_i (O(n), a fraction of one ABA).
* :func:`eval_inputs`: the inputs u(t, q, q̇) from a postfix program (:mod:`.tree_inputs`).

The loops over these (a stage's q̈, under constant-row constraints with the KKT solve; the batch
acceleration; the RK4 loop) are in :mod:`.tree_loops`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["aba", "aba_solve", "rnea", "crba", "energies", "eval_inputs", "workspace"]

#: compiled on first use and kept in numba's disk cache, so once per machine for every model
_jit = njit(cache=True, nogil=True, error_model="numpy")
#: the small helpers, inlined where they are called (no call, no reference counting of views)
_inline = njit(cache=True, nogil=True, error_model="numpy", inline="always")


# The helpers index the workspace's arrays (``X[x]``: the 6×6 block x of a 3-D array, ``v[i]``:
# the row i of a 2-D one) rather than take views of them: a view is a reference-counted object
# in numba, and the counting of the few dozen a body takes per pass cost about as much as the
# arithmetic of the pass.

@_inline
def _transform(jtype, axis, Rfix, pfix, i, q, X, x, R, r):
    """X[x] (6×6) of body i at its joint value q, from the parent's frame to the body's; R, r
    receive the body frame's rotation and offset in the parent's frame."""
    a0, a1, a2 = axis[i, 0], axis[i, 1], axis[i, 2]
    if jtype[i] == 1:
        c, s = math.cos(q), math.sin(q)
        k = 1.0 - c
        j00, j01, j02 = c + a0 * a0 * k, a0 * a1 * k - a2 * s, a0 * a2 * k + a1 * s
        j10, j11, j12 = a1 * a0 * k + a2 * s, c + a1 * a1 * k, a1 * a2 * k - a0 * s
        j20, j21, j22 = a2 * a0 * k - a1 * s, a2 * a1 * k + a0 * s, c + a2 * a2 * k
        for a in range(3):
            f0, f1, f2 = Rfix[i, a, 0], Rfix[i, a, 1], Rfix[i, a, 2]
            R[a, 0] = f0 * j00 + f1 * j10 + f2 * j20
            R[a, 1] = f0 * j01 + f1 * j11 + f2 * j21
            R[a, 2] = f0 * j02 + f1 * j12 + f2 * j22
            r[a] = pfix[i, a]
    else:
        for a in range(3):
            for b in range(3):
                R[a, b] = Rfix[i, a, b]
            r[a] = pfix[i, a] + (Rfix[i, a, 0] * a0 + Rfix[i, a, 1] * a1 + Rfix[i, a, 2] * a2) * q
    # E = Rᵀ on the diagonal blocks, −E [r]x below, 0 above
    r0, r1, r2 = r[0], r[1], r[2]
    for a in range(3):
        for b in range(3):
            e = R[b, a]
            X[x, a, b] = e
            X[x, a + 3, b + 3] = e
            X[x, a, b + 3] = 0.0
        # (−E [r]x)_ab = −Σ_k E_ak (r x)_kb, with [r]x e_b = r × e_b
        e0, e1, e2 = R[0, a], R[1, a], R[2, a]
        X[x, a + 3, 0] = -(e1 * r2 - e2 * r1)
        X[x, a + 3, 1] = -(e2 * r0 - e0 * r2)
        X[x, a + 3, 2] = -(e0 * r1 - e1 * r0)


@_inline
def _subspace(jtype, axis, i, S, s):
    """S[s] = S_i: the axis in the angular (revolute) or the linear part (prismatic)."""
    for k in range(6):
        S[s, k] = 0.0
    off = 0 if jtype[i] == 1 else 3
    for k in range(3):
        S[s, off + k] = axis[i, k]


@_inline
def _crm(V, v, M, m, out, o):
    """out[o] = v ×ₘ m: (ω × m_ω, ω × m_v + v_v × m_ω) (rows v, m, o of V, M, out)."""
    w0, w1, w2, u0, u1, u2 = V[v, 0], V[v, 1], V[v, 2], V[v, 3], V[v, 4], V[v, 5]
    m0, m1, m2, m3, m4, m5 = M[m, 0], M[m, 1], M[m, 2], M[m, 3], M[m, 4], M[m, 5]
    out[o, 0] = w1 * m2 - w2 * m1
    out[o, 1] = w2 * m0 - w0 * m2
    out[o, 2] = w0 * m1 - w1 * m0
    out[o, 3] = w1 * m5 - w2 * m4 + u1 * m2 - u2 * m1
    out[o, 4] = w2 * m3 - w0 * m5 + u2 * m0 - u0 * m2
    out[o, 5] = w0 * m4 - w1 * m3 + u0 * m1 - u1 * m0


@_inline
def _crf(V, v, F, f, out, o):
    """out[o] = v ×* f: (ω × f_n + v_v × f_f, ω × f_f)."""
    w0, w1, w2, u0, u1, u2 = V[v, 0], V[v, 1], V[v, 2], V[v, 3], V[v, 4], V[v, 5]
    f0, f1, f2, f3, f4, f5 = F[f, 0], F[f, 1], F[f, 2], F[f, 3], F[f, 4], F[f, 5]
    out[o, 0] = w1 * f2 - w2 * f1 + u1 * f5 - u2 * f4
    out[o, 1] = w2 * f0 - w0 * f2 + u2 * f3 - u0 * f5
    out[o, 2] = w0 * f1 - w1 * f0 + u0 * f4 - u1 * f3
    out[o, 3] = w1 * f5 - w2 * f4
    out[o, 4] = w2 * f3 - w0 * f5
    out[o, 5] = w0 * f4 - w1 * f3


@_inline
def _mv(A, a, V, x, out, o):
    """out[o] = A[a] V[x] (6×6 times a 6-vector)."""
    for i in range(6):
        s = 0.0
        for k in range(6):
            s += A[a, i, k] * V[x, k]
        out[o, i] = s


@_inline
def _xv(X, x, M, m, out, o):
    """out[o] = X[x] M[m] for a motion transform X (its upper-right block is zero)."""
    for i in range(3):
        out[o, i] = X[x, i, 0] * M[m, 0] + X[x, i, 1] * M[m, 1] + X[x, i, 2] * M[m, 2]
    for i in range(3, 6):
        s = 0.0
        for k in range(6):
            s += X[x, i, k] * M[m, k]
        out[o, i] = s


@_inline
def _xtf(X, x, F, f, out, o):
    """out[o] = X[x]ᵀ F[f] (a force from the body's frame to its parent's)."""
    for i in range(3):
        s = 0.0
        for k in range(6):
            s += X[x, k, i] * F[f, k]
        out[o, i] = s
    for i in range(3, 6):
        out[o, i] = X[x, 3, i] * F[f, 3] + X[x, 4, i] * F[f, 4] + X[x, 5, i] * F[f, 5]


@_inline
def _add_congruence(X, x, A, a, T, t, out, o):
    """out[o] += X[x]ᵀ A[a] X[x] for a motion transform X and a symmetric A (T[t]: a 6×6
    scratch); the zero block of X skipped, the upper triangle computed and mirrored."""
    for i in range(6):
        for j in range(3):
            s = 0.0
            for k in range(6):
                s += A[a, i, k] * X[x, k, j]
            T[t, i, j] = s
        for j in range(3, 6):
            T[t, i, j] = A[a, i, 3] * X[x, 3, j] + A[a, i, 4] * X[x, 4, j] + A[a, i, 5] * X[x, 5, j]
    for i in range(6):
        lo = 0 if i < 3 else 3
        for j in range(i, 6):
            s = 0.0
            for k in range(lo, 6):
                s += X[x, k, i] * T[t, k, j]
            out[o, i, j] += s
            if j != i:
                out[o, j, i] += s


@_jit
def workspace(nb):
    """The scratch arrays of the kernels for ``nb`` bodies, allocated once per loop: 6×6 blocks
    (X_i, I^A_i, two scratch), 6-vectors (S, v, c, p^A, U, a per body, three scratch), scalars
    (D, u per body), the world poses (R, p per body, one scratch each)."""
    return (np.empty((2 * nb + 2, 6, 6)), np.empty((6 * nb + 3, 6)), np.empty(2 * nb),
            np.empty((nb + 1, 3, 3)), np.empty((nb + 1, 3)))


@_jit
def aba(parent, jtype, axis, Rfix, pfix, inertia, gravity, qidx, q, qd, tau, qdd, pivot, ws):
    """q̈ = FD(q, q̇, τ) into ``qdd``; returns −1.0 when a pivot D_i is not above ``pivot``
    times the body's own Sᵀ I_i S (singular), else 1.0. ``ws``: :func:`workspace` (rows of M6:
    X_i at i, I^A_i at nb + i, scratch at 2nb, 2nb + 1; of V6: S_i, v_i, c_i, p^A_i, U_i, a_i at
    i, nb + i, ..., 5nb + i, scratch at 6nb, 6nb + 1 and a_0 = −g at 6nb + 2)."""
    M6, V6, S1, R3, r3 = ws
    nb = parent.shape[0]
    t1, t2, g0 = 6 * nb, 6 * nb + 1, 6 * nb + 2
    R, r = R3[nb], r3[nb]
    for i in range(nb):
        j = qidx[i]
        _transform(jtype, axis, Rfix, pfix, i, q[j], M6, i, R, r)
        _subspace(jtype, axis, i, V6, i)
        p = parent[i]
        v = nb + i
        if p >= 0:
            _xv(M6, i, V6, nb + p, V6, v)
        else:
            for k in range(6):
                V6[v, k] = 0.0
        w = qd[j]
        for k in range(6):
            V6[t2, k] = V6[i, k] * w
            V6[v, k] += V6[t2, k]
        _crm(V6, v, V6, t2, V6, 2 * nb + i)  # c_i = v_i ×ₘ S q̇_i
        for a in range(6):
            for b in range(6):
                M6[nb + i, a, b] = inertia[i, a, b]
        _mv(inertia, i, V6, v, V6, t1)
        _crf(V6, v, V6, t1, V6, 3 * nb + i)  # p_i = v_i ×* I_i v_i
    status = 1.0
    ia, tt = 2 * nb, 2 * nb + 1
    for i in range(nb - 1, -1, -1):
        j = qidx[i]
        IA, pA, U = nb + i, 3 * nb + i, 4 * nb + i
        off = 0 if jtype[i] == 1 else 3
        ax0, ax1, ax2 = axis[i, 0], axis[i, 1], axis[i, 2]
        for k in range(6):  # U = I^A S, S = the axis in the angular (revolute) or linear part
            V6[U, k] = M6[IA, k, off] * ax0 + M6[IA, k, off + 1] * ax1 + M6[IA, k, off + 2] * ax2
        d = V6[U, off] * ax0 + V6[U, off + 1] * ax1 + V6[U, off + 2] * ax2
        sp_ = V6[pA, off] * ax0 + V6[pA, off + 1] * ax1 + V6[pA, off + 2] * ax2
        own = 0.0
        for k in range(3):
            own += axis[i, k] * (inertia[i, off + k, off] * ax0 + inertia[i, off + k, off + 1] * ax1 + inertia[i, off + k, off + 2] * ax2)
        if not d > pivot * max(own, 1e-300):
            status = -1.0
            d = max(d, 1e-300)
        S1[i] = d
        ui = S1[nb + i] = tau[j] - sp_
        p = parent[i]
        if p >= 0:
            inv = 1.0 / d
            for a in range(6):
                w = V6[U, a] * inv
                for b in range(6):
                    M6[ia, a, b] = M6[IA, a, b] - w * V6[U, b]
            _mv(M6, ia, V6, 2 * nb + i, V6, t1)
            for k in range(6):
                V6[t1, k] += V6[pA, k] + V6[U, k] * ui * inv
            _xtf(M6, i, V6, t1, V6, t2)
            for k in range(6):
                V6[3 * nb + p, k] += V6[t2, k]
            _add_congruence(M6, i, M6, ia, M6, tt, M6, nb + p)
    for k in range(3):
        V6[g0, k] = 0.0
        V6[g0, 3 + k] = -gravity[k]
    for i in range(nb):
        j = qidx[i]
        p = parent[i]
        a, U, c = 5 * nb + i, 4 * nb + i, 2 * nb + i
        _xv(M6, i, V6, 5 * nb + p if p >= 0 else g0, V6, a)
        s = 0.0
        for k in range(6):
            V6[a, k] += V6[c, k]
            s += V6[U, k] * V6[a, k]
        x = qdd[j] = (S1[nb + i] - s) / S1[i]
        for k in range(6):
            V6[a, k] += V6[i, k] * x
    return status


@_jit
def aba_solve(parent, jtype, axis, qidx, B, bi, X, xi, ws):
    """X[xi] = M(q)⁻¹ B[bi] (indexed like q), for the q of the last :func:`aba` call on ``ws``
    (its X_i, U_i and pivots D_i; its v, c and u rows are reused as scratch)."""
    M6, V6, S1, _, _ = ws
    nb = parent.shape[0]
    t1, t2 = 6 * nb, 6 * nb + 1
    for i in range(nb):
        for k in range(6):
            V6[nb + i, k] = 0.0  # p^A of the force-only pass
    for i in range(nb - 1, -1, -1):
        off = 0 if jtype[i] == 1 else 3
        pA, U = nb + i, 4 * nb + i
        ui = S1[nb + i] = B[bi, qidx[i]] - (V6[pA, off] * axis[i, 0] + V6[pA, off + 1] * axis[i, 1] + V6[pA, off + 2] * axis[i, 2])
        p = parent[i]
        if p >= 0:
            w = ui / S1[i]
            for k in range(6):
                V6[t1, k] = V6[pA, k] + V6[U, k] * w
            _xtf(M6, i, V6, t1, V6, t2)
            for k in range(6):
                V6[nb + p, k] += V6[t2, k]
    for i in range(nb):
        p = parent[i]
        a, U = 2 * nb + i, 4 * nb + i
        if p >= 0:
            _xv(M6, i, V6, 2 * nb + p, V6, a)
        else:
            for k in range(6):
                V6[a, k] = 0.0
        s = 0.0
        for k in range(6):
            s += V6[U, k] * V6[a, k]
        x = X[xi, qidx[i]] = (S1[nb + i] - s) / S1[i]
        off = 0 if jtype[i] == 1 else 3
        for k in range(3):
            V6[a, off + k] += axis[i, k] * x


@_jit
def rnea(parent, jtype, axis, Rfix, pfix, inertia, gravity, qidx, q, qd, qdd, tau):
    """τ = M(q) q̈ + C q̇ + g(q) into ``tau`` (recursive Newton-Euler; no damping)."""
    nb = parent.shape[0]
    M6, V6, _, R3, r3 = workspace(nb)
    t1, t2, g0 = 6 * nb, 6 * nb + 1, 6 * nb + 2
    for k in range(3):
        V6[g0, k] = 0.0
        V6[g0, 3 + k] = -gravity[k]
    for i in range(nb):
        j = qidx[i]
        v, a, f = nb + i, 2 * nb + i, 3 * nb + i
        _transform(jtype, axis, Rfix, pfix, i, q[j], M6, i, R3[nb], r3[nb])
        _subspace(jtype, axis, i, V6, i)
        p = parent[i]
        if p >= 0:
            _xv(M6, i, V6, nb + p, V6, v)
            _xv(M6, i, V6, 2 * nb + p, V6, a)
        else:
            for k in range(6):
                V6[v, k] = 0.0
            _xv(M6, i, V6, g0, V6, a)
        for k in range(6):
            V6[v, k] += V6[i, k] * qd[j]
            V6[t2, k] = V6[i, k] * qd[j]
        _crm(V6, v, V6, t2, V6, t1)
        for k in range(6):
            V6[a, k] += V6[t1, k] + V6[i, k] * qdd[j]
        _mv(inertia, i, V6, a, V6, f)
        _mv(inertia, i, V6, v, V6, t1)
        _crf(V6, v, V6, t1, V6, t2)
        for k in range(6):
            V6[f, k] += V6[t2, k]
    for i in range(nb - 1, -1, -1):
        f = 3 * nb + i
        s = 0.0
        for k in range(6):
            s += V6[i, k] * V6[f, k]
        tau[qidx[i]] = s
        p = parent[i]
        if p >= 0:
            _xtf(M6, i, V6, f, V6, t1)
            for k in range(6):
                V6[3 * nb + p, k] += V6[t1, k]


@_jit
def crba(parent, jtype, axis, Rfix, pfix, inertia, qidx, q, M):
    """M(q) into ``M`` (n×n) by the composite-rigid-body algorithm."""
    nb = parent.shape[0]
    M6, V6, _, R3, r3 = workspace(nb)
    Ic = np.empty((nb, 6, 6))
    F, tmp = 6 * nb, 6 * nb + 1
    for i in range(nb):
        _transform(jtype, axis, Rfix, pfix, i, q[qidx[i]], M6, i, R3[nb], r3[nb])
        _subspace(jtype, axis, i, V6, i)
        for a in range(6):
            for b in range(6):
                Ic[i, a, b] = inertia[i, a, b]
    for i in range(nb - 1, -1, -1):
        p = parent[i]
        if p >= 0:
            _add_congruence(M6, i, Ic, i, M6, 2 * nb + 1, Ic, p)
    for i in range(nb):
        _mv(Ic, i, V6, i, V6, F)
        s = 0.0
        for k in range(6):
            s += V6[i, k] * V6[F, k]
        M[qidx[i], qidx[i]] = s
        j = i
        while parent[j] >= 0:
            _xtf(M6, j, V6, F, V6, tmp)
            for k in range(6):
                V6[F, k] = V6[tmp, k]
            j = parent[j]
            s = 0.0
            for k in range(6):
                s += V6[j, k] * V6[F, k]
            M[qidx[i], qidx[j]] = s
            M[qidx[j], qidx[i]] = s


@_jit
def energies(parent, jtype, axis, Rfix, pfix, inertia, mass, com, gravity, qidx, q, qd, v_fixed, ws):
    """(K, V): K = ½ Σ vᵢᵀ Iᵢ vᵢ, V = v_fixed − Σ mᵢ gᵀ (p_i + R_i c_i), world pose (R_i, p_i)."""
    M6, V6, _, R0, p0 = ws
    nb = parent.shape[0]
    X, tmp = 2 * nb, 6 * nb
    R, r = M6[2 * nb + 1, :3, :3], V6[6 * nb + 1, :3]
    K = 0.0
    V = v_fixed
    for i in range(nb):
        j = qidx[i]
        v = nb + i
        _transform(jtype, axis, Rfix, pfix, i, q[j], M6, X, R, r)
        p = parent[i]
        if p >= 0:
            _xv(M6, X, V6, nb + p, V6, v)
            for a in range(3):
                p0[i, a] = p0[p, a] + R0[p, a, 0] * r[0] + R0[p, a, 1] * r[1] + R0[p, a, 2] * r[2]
                for b in range(3):
                    R0[i, a, b] = R0[p, a, 0] * R[0, b] + R0[p, a, 1] * R[1, b] + R0[p, a, 2] * R[2, b]
        else:
            for k in range(6):
                V6[v, k] = 0.0
            for a in range(3):
                p0[i, a] = r[a]
                for b in range(3):
                    R0[i, a, b] = R[a, b]
        off = 0 if jtype[i] == 1 else 3
        for k in range(3):
            V6[v, off + k] += axis[i, k] * qd[j]
        _mv(inertia, i, V6, v, V6, tmp)
        for k in range(6):
            K += 0.5 * V6[v, k] * V6[tmp, k]
        for a in range(3):
            rc = p0[i, a] + R0[i, a, 0] * com[i, 0] + R0[i, a, 1] * com[i, 1] + R0[i, a, 2] * com[i, 2]
            V -= mass[i] * gravity[a] * rc
    return K, V


@_jit
def eval_inputs(code, args, consts, n, t, q, qd, u, stack):
    """u = the inputs' postfix program (:mod:`.tree_inputs`) at (t, q, q̇)."""
    sp_ = 0
    for k in range(code.shape[0]):
        op = code[k]
        arg = args[k]
        if op == 0:
            stack[sp_] = consts[arg]
            sp_ += 1
        elif op == 1:
            stack[sp_] = q[arg] if arg < n else (qd[arg - n] if arg < 2 * n else t)
            sp_ += 1
        elif op == 2 or op == 3:
            x = stack[sp_ - arg]
            for m in range(sp_ - arg + 1, sp_):
                x = x + stack[m] if op == 2 else x * stack[m]
            sp_ -= arg
            stack[sp_] = x
            sp_ += 1
        elif op == 4:
            b = stack[sp_ - 2]
            e = stack[sp_ - 1]
            sp_ -= 1
            stack[sp_ - 1] = b ** e if (b >= 0.0 or e == math.floor(e)) else math.nan
        elif op == 30:
            y = stack[sp_ - 2]
            x = stack[sp_ - 1]
            sp_ -= 1
            stack[sp_ - 1] = math.atan2(y, x)
        elif op == 40:
            sp_ -= 1
            u[arg] = stack[sp_]
        else:
            x = stack[sp_ - 1]
            if op == 10:
                x = math.sin(x)
            elif op == 11:
                x = math.cos(x)
            elif op == 12:
                x = math.tan(x)
            elif op == 13:
                x = math.exp(x)
            elif op == 14:
                x = math.log(x) if x > 0.0 else (-math.inf if x == 0.0 else math.nan)
            elif op == 15:
                x = abs(x)
            elif op == 16:
                x = math.tanh(x)
            elif op == 17:
                x = math.sinh(x)
            elif op == 18:
                x = math.cosh(x)
            elif op == 19:
                x = math.asin(x) if -1.0 <= x <= 1.0 else math.nan
            elif op == 20:
                x = math.acos(x) if -1.0 <= x <= 1.0 else math.nan
            elif op == 21:
                x = math.atan(x)
            elif op == 22:
                x = (x > 0.0) - (x < 0.0) if x == x else math.nan
            stack[sp_ - 1] = x
