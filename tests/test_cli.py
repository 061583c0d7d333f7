"""The ``lagrangelab derive`` command, run as a subprocess of the installed entry point."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import sympy as sp

from mechanics_reference import STEP_IDS, R, assert_identically_zero, spong_two_link

ROOT = Path(__file__).resolve().parents[1]
EXE = ROOT / ".venv" / "bin" / "lagrangelab"

pytestmark = pytest.mark.skipif(not EXE.exists(), reason="the lagrangelab entry point is not installed in .venv")


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(EXE), *args], capture_output=True, text=True, timeout=120, cwd=ROOT)


@pytest.fixture(scope="module")
def two_link_json() -> dict:
    r = run("derive", "two_link_arm", "--json")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_derive_prints_every_step() -> None:
    r = run("derive", "two_link_arm")
    assert r.returncode == 0, r.stderr
    out = r.stdout
    positions = [out.index(f"[{sid}]") for sid in STEP_IDS]
    assert positions == sorted(positions), "steps are not printed in the contract's order"
    assert "M = " in out and "cos(q2)" in out
    assert "Traceback" not in r.stderr


def test_derive_latex() -> None:
    r = run("derive", "pendulum", "--latex")
    assert r.returncode == 0, r.stderr
    assert r"\ddot{\theta}" in r.stdout and r"\sin{\left(\theta \right)}" in r.stdout


def test_derive_json_is_the_derivation(two_link_json: dict) -> None:
    body = two_link_json
    assert body["coordinates"] == ["q1", "q2"]
    assert [s["id"] for s in body["steps"]] == STEP_IDS
    syms = {n: R(n) for n in body["coordinates"] + body["velocities"] + body["accelerations"] + list(body["parameters"])}
    M = sp.Matrix([[sp.parse_expr(e, local_dict=syms) for e in row] for row in body["mass_matrix"]["sympy"]])
    s = spong_two_link()
    for i in range(2):
        for j in range(2):
            assert_identically_zero(M[i, j] - s["M"][i, j], f"M{i + 1}{j + 1}")


def test_derive_model_file(tmp_path: Path) -> None:
    model = {"name": "spring_mass", "coordinates": ["x"], "parameters": {"m": 2.0, "k": 3.0},
             "bodies": [{"name": "mass", "mass": "m", "com": ["x", "0", "0"]}], "potential": "k*x**2/2", "inputs": ["F"]}
    path = tmp_path / "spring_mass.json"
    path.write_text(json.dumps(model))
    r = run("derive", str(path), "--json")
    assert r.returncode == 0, r.stderr
    eq = json.loads(r.stdout)["equations"][0]["sympy"]
    x, xdd, m, k = R("x"), R("x_ddot"), R("m"), R("k")
    assert_identically_zero(sp.parse_expr(eq, local_dict={"x": x, "x_ddot": xdd, "m": m, "k": k}) - (m * xdd + k * x))


@pytest.mark.parametrize("flag", [[], ["--json"]])
def test_unknown_model_fails_clearly(flag: list[str]) -> None:
    r = run("derive", "no_such_model", *flag)
    assert r.returncode != 0
    assert "no_such_model" in r.stderr and "unknown_model" in r.stderr
    assert "Traceback" not in r.stderr
    assert r.stdout == ""


def test_bad_model_file_names_the_entry(tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"coordinates": ["x"], "parameters": {"m": 1.0},
                                "bodies": [{"mass": "m", "com": ["x*", "0", "0"]}]}))
    r = run("derive", str(path))
    assert r.returncode != 0
    assert "parse_error" in r.stderr and "model.bodies[0].com[0]" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("content", [None, "{not json"])
def test_unreadable_model_file_fails_clearly(tmp_path: Path, content: str | None) -> None:
    path = tmp_path / "model.json"
    if content is not None:
        path.write_text(content)
    r = run("derive", str(path))
    assert r.returncode != 0
    assert "Traceback" not in r.stderr and str(path.name) in r.stderr


def test_module_runs_without_the_entry_point() -> None:
    r = subprocess.run([sys.executable, "-m", "lagrangelab.cli", "derive", "mass_spring_damper"],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert "[euler_lagrange]" in r.stdout
