"""No built-in id or parameter name in the server's code (issue 20): behaviour follows from a
model's structure, never from its name.

Every ``server/lagrangelab/**/*.py`` is read as a syntax tree. Its docstrings may mention a model,
and so may the request examples the OpenAPI page shows (``json_schema_extra``, ``examples``);
code may not:

* a built-in id (``core/model/models/*.json``, ``core/model/robots/index.json``) in any string
  constant: no default model, no table keyed by models, no ``model_id == ...``;
* a parameter name of a built-in where it would steer: compared (``==``, ``in``), looked up
  (``x[...]``, ``.get(...)``, ``.pop(...)``, ``.setdefault(...)``), as a key of a dict literal, as
  a default argument or a ``case`` pattern; a name longer than one letter (``x_bc``, ``rho``,
  ``lc1``) in any string constant at all (one-letter names are also ordinary words: the ``g``
  of a gravity arrow's label, the unit ``m``).

Allowed, each for its reason: the functions that write a model (their parameters are theirs to
name, as a model file's are), the Greek alphabet of the LaTeX names and the contract's own field
names.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from lagrangelab.core.model.builtin import builtin_data, builtin_ids

PKG = Path(__file__).resolve().parents[1] / "server" / "lagrangelab"

IDS = frozenset(builtin_ids())
PARAMETERS = frozenset(p for mid in builtin_ids() for p in builtin_data(mid)["parameters"])

#: functions that write a model (file, function) → why they may name its parameters
MODEL_WRITERS = {
    ("core/model/builtin.py", "planar_arm"): "generates the n-link planar arm family",
    ("core/symbolic/newton_euler_cost.py", "planar_chain"): "generates the n-link chain as a tree model",
    ("core/model/urdf.py", "read_urdf"): "the importer names its model's gravity parameter g",
    ("core/model/urdf_planar.py", "import_planar"): "the planar-base importer names the merged body's parameters as the lecture does",
}
#: module-level tables (file, name) → why their strings may equal a parameter name
TABLES = {
    ("core/model/expressions.py", "_GREEK"): "the Greek alphabet of latex_name (rho, psi, ...)",
}
#: (file, string) → the contract's field that the string is
CONTRACT_FIELDS = {
    ("api/routes/evaluate.py", "g"): "the g(q) field of POST /api/evaluate (docs/contract.md)",
}
#: keyword arguments whose value is documentation (shown on the OpenAPI page), not behaviour
DOC_KEYWORDS = {"json_schema_extra", "examples", "example"}
#: methods whose first argument is a lookup key
LOOKUPS = {"get", "pop", "setdefault"}


def _constants(node: ast.AST | None) -> list[ast.Constant]:
    if node is None:
        return []
    return [n for n in ast.walk(node) if isinstance(n, ast.Constant) and isinstance(n.value, str)]


def _exempt(tree: ast.AST, rel: str) -> set[int]:
    """ids of the string constants that are documentation or inside a model writer."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):  # docstrings
            out.add(id(node.value))
        elif isinstance(node, ast.FormattedValue) and node.format_spec is not None:  # f"{x:g}"
            out |= {id(c) for c in _constants(node.format_spec)}
        elif isinstance(node, ast.keyword) and node.arg in DOC_KEYWORDS:
            out |= {id(c) for c in _constants(node.value)}
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and (rel, node.name) in MODEL_WRITERS:
            out |= {id(c) for c in _constants(node)}
        elif isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and (rel, t.id) in TABLES for t in node.targets):
            out |= {id(c) for c in _constants(node.value)}
    return out


def _steering(tree: ast.AST) -> set[int]:
    """ids of the string constants in a position that steers: compared, looked up, a dict key,
    a default argument, a case pattern."""
    out: list[ast.Constant] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Compare):
            for part in [node.left, *node.comparators]:
                out += _constants(part)
        elif isinstance(node, ast.Subscript):
            out += _constants(node.slice)
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in LOOKUPS
              and node.args):
            out += _constants(node.args[0])
        elif isinstance(node, ast.Dict):
            for key in node.keys:
                out += _constants(key)
        elif isinstance(node, ast.arguments):
            for default in [*node.defaults, *node.kw_defaults]:
                out += _constants(default)
        elif isinstance(node, ast.match_case):
            out += _constants(node.pattern)
    return {id(c) for c in out}


def violations(source: str, rel: str) -> list[str]:
    """Each forbidden name in ``source`` (the file ``rel`` of the package) as 'line: name (why)'."""
    tree = ast.parse(source)
    exempt, steering = _exempt(tree, rel), _steering(tree)
    found = []
    for c in _constants(tree):
        name = c.value
        if id(c) in exempt or (rel, name) in CONTRACT_FIELDS:
            continue
        if name in IDS:
            found.append(f"{rel}:{c.lineno}: {name!r} (a built-in id)")
        elif name in PARAMETERS and (id(c) in steering or len(name) > 1):
            found.append(f"{rel}:{c.lineno}: {name!r} (a built-in's parameter)")
    return found


def test_the_server_names_no_builtin_and_no_parameter() -> None:
    found = []
    for path in sorted(PKG.rglob("*.py")):
        found += violations(path.read_text(encoding="utf-8"), path.relative_to(PKG).as_posix())
    assert not found, "\n".join(found)


def test_the_allowances_still_exist() -> None:
    """Each allowance names a function or file that is there (a stale one would hide nothing)."""
    for rel, name in MODEL_WRITERS:
        tree = ast.parse((PKG / rel).read_text(encoding="utf-8"))
        assert any(isinstance(n, ast.FunctionDef) and n.name == name for n in ast.walk(tree)), (rel, name)
    for rel, name in TABLES:
        tree = ast.parse((PKG / rel).read_text(encoding="utf-8"))
        assert any(isinstance(n, ast.Assign) and any(isinstance(t, ast.Name) and t.id == name for t in n.targets)
                   for n in ast.walk(tree)), (rel, name)
    for rel, name in CONTRACT_FIELDS:
        assert name in {c.value for c in _constants(ast.parse((PKG / rel).read_text(encoding="utf-8")))}, (rel, name)


@pytest.mark.parametrize("source", [
    'if model_id in ("cart_pole", "mass_spring_damper"):\n    pass',
    'SKELETONS = {"pendulum": 1}',
    'def f(spec="mobile_robot"):\n    pass',
    'b = params.get("b", 0.25)',
    'x = p["x_bc"]',
    'name = "rho"',  # a parameter name longer than a letter, anywhere
    'match key:\n    case "g":\n        pass',
    'def f(p={"m": 1}):\n    pass',
])
def test_the_scan_finds_a_name_in_code(source: str) -> None:
    assert violations(source, "scene/example.py")


@pytest.mark.parametrize("source", [
    '"""The cart_pole and x_bc named in a docstring."""',
    'def f():\n    """For the mobile_robot."""',
    'label = "g"',  # one letter, not steering: a word
    'text = f"{value:g}"',
    'Field(json_schema_extra={"examples": [{"model": "pendulum", "params": {"m": 1.5}}]})',
    'def planar_arm(n):\n    return {"parameters": {"m1": 1.0, "g": 9.81}}',
    '_GREEK = {"alpha", "rho"}',  # the Greek alphabet of the LaTeX names
])
def test_the_scan_lets_documentation_and_words_pass(source: str) -> None:
    rel = "core/model/builtin.py" if "planar_arm" in source else "core/model/expressions.py" if "_GREEK" in source else "scene/example.py"
    assert violations(source, rel) == []
