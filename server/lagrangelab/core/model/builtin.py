"""The built-in models: model-format JSON files, plus generators of standard families.

Built-ins go through the same :func:`~.model.load_model` as a user's model, so they exercise
the custom path. ``planar_arm(n)`` builds the n-link planar arm (relative joint angles,
gravity along −y) used by the tests and benchmarks.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Any

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.model import Model, load_model

__all__ = ["builtin_ids", "builtin_data", "load_builtin", "planar_arm"]

ORDER = (
    "mass_spring_damper",
    "pendulum",
    "two_link_point_masses",
    "two_link_arm",
    "three_link_arm",
    "cart_pole",
    "pendulum_xy",
    "mobile_robot",
    "differential_drive",
)

_EXTRA: dict[str, Any] = {}


def register_builtin(name: str, factory: Any) -> None:
    """Add a built-in model produced by ``factory()`` (a dict in the model format)."""
    _EXTRA[name] = factory


@cache
def _json_models() -> dict[str, dict[str, Any]]:
    out = {}
    folder = resources.files(__package__) / "models"
    for entry in folder.iterdir():
        if entry.name.endswith(".json"):
            data = json.loads(entry.read_text())
            out[data["name"]] = data
    return out


def builtin_ids() -> list[str]:
    """Ids of all built-in models, in teaching order."""
    names = list(_json_models()) + list(_EXTRA)
    ranked = [n for n in ORDER if n in names] + sorted(n for n in names if n not in ORDER)
    return ranked


def builtin_data(model_id: str) -> dict[str, Any]:
    """The model-format JSON of a built-in (a fresh copy)."""
    if model_id in _EXTRA:
        return json.loads(json.dumps(_EXTRA[model_id]()))
    models = _json_models()
    if model_id not in models:
        raise ModelError("unknown_model", f"There is no built-in model '{model_id}'.", "model")
    return json.loads(json.dumps(models[model_id]))


def load_builtin(model_id: str) -> Model:
    """The validated symbolic model of a built-in."""
    return load_model(builtin_data(model_id))


def planar_arm(n: int, with_inertia: bool = True) -> dict[str, Any]:
    """Model JSON of a planar n-link arm with relative joint angles q1..qn.

    Link i has mass m_i, length l_i, centre of mass at lc_i along the link and inertia I_i.
    """
    params: dict[str, float] = {}
    bodies = []
    x_parts: list[str] = []
    y_parts: list[str] = []
    angle = ""
    for i in range(1, n + 1):
        angle = f"q{i}" if i == 1 else f"{angle} + q{i}"
        params.update({f"m{i}": 1.0, f"l{i}": 1.0, f"lc{i}": 0.5})
        if with_inertia:
            params[f"I{i}"] = 0.083
        com_x = " + ".join(x_parts + [f"lc{i}*cos({angle})"])
        com_y = " + ".join(y_parts + [f"lc{i}*sin({angle})"])
        body: dict[str, Any] = {"name": f"link{i}", "mass": f"m{i}", "com": [com_x, com_y, "0"]}
        if with_inertia:
            body.update({"rotation_z": angle, "inertia": f"I{i}"})
        bodies.append(body)
        x_parts.append(f"l{i}*cos({angle})")
        y_parts.append(f"l{i}*sin({angle})")
    params["g"] = 9.81
    return {
        "name": f"planar_arm_{n}",
        "title": f"Planar {n}-link arm",
        "summary": f"{n} rigid links in a vertical plane, relative joint angles.",
        "coordinates": [f"q{i}" for i in range(1, n + 1)],
        "parameters": params,
        "bodies": bodies,
        "gravity": ["0", "-g", "0"],
    }
