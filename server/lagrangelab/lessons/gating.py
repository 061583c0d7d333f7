"""Derive it yourself first: the derive blocks that show an exercise's answer, and their gates.

An exercise's answer is *shown* by a derive block of the same lesson when that block is about the
same model and one of the equations it displays (its step's equations, or those its
``equations`` list keeps) equals the exercise's target, or its negative, or holds it as an entry
of a displayed matrix or vector. The target is resolved exactly as ``POST /api/check`` resolves it
(:func:`lagrangelab.core.symbolic.check.resolve_target`) and compared with the same identity test
(:func:`~lagrangelab.core.symbolic.simplify.is_zero`); a target that is a plain number (a zero
Christoffel symbol, say) is never taken as shown, since every derivation displays some zeros.

The rules (see ``docs/lessons-format.md``, "Derive it yourself first"):

- a derive block that shows an answer *before* its exercise must say ``gate: <exercise id>``, or
  the lesson is refused there (the block is not served, the problem names file and line);
- a derive block that shows an answer *after* its exercise is gated by the loader itself;
- a derive block may show the answer of one exercise only (split it with ``equations``);
- a ``gate`` names an exercise of the same lesson that has an ``id``.

A gated block is served with ``gate: "<exercise id>"``; the page keeps it closed until the student
has attempted that exercise or asks to reveal it (``POST /api/reveal``).

No web imports: the derivations come from a callback (the app's cached service, in the tests the
same), so that this module stays beside the loader.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.symbolic.check import resolve_target
from lagrangelab.core.symbolic.simplify import is_zero

__all__ = ["Pair", "shown_expressions", "shows", "find_pairs", "gate_problems"]

#: (file line, message) of a problem found while gating a lesson
Problem = tuple[int, str]


@dataclass(frozen=True)
class Pair:
    """A derive block that shows the answer of an exercise of the same lesson."""

    derive: dict[str, Any]
    exercise: dict[str, Any]

    @property
    def before(self) -> bool:
        """Is the derivation above the exercise on the page?"""
        return int(self.derive["line"]) < int(self.exercise["line"])


def shown_expressions(derivation: Any, step: str | None, equations: Iterable[str] | None = None) -> list[sp.Expr]:
    """Every expression that derive step ``step`` displays (matrix entries one by one), keeping
    only the equations whose left-hand side is in ``equations`` when it is given."""
    keep = set(equations) if equations else None
    out: list[sp.Expr] = []
    for st in derivation.steps:
        if st.id != step:
            continue
        for eq in st.equations:
            if keep is not None and eq.lhs not in keep:
                continue
            rhs = eq.rhs
            if isinstance(rhs, (sp.MatrixBase, list, tuple)):
                out.extend(sp.sympify(x) for x in rhs)
            else:
                out.append(sp.sympify(rhs))
    return out


def shows(expected: sp.Expr, shown: Iterable[sp.Expr]) -> bool:
    """Does one of ``shown`` equal ``expected`` or ``-expected`` identically? (Never for a number.)"""
    expected = sp.sympify(expected)
    if not expected.free_symbols:
        return False
    for expr in shown:
        if expr.free_symbols != expected.free_symbols:
            continue
        if is_zero(expr - expected) or is_zero(expr + expected):
            return True
    return False


def _same_model(a: Any, b: Any) -> bool:
    return a is not None and a == b


def find_pairs(blocks: list[dict[str, Any]], secrets: dict[str, dict[str, Any]],
               derivation_of: Callable[[Any], Any]) -> list[Pair]:
    """The (derive block, exercise) pairs of one lesson's ``blocks`` in which the derivation shows
    the exercise's answer. ``derivation_of(model)`` derives a block's model (an id or a model
    file's data); a model that does not derive pairs nothing (the loader reports it elsewhere)."""
    exercises = [b for b in blocks if b.get("kind") == "exercise" and "error" not in b]
    derives = [b for b in blocks if b.get("kind") == "derive" and "error" not in b]
    pairs: list[Pair] = []
    for ex in exercises:
        target = secrets.get(ex["id"], {}).get("target") or ex.get("target")
        same = [d for d in derives if _same_model(d.get("model"), ex.get("model"))]
        if not same or not target:
            continue
        try:
            derivation = derivation_of(ex["model"])
            expected = resolve_target(derivation, target)
        except ModelError:
            continue
        for d in same:
            if shows(expected, shown_expressions(derivation, d.get("step"), d.get("equations"))):
                pairs.append(Pair(d, ex))
    return pairs


def _exercise_name(ex: dict[str, Any]) -> str:
    return f"exercise '{ex['id']}' (line {ex['line']}, target {ex.get('target')})"


def gate_problems(blocks: list[dict[str, Any]], secrets: dict[str, dict[str, Any]],
                  stable_ids: dict[str, int], derivation_of: Callable[[Any], Any],
                  gate_line: Callable[[dict[str, Any]], int]) -> list[tuple[dict[str, Any], Problem]]:
    """Gate one lesson's derive blocks: set ``block["gate"]`` where the loader gates a block
    itself, and return ``(block, (line, message))`` for each block the lesson must not serve.
    ``gate_line(block)`` is the file line of a block's ``gate`` key (its fence line without one)."""
    exercises = {b["id"]: b for b in blocks if b.get("kind") == "exercise"}
    problems: list[tuple[dict[str, Any], Problem]] = []
    for d in blocks:
        gate = d.get("gate")
        if d.get("kind") != "derive" or gate is None or "error" in d:
            continue
        if not isinstance(gate, str) or gate not in exercises or gate not in stable_ids:
            problems.append((d, (gate_line(d), f"'gate' must be the id of an exercise of this lesson "
                                               f"(got {gate!r}; exercises: {', '.join(sorted(stable_ids)) or 'none'}).")))
    bad = {id(d) for d, _ in problems}
    by_block: dict[int, list[Pair]] = {}
    for pair in find_pairs(blocks, secrets, derivation_of):
        if id(pair.derive) not in bad:
            by_block.setdefault(id(pair.derive), []).append(pair)
    for pairs in by_block.values():
        d = pairs[0].derive
        problem = _block_problem(d, pairs, stable_ids, gate_line)
        if problem is not None:
            problems.append((d, problem))
        elif d.get("gate") is None:
            d["gate"] = pairs[0].exercise["id"]  # after its exercise: the loader gates it itself
    return problems


def _block_problem(d: dict[str, Any], pairs: list[Pair], stable_ids: dict[str, int],
                   gate_line: Callable[[dict[str, Any]], int]) -> Problem | None:
    """Why derive block ``d`` (showing the answers of ``pairs``) cannot be served, or None."""
    names = sorted({p.exercise["id"] for p in pairs})
    if len(names) > 1:
        return (d["line"], f"This '{d.get('step')}' derivation shows the answers of "
                           f"{', '.join(_exercise_name(p.exercise) for p in pairs)}; a derivation may show the "
                           "answer of one exercise only: keep fewer equations ('equations: [...]') or ask "
                           "one of them for something the page does not show.")
    ex = pairs[0].exercise
    if ex["id"] not in stable_ids:
        return (ex["line"], f"This exercise's answer is shown by the '{d.get('step')}' derivation at line "
                            f"{d['line']}; give the exercise an 'id' so that the derivation can be gated by it.")
    gate = d.get("gate")
    if gate is not None and gate != ex["id"]:
        return (gate_line(d), f"'gate: {gate}' names another exercise than the one whose answer this "
                              f"derivation shows, {_exercise_name(ex)}.")
    if gate is None and pairs[0].before:
        return (d["line"], f"This '{d.get('step')}' derivation shows the answer of {_exercise_name(ex)} "
                           f"before it: add 'gate: {ex['id']}' (the page keeps it closed until the student "
                           "has tried the exercise) or ask the exercise for something the page does not show.")
    return None
