"""Steps printed by another process, and taken back by the one that serialises the derivation.

A derivation's completed steps can be printed while its later steps are still being derived, by
the worker's printer process (:mod:`lagrangelab.app.print_ahead`, :mod:`lagrangelab.app.step_printer`). What comes back is, for
each step, its compact JSON text (exactly what :func:`.serialize.derivation_text` writes for it)
and the texts of what the steps hold (:func:`held_values`: every equation's right-hand side and,
of a matrix, its entries), so that the rest of the answer, which shows the same objects again
(``mass_matrix`` is the mass-matrix step's matrix, ``christoffel`` the Christoffel step's
symbols, ...), takes their LaTeX and sympy text instead of printing them again
(:meth:`.forms.Printers.adopt`). The printer holds copies of the steps, unpickled as they stand
(:mod:`lagrangelab.core.symbolic.tree_pickle`), so the two agree on each value's position in
:func:`held_values`; the texts are the ones the same printers write, character for character. No
process is started here.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import sympy as sp

from lagrangelab.core.output.forms import Printers, step_json
from lagrangelab.core.output.outline import place
from lagrangelab.core.output.serialize import compact_json
from lagrangelab.core.symbolic.records import Step
from lagrangelab.core.symbolic.shown import Shown, ShownMatrix, made

__all__ = ["PrintedSteps", "adopt", "held_values", "print_steps", "step_text"]


@dataclass
class PrintedSteps:
    """What printing ``steps`` elsewhere gives back: each step's JSON text by its id, and the
    LaTeX and sympy text of each of :func:`held_values` of those steps and what
    :func:`.forms.expr_json` says of its size (None: not made, a matrix's sympy text, which
    the answer never shows as one, and its size, which depends on how it is shown)."""

    texts: dict[str, bytes]
    latex: list[str | None]
    sympy: list[str | None]
    sizes: list[dict[str, Any] | None]


def held_values(steps: Iterable[Step]) -> list[Any]:
    """The expressions ``steps`` show, in order: each equation's right-hand side (a sympy
    expression or matrix, or a display form not made yet: :class:`.shown.Shown`, not made
    here) and, after a matrix, its entries."""
    out: list[Any] = []
    for step in steps:
        for eq in step.equations:
            value = eq.form
            if isinstance(value, sp.MatrixBase):
                out.append(value)
                out.extend(value.flat())
            elif isinstance(value, ShownMatrix):
                out.append(value)
                out.extend(value.entries)
            elif isinstance(value, (sp.Basic, Shown)):
                out.append(value)
    return out


def step_text(step: Step, printers: Printers) -> bytes:
    """One step's JSON as :func:`.serialize.derivation_text` writes it inside the answer (with
    printers in outline mode, as the outline has it: each large part by its path)."""
    out = step_json(step, printers)
    if printers.defer_nodes is not None:
        out = place(out, f"steps/{step.id}", {})
    return compact_json(out)


def print_steps(steps: list[Step], printers: Printers, take: Callable[[int], bool] | None = None) -> PrintedSteps:
    """Print ``steps`` with ``printers`` (their memos shared), then the texts of what they hold
    (found in those memos: little is printed again). ``take(i)``, asked before the i-th step,
    says whether to print it: at the first False the rest are left (another process prints
    them), and what comes back is of the steps printed."""
    texts: dict[str, bytes] = {}
    for i, s in enumerate(steps):
        if take is not None and not take(i):
            steps = steps[:i]
            break
        texts[s.id] = step_text(s, printers)
    values = held_values(steps)
    shown = [not _deferred(printers, v) for v in values]  # (an outline does not print its large parts)
    values = [made(v) if ok else v for v, ok in zip(values, shown, strict=True)]
    latex: list[str | None] = [printers.latex(v) if ok else None for v, ok in zip(values, shown, strict=True)]
    sympy: list[str | None] = [printers.sympy(v) if ok and not isinstance(v, sp.MatrixBase) else None
                               for v, ok in zip(values, shown, strict=True)]
    sizes = [printers.size_json(v) if ok else None for v, ok in zip(values, shown, strict=True)]
    return PrintedSteps(texts, latex, sympy, sizes)


def _deferred(printers: Printers, value: Any) -> bool:
    """Whether an outline leaves ``value`` (or, of a matrix, one of its entries) unprinted (a
    display form not made yet is not made to know it, when its ring element tells)."""
    if isinstance(value, ShownMatrix):
        return any(_deferred(printers, e) for e in value.entries)
    if isinstance(value, sp.MatrixBase):
        return any(printers.deferred(e) for e in value.flat())
    return printers.deferred(value)


def adopt(printers: Printers, steps: list[Step], printed: PrintedSteps) -> dict[str, bytes]:
    """Give ``printers`` the texts ``printed`` has of ``steps``' values (``steps``: the objects of
    this process that were printed elsewhere); the steps' JSON texts, by id."""
    printers.adopt(held_values(steps), printed.latex, printed.sympy, printed.sizes)
    return printed.texts
