"""What a URDF import leaves out or finds wrong, said: the elements it does not read, the links
whose inertia no rigid body has, and a xacro template given in place of a URDF.

A rigid body's inertia tensor about its centre of mass, I = ∫ (|r|² E − r rᵀ) dm, has principal
moments I₁ = ∫ (y² + z²) dm, I₂ = ∫ (x² + z²) dm, I₃ = ∫ (x² + y²) dm: all ≥ 0 and each at most
the sum of the other two (I₁ + I₂ − I₃ = 2 ∫ z² dm ≥ 0, the triangle inequality). A file's tensor
that breaks either is warned about (its numbers are kept: the model is the file's).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Dropped", "dropped_elements", "dropped_warnings", "inertia_warning", "is_xacro", "XACRO_MESSAGE"]

#: the children each element's reader takes (the rest is dropped and listed)
READ = {
    "robot": {"link", "joint"},
    "link": {"inertial", "visual"},
    "inertial": {"origin", "mass", "inertia"},
    "visual": {"origin", "geometry"},
    "geometry": {"box", "cylinder", "sphere", "mesh"},
    "joint": {"parent", "child", "origin", "axis", "limit", "dynamics", "mimic"},
}

#: why an element is not imported, for the ones real files carry
REASONS = {
    "collision": "collision geometry, which the dynamics does not use",
    "material": "colours and textures (the scene draws its own)",
    "transmission": "actuator transmissions (the model's inputs are the joint forces themselves)",
    "gazebo": "Gazebo simulator settings",
    "ros2_control": "ros2_control hardware settings",
    "calibration": "joint calibration (reference positions)",
    "safety_controller": "soft limits of a safety controller",
}

XACRO_MESSAGE = ("This is a xacro file (a template with <xacro:...> macros, properties and arguments), not a URDF: "
                 "expand it first (`xacro robot.urdf.xacro > robot.urdf`, ROS's xacro tool) and import the result.")


def is_xacro(source: str) -> bool:
    """Whether the text is a xacro template: a ``<xacro:...>`` element or a ``${...}`` or
    ``$(arg ...)`` substitution. (The namespace declaration alone is no sign: a URDF expanded by
    xacro often keeps ``xmlns:xacro`` on its ``<robot>``.)"""
    return re.search(r"<\s*xacro:|\$\{[^}]*\}|\$\((arg|find|env|optenv|eval|dirname)\b", source) is not None


@dataclass(frozen=True)
class Dropped:
    """One kind of element not imported: its name, how many, where the first is, and why."""

    element: str
    count: int
    where: str
    reason: str

    def as_json(self) -> dict[str, Any]:
        return {"element": self.element, "count": self.count, "where": self.where, "reason": self.reason}


def _name(el: Any) -> str:
    tag = el.tag if isinstance(el.tag, str) else "?"
    if tag.startswith("{"):  # a namespaced element (drake:joint, ...): its prefix as written
        local = tag.split("}", 1)[1]
        return f"{el.prefix}:{local}" if el.prefix else local
    return tag


def dropped_elements(root: Any) -> list[Dropped]:
    """Every element below ``<robot>`` that no reader takes, grouped by name (file order)."""
    found: dict[str, list[str]] = {}

    def walk(el: Any, where: str, kind: str) -> None:
        counts: dict[str, int] = {}
        for child in el:
            name = _name(child)
            counts[name] = counts.get(name, 0) + 1
            at = f"{where}/{name}[{counts[name]}]"
            if name not in READ.get(kind, set()):
                found.setdefault(name, []).append(at)
            elif name in READ:
                walk(child, at, name)

    walk(root, "robot", "robot")
    return [Dropped(name, len(places), places[0], REASONS.get(name, "not part of what the importer reads"))
            for name, places in found.items()]


def dropped_warnings(dropped: list[Dropped]) -> list[str]:
    """One sentence per kind of element left out."""
    out = []
    for d in dropped:
        many = f"{d.count} elements, the first at {d.where}" if d.count > 1 else f"at {d.where}"
        out.append(f"Not imported: <{d.element}> ({many}): {d.reason}.")
    return out


def inertia_warning(link: str, mass: float | None, inertia: np.ndarray | None, role: str) -> str | None:
    """A warning for a link of the file whose inertia is missing, zero or that no rigid body has
    (a negative principal moment, or I₁ + I₂ < I₃); ``role`` (a clause from "; ") says what it changes."""
    if mass is None:
        return f"Link '{link}' has no inertial: it has no mass{role}."
    if mass < 0:
        return f"Link '{link}' has a negative mass ({mass:g}), which no body has{role}."
    if mass == 0:
        return f"Link '{link}' has a mass of 0{role}."
    if inertia is None or not np.any(inertia):
        return f"Link '{link}' has a zero inertia tensor: it is treated as a point mass{role}."
    moments = np.sort(np.linalg.eigvalsh(inertia))
    scale = float(np.max(np.abs(moments)))
    text = ", ".join(f"{m:.6g}" for m in moments)
    if moments[0] < -1e-12 * scale:
        return (f"Link '{link}' has an inertia tensor that is not positive semidefinite (principal moments {text}): "
                f"no rigid body has it; the file's numbers are kept{role}.")
    excess = moments[2] - moments[0] - moments[1]
    if excess > 1e-9 * scale:
        return (f"Link '{link}' has principal moments {text} that break the triangle inequality I1 + I2 >= I3 "
                f"(by {excess:.3g}, {excess / moments[2]:.2g} of I3): no rigid body has them; the file's numbers are kept{role}.")
    return None
