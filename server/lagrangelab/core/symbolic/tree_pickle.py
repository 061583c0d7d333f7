"""Pickling sympy trees as they stand: a sum, a product or a power is rebuilt from its arguments
without being evaluated again.

sympy pickles an expression as its class and arguments and rebuilds it by calling the class,
which evaluates it again: a sum's terms are flattened, collected and sorted, a product's factors
likewise, each node at the cost of building it the first time. The trees a derivation holds are
already in that canonical form, so the work gives back the tree it was given: the six-axis
arm's steps took 392 ms to unpickle so and 29 ms rebuilt directly, and printed to the same
bytes. Here ``Add`` and ``Mul`` are rebuilt by ``_from_args`` (the constructor sympy's own
evaluation ends with) and ``Pow`` with ``evaluate=False``; every other object (a subclass of
these among them) pickles as it always does. A tree built unevaluated on purpose comes back
unevaluated, as it was, where sympy's pickling would have evaluated it.

What is pickled so unpickles with the plain :func:`pickle.loads` (the rebuilders are
module-level functions of this module).
"""

from __future__ import annotations

import copyreg
import io
import pickle
from typing import IO, Any

import sympy as sp

__all__ = ["dumps", "pickler"]


def _assoc_op(cls: type, args: tuple) -> Any:
    """A sum or product of ``args``, already canonical, as it stands."""
    return cls._from_args(args)  # type: ignore[attr-defined]


def _power(base: Any, exp: Any) -> Any:
    return sp.Pow(base, exp, evaluate=False)


def _reduce_assoc_op(obj: Any) -> tuple:
    return _assoc_op, (type(obj), obj.args)


def _reduce_power(obj: Any) -> tuple:
    return _power, obj.args


#: copyreg's table with sympy's sums, products and powers rebuilt as they stand
_TABLE = copyreg.dispatch_table.copy()
_TABLE.update({sp.Add: _reduce_assoc_op, sp.Mul: _reduce_assoc_op, sp.Pow: _reduce_power})


def pickler(file: IO[bytes]) -> pickle.Pickler:
    """A pickler writing to ``file`` (highest protocol) that pickles sympy trees as they stand;
    its memo holds across its ``dump`` calls."""
    out = pickle.Pickler(file, protocol=pickle.HIGHEST_PROTOCOL)
    out.dispatch_table = _TABLE
    return out


def dumps(obj: Any) -> bytes:
    """:func:`pickle.dumps` of ``obj`` (highest protocol), its sympy trees as they stand."""
    buffer = io.BytesIO()
    pickler(buffer).dump(obj)
    return buffer.getvalue()
