"""The lessons: Markdown files with YAML front matter and live blocks, ordered by an index file.

``lessons/index.yaml`` lists the slugs in course order; each ``lessons/*.md`` starts with front
matter (``slug``, ``title``, ``summary``, ``models``, ``goals``) and holds Markdown with ``$…$``
and ``$$…$$`` math and fenced *directives* (``derive``, ``exercise``, ``plot``, ``scene``,
``note``, ``concept``, ``figure``) whose bodies are YAML. See ``docs/lessons-format.md``. A page
with ``kind: reference`` in its front matter (the notation page) is served in the course but not
numbered; ``prerequisites`` lists what a lesson builds on (Markdown, linked on the page).

What a student must earn stays on the server: an exercise's ``answer`` and ``solution`` and a
concept check's correct choice and explanations are read into :attr:`Lesson.secrets` (by block
id), never into the served blocks; :meth:`LessonLibrary.concept` and
:meth:`LessonLibrary.exercise` look them up for the answer-checking endpoints.

Reading a folder never raises for a problem in a lesson: every problem becomes a
:class:`LessonError` with the file and the line, collected in :attr:`LessonLibrary.errors`
(and on the lesson concerned), so an instructor sees all of them at once. The math is kept as
TeX for KaTeX in the browser (``<span class="math inline">``, ``<div class="math display">``)
and each directive becomes a placeholder ``<div class="live" data-kind=… data-id=…>`` plus an
entry of :attr:`Lesson.blocks`.

No web imports here: the API, the pages and ``python -m lagrangelab.lessons.loader`` share this module.
"""

from __future__ import annotations

import difflib
import html
import json
import logging
import math
import os
import re
import sys
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import sympy as sp
import yaml
from markdown_it import MarkdownIt
from markdown_it.rules_block import StateBlock
from markdown_it.rules_inline import StateInline

from lagrangelab.app.resources import lessons_dir, web_dir
from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.builtin import builtin_data, builtin_ids
from lagrangelab.core.model.expressions import parse_expression
from lagrangelab.core.model.model import load_model
from lagrangelab.core.numeric.integrators import INTEGRATORS, ROUND_TRIP
from lagrangelab.core.symbolic.check import TARGETS
from lagrangelab.core.symbolic.derivation import STEP_IDS
from lagrangelab.lessons.gating import gate_problems
from lagrangelab.lessons.identify_block import IDENTIFY_KEYS, check_identify

__all__ = [
    "LessonError", "Lesson", "LessonLibrary", "LessonStore", "load_lessons", "render_markdown",
    "DEFAULT_FOLDER", "DIRECTIVES", "SLUG_RE",
]

log = logging.getLogger("lagrangelab.lessons.loader")

#: The lessons folder (the repository's ``lessons/``, or the installed package's copy; see
#: :mod:`lagrangelab.app.resources`); ``LAGRANGELAB_LESSONS`` overrides it.
DEFAULT_FOLDER = lessons_dir()

SLUG_RE = re.compile(r"^[a-z0-9]+(?:-[a-z0-9]+)*$")
_ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.:-]{0,79}$")

#: Fence info strings that are ordinary code, shown as code (anything else must be a directive).
CODE_LANGUAGES = frozenset({
    "", "text", "plain", "python", "py", "pycon", "json", "yaml", "yml", "bash", "sh", "shell",
    "console", "tex", "latex", "javascript", "js", "html", "css", "toml", "ini", "c", "cpp",
    "matlab", "octave", "julia", "math",
})

PLOT_KINDS = ("simulate", "energy", "evaluate", "phase", "inverse")
#: Directive keys read for checking the content but never sent to the browser (an exercise's
#: answer and worked solution, a concept check's choices with their correctness and explanations).
#: An exercise's hint is one of them: the class server sends it (``POST /api/hint``) after the
#: attempts the class asks; the served block says ``has_hint: true``.
SECRET_KEYS = {"answer", "solution", "hint", "choices", "explain_true", "explain_false"}
CONCEPT_KINDS = ("choice", "truefalse")
CHOICE_KEYS = {"text", "explain", "correct", "claim"}
FRONT_MATTER_KEYS = {"slug", "title", "summary", "models", "goals", "kind", "prerequisites"}
PAGE_KINDS = ("lesson", "reference")
#: The figures the pages may show: SVG (or PNG) files in web/figures/, served at /static/figures/.
FIGURES_DIR = web_dir() / "figures"
FIGURE_RE = re.compile(r"^[a-z0-9]+(?:-[a-z0-9]+)*\.(?:svg|png)$")
#: A model the course keeps beside its lessons (lessons/models/<name>.json), for a derive or an
#: exercise block (``model_file``): the page posts the model itself, as the workbench does.
MODEL_FILE_RE = re.compile(r"^[a-z0-9]+(?:[-_][a-z0-9]+)*\.json$")


class LessonError(Exception):
    """A problem in a lesson file: ``file`` (relative path), 1-based ``line``, ``message``."""

    def __init__(self, file: str, line: int, message: str) -> None:
        super().__init__(f"{file}:{line}: {message}")
        self.file = file
        self.line = line
        self.message = message

    def as_dict(self) -> dict[str, Any]:
        return {"file": self.file, "line": self.line, "message": self.message}

    def __eq__(self, other: object) -> bool:
        return isinstance(other, LessonError) and self.as_dict() == other.as_dict()

    def __hash__(self) -> int:
        return hash((self.file, self.line, self.message))


# ---- Markdown with protected math ------------------------------------------------------------

def _math_inline(state: StateInline, silent: bool) -> bool:
    """``$…$`` (inline) and ``$$…$$`` (display inside a paragraph); ``\\$`` stays a dollar.

    A single ``$`` opens only when followed by a non-space and closes only when preceded by a
    non-space and not followed by a digit, so "costs $5 and $6" stays text; it never runs into
    a code span (a backtick ends the search).
    """
    src, pos = state.src, state.pos
    if src[pos] != "$":
        return False
    if src.startswith("$$", pos):
        end = src.find("$$", pos + 2)
        if end < 0 or end == pos + 2:
            return False
        if not silent:
            tok = state.push("math_inline_display", "span", 0)
            tok.content = src[pos + 2:end]
            tok.markup = "$$"
        state.pos = end + 2
        return True
    if pos + 1 >= state.posMax or src[pos + 1].isspace():
        return False
    end = pos + 1
    tick = src.find("`", pos, state.posMax)  # inline math never runs into a code span
    limit = state.posMax if tick < 0 else tick
    while True:
        end = src.find("$", end)
        if end < 0 or end >= limit:
            return False
        if src[end - 1] == "\\":
            end += 1
            continue
        if src[end - 1].isspace() or (end + 1 < len(src) and src[end + 1].isdigit()):
            end += 1
            continue
        break
    if not silent:
        tok = state.push("math_inline", "span", 0)
        tok.content = src[pos + 1:end]
        tok.markup = "$"
    state.pos = end + 1
    return True


def _math_block(state: StateBlock, start: int, end: int, silent: bool) -> bool:
    """A display block: a line starting with ``$$`` up to the line ending with ``$$``."""
    if state.is_code_block(start):
        return False
    begin = state.bMarks[start] + state.tShift[start]
    line = state.src[begin:state.eMarks[start]]
    if not line.startswith("$$"):
        return False
    rest = line[2:]
    if "$$" in rest:  # one-line block, only when nothing follows the closing $$
        inner, _, tail = rest.partition("$$")
        if tail.strip() or not inner.strip():
            return False
        if silent:
            return True
        content, last = inner, start
    else:
        parts = [rest] if rest.strip() else []
        last = start + 1
        found = False
        while last < end:
            text = state.src[state.bMarks[last] + state.tShift[last]:state.eMarks[last]]
            if text.rstrip().endswith("$$"):
                parts.append(text.rstrip()[:-2])
                found = True
                break
            parts.append(text)
            last += 1
        if not found:
            return False
        if silent:
            return True
        content = "\n".join(p for p in parts)
    tok = state.push("math_block", "div", 0)
    tok.content = content.strip()
    tok.markup = "$$"
    tok.map = [start, last + 1]
    tok.block = True
    state.line = last + 1
    return True


def _render_math(_renderer: Any, tokens: list, idx: int, *_: Any) -> str:
    tok = tokens[idx]
    tex = html.escape(tok.content.strip(), quote=False)
    if tok.type == "math_block":
        return f'<div class="math display">{tex}</div>\n'
    if tok.type == "math_inline_display":
        return f'<span class="math display">{tex}</span>'
    return f'<span class="math inline">{tex}</span>'


def _markdown() -> MarkdownIt:
    md = MarkdownIt("commonmark", {"html": False, "typographer": False})
    md.enable(["table", "strikethrough"])
    md.inline.ruler.before("escape", "math_inline", _math_inline)
    md.block.ruler.before("fence", "math_block", _math_block,
                          {"alt": ["paragraph", "reference", "blockquote", "list"]})
    for name in ("math_inline", "math_inline_display", "math_block"):
        md.add_render_rule(name, _render_math)
    default_fence = md.renderer.rules["fence"]

    def fence(_renderer: Any, tokens: list, idx: int, options: Any, env: Any) -> str:
        tok = tokens[idx]
        live = tok.meta.get("live")
        if live is not None and live.get("figure_html") and "error" not in live:
            return live["figure_html"] + "\n"
        if live is not None:
            kind = html.escape(live["kind"])
            bid = html.escape(live["id"])
            return (f'<div class="live" data-kind="{kind}" data-id="{bid}">'
                    f'<noscript>This interactive block needs JavaScript.</noscript></div>\n')
        return default_fence(tokens, idx, options, env)

    md.add_render_rule("fence", fence)
    return md


_MD = _markdown()
_MD_LOCK = threading.RLock()


def render_markdown(text: str) -> str:
    """Markdown → HTML with ``$…$``/``$$…$$`` kept as TeX in math elements (for KaTeX)."""
    with _MD_LOCK:
        return _MD.render(text or "")


def _render_inline(text: str) -> str:
    """Markdown of one paragraph without the ``<p>`` wrapper (for prompts and hints)."""
    out = render_markdown(text).strip()
    if out.startswith("<p>") and out.endswith("</p>") and out.count("<p>") == 1:
        out = out[3:-4]
    return out


# ---- data classes ------------------------------------------------------------------------------

@dataclass
class Lesson:
    """One lesson, ready to serve; ``blocks`` are the live blocks in page order."""

    slug: str
    title: str
    summary: str
    order: int
    goals: list[str]
    models: list[str]
    html: str
    blocks: list[dict[str, Any]]
    file: str
    errors: list[LessonError] = field(default_factory=list)
    #: "lesson" (numbered) or "reference" (served in the course, not numbered: the notation page)
    kind: str = "lesson"
    #: what the lesson builds on, as HTML items (Markdown in the front matter)
    prerequisites_html: list[str] = field(default_factory=list)
    #: the place in index.yaml (1-based); ``order`` is the lesson's number, 0 for a reference page
    position: int = 0
    #: block id → what is never served: an exercise's ``answer``, ``solution_html`` (and
    #: ``model``, ``target``), a concept check's ``correct`` index, ``explanations_html``, ``claims``
    secrets: dict[str, dict[str, Any]] = field(default_factory=dict, repr=False)
    #: the ids an author gave (exercise and concept ``id``) → the line of their block: unique
    #: across the course, so that progress, answers and solutions can be keyed by them alone
    stable_ids: dict[str, int] = field(default_factory=dict, repr=False)
    #: derive block id → the line of its ``gate`` key (the fence line without one)
    gate_lines: dict[str, int] = field(default_factory=dict, repr=False)
    #: have the derive blocks been gated against the derivations (:meth:`LessonLibrary.check_gates`)?
    gated: bool = field(default=False, repr=False)

    def summary_json(self) -> dict[str, Any]:
        """The ``GET /api/lessons`` entry (contract fields plus exercises, concept checks, errors)."""
        return {
            "slug": self.slug, "title": self.title, "summary": self.summary, "order": self.order,
            "kind": self.kind,
            "exercises": [b["id"] for b in self.blocks if b["kind"] == "exercise"],
            "concepts": [b["id"] for b in self.blocks if b["kind"] == "concept"],
            "errors": [e.as_dict() for e in self.errors],
        }

    def to_json(self) -> dict[str, Any]:
        """The ``GET /api/lessons/{slug}`` answer."""
        return {
            "slug": self.slug, "title": self.title, "summary": self.summary, "order": self.order,
            "kind": self.kind, "prerequisites_html": self.prerequisites_html,
            "goals": self.goals, "goals_html": [_render_inline(g) for g in self.goals],
            "models": self.models, "html": self.html, "blocks": self.blocks,
            "errors": [e.as_dict() for e in self.errors],
        }


# ---- reading one file -------------------------------------------------------------------------

def _yaml_line(err: yaml.YAMLError, first_line: int) -> int:
    mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
    return first_line + (mark.line if mark is not None else 0)


def _yaml_message(err: yaml.YAMLError) -> str:
    problem = getattr(err, "problem", None) or str(err).splitlines()[0]
    context = getattr(err, "context", None)
    return f"{context}, {problem}" if context else str(problem)


def _suggest(word: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


class _Reader:
    """Reads one lesson file; every problem is appended to ``errors`` (never raised)."""

    def __init__(self, path: Path, rel: str, models: set[str]) -> None:
        self.path, self.rel, self.models = path, rel, models
        self.model_files: dict[str, dict[str, Any]] = {}  # model_file name → the model's data
        self.errors: list[LessonError] = []
        self.deferred: list[dict[str, Any]] = []
        self._body = ""
        self._fence = 0

    def error(self, line: int, message: str) -> None:
        self.errors.append(LessonError(self.rel, line, message))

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
            self.error(_yaml_line(err, 2), f"Front matter is not valid YAML: {_yaml_message(err)}.")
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
                self.error(lines[key], f"Unknown front-matter key '{key}'{_suggest(str(key), FRONT_MATTER_KEYS)}.")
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

    def check_model(self, line: int, model: object) -> bool:
        if not isinstance(model, str) or model not in self.models:
            self.error(line, f"Unknown model {model!r}{_suggest(str(model), self.models)}; "
                             f"built-in models: {', '.join(sorted(self.models))}.")
            return False
        return True

    # -- directives
    def directive(self, name: str, body: str, line: int, slug: str, counter: dict[str, int]) -> dict[str, Any]:
        """Parse one fenced directive (``line``: the fence's line) into a live block."""
        counter[name] = counter.get(name, 0) + 1
        block: dict[str, Any] = {"id": f"{name}-{counter[name]}", "kind": name, "line": line}
        try:
            data = yaml.safe_load(body) if body.strip() else {}
        except yaml.YAMLError as err:
            msg = f"The '{name}' block is not valid YAML: {_yaml_message(err)}."
            self.error(_yaml_line(err, line + 1), msg)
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
                self.error(line + 1 + _body_line(body, key),
                           f"Unknown key '{key}' in a '{name}' block{_suggest(str(key), spec)}; "
                           f"it takes {', '.join(sorted(spec))}.")
        withheld = SECRET_KEYS | block.pop("_withhold", set())  # never served
        for key, value in data.items():
            if key in spec and key not in withheld and key != "model_file":
                block.setdefault(key, value)
        if len(self.errors) > before:
            block["error"] = "; ".join(e.message for e in self.errors[before:])
        return block

    def at(self, key: str, fence: int) -> int:
        """The file line of ``key:`` in the current block's body (the fence line if absent)."""
        for j, text in enumerate(self._body.split("\n")):
            if re.match(rf"^{re.escape(key)}\s*:", text):
                return fence + 1 + j
        return fence

    def _need(self, data: dict[str, Any], key: str, line: int, kind: str, types: tuple = (str,)) -> Any:
        value = data.get(key)
        if value is None or not isinstance(value, types) or (isinstance(value, str) and not value.strip()):
            self.error(self.at(key, line), f"A '{kind}' block needs '{key}'.")
            return None
        return value

    def _model_of(self, data: dict[str, Any], line: int, kind: str) -> str | None:
        if kind in ("derive", "exercise") and "model_file" in data:
            if "model" in data:
                self.error(self.at("model_file", line), f"A '{kind}' block names its model by 'model' or by 'model_file', not both.")
            return self._model_file(data["model_file"], self.at("model_file", line))
        model = self._need(data, "model", line, kind)
        if model is not None and self.check_model(self.at("model", line), model):
            return model
        return None

    def _model_file(self, name: Any, line: int) -> str | None:
        """A model of lessons/models/ (validated like a posted one); its data goes into the block."""
        folder = self.path.parent / "models"
        if not isinstance(name, str) or not MODEL_FILE_RE.match(name):
            self.error(line, f"'model_file' must be the name of a .json file in {folder.name}/ next to the lessons, got {name!r}.")
            return None
        path = folder / name
        if not path.is_file():
            known = sorted(p.name for p in folder.glob("*.json")) if folder.is_dir() else []
            self.error(line, f"There is no model file '{name}' in the lessons' models/ folder{_suggest(name, known)}.")
            return None
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            load_model(data)
        except (OSError, ValueError) as err:  # JSONDecodeError and ModelError are ValueErrors
            where = f" (at {err.where})" if isinstance(err, ModelError) and err.where else ""
            self.error(line, f"The model file '{name}' is not a valid model: {getattr(err, 'message', err)}{where}.")
            return None
        self.model_files[name] = data
        return f"file:{name}"

    def _use_model(self, model: str | None, block: dict[str, Any]) -> Any:
        """The block's ``model`` for the page: a built-in id, or a model file's data (and its name)."""
        if model is not None and model.startswith("file:"):
            data = self.model_files[model[5:]]
            block["model"] = data
            block["model_name"] = str(data.get("name") or model[5:])
            return data
        return model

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
        if "gate" in data and (not isinstance(data["gate"], str) or not _ID_RE.match(data["gate"])):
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
            if not isinstance(eid, str) or not _ID_RE.match(eid):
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
        data = self.model_files[model[5:]] if model.startswith("file:") else builtin_data(model)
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
                                 f"model{_suggest(str(name), [*params, *coords])}.")
                continue
            numbers = isinstance(span, list) and len(span) == 2 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in span)
            if not numbers or not span[0] < span[1]:
                self.error(line, f"'variant.{name}' must be a range [lo, hi] of two numbers with lo < hi, got {span!r}.")
                continue
            ranges[str(name)] = [float(span[0]), float(span[1])]
            defaults[str(name)] = float(params[name]) if name in params else float(f"{(span[0] + span[1]) / 2:.2g}")
        if ranges:
            block["variant"], block["defaults"] = ranges, defaults

    def _check_concept(self, data: dict[str, Any], line: int, block: dict[str, Any]) -> None:
        """A concept check: a multiple-choice (``choices``) or true/false (``answer``) question with
        an explanation per choice. The correct choice and the explanations stay on the server."""
        cid = data.get("id")
        if cid is None:
            self.error(line, "A 'concept' block needs an 'id', unique across the course (answers are recorded by it).")
        elif not isinstance(cid, str) or not _ID_RE.match(cid):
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
                        self.error(where, f"Unknown key '{key}' in choice {i + 1}{_suggest(str(key), CHOICE_KEYS)}; "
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
        block["choices_html"] = [_render_inline(t) for t in texts]
        block["_secret"] = {"correct": correct[0] if len(correct) == 1 else None,
                            "explanations_html": [render_markdown(e) for e in explanations], "claims": claims}

    def _item_line(self, list_line: int, index: int) -> int:
        """The file line of item ``index`` (0-based) of the YAML list that starts at ``list_line``."""
        lines = self._body.split("\n")
        start = list_line - self._fence - 1
        seen = -1
        for j in range(max(start, 0), len(lines)):
            if re.match(r"^\s*-\s", lines[j]) or re.match(r"^\s*-$", lines[j]):
                seen += 1
                if seen == index:
                    return self._fence + 1 + j
        return list_line

    def _check_target(self, target: str, model: str | None, line: int) -> None:
        arity = {t.partition(":")[0]: (t.partition(":")[2].count(",") + 1 if ":" in t else 0) for t in TARGETS}
        name, _, spec = str(target).partition(":")
        if name not in arity:
            self.error(line, f"Unknown target '{name}'{_suggest(name, arity)}; targets: {', '.join(TARGETS)}.")
            return
        parts = [p.strip() for p in spec.split(",")] if spec else []
        if len(parts) != arity[name] or not all(p.isdigit() for p in parts):
            example = next(t for t in TARGETS if t.startswith(name))
            self.error(line, f"Target '{target}' must look like '{example}' with 1-based indices.")
            return
        n = 3 if name == "body_frame_equation" else None
        if n is None and model is not None:
            data = self.model_files[model[5:]] if model.startswith("file:") else builtin_data(model)
            n = len(data.get("coordinates", []))
        if n and any(not 1 <= int(p) <= n for p in parts):
            self.error(line, f"Index out of range in target '{target}': the model has {n} coordinates.")

    def _check_plot(self, data: dict[str, Any], line: int, block: dict[str, Any]) -> None:
        model = self._model_of(data, line, "plot")
        kind = data.get("kind", "simulate")
        if kind not in PLOT_KINDS:
            self.error(self.at("kind", line), f"'kind' must be one of {', '.join(PLOT_KINDS)} (got {kind!r}).")
        block["plot_kind"] = kind
        info = builtin_data(model) if model else {}
        defaults = info.get("parameters", {})
        n = len(info.get("coordinates", []))
        sliders = []
        params = data.get("params", [])
        items = params.items() if isinstance(params, dict) else ((p, None) for p in params) if isinstance(params, list) else None
        if items is None:
            self.error(self.at("params", line), "'params' must be a list of parameter names (or name: [min, max]).")
            items = []
        for name, rng in items:
            if model and name not in defaults:
                self.error(self.at("params", line), f"Unknown parameter '{name}' of {model}{_suggest(str(name), defaults)}; "
                                 f"it has {', '.join(defaults)}.")
                continue
            value = float(defaults.get(name, 1.0))
            if rng is None:
                lo, hi = (0.2 * value, 3.0 * value) if value > 0 else (-5.0, 5.0)
            elif (isinstance(rng, list) and len(rng) == 2 and all(isinstance(x, (int, float)) for x in rng)
                  and rng[0] < rng[1]):
                lo, hi = float(rng[0]), float(rng[1])
            else:
                self.error(self.at("params", line), f"The range of '{name}' must be [min, max] with min < max.")
                continue
            sliders.append({"name": name, "min": lo, "max": hi, "value": min(max(value, lo), hi)})
        block["sliders"] = sliders
        def state(vec: Any) -> bool:
            return isinstance(vec, list) and (not n or len(vec) == n) and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in vec)

        for key in ("q0", "qdot0"):
            vec = data.get(key)
            if vec is None:
                continue
            if kind == "phase":
                # a list of initial states (one curve each), or one state shared by all
                if not (state(vec) or (isinstance(vec, list) and 1 <= len(vec) <= 32 and all(state(v) for v in vec))):
                    self.error(self.at(key, line), f"'{key}' of a phase plot must be a list of initial states "
                                                   f"(each a list of {n or 'N'} numbers; at most 32), or one state.")
            elif not state(vec):
                self.error(self.at(key, line), f"'{key}' must be a list of {n or 'N'} numbers (one per coordinate).")
        if kind == "phase":
            coords = info.get("coordinates", [])
            coordinate = data.get("coordinate", coords[0] if coords else None)
            if model and coordinate not in coords:
                self.error(self.at("coordinate", line), f"'coordinate' must be one of {', '.join(coords)} (got {coordinate!r}).")
            block["coordinate"] = coordinate  # the axes are labelled before the model is fetched
            if not isinstance(data.get("q0"), list) or not data["q0"] or not isinstance(data["q0"][0], list):
                self.error(self.at("q0", line),
                           "A phase plot needs 'q0': a list of initial states, one curve each.")
        for key in ("t_final", "dt"):
            value = data.get(key)
            if value is not None and (not isinstance(value, (int, float)) or value <= 0):
                self.error(self.at(key, line), f"'{key}' must be a positive number of seconds.")
        stab = data.get("stabilization")
        if stab is not None and (isinstance(stab, bool) or not isinstance(stab, (int, float)) or not 0 <= stab <= 1e4):
            self.error(self.at("stabilization", line), "'stabilization' must be a number from 0 to 10000 (Baumgarte's ω in 1/s).")
        elif stab and model and not info.get("constraints"):
            self.error(self.at("stabilization", line), f"'stabilization' applies to models with constraints; {model} has none.")
        if data.get("integrator") is not None and data["integrator"] not in INTEGRATORS:
            self.error(self.at("integrator", line), f"'integrator' must be one of {', '.join(INTEGRATORS)}.")
        if kind == "evaluate":
            sweep = data.get("sweep")
            coords = info.get("coordinates", [])
            if model and sweep not in coords:
                self.error(self.at("sweep", line), f"An 'evaluate' plot needs 'sweep': the coordinate to vary ({', '.join(coords)}).")
            rng = data.get("range", [-3.14159, 3.14159])
            if not (isinstance(rng, list) and len(rng) == 2 and all(isinstance(x, (int, float)) for x in rng)):
                self.error(self.at("range", line), "'range' must be [min, max].")
            points = data.get("points", 41)
            if not isinstance(points, int) or not 2 <= points <= 201:
                self.error(self.at("points", line), "'points' must be a whole number from 2 to 201.")
        if kind == "inverse":
            self._check_inverse(data, line, block, model, info)
        series = data.get("series")
        if series is not None and (not isinstance(series, list) or not all(isinstance(s, str) for s in series)):
            self.error(self.at("series", line), "'series' must be a list of names, e.g. [q1, q2] or [M_11, g_1].")

    def _check_inverse(self, data: dict[str, Any], line: int, block: dict[str, Any], model: str | None,
                       info: dict[str, Any]) -> None:
        """``kind: inverse``: feed-forward torques along ``trajectory`` (expressions of t and the
        parameters, one per coordinate), replayed on a plant whose parameters are the sliders;
        ``feedback: true`` (or ``{kp: [min, max], kd: [min, max]}``) adds PD gain sliders from 0."""
        coords = info.get("coordinates", [])
        traj = data.get("trajectory")
        if not isinstance(traj, list) or (coords and len(traj) != len(coords)):
            self.error(self.at("trajectory", line), f"An 'inverse' plot needs 'trajectory': {len(coords) or 'N'} "
                                                    f"expressions of t, one per coordinate ({', '.join(coords)}).")
        elif model:
            symbols = {"t": sp.Symbol("t", real=True)} | {name: sp.Symbol(name, real=True) for name in info.get("parameters", {})}
            for i, text in enumerate(traj):
                try:
                    parse_expression(text, symbols, f"trajectory[{i}]")
                except ModelError as err:
                    self.error(self.at("trajectory", line), f"trajectory[{i}]: {err.message}")
        if info.get("constraints"):
            self.error(self.at("kind", line), f"An 'inverse' plot needs a model without constraints; {model} has some.")
        if data.get("integrator") not in (None, *ROUND_TRIP):
            self.error(self.at("integrator", line), "The replay of an 'inverse' plot uses 'rk4' or 'dop853'.")
        if data.get("vary", "robot") not in ("robot", "model"):
            self.error(self.at("vary", line), "'vary' must be 'robot' (the sliders change the robot the torques are "
                                              "sent to) or 'model' (they change the model that computes them, and the robot).")
        fb = data.get("feedback")
        if fb is None or fb is False:
            return
        ranges = {"kp": [0.0, 100.0], "kd": [0.0, 20.0]}
        if isinstance(fb, dict) and set(fb) <= set(ranges) and all(
                isinstance(r, list) and len(r) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in r)
                and 0 <= r[0] < r[1] for r in fb.values()):
            ranges |= {k: [float(x) for x in r] for k, r in fb.items()}
        elif fb is not True:
            self.error(self.at("feedback", line), "'feedback' must be true or {kp: [min, max], kd: [min, max]} with 0 ≤ min < max.")
            return
        if any(name in info.get("parameters", {}) for name in ranges):
            self.error(self.at("feedback", line), f"{model} has a parameter named kp or kd; the gain sliders would hide it.")
        block["gains"] = [{"name": name, "min": lo, "max": hi, "value": lo} for name, (lo, hi) in ranges.items()]

    def _check_identify(self, data: dict[str, Any], line: int, block: dict[str, Any]) -> None:
        """A live identification (:mod:`.identify_block`)."""
        check_identify(data, block, self._model_of(data, line, "identify"), lambda key: self.at(key, line), self.error)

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
                self.error(self.at("src", line), f"There is no figure '{src}' in web/figures/{_suggest(src, known)}.")
        width = data.get("width")
        if width is not None and (isinstance(width, bool) or not isinstance(width, int) or not 100 <= width <= 1200):
            self.error(self.at("width", line), "'width' must be a whole number of pixels from 100 to 1200.")
        caption = data.get("caption")
        if caption is not None and not isinstance(caption, str):
            self.error(self.at("caption", line), "'caption' must be Markdown text.")
        if src is not None and alt is not None:
            style = f' style="max-width: {int(width)}px"' if isinstance(width, int) and not isinstance(width, bool) else ""
            cap = f"<figcaption>{_render_inline(caption)}</figcaption>" if isinstance(caption, str) else ""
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
        if gate is not None and (not isinstance(gate, str) or not _ID_RE.match(gate)):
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
        with _MD_LOCK:
            tokens = _MD.parse(body, {})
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
                    msg = (f"Unknown directive '{name}'{_suggest(name, DIRECTIVES)}; directives: "
                           f"{', '.join(DIRECTIVES)} (or a code language such as python).")
                    self.error(line, msg)
                    counter["error"] = counter.get("error", 0) + 1
                    block = {"id": f"error-{counter['error']}", "kind": "error", "line": line, "error": msg}
                    blocks.append(block)
                    tok.meta["live"] = block
            page = _MD.renderer.render(tokens, _MD.options, {})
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
                      kind=info["kind"], prerequisites_html=[_render_inline(p) for p in info["prerequisites"]],
                      gate_lines=gate_lines)


def _body_line(body: str, key: object) -> int:
    for j, text in enumerate(body.split("\n")):
        if re.match(rf"^{re.escape(str(key))}\s*:", text):
            return j
    return 0


#: directive → the keys its YAML body may have.
DIRECTIVES: dict[str, set[str]] = {
    "derive": {"model", "model_file", "step", "equations", "reveal", "title", "gate"},
    "exercise": {"model", "model_file", "target", "prompt", "hint", "symbols", "id", "answer", "solution", "variant"},
    "plot": {"model", "kind", "params", "q0", "qdot0", "inputs", "t_final", "dt", "integrator",
             "series", "title", "sweep", "range", "points", "nu0", "pose0", "samples", "coordinate",
             "stabilization", "trajectory", "feedback", "vary"},
    "scene": {"model", "height"},
    "note": {"title", "text", "gate"},
    "concept": {"id", "kind", "prompt", "choices", "answer", "explain_true", "explain_false"},
    "figure": {"src", "alt", "caption", "width"},
    "identify": IDENTIFY_KEYS,
}


# ---- the folder ----------------------------------------------------------------------------------

@dataclass
class LessonLibrary:
    """All lessons of a folder in course order, and every problem found reading them."""

    folder: Path
    lessons: dict[str, Lesson]
    errors: list[LessonError]
    deferred: list[dict[str, Any]] = field(default_factory=list)
    _gate_lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    def ordered(self) -> list[Lesson]:
        """The pages in index order (reference pages among them)."""
        return sorted(self.lessons.values(), key=lambda les: les.position)

    def numbered(self) -> list[Lesson]:
        """The lessons proper, in order (reference pages left out)."""
        return [les for les in self.ordered() if les.kind == "lesson"]

    def references(self) -> list[Lesson]:
        """The reference pages (the notation page), linked from every lesson."""
        return [les for les in self.ordered() if les.kind == "reference"]

    def _find(self, kind: str, block_id: str, what: str) -> tuple[Lesson, dict[str, Any], dict[str, Any]]:
        if isinstance(block_id, str):
            for lesson in self.lessons.values():
                if block_id in lesson.stable_ids:
                    block = next((b for b in lesson.blocks if b["id"] == block_id), None)
                    if block is not None and block["kind"] == kind and "error" not in block:
                        return lesson, block, lesson.secrets.get(block_id, {})
        # the contract's 404 for lesson content that does not exist (no new error code)
        raise ModelError("unknown_lesson", f"There is no {what} '{str(block_id)[:80]}' in the course.", "id")

    def concept(self, concept_id: str) -> tuple[Lesson, dict[str, Any], dict[str, Any]]:
        """(lesson, served block, secrets) of the concept check ``concept_id`` (``unknown_lesson`` if none)."""
        return self._find("concept", concept_id, "concept check")

    def exercise(self, exercise_id: str) -> tuple[Lesson, dict[str, Any], dict[str, Any]]:
        """(lesson, served block, secrets) of the exercise with the given ``id`` (``unknown_lesson`` if none)."""
        return self._find("exercise", exercise_id, "exercise")

    def note(self, slug: str, note_id: str) -> tuple[dict[str, Any], str]:
        """(served block, HTML) of the gated note ``note_id`` of lesson ``slug``
        (``unknown_lesson`` if the lesson has no gated note of that id)."""
        lesson = self.get(slug)
        block = next((b for b in lesson.blocks if b["id"] == note_id and b["kind"] == "note" and b.get("gate")), None)
        if block is None:
            raise ModelError("unknown_lesson", f"Lesson '{slug}' has no gated note '{str(note_id)[:80]}'.", "id")
        return block, lesson.secrets[note_id]["text_html"]

    def get(self, slug: str) -> Lesson:
        """The lesson ``slug`` (``ModelError('unknown_lesson')`` if there is none)."""
        if not isinstance(slug, str) or not SLUG_RE.match(slug) or slug not in self.lessons:
            raise ModelError("unknown_lesson", f"There is no lesson '{str(slug)[:80]}'.", "slug")
        return self.lessons[slug]

    def check_steps(self, steps_of: Callable[[str], Any], slug: str | None = None) -> list[LessonError]:
        """Check derive blocks against the model's actual derivation.

        ``steps_of(model)`` returns the step ids of the model's derivation, or a mapping step id
        → the left-hand sides it shows (then the blocks' ``equations`` are checked too); only
        blocks with a non-standard step id or an ``equations`` list are checked. New problems are
        added to :attr:`errors`, to the lesson and to the block (``block["error"]``).
        """
        found = []
        for item in list(self.deferred):
            lesson = next((les for les in self.lessons.values() if les.file == item["file"]), None)
            if slug is not None and (lesson is None or lesson.slug != slug):
                continue
            self.deferred.remove(item)
            block = item["block"]
            missing: list[str] = []
            try:
                steps = steps_of(item["model"])
            except ModelError as err:
                msg = f"Cannot derive {_name(item['model'])} to check step '{item['step']}': {err.message}"
            else:
                block["step_checked"] = True
                shown = steps.get(item["step"]) if isinstance(steps, dict) else None
                missing = [e for e in item["equations"] if shown is not None and e not in shown]
                if item["step"] in steps and not missing:
                    continue
                if missing:
                    msg = (f"Step '{item['step']}' of {_name(item['model'])} shows no equation "
                           f"{', '.join(repr(e) for e in missing)}; it shows {', '.join(shown) or 'none'}.")
                else:
                    msg = (f"Unknown step '{item['step']}' for {_name(item['model'])}"
                           f"{_suggest(item['step'], steps)}; its derivation has: {', '.join(steps)}.")
            err_ = LessonError(item["file"], item["equations_line"] if missing else item["line"], msg)
            block["error"] = msg
            found.append(err_)
            self.errors.append(err_)
            if lesson is not None:
                lesson.errors.append(err_)
            log.error("%s", err_)
        return found


    def check_gates(self, derivation_of: Callable[[Any], Any], slug: str | None = None) -> list[LessonError]:
        """Derive it yourself first: find the derive blocks that show an exercise's answer
        (:mod:`.gating`), gate those after their exercise, and refuse (``block["error"]``, a
        problem with file and line) those before it without ``gate``. ``derivation_of(model)``
        derives a model; each lesson is gated once per reading (run :meth:`check_steps` first)."""
        found = []
        with self._gate_lock:
            for lesson in self.ordered():
                if lesson.gated or (slug is not None and lesson.slug != slug):
                    continue
                lesson.gated = True
                problems = gate_problems(lesson.blocks, lesson.secrets, lesson.stable_ids, derivation_of,
                                         lambda b, les=lesson: les.gate_lines.get(b["id"], b["line"]))
                for block, (line, message) in problems:
                    err = LessonError(lesson.file, line, message)
                    block["error"] = message
                    block.pop("gate", None)
                    found.append(err)
                    self.errors.append(err)
                    lesson.errors.append(err)
                    log.error("%s", err)
        return found


def _name(model: Any) -> str:
    return str(model.get("name", "the model file")) if isinstance(model, dict) else str(model)


def _read_index(folder: Path, rel: Callable[[Path], str], errors: list[LessonError]) -> list[tuple[str, int]]:
    path = folder / "index.yaml"
    if not path.exists():
        errors.append(LessonError(rel(path), 1, "There is no index.yaml: it must list the lesson slugs in order."))
        return []
    text = path.read_text(encoding="utf-8")
    try:
        data = yaml.safe_load(text) or {}
    except yaml.YAMLError as err:
        errors.append(LessonError(rel(path), _yaml_line(err, 1), f"index.yaml is not valid YAML: {_yaml_message(err)}."))
        return []
    items = data.get("lessons") if isinstance(data, dict) else None
    if not isinstance(items, list):
        errors.append(LessonError(rel(path), 1, "index.yaml must have a key 'lessons:' with a list of slugs."))
        return []
    lines = text.split("\n")
    out = []
    for item in items:
        line = next((j + 1 for j, t in enumerate(lines) if re.match(rf"^\s*-\s*{re.escape(str(item))}\s*(#.*)?$", t)), 1)
        if not isinstance(item, str) or not SLUG_RE.match(item):
            errors.append(LessonError(rel(path), line, f"{item!r} is not a lesson slug (lowercase words joined by '-')."))
            continue
        out.append((item, line))
    return out


def _unique_ids(ordered: list[Lesson], errors: list[LessonError]) -> None:
    """An author's ids are unique across the course: the later of two is reported and unserved."""
    first: dict[str, tuple[Lesson, int]] = {}
    for lesson in ordered:
        for bid, line in list(lesson.stable_ids.items()):
            if bid in first:
                other, other_line = first[bid]
                err = LessonError(lesson.file, line, f"The id '{bid}' is also used by {other.file}:{other_line}; "
                                                     "exercise and concept-check ids must be unique across the course.")
                errors.append(err)
                lesson.errors.append(err)
                del lesson.stable_ids[bid]
                block = next(b for b in lesson.blocks if b["id"] == bid)
                block["error"] = err.message
            else:
                first[bid] = (lesson, line)


def load_lessons(folder: str | Path | None = None, models: Iterable[str] | None = None) -> LessonLibrary:
    """Read ``folder`` (default :data:`DEFAULT_FOLDER` or ``$LAGRANGELAB_LESSONS``).

    ``models``: the known model ids (default :func:`builtin_ids` at call time).
    """
    folder = Path(folder or os.environ.get("LAGRANGELAB_LESSONS") or DEFAULT_FOLDER).resolve()
    known = set(models if models is not None else builtin_ids())
    base = folder.parent

    def rel(p: Path) -> str:
        try:
            return str(p.resolve().relative_to(base))
        except ValueError:
            return str(p)

    errors: list[LessonError] = []
    if not folder.is_dir():
        errors.append(LessonError(str(folder), 0, "The lessons folder does not exist."))
        return LessonLibrary(folder, {}, errors)
    index = _read_index(folder, rel, errors)
    order = {slug: i + 1 for i, (slug, _) in enumerate(index)}
    lessons: dict[str, Lesson] = {}
    deferred: list[dict[str, Any]] = []
    for path in sorted(folder.glob("*.md")):
        if path.name.lower() == "readme.md":
            continue
        reader = _Reader(path, rel(path), known)
        lesson = reader.read(0)
        errors.extend(reader.errors)
        if lesson is None:
            continue
        if lesson.slug in lessons:
            err = LessonError(lesson.file, 1, f"Slug '{lesson.slug}' is also used by {lessons[lesson.slug].file}.")
            errors.append(err)
            continue
        if lesson.slug not in order:
            errors.append(LessonError(lesson.file, 1, f"Lesson '{lesson.slug}' is not listed in index.yaml, so it is not served; add it there."))
            continue
        lesson.position = order[lesson.slug]
        lessons[lesson.slug] = lesson
        deferred.extend(reader.deferred)
    number = 0
    for lesson in sorted(lessons.values(), key=lambda les: les.position):
        if lesson.kind == "lesson":  # lessons are numbered 1, 2, ... in index order; reference pages 0
            number += 1
            lesson.order = number
    _unique_ids(sorted(lessons.values(), key=lambda les: les.position), errors)
    for slug, line in index:
        if slug not in lessons:
            errors.append(LessonError(rel(folder / "index.yaml"), line,
                                      f"index.yaml lists '{slug}' but no lesson with that slug could be read."))
    if len({s for s, _ in index}) != len(index):
        dup = [s for s, _ in index if [x for x, _ in index].count(s) > 1]
        errors.append(LessonError(rel(folder / "index.yaml"), 1, f"index.yaml lists {dup[0]!r} more than once."))
    return LessonLibrary(folder, lessons, errors, deferred)


class LessonStore:
    """A library that reloads itself when a file of its folder changes (no restart needed)."""

    def __init__(self, folder: str | Path | None = None, models: Callable[[], Iterable[str]] = builtin_ids) -> None:
        self.folder = Path(folder or os.environ.get("LAGRANGELAB_LESSONS") or DEFAULT_FOLDER).resolve()
        self.models = models
        self._lock = threading.Lock()
        self._library: LessonLibrary | None = None
        self._signature: tuple = ()

    def _stat(self) -> tuple:
        try:
            entries = sorted(self.folder.iterdir())
            if (self.folder / "models").is_dir():  # the model files the lessons derive
                entries += sorted((self.folder / "models").glob("*.json"))
        except OSError:
            return ()
        out = []
        for p in entries:
            if p.suffix in (".md", ".yaml", ".json"):
                try:
                    st = p.stat()
                except OSError:
                    continue
                out.append((p.name, st.st_mtime_ns, st.st_size))
        return tuple(out)

    def library(self) -> LessonLibrary:
        """The current library (re-read when a lesson file or the index changed)."""
        signature = self._stat()
        with self._lock:
            if self._library is None or signature != self._signature:
                self._library = load_lessons(self.folder, self.models())
                self._signature = signature
                for err in self._library.errors:
                    log.error("lesson problem: %s", err)
                log.info("loaded %d lessons from %s (%d problems)", len(self._library.lessons),
                         self.folder, len(self._library.errors))
            return self._library


def main(argv: list[str] | None = None) -> int:
    """``python -m lagrangelab.lessons.loader [FOLDER] [--derive]``: list every problem, exit 1 if any.

    With ``--derive`` the non-standard step ids are checked against the real derivations.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    derive = "--derive" in args
    args = [a for a in args if a != "--derive"]
    if derive:
        from lagrangelab.app.composition import (
            build_service,  # (it registers the mobile robots' own steps)
        )

        service = build_service()
        lib = load_lessons(args[0] if args else None)
        lib.check_steps(lambda m: {s["id"]: [e["lhs"] for e in s["equations"]]
                                   for s in service.derive_json(m)["steps"]})
        lib.check_gates(service.derive)
    else:
        lib = load_lessons(args[0] if args else None)
    for les in lib.ordered():
        blocks = ", ".join(f"{b['kind']}" for b in les.blocks)
        print(f"{les.order:2d}. {les.slug}: {les.title} [{blocks}]")
    for err in lib.errors:
        print(f"{err.file}:{err.line}: {err.message}", file=sys.stderr)
    if lib.deferred:
        print(f"({len(lib.deferred)} model-specific step ids not checked; run with --derive)", file=sys.stderr)
    return 1 if lib.errors else 0


if __name__ == "__main__":
    raise SystemExit(main())
