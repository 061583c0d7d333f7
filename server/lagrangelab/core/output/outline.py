"""The display forms of one derivation, each printed once and only when asked for.

``POST /api/derive`` answers in full (every expression's LaTeX and sympy text) or, with
``"detail": "outline"``, by structure: an expression whose tree has more than
:data:`.forms.DEFER_NODES` nodes is sent without its text, with ``size``, ``summary`` and
``"deferred": "<path>"``, the path of that part in the answer (``mass_matrix/entries/0/1``,
``steps/<id>/equations/3``, ``christoffel/sympy/0/1/2``; a list's items by index, the steps by
their id). :meth:`Display.part` prints one part (or a whole step, ``steps/<id>``) in full.

One :class:`Display` per derivation holds the printers (their memos shared by the outline and
the full forms: the full answer after an outline prints only what the outline did not), the
outline once made and the parts already printed: nothing is printed twice while it is kept.
The memos of a large derivation are large (every printed subexpression): a holder that keeps
many displays calls :meth:`Display.forget_memos` on the older ones. :attr:`Display.work` counts what was printed (``serialized``: the full answer,
``outlined``: the outline, ``parts``).
"""

from __future__ import annotations

import threading
from collections import Counter
from collections.abc import Callable
from typing import Any

from lagrangelab.core.errors import ModelError
from lagrangelab.core.output.forms import Pending, Printers, step_json
from lagrangelab.core.output.serialize import answer_text, derivation_json, derivation_text
from lagrangelab.core.symbolic.records import Derivation, Step

__all__ = ["DETAILS", "Display", "place"]

#: what ``POST /api/derive`` may be asked for
DETAILS = ("full", "outline")


def place(node: Any, path: str, parts: dict[str, Callable[[], Any]]) -> Any:
    """``node`` with each :class:`Pending` in it named by its path (``deferred`` keeps the
    path; a pending list item, a sympy text, becomes null) and its maker kept in ``parts``."""
    if isinstance(node, Pending):
        parts[path] = node.make
        return None
    if isinstance(node, dict):
        for k, v in node.items():
            if k == "deferred" and isinstance(v, Pending):
                parts[path] = v.make
                node[k] = path
            elif isinstance(v, (dict, list, Pending)):
                node[k] = place(v, f"{path}/{k}" if path else k, parts)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            if isinstance(v, (dict, list, Pending)):
                node[i] = place(v, f"{path}/{i}", parts)
    return node


class Display:
    """The display forms of one derivation (``derivation`` may be set once it is done: the
    steps are printed as they are derived)."""

    def __init__(self, printers: Printers, derivation: Derivation | None = None) -> None:
        self.printers = printers
        self.derivation = derivation
        self._outline_printers = printers.outline()
        self._parts: dict[str, Callable[[], Any]] = {}
        self._outline: bytes | None = None
        self._made: dict[str, Any] = {}
        self._lock = threading.RLock()
        self.work: Counter[str] = Counter()
        #: steps printed elsewhere (:mod:`.printed_steps`): their JSON texts by id, in the
        #: answer with each detail (``full``, ``outline``)
        self.printed: dict[str, dict[str, bytes]] = {}

    def forget_memos(self) -> None:
        """Let go of the printers' memos (and the makers of the parts, which hold them); the
        parts already printed are kept. What is asked for later is printed with new printers."""
        with self._lock:
            self.printers = Printers(self.printers.names, self.printers.roles)
            self._outline_printers = self.printers.outline()
            self._parts, self._outline = {}, None

    def printers_for(self, detail: str) -> Printers:
        """The printers of the answer with ``detail`` (``outline``: in outline mode, sharing
        the full printers' memos)."""
        return self.printers if detail == "full" else self._outline_printers

    @classmethod
    def of(cls, d: Derivation) -> Display:
        return cls(Printers.for_model(d.model), d)

    def step(self, step: Step, detail: str) -> dict[str, Any]:
        """One step's JSON (as streamed), in full or as in the outline."""
        if detail == "full":
            return step_json(step, self.printers)
        return place(step_json(step, self._outline_printers), f"steps/{step.id}", self._parts)

    def text(self, detail: str) -> bytes:
        """The answer of ``POST /api/derive`` as compact JSON text: the outline made once (and
        kept), the full answer made when asked (its holder keeps it; its printers' memos make
        a second one cheap)."""
        with self._lock:
            d = self._done()
            if detail == "full":
                self.work["serialized"] += 1
                return derivation_text(d, self.printers, self.printed.get("full"))
            if self._outline is None:
                out = derivation_json(d, self._outline_printers, self.printed.get("outline"))
                for key, value in out.items():
                    if key == "steps":
                        for s in value:
                            if not isinstance(s, bytes):  # (a step printed elsewhere: its parts are found when asked for)
                                place(s, f"steps/{s['id']}", self._parts)
                    else:
                        out[key] = place(value, key, self._parts)
                self._outline = answer_text(out)
                self.work["outlined"] += 1
            return self._outline

    def part(self, path: str) -> Any:
        """The full JSON of the part at ``path``: a ``deferred`` path of the outline, or a whole
        step, ``steps/<id>``. Printed once (and what it shares with others, once)."""
        with self._lock:
            hit = self._made.get(path)
            if hit is None:
                self.text("outline")  # (its paths are known once it is made)
                make = self._parts.get(path)
                if make is None and self._printed_step(path) is not None:  # its parts' makers, made here now
                    self.step(self._printed_step(path), "outline")  # type: ignore[arg-type]
                    make = self._parts.get(path)
                if make is None:
                    make = self._step_maker(path)
                hit = self._made[path] = make()
                self.work["parts"] += 1
            return hit

    def _printed_step(self, path: str) -> Step | None:
        """The step a part's ``path`` is in when the outline has that step's text from elsewhere."""
        printed = self.printed.get("outline", {})
        return next((s for s in self._done().steps if s.id in printed and path.startswith(f"steps/{s.id}/")), None)

    def _step_maker(self, path: str) -> Callable[[], Any]:
        step = next((s for s in self._done().steps if f"steps/{s.id}" == path), None)
        if step is None:
            raise ModelError("bad_shape", f"'{path}' is not a part of this derivation: give a 'deferred' path "
                             "of its outline, or steps/<id> for a whole step.", "path")
        printers = self.printers
        return lambda: step_json(step, printers)

    def _done(self) -> Derivation:
        assert self.derivation is not None, "the derivation is not done"
        return self.derivation
