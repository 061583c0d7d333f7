"""The grade file: one row a student, for a gradebook (Canvas, Moodle) to import.

Columns ``student,student_id,<exercise ids in course order…>,solved,percent``: 1 or 0 per
exercise, the number solved, and the percentage of the course's exercises (one decimal). A cell
that a spreadsheet would read as a formula (starting with ``=``, ``+``, ``-``, ``@``, a tab or a
carriage return) gets a leading ``'``, so a name such as ``=HYPERLINK(...)`` stays text.

>>> print(grades_csv(["e1", "e2"], [{"id": "a1", "name": "=1+1", "cells": {"e1": {"solved": True}}}]), end="")
student,student_id,e1,e2,solved,percent
'=1+1,a1,1,0,1,50.0
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Mapping
from typing import Any

__all__ = ["grades_csv", "safe_cell"]

_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def safe_cell(value: object) -> str:
    """``value`` as a cell that no spreadsheet evaluates."""
    text = str(value)
    return "'" + text if text.startswith(_FORMULA_START) else text


def grades_csv(exercise_ids: list[str], students: Iterable[Mapping[str, Any]]) -> str:
    """The CSV text; each student is ``{"id", "name", "cells": {exercise id: {"solved"}}}``."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([safe_cell(c) for c in ("student", "student_id", *exercise_ids, "solved", "percent")])
    total = len(exercise_ids)
    for st in students:
        marks = [1 if st["cells"].get(eid, {}).get("solved") else 0 for eid in exercise_ids]
        solved = sum(marks)
        percent = round(100.0 * solved / total, 1) if total else 0.0
        writer.writerow([safe_cell(st["name"]), safe_cell(st["id"]), *marks, solved, percent])
    return out.getvalue()
