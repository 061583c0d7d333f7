"""The shape of the code: no Python file of the server over 600 lines, no function over 100.

A file that grows past the limit is split by concept (as ``lessons/loader.py`` and
``core/model/model.py`` were); a function that grows past it is split into the steps it takes.
"""

from __future__ import annotations

import ast
from pathlib import Path

SERVER = Path(__file__).resolve().parents[1] / "server"
MAX_FILE_LINES = 600
MAX_FUNCTION_LINES = 100


def _sources() -> list[Path]:
    files = sorted(SERVER.rglob("*.py"))
    assert files, f"no Python files under {SERVER}"
    return files


def _name(path: Path) -> str:
    return str(path.relative_to(SERVER)) if path.is_relative_to(SERVER) else path.name


def long_files(files: list[Path], limit: int = MAX_FILE_LINES) -> list[str]:
    """``path: lines`` for each file of more than ``limit`` lines."""
    out = []
    for path in files:
        lines = len(path.read_text(encoding="utf-8").splitlines())
        if lines > limit:
            out.append(f"{_name(path)}: {lines} lines")
    return out


def long_functions(files: list[Path], limit: int = MAX_FUNCTION_LINES) -> list[str]:
    """``path:line name: lines`` for each function (or method, nested or not) over ``limit`` lines."""
    out = []
    for path in files:
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = (node.end_lineno or node.lineno) - node.lineno + 1
                if length > limit:
                    out.append(f"{_name(path)}:{node.lineno} {node.name}: {length} lines")
    return out


def test_no_server_file_is_over_600_lines() -> None:
    assert long_files(_sources()) == []


def test_no_server_function_is_over_100_lines() -> None:
    assert long_functions(_sources()) == []


def test_the_scans_find_what_is_too_long(tmp_path: Path) -> None:
    """The scans themselves: a long file and a long (nested) function are reported, short ones not."""
    body = "\n".join(f"    x{i} = {i}" for i in range(101))
    long_one = tmp_path / "long.py"
    long_one.write_text(f"class A:\n    def f(self):\n    {body.replace(chr(10), chr(10) + '    ')}\n", encoding="utf-8")
    short = tmp_path / "short.py"
    short.write_text("def g():\n    return 1\n", encoding="utf-8")
    assert long_functions([long_one, short]) == ["long.py:2 f: 102 lines"]
    assert len(long_files([long_one, short], limit=100)) == 1
    assert long_files([long_one, short]) == []
