"""Reading one lesson file: the front matter, each fenced directive into a live block (its
checks are the mixins of :mod:`.exercise_blocks`, :mod:`.plot_blocks`, :mod:`.page_blocks`), and
the page's HTML with the blocks' secrets and ids set apart."""

from __future__ import annotations

import re
from typing import Any

import yaml

from lagrangelab.lessons.exercise_blocks import ExerciseBlocks
from lagrangelab.lessons.identify_block import check_identify
from lagrangelab.lessons.markdown import MD, MD_LOCK, render_inline
from lagrangelab.lessons.page_blocks import PageBlocks
from lagrangelab.lessons.plot_blocks import PlotBlocks
from lagrangelab.lessons.records import Lesson
from lagrangelab.lessons.recursion_blocks import RecursionBlocks
from lagrangelab.lessons.spec import (
    CODE_LANGUAGES,
    DIRECTIVES,
    FRONT_MATTER_KEYS,
    PAGE_KINDS,
    SECRET_KEYS,
    SLUG_RE,
    body_line,
    suggest,
    yaml_line,
    yaml_message,
)


class LessonReader(ExerciseBlocks, PlotBlocks, PageBlocks, RecursionBlocks):
    """Reads one lesson file; every problem is appended to ``errors`` (never raised)."""

    def _check_identify(self, data: dict[str, Any], line: int, block: dict[str, Any]) -> None:
        """A live identification (:mod:`.identify_block`)."""
        check_identify(data, block, self._model_of(data, line, "identify"), lambda key: self.at(key, line), self.error)

    # -- front matter
    def split(self, text: str) -> tuple[dict[str, Any] | None, str, int]:
        """(front matter, body, number of lines before the body)."""
        lines = text.split("\n")
        if not lines or lines[0].strip() != "---":
            self.error(1, "The file must start with front matter: a line '---', YAML keys "
                          "(slug, title, summary, models, goals), and a closing '---'.")
            return None, text, 0
        for i in range(1, len(lines)):
            if lines[i].strip() in ("---", "..."):
                break
        else:
            self.error(1, "The front matter opened on line 1 is never closed with '---'.")
            return None, "", len(lines)
        try:
            meta = yaml.safe_load("\n".join(lines[1:i])) or {}
        except yaml.YAMLError as err:
            self.error(yaml_line(err, 2), f"Front matter is not valid YAML: {yaml_message(err)}.")
            return None, "\n".join(lines[i + 1:]), i + 1
        if not isinstance(meta, dict):
            self.error(2, "Front matter must be YAML keys (slug, title, summary, models, goals).")
            return None, "\n".join(lines[i + 1:]), i + 1
        meta["_lines"] = {k: self._key_line(lines[1:i], k) + 1 for k in meta}
        return meta, "\n".join(lines[i + 1:]), i + 1

    @staticmethod
    def _key_line(lines: list[str], key: object) -> int:
        for j, text in enumerate(lines):
            if re.match(rf"^{re.escape(str(key))}\s*:", text):
                return j + 1
        return 1

    def check_meta(self, meta: dict[str, Any]) -> dict[str, Any]:
        lines = meta.pop("_lines")
        for key in meta:
            if key not in FRONT_MATTER_KEYS:
                self.error(lines[key], f"Unknown front-matter key '{key}'{suggest(str(key), FRONT_MATTER_KEYS)}.")
        stem = re.sub(r"^\d+[-_]", "", self.path.stem)
        out: dict[str, Any] = {}
        slug = meta.get("slug", stem)
        if not isinstance(slug, str) or not SLUG_RE.match(slug):
            self.error(lines.get("slug", 1), f"'slug' must be lowercase words joined by '-' (got {slug!r}).")
            slug = stem if SLUG_RE.match(stem) else None
        out["slug"] = slug
        for key in ("title", "summary"):
            value = meta.get(key)
            if not isinstance(value, str) or not value.strip():
                self.error(lines.get(key, 1), f"Front matter needs a '{key}' (a line of text).")
                value = (slug or stem) if key == "title" else ""
            out[key] = value.strip()
        goals = meta.get("goals", [])
        if not isinstance(goals, list) or not all(isinstance(g, str) for g in goals):
            self.error(lines.get("goals", 1), "'goals' must be a list of sentences.")
            goals = []
        out["goals"] = goals
        models = meta.get("models", [])
        if isinstance(models, str):
            models = [models]
        if not isinstance(models, list) or not all(isinstance(m, str) for m in models):
            self.error(lines.get("models", 1), "'models' must be a list of built-in model ids.")
            models = []
        for m in models:
            self.check_model(lines.get("models", 1), m)
        out["models"] = models
        kind = meta.get("kind", "lesson")
        if kind not in PAGE_KINDS:
            self.error(lines.get("kind", 1), f"'kind' must be 'lesson' or 'reference' (got {kind!r}).")
            kind = "lesson"
        out["kind"] = kind
        prereq = meta.get("prerequisites", [])
        if not isinstance(prereq, list) or not all(isinstance(p, str) and p.strip() for p in prereq):
            self.error(lines.get("prerequisites", 1), "'prerequisites' must be a list of sentences (Markdown; "
                                                      "link a lesson as [its title](its-slug)).")
            prereq = []
        out["prerequisites"] = prereq
        return out

    # -- directives
    def directive(self, name: str, body: str, line: int, slug: str, counter: dict[str, int]) -> dict[str, Any]:
        """Parse one fenced directive (``line``: the fence's line) into a live block."""
        counter[name] = counter.get(name, 0) + 1
        block: dict[str, Any] = {"id": f"{name}-{counter[name]}", "kind": name, "line": line}
        try:
            data = yaml.safe_load(body) if body.strip() else {}
        except yaml.YAMLError as err:
            msg = f"The '{name}' block is not valid YAML: {yaml_message(err)}."
            self.error(yaml_line(err, line + 1), msg)
            block["error"] = msg
            return block
        if not isinstance(data, dict):
            msg = f"The body of a '{name}' block must be YAML keys, e.g. 'model: pendulum'."
            self.error(line + 1, msg)
            block["error"] = msg
            return block
        before = len(self.errors)
        self._body, self._fence = body, line
        getattr(self, f"_check_{name}")(data, line, block)
        spec = DIRECTIVES[name]
        for key in data:
            if key not in spec:
                self.error(line + 1 + body_line(body, key),
                           f"Unknown key '{key}' in a '{name}' block{suggest(str(key), spec)}; "
                           f"it takes {', '.join(sorted(spec))}.")
        withheld = SECRET_KEYS | block.pop("_withhold", set())  # never served
        for key, value in data.items():
            if key in spec and key not in withheld and key != "model_file":
                block.setdefault(key, value)
        if len(self.errors) > before:
            block["error"] = "; ".join(e.message for e in self.errors[before:])
        return block

    # -- the whole file
    def read(self, order: int) -> Lesson | None:
        try:
            text = self.path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            self.error(1, f"Cannot read the file ({err}).")
            return None
        meta, body, offset = self.split(text.replace("\r\n", "\n"))
        if meta is None:
            return None
        info = self.check_meta(meta)
        if info["slug"] is None:
            return None
        blocks: list[dict[str, Any]] = []
        counter: dict[str, int] = {}
        with MD_LOCK:
            tokens = MD.parse(body, {})
            self._check_images(tokens, offset)
            if (len(tokens) >= 3 and tokens[0].type == "heading_open" and tokens[0].tag == "h1"
                    and tokens[1].content.strip().lower() == info["title"].lower()):
                tokens = tokens[3:]  # the page shows the title already
            for tok in tokens:
                if tok.type != "fence":
                    continue
                name = tok.info.strip().split()[0] if tok.info.strip() else ""
                line = offset + (tok.map[0] if tok.map else 0) + 1
                if name in DIRECTIVES:
                    block = self.directive(name, tok.content, line, info["slug"], counter)
                    blocks.append(block)
                    tok.meta["live"] = block
                elif name.lower() not in CODE_LANGUAGES:
                    msg = (f"Unknown directive '{name}'{suggest(name, DIRECTIVES)}; directives: "
                           f"{', '.join(DIRECTIVES)} (or a code language such as python).")
                    self.error(line, msg)
                    counter["error"] = counter.get("error", 0) + 1
                    block = {"id": f"error-{counter['error']}", "kind": "error", "line": line, "error": msg}
                    blocks.append(block)
                    tok.meta["live"] = block
            page = MD.renderer.render(tokens, MD.options, {})
        seen: set[str] = set()
        secrets: dict[str, dict[str, Any]] = {}
        stable: dict[str, int] = {}
        gate_lines: dict[str, int] = {}
        for b in blocks:
            stable_id = b.pop("_stable", False)
            if b["id"] in seen:
                self.error(b["line"], f"Two blocks share the id '{b['id']}'; give each exercise and concept check its own 'id'.")
                b["id"] = f"{b['id']}~{b['line']}"
                stable_id = False  # a renamed id is not stable: never looked up course-wide
            seen.add(b["id"])
            if stable_id:
                stable[b["id"]] = b["line"]
            secret = b.pop("_secret", None)
            if secret is not None:
                secrets[b["id"]] = secret
            gate_line = b.pop("_gate_line", None)
            if gate_line is not None:
                gate_lines[b["id"]] = gate_line
        exercises = {b["id"] for b in blocks if b["kind"] == "exercise"}
        for b in blocks:  # a gated note names an exercise of this lesson
            note_line = b.pop("_note_gate_line", None)
            if note_line is not None and b["gate"] not in exercises:
                self.error(note_line, f"'gate: {b['gate']}' names no exercise of this lesson "
                                      f"(its exercises: {', '.join(sorted(exercises)) or 'none'}).")
        return Lesson(slug=info["slug"], title=info["title"], summary=info["summary"], order=order,
                      goals=info["goals"], models=info["models"], html=page, blocks=blocks,
                      file=self.rel, errors=list(self.errors), secrets=secrets, stable_ids=stable,
                      kind=info["kind"], prerequisites_html=[render_inline(p) for p in info["prerequisites"]],
                      gate_lines=gate_lines)

