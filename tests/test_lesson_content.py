"""Content checks for the course in ``lessons/``.

Every lesson listed in ``lessons/index.yaml`` must load, state its goals, carry at least one live
derivation and one exercise; every exercise's intended ``answer`` must be accepted by
``check_answer`` (and its negation rejected with feedback that names the sign), and every
``derive`` block must name a step that the model's derivation really has (and equations that the
step really shows). The lesson files are parsed here independently of the app's loader, so a
loader bug cannot hide a content bug; when the loader exists it is run on the files too.
"""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import yaml

from lagrangelab.app.service import ModelService
from lagrangelab.core.symbolic.check import check_answer
from shared import shared_service

LESSONS = Path(__file__).resolve().parents[1] / "lessons"
DIRECTIVES = {"derive", "exercise", "plot", "scene", "note"}
FENCE = re.compile(r"^```([A-Za-z_]+)[ \t]*\n(.*?)^```[ \t]*$", re.M | re.S)


def _index() -> list[str]:
    return yaml.safe_load((LESSONS / "index.yaml").read_text(encoding="utf-8"))["lessons"]


def _file_for(slug: str) -> Path:
    matches = [p for p in LESSONS.glob("*.md") if re.fullmatch(r"\d+-" + re.escape(slug) + r"\.md", p.name)]
    assert len(matches) == 1, f"exactly one lessons/NN-{slug}.md expected, found {matches}"
    return matches[0]


@cache
def _lesson(slug: str) -> tuple[dict, list[tuple[str, dict, int]]]:
    text = _file_for(slug).read_text(encoding="utf-8")
    assert text.startswith("---\n"), f"{slug}: no front matter"
    head, body = text[4:].split("\n---\n", 1)
    meta = yaml.safe_load(head)
    offset = head.count("\n") + 3
    blocks = []
    for m in FENCE.finditer(body):
        name = m.group(1)
        if name not in DIRECTIVES:
            continue
        line = offset + body[: m.start()].count("\n")
        blocks.append((name, yaml.safe_load(m.group(2)), line))
    return meta, blocks


@cache
def _steps(model: str) -> dict[str, list[str]]:
    return {s["id"]: [e["lhs"] for e in s["equations"]] for s in shared_service().derive_json(model)["steps"]}


SLUGS = _index()


def test_index_lists_every_lesson_file_once() -> None:
    files = sorted(p.name for p in LESSONS.glob("*.md"))
    assert len(SLUGS) == len(set(SLUGS)) >= 13
    assert len(files) == len(SLUGS), f"files {files} vs index {SLUGS}"
    numbers = [int(_file_for(s).name.split("-")[0]) for s in SLUGS]
    assert numbers == sorted(numbers), "file numbers must follow the index order"


@pytest.mark.parametrize("slug", SLUGS)
def test_front_matter(slug: str, service: ModelService) -> None:
    meta, _ = _lesson(slug)
    assert meta["slug"] == slug
    assert meta["title"] and meta["summary"]
    assert isinstance(meta["goals"], list) and len(meta["goals"]) >= 2
    known = {m["id"] for m in service.list_models()}
    assert meta.get("models") and set(meta["models"]) <= known, f"{slug}: unknown model in {meta.get('models')}"


@pytest.mark.parametrize("slug", SLUGS)
def test_has_live_derivation_and_exercise(slug: str) -> None:
    _, blocks = _lesson(slug)
    kinds = [b[0] for b in blocks]
    assert "derive" in kinds, f"{slug}: no derive block"
    assert "exercise" in kinds, f"{slug}: no exercise block"


@pytest.mark.parametrize("slug", SLUGS)
def test_derive_blocks_name_real_steps(slug: str) -> None:
    _, blocks = _lesson(slug)
    for name, body, line in blocks:
        if name != "derive":
            continue
        where = f"{slug}:{line}"
        assert set(body) <= {"model", "step", "equations", "reveal"}, f"{where}: unknown key"
        steps = _steps(body["model"])
        assert body["step"] in steps, f"{where}: step {body['step']!r} not in {list(steps)}"
        for lhs in body.get("equations", []):
            assert lhs in steps[body["step"]], f"{where}: {lhs!r} not shown by step {body['step']!r}"


def _exercises() -> list[tuple[str, dict, int]]:
    return [(slug, body, line) for slug in SLUGS for name, body, line in _lesson(slug)[1] if name == "exercise"]


EXERCISES = _exercises()


def test_exercise_ids_are_unique() -> None:
    ids = [body["id"] for _, body, _ in EXERCISES]
    assert len(ids) == len(set(ids)), ids


@pytest.mark.parametrize("slug,body,line", EXERCISES, ids=[b["id"] for _, b, _ in EXERCISES])
def test_exercise_answer_is_accepted(slug: str, body: dict, line: int, service: ModelService) -> None:
    assert {"model", "target", "prompt", "answer", "id"} <= set(body), f"{slug}:{line}: missing keys"
    d = service.derive(body["model"])
    result = check_answer(d, body["target"], str(body["answer"]))
    assert result.correct, f"{slug}:{line} {body['id']}: intended answer rejected: {result.feedback}"
    for name in body.get("symbols", []):
        assert re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name), name


@pytest.mark.parametrize("slug,body,line", EXERCISES, ids=[b["id"] for _, b, _ in EXERCISES])
def test_exercise_typical_mistakes_get_feedback(slug: str, body: dict, line: int, service: ModelService) -> None:
    d = service.derive(body["model"])
    flipped = check_answer(d, body["target"], f"-({body['answer']})")
    assert not flipped.correct and flipped.kind == "sign", flipped
    doubled = check_answer(d, body["target"], f"2*({body['answer']})")
    assert not doubled.correct and doubled.kind == "factor", doubled


@pytest.mark.parametrize("slug", SLUGS)
def test_blocks_are_well_formed(slug: str, service: ModelService) -> None:
    _, blocks = _lesson(slug)
    for name, body, line in blocks:
        where = f"{slug}:{line}"
        assert isinstance(body, dict), f"{where}: block body must be a YAML mapping"
        if name in {"plot", "scene", "derive", "exercise"}:
            service.load(body["model"])  # raises for an unknown model
        if name == "plot":
            assert body.get("kind", "simulate") in {"simulate", "energy", "evaluate", "phase", "inverse"}, where
            params = service.model_data(body["model"])["parameters"]
            assert set(body.get("params", [])) <= set(params), f"{where}: unknown slider parameter"
        if name == "note":
            assert body["title"] and body["text"], where


def test_app_loader_accepts_every_lesson() -> None:
    """The app's loader reads every file without a problem, and never serves an answer."""
    from lagrangelab.lessons.loader import load_lessons

    library = load_lessons(LESSONS)
    library.check_steps(lambda m: list(_steps(m)))
    problems = [f"{e.file}:{e.line}: {e.message}" for e in library.errors]
    assert not problems, "\n".join(problems)
    assert [les.slug for les in library.ordered()] == SLUGS
    for lesson in library.ordered():
        served = lesson.to_json()
        for block in served["blocks"]:
            assert "answer" not in block, f"{lesson.slug}: exercise {block['id']} would show its answer"
        assert "answer:" not in served["html"]


def _plots(kinds: set[str]) -> list[tuple[str, dict, int]]:
    return [(slug, body, line) for slug in SLUGS for name, body, line in _lesson(slug)[1]
            if name == "plot" and body.get("kind", "simulate") in kinds]


@pytest.mark.parametrize("slug,body,line", _plots({"phase"}), ids=lambda v: str(v) if isinstance(v, (str, int)) else "")
def test_phase_plots_simulate_and_show_what_their_text_says(slug: str, body: dict, line: int, service: ModelService) -> None:
    """A phase plot is one batch request; explicit Euler's orbits must open outward (energy
    grows along every curve), the other integrators' must close (energy kept)."""
    from lagrangelab.core.numeric.simulation import simulate

    num = service.numeric(body["model"])
    result = simulate(num, body["q0"], body.get("qdot0", [0.0] * num.n), t_final=body.get("t_final", 5),
                      dt=body.get("dt", 0.01), integrator=body.get("integrator", "rk4"), samples=400)
    assert result["q"].shape[0] == len(body["q0"]), f"{slug}:{line}: one curve per initial state"
    E = result["energy"]
    drift = np.abs(E[:, -1] - E[:, 0]) / np.max(np.abs(E[:, 0]))  # relative to the energy scale
    if body.get("integrator") == "euler":
        assert np.all(E[:, -1] > E[:, 0]), f"{slug}:{line}: explicit Euler should pump energy into every orbit"
    else:
        assert np.all(drift < 1e-3), f"{slug}:{line}: the orbits should close (energy kept)"


@pytest.mark.parametrize("slug,body,line", [p for p in _plots({"simulate"}) if "residual_1" in p[1].get("series", [])],
                         ids=lambda v: str(v) if isinstance(v, (str, int)) else "")
def test_drift_plots_show_what_their_text_says(slug: str, body: dict, line: int, service: ModelService) -> None:
    """A plot of a constraint's drift: large without Baumgarte's terms, small with them."""
    from lagrangelab.core.numeric.simulation import simulate

    num = service.numeric(body["model"])
    result = simulate(num, body["q0"], body["qdot0"], t_final=body["t_final"], dt=body["dt"],
                      integrator=body["integrator"], stabilization=body.get("stabilization", 0.0))
    drift = np.max(np.abs(result["constraint_residual"][:, 0]))
    if body.get("stabilization"):
        assert drift < 5e-3, f"{slug}:{line}: the stabilised run should stay on the constraint"
    else:
        assert drift > 5e-2, f"{slug}:{line}: the uncorrected run should drift visibly"


@pytest.mark.parametrize("slug,body,line", _plots({"inverse"}), ids=lambda v: str(v) if isinstance(v, (str, int)) else "")
def test_inverse_plots_show_what_their_text_says(slug: str, body: dict, line: int, service: ModelService) -> None:
    """Feed-forward sent to a robot equal to the model tracks; to the heaviest robot of the
    slider it misses, and the largest feedback gains of the sliders shrink the miss (the text
    says from tenths of a radian to hundredths: at least five times)."""
    from lagrangelab.core.numeric.simulation import inverse_dynamics

    model = service.numeric(body["model"])
    kw = {"t_final": body.get("t_final", 5), "dt": body.get("dt", 0.01), "round_trip": True,
          "integrator": body.get("integrator", "rk4")}
    exact = inverse_dynamics(model, body["trajectory"], **kw)["round_trip"]["max_error"]
    assert exact < 1e-4, f"{slug}:{line}: the robot equal to the model should follow the target"
    params = body.get("params", {})
    if body.get("vary") == "model":
        _steady_turn_claims(slug, line, body)
        return
    defaults = service.model_data(body["model"])["parameters"]
    # the slider's top end: its range, or the loader's default range, 3x the model's value
    worst = {name: params[name][1] if isinstance(params, dict) else 3.0 * defaults[name] for name in params}
    plant = service.numeric(body["model"], worst)
    open_loop = inverse_dynamics(model, body["trajectory"], plant=plant, **kw)["round_trip"]["max_error"]
    assert open_loop > 0.1, f"{slug}:{line}: the mismatched robot should miss the target visibly"
    if body.get("feedback"):
        gains = body["feedback"] if isinstance(body["feedback"], dict) else {"kp": [0, 100], "kd": [0, 20]}
        closed = inverse_dynamics(model, body["trajectory"], plant=plant,
                                  feedback=(gains["kp"][1], gains["kd"][1]), **kw)["round_trip"]["max_error"]
        assert closed < open_loop / 5 and closed < 0.1, f"{slug}:{line}: feedback should shrink the miss to hundredths"


def _steady_turn_claims(slug: str, line: int, body: dict) -> None:
    """The mobile robot's steady-turn plot: constant wrench, F_x = -m x_bc r^2,
    M_z = m x_bc u r, F_y = m (u r - y_bc r^2), at the ends of both sliders (u = 1, r = 0.5)."""
    from lagrangelab.core.numeric.simulation import inverse_dynamics

    service = shared_service()
    defaults = service.model_data(body["model"])["parameters"]
    m, u, r = defaults["m"], 1.0, 0.5
    for xb in body["params"]["x_bc"]:
        for yb in body["params"]["y_bc"]:
            num = service.numeric(body["model"], {"x_bc": xb, "y_bc": yb})
            out = inverse_dynamics(num, body["trajectory"], t_final=body["t_final"], dt=body["dt"], samples=9)
            expected = [-m * xb * r**2, m * (u * r - yb * r**2), m * xb * u * r]
            assert np.allclose(out["wrench"], [expected] * 9, atol=1e-9), f"{slug}:{line}: {out['wrench'][0]} != {expected}"
