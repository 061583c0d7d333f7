"""The records a derivation produces, apart from the code that computes them.

:class:`Equation` and :class:`Step` are frozen: a step, once made, is handed on as it is (its
time is set by making a copy). :class:`Derivation` is filled field by field by the steps of
:mod:`.steps`, so it stays mutable; what only some models have (the equations in the speeds,
the floating planar body's commentary) lives in :attr:`Derivation.extensions`, keyed by the name
of the :mod:`.extensions` entry that made it.

This module imports no other module of the derivation but :mod:`.shown` (which imports none at
its top), so every step module can import it.
"""

from __future__ import annotations

import pickle
import threading
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import sympy as sp

from lagrangelab.core.model.expressions import latex_name
from lagrangelab.core.model.model import Model
from lagrangelab.core.symbolic import tree_pickle
from lagrangelab.core.symbolic.shown import held, made, made_all

__all__ = ["Derivation", "DerivationChecks", "Equation", "Step", "DEFERRED_FIELDS"]

#: the fields of a :class:`Derivation` that its pickle keeps as one inner pickle, unpickled on the
#: first read of any of them: the steps and the intermediate results the display, the checks and
#: the regressor read, which a simulation on the recursive path (the model, M, g, K, V) never
#: does. sympy rebuilds each expression it unpickles (a 7-joint arm's steps: about 3 s of CPU)
DEFERRED_FIELDS = ("steps", "jacobians", "body_rates", "omega_body", "lagrangian", "dissipation", "partial_qdot",
                   "time_derivative", "partial_q", "christoffel", "coriolis_matrix", "equations", "equations_rhs",
                   "properties", "regressor_Y", "regressor_theta", "base_Y", "base_theta",
                   "gravity_generalized_force", "mass_matrix_jacobian")

_DEFERRED = frozenset(DEFERRED_FIELDS)
_UNPICKLING = threading.Lock()


@dataclass(frozen=True)
class Equation:
    """One displayed equation ``lhs = rhs``; ``rhs`` is an expression or a matrix. ``form`` is
    what the equation holds: that expression or matrix, or its display form not made yet
    (:class:`.shown.Shown`, :class:`.shown.ShownMatrix`), which reading ``rhs`` makes."""

    lhs: str
    lhs_latex: str
    form: Any
    note: str = ""

    @property
    def rhs(self) -> Any:
        """The right-hand side as a sympy expression or matrix (a display form made now if it
        was not yet)."""
        return made(self.form)

    @classmethod
    def named(cls, lhs: str, rhs: Any, note: str = "", lhs_latex: str | None = None) -> Equation:
        """An equation whose LaTeX left-hand side is read from its name unless given."""
        return cls(lhs, lhs_latex if lhs_latex is not None else latex_name(lhs), rhs, note)


@dataclass(frozen=True)
class Step:
    """One step a student reads: its prose and equations, and the seconds it took."""

    id: str
    title: str
    text: str
    equations: list[Equation] = field(default_factory=list)
    seconds: float = 0.0


@dataclass
class DerivationChecks:
    """The identities a derivation checked for its model (None: did not apply)."""

    gravity_matches_potential: bool | None = None
    kinetic_energy_matches_velocities: bool | None = None
    mass_matrix_constructions_agree: bool | None = None
    dalembert_matches: bool | None = None
    canonical_matches: bool | None = None


@dataclass
class Derivation:
    """All results of :func:`~.derivation.derive_equations` as sympy objects, with the steps."""

    model: Model
    jacobians: list[sp.Matrix] = field(default_factory=list)
    body_rates: list[sp.Matrix | None] = field(default_factory=list)
    omega_body: list[sp.Matrix | None] = field(default_factory=list)
    kinetic_energy: sp.Expr = sp.Integer(0)
    potential_energy: sp.Expr = sp.Integer(0)
    lagrangian: sp.Expr = sp.Integer(0)
    dissipation: sp.Expr = sp.Integer(0)
    partial_qdot: list[sp.Expr] = field(default_factory=list)
    time_derivative: list[sp.Expr] = field(default_factory=list)
    partial_q: list[sp.Expr] = field(default_factory=list)
    mass_matrix: sp.Matrix = field(default_factory=lambda: sp.zeros(0, 0))
    christoffel: list = field(default_factory=list)
    coriolis_matrix: sp.Matrix = field(default_factory=lambda: sp.zeros(0, 0))
    gravity_vector: sp.Matrix = field(default_factory=lambda: sp.zeros(0, 1))
    damping_vector: sp.Matrix = field(default_factory=lambda: sp.zeros(0, 1))
    external_forces: sp.Matrix = field(default_factory=lambda: sp.zeros(0, 1))
    constraint_matrix: sp.Matrix | None = None
    multipliers: list[sp.Symbol] = field(default_factory=list)
    inputs_direct: bool = True
    equations: list[sp.Expr] = field(default_factory=list)
    equations_rhs: list[sp.Expr] = field(default_factory=list)
    properties: dict[str, Any] = field(default_factory=dict)
    regressor_Y: sp.Matrix | None = None
    regressor_theta: sp.Matrix | None = None
    base_Y: sp.Matrix | None = None
    base_theta: sp.Matrix | None = None
    steps: list[Step] = field(default_factory=list)
    checks: DerivationChecks = field(default_factory=DerivationChecks)
    #: τ_gravity = Σ J_iᵀ m_i g, and M = Σ J_iᵀ m_i J_i + W_iᵀ I_i W_i (None when K is given)
    gravity_generalized_force: sp.Matrix | None = None
    mass_matrix_jacobian: sp.Matrix | None = None
    seconds: float = 0.0
    #: "fourier" or "polynomial": the basis its trigonometric polynomials are written in
    trig_basis: str = "fourier"
    #: what the steps computed in (:mod:`.algebra`): "fourier ring", "polynomial ring" or
    #: "expression trees"
    algebra: str = "expression trees"
    #: the results of the extensions that applied to this model (:mod:`.extensions`), by name
    extensions: dict[str, Any] = field(default_factory=dict)
    #: the compiled numeric cores of this derivation, by form ("coordinates", "speeds"): built on
    #: first use by :func:`lagrangelab.core.numeric.compiled.numeric_core`, never pickled
    compiled: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def __getstate__(self) -> dict[str, Any]:
        """Pickle the results only (the compiled cores stay in the process that built them), the
        :data:`DEFERRED_FIELDS` as one inner pickle that :meth:`__setstate__` keeps as bytes (still
        bytes when this copy never read them: pickled again as they came)."""
        forms = self.__dict__.get("_held", {})  # (display forms not read yet: pickled as they are)
        fields = self.__dict__ | forms
        state: dict[str, Any] = {k: (v if k != "compiled" else {}) for k, v in fields.items()
                 if not k.startswith("_") and k not in _DEFERRED}
        blob = self.__dict__.get("_deferred")
        if blob is None:
            blob = tree_pickle.dumps({k: fields[k] for k in DEFERRED_FIELDS if k in fields})
        state["_deferred"] = blob
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """The pickled results; the :data:`DEFERRED_FIELDS` are unpickled when first read."""
        self.__dict__.update(state)
        self._hold_forms()

    def hold(self, name: str, form: Any) -> None:
        """Field ``name`` as display forms made when first read (:mod:`.shown`: a ``Shown``, a
        ``ShownMatrix`` or lists of them): reading ``d.name`` makes them (once), the printers
        read them unmade through :meth:`form`."""
        self.__dict__.pop(name, None)
        self.__dict__.setdefault("_held", {})[name] = form

    def form(self, name: str) -> Any:
        """Field ``name`` as held: its display forms, made or not (the printers make only what
        they print), or its value when it holds none."""
        if name not in self.__dict__ and name in _DEFERRED:
            self._load_deferred()
        forms = self.__dict__.get("_held", {})
        return forms[name] if name in forms else getattr(self, name)

    def _hold_forms(self) -> None:
        """The fields just unpickled that are display forms: held (:meth:`hold`), not values."""
        for k in [k for k, v in self.__dict__.items() if not k.startswith("_") and held(v)]:
            self.hold(k, self.__dict__[k])

    def _load_deferred(self) -> None:
        """The :data:`DEFERRED_FIELDS` unpickled (once), their display forms held."""
        with _UNPICKLING:
            blob = self.__dict__.get("_deferred")
            if blob is not None:
                self.__dict__.update(pickle.loads(blob))
                del self.__dict__["_deferred"]
                self._hold_forms()

    if not TYPE_CHECKING:  # (hidden from mypy, which would otherwise accept any attribute name)
        def __getattr__(self, name: str) -> Any:
            """A deferred field read for the first time: all of them unpickled, once; a held
            field (:meth:`hold`) read for the first time: its display forms made (called only
            for an attribute this object does not hold)."""
            forms = self.__dict__.get("_held", {})
            if name in forms:
                value = self.__dict__[name] = made_all(forms.pop(name))
                return value
            if name not in _DEFERRED or "_deferred" not in self.__dict__:
                raise AttributeError(f"'Derivation' object has no attribute {name!r}")
            self._load_deferred()
            return getattr(self, name)

    @property
    def deferred_loaded(self) -> bool:
        """Whether the :data:`DEFERRED_FIELDS` are objects here (False: still the bytes of a
        pickle, not read since)."""
        return "_deferred" not in self.__dict__

    @property
    def bias_vector(self) -> sp.Matrix:
        """h(q, q̇, t, u) = C q̇ + g + ∂D/∂q̇ − Q_ext, so that M q̈ + h = τ."""
        qd = sp.Matrix(self.model.qd)
        return self.coriolis_matrix * qd + self.gravity_vector + self.damping_vector - self.external_forces

    def step(self, step_id: str) -> Step:
        for s in self.steps:
            if s.id == step_id:
                return s
        raise KeyError(step_id)
