"""Texts printed elsewhere of the objects a derivation holds, taken by identity.

The deriving worker's printer process prints completed steps (:mod:`lagrangelab.app.print_ahead`) and
sends back, besides each step's JSON text, the LaTeX, the sympy text and what
:func:`.forms.expr_json` says of the size of every value the steps show (:func:`.printed_steps.held_values`).
The worker's printers keep them here, by ``id`` of the worker's own objects (kept alive here, so
that no other object takes their ``id``): the rest of the answer shows the same objects again
(``mass_matrix``, ``coriolis_matrix``, ``equations``, the Christoffel symbols), and a display form
the printer made (on its copy) to print it (:class:`.shown.Shown`, :class:`.shown.ShownMatrix`) is written from
those texts here without being made (:meth:`.forms.Printers.held_json`).
"""

from __future__ import annotations

from typing import Any

from lagrangelab.core.symbolic.shown import Shown, ShownMatrix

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

    def scalar(self, value: Shown) -> dict[str, Any] | None:
        """:func:`.forms.expr_json` of a display form not made here, from its texts and size;
        None when they were not taken."""
        la, sy, size = self.latex.get(id(value)), self.sympy.get(id(value)), self.sizes.get(id(value))
        return None if la is None or sy is None or size is None else {"latex": la, "sympy": sy} | dict(size)

    def matrix(self, value: ShownMatrix) -> tuple[str, list[str], list[dict[str, Any]], list[str]] | None:
        """A matrix of display forms not made here: its LaTeX, and its entries' sympy texts,
        sizes and LaTeX (what :func:`.forms.matrix_json` writes it of); None when any was not
        taken."""
        la = self.latex.get(id(value))
        texts = [self.sympy.get(id(e)) for e in value.entries]
        sizes = [self.sizes.get(id(e)) for e in value.entries]
        latex = [self.latex.get(id(e)) for e in value.entries]
        if la is None or None in texts or None in latex or any(z is None for z in sizes):
            return None
        return la, texts, sizes, latex  # type: ignore[return-value]
