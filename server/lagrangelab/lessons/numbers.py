"""Numbers in a lesson block's fields: what a JSON number is, and the run's seconds."""

from __future__ import annotations

from typing import Any

__all__ = ["is_number", "bad_seconds"]


def is_number(x: Any) -> bool:
    """A JSON number (``true``/``false`` are not numbers, although Python's bool is an int)."""
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def bad_seconds(data: dict[str, Any]) -> list[str]:
    """The keys among ``t_final`` and ``dt`` that are given but are not a positive number of
    seconds (a simulation runs for t_final > 0 in steps of dt > 0)."""
    return [key for key in ("t_final", "dt")
            if data.get(key) is not None and (not is_number(data[key]) or data[key] <= 0)]
