"""Numeric functions of a derivation, compiled once per model; parameter values are arguments.

``lambdify`` with common-subexpression elimination turns the symbolic M(q, p), h(q, q̇, t, u, p) =
C q̇ + g + ∂D/∂q̇ − Q and the energies into numpy functions of the state and the parameter
vector p (:class:`NumericCore`, one per derivation). A :class:`NumericModel` binds one set of
parameter values to it, which costs nothing: moving a mass slider recompiles nothing.
Forward dynamics solves

.. math:: M(q)\\,\\ddot q = \\tau - h(q, \\dot q, t, u)

by a linear solve (never a symbolic inverse); inverse dynamics evaluates τ = M q̈ + h.

Two evaluation paths exist:

* the *straightforward* one (:meth:`NumericModel.accelerations`): lambdified M and h evaluated on
  arrays of states, then a batched ``np.linalg.solve`` (with the KKT system of a constrained
  model). It is the reference the fast path is tested against.
* the *kernel* (:meth:`NumericModel.kernel`): Python source lines that compute q̈ from scalar
  (or array) variables — the cse'd entries of M and h followed by an unrolled LDLᵀ solve
  ``M = L D Lᵀ`` whose pivots ``D_j > 0`` double as the positive-definiteness check. The
  generated loops of :mod:`.loops` paste these lines around an integrator's step, so a whole
  trajectory runs without per-step function calls or array allocations. The parameters are
  the loop's locals ``_pp{k}``; every product and sum of parameters alone (``2*l1*lc2*m2``,
  ``I1 + I2 + m1*lc1**2``) is folded into one constant ``_kc{j}`` computed once before the
  loop (:attr:`Kernel.pre`), so a step does the arithmetic of numbers-substituted code.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, overload

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.form import (
    DynamicsForm,
    constraint_functions,
    constraint_terms,
    form_of,
)
from lagrangelab.core.numeric.printing import (
    PIVOT_TOLERANCE,
    ChunkedNumPy,
    Printer,
    code_lines,
    fold_constants,
    ldl_lines,
    ldl_solve_lines,
    trig_of_sums,
)
from lagrangelab.core.symbolic.derivation import Derivation
from lagrangelab.core.symbolic.extensions import COORDINATES

__all__ = ["NumericCore", "NumericModel", "numeric_core", "compile_numeric", "constraint_terms", "Kernel",
           "code_lines", "constraint_functions", "fold_constants", "PIVOT_TOLERANCE"]

def _lambdify(args: list, expr: Any) -> Callable:
    return sp.lambdify(args, expr, modules="numpy", cse=True, printer=ChunkedNumPy({"fully_qualified_modules": True}))


class _Lazy:
    """A lambdified function built on its first call: a simulation needs K and V but not C,
    the evaluate route not the flat forms, so each pays only for what it uses."""

    __slots__ = ("_args", "_expr", "_f", "_lock")

    def __init__(self, args: list, expr: Any = None, *, build: Callable[[], Any] | None = None) -> None:
        """``expr``, or ``build()`` giving it on the first call (an expression the caller would
        otherwise build for nothing: h, C of a run on the recursive path)."""
        self._args, self._expr = args, (build if build is not None else (lambda: expr))
        self._f: Callable | None = None
        self._lock = threading.Lock()

    @property
    def built(self) -> bool:
        return self._f is not None

    def __call__(self, *values: Any) -> Any:
        f = self._f
        if f is None:
            with self._lock:  # one thread builds it; the others wait for that one
                f = self._f
                if f is None:
                    f = self._f = _lambdify(self._args, self._expr())
        return f(*values)


def _flat(values: Any, batch: int) -> np.ndarray:
    """Stack the outputs of a flat lambdified list into shape (batch, len(values))."""
    cols = [np.broadcast_to(np.asarray(v, dtype=float), (batch,)) for v in values]
    return np.stack(cols, axis=-1) if cols else np.zeros((batch, 0))


@dataclass
class Kernel:
    """Source lines computing accelerations ``_a0.._a{n-1}`` from stage variables.

    Reads ``_sq{i}`` (coordinates), ``_sv{i}`` (rates), ``_t`` (time), ``_u{j}`` (input values)
    and, when ``extra`` is set, ``_f{i}`` (an added generalized force). A non-positive pivot
    raises ``_Singular(_t, pivot)``, which the generated caller must define. ``pre`` reads
    only the parameters ``_pp{k}`` (the caller unpacks them from ``_P``) and computes the
    constants the lines use: it runs once per trajectory, before the loop.
    """

    lines: list[str]
    pre: list[str] = field(default_factory=list)
    #: lines computing the coordinate rates ``_qd{i}`` = (P(q) v)_i from ``_sq``, ``_sv``; None
    #: when the velocities are the rates themselves (v = q̇)
    rates: list[str] | None = None


@overload
def _bind(f: Callable, values: tuple[float, ...]) -> Callable: ...
@overload
def _bind(f: None, values: tuple[float, ...]) -> None: ...
@overload
def _bind(f: Callable | None, values: tuple[float, ...]) -> Callable | None: ...
def _bind(f: Callable | None, values: tuple[float, ...]) -> Callable | None:
    """``f(*state, *values)`` as a function of the state alone."""
    if f is None:
        return None
    return lambda *state: f(*state, *values)


@dataclass(eq=False)
class NumericCore:
    """The numeric functions of one derivation, with the parameter values as trailing arguments.

    Built once per derivation (:func:`numeric_core`); the generated-code kernels and the
    loops compiled from them (``compiled``) are cached here too, so they serve every parameter
    set of the model.
    """

    derivation: Derivation
    form: DynamicsForm
    n: int
    params: list[sp.Symbol]
    M: Callable
    h: Callable
    C: Callable
    g: Callable
    K: Callable
    V: Callable
    Mflat: Callable
    hflat: Callable
    input_direct: bool
    A: Callable | None = None
    Adq: Callable | None = None
    n_constraints: int = 0
    #: the constraint functions h(q) of the holonomic rows (zeros for the Pfaffian ones)
    H: Callable | None = None
    _kernels: dict[tuple[str, bool, bool, bool], Kernel] = field(default_factory=dict)
    compiled: dict[Any, Any] = field(default_factory=dict)
    #: the numba batch loops, apart: each costs seconds to compile, so the cheap loops that a
    #: stream of new inputs or gains fills ``compiled`` with never push one out
    compiled_batch: dict[Any, Any] = field(default_factory=dict)
    #: printed source for numba (:mod:`.native`'s modules, the energy code) and facts of the form
    #: that a simulation reads: apart from ``compiled``, whose loops they would push out
    sources: dict[Any, Any] = field(default_factory=dict)
    #: seconds the short single runs of each numba loop key spent in Python loops (loop_choice)
    short_run_seconds: dict[Any, float] = field(default_factory=dict)
    _vectors: dict[tuple[str, ...], Callable] = field(default_factory=dict)
    #: the dynamics' names of state expressions (state_names.dynamics_names), by controller symbols
    dynamics_names: dict[Any, Any] = field(default_factory=dict)
    #: the inverse-dynamics round trip's τ*(t) expressions, by trajectory and model values
    feed_forward: dict[Any, tuple] = field(default_factory=dict)
    _guard: threading.Lock = field(default_factory=threading.Lock, repr=False)
    _building: dict[Any, threading.Lock] = field(default_factory=dict, repr=False)

    def once(self, cache: dict[Any, Any], key: Any, build: Callable[[], Any], limit: int = 64) -> Any:
        """``cache[key]``, built by ``build()`` if missing, and by one thread only.

        Fifty students opening the same new model at once ask for the same kernel and loop;
        without this each request thread would run the same cse and compile, and all of them
        would wait for the sum. The others wait for the one build (a different key does not
        wait). A full cache (``limit`` entries) drops its oldest entry first.
        """
        hit = cache.get(key)
        if hit is not None:
            return hit
        with self._guard:
            lock = self._building.setdefault((id(cache), key), threading.Lock())
        with lock:
            hit = cache.get(key)
            if hit is None:
                hit = build()
                while len(cache) >= limit:
                    cache.pop(next(iter(cache)), None)
                cache[key] = hit
        with self._guard:
            self._building.pop((id(cache), key), None)
        return hit

    def code_symbols(self, q: str = "_sq", v: str = "_sv") -> dict[sp.Symbol, sp.Symbol]:
        """The names generated code uses: coordinates ``<q>{i}``, rates ``<v>{i}``, time ``_t``
        and parameters ``_pp{k}`` (read from ``_P``)."""
        f = self.form
        sub = {s: sp.Symbol(f"{q}{i}", real=True) for i, s in enumerate(f.q)}
        sub |= {s: sp.Symbol(f"{v}{i}", real=True) for i, s in enumerate(f.v)}
        sub[f.t] = sp.Symbol("_t", real=True)
        sub |= {p: sp.Symbol(f"_pp{k}", real=True) for k, p in enumerate(self.params)}
        return sub

    def built(self, *names: str) -> bool:
        """Whether the functions ``names`` (``"M"``, ``"C"``, …) are lambdified already, so that
        calling them does no sympy work (the event loop may then call them)."""
        return all(getattr(getattr(self, name), "built", True) for name in names)

    def vector_function(self, exprs: list[sp.Expr]) -> Callable:
        """``exprs`` of (q, v, t, p) lambdified once per expression list (a request's inputs
        are usually the same as the last one's), called with the parameters last."""
        f = self.form
        return self.once(self._vectors, tuple(map(sp.srepr, exprs)),
                         lambda: _lambdify(list(f.q) + list(f.v) + [f.t] + self.params, exprs))

    def vector_function_with(self, extra: list[sp.Symbol], exprs: list[sp.Expr]) -> Callable:
        """``exprs`` of (q, v, t, extra, u) at this core's parameter values, on arrays (B, ·):
        called as f(Q, V, T, X, U) → (B, len(exprs)); for the multipliers of a reduced form."""
        f = self.form
        args = list(f.q) + list(f.v) + [f.t] + list(extra) + list(f.inputs) + self.params
        fn = self.once(self._vectors, ("with",) + tuple(map(sp.srepr, extra + exprs)), lambda: _lambdify(args, exprs))

        def evaluate(Q: np.ndarray, V: np.ndarray, T: np.ndarray, X: np.ndarray, U: np.ndarray, pvals: tuple = ()) -> np.ndarray:
            return _flat(fn(*Q.T, *V.T, T, *X.T, *U.T, *pvals), Q.shape[0])

        return evaluate

    # ---- generated source -------------------------------------------------------------------
    def kernel(self, backend: str = "math", extra: bool = False, stabilized: bool = False, sums: bool | None = None) -> Kernel:
        """Source lines for q̈ = M⁻¹(τ + f − h) by an unrolled LDLᵀ factorisation.

        .. math:: D_j = M_{jj} - \\sum_{k<j} L_{jk}^2 D_k,\\quad
                  L_{ij} = \\Big(M_{ij} - \\sum_{k<j} L_{ik} L_{jk} D_k\\Big) / D_j

        then forward substitution L y = r, scaling z = D⁻¹ y and back substitution Lᵀ a = z.

        With constraints (M q̈ + h = τ + Aᵀλ, A q̈ + Ȧ q̇ = 0) the KKT system is solved by its
        Schur complement, reusing the factorisation of M:

        .. math:: y = M^{-1} r,\\; X = M^{-1} A^\\top,\\; (A X)\\,\\lambda = -\\dot A\\dot q - A y,
                  \\; \\ddot q = y + X\\lambda

        where A X = A M⁻¹ Aᵀ is factorised by LDLᵀ too (a non-positive pivot: dependent rows).
        ``stabilized`` adds Baumgarte's terms to the constraint rows (see
        :meth:`NumericModel.accelerations`), with 2ω and ω² read from ``_pp{p}``, ``_pp{p+1}``
        after the p parameters.
        """
        sums = backend == "numpy" if sums is None else sums
        return self.once(self._kernels, (backend, extra, stabilized, sums), lambda: self._kernel(backend, extra, stabilized, sums))

    def cached_kernel(self, backend: str = "math", extra: bool = False, stabilized: bool = False) -> Kernel | None:
        """:meth:`kernel` when it is built already, else None (builds nothing)."""
        return self._kernels.get((backend, extra, stabilized, backend == "numpy"))

    def _kernel(self, backend: str, extra: bool, stabilized: bool, sums: bool) -> Kernel:
        form, n, nq = self.form, len(self.form.v), self.n  # v̇ has n entries, q has nq
        sub: dict[Any, Any] = self.code_symbols()
        sub |= {s: sp.Symbol(f"_u{j}", real=True) for j, s in enumerate(form.inputs)}
        Mx = form.mass_matrix.xreplace(sub)
        hx = form.bias.xreplace(sub)
        targets = [f"_M{i}_{j}" for i in range(n) for j in range(i + 1)] + [f"_h{i}" for i in range(n)]
        exprs = [Mx[i, j] for i in range(n) for j in range(i + 1)] + [hx[i] for i in range(n)]
        c = self.n_constraints
        if c:
            assert form.constraint_matrix is not None and form.constraint_bias is not None
            Ax, Adqx = form.constraint_matrix.xreplace(sub), form.constraint_bias.xreplace(sub)
            targets += [f"_A{k}_{i}" for k in range(c) for i in range(n)] + [f"_b{k}" for k in range(c)]
            exprs += [Ax[k, i] for k in range(c) for i in range(n)] + [Adqx[k] for k in range(c)]
            if stabilized:
                assert form.constraint_functions is not None
                Hx = form.constraint_functions.xreplace(sub)
                targets += [f"_hc{k}" for k in range(c)]
                exprs += [Hx[k] for k in range(c)]
        exprs, consts = fold_constants([sp.sympify(e) for e in exprs], {sub[p] for p in self.params}, "_kc")
        pre = [f"{sym} = {Printer(backend)(val)}" for sym, val in consts]
        lines: list[str] = []
        if sums:
            exprs, lines = trig_of_sums(exprs, [sub[s] for s in form.q], backend)
        lines += code_lines(targets, exprs, backend, "_x")
        for i in range(n):
            r = f"_u{i} - _h{i}" if self.input_direct else f"-_h{i}"
            lines.append(f"_r{i} = {r}" + (f" + _f{i}" if extra else ""))
        lines += ldl_lines(n, "_M", "_L", "_D", backend)
        if not c:
            lines += ldl_solve_lines(n, "_L", "_D", [f"_r{i}" for i in range(n)], [f"_a{i}" for i in range(n)], "_y")
        else:
            lines += ldl_solve_lines(n, "_L", "_D", [f"_r{i}" for i in range(n)], [f"_p{i}" for i in range(n)], "_y")
            for k in range(c):
                lines += ldl_solve_lines(n, "_L", "_D", [f"_A{k}_{i}" for i in range(n)], [f"_X{k}_{i}" for i in range(n)], f"_Y{k}_")
            for k in range(c):
                for j in range(k + 1):
                    lines.append(f"_S{k}_{j} = " + " + ".join(f"_A{k}_{i}*_X{j}_{i}" for i in range(n)))
                stab = ""
                if stabilized:
                    w2, ww = f"_pp{len(self.params)}", f"_pp{len(self.params) + 1}"
                    stab = f" - {w2}*(" + " + ".join(f"_A{k}_{i}*_sv{i}" for i in range(n)) + f") - {ww}*_hc{k}"
                lines.append(f"_e{k} = -_b{k}{stab} - (" + " + ".join(f"_A{k}_{i}*_p{i}" for i in range(n)) + ")")
            lines += ldl_lines(c, "_S", "_P", "_E", backend)
            lines += ldl_solve_lines(c, "_P", "_E", [f"_e{k}" for k in range(c)], [f"_lam{k}" for k in range(c)], "_zs")
            for i in range(n):
                lines.append(f"_a{i} = _p{i}" + "".join(f" + _X{k}_{i}*_lam{k}" for k in range(c)))
        rates = None
        if form.rates is not None:
            rates = code_lines([f"_qd{i}" for i in range(nq)], list(form.rates.xreplace(sub)), backend, "_xr")
        return Kernel(lines=lines, pre=pre, rates=rates)



@dataclass(eq=False)
class NumericModel:
    """The numeric functions of one model at fixed parameter values (a view of its core)."""

    core: NumericCore
    params: dict[sp.Symbol, float]
    #: where its numba-compiled loops are kept (a :class:`.native.NativeCache`; None: in memory)
    native: Any = None
    pvals: tuple[float, ...] = field(init=False)
    #: facts of these parameter values that every run checks (:mod:`.starts`): found once
    facts: dict[Any, Any] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        c = self.core
        self.pvals = tuple(float(self.params[p]) for p in c.params)
        v = self.pvals
        self._M, self._h, self._C, self._g = _bind(c.M, v), _bind(c.h, v), _bind(c.C, v), _bind(c.g, v)
        self._K, self._V, self._Mflat, self._hflat = _bind(c.K, v), _bind(c.V, v), _bind(c.Mflat, v), _bind(c.hflat, v)
        self._A, self._Adq, self._H = _bind(c.A, v), _bind(c.Adq, v), _bind(c.H, v)

    @property
    def derivation(self) -> Derivation:
        return self.core.derivation

    @property
    def n(self) -> int:
        return self.core.n

    @property
    def input_direct(self) -> bool:
        return self.core.input_direct

    @property
    def n_constraints(self) -> int:
        return self.core.n_constraints

    @property
    def _compiled(self) -> dict[Any, Any]:
        """Generated loops, shared by every parameter set of the model (they take ``_P``)."""
        return self.core.compiled

    def kernel(self, backend: str = "math", extra: bool = False, stabilized: bool = False, sums: bool | None = None) -> Kernel:
        """The core's kernel (:meth:`NumericCore.kernel`); its code reads the parameters ``_pp{k}``."""
        return self.core.kernel(backend, extra, stabilized, sums)

    def constraint_matrices(self, Q: np.ndarray) -> np.ndarray:
        """A(q) for each row of ``Q`` (B, n) → (B, c, n)."""
        B, n = Q.shape
        assert self._A is not None, "a constrained model's"
        return _flat(self._A(*Q.T), B).reshape(B, self.n_constraints, n)

    def constraint_residuals(self, Q: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """How far states (rows of Q, V) are from satisfying the constraints: (B, c) twice.

        The first holds each constraint as the model states it, h_k(q) for a holonomic row and
        a_k(q)·q̇ for a Pfaffian one; the second A(q) q̇ for every row (for a holonomic one the
        rate ḣ_k). Both are zero along an exact motion.
        """
        A = self.constraint_matrices(Q)
        B = Q.shape[0]
        rate = np.einsum("bkn,bn->bk", A, V)
        assert self._H is not None, "a constrained model's"
        H = _flat(self._H(*Q.T), B)
        holonomic = np.array(self.core.form.holonomic, dtype=bool)
        return np.where(holonomic, H, rate), rate

    # ---- single states (the evaluate route) -----------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self._M(*q), dtype=float).reshape(self.n, self.n)

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.asarray(self._C(*q, *qd), dtype=float).reshape(self.n, self.n)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self._g(*q), dtype=float).reshape(self.n)

    def bias(self, q: np.ndarray, qd: np.ndarray, t: float = 0.0, u: np.ndarray | None = None) -> np.ndarray:
        """h = C q̇ + g + ∂D/∂q̇ − Q(q, q̇, t, u)."""
        u = np.zeros(self.n_inputs) if u is None else u
        return np.asarray(self._h(*q, *qd, t, *u), dtype=float).reshape(self.n)

    def kinetic_energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        return float(self._K(*q, *qd))

    def potential_energy(self, q: np.ndarray) -> float:
        return float(self._V(*q))

    def generalized_input(self, u: np.ndarray) -> np.ndarray:
        """τ from the input values (the inputs themselves when they act directly)."""
        if self.input_direct:
            return np.asarray(u, dtype=float).reshape(self.n)
        return np.zeros(self.n)

    def forward(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray, t: float = 0.0) -> np.ndarray:
        """q̈ = M⁻¹(τ − h)."""
        M = self.mass_matrix(q)
        rhs = self.generalized_input(u) - self.bias(q, qd, t, u)
        try:
            qdd = np.linalg.solve(M, rhs)
        except np.linalg.LinAlgError:
            raise ModelError("singular_mass_matrix", "The mass matrix is singular at this configuration.", "q") from None
        return qdd

    def inverse(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, t: float = 0.0, u: np.ndarray | None = None) -> np.ndarray:
        """τ = M q̈ + h."""
        return self.mass_matrix(q) @ qdd + self.bias(q, qd, t, u)

    # ---- arrays of states (shape (B, n)) ---------------------------------------------------
    @property
    def n_inputs(self) -> int:
        return len(self.core.form.inputs)

    @property
    def form(self) -> DynamicsForm:
        return self.core.form

    def mass_matrices(self, Q: np.ndarray) -> np.ndarray:
        """M(q) for each row of ``Q`` (B, n) → (B, n, n)."""
        B, n = Q.shape[0], len(self.core.form.v)
        return _flat(self._Mflat(*Q.T), B).reshape(B, n, n)

    def biases(self, T: np.ndarray, Q: np.ndarray, V: np.ndarray, U: np.ndarray) -> np.ndarray:
        """h(q, q̇, t, u) for each row → (B, n)."""
        B = Q.shape[0]
        return _flat(self._hflat(*Q.T, *V.T, np.broadcast_to(T, (B,)), *U.T), B)

    def coordinate_rates(self, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
        """q̇ = P(q) v for each row (B, n): the velocities themselves when v = q̇."""
        form = self.core.form
        if form.rates is None:
            return np.asarray(V, dtype=float)
        return self.state_values(list(form.rates), Q, V)

    def all_speeds(self, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
        """Every speed ν for each row: S(q) η when the state holds only Kane's independent
        speeds η, else the velocities themselves."""
        form = self.core.form
        if form.speeds is None:
            return np.asarray(V, dtype=float)
        return self.state_values(list(form.speeds), Q, V)

    def removed_multipliers(self, T: np.ndarray, Q: np.ndarray, V: np.ndarray, Vdot: np.ndarray, U: np.ndarray) -> np.ndarray:
        """λ(q, v, v̇, t, u) of constraints that the choice of speeds removed, per row (B, c)."""
        form = self.core.form
        assert form.v_dot is not None and form.multipliers is not None, "a form with removed constraints"
        f = self.core.vector_function_with(list(form.v_dot), list(form.multipliers))
        B = Q.shape[0]
        return f(Q, V, np.broadcast_to(np.asarray(T, dtype=float), (B,)), Vdot, U, self.pvals)

    def state_values(self, exprs: list, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
        """``exprs`` of (q, v) at the rows of Q, V (B, len(exprs)), at t = 0: lambdified once per
        expression list on the core, so a request or a scene tab compiles nothing."""
        f = self.core.vector_function(exprs)
        B = Q.shape[0]
        return _flat(f(*Q.T, *V.T, np.zeros(B), *self.pvals), B)

    def energies(self, Q: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(K, V) for each row: K = ½ q̇ᵀ M q̇ and the potential energy."""
        B = Q.shape[0]
        K = np.broadcast_to(np.asarray(self._K(*Q.T, *V.T), dtype=float), (B,))
        P = np.broadcast_to(np.asarray(self._V(*Q.T), dtype=float), (B,))
        return np.array(K), np.array(P)

    def accelerations(
        self,
        T: np.ndarray | float,
        Q: np.ndarray,
        V: np.ndarray,
        U: np.ndarray,
        F: np.ndarray | None = None,
        stabilization: float = 0.0,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """The straightforward forward dynamics on arrays: (q̈, λ) with shapes (B, n), (B, m).

        Unconstrained: :math:`M\\ddot q = \\tau(u) + f - h`. With constraints A(q) q̇ = 0 (or
        holonomic ones, A = ∂c/∂q) the KKT system

        .. math:: \\begin{bmatrix} M & -A^\\top \\\\ A & 0 \\end{bmatrix}
                  \\begin{bmatrix} \\ddot q \\\\ \\lambda \\end{bmatrix} =
                  \\begin{bmatrix} \\tau + f - h \\\\ -\\dot A \\dot q \\end{bmatrix}

        i.e. :math:`M\\ddot q + h = \\tau + A^\\top\\lambda` with :math:`A\\ddot q + \\dot A\\dot q = 0`.
        With ``stabilization`` ω > 0 (Baumgarte) the constraint rows become
        :math:`A\\ddot q + \\dot A\\dot q + 2\\omega A\\dot q + \\omega^2 h(q) = 0` (h = 0 for a Pfaffian
        row): a drift e = h(q) then obeys ë + 2ω ė + ω² e = 0 and decays, critically damped,
        instead of growing with the integrator's error; exact motions are unchanged.
        Raises ``ModelError('singular_mass_matrix')`` when M is not positive definite (Cholesky).
        """
        B, n = V.shape
        M = self.mass_matrices(Q)
        rhs = -self.biases(np.asarray(T, dtype=float), Q, V, U)
        if self.input_direct:
            rhs = rhs + U[:, :n]
        if F is not None:
            rhs = rhs + F
        try:
            np.linalg.cholesky(M)
        except np.linalg.LinAlgError:
            raise ModelError("singular_mass_matrix", "The mass matrix is singular (or not positive definite) at this configuration.", "q0") from None
        if not self.n_constraints:
            return np.linalg.solve(M, rhs[..., None])[..., 0], None
        m = self.n_constraints
        assert self._A is not None and self._Adq is not None and self._H is not None, "a constrained model's"
        A = _flat(self._A(*Q.T), B).reshape(B, m, n)
        b = -_flat(self._Adq(*Q.T, *V.T), B)
        if stabilization:
            w = float(stabilization)
            b = b - 2 * w * np.einsum("bkn,bn->bk", A, V) - w * w * _flat(self._H(*Q.T), B)
        K = np.zeros((B, n + m, n + m))
        K[:, :n, :n] = M
        K[:, :n, n:] = -np.swapaxes(A, 1, 2)
        K[:, n:, :n] = A
        try:
            sol = np.linalg.solve(K, np.concatenate([rhs, b], axis=1)[..., None])[..., 0]
        except np.linalg.LinAlgError:
            raise ModelError("singular_mass_matrix", "The constrained system is singular here: the constraint rows are dependent.", "model.constraints") from None
        return sol[:, :n], sol[:, n:]

def numeric_core(d: Derivation, form: str = COORDINATES) -> NumericCore:
    """The :class:`NumericCore` of ``d`` in the form called ``form`` (``.form.FORMS``: its
    coordinates, or the form an extension names, e.g. its speeds), built on first use and kept
    in ``d.compiled`` (its pickled form leaves it out; see ``Derivation.__getstate__``)."""
    key = form
    hit = d.compiled.get(key)
    if hit is None:
        with _CORE_GUARD:  # one core per derivation, even when two requests ask at once
            hit = d.compiled.get(key)
            if hit is None:
                hit = d.compiled[key] = _build_core(d, form_of(d, form))
    return hit


_CORE_GUARD = threading.Lock()


def compile_numeric(d: Derivation, params: dict[sp.Symbol, float], form: str = COORDINATES, native: Any = None) -> NumericModel:
    """The numeric model of ``d`` at the parameter values ``params`` (every parameter of the
    model; :meth:`.model.Model.defaults` gives them), in the form called ``form``. Only the
    first call per derivation and form compiles anything. ``native``: the
    :class:`.native.NativeCache` its numba loops are kept in (None: in memory only)."""
    return NumericModel(core=numeric_core(d, form), params=params, native=native)


def _build_core(d: Derivation, form: DynamicsForm) -> NumericCore:
    """M, h, C, g, K, V (and A, Ȧv, h(q) of a constrained model) of ``form`` as functions with
    the parameters as trailing arguments, each lambdified on its first use. C and g are the
    coordinate form's (the evaluate route's); the rest is the form's own.
    """
    P = list(form.params)
    q, v = list(form.q), list(form.v)
    u = list(form.inputs)
    M = form.mass_matrix
    A = Adq = H = None
    if form.constraint_matrix is not None:
        assert form.constraint_bias is not None and form.constraint_functions is not None
        A = _Lazy(q + P, list(form.constraint_matrix))
        Adq = _Lazy(q + v + P, list(form.constraint_bias))
        H = _Lazy(q + P, list(form.constraint_functions))
    qd = list(d.model.qd)
    return NumericCore(
        derivation=d,
        form=form,
        n=form.n,
        params=P,
        M=_Lazy(q + P, M),
        h=_Lazy(q + v + [form.t] + u + P, build=lambda: form.bias),
        C=_Lazy(q + qd + P, build=lambda: d.coriolis_matrix),
        g=_Lazy(q + P, d.gravity_vector),
        K=_Lazy(q + v + P, form.kinetic_energy),
        V=_Lazy(q + P, form.potential_energy),
        Mflat=_Lazy(q + P, list(M)),
        hflat=_Lazy(q + v + [form.t] + u + P, build=lambda: list(form.bias)),
        input_direct=form.input_direct,
        A=A,
        Adq=Adq,
        n_constraints=form.n_constraints,
        H=H,
    )


