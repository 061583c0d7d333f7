"""``POST /api/derive`` and ``GET /api/models``: the contract's shape, custom models, errors.

Custom models exercise what the built-ins do not: a 3×3 rotation with a full 3×3 inertia
(compared with ``LagrangesMethod`` over a ``RigidBody``), applied forces and torques (compared
with Jᵀ F and (∂ω/∂q̇)ᵀ T worked out by hand), a Rayleigh dissipation, an extra potential and a
kinetic energy given directly.
"""

from __future__ import annotations

import copy

import pytest
import sympy as sp
from fastapi.testclient import TestClient
from sympy.physics import mechanics as me

from lagrangelab.app.service import ModelService
from lagrangelab.core.model.builtin import builtin_data
from lagrangelab.core.model.expressions import ExpressionLimits, parse_expression
from mechanics_reference import (
    STEP_IDS,
    R,
    assert_identically_zero,
    plain_symbols,
    spong_two_link,
    to_plain,
)
from shared import builtin_params

#: every built-in, the 6-DOF arm (too big for the default run) marked slow: see shared.SLOW_BUILTINS
MODELS = builtin_params()


def derive(client: TestClient, model) -> dict:
    r = client.post("/api/derive", json={"model": model})
    assert r.status_code == 200, r.text
    return r.json()


def symbols_of(body: dict) -> dict[str, sp.Symbol]:
    names = body["coordinates"] + body["velocities"] + body["accelerations"] + list(body["parameters"]) + body["inputs"]
    names += body.get("constraints", {}).get("multipliers", [])
    return {n: R(n) for n in names} | {"t": R("t")}


#: returned expressions are reparsed without the size limits of posted input (the 6-DOF arm's
#: kinetic energy is longer than a posted expression may be)
OUTPUT = ExpressionLimits(max_length=10**7, max_depth=400, max_nodes=10**7)


def parsed(body: dict, key: str):
    """A returned expression, vector or matrix, parsed back with the project's parser."""
    syms = symbols_of(body)
    value = body[key]["sympy"] if isinstance(body[key], dict) else body[key]
    if isinstance(value, str):
        return parse_expression(value, syms, limits=OUTPUT)
    if value and isinstance(value[0], list):
        return sp.Matrix([[parse_expression(e, syms, limits=OUTPUT) for e in row] for row in value])
    if key == "equations":
        return [parse_expression(e["sympy"], syms, limits=OUTPUT) for e in value]
    return sp.Matrix([parse_expression(e, syms, limits=OUTPUT) for e in value])


# ---- the contract's shape --------------------------------------------------------------------------


def _is_expr(value) -> bool:
    return isinstance(value, dict) and isinstance(value.get("latex"), str) and isinstance(value.get("sympy"), str)


def _is_matrix(value, n: int, m: int) -> bool:
    rows = value.get("sympy") if isinstance(value, dict) else None
    return (
        isinstance(value.get("latex"), str) and isinstance(rows, list) and len(rows) == n
        and all(isinstance(r, list) and len(r) == m and all(isinstance(e, str) for e in r) for r in rows)
    )


@pytest.mark.parametrize("model_id", MODELS)
def test_derivation_has_the_contracts_fields(client: TestClient, model_id: str) -> None:
    body = derive(client, model_id)
    n = len(body["coordinates"])
    assert body["velocities"] == [f"{c}_dot" for c in body["coordinates"]]
    assert body["accelerations"] == [f"{c}_ddot" for c in body["coordinates"]]
    assert isinstance(body["parameters"], dict) and all(isinstance(v, float) for v in body["parameters"].values())
    assert isinstance(body["inputs"], list)
    for key in ("kinetic_energy", "potential_energy", "lagrangian"):
        assert _is_expr(body[key]), key
    assert len(body["equations"]) == n and all(_is_expr(e) for e in body["equations"])
    assert _is_matrix(body["mass_matrix"], n, n)
    assert _is_matrix(body["coriolis_matrix"], n, n)
    g = body["gravity_vector"]
    assert isinstance(g["latex"], str) and len(g["sympy"]) == n and all(isinstance(e, str) for e in g["sympy"])
    c = body["christoffel"]["sympy"]
    assert len(c) == n and all(len(row) == n and all(len(col) == n for col in row) for row in c)
    props = body["properties"]
    for flag in ("mass_matrix_symmetric", "mdot_minus_2c_skew_symmetric", "regressor_reproduces_equations"):
        assert isinstance(props[flag], bool), flag
    assert props["mass_matrix_positive_definite"] in (True, False, "unknown")
    reg = props["regressor"]
    p = len(reg["theta"]["sympy"])
    assert _is_matrix(reg["Y"], n, p) and isinstance(reg["theta"]["latex"], str)


@pytest.mark.parametrize("model_id", MODELS)
def test_steps_in_the_contracts_order(client: TestClient, model_id: str) -> None:
    steps = derive(client, model_id)["steps"]
    ids = [s["id"] for s in steps]
    # a model may add steps of its own (the mobile robot's body frame); the contract's come in order
    assert [i for i in ids if i in STEP_IDS] == STEP_IDS, ids
    assert len(set(ids)) == len(ids), ids
    for s in steps:
        assert isinstance(s["title"], str) and s["title"], s["id"]
        assert isinstance(s["text"], str) and s["text"], s["id"]
        assert isinstance(s["equations"], list)
        for eq in s["equations"]:
            assert isinstance(eq["lhs"], str) and isinstance(eq["latex"], str), s["id"]
            assert isinstance(eq["sympy"], (str, list)), s["id"]
    by_id = {s["id"]: s for s in steps}
    for sid in ("kinetic_energy", "potential_energy", "lagrangian", "partial_qdot", "euler_lagrange", "mass_matrix", "gravity"):
        assert by_id[sid]["equations"], f"step {sid} shows no equation"


@pytest.mark.parametrize("model_id", builtin_params())
def test_sympy_strings_reparse_to_the_same_expressions(client: TestClient, model_id: str, service: ModelService) -> None:
    body = derive(client, model_id)
    d = service.derive(model_id)
    n = d.model.n
    assert parsed(body, "kinetic_energy") == d.kinetic_energy
    assert parsed(body, "potential_energy") == d.potential_energy
    assert parsed(body, "lagrangian") == d.lagrangian
    assert parsed(body, "equations") == list(d.equations)
    assert parsed(body, "mass_matrix") == d.mass_matrix
    assert parsed(body, "coriolis_matrix") == d.coriolis_matrix
    assert parsed(body, "gravity_vector") == d.gravity_vector
    syms = symbols_of(body)
    c = body["christoffel"]["sympy"]
    for i in range(n):
        for j in range(n):
            for k in range(n):
                assert parse_expression(c[i][j][k], syms, limits=OUTPUT) == d.christoffel[i][j][k]
    for step in body["steps"]:
        if step["id"] not in STEP_IDS:
            continue  # a model's own steps may use its own symbols (the mobile robot's u, v, r)
        for eq in step["equations"]:
            flat = eq["sympy"] if isinstance(eq["sympy"], list) else [eq["sympy"]]
            flat = [e for row in flat for e in (row if isinstance(row, list) else [row])]
            for e in flat:
                parse_expression(e, syms | {f"delta_{q}": R(f"delta_{q}") for q in body["coordinates"]}, f"steps.{step['id']}",
                                 OUTPUT)


@pytest.mark.parametrize("model_id", MODELS)
def test_properties_hold_for_the_builtins(client: TestClient, model_id: str) -> None:
    body = derive(client, model_id)
    props = body["properties"]
    assert props["mass_matrix_symmetric"] is True
    assert props["mdot_minus_2c_skew_symmetric"] is True
    assert props["regressor_reproduces_equations"] is True
    assert all(v is not False for v in body.get("checks", {}).values()), body.get("checks")


@pytest.mark.parametrize("model_id", builtin_params())
def test_mass_matrix_positive_definite_is_proved(client: TestClient, model_id: str) -> None:
    """Every built-in's M is proved positive definite, and the evidence says how (the URDF robots by
    the tree's structure: Sylvester's term-wise bound cannot do it for a spatial chain, whose M11
    holds Ixx sin²q + Izz cos²q)."""
    props = derive(client, model_id)["properties"]
    assert props["mass_matrix_positive_definite"] is True
    assert props["mass_matrix_positive_definite_evidence"]["status"] == "proved"


@pytest.mark.parametrize("model_id", MODELS)
def test_mass_matrix_positive_definite_is_never_refuted(client: TestClient, model_id: str) -> None:
    assert derive(client, model_id)["properties"]["mass_matrix_positive_definite"] in (True, "unknown")


# ---- models list and round trip ----------------------------------------------------------------------


def test_models_list(client: TestClient) -> None:
    r = client.get("/api/models")
    assert r.status_code == 200
    items = r.json()
    ids = [m["id"] for m in items]
    for mid in ("mass_spring_damper", "pendulum", "two_link_point_masses", "two_link_arm", "three_link_arm", "cart_pole"):
        assert mid in ids
    assert ids[:6] == ["mass_spring_damper", "pendulum", "two_link_point_masses", "two_link_arm", "three_link_arm", "cart_pole"]
    for m in items:
        assert set(m) >= {"id", "title", "summary", "coordinates", "parameters", "workbench"}
        assert isinstance(m["coordinates"], list) and isinstance(m["parameters"], dict)
    # the workbench opens with the one model core/model/models/index.json names (the page names none)
    assert [m["id"] for m in items if m["workbench"] is True] == ["pendulum"]
    assert all(m["workbench"] is False for m in items if m["id"] != "pendulum")


MATH_FIELDS = ("kinetic_energy", "potential_energy", "lagrangian", "equations", "mass_matrix", "coriolis_matrix", "gravity_vector")


def _math(body: dict) -> dict:
    out = {k: body[k]["sympy"] if isinstance(body[k], dict) else [e["sympy"] for e in body[k]] for k in MATH_FIELDS}
    out["christoffel"] = body["christoffel"]["sympy"]
    out["steps"] = [s["id"] for s in body["steps"]]
    out["flags"] = {k: v for k, v in body["properties"].items() if isinstance(v, (bool, str))}
    return out


def test_model_round_trip(client: TestClient) -> None:
    r = client.get("/api/models/two_link_arm")
    assert r.status_code == 200
    model = r.json()
    assert model["name"] == "two_link_arm" and model["coordinates"] == ["q1", "q2"]
    assert len(model["bodies"]) == 2 and model["gravity"] == ["0", "-g", "0"]
    builtin = derive(client, "two_link_arm")
    assert _math(derive(client, model)) == _math(builtin)
    # a changed default forces a fresh derivation (another cache key) with the same symbols
    changed = copy.deepcopy(model)
    changed["parameters"]["m2"] = 2.5
    fresh = derive(client, changed)
    assert fresh["parameters"]["m2"] == 2.5
    assert _math(fresh) == _math(builtin)


def test_a_second_derive_is_a_cache_hit(client: TestClient, service: ModelService) -> None:
    """Asking again for the same content parses, derives and encodes nothing: the service's work
    counters stand still and the same bytes come back (the hot path when a class opens a lesson)."""
    model = client.get("/api/models/cart_pole").json()
    model["title"] = "Cart-pole (cache test)"  # new content: the first request is a miss
    before = dict(service.stats)
    first = client.post("/api/derive", json={"model": model})
    after_first = dict(service.stats)
    assert first.status_code == 200
    done = {k: after_first[k] - before[k] for k in before}
    # validated and derived once, its JSON made once (here or by a worker) and never pickled back
    assert done["validated"] == done["derivations"] == 1 and done["serialized"] == 1 and done["unpickled"] == 0
    second = client.post("/api/derive", json={"model": copy.deepcopy(model)})
    assert second.status_code == 200 and second.content == first.content
    assert service.stats == after_first


# ---- a body with a 3×3 rotation and a 3×3 inertia -------------------------------------------------------

#: A rigid body hanging from a ball joint: R = Rz(φ) Ry(θ), centre of mass at R·(0, 0, −l), body-frame
#: inertia [[A, 0, D], [0, B, 0], [D, 0, C]] about the centre of mass, gravity along −z.
SPHERICAL = {
    "name": "spherical_body",
    "coordinates": ["phi", "theta"],
    "parameters": {"m": 1.0, "l": 1.0, "A": 0.02, "B": 0.03, "C": 0.01, "D": 0.002, "g": 9.81},
    "bodies": [{
        "name": "bob", "mass": "m",
        "com": ["-l*sin(theta)*cos(phi)", "-l*sin(theta)*sin(phi)", "-l*cos(theta)"],
        "rotation": [["cos(phi)*cos(theta)", "-sin(phi)", "cos(phi)*sin(theta)"],
                     ["sin(phi)*cos(theta)", "cos(phi)", "sin(phi)*sin(theta)"],
                     ["-sin(theta)", "0", "cos(theta)"]],
        "inertia": [["A", "0", "D"], ["0", "B", "0"], ["D", "0", "C"]],
    }],
    "gravity": ["0", "0", "-g"],
}


def _spherical_reference():
    phi, th = me.dynamicsymbols("phi theta")
    m, l, A, B, C, D, g = (R(n) for n in ("m", "l", "A", "B", "C", "D", "g"))
    N, F = me.ReferenceFrame("N"), me.ReferenceFrame("F")
    F.orient_body_fixed(N, (phi, th, 0), "ZYX")
    Rm = sp.Matrix([[parse_expression(e, {"phi": phi, "theta": th}) for e in row] for row in SPHERICAL["bodies"][0]["rotation"]])
    assert sp.simplify(N.dcm(F) - Rm) == sp.zeros(3, 3), "the test's R is not Rz(φ)Ry(θ)"
    O = me.Point("O")
    O.set_vel(N, 0)
    P = O.locatenew("P", -l * F.z)
    P.v2pt_theory(O, N, F)
    body = me.RigidBody("bob", P, F, m, (me.inertia(F, A, B, C, 0, 0, D), P))
    LM = me.LagrangesMethod(me.Lagrangian(N, body), [phi, th], forcelist=[(P, -m * g * N.z)], frame=N)
    eom = LM.form_lagranges_equations()
    return to_plain(LM.mass_matrix, [phi, th], ["phi", "theta"]), to_plain(eom, [phi, th], ["phi", "theta"])


@pytest.mark.slow
@pytest.mark.reference
def test_rotation_matrix_body_matches_lagranges_method(client: TestClient) -> None:
    body = derive(client, SPHERICAL)
    M_ref, eom_ref = _spherical_reference()
    M, eqs = parsed(body, "mass_matrix"), parsed(body, "equations")
    for i in range(2):
        assert_identically_zero(eqs[i] - eom_ref[i], f"equation {i + 1}")
        for j in range(2):
            assert_identically_zero(M[i, j] - M_ref[i, j], f"M{i + 1}{j + 1}")
    assert body["properties"]["mass_matrix_symmetric"] and body["properties"]["mdot_minus_2c_skew_symmetric"]
    assert all(body["checks"].values()), body["checks"]


@pytest.mark.slow
def test_rotation_matrix_body_reads_like_a_textbook(client: TestClient) -> None:
    body = derive(client, SPHERICAL)
    assert "2*theta" not in body["mass_matrix"]["sympy"][0][0]


#: A body spinning about an axis tilted by α in the x-z plane: R = Ry(α) Rz(q), centre of mass
#: at R·(a, 0, 0); a torque T = (T_x, 0, T_z) (inertial axes) acts on it.
TILTED = {
    "name": "tilted_rotor",
    "coordinates": ["q"],
    "parameters": {"m": 1.0, "a": 0.3, "alpha": 0.4, "J1": 0.02, "J2": 0.03, "J3": 0.05, "J4": 0.001, "g": 9.81},
    "inputs": ["T_x", "T_z"],
    "bodies": [{
        "name": "rotor", "mass": "m",
        "com": ["a*cos(q)*cos(alpha)", "a*sin(q)", "-a*cos(q)*sin(alpha)"],
        "rotation": [["cos(alpha)*cos(q)", "-cos(alpha)*sin(q)", "sin(alpha)"],
                     ["sin(q)", "cos(q)", "0"],
                     ["-sin(alpha)*cos(q)", "sin(alpha)*sin(q)", "cos(alpha)"]],
        "inertia": [["J1", "J4", "0"], ["J4", "J2", "0"], ["0", "0", "J3"]],
    }],
    "gravity": ["0", "0", "-g"],
    "torques": [{"body": "rotor", "torque": ["T_x", "0", "T_z"]}],
}


def test_tilted_rotor_with_a_torque(client: TestClient) -> None:
    """ω_b = (0, 0, q̇), so K = ½ (J3 + m a²) q̇²; V = m g z = −m g a cos q sin α;
    the torque does work through ω_s = q̇ (sin α, 0, cos α): Q = T_x sin α + T_z cos α."""
    body = derive(client, TILTED)
    m, a, al, J3, g, Tx, Tz = (R(n) for n in ("m", "a", "alpha", "J3", "g", "T_x", "T_z"))
    (q,), (qd,), (qdd,) = plain_symbols(["q"])
    assert_identically_zero(parsed(body, "kinetic_energy") - (J3 + m * a**2) * qd**2 / 2, "K")
    assert_identically_zero(parsed(body, "potential_energy") + m * g * a * sp.cos(q) * sp.sin(al), "V")
    want = (J3 + m * a**2) * qdd + m * g * a * sp.sin(q) * sp.sin(al) - (Tx * sp.sin(al) + Tz * sp.cos(al))
    assert_identically_zero(parsed(body, "equations")[0] - want, "equation")
    assert body["inputs"] == ["T_x", "T_z"]


# ---- forces, torques, dissipation, potential, kinetic energy given directly ------------------------------


def _two_link_with_tip_force() -> dict:
    model = builtin_data("two_link_arm")
    model = copy.deepcopy(model)
    model["name"] = "two_link_tip_force"
    model["parameters"]["l2"] = 1.0
    model["inputs"] = ["F_x", "F_y", "T2"]
    model["forces"] = [{"body": "link2", "point": ["l1*cos(q1) + l2*cos(q1 + q2)", "l1*sin(q1) + l2*sin(q1 + q2)", "0"],
                        "force": ["F_x", "F_y", "0"]}]
    model["torques"] = [{"body": "link2", "torque": ["0", "0", "T2"]}]
    return model


def test_tip_force_and_torque_map_to_jacobian_transpose(client: TestClient) -> None:
    body = derive(client, _two_link_with_tip_force())
    s = spong_two_link()
    l1, l2, Fx, Fy, T2 = (R(n) for n in ("l1", "l2", "F_x", "F_y", "T2"))
    (q1, q2), _, _ = plain_symbols(["q1", "q2"])
    J = sp.Matrix([[-l1 * sp.sin(q1) - l2 * sp.sin(q1 + q2), -l2 * sp.sin(q1 + q2)],
                   [l1 * sp.cos(q1) + l2 * sp.cos(q1 + q2), l2 * sp.cos(q1 + q2)]])
    Q = J.T * sp.Matrix([Fx, Fy]) + sp.Matrix([T2, T2])  # link2's angle is q1 + q2
    eqs = parsed(body, "equations")
    for k in range(2):
        assert_identically_zero(eqs[k] - (s["equations"][k] - Q[k]), f"equation {k + 1}")
    assert body["equations_rhs"] == ["0", "0"]


def _pendulum(**extra) -> dict:
    model = copy.deepcopy(builtin_data("pendulum"))
    model["name"] = "pendulum_variant"
    for key, value in extra.items():
        if key == "parameters":
            model["parameters"].update(value)
        else:
            model[key] = value
    return model


def _pendulum_equation(body: dict) -> sp.Expr:
    return parsed(body, "equations")[0]


M_, L_, G_, TH, THD, THDD = (R(n) for n in ("m", "l", "g", "theta", "theta_dot", "theta_ddot"))
PENDULUM_TAU = M_ * L_**2 * THDD + M_ * G_ * L_ * sp.sin(TH)


def test_force_with_direct_inputs(client: TestClient) -> None:
    """A constant horizontal push w at the bob: Q = Jᵀ (w, 0, 0) = w l cos θ; τ still acts directly."""
    body = derive(client, _pendulum(parameters={"w": 0.5}, forces=[
        {"body": "bob", "point": ["l*sin(theta)", "-l*cos(theta)", "0"], "force": ["w", "0", "0"]}]))
    assert_identically_zero(_pendulum_equation(body) - (PENDULUM_TAU - R("w") * L_ * sp.cos(TH)))
    assert body["equations_rhs"] == ["tau"]


def test_dissipation(client: TestClient) -> None:
    body = derive(client, _pendulum(parameters={"c": 0.1}, dissipation="c*theta_dot**2/2"))
    assert_identically_zero(_pendulum_equation(body) - (PENDULUM_TAU + R("c") * THD))


def test_extra_potential_spring(client: TestClient) -> None:
    body = derive(client, _pendulum(parameters={"k": 2.0}, potential="k*theta**2/2"))
    assert_identically_zero(_pendulum_equation(body) - (PENDULUM_TAU + R("k") * TH))
    assert_identically_zero(parsed(body, "potential_energy") - (-M_ * G_ * L_ * sp.cos(TH) + R("k") * TH**2 / 2))
    assert_identically_zero(parsed(body, "gravity_vector")[0] - (M_ * G_ * L_ * sp.sin(TH) + R("k") * TH))


def test_kinetic_energy_given_directly(client: TestClient) -> None:
    model = {
        "name": "pendulum_by_energy", "coordinates": ["theta"], "parameters": {"m": 1.0, "l": 1.0, "g": 9.81},
        "kinetic_energy": "m*l**2*theta_dot**2/2", "potential": "-m*g*l*cos(theta)", "inputs": ["tau"],
    }
    body = derive(client, model)
    assert_identically_zero(_pendulum_equation(body) - PENDULUM_TAU)
    assert [s["id"] for s in body["steps"]] == STEP_IDS
    assert body["properties"]["mass_matrix_positive_definite"] is True


def test_kinetic_energy_not_quadratic_is_refused(client: TestClient) -> None:
    model = {"coordinates": ["x"], "parameters": {"m": 1.0}, "kinetic_energy": "m*x_dot**2/2 + m*x_dot"}
    r = client.post("/api/derive", json={"model": model})
    assert r.status_code == 422
    assert r.json()["detail"]["error"] == "bad_shape"


# ---- errors ------------------------------------------------------------------------------------------------


def _detail(r) -> dict:
    body = r.json()
    assert set(body) == {"detail"} and set(body["detail"]) == {"error", "message", "where"}, body
    return body["detail"]


def test_unknown_model_is_404(client: TestClient) -> None:
    for r in (client.post("/api/derive", json={"model": "no_such_model"}), client.get("/api/models/no_such_model")):
        assert r.status_code == 404
        d = _detail(r)
        assert d["error"] == "unknown_model" and "no_such_model" in d["message"]


BASE = {"coordinates": ["q1"], "parameters": {"m": 1.0, "l": 1.0, "I": 0.1},
        "bodies": [{"name": "a", "mass": "m", "com": ["l*cos(q1)", "l*sin(q1)", "0"]},
                   {"name": "b", "mass": "m", "com": ["2*l*cos(q1)", "2*l*sin(q1)", "0"]}]}


def _with(path: list, value) -> dict:
    model = copy.deepcopy(BASE)
    node = model
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return model


@pytest.mark.parametrize(
    ("path", "value", "code", "where"),
    [
        (["bodies", 1, "com", 0], "2*l*cos(q1", "parse_error", "model.bodies[1].com[0]"),
        (["bodies", 1, "com", 0], "2*l*cos(q1).real", "parse_error", "model.bodies[1].com[0]"),
        (["bodies", 1, "com", 0], "__import__('os')", "parse_error", "model.bodies[1].com[0]"),
        (["bodies", 1, "com", 1], "r*sin(q1)", "unknown_symbol", "model.bodies[1].com[1]"),
        (["bodies", 0, "mass", ], "mm", "unknown_symbol", "model.bodies[0].mass"),
        (["bodies", 1, "com"], ["l*cos(q1)", "0"], "bad_shape", "model.bodies[1].com"),
        (["bodies", 1, "rotation_z"], "q1", None, None),  # fine alone (no inertia): a point mass with an angle
        (["bodies", 1, "inertia"], "I", "bad_shape", "model.bodies[1].inertia"),  # scalar inertia without rotation_z
        (["parameters", "m"], -1.0, "bad_parameter", None),
        (["bodies", 0, "com", 0], "l*cos(q1)*q1_dot", "bad_shape", "model.bodies[0].com[0]"),  # a rate in com
    ],
)
def test_model_errors(client: TestClient, path, value, code, where) -> None:
    r = client.post("/api/derive", json={"model": _with(path, value)})
    if code is None:
        assert r.status_code == 200, r.text
        return
    assert r.status_code == 422, r.text
    d = _detail(r)
    assert d["error"] == code, d
    if where is not None:
        assert d["where"] == where, d
    else:
        assert d["where"].startswith("model."), d
    assert d["message"].endswith(".") and len(d["message"]) < 300


def test_inertia_shape_mismatch(client: TestClient) -> None:
    model = copy.deepcopy(BASE)
    model["bodies"][1].update({"rotation_z": "q1", "inertia": [["I", "0", "0"], ["0", "I", "0"], ["0", "0", "I"]]})
    r = client.post("/api/derive", json={"model": model})
    assert r.status_code == 422 and _detail(r)["error"] == "bad_shape" and _detail(r)["where"] == "model.bodies[1].inertia"
    model["bodies"][1].pop("rotation_z")
    model["bodies"][1].update({"rotation": [["1", "0", "0"], ["0", "1", "0"], ["0", "0", "1"]], "inertia": "I"})
    r = client.post("/api/derive", json={"model": model})
    assert r.status_code == 422 and _detail(r)["error"] == "bad_shape" and _detail(r)["where"] == "model.bodies[1].inertia"


def test_non_psd_inertia_is_bad_parameter(client: TestClient) -> None:
    model = copy.deepcopy(BASE)
    model["parameters"]["I"] = -0.5
    model["bodies"][1].update({"rotation_z": "q1", "inertia": "I"})
    r = client.post("/api/derive", json={"model": model})
    assert r.status_code == 422 and _detail(r)["error"] == "bad_parameter"


def test_missing_model_field(client: TestClient) -> None:
    r = client.post("/api/derive", json={})
    assert r.status_code == 422
    d = _detail(r)
    assert d["error"] == "bad_shape" and d["where"] == "model"


def test_model_of_wrong_type_names_the_field(client: TestClient) -> None:
    r = client.post("/api/derive", json={"model": 3})
    assert r.status_code == 422
    assert _detail(r)["where"] == "model"


def test_invalid_json_is_parse_error_of_the_whole_request(client: TestClient) -> None:
    r = client.post("/api/derive", content=b"{not json", headers={"content-type": "application/json"})
    assert r.status_code == 422
    d = _detail(r)
    assert d["error"] == "parse_error" and d["where"] == ""


# ---- more of the model format ------------------------------------------------------------------------------


def test_positive_definite_false_when_it_fails(client: TestClient) -> None:
    indefinite = {"coordinates": ["x", "y"], "parameters": {"m": 1.0}, "kinetic_energy": "m*x_dot**2/2 - m*y_dot**2/2"}
    assert derive(client, indefinite)["properties"]["mass_matrix_positive_definite"] is False
    # the second coordinate moves nothing: M = diag(m, 0) is only semidefinite
    idle = {"coordinates": ["x", "th"], "parameters": {"m": 1.0}, "bodies": [{"mass": "m", "com": ["x", "0", "0"]}]}
    assert derive(client, idle)["properties"]["mass_matrix_positive_definite"] is False


def test_holonomic_constraint_adds_a_multiplier(client: TestClient) -> None:
    """A point mass held on the circle x² + y² = l²: m ẍ − 2λx = 0, m ÿ + m g − 2λy = 0 (A = ∂h/∂q)."""
    model = {"name": "mass_on_circle", "coordinates": ["x", "y"], "parameters": {"m": 1.0, "l": 1.0, "g": 9.81},
             "bodies": [{"name": "p", "mass": "m", "com": ["x", "y", "0"]}], "gravity": ["0", "-g", "0"],
             "constraints": [{"holonomic": "x**2 + y**2 - l**2", "name": "lam"}]}
    body = derive(client, model)
    m, g, lam = R("m"), R("g"), R("lam")
    (x, y), _, (xdd, ydd) = plain_symbols(["x", "y"])
    eqs = parsed(body, "equations")
    assert_identically_zero(eqs[0] - (m * xdd - 2 * lam * x))
    assert_identically_zero(eqs[1] - (m * ydd + m * g - 2 * lam * y))
    assert body["constraints"]["multipliers"] == ["lam"]
    assert body["constraints"]["A"]["sympy"] == [["2*x", "2*y"]]


def test_streamed_derivation_sends_every_step_then_the_whole(client: TestClient) -> None:
    model = {"name": "stream_test", "coordinates": ["x"], "parameters": {"m": 1.0, "k": 2.0},
             "bodies": [{"name": "mass", "mass": "m", "com": ["x", "0", "0"]}], "potential": "k*x**2/2"}
    r = client.post("/api/derive?stream=true", json={"model": model})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/event-stream")
    import json as _json

    events = [blk for blk in r.text.split("\n\n") if blk.strip()]
    kinds = [blk.split("\n")[0].removeprefix("event: ") for blk in events]
    assert kinds[-1] == "done" and set(kinds[:-1]) == {"step"}
    data = [_json.loads(blk.split("data: ", 1)[1]) for blk in events]
    assert [d["id"] for d in data[:-1]] == STEP_IDS
    assert _math(data[-1]) == _math(derive(client, model))


def test_keyword_names_are_refused_where_declared(client: TestClient) -> None:
    model = {"coordinates": ["x"], "parameters": {"m": 1.0, "lambda": 1.0},
             "bodies": [{"mass": "m", "com": ["lambda*x", "0", "0"]}]}
    r = client.post("/api/derive", json={"model": model})
    assert r.status_code == 422
    assert _detail(r)["where"] == "model.parameters.lambda"
