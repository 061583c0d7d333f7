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


@_inline
def _transform(jtype, axis, Rfix, pfix, q, X, R, r):
    """X (6×6) of one body at its joint value q, from the parent's frame to the body's; R, r
    receive the body frame's rotation and offset in the parent's frame."""
    a0, a1, a2 = axis[0], axis[1], axis[2]
    if jtype == 1:
        c, s = math.cos(q), math.sin(q)
        k = 1.0 - c
        j00, j01, j02 = c + a0 * a0 * k, a0 * a1 * k - a2 * s, a0 * a2 * k + a1 * s
        j10, j11, j12 = a1 * a0 * k + a2 * s, c + a1 * a1 * k, a1 * a2 * k - a0 * s
        j20, j21, j22 = a2 * a0 * k - a1 * s, a2 * a1 * k + a0 * s, c + a2 * a2 * k
        for i in range(3):
            f0, f1, f2 = Rfix[i, 0], Rfix[i, 1], Rfix[i, 2]
            R[i, 0] = f0 * j00 + f1 * j10 + f2 * j20
            R[i, 1] = f0 * j01 + f1 * j11 + f2 * j21
            R[i, 2] = f0 * j02 + f1 * j12 + f2 * j22
            r[i] = pfix[i]
    else:
        for i in range(3):
            for j in range(3):
                R[i, j] = Rfix[i, j]
            r[i] = pfix[i] + (Rfix[i, 0] * a0 + Rfix[i, 1] * a1 + Rfix[i, 2] * a2) * q
    # E = Rᵀ on the diagonal blocks, −E [r]x below, 0 above
    for i in range(3):
        for j in range(3):
            e = R[j, i]
            X[i, j] = e
            X[i + 3, j + 3] = e
            X[i, j + 3] = 0.0
        # (−E [r]x)_ij = −Σ_k E_ik (r x)_kj, with [r]x e_j = r × e_j
        e0, e1, e2 = R[0, i], R[1, i], R[2, i]
        X[i + 3, 0] = -(e1 * r[2] - e2 * r[1])
        X[i + 3, 1] = -(e2 * r[0] - e0 * r[2])
        X[i + 3, 2] = -(e0 * r[1] - e1 * r[0])


@_inline
def _subspace(jtype, axis, S):
    for k in range(6):
        S[k] = 0.0
    off = 0 if jtype == 1 else 3
    for k in range(3):
        S[off + k] = axis[k]


@_inline
def _crm(v, m, out):
    """out = v ×ₘ m: (ω × m_ω, ω × m_v + v_v × m_ω)."""
    w0, w1, w2, u0, u1, u2 = v[0], v[1], v[2], v[3], v[4], v[5]
    out[0] = w1 * m[2] - w2 * m[1]
    out[1] = w2 * m[0] - w0 * m[2]
    out[2] = w0 * m[1] - w1 * m[0]
    out[3] = w1 * m[5] - w2 * m[4] + u1 * m[2] - u2 * m[1]
    out[4] = w2 * m[3] - w0 * m[5] + u2 * m[0] - u0 * m[2]
    out[5] = w0 * m[4] - w1 * m[3] + u0 * m[1] - u1 * m[0]


@_inline
def _crf(v, f, out):
    """out = v ×* f: (ω × f_n + v_v × f_f, ω × f_f)."""
    w0, w1, w2, u0, u1, u2 = v[0], v[1], v[2], v[3], v[4], v[5]
    out[0] = w1 * f[2] - w2 * f[1] + u1 * f[5] - u2 * f[4]
    out[1] = w2 * f[0] - w0 * f[2] + u2 * f[3] - u0 * f[5]
    out[2] = w0 * f[1] - w1 * f[0] + u0 * f[4] - u1 * f[3]
    out[3] = w1 * f[5] - w2 * f[4]
    out[4] = w2 * f[3] - w0 * f[5]
    out[5] = w0 * f[4] - w1 * f[3]


@_inline
def _mv(A, x, out):
    for i in range(6):
        s = 0.0
        for k in range(6):
            s += A[i, k] * x[k]
        out[i] = s


@_inline
def _xv(X, m, out):
    """out = X m for a motion transform X (its upper-right block is zero)."""
    for i in range(3):
        out[i] = X[i, 0] * m[0] + X[i, 1] * m[1] + X[i, 2] * m[2]
    for i in range(3, 6):
        s = 0.0
        for k in range(6):
            s += X[i, k] * m[k]
        out[i] = s


@_inline
def _xtf(X, f, out):
    """out = Xᵀ f (a force from the body's frame to its parent's)."""
    for i in range(3):
        s = 0.0
        for k in range(6):
            s += X[k, i] * f[k]
        out[i] = s
    for i in range(3, 6):
        out[i] = X[3, i] * f[3] + X[4, i] * f[4] + X[5, i] * f[5]


@_inline
def _add_congruence(X, A, T, out):
    """out += Xᵀ A X for a motion transform X and a symmetric A (T: a 6×6 scratch); the zero
    block of X skipped, the upper triangle computed and mirrored."""
    for i in range(6):
        for j in range(3):
            s = 0.0
            for k in range(6):
                s += A[i, k] * X[k, j]
            T[i, j] = s
        for j in range(3, 6):
            T[i, j] = A[i, 3] * X[3, j] + A[i, 4] * X[4, j] + A[i, 5] * X[5, j]
    for i in range(6):
        lo = 0 if i < 3 else 3
        for j in range(i, 6):
            s = 0.0
            for k in range(lo, 6):
                s += X[k, i] * T[k, j]
            out[i, j] += s
            if j != i:
                out[j, i] += s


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
    times the body's own Sᵀ I_i S (singular), else 1.0. ``ws``: :func:`workspace`."""
    M6, V6, S1, R3, r3 = ws
    nb = parent.shape[0]
    tmp, tmp2, base = V6[6 * nb], V6[6 * nb + 1], V6[6 * nb + 2]
    R, r = R3[nb], r3[nb]
    for i in range(nb):
        j = qidx[i]
        X, S, v, c = M6[i], V6[i], V6[nb + i], V6[2 * nb + i]
        _transform(jtype[i], axis[i], Rfix[i], pfix[i], q[j], X, R, r)
        _subspace(jtype[i], axis[i], S)
        p = parent[i]
        if p >= 0:
            _xv(X, V6[nb + p], tmp)
        else:
            for k in range(6):
                tmp[k] = 0.0
        for k in range(6):
            v[k] = tmp[k] + S[k] * qd[j]
            tmp2[k] = S[k] * qd[j]
        _crm(v, tmp2, c)
        IA = M6[nb + i]
        for a in range(6):
            for b in range(6):
                IA[a, b] = inertia[i, a, b]
        _mv(inertia[i], v, tmp)
        _crf(v, tmp, V6[3 * nb + i])
    status = 1.0
    Ia = M6[2 * nb]
    for i in range(nb - 1, -1, -1):
        j = qidx[i]
        S, IA, pA, U = V6[i], M6[nb + i], V6[3 * nb + i], V6[4 * nb + i]
        off = 0 if jtype[i] == 1 else 3
        ax0, ax1, ax2 = axis[i, 0], axis[i, 1], axis[i, 2]
        for k in range(6):  # U = I^A S, S = the axis in the angular (revolute) or linear part
            U[k] = IA[k, off] * ax0 + IA[k, off + 1] * ax1 + IA[k, off + 2] * ax2
        d = U[off] * ax0 + U[off + 1] * ax1 + U[off + 2] * ax2
        sp_ = pA[off] * ax0 + pA[off + 1] * ax1 + pA[off + 2] * ax2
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
                w = U[a] * inv
                for b in range(6):
                    Ia[a, b] = IA[a, b] - w * U[b]
            _mv(Ia, V6[2 * nb + i], tmp)
            for k in range(6):
                tmp[k] += pA[k] + U[k] * ui * inv
            _xtf(M6[i], tmp, tmp2)
            pP = V6[3 * nb + p]
            for k in range(6):
                pP[k] += tmp2[k]
            _add_congruence(M6[i], Ia, M6[2 * nb + 1], M6[nb + p])
    for k in range(3):
        base[k] = 0.0
        base[3 + k] = -gravity[k]
    for i in range(nb):
        j = qidx[i]
        p = parent[i]
        a, S, U, c = V6[5 * nb + i], V6[i], V6[4 * nb + i], V6[2 * nb + i]
        _xv(M6[i], V6[5 * nb + p] if p >= 0 else base, tmp)
        s = 0.0
        for k in range(6):
            a[k] = tmp[k] + c[k]
            s += U[k] * a[k]
        qdd[j] = (S1[nb + i] - s) / S1[i]
        for k in range(6):
            a[k] += S[k] * qdd[j]
    return status


@_jit
def aba_solve(parent, jtype, axis, qidx, b, x, ws):
    """x = M(q)⁻¹ b into ``x`` (indexed like q), for the q of the last :func:`aba` call on ``ws``
    (its X_i, U_i and pivots D_i; its v, c and u rows are reused as scratch)."""
    M6, V6, S1, _, _ = ws
    nb = parent.shape[0]
    tmp, tmp2 = V6[6 * nb], V6[6 * nb + 1]
    for i in range(nb):
        for k in range(6):
            V6[nb + i, k] = 0.0  # p^A of the force-only pass
    for i in range(nb - 1, -1, -1):
        off = 0 if jtype[i] == 1 else 3
        pA, U = V6[nb + i], V6[4 * nb + i]
        ui = S1[nb + i] = b[qidx[i]] - (pA[off] * axis[i, 0] + pA[off + 1] * axis[i, 1] + pA[off + 2] * axis[i, 2])
        p = parent[i]
        if p >= 0:
            w = ui / S1[i]
            for k in range(6):
                tmp[k] = pA[k] + U[k] * w
            _xtf(M6[i], tmp, tmp2)
            for k in range(6):
                V6[nb + p, k] += tmp2[k]
    for i in range(nb):
        p = parent[i]
        a, U = V6[2 * nb + i], V6[4 * nb + i]
        if p >= 0:
            _xv(M6[i], V6[2 * nb + p], a)
        else:
            for k in range(6):
                a[k] = 0.0
        s = 0.0
        for k in range(6):
            s += U[k] * a[k]
        xi = x[qidx[i]] = (S1[nb + i] - s) / S1[i]
        off = 0 if jtype[i] == 1 else 3
        for k in range(3):
            a[off + k] += axis[i, k] * xi


@_jit
def rnea(parent, jtype, axis, Rfix, pfix, inertia, gravity, qidx, q, qd, qdd, tau):
    """τ = M(q) q̈ + C q̇ + g(q) into ``tau`` (recursive Newton-Euler; no damping)."""
    nb = parent.shape[0]
    M6, V6, _, R3, r3 = workspace(nb)
    tmp, tmp2, base = V6[6 * nb], V6[6 * nb + 1], V6[6 * nb + 2]
    for k in range(3):
        base[k] = 0.0
        base[3 + k] = -gravity[k]
    for i in range(nb):
        j = qidx[i]
        X, S, v, a, f = M6[i], V6[i], V6[nb + i], V6[2 * nb + i], V6[3 * nb + i]
        _transform(jtype[i], axis[i], Rfix[i], pfix[i], q[j], X, R3[nb], r3[nb])
        _subspace(jtype[i], axis[i], S)
        p = parent[i]
        if p >= 0:
            _xv(X, V6[nb + p], v)
            _xv(X, V6[2 * nb + p], a)
        else:
            for k in range(6):
                v[k] = 0.0
            _xv(X, base, a)
        for k in range(6):
            v[k] += S[k] * qd[j]
            tmp2[k] = S[k] * qd[j]
        _crm(v, tmp2, tmp)
        for k in range(6):
            a[k] += tmp[k] + S[k] * qdd[j]
        _mv(inertia[i], a, f)
        _mv(inertia[i], v, tmp)
        _crf(v, tmp, tmp2)
        for k in range(6):
            f[k] += tmp2[k]
    for i in range(nb - 1, -1, -1):
        f = V6[3 * nb + i]
        s = 0.0
        for k in range(6):
            s += V6[i, k] * f[k]
        tau[qidx[i]] = s
        p = parent[i]
        if p >= 0:
            _xtf(M6[i], f, tmp)
            for k in range(6):
                V6[3 * nb + p, k] += tmp[k]


@_jit
def crba(parent, jtype, axis, Rfix, pfix, inertia, qidx, q, M):
    """M(q) into ``M`` (n×n) by the composite-rigid-body algorithm."""
    nb = parent.shape[0]
    M6, V6, _, R3, r3 = workspace(nb)
    Ic = np.empty((nb, 6, 6))
    F, tmp = V6[6 * nb], V6[6 * nb + 1]
    for i in range(nb):
        _transform(jtype[i], axis[i], Rfix[i], pfix[i], q[qidx[i]], M6[i], R3[nb], r3[nb])
        _subspace(jtype[i], axis[i], V6[i])
        for a in range(6):
            for b in range(6):
                Ic[i, a, b] = inertia[i, a, b]
    for i in range(nb - 1, -1, -1):
        p = parent[i]
        if p >= 0:
            _add_congruence(M6[i], Ic[i], M6[2 * nb + 1], Ic[p])
    for i in range(nb):
        _mv(Ic[i], V6[i], F)
        s = 0.0
        for k in range(6):
            s += V6[i, k] * F[k]
        M[qidx[i], qidx[i]] = s
        j = i
        while parent[j] >= 0:
            _xtf(M6[j], F, tmp)
            for k in range(6):
                F[k] = tmp[k]
            j = parent[j]
            s = 0.0
            for k in range(6):
                s += V6[j, k] * F[k]
            M[qidx[i], qidx[j]] = s
            M[qidx[j], qidx[i]] = s


@_jit
def energies(parent, jtype, axis, Rfix, pfix, inertia, mass, com, gravity, qidx, q, qd, v_fixed, ws):
    """(K, V): K = ½ Σ vᵢᵀ Iᵢ vᵢ, V = v_fixed − Σ mᵢ gᵀ (p_i + R_i c_i), world pose (R_i, p_i)."""
    M6, V6, _, R0, p0 = ws
    nb = parent.shape[0]
    X, tmp = M6[2 * nb], V6[6 * nb]
    R, r = M6[2 * nb + 1, :3, :3], V6[6 * nb + 1, :3]
    K = 0.0
    V = v_fixed
    for i in range(nb):
        j = qidx[i]
        v = V6[nb + i]
        _transform(jtype[i], axis[i], Rfix[i], pfix[i], q[j], X, R, r)
        p = parent[i]
        if p >= 0:
            _xv(X, V6[nb + p], v)
            for a in range(3):
                p0[i, a] = p0[p, a] + R0[p, a, 0] * r[0] + R0[p, a, 1] * r[1] + R0[p, a, 2] * r[2]
                for b in range(3):
                    R0[i, a, b] = R0[p, a, 0] * R[0, b] + R0[p, a, 1] * R[1, b] + R0[p, a, 2] * R[2, b]
        else:
            for k in range(6):
                v[k] = 0.0
            for a in range(3):
                p0[i, a] = r[a]
                for b in range(3):
                    R0[i, a, b] = R[a, b]
        off = 0 if jtype[i] == 1 else 3
        for k in range(3):
            v[off + k] += axis[i, k] * qd[j]
        _mv(inertia[i], v, tmp)
        for k in range(6):
            K += 0.5 * v[k] * tmp[k]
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
