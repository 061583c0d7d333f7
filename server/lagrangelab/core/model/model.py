"""The model format: from JSON data to a validated symbolic model, and back.

A model (built-in or a user's own, the same format; see ``contract.md``) names its generalized
coordinates ``q``, its parameters with default values, and its bodies: each with a mass, a
centre of mass ``r_i(q)`` in the inertial frame, an orientation (a planar angle ``rotation_z`` or
a 3×3 body-to-inertial rotation ``rotation``) and an inertia about the centre of mass (a scalar
``I_zz`` or a 3×3 body-frame tensor). Optional: ``gravity``, ``potential``, ``dissipation``,
``kinetic_energy``, ``inputs``, ``forces``, ``torques`` and ``constraints``.

Symbols: a coordinate ``q1`` comes with its rate ``q1_dot`` and acceleration ``q1_ddot``;
``t`` is time. All symbols are real.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from lagrangelab.core.model.physical import check_physical
from lagrangelab.core.model.readers import (
    Scope,
    read_bodies,
    read_constraints,
    read_coordinate_names,
    read_energies,
    read_forces,
    read_header,
    read_parameter_table,
    read_speeds,
    read_torques,
    read_tree,
)
from lagrangelab.core.model.records import (
    DEFAULT_MODEL_LIMITS,
    Body,
    Constraint,
    Force,
    Model,
    ModelLimits,
    Speeds,
    Torque,
)
from lagrangelab.core.model.scene_field import read_scene

__all__ = ["Body", "Force", "Torque", "Constraint", "Speeds", "Model", "ModelLimits", "load_model", "model_key",
           "DEFAULT_MODEL_LIMITS", "check_physical"]


def model_key(data: dict[str, Any]) -> str:
    """A stable hash of a model's JSON content (the derivation cache key)."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def load_model(data: Any, limits: ModelLimits = DEFAULT_MODEL_LIMITS, where: str = "model") -> Model:
    """Validate model JSON ``data`` and build its symbolic form, one section at a time (the
    readers of :mod:`.readers`, in the order their errors are reported).

    Raises :class:`ModelError` (``bad_shape``, ``parse_error``, ``unknown_symbol``,
    ``bad_parameter``, ``too_large``) with ``where`` naming the offending entry.
    """
    name, title, summary = read_header(data, where)
    coords = read_coordinate_names(data, where, limits)
    params_data = read_parameter_table(data, where, limits)
    scope = Scope(where, limits)
    scope.declare_coordinates(coords)
    scope.declare_parameters(params_data)
    input_names = scope.declare_inputs(data)
    bodies, body_names = read_bodies(data, scope)
    tree, transforms, tree_bodies = read_tree(data, scope, bool(bodies))
    bodies.extend(tree_bodies)
    body_names |= {b.name for b in tree_bodies}
    kinetic_energy, gravity, potential, dissipation = read_energies(data, scope, bool(bodies))
    forces = read_forces(data, scope, body_names)
    torques = read_torques(data, scope, bodies, body_names)
    constraints = read_constraints(data, scope)
    speeds = read_speeds(data.get("speeds"), scope)
    read_scene(data.get("scene"), coords, [str(s) for s in scope.parameters], [b.name for b in bodies], f"{where}.scene")
    normalised = json.loads(json.dumps(data))
    normalised.setdefault("name", name)
    normalised.setdefault("title", title)
    normalised["inputs"] = list(input_names)
    model = Model(
        name=name, title=title, summary=summary, q=scope.q, qd=scope.qd, qdd=scope.qdd, t=scope.t,
        parameters=scope.parameters, inputs=scope.inputs, bodies=bodies, gravity=gravity,
        potential=potential, dissipation=dissipation, kinetic_energy=kinetic_energy,
        forces=forces, torques=torques, constraints=constraints, data=normalised,
        symbols=scope.symbols, speeds=speeds, tree=tree, transforms=transforms,
    )
    check_physical(model.bodies, scope.parameters, f"{where}.parameters")
    return model
