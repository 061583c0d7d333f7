"""A prescribed motion q*(t) of inverse dynamics: parsed, differentiated and compiled once per text.

.. math:: q^*(t),\\qquad \\dot q^*(t) = \\frac{dq^*}{dt},\\qquad \\ddot q^*(t) = \\frac{d^2 q^*}{dt^2}

taken symbolically at the model's parameter values, and lambdified into one numpy function of t.
A student sends the same trajectory again and again while moving a slider of the plant or the
gains; parsing and lambdifying it was most of such a call. So the result is kept in a bounded
LRU (:data:`TRAJECTORY_CACHE_SIZE` entries, each of at most :data:`TRAJECTORY_CACHE_CHARS`
characters of text) keyed by the content it depends on: the texts, the time symbol, the model's
parameter symbols and their values (never a model's name). A text that does not parse raises
before anything is stored, so a bad trajectory is refused every time.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import sympy as sp

from lagrangelab.core.lru import LRU
from lagrangelab.core.model.expressions import parse_expression
from lagrangelab.core.numeric.compiled import NumericModel

__all__ = ["TRAJECTORY_CACHE_CHARS", "TRAJECTORY_CACHE_SIZE", "Trajectory", "trajectory_of"]

#: how many parsed trajectories are kept (each a few sympy expressions and one small function)
TRAJECTORY_CACHE_SIZE = 256

#: the longest trajectory kept (its texts' characters in all): a workbench's motion is a few dozen;
#: a long one (up to 64 texts of 4000) could make large derivatives, so it is built every time
TRAJECTORY_CACHE_CHARS = 2000

_CACHE = LRU(TRAJECTORY_CACHE_SIZE)


@dataclass(frozen=True)
class Trajectory:
    """q*(t), q̇*(t), q̈*(t) as expressions of t (the parameters' values substituted), and
    ``f(T)`` → their 3n values at the times T (scalars for a constant entry)."""

    qs: list[sp.Expr]
    vs: list[sp.Expr]
    accs: list[sp.Expr]
    f: Callable[..., Any]
    #: the expressions' ``srepr``: the key of what is built from them (the round trip's τ*(t))
    key: tuple[str, ...]


def trajectory_of(num: NumericModel, texts: Sequence[Any]) -> Trajectory:
    """The parsed and compiled trajectory ``texts`` (one expression of t per coordinate) of
    ``num``'s model at ``num``'s parameter values; cached by content."""
    key: Any = None
    hit = None
    if sum(len(str(e)) for e in texts) <= TRAJECTORY_CACHE_CHARS:
        try:
            key = (tuple((type(e), e) for e in texts), _model_key(num))
            hit = _CACHE.get(key)
        except TypeError:  # an unhashable entry: parse_expression refuses it below
            key = None
    if hit is not None:
        return hit
    out = _build(num, texts)
    if key is not None:
        _CACHE.put(key, out)
    return out


def _model_key(num: NumericModel) -> str:
    """What a parsed trajectory depends on besides its texts: the time symbol, the parameter
    symbols (names and assumptions) and their values; printed once per numeric model."""
    key = num.facts.get("trajectory-key")
    if key is None:
        m = num.derivation.model
        key = num.facts["trajectory-key"] = sp.srepr((m.t, tuple(m.parameters), tuple(num.params.items())))
    return key


def _build(num: NumericModel, texts: Sequence[Any]) -> Trajectory:
    m = num.derivation.model
    t = m.t
    symbols = {str(s): s for s in m.parameters} | {"t": t}
    sub = {k: sp.Float(v) for k, v in num.params.items()}
    qs = [parse_expression(text, symbols, f"trajectory[{i}]").xreplace(sub) for i, text in enumerate(texts)]
    vs = [sp.diff(e, t) for e in qs]
    accs = [sp.diff(e, t) for e in vs]
    f = sp.lambdify([t], qs + vs + accs, modules="numpy", cse=True)
    return Trajectory(qs, vs, accs, f, tuple(map(sp.srepr, qs)))
