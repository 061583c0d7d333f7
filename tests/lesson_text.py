"""What a lesson file says, for the content tests: its text (whitespace-insensitive) and its fenced
blocks as YAML. A lesson is named by its slug (``lessons/NN-<slug>.md``)."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

LESSONS = Path(__file__).resolve().parents[1] / "lessons"
FENCE = re.compile(r"^```([A-Za-z_]+)[ \t]*\n(.*?)^```[ \t]*$", re.M | re.S)


def lesson_path(slug: str) -> Path:
    """The file of the lesson ``slug``."""
    (path,) = [p for p in LESSONS.glob("*.md") if re.fullmatch(r"\d+-" + re.escape(slug) + r"\.md", p.name)]
    return path


def flat(text: str) -> str:
    """``text`` with every run of whitespace as one space."""
    return " ".join(text.split())


def says(slug: str, *phrases: str) -> None:
    """The lesson still says each phrase (whitespace-insensitive), so a test and its sentence stay together."""
    text = flat(lesson_path(slug).read_text(encoding="utf-8"))
    for phrase in phrases:
        assert flat(phrase) in text, f"{slug}: the text does not say {phrase!r}"


def blocks(slug: str, directive: str) -> list[dict]:
    """The lesson's ``directive`` blocks (```plot, ```concept, ...) as YAML, in order."""
    body = lesson_path(slug).read_text(encoding="utf-8")
    return [yaml.safe_load(m.group(2)) for m in FENCE.finditer(body) if m.group(1) == directive]
