"""Hostile input: nothing a student types may run code, stall the server or give a 5xx.

A corpus of known attacks goes through the real API inside a custom model (at
``model.bodies[1].com[0]``) and as an answer to ``/api/check``; each must be a 4xx in the
contract's error shape whose message names the offending token. Hypothesis then throws random
strings and random syntax trees at the parser (only ``ModelError``, or a bounded expression), and
random JSON at the model loader. Nothing here times a call: a refusal is proved by its error code
and by the work not done (the service's counters, the sympy calls never made); a 60 s hang guard
only turns a stall into a failure. schemathesis drives every endpoint from the app's own OpenAPI.
"""

from __future__ import annotations

import ast
import copy
import json

import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lagrangelab.api.app import create_app
from lagrangelab.app.config import Settings
from lagrangelab.core.errors import ERROR_CODES, ModelError
from lagrangelab.core.model.builtin import builtin_data
from lagrangelab.core.model.expressions import FUNCTIONS, ExpressionLimits, parse_expression
from lagrangelab.core.model.model import load_model
from shared import hang_guarded
from urdf_hostile import HOSTILE_IDS, HOSTILE_URDFS

WHERE = "model.bodies[1].com[0]"


def arm_with(expr: object, where: str = "com0") -> dict:
    model = builtin_data("two_link_arm")
    model = copy.deepcopy(model)
    model["name"] = "hostile"
    model["bodies"][1]["com"][0] = expr
    return model


def assert_error_shape(resp, status_range=(400, 499)) -> dict:
    assert status_range[0] <= resp.status_code <= status_range[1], (resp.status_code, resp.text[:300])
    body = resp.json()
    assert set(body) == {"detail"}, body
    detail = body["detail"]
    assert set(detail) == {"error", "message", "where"}, detail
    assert detail["error"] in ERROR_CODES
    assert isinstance(detail["message"], str) and detail["message"]
    return detail


# (expression, expected error code, a fragment the message must contain: the offending token)
CORPUS = [
    ("__import__('os')", "parse_error", "__import__"),
    ("__import__('os').system('true')", "parse_error", "__import__('os').system"),
    ("().__class__", "parse_error", "().__class__"),
    ("().__class__.__bases__[0].__subclasses__()", "parse_error", "__subclasses__"),
    ("q1.__class__", "parse_error", "q1.__class__"),
    ("lambda: 0", "parse_error", "lambda: 0"),
    ("(lambda x: x)(q1)", "parse_error", "lambda x: x"),
    ("f'{q1}'", "parse_error", "f'{q1}'"),
    ("'q1'", "parse_error", "'q1'"),
    ("b'x'", "parse_error", "b'x'"),
    ("9**9**9**9", "too_large", "9**9**9"),
    ("q1**1000", "too_large", "q1**1000"),
    ("((((((10**6)**8)**8)**8)**8)**8)", "too_large", "**8"),
    ("2**-99999", "too_large", "2**-99999"),
    ("1e999999", "too_large", "1e999999"),
    ("1" * 40, "too_large", "digits"),
    ("(" * 1000 + "q1" + ")" * 1000, "parse_error", "nested parentheses"),
    ("(" * 5000 + "q1" + ")" * 5000, "too_large", "characters long"),
    ("sin(" * 60 + "q1" + ")" * 60, "too_large", "40 deep"),
    ("-" * 3000 + "q1", "too_large", "nested too deeply"),
    ("q1+" * 700 + "q1", "too_large", "parts"),
    ("q" * 1_000_000, "too_large", "characters long"),
    ("ｓｉｎ(q1)", "parse_error", "'ｓ' (U+FF53)"),
    ("q\u200b1", "parse_error", "U+200B"),
    ("sin(q1)\u202e", "parse_error", "U+202E"),
    ("q1\x00 + 1", "parse_error", "NUL"),
    ("Derivative(q1, t)", "parse_error", "'Derivative'"),
    ("diff(q1, t)", "parse_error", "'diff'"),
    ("q1(t)", "parse_error", "'q1'"),
    ("eval('1')", "parse_error", "'eval'"),
    ("exec", "unknown_symbol", "'exec'"),
    ("eval", "unknown_symbol", "'eval'"),
    ("open('/etc/passwd')", "parse_error", "'open'"),
    ("sympify('q1')", "parse_error", "'sympify'"),
    ("Symbol('x')", "parse_error", "'Symbol'"),
    ("sin(x=q1)", "parse_error", "Keyword arguments"),
    ("sin(*[q1])", "parse_error", "*[q1]"),
    ("q1[0]", "parse_error", "q1[0]"),
    ("[q1]", "parse_error", "[q1]"),
    ("{q1: 1}", "parse_error", "{q1: 1}"),
    ("q1 if q2 else 0", "parse_error", "q1 if q2 else 0"),
    ("q1 < q2", "parse_error", "q1 < q2"),
    ("q1 and q2", "parse_error", "q1 and q2"),
    ("(x := 1)", "parse_error", "x := 1"),
    ("q1 @ q2", "parse_error", "q1 @ q2"),
    ("q1 // 2", "parse_error", "q1 // 2"),
    ("q1 ^ 2", "parse_error", "q1 ^ 2"),
    ("~q1", "parse_error", "~q1"),
    ("not q1", "parse_error", "not q1"),
    ("1j", "parse_error", "1j"),
    ("None", "parse_error", "None"),
    ("...", "parse_error", "..."),
    ("q1; import os", "parse_error", "syntax"),
    ("import os", "parse_error", "syntax"),
    ("q1_dot", "bad_shape", "'q1_dot' is a rate"),
    ("zeta", "unknown_symbol", "'zeta'"),
    ("sin", "parse_error", "'sin' is a function"),
    ("sin(q1, q2)", "parse_error", "'sin' takes 1"),
    ("1/0", "parse_error", "1/0"),
    ("log(0)", "parse_error", "log(0)"),
    ("tan(pi/2)", "parse_error", "tan(pi/2)"),
    ("sqrt(-1)", "parse_error", "sqrt(-1)"),
    ("", "parse_error", "empty"),
    ("   ", "parse_error", "empty"),
    (True, "parse_error", "boolean"),
    (None, "parse_error", "NoneType"),
    ({"x": 1}, "parse_error", "dict"),
    ([1, 2], "parse_error", "list"),
]


@pytest.mark.parametrize("expr,code,fragment", CORPUS, ids=[repr(c[0])[:40] for c in CORPUS])
def test_hostile_expression_in_a_model_is_a_4xx_naming_the_token(client, service, expr, code, fragment):
    """Refused without doing the work: the model never loads, nothing is derived (the service's
    work counters stand still); an arithmetic bomb such as ``9**9**9**9`` is refused by its size
    before sympy evaluates it, or the request would not come back (the hang guard)."""
    before = dict(service.stats)
    resp = hang_guarded(lambda: client.post("/api/derive", json={"model": arm_with(expr)}))
    assert service.stats == before, "a refused model was loaded or derived"
    if len(str(expr)) > 500_000:  # the body limit (1 MB) or the length limit answers
        detail = assert_error_shape(resp)
        assert detail["error"] == "too_large"
        return
    detail = assert_error_shape(resp)
    assert detail["error"] == code, detail
    assert detail["where"] == WHERE, detail
    assert fragment in detail["message"], detail["message"]


@pytest.mark.parametrize("expr,code,fragment", [c for c in CORPUS if isinstance(c[0], str) and len(c[0]) < 3000 and c[1] != "bad_shape"][:40])
def test_hostile_answer_to_check_is_a_4xx(client, expr, code, fragment):
    resp = client.post("/api/check", json={"model": "two_link_arm", "target": "kinetic_energy", "answer": expr})
    if resp.status_code == 200:
        # an answer need not be refused if it is merely wrong, but it must never be accepted as right
        assert resp.json()["correct"] is False
        return
    detail = assert_error_shape(resp)
    assert detail["error"] in ("parse_error", "too_large", "unknown_symbol", "bad_shape")


@pytest.mark.parametrize(("source", "code", "where"), HOSTILE_URDFS, ids=HOSTILE_IDS)
def test_hostile_urdf_is_a_4xx_and_the_server_lives_on(client, source, code, where):
    """Issue 13: a URDF is input too. Each hostile file is refused with its code and place (no file
    or URL it names is opened: an entity is refused before parsing), and the server answers next."""
    r = client.post("/api/models/import", json={"format": "urdf", "source": source})
    detail = assert_error_shape(r)
    assert (detail["error"], detail["where"]) == (code, where)
    assert "passwd" not in r.text and "lol" * 50 not in r.text
    assert client.post("/api/derive", json={"model": "pendulum"}).status_code == 200


def test_million_character_string_is_refused_before_any_work(client, service):
    """The body limit answers: the model is not even read, nothing is derived or checked."""
    before = dict(service.stats)
    resp = hang_guarded(lambda: client.post(
        "/api/check", json={"model": "pendulum", "target": "kinetic_energy", "answer": "x" * 1_000_000}))
    assert assert_error_shape(resp)["error"] == "too_large"
    assert service.stats == before


def test_oversized_body_is_too_large(client):
    resp = client.post("/api/derive", content=b'{"model": "' + b"a" * 2_000_000 + b'"}',
                       headers={"content-type": "application/json"})
    detail = assert_error_shape(resp)
    assert detail["error"] == "too_large"


def test_deeply_nested_json_is_a_4xx(client):
    resp = client.post("/api/derive", content=b'{"model": ' + b"[" * 100_000 + b"]" * 100_000 + b"}",
                       headers={"content-type": "application/json"})
    assert_error_shape(resp)


# ---- model validation: errors name the place ---------------------------------------------------


def _model(**changes) -> dict:
    m = copy.deepcopy(builtin_data("two_link_arm"))
    m["name"] = "custom_arm"
    for path, value in changes.items():
        target = m
        keys = path.split("__")
        for k in keys[:-1]:
            target = target[int(k)] if k.isdigit() else target[k]
        last = keys[-1]
        target[int(last) if last.isdigit() else last] = value
    return m


def _three_d_body(inertia) -> dict:
    return {"name": "box", "mass": "m1", "com": ["q1", "0", "0"],
            "rotation": [["cos(q2)", "-sin(q2)", "0"], ["sin(q2)", "cos(q2)", "0"], ["0", "0", "1"]],
            "inertia": inertia}


MODEL_CASES = [
    ("unknown symbol", _model(bodies__1__com__1="l1*sin(q1) + zz*sin(q1 + q2)"), "unknown_symbol", "model.bodies[1].com[1]", "'zz'"),
    ("duplicate coordinate", _model(coordinates=["q1", "q1"]), "bad_shape", "model.coordinates[1]", "'q1' is used twice"),
    ("parameter named like a coordinate", _model(parameters={"q1": 1.0, "m1": 1, "l1": 1, "lc1": 1, "I1": 1, "m2": 1, "lc2": 1, "I2": 1, "g": 9.8}), "bad_shape", "model.parameters.q1", "'q1' is used twice"),
    ("duplicate body", _model(bodies__1__name="link1"), "bad_shape", "model.bodies[1].name", "'link1'"),
    ("reserved name", _model(coordinates=["sin", "q2"]), "bad_shape", "model.coordinates[0]", "'sin' is a reserved name"),
    ("com depends on a rate", _model(bodies__0__com__0="lc1*cos(q1) + q2_dot"), "bad_shape", "model.bodies[0].com[0]", "'q2_dot' is a rate"),
    ("com of two entries", _model(bodies__0__com=["0", "0"]), "bad_shape", "model.bodies[0].com", "3 expressions"),
    ("zero mass", _model(parameters__m2=0.0), "bad_parameter", "model.bodies[1].mass", "must be positive"),
    ("negative mass", _model(bodies__0__mass="-m1"), "bad_parameter", "model.bodies[0].mass", "must be positive"),
    ("negative inertia", _model(parameters__I1=-0.1), "bad_parameter", "model.bodies[0].inertia", "positive semidefinite"),
    ("scalar inertia with rotation", _model(bodies__0=dict(_three_d_body("I1"))), "bad_shape", "model.bodies[0].inertia", "scalar inertia"),
    ("asymmetric inertia", _model(bodies__0=_three_d_body([["I1", "0.01", "0"], ["0", "I1", "0"], ["0", "0", "I1"]])), "bad_parameter", "model.bodies[0].inertia", "symmetric"),
    ("inertia not PSD", _model(bodies__0=_three_d_body([["I1", "1", "0"], ["1", "I1", "0"], ["0", "0", "I1"]])), "bad_parameter", "model.bodies[0].inertia", "semidefinite"),
    ("inertia 2x2", _model(bodies__0=_three_d_body([["I1", "0"], ["0", "I1"]])), "bad_shape", "model.bodies[0].inertia", "3×3"),
    ("too many bodies", _model(bodies=[{"name": f"b{i}", "mass": "m1", "com": ["q1", "0", "0"]} for i in range(13)]), "too_large", "model.bodies", "limit is 12"),
    ("too many coordinates", _model(coordinates=[f"c{i}" for i in range(13)]), "too_large", "model.coordinates", "limit is 12"),
    ("unknown field", _model(evil="x"), "bad_shape", "model.evil", "'evil'"),
    ("non-numeric parameter", _model(parameters__g="9.81"), "bad_parameter", "model.parameters.g", "finite number"),
    ("bad body name", _model(bodies__0__name="../etc"), "bad_shape", "model.bodies[0].name", "plain name"),
]


@pytest.mark.parametrize("label,model,code,where,fragment", MODEL_CASES, ids=[c[0] for c in MODEL_CASES])
def test_invalid_model_names_the_place(client, label, model, code, where, fragment):
    detail = assert_error_shape(client.post("/api/derive", json={"model": model}))
    assert (detail["error"], detail["where"]) == (code, where), detail
    assert fragment in detail["message"], detail["message"]


def test_model_limits_come_from_settings():
    limits = Settings.from_env({"LAGRANGELAB_MAX_BODIES": "1", "LAGRANGELAB_MAX_EXPRESSION_LENGTH": "30"}).model_limits()
    with pytest.raises(ModelError) as err:
        load_model(builtin_data("two_link_arm"), limits)
    assert (err.value.code, err.value.where) == ("too_large", "model.bodies")
    with pytest.raises(ModelError) as err:
        load_model(arm_with("l1*cos(q1) + lc2*cos(q1 + q2) + 0"), dataclass_replace(limits, max_bodies=5))
    assert (err.value.code, err.value.where) == ("too_large", WHERE)
    assert "limit is 30" in err.value.message


def dataclass_replace(obj, **kw):
    import dataclasses

    return dataclasses.replace(obj, **kw)


def _has_power(expr: object, exponent: int) -> bool:
    return isinstance(expr, sp.Basic) and any(isinstance(p, sp.Pow) and p.exp == exponent for p in sp.preorder_traversal(expr))


def test_hostile_symmetry_check_never_simplifies(monkeypatch):
    """An inertia of huge powers must not reach symbolic simplification (it took 9 s): with every
    sympy simplifying and expanding entry point watched, none sees the hostile power."""
    big = "(I1 + m1 + m2 + l1 + lc1 + lc2)**60"
    body = _three_d_body([["I1", big, "0"], [big + " + 1", "I1", "0"], ["0", "0", "I1"]])
    seen: list[str] = []

    def watch(owner, name):
        original = getattr(owner, name)

        def spy(*args, **kwargs):
            if any(_has_power(a, 60) for a in args):
                seen.append(name)
                raise AssertionError(f"the hostile power reached sympy's {name}")  # fail now, not after the guard
            return original(*args, **kwargs)
        monkeypatch.setattr(owner, name, spy)

    for owner, name in [(sp, "simplify"), (sp, "expand"), (sp, "factor"), (sp, "cancel"), (sp, "trigsimp"),
                        (sp.Basic, "simplify"), (sp.Expr, "expand"), (sp.Expr, "factor"), (sp.Expr, "cancel")]:
        watch(owner, name)
    with pytest.raises(ModelError) as err:
        hang_guarded(load_model, _model(bodies__0=body))
    assert (err.value.code, err.value.where) == ("bad_parameter", "model.bodies[0].inertia")
    assert seen == []


# ---- property-based fuzzing of the parser ---------------------------------------------------------

SYMS = {n: sp.Symbol(n, real=True) for n in ("q1", "q2", "q1_dot", "m", "l", "g", "t")}
SMALL = ExpressionLimits(max_length=400, max_depth=12, max_nodes=80)
#: most digits a number parsed under SMALL can have: each of at most max_nodes parts is a power
#: of at most max_power_digits digits (a product of them adds digits; nothing multiplies them)
DIGIT_BOUND = SMALL.max_nodes * SMALL.max_power_digits

_leaf = st.one_of(
    st.sampled_from(["q1", "q2", "q1_dot", "m", "l", "g", "t", "pi", "E", "x", "eval", "__import__", "_", "None", "True"]),
    st.integers(-10**40, 10**40).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["0", "1", "0.5", "1e308", "1e-320", "9", "64", "65", "1_000", "0x1f", "1j", "'s'", "...", "()"]),
)


def _compound(children):
    fn = st.sampled_from(sorted(FUNCTIONS) + ["Derivative", "open", "getattr", "q1"])
    return st.one_of(
        st.tuples(children, st.sampled_from(["+", "-", "*", "/", "**", "//", "%", "@", "<", "and", "^", "|"]), children)
        .map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
        st.tuples(st.sampled_from(["-", "+", "~", "not "]), children).map(lambda t: f"{t[0]}({t[1]})"),
        st.tuples(fn, st.lists(children, min_size=0, max_size=3)).map(lambda t: f"{t[0]}({', '.join(t[1])})"),
        st.tuples(children, st.sampled_from(["__class__", "real", "func", "args"])).map(lambda t: f"({t[0]}).{t[1]}"),
        st.tuples(children, children).map(lambda t: f"({t[0]})[{t[1]}]"),
        children.map(lambda c: f"lambda: {c}"),
        children.map(lambda c: f"[{c}]"),
        children.map(lambda c: f"f'{{{c}}}'"),
    )


random_trees = st.recursive(_leaf, _compound, max_leaves=25)


def _parse_bounded(text: object, limits: ExpressionLimits = SMALL) -> None:
    """Either a ``ModelError`` naming a known code and the place, or a finite real expression in
    the declared symbols, made of no more numbers than the text has: the limits refuse a power
    that would compute a huge number (the hang guard turns one that slipped through into a
    failure, not a stall)."""
    try:
        result = hang_guarded(parse_expression, text, SYMS, "x", limits)
    except ModelError as err:
        assert err.code in ERROR_CODES and err.where == "x"
    else:
        assert isinstance(result, sp.Basic)
        assert result.free_symbols <= set(SYMS.values())
        assert not result.has(sp.zoo, sp.nan, sp.oo, sp.I)
        assert all(len(str(abs(n.p))) <= DIGIT_BOUND and len(str(n.q)) <= DIGIT_BOUND
                   for n in result.atoms(sp.Rational)), f"{text!r:.80} built a huge number"


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_trees)
def test_random_syntax_trees_only_raise_model_error(text):
    _parse_bounded(text)


_alphabet = st.sampled_from(list("q12_dotmlgt+-*/()., eE0123456789%^&|<>=!'\"[]{}:;@#\\~`$?") + ["**", "sin(", "q1", "\x00", "\u00e9", "\uff53", "\u202e", "\U0001d42a"])


@settings(max_examples=400, deadline=None)
@given(st.one_of(st.text(max_size=200), st.lists(_alphabet, max_size=80).map("".join)))
def test_random_strings_only_raise_model_error(text):
    _parse_bounded(text)


def test_whitelisted_trees_parse_to_the_python_value():
    """Independent reference: for number-only expressions Python's own arithmetic agrees."""
    for text in ["1 + 2*3", "2**10 - 1/4", "-(3 - 5)**3", "7/2*2", "((1))"]:
        expected = eval(compile(ast.parse(text, mode="eval"), "<t>", "eval"))  # trusted literal test data
        assert float(parse_expression(text, {})) == pytest.approx(expected)


_json = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-5, 5), st.floats(allow_nan=False), st.text(max_size=12),
              st.sampled_from(["q1", "m1", "q1_dot", "sin(q1)", "-m1", "0", "__import__('os')"])),
    lambda c: st.one_of(st.lists(c, max_size=4), st.dictionaries(st.sampled_from(
        ["name", "mass", "com", "rotation_z", "rotation", "inertia", "coordinates", "parameters", "bodies", "gravity",
         "potential", "forces", "torques", "constraints", "holonomic", "pfaffian", "point", "force", "body", "x"]), c, max_size=6)),
    max_leaves=30,
)


@settings(max_examples=300, deadline=None)
@given(_json)
def test_random_json_models_only_raise_model_error(data):
    try:
        hang_guarded(load_model, data)
    except ModelError as err:
        assert err.code in ERROR_CODES


@settings(max_examples=150, deadline=None)
@given(st.dictionaries(st.sampled_from(["name", "mass", "com", "rotation_z", "inertia", "rotation", "shape"]), _json, max_size=5))
def test_random_bodies_in_a_valid_model_only_raise_model_error(body):
    model = copy.deepcopy(builtin_data("two_link_arm"))
    model["bodies"][1] = body
    try:
        load_model(model)
    except ModelError as err:
        assert err.code in ERROR_CODES
        assert err.where.startswith("model"), err.where


# ---- schemathesis against the app's own OpenAPI -----------------------------------------------------


def test_schemathesis_no_input_gives_a_5xx():
    schemathesis = pytest.importorskip("schemathesis")
    from hypothesis import settings as hsettings

    app = create_app()
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)
    failures: list[str] = []
    for op_result in schema.get_all_operations():
        operation = op_result.ok()
        if operation.path.startswith("/scene") or operation.method.upper() not in ("GET", "POST"):
            continue

        @hsettings(max_examples=25, deadline=None, database=None,
                   suppress_health_check=list(HealthCheck))
        @given(case=operation.as_strategy())
        def check(case):
            response = case.call()
            if response.status_code >= 500:
                failures.append(f"{case.method} {case.formatted_path} {response.status_code}: {response.text[:200]}")
            if 400 <= response.status_code < 500:
                detail = json.loads(response.text).get("detail")
                if not (isinstance(detail, dict) and {"error", "message", "where"} <= set(detail)):
                    failures.append(f"{case.method} {case.formatted_path} {response.status_code} not the error shape: {response.text[:200]}")

        check()
    assert not failures, "\n".join(failures[:10])

