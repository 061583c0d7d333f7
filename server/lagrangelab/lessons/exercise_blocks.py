"""The checks of the ``derive`` and ``exercise`` blocks: the step a derivation shows (checked
against the real one later, by :meth:`~.library.LessonLibrary.check_steps`), an exercise's target,
its per-student ``variant`` ranges, and what stays on the server (answer, solution, hint)."""

from __future__ import annotations

import math
from typing import Any

from lagrangelab.core.symbolic.check import TARGETS
from lagrangelab.core.symbolic.derivation import STEP_IDS
from lagrangelab.lessons.markdown import render_markdown
from lagrangelab.lessons.numbers import is_number
from lagrangelab.lessons.reader_base import BlockReader
from lagrangelab.lessons.spec import ID_RE, suggest


class ExerciseBlocks(BlockReader):
    """``derive`` and ``exercise`` blocks."""

    def _check_derive(self, data: dict[str, Any], line: int, block: dict[str, Any]) -> None:
        model = self._model_of(data, line, "derive")
        spec = self._use_model(model, block)
        step = self._need(data, "step", line, "derive")
        eqs = data.get("equations")
        if eqs is not None and (not isinstance(eqs, list) or not all(isinstance(e, str) for e in eqs)):
            self.error(self.at("equations", line), "'equations' must be a list of left-hand-side names, e.g. [M_11, M_12].")
            eqs = None
        if step is not None and model is not None and (step not in STEP_IDS or eqs):
            # A model may add steps of its own (the mobile robot), and the equations a step shows
            # depend on the model: both are checked against the real derivation by
            # LessonLibrary.check_steps, never silently accepted.
            block["step_checked"] = False
            self.deferred.append({"file": self.rel, "line": self.at("step", line), "model": spec, "step": step,
                                  "equations": eqs or [], "equations_line": self.at("equations", line),
                                  "block": block})
        if "reveal" in data and not isinstance(data["reveal"], bool):
            self.error(self.at("reveal", line), "'reveal' must be true or false.")
        if "gate" in data and (not isinstance(data["gate"], str) or not ID_RE.match(data["gate"])):
            self.error(self.at("gate", line), f"'gate' must be the id of an exercise of this lesson (got {data['gate']!r}).")
        block["_gate_line"] = self.at("gate", line)

    def _check_exercise(self, data: dict[str, Any], line: int, block: dict[str, Any]) -> None:
        model = self._model_of(data, line, "exercise")
        spec = self._use_model(model, block)
        target = self._need(data, "target", line, "exercise")
        prompt = self._need(data, "prompt", line, "exercise")
        if target is not None:
            self._check_target(target, model, self.at("target", line))
        if prompt is not None:
            block["prompt_html"] = render_markdown(prompt)
        hint = data.get("hint")
        if hint is not None and (not isinstance(hint, str) or not hint.strip()):
            self.error(self.at("hint", line), "'hint' must be Markdown text.")
            hint = None
        if "variant" in data:
            self._check_variant(data["variant"], model, self.at("variant", line), block)
        symbols = data.get("symbols")
        if symbols is not None and (not isinstance(symbols, list) or not all(isinstance(s, str) for s in symbols)):
            self.error(self.at("symbols", line), "'symbols' must be a list of names, e.g. [m, l, theta, theta_dot].")
        eid = data.get("id")
        if eid is not None:
            if not isinstance(eid, str) or not ID_RE.match(eid):
                self.error(self.at("id", line), f"'id' must be a short name of letters, digits, '-', '_' (got {eid!r}).")
            else:
                block["id"] = eid
                block["_stable"] = True
        else:
            block["id"] = f"{target}@{block.get('model_name', model)}" if target and model else block["id"]
        secret: dict[str, Any] = {"model": spec, "target": target}
        if "answer" in data:
            secret["answer"] = data["answer"]
        solution = data.get("solution")
        if solution is not None:
            if not isinstance(solution, str) or not solution.strip():
                self.error(self.at("solution", line), "'solution' must be Markdown text: the worked solution, "
                                                      "shown after the third wrong try.")
            elif eid is None:
                self.error(self.at("solution", line), "An exercise with a 'solution' needs an 'id' (the solution "
                                                      "is looked up by it).")
            else:
                secret["solution_html"] = render_markdown(solution)
                block["has_solution"] = True
        if hint is not None:
            secret["hint_html"] = render_markdown(hint)
            block["has_hint"] = True
        block["_secret"] = secret

    def _check_variant(self, variant: Any, model: str | None, line: int, block: dict[str, Any]) -> None:
        """``variant: {name: [lo, hi]}``: parameters or coordinates of the exercise's model, each
        with a range of numbers ``lo < hi``; served as ``variant`` with the ``defaults`` an
        anonymous visitor answers for (a parameter's default, a coordinate's mid-range)."""
        if model is None:
            return
        data = self.model_data(model)
        params = data.get("parameters") or {}
        coords = list(data.get("coordinates") or [])
        if not isinstance(variant, dict) or not variant:
            self.error(line, "'variant' must map parameter or coordinate names to ranges, e.g. {m1: [1, 3]}.")
            return
        ranges: dict[str, list[float]] = {}
        defaults: dict[str, float] = {}
        for name, span in variant.items():
            if name not in params and name not in coords:
                self.error(line, f"'variant' names '{name}', which is neither a parameter nor a coordinate of the "
                                 f"model{suggest(str(name), [*params, *coords])}.")
                continue
            numbers = isinstance(span, list) and len(span) == 2 and all(
                is_number(v) and math.isfinite(v) for v in span)
            if not numbers or not span[0] < span[1]:
                self.error(line, f"'variant.{name}' must be a range [lo, hi] of two numbers with lo < hi, got {span!r}.")
                continue
            ranges[str(name)] = [float(span[0]), float(span[1])]
            defaults[str(name)] = float(params[name]) if name in params else float(f"{(span[0] + span[1]) / 2:.2g}")
        if ranges:
            block["variant"], block["defaults"] = ranges, defaults

    def _check_target(self, target: str, model: str | None, line: int) -> None:
        arity = {t.partition(":")[0]: (t.partition(":")[2].count(",") + 1 if ":" in t else 0) for t in TARGETS}
        name, _, spec = str(target).partition(":")
        if name not in arity:
            self.error(line, f"Unknown target '{name}'{suggest(name, arity)}; targets: {', '.join(TARGETS)}.")
            return
        parts = [p.strip() for p in spec.split(",")] if spec else []
        if len(parts) != arity[name] or not all(p.isdigit() for p in parts):
            example = next(t for t in TARGETS if t.startswith(name))
            self.error(line, f"Target '{target}' must look like '{example}' with 1-based indices.")
            return
        n = 3 if name == "body_frame_equation" else None
        if n is None and model is not None:
            data = self.model_data(model)
            n = len(data.get("coordinates", []))
        if n and any(not 1 <= int(p) <= n for p in parts):
            self.error(line, f"Index out of range in target '{target}': the model has {n} coordinates.")
