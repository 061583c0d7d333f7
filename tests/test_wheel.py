"""A built wheel serves: the pages, the lessons and the static files are package data.

``pyproject.toml`` maps the repository's ``web/`` and ``lessons/`` into the package
(``lagrangelab._web``, ``lagrangelab._lessons``) and ``lagrangelab.app.resources`` finds them there
in an installed wheel, or in the checkout. The slow tests copy the sources out of the checkout,
build a wheel, install it into a fresh venv (its dependencies seen through a ``.pth`` line naming
this interpreter's site-packages) and run ``lagrangelab serve`` from there, in a folder outside the
checkout; and an editable install of the copy still serves the copy's own files.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import time
import tomllib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import pytest
import yaml
from setuptools import find_packages

from live_server import free_port

ROOT = Path(__file__).resolve().parents[1]
DATA_PACKAGES = {"lagrangelab._web": "web", "lagrangelab._lessons": "lessons"}
#: a hang guard for building, installing and starting (never a measurement)
GUARD_S = 600


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_the_package_list_is_every_package_in_server_and_the_two_data_folders() -> None:
    """The explicit list in pyproject.toml misses no package (a new one would be left out of the wheel)."""
    tool = _pyproject()["tool"]["setuptools"]
    assert sorted(tool["packages"]) == sorted(find_packages(str(ROOT / "server")) + list(DATA_PACKAGES))
    mapped = {k: v for k, v in tool["package-dir"].items() if k}
    assert mapped == DATA_PACKAGES and tool["package-dir"][""] == "server"
    for package in DATA_PACKAGES:
        assert tool["package-data"][package] == ["**/*"]


def test_in_a_checkout_the_files_are_the_repositorys() -> None:
    from lagrangelab.app import resources
    from lagrangelab.lessons.loader import DEFAULT_FOLDER, FIGURES_DIR

    assert resources.web_dir() == ROOT / "web" and resources.lessons_dir() == ROOT / "lessons"
    assert DEFAULT_FOLDER == ROOT / "lessons" and FIGURES_DIR == ROOT / "web" / "figures"


# ---- a wheel in a fresh venv -------------------------------------------------------------------


def _run(*cmd: str | Path, cwd: Path | None = None) -> str:
    out = subprocess.run([str(c) for c in cmd], cwd=cwd, env=_clean_env(), capture_output=True, text=True,
                         timeout=GUARD_S)
    assert out.returncode == 0, f"{cmd}: {out.stdout[-2000:]}\n{out.stderr[-4000:]}"
    return out.stdout


def _clean_env() -> dict[str, str]:
    """This environment without anything that would point the venv at the checkout."""
    return {k: v for k, v in os.environ.items()
            if k not in ("PYTHONPATH", "LAGRANGELAB_LESSONS", "VIRTUAL_ENV") and not k.startswith("PYTEST")}


def _copy_sources(dest: Path) -> Path:
    """What a source distribution holds: pyproject.toml, README.md, server/, web/, lessons/."""
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "build")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, dest / name)
    for name in ("server", "web", "lessons"):
        shutil.copytree(ROOT / name, dest / name, ignore=ignore)
    return dest


def _venv(path: Path) -> Path:
    """A fresh venv that sees this interpreter's installed dependencies (not its lagrangelab:
    an editable install's own .pth is not read from a folder named in another .pth)."""
    _run(sys.executable, "-m", "venv", "--without-pip", path)
    python = path / "bin" / "python"
    site = Path(_run(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])").strip())
    ours = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (site / "_test_dependencies.pth").write_text("\n".join(sorted(ours)) + "\n")
    return python


def _pip(python: Path, *args: str | Path) -> str:
    return _run(sys.executable, "-m", "pip", "--python", python, *args)


@contextmanager
def _serving(venv_python: Path, cwd: Path) -> Iterator[str]:
    """``lagrangelab serve`` of that venv, in ``cwd``, on a free port; yields its base URL."""
    port = free_port()
    cmd = [venv_python.parent / "lagrangelab", "serve", "--host", "127.0.0.1", "--port", str(port),
           "--workers", "0", "--no-warm-builtins", "--no-jit-background", "--jit-cache-dir", "off",
           "--data-dir", cwd / "data", "--log-level", "warning"]
    log = (cwd / "serve.log").open("w")
    proc = subprocess.Popen([str(c) for c in cmd], cwd=cwd, env=_clean_env(), stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(GUARD_S * 10):
            assert proc.poll() is None, "lagrangelab serve exited:\n" + (cwd / "serve.log").read_text()[-4000:]
            try:
                if httpx.get(url + "/api/health", timeout=5).status_code == 200:
                    break
            except httpx.TransportError:
                time.sleep(0.1)
        else:
            raise AssertionError("lagrangelab serve never answered /api/health")
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(30)
        log.close()


def _first_lesson_slug() -> str:
    return yaml.safe_load((ROOT / "lessons" / "index.yaml").read_text())["lessons"][1]


def _assert_serves(url: str) -> None:
    """The course, a lesson page, the lesson's JSON, a static script and a derivation: 200, with content."""
    slug = _first_lesson_slug()
    with httpx.Client(base_url=url, timeout=120) as c:
        course = c.get("/")
        assert course.status_code == 200 and f'href="/lessons/{slug}"' in course.text, course.text[:500]
        page = c.get(f"/lessons/{slug}")
        assert page.status_code == 200 and "<h1" in page.text
        # the page's one module, made by the installed app from the modules the wheel holds
        bundled = c.get(re.search(r'<script type="module" src="([^"]+/js/lesson\.bundle-[0-9a-f]{12}\.js)"', page.text)[1])
        assert bundled.status_code == 200 and "// ---- lesson.js" in bundled.text and "// ---- blocks.js" in bundled.text
        lesson = c.get(f"/api/lessons/{slug}")
        assert lesson.status_code == 200 and lesson.json()["slug"] == slug and lesson.json()["title"]
        script = c.get("/static/js/lesson.js")
        assert script.status_code == 200 and script.content == (ROOT / "web" / "js" / "lesson.js").read_bytes()
        derived = c.post("/api/derive", json={"model": "pendulum"})
        assert derived.status_code == 200 and derived.json()["coordinates"] == ["theta"]


@pytest.mark.slow
def test_an_installed_wheel_serves_pages_lessons_static_files_and_derivations(tmp_path: Path) -> None:
    (tmp_path / "src").mkdir()
    src = _copy_sources(tmp_path / "src")
    _pip(Path(sys.executable), "wheel", src, "--no-deps", "--no-build-isolation", "-w", tmp_path / "dist")
    (wheel,) = (tmp_path / "dist").glob("lagrangelab-*.whl")
    shutil.rmtree(src)  # nothing of the sources is left to serve from
    python = _venv(tmp_path / "venv")
    _pip(python, "install", "--no-deps", wheel)
    where = _run(python, "-c", "import lagrangelab.app.resources as r; print(r.__file__, r.web_dir(), r.lessons_dir())",
                 cwd=tmp_path).split()
    installed = tmp_path / "venv" / "lib"
    assert all(Path(p).is_relative_to(installed) for p in where), where
    assert where[1].endswith("lagrangelab/_web") and where[2].endswith("lagrangelab/_lessons")
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    with _serving(python, run_dir) as url:
        _assert_serves(url)


@pytest.mark.slow
def test_an_editable_install_serves_the_checkouts_own_files(tmp_path: Path) -> None:
    """``pip install -e .`` (the Makefile's) finds web/ and lessons/ in the source tree, not in a copy."""
    (tmp_path / "src").mkdir()
    src = _copy_sources(tmp_path / "src")
    python = _venv(tmp_path / "venv")
    _pip(python, "install", "--no-deps", "--no-build-isolation", "-e", src)
    where = _run(python, "-c", "import lagrangelab.app.resources as r; print(r.web_dir(), r.lessons_dir())",
                 cwd=tmp_path).split()
    assert where == [str(src / "web"), str(src / "lessons")]
    marker = "a file added to the source tree is served at once"
    (src / "web" / "js" / "added.js").write_text(f"// {marker}\n")
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    with _serving(python, run_dir) as url:
        _assert_serves(url)
        assert marker in httpx.get(url + "/static/js/added.js", timeout=30).text
