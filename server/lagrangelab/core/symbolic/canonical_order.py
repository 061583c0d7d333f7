"""sympy's canonical order of a sum's terms as a sort key, and a sum built in it directly.

``sp.Add(*terms)`` flattens its arguments, collects like terms and sorts them with
``Basic.compare`` (a comparison function: about 1.5 million calls for a 7-joint arm's
derivation). ``Basic.compare(a, b)`` is lexicographic on

    (class of a, len(a._hashable_content()), a._hashable_content()…)

the classes ranked by ``basic.ordering_of_classes`` (a class absent from it after every class
in it, by name among themselves), the contents element by element (Basic elements by the same
rule, others by Python's ``<``). :func:`sort_key` is that tuple, so that ``sorted(terms,
key=sort_key)`` is ``sorted(terms, key=cmp_to_key(Basic.compare))``, computed once per term
instead of once per comparison.

:func:`canonical_sum` is ``sp.Add(*terms)`` for terms that are already combined (no two with
the same non-numeric part, no zero, at most one bare number, none a sum): the same expression,
structurally (``==``, ``srepr``), without the flattening.

>>> import sympy as sp
>>> x, y = sp.symbols("x y")
>>> terms = [3*x*y, y**2, sp.Integer(2), sp.sin(x)]
>>> sp.srepr(canonical_sum(terms)) == sp.srepr(sp.Add(*terms))
True
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import sympy as sp
from sympy.core import basic
from sympy.core.parameters import global_parameters

__all__ = ["sort_key", "class_key", "canonical_sum"]


#: :func:`class_key` of each class met so far
_CLASS_KEYS: dict[type, tuple[int, str]] = {}


def class_key(cls: type) -> tuple[int, str]:
    """The rank of a class in ``Basic.compare``: its index in ``ordering_of_classes``, or after
    all of them and by name (``basic._cmp_name``)."""
    got = _CLASS_KEYS.get(cls)
    if got is None:
        order, name = basic.ordering_of_classes, cls.__name__
        got = _CLASS_KEYS[cls] = (order.index(name), "") if name in order else (len(order) + 1, name)
    return got


def sort_key(e: sp.Basic) -> tuple:
    """The key whose order is ``Basic.compare``'s: (class rank, length of the hashable content,
    the content's keys)."""
    content = e._hashable_content()
    parts = []
    for x in content:
        if isinstance(x, sp.Basic):
            parts.append(sort_key(x))
        elif isinstance(x, frozenset):  # compare() makes a Basic of a frozenset: not mirrored here
            raise TypeError("sort_key: a frozenset in the hashable content")
        else:
            parts.append(x)
    return class_key(type(e)), len(content), tuple(parts)


def canonical_sum(terms: Sequence[sp.Expr], keys: Sequence[Any] | None = None) -> sp.Expr:
    """``sp.Add(*terms)`` for combined terms (distinct non-numeric parts, none zero, at most one
    bare number, commutative, no sums among them): sorted by :func:`sort_key` (or by the given
    ``keys``, one per term, equal to it), the number first, made without flattening."""
    if not global_parameters.evaluate:  # inside sympy's evaluate(False): what Add would do
        return sp.Add(*terms)
    if len(terms) < 2:
        return terms[0] if terms else sp.S.Zero
    ks = [sort_key(t) for t in terms] if keys is None else keys
    order = sorted(range(len(terms)), key=ks.__getitem__)
    args = [terms[i] for i in order]
    numbers = [i for i, t in enumerate(args) if t.is_Number]
    if numbers and numbers[0]:  # Add.flatten puts the number first (its class sorts first anyway)
        args.insert(0, args.pop(numbers[0]))
    return sp.Add._from_args(args, True)
