"""Numeric functions of a derivation, compiled once per model and parameter set.

``lambdify`` with common-subexpression elimination turns the symbolic M(q), h(q, q̇, t, u) =
C q̇ + g + ∂D/∂q̇ − Q and the energies into numpy functions. Forward dynamics solves

.. math:: M(q)\\,\\ddot q = \\tau - h(q, \\dot q, t, u)

by a linear solve (never a symbolic inverse); inverse dynamics evaluates τ = M q̈ + h.

Two evaluation paths exist:

* the *straightforward* one (:meth:`NumericModel.accelerations`): lambdified M and h evaluated on
  arrays of states, then a batched ``np.linalg.solve`` (with the KKT system of a constrained
  model). It is the reference the fast path is tested against.
* the *kernel* (:meth:`NumericModel.kernel`): Python source lines that compute q̈ from scalar
  (or array) variables — the cse'd entries of M and h followed by an unrolled LDLᵀ solve
  ``M = L D Lᵀ`` whose pivots ``D_j > 0`` double as the positive-definiteness check. The
  integrators in :mod:`.integrators` paste these lines into one generated loop, so a whole
  trajectory runs without per-step function calls or array allocations.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import sympy as sp
from sympy.printing.numpy import NumPyPrinter
from sympy.printing.pycode import PythonCodePrinter

from .derivation import Derivation
from .errors import ModelError

__all__ = ["NumericModel", "compile_numeric", "constraint_terms", "Kernel", "code_lines", "PIVOT_TOLERANCE"]

#: LDLᵀ pivots at or below this fraction of the diagonal entry count as singular.
PIVOT_TOLERANCE = 1e-12


def _lambdify(args: list, expr: Any) -> Callable:
    return sp.lambdify(args, expr, modules="numpy", cse=True)


def _flat(values: Any, batch: int) -> np.ndarray:
    """Stack the outputs of a flat lambdified list into shape (batch, len(values))."""
    cols = [np.broadcast_to(np.asarray(v, dtype=float), (batch,)) for v in values]
    return np.stack(cols, axis=-1) if cols else np.zeros((batch, 0))


class _Printer:
    """Prints sympy expressions as Python source for the ``math`` or ``numpy`` namespace."""

    def __init__(self, backend: str) -> None:
        if backend == "math":
            self._p = PythonCodePrinter({"fully_qualified_modules": True})
        elif backend == "numpy":
            self._p = NumPyPrinter({"fully_qualified_modules": True})
        else:  # pragma: no cover - programming error
            raise AssertionError(backend)

    def __call__(self, expr: Any) -> str:
        return self._p.doprint(expr)


def code_lines(
    targets: list[str], exprs: list[sp.Expr], backend: str, prefix: str
) -> list[str]:
    """``target = <code>`` lines computing ``exprs`` with shared subexpressions ``<prefix>N``."""
    printer = _Printer(backend)
    reps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols(prefix))
    lines = [f"{sym} = {printer(val)}" for sym, val in reps]
    lines += [f"{tgt} = {printer(val)}" for tgt, val in zip(targets, reduced)]
    return lines


@dataclass
class Kernel:
    """Source lines computing accelerations ``_a0.._a{n-1}`` from stage variables.

    Reads ``_sq{i}`` (coordinates), ``_sv{i}`` (rates), ``_t`` (time), ``_u{j}`` (input values)
    and, when ``extra`` is set, ``_f{i}`` (an added generalized force). A non-positive pivot
    raises ``_Singular(_t, pivot)``, which the generated caller must define.
    """

    lines: list[str]
    uses_inputs: bool


@dataclass
class NumericModel:
    """Compiled numeric functions of one model at fixed parameter values."""

    derivation: Derivation
    params: dict[sp.Symbol, float]
    n: int
    _M: Callable
    _h: Callable
    _C: Callable
    _g: Callable
    _K: Callable
    _V: Callable
    input_direct: bool
    _Mflat: Callable | None = None
    _hflat: Callable | None = None
    _A: Callable | None = None
    _Adq: Callable | None = None
    n_constraints: int = 0
    _kernels: dict[tuple[str, bool], Kernel] = field(default_factory=dict)
    _compiled: dict[Any, Any] = field(default_factory=dict)

    # ---- single states (the evaluate route) -----------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self._M(*q), dtype=float).reshape(self.n, self.n)

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.asarray(self._C(*q, *qd), dtype=float).reshape(self.n, self.n)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self._g(*q), dtype=float).reshape(self.n)

    def bias(self, q: np.ndarray, qd: np.ndarray, t: float = 0.0, u: np.ndarray | None = None) -> np.ndarray:
        """h = C q̇ + g + ∂D/∂q̇ − Q(q, q̇, t, u)."""
        u = np.zeros(len(self.derivation.model.inputs)) if u is None else u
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
        return len(self.derivation.model.inputs)

    def mass_matrices(self, Q: np.ndarray) -> np.ndarray:
        """M(q) for each row of ``Q`` (B, n) → (B, n, n)."""
        B, n = Q.shape
        return _flat(self._Mflat(*Q.T), B).reshape(B, n, n)

    def biases(self, T: np.ndarray, Q: np.ndarray, V: np.ndarray, U: np.ndarray) -> np.ndarray:
        """h(q, q̇, t, u) for each row → (B, n)."""
        B = Q.shape[0]
        return _flat(self._hflat(*Q.T, *V.T, np.broadcast_to(T, (B,)), *U.T), B)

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
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """The straightforward forward dynamics on arrays: (q̈, λ) with shapes (B, n), (B, m).

        Unconstrained: :math:`M\\ddot q = \\tau(u) + f - h`. With constraints A(q) q̇ = 0 (or
        holonomic ones, A = ∂c/∂q) the KKT system

        .. math:: \\begin{bmatrix} M & -A^\\top \\\\ A & 0 \\end{bmatrix}
                  \\begin{bmatrix} \\ddot q \\\\ \\lambda \\end{bmatrix} =
                  \\begin{bmatrix} \\tau + f - h \\\\ -\\dot A \\dot q \\end{bmatrix}

        i.e. :math:`M\\ddot q + h = \\tau + A^\\top\\lambda` with :math:`A\\ddot q + \\dot A\\dot q = 0`.
        Raises ``ModelError('singular_mass_matrix')`` when M is not positive definite (Cholesky).
        """
        B, n = Q.shape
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
        A = _flat(self._A(*Q.T), B).reshape(B, m, n)
        b = -_flat(self._Adq(*Q.T, *V.T), B)
        K = np.zeros((B, n + m, n + m))
        K[:, :n, :n] = M
        K[:, :n, n:] = -np.swapaxes(A, 1, 2)
        K[:, n:, :n] = A
        try:
            sol = np.linalg.solve(K, np.concatenate([rhs, b], axis=1)[..., None])[..., 0]
        except np.linalg.LinAlgError:
            raise ModelError("singular_mass_matrix", "The constrained system is singular here: the constraint rows are dependent.", "model.constraints") from None
        return sol[:, :n], sol[:, n:]

    # ---- generated source -------------------------------------------------------------------
    def kernel(self, backend: str = "math", extra: bool = False) -> Kernel:
        """Source lines for q̈ = M⁻¹(τ + f − h) by an unrolled LDLᵀ factorisation.

        .. math:: D_j = M_{jj} - \\sum_{k<j} L_{jk}^2 D_k,\\quad
                  L_{ij} = \\Big(M_{ij} - \\sum_{k<j} L_{ik} L_{jk} D_k\\Big) / D_j

        then forward substitution L y = r, scaling z = D⁻¹ y and back substitution Lᵀ a = z.

        With constraints (M q̈ + h = τ + Aᵀλ, A q̈ + Ȧ q̇ = 0) the KKT system is solved by its
        Schur complement, reusing the factorisation of M:

        .. math:: y = M^{-1} r,\\; X = M^{-1} A^\\top,\\; (A X)\\,\\lambda = -\\dot A\\dot q - A y,
                  \\; \\ddot q = y + X\\lambda

        where A X = A M⁻¹ Aᵀ is factorised by LDLᵀ too (a non-positive pivot: dependent rows).
        """
        key = (backend, extra)
        hit = self._kernels.get(key)
        if hit is not None:
            return hit
        d, m, n = self.derivation, self.derivation.model, self.n
        sub: dict[Any, Any] = {k: sp.Float(v) for k, v in self.params.items()}
        sub |= {s: sp.Symbol(f"_sq{i}", real=True) for i, s in enumerate(m.q)}
        sub |= {s: sp.Symbol(f"_sv{i}", real=True) for i, s in enumerate(m.qd)}
        sub |= {s: sp.Symbol(f"_u{j}", real=True) for j, s in enumerate(m.inputs)}
        sub[m.t] = sp.Symbol("_t", real=True)
        Mx = d.mass_matrix.xreplace(sub)
        hx = d.bias_vector.xreplace(sub)
        targets = [f"_M{i}_{j}" for i in range(n) for j in range(i + 1)] + [f"_h{i}" for i in range(n)]
        exprs = [Mx[i, j] for i in range(n) for j in range(i + 1)] + [hx[i] for i in range(n)]
        c = self.n_constraints
        if c:
            A, Adq = constraint_terms(d)
            Ax, Adqx = A.xreplace(sub), Adq.xreplace(sub)
            targets += [f"_A{k}_{i}" for k in range(c) for i in range(n)] + [f"_b{k}" for k in range(c)]
            exprs += [Ax[k, i] for k in range(c) for i in range(n)] + [Adqx[k] for k in range(c)]
        lines: list[str] = []
        if backend == "numpy":
            exprs, lines = _trig_of_sums([sp.sympify(e) for e in exprs], [sub[s] for s in m.q])
        lines += code_lines(targets, exprs, backend, "_x")
        uses_inputs = any("_u" in line for line in lines) or self.input_direct
        for i in range(n):
            r = f"_u{i} - _h{i}" if self.input_direct else f"-_h{i}"
            lines.append(f"_r{i} = {r}" + (f" + _f{i}" if extra else ""))
        lines += _ldl_lines(n, "_M", "_L", "_D", backend)
        if not c:
            lines += _ldl_solve_lines(n, "_L", "_D", [f"_r{i}" for i in range(n)], [f"_a{i}" for i in range(n)], "_y")
        else:
            lines += _ldl_solve_lines(n, "_L", "_D", [f"_r{i}" for i in range(n)], [f"_p{i}" for i in range(n)], "_y")
            for k in range(c):
                lines += _ldl_solve_lines(n, "_L", "_D", [f"_A{k}_{i}" for i in range(n)], [f"_X{k}_{i}" for i in range(n)], f"_Y{k}_")
            for k in range(c):
                for j in range(k + 1):
                    lines.append(f"_S{k}_{j} = " + " + ".join(f"_A{k}_{i}*_X{j}_{i}" for i in range(n)))
                lines.append(f"_e{k} = -_b{k} - (" + " + ".join(f"_A{k}_{i}*_p{i}" for i in range(n)) + ")")
            lines += _ldl_lines(c, "_S", "_P", "_E", backend)
            lines += _ldl_solve_lines(c, "_P", "_E", [f"_e{k}" for k in range(c)], [f"_lam{k}" for k in range(c)], "_zs")
            for i in range(n):
                lines.append(f"_a{i} = _p{i}" + "".join(f" + _X{k}_{i}*_lam{k}" for k in range(c)))
        hit = Kernel(lines=lines, uses_inputs=uses_inputs)
        self._kernels[key] = hit
        return hit


def _trig_of_sums(exprs: list[sp.Expr], qs: list[sp.Symbol]) -> tuple[list[sp.Expr], list[str]]:
    """Replace sin/cos of sums of coordinates by the angle-sum recurrences (array backend).

    .. math:: \\cos(S + q_k) = \\cos S\\cos q_k - \\sin S \\sin q_k,\\quad
              \\sin(S + q_k) = \\sin S\\cos q_k + \\cos S \\sin q_k

    so only the 2n functions of the single coordinates are evaluated (a numpy ``sin`` on a
    batch costs about ten multiplications).
    """
    index = {q: i for i, q in enumerate(qs)}
    wanted: set[tuple[int, ...]] = set()
    for e in exprs:
        for atom in e.atoms(sp.sin, sp.cos):
            terms = sp.Add.make_args(atom.args[0])
            if all(t in index for t in terms) and len(set(terms)) == len(terms):
                wanted.add(tuple(sorted(index[t] for t in terms)))
    if not wanted:
        return exprs, []
    lines: list[str] = []
    done: set[tuple[int, ...]] = set()

    def name(subset: tuple[int, ...]) -> str:
        return "_".join(map(str, subset))

    def ensure(subset: tuple[int, ...]) -> None:
        if subset in done:
            return
        if len(subset) == 1:
            i = subset[0]
            lines.extend([f"_tc{i} = numpy.cos(_sq{i})", f"_ts{i} = numpy.sin(_sq{i})"])
        else:
            head, last = subset[:-1], subset[-1:]
            ensure(head)
            ensure(last)
            a, b = name(head), name(last)
            lines.append(f"_tc{name(subset)} = _tc{a}*_tc{b} - _ts{a}*_ts{b}")
            lines.append(f"_ts{name(subset)} = _ts{a}*_tc{b} + _tc{a}*_ts{b}")
        done.add(subset)

    rep: dict[sp.Expr, sp.Symbol] = {}
    for subset in sorted(wanted, key=len):
        ensure(subset)
        arg = sp.Add(*[qs[i] for i in subset])
        rep[sp.cos(arg)] = sp.Symbol(f"_tc{name(subset)}", real=True)
        rep[sp.sin(arg)] = sp.Symbol(f"_ts{name(subset)}", real=True)
    return [e.xreplace(rep) for e in exprs], lines


def _ldl_lines(n: int, M: str, L: str, D: str, backend: str) -> list[str]:
    """Unrolled M = L D Lᵀ of the symmetric n×n matrix held in ``{M}{i}_{j}`` (i ≥ j); each pivot
    must exceed PIVOT_TOLERANCE × its diagonal entry, else ``_Singular`` is raised."""
    check = (
        "if not {d} > {tol}*{m}: raise _Singular(_t, {d})"
        if backend == "math"
        else "if not numpy.all({d} > {tol}*{m}): raise _Singular(_t, {d})"
    )
    lines = []
    for j in range(n):
        terms = "".join(f" - {L}{j}_{k}*{L}{j}_{k}*{D}{k}" for k in range(j))
        lines.append(f"{D}{j} = {M}{j}_{j}{terms}")
        lines.append(check.format(d=f"{D}{j}", tol=PIVOT_TOLERANCE, m=f"{M}{j}_{j}"))
        lines.append(f"_i{D}{j} = 1.0/{D}{j}")
        for i in range(j + 1, n):
            terms = "".join(f" - {L}{i}_{k}*{L}{j}_{k}*{D}{k}" for k in range(j))
            lines.append(f"{L}{i}_{j} = ({M}{i}_{j}{terms})*_i{D}{j}")
    return lines


def _ldl_solve_lines(n: int, L: str, D: str, rhs: list[str], out: list[str], tmp: str) -> list[str]:
    """x = (L D Lᵀ)⁻¹ rhs: L y = rhs, then Lᵀ x = D⁻¹ y."""
    lines = []
    for i in range(n):
        terms = "".join(f" - {L}{i}_{k}*{tmp}{k}" for k in range(i))
        lines.append(f"{tmp}{i} = {rhs[i]}{terms}")
    for i in reversed(range(n)):
        terms = "".join(f" - {L}{k}_{i}*{out[k]}" for k in range(i + 1, n))
        lines.append(f"{out[i]} = {tmp}{i}*_i{D}{i}{terms}")
    return lines


def constraint_terms(d: Derivation) -> tuple[sp.Matrix, sp.Matrix]:
    """A(q) and :math:`\\dot A \\dot q = \\partial (A\\dot q)/\\partial q\\;\\dot q` (symbolic)."""
    qd = sp.Matrix(d.model.qd)
    A = d.constraint_matrix
    return A, (A * qd).jacobian(d.model.q) * qd


def compile_numeric(d: Derivation, params: dict[sp.Symbol, float]) -> NumericModel:
    """Compile the derivation's functions with ``params`` substituted.

    A constrained model also gets A(q) (one row per constraint; ∂c/∂q for a holonomic c(q) = 0)
    and the velocity product :math:`\\dot A \\dot q = \\partial (A\\dot q)/\\partial q\\;\\dot q`.
    """
    m = d.model
    sub = {k: sp.Float(v) for k, v in params.items()}
    q, qd = list(m.q), list(m.qd)
    u = list(m.inputs)
    n = m.n
    M = d.mass_matrix.xreplace(sub)
    h = d.bias_vector.xreplace(sub)
    A = Adq = None
    n_cons = 0
    if d.multipliers and d.constraint_matrix is not None:
        Asym, Adq_sym = constraint_terms(d)
        n_cons = Asym.shape[0]
        A = _lambdify(q, list(Asym.xreplace(sub)))
        Adq = _lambdify(q + qd, list(Adq_sym.xreplace(sub)))
    return NumericModel(
        derivation=d,
        params=params,
        n=n,
        _M=_lambdify(q, M),
        _h=_lambdify(q + qd + [m.t] + u, h),
        _C=_lambdify(q + qd, d.coriolis_matrix.xreplace(sub)),
        _g=_lambdify(q, d.gravity_vector.xreplace(sub)),
        _K=_lambdify(q + qd, d.kinetic_energy.xreplace(sub)),
        _V=_lambdify(q, d.potential_energy.xreplace(sub)),
        input_direct=d.inputs_direct,
        _Mflat=_lambdify(q, list(M)),
        _hflat=_lambdify(q + qd + [m.t] + u, list(h)),
        _A=A,
        _Adq=Adq,
        n_constraints=n_cons,
    )
