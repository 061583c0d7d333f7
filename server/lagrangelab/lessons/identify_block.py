"""The ``identify`` block of a lesson: a live identification of a built-in arm's base parameters.

The block names a model, an excitation ``trajectory`` (one expression of t per coordinate, in
which the names of ``sliders`` stand for numbers the student sets), a noise level σ (a slider),
and the friction and rotor-inertia effects the simulated arm may have (``friction``,
``rotor_inertia``: the true coefficients, one per joint) and the fit may model (``arm`` and
``fit`` list the switches that start on). The page calls ``POST /api/identify/excite`` and then
``POST /api/identify`` (``web/js/identify_block.js``); this module only reads and checks the
YAML, so that a typo is reported with its line when the app starts.

No web imports: the loader registers :func:`check_identify` and :data:`IDENTIFY_KEYS`.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.builtin import builtin_data
from lagrangelab.core.model.expressions import parse_expression
from lagrangelab.lessons.numbers import bad_seconds, is_number

__all__ = ["IDENTIFY_KEYS", "EFFECTS", "check_identify"]

#: the keys an ``identify`` block may have
IDENTIFY_KEYS = {"model", "title", "trajectory", "sliders", "noise", "t_final", "dt", "samples", "seed",
                 "friction", "rotor_inertia", "arm", "fit"}
#: the switches: the effect, and where its true coefficients are given
EFFECTS = ("viscous", "coulomb", "rotor")
_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,15}$")
MAX_SAMPLES = 2000

Error = Callable[[int, str], None]


def _sliders(data: dict[str, Any], at: Callable[[str], int], error: Error, params: dict[str, Any]) -> list[dict[str, Any]]:
    """``sliders: {A: [min, max, value?], ...}`` → [{name, min, max, value}] (value default mid-range)."""
    raw = data.get("sliders", {})
    if not isinstance(raw, dict) or len(raw) > 3:
        error(at("sliders"), "'sliders' must map at most 3 names to [min, max] or [min, max, value].")
        return []
    out = []
    for name, rng in raw.items():
        if not isinstance(name, str) or not _NAME_RE.match(name) or name == "t" or name in params:
            error(at("sliders"), f"The slider name {name!r} must be a short identifier other than t and the "
                                 f"model's parameters ({', '.join(params)}).")
            continue
        if not (isinstance(rng, list) and len(rng) in (2, 3) and all(is_number(x) for x in rng) and rng[0] < rng[1]
                and (len(rng) == 2 or rng[0] <= rng[2] <= rng[1])):
            error(at("sliders"), f"The slider '{name}' must be [min, max] or [min, max, value] with min < max "
                                 "and the value between them.")
            continue
        lo, hi = float(rng[0]), float(rng[1])
        out.append({"name": name, "min": lo, "max": hi, "value": float(rng[2]) if len(rng) == 3 else (lo + hi) / 2})
    return out


def _trajectory(data: dict[str, Any], at: Callable[[str], int], error: Error, coords: list[str],
                names: list[str]) -> None:
    traj = data.get("trajectory")
    if not isinstance(traj, list) or len(traj) != len(coords) or not all(isinstance(x, str) for x in traj):
        error(at("trajectory"), f"An 'identify' block needs 'trajectory': {len(coords)} expressions of t (and the "
                                f"slider names), one per coordinate ({', '.join(coords)}).")
        return
    symbols = {name: sp.Symbol(name, real=True) for name in ["t", *names]}
    for i, text in enumerate(traj):
        try:
            parse_expression(text, symbols, f"trajectory[{i}]")
        except ModelError as err:
            error(at("trajectory"), f"trajectory[{i}]: {err.message}")


def _noise(data: dict[str, Any], at: Callable[[str], int], error: Error) -> dict[str, float]:
    """``noise: σ`` (a fixed value, slider 0..4σ) or ``[min, max, value]``."""
    raw = data.get("noise", [0.0, 0.5, 0.05])
    if is_number(raw) and raw >= 0:
        return {"min": 0.0, "max": max(4.0 * float(raw), 0.1), "value": float(raw)}
    if isinstance(raw, list) and len(raw) == 3 and all(is_number(x) for x in raw) and 0 <= raw[0] <= raw[2] <= raw[1] and raw[0] < raw[1]:
        return {"min": float(raw[0]), "max": float(raw[1]), "value": float(raw[2])}
    error(at("noise"), "'noise' must be σ ≥ 0 (N·m) or [min, max, value] with 0 ≤ min ≤ value ≤ max.")
    return {"min": 0.0, "max": 0.5, "value": 0.05}


def _coefficients(data: dict[str, Any], at: Callable[[str], int], error: Error, n: int) -> dict[str, list[float]]:
    """The true coefficients of each effect the arm may have: {effect: [one per joint]}."""
    out: dict[str, list[float]] = {}
    friction = data.get("friction", {})
    if not isinstance(friction, dict) or not set(friction) <= {"viscous", "coulomb"}:
        error(at("friction"), "'friction' must be {viscous: [F_v per joint], coulomb: [F_c per joint]}.")
        friction = {}
    for effect, values, key in (("viscous", friction.get("viscous"), "friction"), ("coulomb", friction.get("coulomb"), "friction"),
                                ("rotor", data.get("rotor_inertia"), "rotor_inertia")):
        if values is None:
            continue
        if not (isinstance(values, list) and len(values) == n and all(is_number(x) and x >= 0 for x in values)):
            error(at(key), f"The {effect} coefficients must be {n} numbers ≥ 0, one per joint.")
            continue
        out[effect] = [float(x) for x in values]
    return out


def _switches(data: dict[str, Any], key: str, at: Callable[[str], int], error: Error, known: dict[str, list[float]]) -> list[str]:
    raw = data.get(key, [])
    if not isinstance(raw, list) or not all(isinstance(x, str) for x in raw):
        error(at(key), f"'{key}' must be a list of effects among {', '.join(EFFECTS)}.")
        return []
    bad = [x for x in raw if x not in known]
    if bad:
        error(at(key), f"'{key}' names {', '.join(bad)}, which the block gives no coefficients for "
                       f"(it has {', '.join(known) or 'none'}: set 'friction' or 'rotor_inertia').")
    return [x for x in raw if x in known]


def _numbers(data: dict[str, Any], at: Callable[[str], int], error: Error) -> None:
    for key in bad_seconds(data):
        error(at(key), f"'{key}' must be a positive number of seconds.")
    samples = data.get("samples")
    if samples is not None and (isinstance(samples, bool) or not isinstance(samples, int) or not 2 <= samples <= MAX_SAMPLES):
        error(at("samples"), f"'samples' must be a whole number from 2 to {MAX_SAMPLES}.")
    t_final, dt = data.get("t_final", 20), data.get("dt", 0.04)
    if samples is None and is_number(t_final) and is_number(dt) and dt > 0 and t_final / dt > MAX_SAMPLES:
        error(at("dt"), f"t_final / dt gives more than {MAX_SAMPLES} samples; make dt larger or set 'samples'.")
    seed = data.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32):
        error(at("seed"), "'seed' must be a whole number from 0 to 2**32 − 1.")


def check_identify(data: dict[str, Any], block: dict[str, Any], model: str | None,
                   at: Callable[[str], int], error: Error) -> None:
    """Check an ``identify`` block's YAML (``model`` already checked to be a built-in, or None);
    put the normalised ``sliders``, ``noise`` and ``effects`` into the served ``block``."""
    info = builtin_data(model) if model else {}
    coords = list(info.get("coordinates", []))
    params = dict(info.get("parameters", {}))
    if info.get("constraints"):
        error(at("model"), f"An 'identify' block needs a model without constraints; {model} has some.")
    if "title" in data and not isinstance(data["title"], str):
        error(at("title"), "'title' must be text.")
    sliders = _sliders(data, at, error, params)
    if model:
        _trajectory(data, at, error, coords, [s["name"] for s in sliders])
    _numbers(data, at, error)
    known = _coefficients(data, at, error, len(coords)) if coords else {}
    block["sliders"] = sliders
    block["noise"] = _noise(data, at, error)
    block["effects"] = [{"name": e, "values": known[e]} for e in EFFECTS if e in known]
    block["arm"] = _switches(data, "arm", at, error, known)
    block["fit"] = _switches(data, "fit", at, error, known)
    block["coordinates"] = coords
