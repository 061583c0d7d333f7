"""The display forms of a :class:`.trig_ring.TrigRing` element read from its terms.

The tree route makes an element's display form from its expanded tree: :func:`.simplify.display`
groups the terms by the one mass (or inertia) each is linear in (:func:`.simplify.collect_linear`:
``m2*l1**2 + 2*m2*l1*lc2*cos(q2)`` → ``m2*(l1**2 + 2*l1*lc2*cos(q2))``), and
:func:`.simplify.factor_groups` then pulls each group's common factor out when it involves the
state (``m2*(-l1*lc2*q1_dot*sin(q2) - l1*lc2*q2_dot*sin(q2))`` →
``-l1*lc2*m2*(q1_dot + q2_dot)*sin(q2)``). Both walk trees of thousands of terms and rebuild them
through sympy's flattening: for a UR5 with symbolic parameters they were over half of what
printing its 30 MB answer cost.

In the ring the same decisions are read from the exponent vectors. A term c · Π g^e belongs to
the group of mass m when m is the one collected symbol with a nonzero exponent and that
exponent is 1; the group's sum is the terms with m's exponent set to 0; a group's common factor
is the number :func:`.content.rational_content` gives and each generator to its least exponent
over the group's terms. The sums are built in sympy's canonical order directly
(:meth:`.trig_ring.TrigRing.term_trees`, :func:`.canonical_order.canonical_sum`): the trees are
those of the tree route, node for node (``tests/test_trig_display.py`` compares their ``srepr``
on every model that derives in this ring). The generators are sines and cosines of single
angles and plain symbols, so no double angle is ever left to read back as powers (the rest of
:func:`.simplify.display`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import sympy as sp

from lagrangelab.core.symbolic.canonical_order import canonical_sum, class_key, sort_key
from lagrangelab.core.symbolic.content import rational_content

__all__ = ["collected", "factored"]

_ADD_KEY = class_key(sp.Add)

#: (monomial, sympy coefficient) pairs: the terms of an element or of one mass group
Items = list[tuple[tuple[int, ...], sp.Expr]]


def collected(ring: Any, p: Any, collect_by: Sequence[sp.Symbol]) -> sp.Expr:
    """``display(ring.back(p), collect_by)``: the terms grouped by the masses."""
    return _assembled(ring, p, collect_by, lambda sym, items: _group(ring, sym, items))


def factored(ring: Any, p: Any, collect_by: Sequence[sp.Symbol], keep: set[sp.Symbol]) -> sp.Expr:
    """``factor_groups(display(ring.back(p), collect_by), keep)``: each mass group's common
    factor pulled out when it involves a symbol outside ``keep`` (the state)."""
    state = [bool(g.free_symbols - keep) for g in ring.meanings]

    def group(sym: sp.Symbol, items: Items) -> tuple[sp.Expr, tuple]:
        pulled = _pulled(ring, sym, items, state) if sym in keep else None
        return _group(ring, sym, items) if pulled is None else pulled

    return _assembled(ring, p, collect_by, group)


def _assembled(ring: Any, p: Any, collect_by: Sequence[sp.Symbol],
               group: Callable[[sp.Symbol, Items], tuple[sp.Expr, tuple]]) -> sp.Expr:
    """The sum of ``p``'s loose terms and of ``group(mass, items)`` for each mass group (a
    term and its sort key), in sympy's canonical order."""
    loose, groups = _grouped(ring, p, collect_by)
    terms, keys = ring.term_trees(loose)
    for sym, items in groups:
        term, key = group(sym, items)
        terms.append(term)
        keys.append(key)
    return canonical_sum(terms, keys)


def _grouped(ring: Any, p: Any, collect_by: Sequence[sp.Symbol]) -> tuple[Items, list[tuple[sp.Symbol, Items]]]:
    """The terms of ``p`` left as they stand (holding no mass, several, or one to a higher
    power; a group of one term stays that term), and the groups of two or more terms, each with
    its mass's exponent set to 0. (``collect_linear`` keeps the same terms loose.)"""
    to_sympy = ring.R.domain.to_sympy
    where = {i: s for s in collect_by if (i := ring.index_of(s)) is not None}
    loose: Items = []
    groups: dict[int, Items] = {}
    for mon, coeff in p.items():
        c = to_sympy(coeff)
        hit = [i for i in where if mon[i]]
        if len(hit) == 1 and mon[hit[0]] == 1:
            i = hit[0]
            groups.setdefault(i, []).append((mon[:i] + (0,) + mon[i + 1:], c))
        else:
            loose.append((mon, c))
    out = []
    for i, items in groups.items():
        if len(items) == 1:
            mon, c = items[0]
            loose.append((mon[:i] + (1,) + mon[i + 1:], c))
        else:
            out.append((where[i], items))
    return loose, out


def _group(ring: Any, sym: sp.Symbol, items: Items) -> tuple[sp.Expr, tuple]:
    """``sym * (Σ items)`` and its sort key."""
    total, key = _sum(ring, items)
    return _product_key(sym * total, key)


def _product_key(term: sp.Expr, key: tuple) -> tuple[sp.Expr, tuple]:
    """``term`` (a product of one sum, whose sort key is ``key``, and a few factors that are no
    sums) and its sort key. (The product's sum may be an equal one from sympy's cache.)"""
    return term, (class_key(type(term)), len(term.args), tuple(key if a.is_Add else sort_key(a) for a in term.args))


def _sum(ring: Any, items: Items) -> tuple[sp.Expr, tuple]:
    """The canonical sum of two or more terms and its sort key."""
    terms, keys = ring.term_trees(items)
    total = canonical_sum(terms, keys)
    of = {id(t): k for t, k in zip(terms, keys)}
    return total, (_ADD_KEY, len(total.args), tuple(of[id(a)] for a in total.args))


def _pulled(ring: Any, sym: sp.Symbol, items: Items, state: list[bool]) -> tuple[sp.Expr, tuple] | None:
    """``sym · content · primitive`` (and its sort key) for a group whose common factor
    (:func:`.simplify.common_factor`: the number, each generator to its least exponent) involves
    the state (``state[i]``: whether generator ``i`` does); None when the group or its content
    involves none (the group stays as it is)."""
    width = len(state)
    if not any(state[i] for mon, _ in items for i in range(width) if mon[i]):
        return None
    low = [min(mon[i] for mon, _ in items) for i in range(width)]
    if not any(state[i] for i in range(width) if low[i]):
        return None
    number = rational_content([c for _, c in items])
    content = number * sp.Mul(*[g ** e for g, e in zip(ring.meanings, low) if e])
    primitive, key = _sum(ring, [(tuple(e - d for e, d in zip(mon, low)), c / number) for mon, c in items])
    return _product_key(sym * content * primitive, key)
