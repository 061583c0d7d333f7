"""A tree's link frames and its bodies' poses, composed in a sparse polynomial ring over ℚ.

:func:`.tree.compose` multiplies the frames as sympy matrices and expands every entry:

.. math::

    {}^0R_c = {}^0R_p\\, R_{rpy}\\, R_a(q_j), \\quad p_c = p_p + {}^0R_p\\, \\mathrm{xyz}, \\quad
    \\omega_c = \\omega_p + {}^0R_p R_{rpy}\\, a\\, \\dot q_j, \\quad
    r = p + R\\, c, \\quad R_{body} = R\\, R_c, \\quad \\omega_b = R_c^T \\omega_{local}

(:mod:`.tree`). Each entry is an expanded polynomial in sin q_j, cos q_j, the prismatic q_j, the
rates and the symbols (and functions of them) in the constants, with rational coefficients. sympy
builds, flattens and expands each product as a tree; with an arbitrary axis's exact rational
rotations (coefficients of hundreds of digits) that was most of a 6-joint chain's import (4 s
CPU of 6). Here the same products are sums of dictionaries (:mod:`sympy.polys.rings`), and each
entry is read back once as the tree ``expand`` gives for it: ``Add`` of ``Mul(c, g^e, ...)``, like
terms combined, nothing reduced (sin² q stays, as ``expand`` leaves it). When a constant is no
such polynomial (a float, √2 of an exact π/4 turn, π, a division by a symbol) the frames are
composed by :func:`.tree.compose` as before.
"""

from __future__ import annotations

from typing import Any

import sympy as sp
from sympy.polys.domains import QQ
from sympy.polys.polyerrors import BasePolynomialError
from sympy.polys.rings import PolyElement, PolyRing, ring

from lagrangelab.core.model.tree import Link, Transform, axis_rotation, compose, rpy_matrix

__all__ = ["Pose", "frames_and_poses"]

#: a body's centre of mass r, orientation R R_c and body-frame angular velocity ω_b (all expanded)
Pose = tuple[sp.Matrix, sp.Matrix, sp.Matrix]
#: a matrix in the ring: (rows, cols, entries row by row)
_Mat = tuple[int, int, list[PolyElement]]


def frames_and_poses(links: list[Link], q: list[sp.Symbol], qd: list[sp.Symbol]) -> tuple[dict[str, Transform], dict[str, Pose]]:
    """Every link frame (:func:`.tree.compose`'s, the same trees) and the pose of every link with
    a mass: r = p + R c, R R_c, ω_b = R_cᵀ ω_local, with c and R_c its inertial's origin."""
    constants = _constants(links)
    field = _Field.build(constants, q, qd)
    if field is not None:
        try:
            return field.compose(links, q, qd)
        except (ValueError, BasePolynomialError):
            pass
    frames = compose(links, q, qd)
    poses = {}
    for lk in links:
        if lk.mass is not None:
            f, Rc = frames[lk.name], rpy_matrix(lk.com_rpy)
            poses[lk.name] = ((f.p + f.R * lk.com).applyfunc(sp.expand), (f.R * Rc).applyfunc(sp.expand),
                              (Rc.T * f.omega_local).applyfunc(sp.expand))
    return frames, poses


def _constants(links: list[Link]) -> list[sp.Matrix]:
    """The constant matrices the frames are made of: each joint's R_rpy, xyz and axis, each
    inertial's c and R_c."""
    out = []
    for lk in links:
        if lk.joint is not None:
            out += [rpy_matrix(lk.joint.rpy), lk.joint.xyz, lk.joint.axis]
        if lk.mass is not None:
            out += [lk.com, rpy_matrix(lk.com_rpy)]
    return out


class _Field:
    """The ring ℚ[generators] of one tree: sin q_j, cos q_j, q_j, q̇_j, then every symbol and
    function of symbols in the constants; sympy matrices in and out."""

    def __init__(self, gens: list[sp.Expr]) -> None:
        names = [f"x{k}" for k in range(len(gens))]
        self.R: PolyRing = ring(",".join(names), QQ)[0]
        self.meanings = gens
        self._to = dict(zip(gens, sp.symbols(names)))
        self._gen = dict(zip(gens, self.R.gens))
        self._powers: dict[tuple[int, int], sp.Expr] = {}

    @classmethod
    def build(cls, constants: list[sp.Matrix], q: list[sp.Symbol], qd: list[sp.Symbol]) -> _Field | None:
        """None when a constant holds a float (its text is kept as it is) or a number that is
        no rational (√2, π: ``expand`` may rewrite their products)."""
        symbols: set[sp.Expr] = set()
        functions: set[sp.Expr] = set()
        for M in constants:
            for e in M:
                if e.is_Rational:
                    continue
                if e.has(sp.Float) or any(not a.is_Rational for a in e.atoms(sp.Number, sp.NumberSymbol)):
                    return None
                symbols |= e.free_symbols
                functions |= e.atoms(sp.Function)
        gens = [*(sp.sin(x) for x in q), *(sp.cos(x) for x in q), *q, *qd]
        gens += sorted(functions, key=sp.default_sort_key) + sorted(symbols - set(gens), key=sp.default_sort_key)
        return cls(gens)

    def matrix(self, M: sp.Matrix) -> _Mat:
        """``M`` in the ring (a number, most entries of a frame's constants, made directly)."""
        ground, number = self.R.ground_new, QQ.from_sympy
        return M.rows, M.cols, [ground(number(e)) if e.is_Rational else self.R.from_expr(e.xreplace(self._to)) for e in M]

    def back(self, M: _Mat) -> sp.Matrix:
        """The sympy matrix of ``M``, each entry the tree ``sp.expand`` gives."""
        rows, cols, items = M
        return sp.Matrix(rows, cols, [self._expr(p) for p in items])

    def _expr(self, p: PolyElement) -> sp.Expr:
        power = self._power
        return sp.Add(*[sp.Mul(sp.Rational(c.numerator, c.denominator), *[power(i, e) for i, e in enumerate(mon) if e])
                        for mon, c in p.items()])

    def _power(self, i: int, e: int) -> sp.Expr:
        """g_i^e, made once (a frame's entries repeat their generators' powers thousands of times)."""
        hit = self._powers.get((i, e))
        if hit is None:
            hit = self._powers[i, e] = self.meanings[i] if e == 1 else self.meanings[i] ** e
        return hit

    def compose(self, links: list[Link], q: list[sp.Symbol], qd: list[sp.Symbol]) -> tuple[dict[str, Transform], dict[str, Pose]]:
        """:func:`.tree.compose` and the bodies' poses, every product in the ring."""
        rate = dict(zip(q, qd))
        zero = (3, 1, [self.R.zero] * 3)
        eye = self.matrix(sp.eye(3))
        mats: dict[str, tuple[_Mat, _Mat, _Mat, _Mat]] = {}
        for lk in links:
            if lk.parent is None:
                mats[lk.name] = (eye, zero, zero, zero)
                continue
            pR, pp, pw, pl = mats[lk.parent]
            j = lk.joint
            assert j is not None, f"link '{lk.name}' has a parent and no joint"
            Rrpy = self.matrix(rpy_matrix(j.rpy))
            R0 = _mul(pR, Rrpy)
            p, w, local = _add(pp, _mul(pR, self.matrix(j.xyz))), pw, _mul(_T(Rrpy), pl)
            R = R0
            if j.type == "revolute":
                Rj = self.matrix(axis_rotation(j.axis, j.coordinate))
                axis, rate_j = self.matrix(j.axis), self._gen[rate[j.coordinate]]
                R = _mul(R0, Rj)
                w = _add(w, _scaled(_mul(R0, axis), rate_j))
                local = _add(_mul(_T(Rj), local), _scaled(axis, rate_j))
            elif j.type == "prismatic":
                p = _add(p, _scaled(_mul(R0, self.matrix(j.axis)), self._gen[j.coordinate]))
            mats[lk.name] = (R, p, w, local)
        frames = {name: Transform(*(self.back(m) for m in ms)) for name, ms in mats.items()}
        poses = {}
        for lk in links:
            if lk.mass is not None:
                R, p, _, local = mats[lk.name]
                Rc = self.matrix(rpy_matrix(lk.com_rpy))
                poses[lk.name] = (self.back(_add(p, _mul(R, self.matrix(lk.com)))), self.back(_mul(R, Rc)),
                                  self.back(_mul(_T(Rc), local)))
        return frames, poses


def _mul(A: _Mat, B: _Mat) -> _Mat:
    n, k, a = A
    k2, m, b = B
    assert k == k2
    zero = a[0].ring.zero if a else b[0].ring.zero
    return n, m, [sum((a[i * k + t] * b[t * m + j] for t in range(k)), zero) for i in range(n) for j in range(m)]


def _add(A: _Mat, B: _Mat) -> _Mat:
    return A[0], A[1], [x + y for x, y in zip(A[2], B[2])]


def _scaled(A: _Mat, g: Any) -> _Mat:
    return A[0], A[1], [x * g for x in A[2]]


def _T(A: _Mat) -> _Mat:
    n, m, a = A
    return m, n, [a[i * m + j] for j in range(m) for i in range(n)]
