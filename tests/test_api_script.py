"""``examples/api_script.py`` (the REST tour for script users) runs against a live server."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from lagrangelab.api.app import create_app
from live_server import serve

SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "api_script.py"


@pytest.fixture(scope="module")
def url():
    with serve(create_app()) as port:
        yield f"http://127.0.0.1:{port}"


def test_the_api_script_runs_and_its_figures_are_right(url: str, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    spec = importlib.util.spec_from_file_location("api_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = module.main(["--url", url, "--csv", str(tmp_path / "sim.csv")])
    assert "cos(q2)" in out["M11"]
    assert out["check_kind"] == "sign"
    assert out["tau_error"] < 1e-9
    assert out["batch_shape"] == [6, 201, 2] and out["energy_drift"] < 1e-6
    assert out["round_trip_error"] < 1e-6
    assert out["heavy_open"] > 0.05 and out["heavy_pd"] < out["heavy_open"] / 5
    assert out["refused"] == "bad_shape"
    assert out["drift_loose"] > 10 * out["drift_tight"]
    assert out["csv_header"].startswith("t,q1,q2,q1_dot,q2_dot,energy")
    assert (tmp_path / "sim.csv").read_text().count("\n") == 102
    assert "refused, as it should be" in capsys.readouterr().out
