"""The symbolic core imports sympy, numpy, scipy and numba only (numba lazily, for the compiled
batch loops): never the web layer or the 3D scene.

Every module of ``lagrangelab.core`` is imported in a fresh interpreter in which
``fastapi``, ``starlette``, ``uvicorn``, ``viser`` (and ``pydantic``, ``httpx``) cannot be imported.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BLOCKED = ("fastapi", "starlette", "uvicorn", "viser", "pydantic", "httpx", "websockets")

SCRIPT = textwrap.dedent(
    """
    import importlib, pkgutil, sys
    blocked = {blocked!r}
    for name in blocked:
        sys.modules[name] = None  # "import fastapi" now raises ImportError
    import lagrangelab.core as core
    names = sorted(m.name for m in pkgutil.walk_packages(core.__path__, core.__name__ + "."))
    for name in names:
        importlib.import_module(name)
    from lagrangelab.core import derive_equations, load_builtin
    d = derive_equations(load_builtin("pendulum"))
    assert len(d.steps) == 18, len(d.steps)
    leaked = sorted(m for m in sys.modules if m.split(".")[0] in blocked and sys.modules[m] is not None)
    assert not leaked, leaked
    print("imported", len(names), "modules:", " ".join(names))
    """
)


def test_core_imports_without_web_or_scene() -> None:
    r = subprocess.run([sys.executable, "-c", SCRIPT.format(blocked=BLOCKED)], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert "lagrangelab.core.symbolic.derivation" in r.stdout and "lagrangelab.core.numeric.compiled" in r.stdout


def test_blocking_works() -> None:
    """The same block makes the web layer fail to import, so the test above can fail."""
    code = f"import sys\nfor n in {BLOCKED!r}: sys.modules[n] = None\nimport lagrangelab.api.app\n"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode != 0 and "halted; None in sys.modules" in r.stderr


def test_the_class_layer_imports_without_web() -> None:
    """``lagrangelab.classes`` (and the CLI's class commands on it) need no web framework."""
    code = textwrap.dedent(f"""
        import importlib, pkgutil, sys, tempfile
        for n in {BLOCKED!r}: sys.modules[n] = None
        import lagrangelab.classes as classes
        names = sorted(m.name for m in pkgutil.walk_packages(classes.__path__, classes.__name__ + "."))
        for name in names:
            importlib.import_module(name)
        from lagrangelab.cli import main
        assert main(["db", "upgrade", "--data-dir", tempfile.mkdtemp()]) == 0
        print(" ".join(names))
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert "lagrangelab.classes.service" in r.stdout and "lagrangelab.classes.sessions" in r.stdout


CLASS_COMMAND = textwrap.dedent(
    """
    import sys, tempfile
    from lagrangelab.cli import main
    with tempfile.TemporaryDirectory() as d:
        code = main(["class", "list", "--data-dir", d, "--instructor", "nobody@school.edu"])
    engine = sorted(m for m in sys.modules if m.split(".")[0] in ("sympy", "numpy", "scipy", "numba"))
    assert not engine, engine[:5]
    print("exit", code)
    """
)


def test_class_database_commands_do_not_import_the_engine() -> None:
    """An instructor's class command reads the settings and the database only: the settings take
    their limits from ``core.model.limits`` and the numba folder from ``core.numeric.cache_dir``,
    and ``lagrangelab.core`` imports its names on first use (sympy and scipy cost 0.4-0.6 s a
    command)."""
    r = subprocess.run([sys.executable, "-c", CLASS_COMMAND], capture_output=True, text=True, timeout=120, cwd=ROOT,
                       env={**os.environ, "PYTHONPATH": str(ROOT / "server")})
    assert r.returncode == 0, r.stderr
    assert "exit 1" in r.stdout, r.stdout  # no such instructor: refused, after opening the database
