"""The readers of the model format, one per section: the header, the coordinates, the parameters
and the inputs (declared into a :class:`Scope`), the bodies or the links of a kinematic tree, the
energies, the external forces and torques, the constraints and the generalized speeds.

Each reader validates its section and raises :class:`ModelError` (``bad_shape``,
``parse_error``, ``unknown_symbol``, ``bad_parameter``, ``too_large``) with ``where`` naming the
offending entry; :func:`~lagrangelab.core.model.model.load_model` calls them in order.
"""

from __future__ import annotations

import math
from typing import Any

import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.expressions import RESERVED_NAMES, is_valid_name, parse_expression
from lagrangelab.core.model.physical import invertible, symmetric
from lagrangelab.core.model.records import Body, Constraint, Force, ModelLimits, Speeds, Torque
from lagrangelab.core.model.tree import read_links
from lagrangelab.core.model.tree_frames import frames_and_poses

#: the fields a model may have
MODEL_FIELDS = frozenset({
    "name", "title", "summary", "coordinates", "parameters", "bodies", "gravity",
    "potential", "dissipation", "kinetic_energy", "inputs", "forces", "torques",
    "constraints", "speeds", "links", "scene", "notes", "id",
})
BODY_FIELDS = frozenset({"name", "mass", "com", "rotation_z", "rotation", "inertia", "shape", "size", "color"})
SPEEDS_FIELDS = frozenset({"names", "map", "inputs"})


def require(cond: bool, code: str, message: str, where: str) -> None:
    """Raise ``ModelError(code, message, where)`` unless ``cond``."""
    if not cond:
        raise ModelError(code, message, where)


def read_names(data: dict[str, Any], key: str, where: str, limit: int, required: bool) -> list[str]:
    """``data[key]``: a list of at most ``limit`` plain names ([] when absent and not required)."""
    value = data.get(key)
    if value is None:
        require(not required, "bad_shape", f"The model needs '{key}'.", where)
        return []
    require(isinstance(value, list), "bad_shape", f"'{key}' must be a list of names.", where)
    require(len(value) <= limit, "too_large", f"'{key}' has {len(value)} entries; the limit is {limit}.", where)
    for i, name in enumerate(value):
        require(
            is_valid_name(name),
            "bad_shape",
            f"{key}[{i}] must be a plain name (letters, digits, _), got {name!r}.",
            f"{where}[{i}]",
        )
    return list(value)


def rot_z(angle: sp.Expr) -> sp.Matrix:
    """The rotation about z by ``angle``."""
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# ---- the header and the tables of names ------------------------------------------------------

def read_header(data: Any, where: str) -> tuple[str, str, str]:
    """(name, title, summary), after checking that ``data`` is an object of known fields."""
    require(isinstance(data, dict), "bad_shape", "A model must be a JSON object.", where)
    for key in data:
        require(key in MODEL_FIELDS, "bad_shape", f"Unknown model field '{key}'.", f"{where}.{key}")
    name = data.get("name", "custom")
    require(isinstance(name, str) and len(name) <= 64, "bad_shape", "'name' must be a short string.", f"{where}.name")
    title = data.get("title", name)
    summary = data.get("summary", "")
    require(isinstance(title, str) and len(title) <= 200, "bad_shape", "'title' must be a string.", f"{where}.title")
    require(isinstance(summary, str) and len(summary) <= 2000, "bad_shape", "'summary' must be a string.", f"{where}.summary")
    return name, title, summary


def read_coordinate_names(data: dict[str, Any], where: str, limits: ModelLimits) -> list[str]:
    """The coordinates' names (at least one)."""
    coords = read_names(data, "coordinates", f"{where}.coordinates", limits.max_coordinates, True)
    require(len(coords) > 0, "bad_shape", "The model needs at least one coordinate.", f"{where}.coordinates")
    return coords


def read_parameter_table(data: dict[str, Any], where: str, limits: ModelLimits) -> dict[Any, Any]:
    """The ``parameters`` object (name → default), checked for shape and size only."""
    params_data = data.get("parameters", {})
    require(isinstance(params_data, dict), "bad_shape", "'parameters' must map names to numbers.", f"{where}.parameters")
    require(
        len(params_data) <= limits.max_parameters,
        "too_large",
        f"The model has {len(params_data)} parameters; the limit is {limits.max_parameters}.",
        f"{where}.parameters",
    )
    return params_data


# ---- the symbols and the expressions of one model --------------------------------------------

class Scope:
    """The symbols of the model being read, and the parsers of its expressions.

    Declare the coordinates, the parameters and the inputs in that order; then ``geo`` (the
    coordinates and parameters), ``states`` (with the rates and ``t``) and ``with_inputs`` are
    the symbols an expression of each kind may use.
    """

    def __init__(self, where: str, limits: ModelLimits) -> None:
        self.where, self.limits = where, limits
        self.symbols: dict[str, sp.Symbol] = {}
        self.t = sp.Symbol("t", real=True)
        self.q: list[sp.Symbol] = []
        self.qd: list[sp.Symbol] = []
        self.qdd: list[sp.Symbol] = []
        self.parameters: dict[sp.Symbol, float] = {}
        self.inputs: list[sp.Symbol] = []
        self.geo: dict[str, sp.Symbol] = {}
        self.states: dict[str, sp.Symbol] = {}
        self.with_inputs: dict[str, sp.Symbol] = {}
        self.all_syms: dict[str, sp.Symbol] = {}

    @property
    def params(self) -> dict[str, sp.Symbol]:
        """The parameters by name (what a mass, an inertia or the gravity may use)."""
        return {str(s): s for s in self.parameters}

    def declare(self, nm: str, at: str) -> sp.Symbol:
        """A new real symbol ``nm`` (not reserved, not used before)."""
        require(nm not in RESERVED_NAMES, "bad_shape", f"'{nm}' is a reserved name.", at)
        require(nm not in self.symbols, "bad_shape", f"The name '{nm}' is used twice.", at)
        sym = sp.Symbol(nm, real=True)
        self.symbols[nm] = sym
        return sym

    def declare_coordinates(self, coords: list[str]) -> None:
        """Each coordinate ``c`` with its rate ``c_dot`` and acceleration ``c_ddot``."""
        where = self.where
        self.q = [self.declare(c, f"{where}.coordinates[{i}]") for i, c in enumerate(coords)]
        self.qd = [self.declare(f"{c}_dot", f"{where}.coordinates[{i}]") for i, c in enumerate(coords)]
        self.qdd = [self.declare(f"{c}_ddot", f"{where}.coordinates[{i}]") for i, c in enumerate(coords)]

    def declare_parameters(self, params_data: dict[Any, Any]) -> None:
        """Each parameter, with its finite default value."""
        for pname, value in params_data.items():
            at = f"{self.where}.parameters.{pname}"
            require(is_valid_name(pname), "bad_shape", f"Parameter name {pname!r} is not a plain name.", at)
            require(
                not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value),
                "bad_parameter",
                f"Parameter '{pname}' needs a finite number as its default value.",
                at,
            )
            self.parameters[self.declare(pname, at)] = float(value)

    def declare_inputs(self, data: dict[str, Any]) -> list[str]:
        """The inputs (default ``tau1..taun``); returns their names. Fixes the symbol groups."""
        input_names = data.get("inputs")
        if input_names is None:
            input_names = [f"tau{i + 1}" for i in range(len(self.q))]
        else:
            input_names = read_names(data, "inputs", f"{self.where}.inputs", self.limits.max_inputs, False)
        self.inputs = [self.declare(nm, f"{self.where}.inputs[{i}]") for i, nm in enumerate(input_names)]
        self.geo = {str(s): s for s in self.q} | {str(s): s for s in self.parameters}
        self.states = self.geo | {str(s): s for s in self.qd} | {"t": self.t}
        self.with_inputs = self.states | {str(s): s for s in self.inputs}
        self.all_syms = self.with_inputs | {str(s): s for s in self.qdd}
        return list(input_names)

    def expr(self, text: Any, at: str, allowed: dict[str, sp.Symbol]) -> sp.Expr:
        """An expression of the ``allowed`` symbols; a known symbol out of place is named as such."""
        try:
            return parse_expression(text, allowed, at, self.limits.expression)
        except ModelError as err:
            if err.code != "unknown_symbol":
                raise
            bad = err.message.split("'")[1] if "'" in err.message else ""
            if bad in self.all_syms:
                raise ModelError("bad_shape", f"'{bad}' is {self._kind_of(bad)} and cannot appear here.", at) from None
            raise ModelError(
                "unknown_symbol",
                f"Unknown symbol '{bad}': declare it as a coordinate or a parameter.",
                at,
            ) from None

    def _kind_of(self, name: str) -> str:
        if name in {str(s) for s in self.qd}:
            return "a rate"
        if name in {str(s) for s in self.qdd}:
            return "an acceleration"
        return "an input" if name in {str(s) for s in self.inputs} else "time"

    def vector(self, value: Any, at: str, allowed: dict[str, sp.Symbol], size: int = 3) -> sp.Matrix:
        """A column of ``size`` expressions."""
        require(
            isinstance(value, list) and len(value) == size,
            "bad_shape",
            f"Expected a list of {size} expressions.",
            at,
        )
        return sp.Matrix([self.expr(v, f"{at}[{i}]", allowed) for i, v in enumerate(value)])

    def matrix3(self, value: Any, at: str, allowed: dict[str, sp.Symbol]) -> sp.Matrix:
        """A 3×3 matrix of expressions (a list of 3 rows)."""
        require(
            isinstance(value, list) and len(value) == 3 and all(isinstance(r, list) and len(r) == 3 for r in value),
            "bad_shape",
            "Expected a 3×3 matrix (a list of 3 rows of 3 expressions).",
            at,
        )
        return sp.Matrix([[self.expr(v, f"{at}[{i}][{j}]", allowed) for j, v in enumerate(row)] for i, row in enumerate(value)])


# ---- bodies and links ---------------------------------------------------------------------------

def read_bodies(data: dict[str, Any], scope: Scope) -> tuple[list[Body], set[str]]:
    """The ``bodies`` list, and the names of its bodies."""
    where, limits = scope.where, scope.limits
    bodies_data = data.get("bodies", [])
    require(isinstance(bodies_data, list), "bad_shape", "'bodies' must be a list.", f"{where}.bodies")
    require(len(bodies_data) <= limits.max_bodies, "too_large", f"The model has {len(bodies_data)} bodies; the limit is {limits.max_bodies}.", f"{where}.bodies")
    bodies: list[Body] = []
    body_names: set[str] = set()
    for i, b in enumerate(bodies_data):
        body = read_body(b, i, scope, body_names)
        body_names.add(body.name)
        bodies.append(body)
    return bodies, body_names


def read_body(b: Any, i: int, scope: Scope, taken: set[str]) -> Body:
    """Body ``i``: a mass, a centre of mass, an orientation (``rotation_z`` or ``rotation``) and
    an inertia to match (a scalar I_zz or a 3×3 tensor)."""
    at = f"{scope.where}.bodies[{i}]"
    require(isinstance(b, dict), "bad_shape", "A body must be an object.", at)
    for key in b:
        require(key in BODY_FIELDS, "bad_shape", f"Unknown body field '{key}'.", f"{at}.{key}")
    bname = b.get("name", f"body{i + 1}")
    require(is_valid_name(bname), "bad_shape", "A body's name must be a plain name.", f"{at}.name")
    require(bname not in taken, "bad_shape", f"Two bodies are named '{bname}'.", f"{at}.name")
    require("mass" in b, "bad_shape", "A body needs a 'mass'.", at)
    require("com" in b, "bad_shape", "A body needs a 'com' (its centre of mass, 3 expressions).", at)
    mass = scope.expr(b["mass"], f"{at}.mass", scope.params)
    com = scope.vector(b["com"], f"{at}.com", scope.geo)
    rotation = angle = None
    has_z, has_r = "rotation_z" in b, "rotation" in b
    require(not (has_z and has_r), "bad_shape", "Give either 'rotation_z' or 'rotation', not both.", at)
    if has_z:
        angle = scope.expr(b["rotation_z"], f"{at}.rotation_z", scope.geo)
        rotation = rot_z(angle)
    elif has_r:
        rotation = scope.matrix3(b["rotation"], f"{at}.rotation", scope.geo)
    inertia = _read_inertia(b["inertia"], f"{at}.inertia", scope, has_z, has_r) if "inertia" in b else None
    return Body(bname, mass, com, rotation, inertia, angle, source=b)


def _read_inertia(iv: Any, at: str, scope: Scope, has_z: bool, has_r: bool) -> sp.Matrix:
    """A body's inertia: a symmetric 3×3 tensor with ``rotation``, a scalar I_zz with ``rotation_z``."""
    if isinstance(iv, list):
        require(has_r, "bad_shape", "A 3×3 inertia goes with a 3×3 'rotation'.", at)
        inertia = scope.matrix3(iv, at, scope.params)
        require(symmetric(inertia, scope.parameters), "bad_parameter", "The inertia tensor must be symmetric.", at)
        return inertia
    require(has_z, "bad_shape", "A scalar inertia (I_zz) goes with 'rotation_z'.", at)
    return sp.diag(0, 0, scope.expr(iv, at, scope.params))


def read_tree(data: dict[str, Any], scope: Scope, has_bodies: bool) -> tuple[list[Any] | None, dict[str, Any] | None, list[Body]]:
    """The ``links`` of a tree model (none: ``(None, None, [])``), their composed frames, and one
    body per link with a mass: r = p + R c, orientation R R_rpy, ω_b = R_rpyᵀ ω_link (see :mod:`.tree`)."""
    raw = data.get("links")
    if raw is None:
        return None, None, []
    where = f"{scope.where}.links"
    require(not has_bodies, "bad_shape", "Give the bodies as 'bodies' or as 'links' (a kinematic tree), not both.", where)
    params = scope.params
    links = read_links(raw, where, {str(s): s for s in scope.q},
                       lambda v, at: scope.vector(v, at, params), lambda v, at: scope.matrix3(v, at, params),
                       lambda v, at: scope.expr(v, at, params), scope.limits.max_bodies)
    frames, poses = frames_and_poses(links, scope.q, scope.qd)
    bodies = []
    for lk in links:
        if lk.mass is None:
            continue
        com, rotation, omega = poses[lk.name]
        inertia = lk.inertia if lk.inertia is not None else sp.zeros(3, 3)
        require(symmetric(inertia, scope.parameters), "bad_parameter", "The inertia tensor must be symmetric.",
                f"{where}[{next(i for i, item in enumerate(raw) if item.get('name') == lk.name)}].inertial.inertia")
        bodies.append(Body(lk.name, lk.mass, com, rotation, inertia, None, source={"link": lk.name}, omega=omega))
    return links, frames, bodies


# ---- energies, forces, torques -------------------------------------------------------------------

def read_energies(data: dict[str, Any], scope: Scope, has_bodies: bool) -> tuple[sp.Expr | None, sp.Matrix | None, sp.Expr, sp.Expr]:
    """(kinetic energy or None, gravity or None, potential, dissipation); the model needs bodies
    or a kinetic energy."""
    where = scope.where
    kin = data.get("kinetic_energy")
    kinetic_energy = None
    if kin is not None:
        kinetic_energy = scope.expr(kin, f"{where}.kinetic_energy", scope.states)
    require(has_bodies or kinetic_energy is not None, "bad_shape", "The model needs 'bodies' or a 'kinetic_energy'.", where)
    gravity = None
    if data.get("gravity") is not None:
        gravity = scope.vector(data["gravity"], f"{where}.gravity", scope.params)
    potential = (scope.expr(data["potential"], f"{where}.potential", scope.geo | {"t": scope.t})
                 if data.get("potential") is not None else sp.Integer(0))
    dissipation = (scope.expr(data["dissipation"], f"{where}.dissipation", scope.states)
                   if data.get("dissipation") is not None else sp.Integer(0))
    return kinetic_energy, gravity, potential, dissipation


def _section_list(data: dict[str, Any], key: str, where: str, limit: int, what: str) -> list[Any]:
    items = data.get(key, []) or []
    require(isinstance(items, list), "bad_shape", f"'{key}' must be a list.", f"{where}.{key}")
    require(len(items) <= limit, "too_large", f"Too many {what}.", f"{where}.{key}")
    return items


def read_forces(data: dict[str, Any], scope: Scope, body_names: set[str]) -> list[Force]:
    """The external forces: each a point and a force (of the inputs too), on a named body or none."""
    out: list[Force] = []
    for i, f in enumerate(_section_list(data, "forces", scope.where, scope.limits.max_forces, "forces")):
        at = f"{scope.where}.forces[{i}]"
        require(isinstance(f, dict) and "point" in f and "force" in f, "bad_shape", "A force needs 'point' and 'force' (3 expressions each).", at)
        fb = f.get("body", "")
        require(not fb or fb in body_names, "unknown_symbol", f"No body named '{fb}'.", f"{at}.body")
        out.append(Force(fb, scope.vector(f["point"], f"{at}.point", scope.geo),
                         scope.vector(f["force"], f"{at}.force", scope.with_inputs)))
    return out


def read_torques(data: dict[str, Any], scope: Scope, bodies: list[Body], body_names: set[str]) -> list[Torque]:
    """The external torques: each on a named body with an orientation."""
    out: list[Torque] = []
    for i, tq in enumerate(_section_list(data, "torques", scope.where, scope.limits.max_forces, "torques")):
        at = f"{scope.where}.torques[{i}]"
        require(isinstance(tq, dict) and "body" in tq and "torque" in tq, "bad_shape", "A torque needs 'body' and 'torque' (3 expressions).", at)
        require(tq["body"] in body_names, "unknown_symbol", f"No body named '{tq['body']}'.", f"{at}.body")
        body = next(b for b in bodies if b.name == tq["body"])
        require(body.rotation is not None, "bad_shape", f"Body '{body.name}' has no orientation, so a torque on it does no work.", f"{at}.body")
        out.append(Torque(tq["body"], scope.vector(tq["torque"], f"{at}.torque", scope.with_inputs)))
    return out


# ---- constraints and speeds ----------------------------------------------------------------------

def read_constraints(data: dict[str, Any], scope: Scope) -> list[Constraint]:
    """The constraints (holonomic h(q) or Pfaffian rows a(q)); their multipliers' names are declared."""
    where = scope.where
    out: list[Constraint] = []
    for i, c in enumerate(_section_list(data, "constraints", where, scope.limits.max_constraints, "constraints")):
        at = f"{where}.constraints[{i}]"
        if isinstance(c, str):
            c = {"holonomic": c}
        require(isinstance(c, dict), "bad_shape", "A constraint is {'holonomic': h(q)} or {'pfaffian': [a_1(q), ..., a_n(q)]}.", at)
        cname = c.get("name", f"lambda{i + 1}")
        require(is_valid_name(cname), "bad_shape", "A constraint's name must be a plain name.", f"{at}.name")
        if "holonomic" in c:
            out.append(Constraint("holonomic", expr=scope.expr(c["holonomic"], f"{at}.holonomic", scope.geo), name=cname))
        elif "pfaffian" in c:
            row = scope.vector(c["pfaffian"], f"{at}.pfaffian", scope.geo, size=len(scope.q)).T
            out.append(Constraint("pfaffian", row=row, name=cname))
        else:
            raise ModelError("bad_shape", "A constraint needs 'holonomic' or 'pfaffian'.", at)
    for con in out:
        scope.declare(con.name, f"{where}.constraints")
    return out


def read_speeds(value: Any, scope: Scope) -> Speeds | None:
    """The model's ``speeds`` block (see :class:`Speeds`), validated: n names, an n×n map P(q)
    of the coordinates and parameters that is invertible at the defaults, n input names."""
    if value is None:
        return None
    where, q = f"{scope.where}.speeds", scope.q
    n = len(q)
    require(isinstance(value, dict), "bad_shape", "'speeds' must be an object with 'names', 'map' and 'inputs'.", where)
    for key in value:
        require(key in SPEEDS_FIELDS, "bad_shape", f"Unknown speeds field '{key}'.", f"{where}.{key}")
    names = read_names(value, "names", f"{where}.names", n, True)
    require(len(names) == n, "bad_shape", f"'speeds.names' needs {n} names, one speed per coordinate.", f"{where}.names")
    nu = [scope.declare(nm, f"{where}.names[{i}]") for i, nm in enumerate(names)]
    nu_dot = [scope.declare(f"{nm}_dot", f"{where}.names[{i}]") for i, nm in enumerate(names)]
    rows = value.get("map")
    require(isinstance(rows, list) and len(rows) == n and all(isinstance(r, list) and len(r) == n for r in rows),
            "bad_shape", f"'speeds.map' must be P(q), {n} rows of {n} expressions (q̇ = P ν).", f"{where}.map")
    P = sp.Matrix([[scope.expr(e, f"{where}.map[{i}][{j}]", scope.geo) for j, e in enumerate(row)] for i, row in enumerate(rows)])
    require(invertible(P, q, scope.symbols), "bad_shape",
            "The speeds' map P(q) must be invertible (q̇ = P ν has to give ν from q̇).", f"{where}.map")
    return Speeds(nu=nu, nu_dot=nu_dot, map=P, inputs=_speed_inputs(value, where, scope, P))


def _speed_inputs(value: dict[str, Any], where: str, scope: Scope, P: sp.Matrix) -> list[sp.Symbol]:
    """The forces dual to the speeds: new names, or an input of the coordinates that is the same
    force (column k of P the unit vector of that input's coordinate)."""
    n = len(scope.q)
    own = {str(s): k for k, s in enumerate(scope.inputs)}
    w_names = read_names(value, "inputs", f"{where}.inputs", n, False) or [f"w{k + 1}" for k in range(n)]
    require(len(w_names) == n, "bad_shape", f"'speeds.inputs' needs {n} names, one force per speed.", f"{where}.inputs")
    w: list[sp.Symbol] = []
    for k, nm in enumerate(w_names):
        at = f"{where}.inputs[{k}]"
        if nm in own:
            j = own[nm]
            unit = sp.Matrix([1 if i == j else 0 for i in range(n)])
            require(j < n and P[:, k] == unit, "bad_shape",
                    f"'{nm}' is also an input of the coordinates, so it must be the same force: column {k + 1} of the "
                    f"speeds' map must then be the unit vector of coordinate {j + 1}.", at)
            w.append(scope.inputs[j])
        else:
            w.append(scope.declare(nm, at))
    return w
