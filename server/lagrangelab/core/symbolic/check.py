"""Checking a student's typed answer against the derived expression.

An answer is correct when it equals the target identically (see :func:`~.simplify.is_zero`),
never because it agrees at a few points. When it is wrong, the feedback names the kind of
difference (a sign, a constant factor, missing or extra terms and what they involve) without
giving the answer away.

Targets (indices 1-based as in the lectures): ``kinetic_energy``, ``potential_energy``,
``lagrangian``, ``partial_qdot:k``, ``time_derivative:k``, ``partial_q:k``, ``equation:k``,
``mass_matrix:i,j``, ``christoffel:i,j,k``, ``coriolis_matrix:i,j``, ``gravity:k``, plus any a
model adds (the mobile robot's ``body_frame_equation:k``).
"""

from __future__ import annotations

from collections.abc import Set as AbstractSet
from dataclasses import dataclass
from typing import Any

import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.expressions import parse_expression
from lagrangelab.core.symbolic.extensions import EXTENSIONS, extension_targets
from lagrangelab.core.symbolic.records import Derivation
from lagrangelab.core.symbolic.simplify import is_zero, trig_basis, trig_expand

__all__ = ["CheckResult", "resolve_target", "check_answer", "TARGETS", "BASE_TARGETS"]

#: the targets every derivation has
BASE_TARGETS = (
    "kinetic_energy", "potential_energy", "lagrangian", "partial_qdot:k", "time_derivative:k",
    "partial_q:k", "equation:k", "mass_matrix:i,j", "christoffel:i,j,k", "coriolis_matrix:i,j",
    "gravity:k",
)
#: every target name, with those the registered extensions add (:mod:`.extensions`)
TARGETS = BASE_TARGETS + tuple(t for ext in EXTENSIONS for t in ext.target_names)


@dataclass
class CheckResult:
    correct: bool
    feedback: str
    kind: str  # "correct", "sign", "factor", "missing_terms", "extra_terms", "different"
    read_as: str = ""  #: the answer as it was parsed (sympy's text of it)


def _indices(spec: str, count: int, n: int, target: str) -> list[int]:
    parts = [p.strip() for p in spec.split(",")] if spec else []
    if len(parts) != count or not all(p.isdigit() for p in parts):
        raise ModelError(
            "bad_shape", f"Target '{target}' needs {count} index(es), 1-based, like "
            + {1: "'gravity:2'", 2: "'mass_matrix:1,2'", 3: "'christoffel:1,2,1'"}[count] + ".", "target"
        )
    idx = [int(p) for p in parts]
    for i in idx:
        if not 1 <= i <= n:
            raise ModelError("bad_shape", f"Index {i} in '{target}' is out of range 1..{n}.", "target")
    return [i - 1 for i in idx]


def extra_targets(d: Derivation) -> dict[str, Any]:
    """Targets a model has by its structure, from the extensions that applied to it: e.g.
    ``speed_equation:k`` for a model with speeds, the floating planar body's
    ``body_frame_equation:k`` (and with no side slip ``reduced_equation:k``, ``lateral_force``)."""
    return extension_targets(d)


def resolve_target(d: Derivation, target: object) -> sp.Expr:
    """The derived expression a target names (raises ``bad_shape`` for an unknown target)."""
    if not isinstance(target, str) or not target:
        raise ModelError("bad_shape", "'target' must be a string such as 'mass_matrix:1,1'.", "target")
    name, _, spec = target.partition(":")
    n = d.model.n
    extra = extra_targets(d)
    if name in extra:
        values = extra[name]
        if not isinstance(values, (list, tuple)):
            return values
        (k,) = _indices(spec, 1, len(values), target)
        return values[k]
    scalars = {"kinetic_energy": d.kinetic_energy, "potential_energy": d.potential_energy, "lagrangian": d.lagrangian}
    if name in scalars:
        if spec:
            raise ModelError("bad_shape", f"Target '{name}' takes no index.", "target")
        return scalars[name]
    vectors = {
        "partial_qdot": d.partial_qdot, "time_derivative": d.time_derivative, "partial_q": d.partial_q,
        "equation": d.equations, "gravity": list(d.gravity_vector),
    }
    if name in vectors:
        (k,) = _indices(spec, 1, n, target)
        return vectors[name][k]
    if name == "mass_matrix":
        i, j = _indices(spec, 2, n, target)
        return d.mass_matrix[i, j]
    if name == "coriolis_matrix":
        i, j = _indices(spec, 2, n, target)
        return d.coriolis_matrix[i, j]
    if name == "christoffel":
        i, j, k = _indices(spec, 3, n, target)
        return d.christoffel[i][j][k]
    known = ", ".join(t for t in TARGETS if t.split(":")[0] in set(scalars) | set(vectors) | {"mass_matrix", "coriolis_matrix", "christoffel"} | set(extra))
    raise ModelError("bad_shape", f"Unknown target '{target}'; use one of {known}.", "target")


def _describe(expr: sp.Expr, extra_rates: AbstractSet[str] = frozenset(), extra_accs: AbstractSet[str] = frozenset(),
              kinds: dict[str, str] | None = None) -> str:
    """What the terms ``expr`` involve, in words (never the terms themselves): their
    accelerations, rates and functions, or else their symbols by kind (``kinds`` maps a name to
    ``coordinates``, ``multipliers`` or ``parameters``)."""
    names = sorted(str(s) for s in expr.free_symbols)
    accs = [s for s in names if s.endswith("_ddot") or s in extra_accs]
    rates = [s for s in names if (s.endswith("_dot") and s not in accs) or s in extra_rates]
    trig = sorted({type(f).__name__ for f in expr.atoms(sp.Function)})
    bits = []
    if accs:
        bits.append("accelerations (" + ", ".join(accs) + ")")
    if rates:
        bits.append("rates (" + ", ".join(rates) + ")")
    if trig:
        bits.append("the functions " + ", ".join(trig))
    if not bits:
        rest = [s for s in names if s not in rates and s not in accs]
        if not rest:
            return "only numbers"
        groups: dict[str, list[str]] = {}
        for name in rest:
            groups.setdefault((kinds or {}).get(name, "parameters"), []).append(name)
        order = ("coordinates", "multipliers", "parameters", "symbols")
        return " and ".join(f"the {kind if len(groups[kind]) > 1 else kind[:-1]} " + ", ".join(groups[kind])
                            for kind in order if kind in groups)
    return " and ".join(bits)


def _terms(expr: sp.Expr) -> list[sp.Expr]:
    return [t for t in sp.Add.make_args(trig_expand(expr)) if t != 0]


def check_answer(d: Derivation, target: object, answer: object,
                 values: dict[str, float] | None = None) -> CheckResult:
    """Compare ``answer`` (an expression string) with the derived ``target``; ``values`` (name →
    number, parameters or coordinates of the model) are substituted, as exact decimals, into the
    target first (an exercise's per-student numbers)."""
    symbols = dict(d.model.symbols) | {"t": d.model.t}
    expected = resolve_target(d, target)
    if values:
        expected = expected.subs({symbols[k]: sp.Rational(repr(float(v))) for k, v in values.items() if k in symbols})
    got = parse_expression(answer, symbols, "answer")
    result = _compare(d, expected, got)
    result.read_as = str(got)
    return result


def _compare(d: Derivation, expected: sp.Expr, got: sp.Expr) -> CheckResult:
    """The verdict on ``got`` against ``expected``, compared in the trigonometric basis ``d`` was
    derived in (:func:`.simplify.trig_basis`; outside a derivation the default would apply)."""
    with trig_basis(d.trig_basis):
        return _verdict(d, expected, got)


def _verdict(d: Derivation, expected: sp.Expr, got: sp.Expr) -> CheckResult:
    diff = got - expected
    if is_zero(diff):
        return CheckResult(True, "Correct: your expression equals the derived one identically.", "correct")
    if expected == 0:
        return CheckResult(False, "Not quite: this quantity is zero for this model.", "different")
    if got == 0:
        return CheckResult(False, "Not quite: this quantity is not zero for this model.", "different")
    if is_zero(got + expected):
        return CheckResult(False, "Almost: your answer has the wrong sign.", "sign")
    ratio = sp.cancel(sp.together(got / expected))
    if not ratio.free_symbols:
        return CheckResult(
            False, f"Close: your answer is {sp.nsimplify(ratio)} times the right one; check a constant factor (a ½ or a 2?).",
            "factor",
        )
    speeds = d.model.speeds
    rate_names = {str(s) for s in speeds.nu} if speeds is not None else set()
    acc_names = {str(s) for s in speeds.nu_dot} if speeds is not None else set()

    kinds = {str(s): "coordinates" for s in d.model.q} | {str(s): "multipliers" for s in d.multipliers}
    kinds |= {str(s): "symbols" for s in d.model.inputs}

    def _describe_symbols(e: sp.Expr) -> str:  # the model's own rates
        return _describe(e, rate_names, acc_names, kinds)

    want, have = _terms(expected), _terms(got)
    have_set = set(have)
    missing = [t for t in want if t not in have_set]
    extra = [t for t in have if t not in set(want)]
    if missing and not extra:
        what = _describe_symbols(sp.Add(*missing))
        return CheckResult(
            False,
            f"Part of it is right, but {len(missing)} term(s) are missing; they involve {what}.",
            "missing_terms",
        )
    if extra and not missing:
        what = _describe_symbols(sp.Add(*extra))
        return CheckResult(
            False,
            f"Part of it is right, but you have {len(extra)} term(s) too many; they involve {what}.",
            "extra_terms",
        )
    if missing and extra:
        flipped = [t for t in missing if -t in set(extra)]
        if flipped and len(flipped) == len(missing) == len(extra):
            what = _describe_symbols(sp.Add(*flipped))
            return CheckResult(
                False, f"Nearly: {len(flipped)} term(s) have the wrong sign (the one(s) with {what}).", "sign"
            )
        scaled = []
        for t in missing:
            for e in extra:
                r = sp.cancel(e / t)
                if r.is_Number and r != 1:
                    scaled.append(t)
                    break
        if scaled and len(scaled) == len(missing) == len(extra):
            what = _describe_symbols(sp.Add(*scaled))
            return CheckResult(
                False, f"Nearly: {len(scaled)} term(s) have a wrong numeric factor (the one(s) with {what}).", "factor"
            )
        if len(missing) <= 3 and len(extra) <= 3 and len(want) > len(missing):
            return CheckResult(
                False,
                f"Most terms match, but {len(missing)} term(s) differ (look at those with "
                f"{_describe_symbols(sp.Add(*missing))}).",
                "different",
            )
    for sym in sorted(expected.free_symbols - got.free_symbols, key=str):
        return CheckResult(False, f"Not quite: the answer should depend on {sym}.", "different")
    for sym in sorted(got.free_symbols - expected.free_symbols, key=str):
        return CheckResult(False, f"Not quite: the answer should not depend on {sym}.", "different")
    return CheckResult(False, "Not quite: your expression differs from the derived one.", "different")
