"""The ``recursion`` block: the recursive Newton-Euler route of a built-in tree model, live from
``POST /api/derive/newton-euler`` (lesson 17).

Keys: ``model`` (a built-in whose bodies are a kinematic tree), optional ``steps`` (the step ids to
show, e.g. ``[ne_base, ne_out_forearm, ne_in_forearm, ne_check]``; default all), ``title``. The
loader checks that the model is a tree the recursion accepts and that every step id is one the
recursion makes for it, so a typo is reported with its line instead of showing nothing.
"""

from __future__ import annotations

import functools
from typing import Any

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.builtin import load_builtin
from lagrangelab.core.symbolic.newton_euler import refusal
from lagrangelab.lessons.reader_base import BlockReader
from lagrangelab.lessons.spec import suggest

__all__ = ["RecursionBlocks", "recursion_step_ids"]


@functools.lru_cache(maxsize=32)
def recursion_step_ids(model_id: str) -> tuple[str, ...]:
    """The step ids the recursion makes for a built-in tree model (from its links: no algebra)."""
    model = load_builtin(model_id)
    err = refusal(model)
    if err is not None:
        raise err
    moving = [lk.name for lk in model.tree or [] if lk.parent is not None]
    return ("ne_base", *(f"ne_out_{n}" for n in moving), *(f"ne_in_{n}" for n in reversed(moving)),
            "ne_torques", "ne_check")


class RecursionBlocks(BlockReader):
    """``recursion`` blocks."""

    def _check_recursion(self, data: dict[str, Any], line: int, block: dict[str, Any]) -> None:
        model = self._model_of(data, line, "recursion")
        if model is None:
            return
        try:
            known = recursion_step_ids(model)
        except ModelError as err:
            self.error(self.at("model", line), f"The recursion does not apply to '{model}': {err.message}")
            return
        steps = data.get("steps")
        if steps is None:
            return
        if not isinstance(steps, list) or not steps or not all(isinstance(s, str) for s in steps):
            self.error(self.at("steps", line), "'steps' must be a list of step ids, e.g. [ne_base, ne_check].")
            return
        for s in steps:
            if s not in known:
                self.error(self.at("steps", line), f"Unknown recursion step '{s}'{suggest(s, known)}; "
                                                   f"for '{model}' they are {', '.join(known)}.")
