"""The built-in models: model-format JSON files, URDF robots, and generators of standard families.

Built-ins go through the same :func:`~.model.load_model` as a user's model, so they exercise
the custom path. Two folders hold them as data:

* ``models/*.json``: models in the model format, ``models/index.json`` their teaching order and
  the one the workbench opens with;
* ``robots/*.urdf``, listed in ``robots/index.json``: robot descriptions that become tree models
  through the same :func:`~.urdf.import_urdf` as ``POST /api/models/import``. The index declares,
  per file, the model id, how its numbers are imported (``"parameters": "symbolic"`` or
  ``"numeric"``), the direction of gravity and the title and summary (and, for a robot on a planar
  base joint, ``"wheels"``: ``"free"`` or ``"no_slip"``). Each file is imported once per process,
  on first use.

``planar_arm(n)`` builds the n-link planar arm (relative joint angles, gravity along −y) used by
the tests and benchmarks.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Any

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.model import Model, load_model
from lagrangelab.core.model.urdf import import_urdf

__all__ = ["builtin_ids", "builtin_data", "builtin_robots", "load_builtin", "planar_arm", "workbench_model"]

#: the file of ``models/`` that lists the teaching order (every other ``*.json`` there is a model)
_INDEX = "index.json"


@cache
def _json_models() -> dict[str, dict[str, Any]]:
    out = {}
    folder = resources.files(__package__) / "models"
    for entry in folder.iterdir():
        if entry.name.endswith(".json") and entry.name != _INDEX:
            data = json.loads(entry.read_text())
            out[data["name"]] = data
    return out


_ROBOT_KEYS = {"id", "file", "parameters", "gravity", "title", "summary"}
#: keys an entry may add: ``wheels`` ("free" or "no_slip") for a robot on a planar base joint
_ROBOT_OPTIONAL = {"wheels"}


@cache
def builtin_robots() -> dict[str, dict[str, Any]]:
    """The entries of ``robots/index.json`` by model id (file, parameters, gravity, title, summary)."""
    index = json.loads((resources.files(__package__) / "robots" / "index.json").read_text())
    out = {}
    for k, entry in enumerate(index["robots"]):
        if not _ROBOT_KEYS <= set(entry) <= _ROBOT_KEYS | _ROBOT_OPTIONAL:
            raise ValueError(f"robots/index.json entry {k} must have the keys {sorted(_ROBOT_KEYS)} "
                             f"(and optionally {sorted(_ROBOT_OPTIONAL)})")
        out[entry["id"]] = entry
    return out


@cache
def _urdf_model(model_id: str) -> dict[str, Any]:
    """The tree model of a built-in robot: its URDF imported as its index entry declares (once)."""
    entry = builtin_robots()[model_id]
    source = (resources.files(__package__) / "robots" / entry["file"]).read_text()
    model, _warnings = import_urdf(source, entry["parameters"], entry["gravity"], wheels=entry.get("wheels"))
    return model | {"name": model_id, "title": entry["title"], "summary": entry["summary"]}


@cache
def _index() -> dict[str, Any]:
    return json.loads((resources.files(__package__) / "models" / _INDEX).read_text())


def _teaching_order() -> tuple[str, ...]:
    """The model ids listed in ``models/index.json``, in teaching order."""
    return tuple(_index()["order"])


def workbench_model() -> str | None:
    """The built-in the workbench opens with (``models/index.json``'s ``workbench``), if any."""
    start = _index().get("workbench")
    return start if start in builtin_ids() else None


def builtin_ids() -> list[str]:
    """Ids of all built-in models, in teaching order (the JSON models, then the robots in the
    index's order)."""
    order = _teaching_order()
    robots = list(builtin_robots())
    names = list(_json_models()) + robots
    first = [n for n in order if n in names] + [n for n in robots if n not in order]
    return first + sorted(n for n in names if n not in first)


def builtin_data(model_id: str) -> dict[str, Any]:
    """The model-format JSON of a built-in (a fresh copy)."""
    if model_id in builtin_robots():
        return json.loads(json.dumps(_urdf_model(model_id)))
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
