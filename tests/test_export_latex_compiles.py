"""The LaTeX download of a derivation compiles (when a TeX installation is present).

CI machines have no TeX, so the test is skipped there; on a machine with ``pdflatex``
(Debian: texlive-latex-base, texlive-latex-recommended) it builds the document of every
built-in model and fails on any LaTeX error.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from shared import builtin_params

pytestmark = pytest.mark.skipif(shutil.which("pdflatex") is None, reason="pdflatex is not installed")


@pytest.mark.parametrize("model_id", builtin_params())  # the 6-DOF arm marked slow (shared.SLOW_BUILTINS)
def test_latex_export_compiles(client: TestClient, model_id: str, tmp_path: Path) -> None:
    r = client.post("/api/export/latex", json={"model": model_id})
    assert r.status_code == 200
    tex = tmp_path / f"{model_id}.tex"
    tex.write_text(r.text, encoding="utf-8")
    run = subprocess.run(
        ["pdflatex", "-interaction=nonstopmode", "-halt-on-error", tex.name],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )
    assert run.returncode == 0, run.stdout[-2000:]
    assert (tmp_path / f"{model_id}.pdf").stat().st_size > 10_000
