"""The lesson plot kind ``control``: a simulation under a controller, with sliders.

A ``plot`` block with ``kind: control`` carries the ``controller`` of ``POST /api/simulate`` as
written, ``gains`` (sliders whose values replace ``{name}`` places in the controller: a string
that is exactly ``"{kp}"`` becomes the number, a longer string gets the number's text) and
``controller_params`` (sliders for the parameters the controller's model believes; the plant
keeps the model's values, or the ``params`` sliders). The page draws q against the reference,
the error and τ (``web/js/control_plot.js``).

Checked here, with the lesson line of the offending key: the controller's shape (a known
``kind``, a switch's parts), the places (each names a gain, each gain is used), the slider
ranges, and that the parameters are the model's.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

from lagrangelab.lessons.numbers import is_number

__all__ = ["CONTROL_KEYS", "check_control", "check_quantities", "placeholders"]

#: the keys a ``kind: control`` plot adds to a plot block
CONTROL_KEYS = {"controller", "gains", "controller_params", "quantities"}
KINDS = ("pd_gravity", "computed_torque", "expression", "lqr", "switch")
PLACE = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)\}")

Report = Callable[[str, str], None]  # (key, message): an error at the line of the block's key


def placeholders(value: Any) -> set[str]:
    """The ``{name}`` places anywhere in a controller object."""
    if isinstance(value, str):
        return set(PLACE.findall(value))
    if isinstance(value, dict):
        return set().union(*(placeholders(v) for v in value.values())) if value else set()
    if isinstance(value, list):
        return set().union(*(placeholders(v) for v in value)) if value else set()
    return set()


def _kinds(spec: Any, where: str, report: Report) -> None:
    if not isinstance(spec, dict) or spec.get("kind") not in KINDS:
        report("controller", f"'{where}' must be a controller object with 'kind' one of {', '.join(KINDS)}.")
        return
    if spec["kind"] == "switch":
        for part in ("first", "then"):
            sub = spec.get(part)
            if isinstance(sub, dict) and sub.get("kind") == "switch":
                report("controller", f"'{where}.{part}' cannot be another switch.")
            else:
                _kinds(sub, f"{where}.{part}", report)
        if not isinstance(spec.get("when"), str):
            report("controller", f"'{where}.when' must be an expression of the state (positive where to switch).")


def _sliders(value: Any, key: str, report: Report, default: Callable[[str], float | None]) -> list[dict[str, Any]]:
    """Sliders from ``{name: [min, max]}`` or ``{name: [min, max, value]}``."""
    if value is None:
        return []
    if not isinstance(value, dict):
        report(key, f"'{key}' must be a mapping name: [min, max] or [min, max, value].")
        return []
    out = []
    for name, rng in value.items():
        nums = isinstance(rng, list) and len(rng) in (2, 3) and all(
            is_number(x) for x in rng)
        if not nums or rng[0] >= rng[1]:
            report(key, f"'{key}.{name}' must be [min, max] or [min, max, value] with min < max.")
            continue
        start = rng[2] if len(rng) == 3 else default(str(name))
        if start is None:
            report(key, f"'{key}.{name}' needs a value: [min, max, value].")
            continue
        lo, hi = float(rng[0]), float(rng[1])
        out.append({"name": str(name), "min": lo, "max": hi, "value": min(max(float(start), lo), hi)})
    return out


def check_control(data: dict[str, Any], block: dict[str, Any], info: dict[str, Any], report: Report) -> None:
    """Validate a ``kind: control`` plot (``info``: the built-in model's data) and put its
    sliders into the served ``block`` (``gains``, ``controller_params``)."""
    controller = data.get("controller")
    if controller is None:
        report("kind", "A 'control' plot needs 'controller': the controller object of POST /api/simulate.")
        return
    _kinds(controller, "controller", report)
    gains = _sliders(data.get("gains"), "gains", report, lambda name: None)
    names = {g["name"] for g in gains}
    used = placeholders(controller)
    for name in sorted(used - names):
        report("controller", f"The controller's place '{{{name}}}' names no slider of 'gains' ({', '.join(sorted(names)) or 'none'}).")
    for name in sorted(names - used):
        report("gains", f"The gain '{name}' is used nowhere in the controller (write '{{{name}}}' where it goes).")
    params = info.get("parameters", {})
    errors = _sliders(data.get("controller_params"), "controller_params", report,
                      lambda name: float(params[name]) if name in params else None)
    for s in errors:
        if params and s["name"] not in params:
            report("controller_params", f"Unknown parameter '{s['name']}' of the model; it has {', '.join(params)}.")
    block["gains"] = gains
    block["controller_params"] = [s for s in errors if not params or s["name"] in params]


def check_quantities(data: dict[str, Any], report: Report) -> None:
    """``quantities`` of a simulate, energy or control plot: {name: expression}, each name a
    series the block may list (the engine parses the expressions when the page asks)."""
    value = data.get("quantities")
    if value is None:
        return
    if (not isinstance(value, dict) or not 1 <= len(value) <= 16
            or not all(isinstance(k, str) and k.isidentifier() and isinstance(v, (str, int, float)) for k, v in value.items())):
        report("quantities", "'quantities' must be 1 to 16 pairs name: expression (names are identifiers).")
