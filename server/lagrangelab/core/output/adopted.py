"""Texts printed elsewhere of the objects a derivation holds, taken by identity.

A fork of the deriving worker prints completed steps (:mod:`lagrangelab.app.print_ahead`) and
sends back, besides each step's JSON text, the LaTeX, the sympy text and what
:func:`.forms.expr_json` says of the size of every value the steps show (:func:`.printed_steps.held_values`).
The worker's printers keep them here, by ``id`` of the worker's own objects (kept alive here, so
that no other object takes their ``id``): the rest of the answer shows the same objects again
(``mass_matrix``, ``coriolis_matrix``, ``equations``, the Christoffel symbols), and a display form
the fork made to print it (:class:`.shown.Shown`, :class:`.shown.ShownMatrix`) is written from
those texts here without being made.
"""

from __future__ import annotations

from typing import Any

from lagrangelab.core.symbolic.shown import Shown, ShownMatrix, is_zero_form

__all__ = ["Adopted"]


class Adopted:
    """The texts and sizes of values printed elsewhere, by ``id``."""

    def __init__(self) -> None:
        self.latex: dict[int, str] = {}
        self.sympy: dict[int, str] = {}
        self.sizes: dict[int, dict[str, Any]] = {}
        self.plain: set[int] = set()  #: (shown as they are: nothing rounded)
        self._kept: list[Any] = []

    def take(self, values: list[Any], latex: list[str | None], sympy: list[str | None],
             sizes: list[dict[str, Any] | None]) -> None:
        """``latex[i]``, ``sympy[i]`` and ``sizes[i]`` as those of ``values[i]`` (None: not given)."""
        self._kept.extend(values)
        for v, la, sy, size in zip(values, latex, sympy, sizes, strict=True):
            if la is not None:
                self.latex[id(v)] = la
            if sy is not None:
                self.sympy[id(v)] = sy
            if size is not None:
                self.sizes[id(v)] = size
                if not size["rounded"]:
                    self.plain.add(id(v))

    def json(self, value: Any, vector: bool | None, big_latex_chars: int) -> dict[str, Any] | None:
        """:func:`.forms.expr_json` of a display form not made here, written from its texts and
        (a matrix) its entries' texts and sizes as ``expr_json`` writes it of the printed form;
        None when any of them was not taken."""
        la, sy = self.latex.get(id(value)), self.sympy.get(id(value))
        if isinstance(value, Shown):
            size = self.sizes.get(id(value))
            return None if la is None or sy is None or size is None else {"latex": la, "sympy": sy} | dict(size)
        if not isinstance(value, ShownMatrix) or la is None:
            return None
        texts = [self.sympy.get(id(e)) for e in value.entries]
        sizes = [self.sizes.get(id(e)) for e in value.entries]
        latex = [self.latex.get(id(e)) for e in value.entries]
        if None in texts or None in latex or any(z is None for z in sizes):
            return None
        return _matrix_json(value, vector, la, texts, sizes, latex, big_latex_chars)  # type: ignore[arg-type]


def _matrix_json(value: ShownMatrix, vector: bool | None, la: str, texts: list[str], sizes: list[dict[str, Any]],
                 latex: list[str], big_latex_chars: int) -> dict[str, Any]:
    """``expr_json`` of a matrix (its ``sympy`` a list for a column vector, else rows; ``size``,
    ``big``, ``rounded`` and, big, every entry's ``latex`` and size) from its entries' texts."""
    rows, cols = value.shape
    column = (cols == 1 if vector is None else vector) and cols == 1
    nonzero = [not is_zero_form(e) for e in value.entries]
    size = {"rows": rows, "cols": cols, "nonzero": sum(nonzero),
            "terms": sum(z["size"]["terms"] for z, nz in zip(sizes, nonzero, strict=True) if nz),
            "latex_chars": len(la), "sympy_chars": sum(len(t) for t in texts)}
    big = len(la) > big_latex_chars
    out: dict[str, Any] = {"latex": la, "sympy": texts if column else [texts[i * cols:(i + 1) * cols] for i in range(rows)],
                           "shape": [rows, cols], "size": size, "big": big, "rounded": any(z["rounded"] for z in sizes)}
    if big:
        entries: list[dict[str, Any]] = [{"latex": t} | z for t, z in zip(latex, sizes, strict=True)]
        size["largest_entry_latex_chars"] = max(en["size"]["latex_chars"] for en in entries)
        out["entries"] = entries if column else [entries[i * cols:(i + 1) * cols] for i in range(rows)]
    return out
