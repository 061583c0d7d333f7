"""The checks of the page blocks: a ``concept`` check (its choices and what stays on the
server), a ``scene``, a ``figure`` (rendered on the server), a ``note`` (gated or not), and the
Markdown images of the page."""

from __future__ import annotations

import html
from typing import Any

from lagrangelab.lessons.markdown import render_inline, render_markdown
from lagrangelab.lessons.reader_base import BlockReader
from lagrangelab.lessons.spec import (
    CHOICE_KEYS,
    CONCEPT_KINDS,
    FIGURE_RE,
    FIGURES_DIR,
    ID_RE,
    suggest,
)


class PageBlocks(BlockReader):
    """``concept``, ``scene``, ``figure`` and ``note`` blocks, and the page's images."""

    def _check_concept(self, data: dict[str, Any], line: int, block: dict[str, Any]) -> None:
        """A concept check: a multiple-choice (``choices``) or true/false (``answer``) question with
        an explanation per choice. The correct choice and the explanations stay on the server."""
        cid = data.get("id")
        if cid is None:
            self.error(line, "A 'concept' block needs an 'id', unique across the course (answers are recorded by it).")
        elif not isinstance(cid, str) or not ID_RE.match(cid):
            self.error(self.at("id", line), f"'id' must be a short name of letters, digits, '-', '_' (got {cid!r}).")
        else:
            block["id"] = cid
            block["_stable"] = True
        prompt = self._need(data, "prompt", line, "concept")
        if prompt is not None:
            block["prompt_html"] = render_markdown(prompt)
        kind = data.get("kind", "truefalse" if "answer" in data and "choices" not in data else "choice")
        if kind not in CONCEPT_KINDS:
            self.error(self.at("kind", line), f"'kind' must be 'choice' or 'truefalse' (got {kind!r}).")
            return
        block["style"] = kind
        texts: list[str] = []
        explanations: list[str] = []
        claims: list[Any] = []
        correct: list[int] = []
        if kind == "truefalse":
            answer = data.get("answer")
            if not isinstance(answer, bool):
                self.error(self.at("answer", line), "A true/false concept check needs 'answer: true' or 'answer: false'.")
            for which in ("explain_true", "explain_false"):
                text = data.get(which)
                if not isinstance(text, str) or not text.strip():
                    self.error(self.at(which, line), f"A true/false concept check needs '{which}': the explanation "
                                                     f"shown to a student who answers {which[8:]}.")
            if "choices" in data:
                self.error(self.at("choices", line), "A true/false concept check has 'answer', not 'choices'.")
            texts = ["True", "False"]
            explanations = [str(data.get("explain_true") or ""), str(data.get("explain_false") or "")]
            claims = [True, False]
            correct = [0 if answer is True else 1] if isinstance(answer, bool) else []
        else:
            for key in ("answer", "explain_true", "explain_false"):
                if key in data:
                    self.error(self.at(key, line), f"'{key}' belongs to a true/false check (kind: truefalse); "
                                                   "a multiple-choice check marks its right choice with 'correct: true'.")
            choices = data.get("choices")
            at = self.at("choices", line)
            if not isinstance(choices, list) or len(choices) < 2:
                self.error(at, "A 'concept' block needs 'choices': a list of at least two choices, each with "
                               "'text' and 'explain' (and 'correct: true' on the right one).")
                choices = choices if isinstance(choices, list) else []
            for i, choice in enumerate(choices):
                where = self._item_line(at, i)
                if not isinstance(choice, dict):
                    self.error(where, f"Choice {i + 1} must be keys 'text', 'explain' (and 'correct: true' on the right one).")
                    continue
                for key in choice:
                    if key not in CHOICE_KEYS:
                        self.error(where, f"Unknown key '{key}' in choice {i + 1}{suggest(str(key), CHOICE_KEYS)}; "
                                          f"a choice takes {', '.join(sorted(CHOICE_KEYS))}.")
                for key in ("text", "explain"):
                    if not isinstance(choice.get(key), str) or not str(choice.get(key)).strip():
                        self.error(where, f"Choice {i + 1} needs '{key}'" + (
                            " (the explanation shown when a student picks it)." if key == "explain" else "."))
                flag = choice.get("correct", False)
                if not isinstance(flag, bool):
                    self.error(where, f"'correct' of choice {i + 1} must be true or false.")
                elif flag:
                    correct.append(i)
                texts.append(str(choice.get("text") or ""))
                explanations.append(str(choice.get("explain") or ""))
                claims.append(choice.get("claim"))
            if choices and not correct:
                self.error(at, "No choice is marked 'correct: true'; mark the right one.")
            elif len(correct) > 1:
                self.error(self._item_line(at, correct[1]),
                           f"Choices {', '.join(str(i + 1) for i in correct)} are all marked correct; a concept "
                           "check has exactly one right choice.")
        block["choices_html"] = [render_inline(t) for t in texts]
        block["_secret"] = {"correct": correct[0] if len(correct) == 1 else None,
                            "explanations_html": [render_markdown(e) for e in explanations], "claims": claims}

    def _check_scene(self, data: dict[str, Any], line: int, block: dict[str, Any]) -> None:
        self._model_of(data, line, "scene")
        height = data.get("height")
        if height is not None and (not isinstance(height, int) or not 150 <= height <= 1200):
            self.error(self.at("height", line), "'height' must be a whole number of pixels from 150 to 1200.")

    def _check_figure(self, data: dict[str, Any], line: int, block: dict[str, Any]) -> None:
        """A figure from web/figures/, rendered into the page on the server (it reads offline and
        without JavaScript): ``src`` (a file name), ``alt`` (required), ``caption``, ``width``."""
        src = self._need(data, "src", line, "figure")
        alt = self._need(data, "alt", line, "figure")
        if src is not None:
            if not FIGURE_RE.match(src):
                self.error(self.at("src", line), f"'src' must be the name of an .svg or .png file in web/figures/ "
                                                 f"(lowercase words joined by '-'), got {src!r}.")
            elif not (FIGURES_DIR / src).is_file():
                known = sorted(p.name for p in FIGURES_DIR.glob("*")) if FIGURES_DIR.is_dir() else []
                self.error(self.at("src", line), f"There is no figure '{src}' in web/figures/{suggest(src, known)}.")
        width = data.get("width")
        if width is not None and (isinstance(width, bool) or not isinstance(width, int) or not 100 <= width <= 1200):
            self.error(self.at("width", line), "'width' must be a whole number of pixels from 100 to 1200.")
        caption = data.get("caption")
        if caption is not None and not isinstance(caption, str):
            self.error(self.at("caption", line), "'caption' must be Markdown text.")
        if src is not None and alt is not None:
            style = f' style="max-width: {int(width)}px"' if isinstance(width, int) and not isinstance(width, bool) else ""
            cap = f"<figcaption>{render_inline(caption)}</figcaption>" if isinstance(caption, str) else ""
            block["figure_html"] = (f'<figure class="figure" id="figure-{html.escape(src.rsplit(".", 1)[0])}">'
                                    f'<img src="/static/figures/{html.escape(src)}" alt="{html.escape(alt.strip())}"'
                                    f'{style} loading="lazy">{cap}</figure>')

    def _check_images(self, tokens: list, offset: int) -> None:
        """A Markdown image must have alt text and be a figure the app serves (the pages work offline)."""
        for tok in tokens:
            if tok.type != "inline" or not tok.children:
                continue
            line = offset + (tok.map[0] if tok.map else 0) + 1
            for child in tok.children:
                if child.type != "image":
                    continue
                src = str(child.attrs.get("src", ""))
                alt = "".join(c.content for c in (child.children or []))
                name = src.removeprefix("/static/figures/")
                if not alt.strip():
                    self.error(line, f"The image '{src}' needs alt text: ![what it shows]({src}).")
                if not src.startswith("/static/figures/") or not FIGURE_RE.match(name):
                    self.error(line, f"The image '{src}' must be a figure the app serves, '/static/figures/<name>.svg' "
                                     "(a file in web/figures/), so that the page works offline.")
                elif not (FIGURES_DIR / name).is_file():
                    self.error(line, f"There is no figure '{name}' in web/figures/.")

    def _check_note(self, data: dict[str, Any], line: int, block: dict[str, Any]) -> None:
        """A note; with ``gate: <exercise id>`` (prose that gives that exercise's answer away) its
        text is not served with the lesson but by ``GET /api/lessons/{slug}/notes/{id}``, which
        the page asks once the student has attempted the exercise or revealed it."""
        text = self._need(data, "text", line, "note")
        if "title" in data and not isinstance(data["title"], str):
            self.error(self.at("title", line), "'title' must be a line of text.")
        gate = data.get("gate")
        if gate is not None and (not isinstance(gate, str) or not ID_RE.match(gate)):
            self.error(self.at("gate", line), f"'gate' must be the id of an exercise of this lesson (got {gate!r}).")
            gate = None
        if text is None:
            return
        if gate is None:
            block["text_html"] = render_markdown(text)
        else:
            block["gate"] = gate
            block["_secret"] = {"text_html": render_markdown(text)}
            block["_note_gate_line"] = self.at("gate", line)
            block["_withhold"] = {"text"}

