"""What a lesson file may say: the front-matter keys, the directives and their keys, the kinds,
the names' patterns, and the helpers that word a problem (a YAML error's line, a "did you mean")."""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable

import yaml

from lagrangelab.app.resources import web_dir
from lagrangelab.lessons.control_plot import CONTROL_KEYS
from lagrangelab.lessons.identify_block import IDENTIFY_KEYS

SLUG_RE = re.compile(r"^[a-z0-9]+(?:-[a-z0-9]+)*$")
ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.:-]{0,79}$")

#: Fence info strings that are ordinary code, shown as code (anything else must be a directive).
CODE_LANGUAGES = frozenset({
    "", "text", "plain", "python", "py", "pycon", "json", "yaml", "yml", "bash", "sh", "shell",
    "console", "tex", "latex", "javascript", "js", "html", "css", "toml", "ini", "c", "cpp",
    "matlab", "octave", "julia", "math",
})

PLOT_KINDS = ("simulate", "energy", "evaluate", "phase", "inverse", "control")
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

#: directive → the keys its YAML body may have.
DIRECTIVES: dict[str, set[str]] = {
    "derive": {"model", "model_file", "step", "equations", "reveal", "title", "gate"},
    "exercise": {"model", "model_file", "target", "prompt", "hint", "symbols", "id", "answer", "solution", "variant"},
    "plot": {"model", "kind", "params", "q0", "qdot0", "inputs", "t_final", "dt", "integrator",
             "series", "title", "sweep", "range", "points", "nu0", "pose0", "samples", "coordinate",
             "stabilization", "trajectory", "feedback", "vary", "labels", "dashed"} | CONTROL_KEYS,
    "scene": {"model", "height"},
    "note": {"title", "text", "gate"},
    "concept": {"id", "kind", "prompt", "choices", "answer", "explain_true", "explain_false"},
    "figure": {"src", "alt", "caption", "width"},
    "recursion": {"model", "steps", "title"},  # lessons/recursion_blocks.py
    "identify": IDENTIFY_KEYS,
}


def yaml_line(err: yaml.YAMLError, first_line: int) -> int:
    mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
    return first_line + (mark.line if mark is not None else 0)


def yaml_message(err: yaml.YAMLError) -> str:
    problem = getattr(err, "problem", None) or str(err).splitlines()[0]
    context = getattr(err, "context", None)
    return f"{context}, {problem}" if context else str(problem)


def suggest(word: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""



def body_line(body: str, key: object) -> int:
    for j, text in enumerate(body.split("\n")):
        if re.match(rf"^{re.escape(str(key))}\s*:", text):
            return j
    return 0
