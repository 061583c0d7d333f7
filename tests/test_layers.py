"""The tree tells the story: each layer imports only the layers below it.

    core.model  <-  core.symbolic  <-  core.numeric, core.output  <-  app  <-  lessons, scene  <-  classes  <-  api, cli

(``core.errors`` and ``core.lru``, which import nothing of the package, are below them all.
``classes`` reads the lessons' exercises and checks answers with the app's service; it never
imports ``api`` or ``scene``.)

Every ``import`` of the package (at module level or inside a function) is read from the source
with ``ast``; an import that goes the wrong way fails with the file and line.
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "server" / "lagrangelab"

#: layer -> the layers it may import (itself included)
ALLOWED = {
    "core.errors": {"core.errors"},
    "core.lru": {"core.lru"},
    "core.model": {"core.errors", "core.lru", "core.model"},
    "core.symbolic": {"core.errors", "core.lru", "core.model", "core.symbolic"},
    "core.numeric": {"core.errors", "core.lru", "core.model", "core.symbolic", "core.numeric"},
    "core.output": {"core.errors", "core.lru", "core.model", "core.symbolic", "core.output"},
    "core": {"core.errors", "core.model", "core.symbolic", "core"},
    "app": {"core", "app"},
    "lessons": {"core", "app", "lessons"},
    "scene": {"core", "app", "scene"},
    "classes": {"core", "app", "lessons", "classes"},
}


def _layer(module: str) -> str:
    parts = module.split(".")[1:]  # without "lagrangelab"
    if not parts:
        return ""
    if parts[0] == "core" and len(parts) > 1:
        return "core." + parts[1]
    return parts[0]


def _allowed(layer: str, target: str) -> bool:
    rules = ALLOWED.get(layer)
    if rules is None or not target:
        return True  # api, cli, the package root
    return any(target == r or target.startswith(r + ".") or (r == "core" and target.startswith("core")) for r in rules)


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 and node.module.startswith("lagrangelab"):
            out.append((node.lineno, node.module))
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.startswith("lagrangelab")]
    return out


def test_layers_import_downwards_only() -> None:
    wrong = []
    files = sorted(PKG.rglob("*.py"))
    assert len(files) > 40
    for path in files:
        module = "lagrangelab." + ".".join(path.relative_to(PKG).with_suffix("").parts).removesuffix(".__init__")
        layer = _layer(module)
        for line, target in _imports(path):
            if not _allowed(layer, _layer(target)):
                wrong.append(f"{path.relative_to(PKG)}:{line}: {layer} imports {target}")
    assert not wrong, "\n".join(wrong)


def test_relative_imports_are_not_used() -> None:
    """Absolute imports only, so that a module's layer reads from each import line."""
    relative = [f"{p.relative_to(PKG)}:{n.lineno}" for p in sorted(PKG.rglob("*.py"))
                for n in ast.walk(ast.parse(p.read_text())) if isinstance(n, ast.ImportFrom) and n.level]
    assert relative == [], relative


def test_the_check_can_fail() -> None:
    assert not _allowed("core.symbolic", "core.numeric") and not _allowed("core.model", "app")
    assert not _allowed("app", "api") and _allowed("app", "core.numeric")
    assert not _allowed("classes", "api") and not _allowed("classes", "scene") and not _allowed("app", "classes")
