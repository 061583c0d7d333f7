"""No module of the package imports itself round a loop, counting imports inside functions.

An import moved into a function body hides a cycle from Python but not from the design: the two
modules still need each other. Every ``import`` of the package is read with ``ast`` (at module
level or anywhere inside), ``from a.b import c`` counting as an import of ``a.b.c`` when that is
a module; a cycle fails with its modules in order.
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "server" / "lagrangelab"


def _modules() -> dict[str, Path]:
    out = {}
    for path in PKG.rglob("*.py"):
        name = "lagrangelab." + ".".join(path.relative_to(PKG).with_suffix("").parts)
        out[name.removesuffix(".__init__")] = path
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports anywhere in its source."""
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                for alias in node.names:
                    sub = f"{node.module}.{alias.name}"
                    targets.add(sub if sub in mods else node.module)
            elif isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
        graph[name] = {t for t in targets if t in mods and t != name}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str]:
    """One import cycle of ``graph`` as its modules in order (the first again at the end), or []."""
    state: dict[str, int] = {}  # 1: on the current path, 2: finished
    for root in sorted(graph):
        if root in state:
            continue
        path, stack = [root], [iter(sorted(graph[root]))]
        state[root] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            elif nxt not in state:
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(sorted(graph.get(nxt, ()))))
    return []


def test_the_package_has_no_import_cycle() -> None:
    graph = import_graph()
    assert len(graph) > 40 and "lagrangelab.core.symbolic.records" in graph
    cycle = find_cycle(graph)
    assert cycle == [], " -> ".join(cycle)


def test_function_level_imports_are_counted() -> None:
    """The derivation's records and extensions import nothing that imports them back."""
    graph = import_graph()
    assert "lagrangelab.core.symbolic.records" in graph["lagrangelab.core.symbolic.steps_work"]
    assert "lagrangelab.core.symbolic.derivation" not in graph["lagrangelab.core.symbolic.speeds"]
    assert "lagrangelab.core.output.serialize" not in graph["lagrangelab.core.output.speeds"]


def test_the_cycle_check_can_fail() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) == []
    source = "def f():\n    from lagrangelab.core.symbolic.derivation import Step\n"
    imported = [n.module for n in ast.walk(ast.parse(source)) if isinstance(n, ast.ImportFrom)]
    assert imported == ["lagrangelab.core.symbolic.derivation"]
