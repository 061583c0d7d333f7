"""Content checks for the course in ``lessons/``.

Every lesson listed in ``lessons/index.yaml`` must load, state its goals, carry at least one live
derivation and one exercise; every exercise's intended ``answer`` must be accepted by
``check_answer`` (and its negation rejected with feedback that names the sign), and every
``derive`` block must name a step that the model's derivation really has (and equations that the
step really shows). The lesson files are parsed here independently of the app's loader, so a
loader bug cannot hide a content bug; when the loader exists it is run on the files too.
"""

from __future__ import annotations

import json
import re
from functools import cache

import numpy as np
import pytest
import sympy as sp
import yaml

from lagrangelab.app.service import ModelService
from lagrangelab.core.numeric.simulation import simulate, speed_state
from lagrangelab.core.symbolic.check import check_answer
from lesson_text import FENCE, LESSONS, lesson_path, says
from shared import shared_service

DIRECTIVES = {"derive", "exercise", "plot", "scene", "note", "concept", "figure"}


def _index() -> list[str]:
    return yaml.safe_load((LESSONS / "index.yaml").read_text(encoding="utf-8"))["lessons"]


_file_for = lesson_path  # exactly one lessons/NN-<slug>.md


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


def _model_file(name: str) -> dict:
    """A model the lessons keep beside them (lessons/models/), named by a block's ``model_file``."""
    return json.loads((LESSONS / "models" / name).read_text(encoding="utf-8"))


def _spec(body: dict):
    """What a derive or exercise block derives: a built-in id, or the data of its model file."""
    return _model_file(body["model_file"]) if "model_file" in body else body["model"]


@cache
def _steps_of(key: str) -> dict[str, list[str]]:
    spec = _model_file(key[5:]) if key.startswith("file:") else key
    return {s["id"]: [e["lhs"] for e in s["equations"]] for s in shared_service().derive_json(spec)["steps"]}


def _steps(model) -> dict[str, list[str]]:
    """The steps of a model (a built-in id, a ``file:<name>`` key or a model file's data) and what each shows."""
    if isinstance(model, dict):
        model = next(f"file:{p.name}" for p in (LESSONS / "models").glob("*.json") if _model_file(p.name) == model)
    return _steps_of(model)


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
    meta, blocks = _lesson(slug)
    kinds = [b[0] for b in blocks]
    assert "derive" in kinds, f"{slug}: no derive block"
    if meta.get("kind", "lesson") == "lesson":  # a reference page (the notation) has no exercises
        assert "exercise" in kinds, f"{slug}: no exercise block"


@pytest.mark.parametrize("slug", SLUGS[1:])
def test_prerequisites_at_the_top_and_further_reading_at_the_end(slug: str) -> None:
    meta, _ = _lesson(slug)
    prerequisites = meta.get("prerequisites") or []
    assert prerequisites, f"{slug}: no prerequisites"
    for item in prerequisites:  # a link to a lesson names an earlier one
        for target in re.findall(r"\]\(([a-z0-9-]+)\)", item):
            assert target in SLUGS[: SLUGS.index(slug)], f"{slug}: prerequisite link to {target!r}"
    text = _text(slug)
    assert "\n## Further reading\n" in text, f"{slug}: no further reading"
    reading = text.split("\n## Further reading\n", 1)[1]
    assert reading.count("\n- ") >= 2 and "\n## " not in reading, f"{slug}: the reading list must come last, 2+ items"


def test_the_misconception_notes_are_there() -> None:
    notes = [body["title"] for slug in SLUGS for name, body, _ in _lesson(slug)[1] if name == "note"]
    for title in ("Misconception — L = K − V is not an energy that drives the motion",
                  "Misconception — C q̇ is not friction", "Misconception — a virtual displacement is an actual one"):
        assert title in notes, title


def test_the_notation_page_comes_first_and_is_a_reference() -> None:
    meta, blocks = _lesson(SLUGS[0])
    assert SLUGS[0] == "notation" and meta["kind"] == "reference"
    assert [les for les in SLUGS[1:] if _lesson(les)[0].get("kind", "lesson") != "lesson"] == []
    figures = {body["src"] for name, body, _ in blocks if name == "figure"}
    assert {"two-link-arm.svg", "pendulum.svg", "cart-pole.svg", "mobile-robot.svg", "differential-drive.svg"} <= figures


def test_figures_exist_and_are_described() -> None:
    """Every figure a lesson shows is an SVG of web/figures/ with a title, a description and alt text."""
    from lagrangelab.lessons.loader import FIGURES_DIR

    used = set()
    for slug in SLUGS:
        for name, body, line in _lesson(slug)[1]:
            if name == "figure":
                assert len(body["alt"]) > 40, f"{slug}:{line}: the alt text should say what the figure shows"
                used.add(body["src"])
    for path in FIGURES_DIR.glob("*.svg"):
        text = path.read_text(encoding="utf-8")
        assert "<title" in text and "<desc" in text and 'role="img"' in text, path.name
        assert "http" not in text.replace('xmlns="http://www.w3.org/2000/svg"', ""), f"{path.name}: no external references"
        assert "<script" not in text
    assert used == {p.name for p in FIGURES_DIR.glob("*.svg")}, "a figure that no lesson shows, or one missing"


@pytest.mark.parametrize("slug", SLUGS)
def test_derive_blocks_name_real_steps(slug: str) -> None:
    _, blocks = _lesson(slug)
    for name, body, line in blocks:
        if name != "derive":
            continue
        where = f"{slug}:{line}"
        assert set(body) <= {"model", "model_file", "step", "equations", "reveal", "gate"}, f"{where}: unknown key"
        steps = _steps(_spec(body))
        assert body["step"] in steps, f"{where}: step {body['step']!r} not in {list(steps)}"
        for lhs in body.get("equations", []):
            assert lhs in steps[body["step"]], f"{where}: {lhs!r} not shown by step {body['step']!r}"


def _exercises() -> list[tuple[str, dict, int]]:
    return [(slug, body, line) for slug in SLUGS for name, body, line in _lesson(slug)[1] if name == "exercise"]


EXERCISES = _exercises()


def _concepts() -> list[tuple[str, dict, int]]:
    return [(slug, body, line) for slug in SLUGS for name, body, line in _lesson(slug)[1] if name == "concept"]


CONCEPTS = _concepts()


def test_exercise_and_concept_ids_are_unique_across_the_course() -> None:
    ids = [body["id"] for _, body, _ in EXERCISES + CONCEPTS]
    assert len(ids) == len(set(ids)), sorted(i for i in ids if ids.count(i) > 1)


@pytest.mark.parametrize("slug", SLUGS)
def test_every_lesson_has_two_concept_checks(slug: str) -> None:
    assert sum(1 for s, _, _ in CONCEPTS if s == slug) >= 2, f"{slug}: fewer than two concept checks"


def _defaults(body: dict, d) -> dict[str, float] | None:
    """The numbers an exercise with a ``variant`` is answered for without a class (its ``answer``
    is written for them): a parameter's default, a coordinate's mid-range (as the loader serves)."""
    params = {str(k): v for k, v in d.model.parameters.items()}
    out = {k: params[k] if k in params else float(f"{(lo + hi) / 2:.2g}") for k, (lo, hi) in (body.get("variant") or {}).items()}
    return out or None


@pytest.mark.parametrize("slug,body,line", EXERCISES, ids=[b["id"] for _, b, _ in EXERCISES])
def test_exercise_answer_is_accepted(slug: str, body: dict, line: int, service: ModelService) -> None:
    assert {"target", "prompt", "answer", "id"} <= set(body) and ({"model", "model_file"} & set(body)), f"{slug}:{line}: missing keys"
    d = service.derive(_spec(body))
    result = check_answer(d, body["target"], str(body["answer"]), _defaults(body, d))
    assert result.correct, f"{slug}:{line} {body['id']}: intended answer rejected: {result.feedback}"
    for name in body.get("symbols", []):
        assert re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name), name


@pytest.mark.parametrize("slug,body,line", EXERCISES, ids=[b["id"] for _, b, _ in EXERCISES])
def test_exercise_has_a_worked_solution(slug: str, body: dict, line: int) -> None:
    """A few lines of derivation, with math, revealed after the third wrong try."""
    solution = body.get("solution")
    assert isinstance(solution, str), f"{slug}:{line} {body['id']}: no 'solution'"
    assert solution.count("\n") >= 2 and "$" in solution, f"{slug}:{line}: the solution is not a worked derivation"


@pytest.mark.parametrize("slug,body,line", EXERCISES, ids=[b["id"] for _, b, _ in EXERCISES])
def test_exercise_typical_mistakes_get_feedback(slug: str, body: dict, line: int, service: ModelService) -> None:
    d = service.derive(_spec(body))
    flipped = check_answer(d, body["target"], f"-({body['answer']})", _defaults(body, d))
    assert not flipped.correct and flipped.kind == "sign", flipped
    doubled = check_answer(d, body["target"], f"2*({body['answer']})", _defaults(body, d))
    assert not doubled.correct and doubled.kind == "factor", doubled


@pytest.mark.parametrize("slug", SLUGS)
def test_blocks_are_well_formed(slug: str, service: ModelService) -> None:
    _, blocks = _lesson(slug)
    for name, body, line in blocks:
        where = f"{slug}:{line}"
        assert isinstance(body, dict), f"{where}: block body must be a YAML mapping"
        if name in {"plot", "scene", "derive", "exercise"}:
            service.load(_spec(body))  # raises for an unknown model
        if name == "plot":
            assert body.get("kind", "simulate") in {"simulate", "energy", "evaluate", "phase", "inverse", "control"}, where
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
            assert not {"answer", "solution", "choices", "explain_true", "explain_false"} & set(block), \
                f"{lesson.slug}: block {block['id']} would show what the student must find"
        assert "answer:" not in served["html"]
        blob = "\n".join(_strings(served))
        for secret in lesson.secrets.values():  # no explanation and no worked solution is in the page
            for html in secret.get("explanations_html", []) + [secret.get("solution_html", "")]:
                assert not html or html not in blob, f"{lesson.slug}: a hidden text is served"


def _strings(value: object) -> list[str]:
    """Every string inside a JSON-like value (raw, not repr'd)."""
    if isinstance(value, str):
        return [value]
    if isinstance(value, dict):
        return [s for v in value.values() for s in _strings(v)]
    if isinstance(value, list):
        return [s for v in value for s in _strings(v)]
    return []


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


# ---- claims of the text, computed by the engine -------------------------------------------------
#
# Each test below holds one sentence of a lesson: a sign, a turn, a zero or a limit the text
# states is computed here from the engine (the derivation, simulate, inverse dynamics), using the
# lesson's own plot blocks where the text describes a plot, so that the text, the plot's defaults
# and the numbers cannot drift apart.


def _block(slug: str, directive: str, **match: object) -> dict:
    """The one ``directive`` block of lesson ``slug`` whose keys equal ``match``."""
    found = [body for name, body, _ in _lesson(slug)[1]
             if name == directive and all(body.get(k) == v for k, v in match.items())]
    assert len(found) == 1, f"{slug}: expected one {directive} block with {match}, found {len(found)}"
    return found[0]


def _text(slug: str) -> str:
    return _file_for(slug).read_text(encoding="utf-8")


_says = says


def _symbols(d, names: str) -> list[sp.Symbol]:
    by_name = {str(s): s for s in list(d.model.q) + list(d.model.qd) + list(d.model.qdd) + list(d.model.parameters)}
    return [by_name[n] for n in names.split()]


def _mdot(d) -> sp.Matrix:
    M = d.mass_matrix
    return sum((M.diff(q) * qd for q, qd in zip(d.model.q, d.model.qd)), sp.zeros(*M.shape))


def _is_skew(A: sp.Matrix) -> bool:
    return all(sp.simplify(sp.expand_trig(e)) == 0 for e in (A + A.T))


def _ranges(block: dict) -> dict[str, list[float]]:
    assert isinstance(block["params"], dict), "the text relies on explicit slider ranges"
    return block["params"]


def test_l01_damping_is_not_the_coriolis_term(service: ModelService) -> None:
    """Lessons 1, 7, 11: b x' is not C q'; C q' never changes the energy, the damper does."""
    _says("what-dynamics-adds", "it is *not* the robot's version of $b\\dot x$", "For the block, $M = m$ is constant and $C = 0$.")
    msd = service.derive("mass_spring_damper")
    x_dot, b = _symbols(msd, "x_dot b")
    assert msd.coriolis_matrix.is_zero_matrix and msd.damping_vector == sp.Matrix([b * x_dot])
    for model in ("two_link_arm", "three_link_arm", "cart_pole"):
        d = service.derive(model)
        qd = sp.Matrix(d.model.qd)
        power = (qd.T * (_mdot(d) - 2 * d.coriolis_matrix) * qd)[0, 0]
        assert sp.simplify(sp.expand_trig(sp.expand(power))) == 0, model
        assert not sp.expand(d.coriolis_matrix * qd).is_zero_matrix, model  # C q' is there, and does no work
    energy = _block("canonical-form", "plot", kind="energy")
    arm = simulate(service.numeric("two_link_arm"), energy["q0"], energy["qdot0"], t_final=energy["t_final"],
                   dt=energy["dt"], integrator=energy["integrator"])
    assert np.ptp(arm["energy"]) < 1e-4 * np.max(np.abs(arm["energy"]))  # flat up to RK4's own error
    damped = simulate(service.numeric("mass_spring_damper"), [1.0], [0.0], t_final=15, dt=0.01, integrator="rk4")
    assert np.all(np.diff(damped["energy"]) <= 1e-12) and damped["energy"][-1] < 0.1 * damped["energy"][0]


def test_l01_the_b_slider_reaches_critical_damping(service: ModelService) -> None:
    """Lesson 1: b_crit = 2 sqrt(k m) = 4 at the defaults, inside the slider; no overshoot from there on."""
    _says("what-dynamics-adds", "that threshold is $b = 4$ N·s/m; the $b$ slider goes up to 6")
    plot = _block("what-dynamics-adds", "plot", model="mass_spring_damper")
    p = service.model_data("mass_spring_damper")["parameters"]
    b_crit = 2 * np.sqrt(p["k"] * p["m"])
    assert b_crit == pytest.approx(4.0) and _ranges(plot)["b"][0] < p["b"] < b_crit < _ranges(plot)["b"][1] == 6.0

    def lowest(b: float) -> float:
        run = simulate(service.numeric("mass_spring_damper", {"b": b}), plot["q0"], plot["qdot0"],
                       t_final=plot["t_final"], dt=plot["dt"], integrator=plot["integrator"])
        return float(np.min(run["q"][:, 0]))

    assert lowest(p["b"]) < -0.5  # the default overshoots
    assert lowest(b_crit) > -1e-9 and lowest(_ranges(plot)["b"][1]) > -1e-9  # critical and beyond do not


def test_l04_l07_small_rotations_in_space(service: ModelService) -> None:
    """Lessons 4 and 7: S(dtheta) = dR R^T gives dtheta = J_w dq with J_w = dw/dq'; in space J_w is
    no gradient (w = J_w q' cannot be integrated) and d/dt J_w != dw/dq; in the plane both hold."""
    _says("generalized-forces", "$S(\\delta\\theta_i) = \\delta R_i\\,R_i^\\top$")
    _says("euler-lagrange", "In space there is no such function")
    d = service.derive(_BOX_ZYX)
    q, qd = d.model.q, d.model.qd
    R = d.model.bodies[0].rotation
    omega = (R * d.omega_body[0]).applyfunc(sp.simplify)  # the inertial angular velocity
    J = omega.jacobian(qd)
    assert (omega - J * sp.Matrix(qd)).applyfunc(sp.expand).is_zero_matrix  # linear in the rates

    def vee(S: sp.Matrix) -> sp.Matrix:
        return sp.Matrix([S[2, 1], S[0, 2], S[1, 0]])

    for k in range(3):
        S = (R.diff(q[k]) * R.T).applyfunc(sp.simplify)  # δR Rᵀ for δq = e_k
        assert (S + S.T).applyfunc(sp.simplify).is_zero_matrix
        assert (vee(S) - J[:, k]).applyfunc(sp.simplify).is_zero_matrix
    curl = [(J[:, k].diff(q[j]) - J[:, j].diff(q[k])).applyfunc(sp.simplify) for j in range(3) for k in range(j)]
    assert any(not c.is_zero_matrix for c in curl), "J_w would be a gradient"
    ddt = [sum((J[:, k].diff(qj) * qdj for qj, qdj in zip(q, qd)), sp.zeros(3, 1)) for k in range(3)]
    assert any(not (ddt[k] - omega.diff(q[k])).applyfunc(sp.simplify).is_zero_matrix for k in range(3))
    arm = service.derive("two_link_arm")
    for body in arm.model.bodies:
        w = sp.Matrix([sp.diff(body.angle, qk) * qdk for qk, qdk in zip(arm.model.q, arm.model.qd)]).T * sp.ones(2, 1)
        Jw = w.jacobian(arm.model.qd)
        assert Jw == sp.Matrix([[sp.diff(body.angle, qk) for qk in arm.model.q]])  # ∂θ/∂q


#: A box turning about its centre in ZYX Euler angles, R = Rz(yaw) Ry(pitch) Rx(roll) (lesson 8's model file).
_BOX_ZYX = _model_file("box-zyx.json")


def test_l08_the_box_the_parallel_axis_tensor_and_gimbal_lock(service: ModelService) -> None:
    """Lesson 8, in three dimensions: the box's I_b by integration (no products of inertia) is the model
    file's; I_P = I_cm + m (d^T d 1 - d d^T) by integration about a corner; det W = -cos(pitch);
    M = W^T I_b W with det M = cos^2(pitch) det(I_b), singular at pitch = +-90 degrees."""
    _says("rigid-body-kinetic-energy", "Its determinant is $-\\cos\\theta$", "I_P = I_{cm} + m\\big(-S(d)^2\\big)")
    x, y, z, a, b, c, m = sp.symbols("x y z a b c m", positive=True)

    def tensor(cx, cy, cz):  # the inertia of the uniform box about the point (-cx, -cy, -cz) of its frame
        X, Y, Z = x + cx, y + cy, z + cz
        rho = m / (a * b * c)
        entries = [[Y**2 + Z**2, -X * Y, -X * Z], [-X * Y, X**2 + Z**2, -Y * Z], [-X * Z, -Y * Z, X**2 + Y**2]]
        return sp.Matrix(3, 3, lambda i, j: sp.simplify(sp.integrate(rho * entries[i][j], (x, -a / 2, a / 2), (y, -b / 2, b / 2), (z, -c / 2, c / 2))))

    I_b = tensor(0, 0, 0)
    assert I_b == sp.diag(m * (b**2 + c**2) / 12, m * (a**2 + c**2) / 12, m * (a**2 + b**2) / 12)
    d = service.derive(_BOX_ZYX)
    body = d.model.bodies[0]
    names = {str(p): p for p in d.model.parameters}
    assert (body.inertia - I_b.subs({m: names["m"], a: names["a"], b: names["b"], c: names["c"]})).applyfunc(sp.simplify).is_zero_matrix
    dv = sp.Matrix([a / 2, b / 2, c / 2])  # the centre seen from a corner
    assert (tensor(a / 2, b / 2, c / 2) - (I_b + m * ((dv.T * dv)[0, 0] * sp.eye(3) - dv * dv.T))).applyfunc(sp.simplify).is_zero_matrix
    pitch = d.model.q[1]
    W = d.body_rates[0]
    assert sp.simplify(W.det() + sp.cos(pitch)) == 0
    assert (d.mass_matrix - (W.T * body.inertia * W)).applyfunc(lambda e: sp.simplify(sp.expand_trig(e))).is_zero_matrix
    assert sp.simplify(d.mass_matrix.det() - sp.cos(pitch) ** 2 * body.inertia.det()) == 0
    assert sp.simplify(d.mass_matrix.det().subs(pitch, sp.pi / 2)) == 0


def test_l05_the_tension_scales_with_m_but_g_also_changes_the_period(service: ModelService) -> None:
    """Lesson 5: changing m scales lambda(t); changing g also makes the swing faster (period ~ 1/sqrt(g))."""
    _says("constraint-forces", "Change $m$ and the whole curve scales by the same factor", "about 30 % sooner when $g$ is doubled")
    plot = _block("constraint-forces", "plot", series=["lam"])
    p = service.model_data("pendulum_xy")["parameters"]

    def lam(params: dict) -> np.ndarray:
        run = simulate(service.numeric("pendulum_xy", params), plot["q0"], plot["qdot0"], t_final=plot["t_final"],
                       dt=plot["dt"], integrator=plot["integrator"])
        return run["multipliers"][:, 0]

    base = lam({})
    np.testing.assert_allclose(lam({"m": 2 * p["m"]}), 2 * base, rtol=1e-9)
    fast = lam({"g": 2 * p["g"]})

    def first_peak(lam_t: np.ndarray) -> float:
        """The time of the first peak of the tension (lambda most negative: the bob at the bottom)."""
        i = next(i for i in range(1, len(lam_t) - 1) if lam_t[i] < lam_t[i - 1] and lam_t[i] <= lam_t[i + 1])
        return i * plot["dt"]

    first, sooner = first_peak(base), first_peak(fast)
    assert sooner / first == pytest.approx(1 / np.sqrt(2), rel=0.02)
    ratio = fast / base
    assert np.ptp(ratio[np.abs(base) > 1e-3]) > 0.5  # not a scaled copy


def test_l06_zero_virtual_work_is_equilibrium_only_at_rest(service: ModelService) -> None:
    """Lesson 6: with the holding torques tau = g(q) the arm placed at rest stays at rest; moving, the
    same zero applied generalized force does not keep its velocity (the links pull each other round)."""
    _says("dalembert", "Zero applied virtual work alone is not equilibrium.")
    d = service.derive("two_link_arm")
    values = d.model.defaults(None)
    holding = [str(e.subs(values)) for e in d.gravity_vector]  # τ = g(q): Q = τ + Q_gravity = 0 at every q
    num = service.numeric("two_link_arm")
    rest = simulate(num, [0.3, 0.9], [0.0, 0.0], holding, t_final=3, dt=0.002, integrator="rk4")
    assert np.max(np.abs(rest["q"] - [0.3, 0.9])) < 1e-9
    moving = simulate(num, [0.3, 0.9], [1.0, 0.0], holding, t_final=3, dt=0.002, integrator="rk4")
    assert np.max(np.abs(moving["qdot"] - [1.0, 0.0])) > 0.3  # Q = 0 throughout, and yet q̈ ≠ 0


def test_l08_the_cross_term_vanishes_about_a_fixed_point_not_about_a_moving_one(service: ModelService) -> None:
    """Lesson 8: about a point fixed in the inertial frame K = 1/2 I_O w^2 (link 1 about its joint); about the
    cart-pole's moving pivot the cross term -mp lp x' theta' cos(theta) remains."""
    _says("rigid-body-kinetic-energy", "it vanishes again when P is fixed in the inertial frame", "it does not vanish")
    arm = service.derive("two_link_arm")
    m1, lc1, I1, m2, I2, q1d = _symbols(arm, "m1 lc1 I1 m2 I2 q1_dot")
    assert sp.simplify(arm.kinetic_energy.subs({m2: 0, I2: 0}) - (I1 + m1 * lc1**2) * q1d**2 / 2) == 0
    cp = service.derive("cart_pole")
    mc, mp, lp, Ip, th, xd, thd = _symbols(cp, "mc mp lp Ip theta x_dot theta_dot")
    about_pivot = (mc + mp) * xd**2 / 2 + (Ip + mp * lp**2) * thd**2 / 2
    cross = sp.simplify(cp.kinetic_energy - about_pivot)
    assert sp.simplify(cross + mp * lp * xd * thd * sp.cos(th)) == 0 and cross != 0


def test_l09_m12_changes_sign_at_the_folded_elbow_where_lc2_l1_minus_lc2_is_i2_over_m2(service: ModelService) -> None:
    """Lesson 9: M12(pi) = I2 - m2 lc2 (l1 - lc2), the smallest M12 over the sweep; negative at the
    defaults; zero at lc2 (l1 - lc2) = I2/m2 (roots 0.09 and 0.91 m); each slider the text names makes it positive."""
    _says("mass-matrix", "the folded arm already has a *negative* coupling", "below about $0.09$ m or above about $0.91$ m")
    d = service.derive("two_link_arm")
    q2, m2, lc2, l1, I2 = _symbols(d, "q2 m2 lc2 l1 I2")
    M12 = d.mass_matrix[0, 1]
    assert sp.simplify(M12.subs(q2, sp.pi) - (I2 - m2 * lc2 * (l1 - lc2))) == 0
    plot = _block("mass-matrix", "plot", kind="evaluate")
    rng, p = _ranges(plot), d.model.defaults(None)
    f = sp.lambdify((q2, m2, lc2, l1, I2), M12.subs({k: v for k, v in p.items() if str(k) not in ("m2", "lc2", "l1", "I2")}))
    base = dict(m2=p[m2], lc2=p[lc2], l1=p[l1], I2=p[I2])
    sweep = np.linspace(*plot["range"], plot["points"])
    assert f(np.pi, **base) < 0 and f(np.pi, **base) == pytest.approx(min(f(x, **base) for x in sweep))
    roots = sorted(float(r) for r in sp.solve(sp.Symbol("x") * (1 - sp.Symbol("x")) - p[I2] / p[m2], sp.Symbol("x")))
    assert roots == pytest.approx([0.0913, 0.9087], abs=5e-4)
    for lc in roots:
        assert f(np.pi, **(base | {"lc2": lc})) == pytest.approx(0, abs=1e-12)
    for name, value in (("I2", 0.26), ("I2", rng["I2"][1]), ("lc2", rng["lc2"][0]), ("lc2", 0.95), ("l1", 0.45)):
        assert rng[name][0] <= value <= rng[name][1], (name, value)
        assert all(f(x, **(base | {name: value})) > 0 for x in sweep), (name, value)


def test_l10_l11_christoffel_is_sufficient_for_skew_symmetry_not_necessary(service: ModelService) -> None:
    """Lessons 10 and 11: the lesson's C' has the same C q' and no skew property; for three coordinates
    C + S(q') has both, so the Christoffel matrix is not the only one; for two it is."""
    _says("christoffel-coriolis", "The Christoffel choice is *sufficient* for the property, not necessary.")
    arm = service.derive("two_link_arm")
    q1d, q2d, m2, l1, lc2, q2 = _symbols(arm, "q1_dot q2_dot m2 l1 lc2 q2")
    h = -m2 * l1 * lc2 * sp.sin(q2)  # the lesson's h = m2 l1 lc2 sin q2 with the engine's sign of C
    C, qd = arm.coriolis_matrix, sp.Matrix([q1d, q2d])
    C_alt = -h * sp.Matrix([[-2 * q2d, -q2d], [q1d, 0]])
    assert (C * qd - C_alt * qd).applyfunc(sp.expand).is_zero_matrix
    assert _is_skew(_mdot(arm) - 2 * C) and not _is_skew(_mdot(arm) - 2 * C_alt)
    three = service.derive("three_link_arm")
    a, b, c = three.model.qd
    S = sp.Matrix([[0, -c, b], [c, 0, -a], [-b, a, 0]])
    C3 = three.coriolis_matrix
    assert (S * sp.Matrix(three.model.qd)).is_zero_matrix and not S.is_zero_matrix
    assert _is_skew(_mdot(three) - 2 * C3) and _is_skew(_mdot(three) - 2 * (C3 + S))


def test_l12_force_over_mass_is_the_inertial_acceleration_of_c_in_body_axes(service: ModelService) -> None:
    """Lesson 12: F/m = R(psi)^T d^2/dt^2 (position of C), with the pose rates in u, v, r; C does not move in body axes."""
    _says("mobile-robot", "are the components of C's **inertial** acceleration $a_C$ along the body axes")
    d = service.derive("mobile_robot")
    bf = d.extensions["planar_body"].result
    X, Y, psi = d.model.q
    com = d.model.bodies[0].com[:2, 0]
    state, rates = list(d.model.q) + list(d.model.qd), list(d.model.qd) + list(d.model.qdd)

    def ddt(e: sp.Expr) -> sp.Expr:
        return sum(sp.diff(e, s) * r for s, r in zip(state, rates))

    acc = sp.Matrix([ddt(ddt(e)) for e in com])
    sub = dict(zip(d.model.qd, bf.pose_rates)) | dict(zip(d.model.qdd, bf.pose_accelerations))
    R = bf.body.rotation[:2, :2]
    a_body = (R.T * acc.xreplace(sub)).applyfunc(lambda e: sp.simplify(sp.expand_trig(sp.expand(e))))
    m = bf.body.mass
    for k in range(2):
        assert sp.simplify(a_body[k] - bf.equations[k] / m) == 0
        assert sp.simplify(a_body[k] - bf.acceleration_C[k]) == 0
    offset = (R.T * (com - sp.Matrix([X, Y]))).applyfunc(sp.simplify)  # C in body axes: constant
    assert not offset.has(psi, X, Y) and offset.free_symbols <= set(d.model.parameters)


def test_l12_l13_the_yaw_moment_counts_the_parallel_axis_term_once(service: ModelService) -> None:
    """Lessons 12 and 13: M_z = I_z r' + (d x m a_C)_z exactly; adding m (x_bc^2 + y_bc^2) r' again is wrong."""
    _says("mobile-robot", "Adding it a second time would count $m(x_{bc}^2 + y_{bc}^2)\\dot r$ twice.")
    d = service.derive("mobile_robot")
    a_x = "(u_dot - v*r - y_bc*r_dot - x_bc*r**2)"
    a_y = "(v_dot + u*r + x_bc*r_dot - y_bc*r**2)"
    newton = f"I_z*r_dot + m*(x_bc*{a_y} - y_bc*{a_x})"
    assert check_answer(d, "body_frame_equation:3", newton).correct
    twice = check_answer(d, "body_frame_equation:3", f"{newton} + m*(x_bc**2 + y_bc**2)*r_dot")
    assert not twice.correct and twice.kind in ("factor", "extra_terms"), twice  # the r_dot terms doubled


def test_l11_the_hand_worked_two_link_derivation_is_the_engines(service: ModelService) -> None:
    """Lesson 11, 'The whole derivation by hand, once': each of its six steps equals the engine's result."""
    _says("canonical-form", "the content tests check every line above against the engine")
    d = service.derive("two_link_arm")
    q1, q2, q1d, q2d, q1dd, q2dd, m1, m2, l1, lc1, lc2, I1, I2, g = _symbols(
        d, "q1 q2 q1_dot q2_dot q1_ddot q2_ddot m1 m2 l1 lc1 lc2 I1 I2 g")
    alpha = I1 + I2 + m1 * lc1**2 + m2 * (l1**2 + lc2**2)
    beta, delta = m2 * l1 * lc2, I2 + m2 * lc2**2
    s2, c2, c1, c12 = sp.sin(q2), sp.cos(q2), sp.cos(q1), sp.cos(q1 + q2)

    def same(a: sp.Expr, b: sp.Expr) -> bool:
        return sp.simplify(sp.expand_trig(sp.expand(a - b))) == 0

    v_c2 = l1**2 * q1d**2 + lc2**2 * (q1d + q2d) ** 2 + 2 * l1 * lc2 * c2 * q1d * (q1d + q2d)
    assert same(d.kinetic_energy, (m1 * lc1**2 + I1) * q1d**2 / 2 + m2 * v_c2 / 2 + I2 * (q1d + q2d) ** 2 / 2)
    M = sp.Matrix([[alpha + 2 * beta * c2, delta + beta * c2], [delta + beta * c2, delta]])
    assert all(same(a, b) for a, b in zip(d.mass_matrix, M))
    expected = {(1, 2, 1): -beta * s2, (2, 1, 1): -beta * s2, (2, 2, 1): -beta * s2, (1, 1, 2): beta * s2}
    for i in (1, 2):
        for j in (1, 2):
            for k in (1, 2):
                assert same(d.christoffel[i - 1][j - 1][k - 1], expected.get((i, j, k), 0)), (i, j, k)
    C = beta * s2 * sp.Matrix([[-q2d, -(q1d + q2d)], [q1d, 0]])
    assert all(same(a, b) for a, b in zip(d.coriolis_matrix, C))
    gv = sp.Matrix([(m1 * lc1 + m2 * l1) * g * c1 + m2 * lc2 * g * c12, m2 * lc2 * g * c12])
    assert all(same(a, b) for a, b in zip(d.gravity_vector, gv))
    tau1 = (alpha + 2 * beta * c2) * q1dd + (delta + beta * c2) * q2dd - beta * s2 * (2 * q1d * q2d + q2d**2) + gv[0]
    tau2 = (delta + beta * c2) * q1dd + delta * q2dd + beta * s2 * q1d**2 + gv[1]
    assert same(d.equations[0], tau1) and same(d.equations[1], tau2)


def test_l14_the_elbow_alone_swings_the_acrobot_up_and_its_power_is_all_the_energy_gained(service: ModelService) -> None:
    """Lesson 14: with tau = (0, 2 sin 4t) from hanging, q1 passes the horizontal within 10 s, E rises by more
    than 25 J, and E(t) - E(0) is the elbow's work, the integral of q2' tau2; the inverse plot needs tau1 of several N m."""
    from lagrangelab.core.numeric.simulation import inverse_dynamics

    _says("acrobot", "the shoulder angle rises past the horizontal ($q_1 > 0$)", "It peaks about 28.3 J above its start")
    plot = _block("acrobot", "plot", title="The Acrobot, elbow torque 2 sin 4t, free shoulder")
    energy = _block("acrobot", "plot", kind="energy")
    assert energy["inputs"] == plot["inputs"] and energy["q0"] == plot["q0"] and plot["inputs"][0] == "0"
    run = simulate(service.numeric("two_link_arm"), plot["q0"], plot["qdot0"], plot["inputs"], t_final=plot["t_final"],
                   dt=plot["dt"], integrator=plot["integrator"])
    assert np.max(run["q"][:, 0]) > 0
    _says("acrobot", "whirls round the elbow in full turns")
    i5 = int(4.5 / plot["dt"])  # "from about five seconds on"
    assert np.min(run["q"][:, 1]) < -2 * np.pi and np.max(np.abs(run["q"][:i5, 1])) < np.pi  # whirling, after 5 s
    E, t = run["energy"], run["t"]
    assert E[-1] - E[0] > 25 or np.max(E) - E[0] > 25
    work = np.concatenate([[0.0], np.cumsum(np.diff(t) * 0.5 * (run["qdot"][1:, 1] * run["inputs"][1:, 1]
                                                                + run["qdot"][:-1, 1] * run["inputs"][:-1, 1]))])
    np.testing.assert_allclose(E - E[0], work, atol=5e-3 * np.max(np.abs(E - E[0])))
    _says("acrobot", "is far from zero (several N·m)")
    inverse = _block("acrobot", "plot", kind="inverse")
    out = inverse_dynamics(service.numeric("two_link_arm"), inverse["trajectory"], t_final=inverse["t_final"], dt=inverse["dt"])
    assert np.max(np.abs(np.asarray(out["tau"])[:, 0])) > 2.0


def _dd_run(service: ModelService, block: dict, params: dict | None = None) -> dict:
    num = service.numeric("differential_drive", params, speeds=True)
    q0, v0 = speed_state(num, block["pose0"], block["nu0"])
    return simulate(num, q0, v0, block["inputs"], t_final=block["t_final"], dt=block["dt"], integrator=block["integrator"])


def test_l13_equal_torques_turn_the_robot_when_y_bc_is_not_zero(service: ModelService) -> None:
    """Lesson 13: from rest with equal torques r'(0) = y_bc F_x / (I_z + m x_bc^2) (0.22 rad/s^2 at the
    defaults, a left turn); straight at y_bc = 0, a right turn for y_bc < 0; all inside the slider."""
    _says("mobile-robot-matrix-form", "about $0.22$ rad/s² here", "equal torques drive the robot straight ahead")
    plot = _block("mobile-robot-matrix-form", "plot", title="Equal wheel torques, from rest")
    assert plot["inputs"][0] == plot["inputs"][1] and plot["nu0"] == [0.0, 0.0, 0.0]
    p = service.model_data("differential_drive")["parameters"]
    F_x = 2 * float(plot["inputs"][0]) / p["rho"]
    rdot0 = p["y_bc"] * F_x / (p["I_z"] + p["m"] * p["x_bc"] ** 2)
    assert rdot0 == pytest.approx(0.22, abs=0.005)
    run = _dd_run(service, plot)
    r = run["nu"][:, 2]
    assert r[1] / plot["dt"] == pytest.approx(rdot0, rel=0.01)  # r(dt)/dt: the initial yaw acceleration
    assert run["q"][-1, 2] > 0.5  # turned left
    assert _ranges(plot)["y_bc"][0] < 0 < p["y_bc"] < _ranges(plot)["y_bc"][1]
    straight = _dd_run(service, plot, {"y_bc": 0.0})
    assert np.max(np.abs(straight["q"][:, 2])) < 1e-9 and np.max(np.abs(straight["q"][:, 1])) < 1e-9
    right = _dd_run(service, plot, {"y_bc": -p["y_bc"]})
    assert right["q"][-1, 2] == pytest.approx(-run["q"][-1, 2], rel=1e-6)


def test_l13_lateral_force_is_m_a_cy_and_vanishes_in_a_steady_turn_at_y_bc_u_over_r(service: ModelService) -> None:
    """Lesson 13: lambda = m a_C,y; in a steady turn m r (u - y_bc r), zero at y_bc = u/r (the default for the
    plot's u = 0.1, r = 1); the plot's torques hold that turn whatever y_bc (F_x = -2 N, M_z = 0.2 N m)."""
    _says("mobile-robot-matrix-form", "But it is *not* nonzero in every turn: it vanishes when $y_{bc} = u/r$.",
          "$\\tau_R = -0.03$ and $\\tau_L = -0.07$ N·m")
    d = service.derive("differential_drive")
    red, bf = d.extensions["planar_body"].reduced, d.extensions["planar_body"].result
    s = bf.symbols
    assert sp.simplify(red.lateral_force - (bf.body.mass * bf.acceleration_C[1]).subs({s.v: 0, s.v_dot: 0})) == 0
    tau_R, tau_L = d.model.inputs
    b, rho = _symbols(d, "b rho")
    assert [sp.simplify(e) for e in red.driving] == [sp.simplify((tau_R + tau_L) / rho), sp.simplify(b * (tau_R - tau_L) / rho)]
    plot = _block("mobile-robot-matrix-form", "plot", title="A steady turn, u = 0.1 m/s and r = 1 rad/s")
    p = service.model_data("differential_drive")["parameters"]
    u, r = plot["nu0"][0], plot["nu0"][2]
    tR, tL = (float(x) for x in plot["inputs"])
    assert (tR + tL) / p["rho"] == pytest.approx(-p["m"] * p["x_bc"] * r**2)  # F_x = -2 N
    assert p["b"] * (tR - tL) / p["rho"] == pytest.approx(p["m"] * p["x_bc"] * u * r)  # M_z = 0.2 N m
    assert p["y_bc"] == pytest.approx(u / r)
    lo, hi = _ranges(plot)["y_bc"]
    for yb in (lo, 0.0, p["y_bc"], 0.2, hi):
        run = _dd_run(service, plot, {"y_bc": yb})
        assert np.max(np.abs(run["nu"][:, 0] - u)) < 1e-9 and np.max(np.abs(run["nu"][:, 2] - r)) < 1e-9
        np.testing.assert_allclose(run["multipliers"][:, 0], p["m"] * r * (u - yb * r), atol=1e-9)
    assert np.max(np.abs(_dd_run(service, plot)["multipliers"][:, 0])) < 1e-9


# ---- concept checks: what a choice claims, computed ------------------------------------------------
#
# A choice may carry ``claim``, a short tag of what it asserts (a sign, a direction, a zero); the
# function registered for the check's id computes that quantity with the engine, and the right
# choice's claim must equal it while every other choice's differs. For a true/false check the
# function computes whether the statement is true, which must equal its ``answer``.

CLAIMS: dict[str, object] = {}


def claim(concept_id: str):
    def register(fn):
        CLAIMS[concept_id] = fn
        return fn
    return register


def _free_arm(service: ModelService, q0, qdot0, params=None, t_final=1.0, inputs=None) -> dict:
    return simulate(service.numeric("two_link_arm", params), q0, qdot0, inputs, t_final=t_final, dt=0.001, integrator="rk4")


@claim("notation-cart-pole-lean")
def _(service: ModelService) -> str:
    d = service.derive("cart_pole")
    x, theta = d.model.q
    pole = d.model.bodies[1].com
    dx = (pole[0] - x).subs(theta, 0.2).subs(d.model.defaults(None))
    height = pole[1].subs(theta, 0.2).subs(d.model.defaults(None))
    return "below" if height < 0 else "minus-x" if dx < 0 else "plus-x"


@claim("notation-q2-absolute")
def _(service: ModelService) -> bool:
    d = service.derive("two_link_arm")
    _, q2 = d.model.q
    return sp.simplify(d.model.bodies[1].angle - q2) == 0  # link 2's angle from x0 is q1 + q2


@claim("l01-coriolis-energy")
def _(service: ModelService) -> str:
    run = _free_arm(service, [0.5, 1.0], [1.5, -2.0], {"g": 0.0}, t_final=4)  # only K, only C q̇ at work
    return "conserves" if np.ptp(run["energy"]) < 1e-6 * run["energy"][0] else "dissipates"


@claim("l01-feedforward-heavy")
def _(service: ModelService) -> str:
    from lagrangelab.core.numeric.simulation import inverse_dynamics

    plot = _block("what-dynamics-adds", "plot", kind="inverse")
    kw = {"t_final": plot["t_final"], "dt": plot["dt"], "round_trip": True}
    out = inverse_dynamics(service.numeric("pendulum"), plot["trajectory"], plant=service.numeric("pendulum", {"m": 2.0}), **kw)
    err = np.abs(np.asarray(out["round_trip"]["q"])[:, 0] - np.asarray(out["q"])[:, 0])
    half = len(err) // 2
    if out["round_trip"]["max_error"] < 1e-3:
        return "tracks"
    return "recovers" if np.max(err[half:]) < 0.1 * np.max(err[:half]) else "misses"


@claim("l01-euler-energy")
def _(service: ModelService) -> bool:
    plot = _block("what-dynamics-adds", "plot", kind="energy", integrator="euler")
    run = simulate(service.numeric("pendulum"), plot["q0"], plot["qdot0"], t_final=plot["t_final"], dt=plot["dt"], integrator="euler")
    E = run["energy"]
    first, last = np.ptp(E[: len(E) // 4]), np.ptp(E)
    return bool(last < 2 * first)  # "the error does not grow": false when it keeps growing


@claim("l02-cart-pole-dof")
def _(service: ModelService) -> int:
    return len(service.derive("cart_pole").model.q)


@claim("l02-cart-pole-zero")
def _(service: ModelService) -> str:
    d = service.derive("cart_pole")
    theta = d.model.q[1]
    values = d.model.defaults(None)
    height = d.model.bodies[1].com[1].subs(theta, 0).subs(values)
    curvature = sp.diff(d.potential_energy, theta, 2).subs(theta, 0).subs(values)
    assert (height > 0) == (curvature < 0)  # above the rail exactly when V has a maximum
    return "up" if height > 0 else "down"


@claim("l03-independent")
def _(service: ModelService) -> str:
    d = service.derive("two_link_point_masses")
    J = sp.Matrix.vstack(*(Jb[:2, :] for Jb in d.jacobians))
    rank = J.subs({d.model.q[0]: 0.4, d.model.q[1]: 1.1}).subs(d.model.defaults(None)).rank()
    return "independent" if rank == 4 else "dependent"


@claim("l03-perpendicular")
def _(service: ModelService) -> bool:
    d = service.derive("two_link_point_masses")
    r_A = d.model.bodies[0].com
    return all(sp.simplify(e) == 0 for e in (r_A.T * d.jacobians[0]))


@claim("l04-elbow-reaction")
def _(service: ModelService) -> sp.Expr:
    data = dict(service.model_data("two_link_arm"))
    data |= {"name": "arm_with_motors", "inputs": ["T_a", "T_b"],
             "torques": [{"body": "link1", "torque": ["0", "0", "T_a - T_b"]}, {"body": "link2", "torque": ["0", "0", "T_b"]}]}
    d = service.derive(data)
    T_a = next(s for s in d.external_forces.free_symbols if str(s) == "T_a")
    return sp.simplify(d.external_forces[0] - T_a)  # the elbow motor's share of Q_1


@claim("l04-cart-pole-gravity-sign")
def _(service: ModelService) -> bool:
    d = service.derive("cart_pole")
    value = d.gravity_generalized_force[1].subs(d.model.q[1], 0.3).subs(d.model.defaults(None))
    return bool(value > 0)


def _pendulum_xy_lam(service: ModelService) -> tuple[np.ndarray, dict]:
    plot = _block("constraint-forces", "plot", series=["lam"])
    run = simulate(service.numeric("pendulum_xy"), plot["q0"], plot["qdot0"], t_final=plot["t_final"], dt=plot["dt"], integrator=plot["integrator"])
    return run["multipliers"][:, 0], service.model_data("pendulum_xy")["parameters"]


@claim("l05-tension-sign")
def _(service: ModelService) -> str:
    lam, _ = _pendulum_xy_lam(service)
    return "negative" if np.all(lam < 0) else "positive" if np.all(lam > 0) else "changes"


@claim("l05-constraint-forces-small")
def _(service: ModelService) -> bool:
    lam, p = _pendulum_xy_lam(service)
    tension = -2 * lam * np.sqrt(p["l"] ** 2)  # |∇h| λ = 2 l |λ|
    return bool(np.max(tension) < p["m"] * p["g"])  # "small": below the weight


@claim("l06-each-term")
def _(service: ModelService) -> str:
    d = service.derive("two_link_point_masses")
    values = d.model.defaults(None)
    q = {d.model.q[0]: 0.4, d.model.q[1]: 1.1}
    M = d.mass_matrix.subs(q).subs(values)
    qdd = M.LUsolve(-d.gravity_vector.subs(q).subs(values))  # released from rest, τ = 0
    a_A = (d.jacobians[0].subs(q).subs(values) * qdd)[:2, 0]  # at rest a = J q̈
    m1 = values[next(s for s in values if str(s) == "m1")]
    g = values[next(s for s in values if str(s) == "g")]
    residual = m1 * sp.Matrix([0, -g]) - m1 * a_A
    return "zero" if residual.norm() < 1e-9 else "nonzero"


@claim("l06-moving-with-zero-force")
def _(service: ModelService) -> bool:
    d = service.derive("two_link_arm")
    holding = [str(e.subs(d.model.defaults(None))) for e in d.gravity_vector]
    run = _free_arm(service, [0.3, 0.9], [1.0, 0.0], inputs=holding, t_final=3)
    return bool(np.max(np.abs(run["qdot"] - [1.0, 0.0])) < 1e-6)


@claim("l07-lagrangian-meaning")
def _(service: ModelService) -> str:
    shifted = dict(service.model_data("pendulum")) | {"name": "pendulum_shifted", "potential": "7*m*g*l"}
    a, b = service.derive("pendulum"), service.derive(shifted)
    same = all(sp.simplify(x - y) == 0 for x, y in zip(a.equations, b.equations))
    changed = sp.simplify(a.lagrangian - b.lagrangian) != 0
    return "generator" if same and changed else "drives"


@claim("l07-cancellation")
def _(service: ModelService) -> bool:
    d = service.derive("cart_pole")
    x_dot, theta_dot = d.model.qd
    return bool(sp.expand(d.equations[1]).coeff(x_dot).coeff(theta_dot) != 0)


@claim("l08-cross-term")
def _(service: ModelService) -> str:
    arm, cp = service.derive("two_link_arm"), service.derive("cart_pole")
    m1, lc1, I1, m2, I2, q1d = _symbols(arm, "m1 lc1 I1 m2 I2 q1_dot")
    fixed = sp.simplify(arm.kinetic_energy.subs({m2: 0, I2: 0}) - (I1 + m1 * lc1**2) * q1d**2 / 2) == 0
    mc, mp, lp, Ip, xd, thd = _symbols(cp, "mc mp lp Ip x_dot theta_dot")
    moving = sp.simplify(cp.kinetic_energy - (mc + mp) * xd**2 / 2 - (Ip + mp * lp**2) * thd**2 / 2) == 0
    return "any" if moving else "cm-or-fixed" if fixed else "cm-only"


@claim("l08-inertia-in-which-frame")
def _(service: ModelService) -> bool:
    body = service.derive(_BOX_ZYX).model.bodies[0]
    I_s = (body.rotation * body.inertia * body.rotation.T).applyfunc(sp.simplify)
    return not any(I_s.has(q) for q in service.derive(_BOX_ZYX).model.q)


@claim("l08-s-is-skew")
def _(service: ModelService) -> str:
    d = service.derive(_BOX_ZYX)
    R = d.model.bodies[0].rotation
    Rdot = sum((R.diff(q) * qd for q, qd in zip(d.model.q, d.model.qd)), sp.zeros(3, 3))
    S = Rdot * R.T
    if (S + S.T).applyfunc(sp.simplify).is_zero_matrix:
        return "skew"
    return "symmetric" if (S - S.T).applyfunc(sp.simplify).is_zero_matrix else "rotation"


def _arm_mass(service: ModelService, q2: float) -> np.ndarray:
    d = service.derive("two_link_arm")
    return np.array(d.mass_matrix.subs(d.model.q[1], q2).subs(d.model.defaults(None)).evalf(), dtype=float)


@claim("l08-gimbal-lock")
def _(service: ModelService) -> str:
    d = service.derive(_BOX_ZYX)
    M = d.mass_matrix.subs(d.model.defaults(None)).subs({d.model.q[0]: 0.3, d.model.q[1]: sp.pi / 2, d.model.q[2]: 0.7})
    if any(abs(complex(e)) == float("inf") for e in M):
        return "infinite"
    return "singular" if abs(float(M.det())) < 1e-12 else "positive-definite"


@claim("l08-box-products")
def _(service: ModelService) -> bool:
    body = service.derive(_BOX_ZYX).model.bodies[0]
    return all(body.inertia[i, j] == 0 for i in range(3) for j in range(3) if i != j)


@claim("l09-m12-folded")
def _(service: ModelService) -> str:
    m12 = _arm_mass(service, np.pi)[0, 1]
    return "negative" if m12 < -1e-12 else "positive" if m12 > 1e-12 else "zero"


@claim("l09-m11-largest")
def _(service: ModelService) -> str:
    sweep = np.linspace(-np.pi, np.pi, 61)
    best = abs(sweep[int(np.argmax([_arm_mass(service, x)[0, 0] for x in sweep]))])
    for name, angle in (("stretched", 0.0), ("right-angle", np.pi / 2), ("folded", np.pi)):
        if abs(best - angle) < 1e-9:
            return name
    return f"q2 = {best}"


@claim("l09-always-solvable")
def _(service: ModelService) -> bool:
    return bool(min(np.linalg.eigvalsh(_arm_mass(service, x)).min() for x in np.linspace(-np.pi, np.pi, 121)) > 0)


@claim("l10-elbow-flung")
def _(service: ModelService) -> str:
    run = _free_arm(service, [0.0, np.pi / 2], [2.0, 0.0], {"g": 0.0}, t_final=0.05)
    dq2 = run["q"][-1, 1] - np.pi / 2
    return "opens" if dq2 < -1e-6 else "folds" if dq2 > 1e-6 else "stays"


@claim("l10-c-unique")
def _(service: ModelService) -> bool:
    arm = service.derive("two_link_arm")
    q1d, q2d, m2, l1, lc2, q2 = _symbols(arm, "q1_dot q2_dot m2 l1 lc2 q2")
    C_alt = m2 * l1 * lc2 * sp.sin(q2) * sp.Matrix([[-2 * q2d, -q2d], [q1d, 0]])
    qd = sp.Matrix([q1d, q2d])
    assert (arm.coriolis_matrix * qd - C_alt * qd).applyfunc(sp.expand).is_zero_matrix
    return bool((arm.coriolis_matrix - C_alt).applyfunc(sp.expand).is_zero_matrix)  # unique iff the two agree


@claim("l11-energy-without-input")
def _(service: ModelService) -> str:
    plot = _block("canonical-form", "plot", kind="energy")
    run = simulate(service.numeric("two_link_arm"), plot["q0"], plot["qdot0"], t_final=plot["t_final"], dt=plot["dt"], integrator=plot["integrator"])
    E = run["energy"]
    if np.ptp(E) < 1e-4 * np.max(np.abs(E)):
        return "constant"
    return "grows" if E[-1] > E[0] else "decays"


@claim("l11-any-c-quadratic-form")
def _(service: ModelService) -> bool:
    arm = service.derive("two_link_arm")
    q1d, q2d, m2, l1, lc2, q2 = _symbols(arm, "q1_dot q2_dot m2 l1 lc2 q2")
    C_alt = m2 * l1 * lc2 * sp.sin(q2) * sp.Matrix([[-2 * q2d, -q2d], [q1d, 0]])
    qd = sp.Matrix([q1d, q2d])
    form = (qd.T * (_mdot(arm) - 2 * C_alt) * qd)[0, 0]
    return sp.simplify(sp.expand(form)) == 0


def _body_frame(service: ModelService, model: str = "mobile_robot"):
    return service.derive(model).extensions["planar_body"].result


@claim("l11-underactuated-cart")
def _(service: ModelService) -> str:
    from lagrangelab.core.numeric.simulation import inverse_dynamics

    out = inverse_dynamics(service.numeric("cart_pole"), ["0.5*sin(2*t)", "0"], t_final=3, dt=0.01, samples=31)
    pivot = np.asarray(out["tau"])[:, 1]  # the generalized force on theta the motion needs
    p = service.model_data("cart_pole")["parameters"]
    np.testing.assert_allclose(pivot, -p["mp"] * p["lp"] * np.asarray(out["qddot"])[:, 0], atol=1e-9)
    return "yes" if np.max(np.abs(pivot)) < 1e-9 else "no"


@claim("l11-fully-actuated")
def _(service: ModelService) -> bool:
    from lagrangelab.core.numeric.simulation import inverse_dynamics

    out = inverse_dynamics(service.numeric("two_link_arm"), ["0.8*sin(1.3*t)", "-0.5 + 0.9*cos(2.1*t)"], t_final=4,
                           dt=0.005, round_trip=True)
    return out["round_trip"]["max_error"] < 1e-4


@claim("l14-shoulder-reaction")
def _(service: ModelService) -> str:
    run = _free_arm(service, [-np.pi / 2, 0.0], [0.0, 0.0], inputs=["0", "0.5"], t_final=0.05)
    dq1 = run["q"][-1, 0] + np.pi / 2
    return "ccw" if dq1 > 1e-7 else "cw" if dq1 < -1e-7 else "still"


@claim("l14-energy-pump")
def _(service: ModelService) -> bool:
    plot = _block("acrobot", "plot", kind="energy")
    run = _free_arm(service, plot["q0"], plot["qdot0"], inputs=plot["inputs"], t_final=plot["t_final"])
    return bool(np.max(run["energy"]) - run["energy"][0] > 1.0)


@claim("l14-feedforward-acrobot")
def _(service: ModelService) -> bool:
    from lagrangelab.core.numeric.simulation import inverse_dynamics

    inverse = _block("acrobot", "plot", kind="inverse")
    out = inverse_dynamics(service.numeric("two_link_arm"), inverse["trajectory"], t_final=inverse["t_final"], dt=inverse["dt"])
    return bool(np.max(np.abs(np.asarray(out["tau"])[:, 0])) < 1e-9)  # possible with tau_2 alone iff tau_1 = 0


@claim("l12-transport-not-coriolis")
def _(service: ModelService) -> bool:
    bf = _body_frame(service)
    s = bf.symbols
    x_bc, y_bc = (next(p for p in service.derive("mobile_robot").model.parameters if str(p) == n) for n in ("x_bc", "y_bc"))
    at_B = sp.expand(bf.equations[0].subs({x_bc: 0, y_bc: 0}))
    assert at_B.coeff(s.v).coeff(s.r) != 0  # −m v r is there with C at B: no relative motion of C needed
    d = service.derive("mobile_robot")
    X, Y, _ = d.model.q
    offset = bf.body.rotation[:2, :2].T * (d.model.bodies[0].com[:2, 0] - sp.Matrix([X, Y]))  # C in body axes
    relative_velocity = sum((offset.diff(q) * qd for q, qd in zip(d.model.q, d.model.qd)), sp.zeros(2, 1))
    return not relative_velocity.applyfunc(sp.simplify).is_zero_matrix  # "C moves relative to the body"


@claim("l12-steady-turn-fx")
def _(service: ModelService) -> str:
    from lagrangelab.core.numeric.simulation import inverse_dynamics

    plot = _block("mobile-robot", "plot", kind="inverse")
    out = inverse_dynamics(service.numeric("mobile_robot", {"x_bc": 0.4}), plot["trajectory"], t_final=plot["t_final"], dt=plot["dt"], samples=5)
    F_x = out["wrench"][:, 0]
    return "backward" if np.all(F_x < -1e-9) else "forward" if np.all(F_x > 1e-9) else "zero"


@claim("l12-naive-side-force")
def _(service: ModelService) -> str:
    d = service.derive("mobile_robot")
    bf = d.extensions["planar_body"].result
    s = bf.symbols
    centred = {p: 0 for p in d.model.parameters if str(p) in ("x_bc", "y_bc")}
    circle = {s.v: 0, s.u_dot: 0, s.v_dot: 0, s.r_dot: 0} | centred
    naive, true = sp.simplify(bf.naive[1].subs(circle)), sp.simplify(bf.equations[1].subs(circle))
    assert sp.simplify(true - bf.body.mass * s.u * s.r) == 0
    return "zero" if naive == 0 else "mur"


@claim("l13-equal-torques-turn")
def _(service: ModelService) -> str:
    psi = _dd_run(service, _block("mobile-robot-matrix-form", "plot", title="Equal wheel torques, from rest"))["q"][:, 2]
    return "left" if psi[-1] > 1e-6 else "right" if psi[-1] < -1e-6 else "straight"


@claim("l13-lateral-force-never-zero")
def _(service: ModelService) -> bool:
    run = _dd_run(service, _block("mobile-robot-matrix-form", "plot", title="A steady turn, u = 0.1 m/s and r = 1 rad/s"))
    turning = np.all(np.abs(run["nu"][:, 2]) > 0.5)
    return not (turning and np.max(np.abs(run["multipliers"][:, 0])) < 1e-9)


@claim("l13-crb-power")
def _(service: ModelService) -> str:
    bf = _body_frame(service)
    nu = sp.Matrix(bf.symbols.nu)
    return "conserves" if sp.simplify((nu.T * bf.coriolis_matrix * nu)[0, 0]) == 0 else "changes"


def _control(title_start: str) -> dict:
    (found,) = [body for name, body, _ in _lesson("control")[1]
                if name == "plot" and str(body.get("title", "")).startswith(title_start)]
    return found


def _gains_put_in(spec: object, gains: dict[str, float]) -> object:
    """The control plot's controller with its "{name}" places filled, as web/js/control_plot.js does."""
    if isinstance(spec, str):
        whole = re.fullmatch(r"\{(\w+)\}", spec)
        return gains[whole.group(1)] if whole else re.sub(r"\{(\w+)\}", lambda m: f"({gains[m.group(1)]})", spec)
    if isinstance(spec, list):
        return [_gains_put_in(v, gains) for v in spec]
    if isinstance(spec, dict):
        return {k: _gains_put_in(v, gains) for k, v in spec.items()}
    return spec


@claim("l18-pd-any-gains")
def _(service: ModelService) -> bool:
    """"Only when the gains are large enough": with the sliders' smallest gains the arm still settles."""
    from lagrangelab.core.numeric.controller import simulate_controlled

    block = _control("PD plus gravity compensation")
    smallest = {k: float(v[0]) for k, v in block["gains"].items()}
    run = simulate_controlled(service.numeric(block["model"]), _gains_put_in(block["controller"], smallest),
                              block["q0"], block["qdot0"], t_final=400.0, dt=0.01, samples=41)
    settles = np.abs(run["error"][-1]).max() < 1e-3 and np.abs(run["qdot"][-1]).max() < 1e-3
    return not settles


@claim("l18-ct-wrong-model")
def _(service: ModelService) -> str:
    """The computed-torque block with the controller believing m2 = 1.2 kg, started on the reference."""
    from lagrangelab.core.numeric.controller import simulate_controlled

    block = _control("Computed torque tracking")
    gains = {k: float(v[2]) for k, v in block["gains"].items()}
    believed = service.numeric(block["model"], {"m2": 1.2}).pvals
    run = simulate_controlled(service.numeric(block["model"]), _gains_put_in(block["controller"], gains), block["q0"],
                              block["qdot0"], controller_pvals=believed, t_final=block["t_final"], dt=block["dt"], samples=251)
    err = np.abs(run["error"]).max(axis=1)
    return "zero" if err.max() < 1e-6 else "grows" if err[0] < 1e-9 and 1e-3 < err.max() < 0.1 else "unstable"


@claim("l18-lqr-alone")
def _(service: ModelService) -> bool:
    """The Acrobot block's LQR law switched on from the hanging start: does it end upright? (The
    choices' ``claim: yes`` / ``no`` are YAML's booleans.)"""
    from lagrangelab.core.errors import ModelError
    from lagrangelab.core.numeric.controller import simulate_controlled

    block = _control("The Acrobot, pumped up")
    try:
        run = simulate_controlled(service.numeric(block["model"]), block["controller"]["then"], block["q0"], block["qdot0"],
                                  t_final=block["t_final"], dt=block["dt"], samples=201)
    except ModelError:  # it diverges: certainly not held upright
        return False
    off = np.angle(np.exp(1j * (run["q"][-1] - np.array([np.pi / 2, 0.0]))))
    return bool(np.abs(off).max() < 1e-3)


def _claimed(body: dict) -> bool:
    return body.get("kind") == "truefalse" or any(isinstance(c, dict) and "claim" in c for c in body.get("choices", []))


@pytest.mark.parametrize("slug,body,line", [c for c in CONCEPTS if _claimed(c[1])], ids=lambda v: v["id"] if isinstance(v, dict) else "")
def test_concept_checks_claim_what_the_engine_computes(slug: str, body: dict, line: int, service: ModelService) -> None:
    where = f"{slug}:{line} {body['id']}"
    assert body["id"] in CLAIMS, f"{where}: its choices claim something; register a function that computes it"
    value = CLAIMS[body["id"]](service)
    if body.get("kind") == "truefalse":
        assert value == body["answer"], f"{where}: the statement is {value}, the lesson says {body['answer']}"
        return
    (right,) = [c for c in body["choices"] if c.get("correct")]
    assert str(right["claim"]) == str(value), f"{where}: the engine finds {value!r}, the right choice claims {right['claim']!r}"
    for other in body["choices"]:
        if other is not right and "claim" in other:
            assert str(other["claim"]) != str(value), f"{where}: a wrong choice claims the computed {value!r}"


def test_every_claim_function_belongs_to_a_concept_check() -> None:
    assert set(CLAIMS) <= {body["id"] for _, body, _ in CONCEPTS}


def test_readme_counts_the_lessons_and_the_format_documents_every_block() -> None:
    """README's lesson count is the index's, and docs/lessons-format.md's table has a row for every
    directive the loader accepts (the recursion block was used by lesson 17 undocumented)."""
    from lagrangelab.lessons.spec import DIRECTIVES

    root = LESSONS.parent
    lessons = [s for s in SLUGS if _lesson(s)[0].get("kind", "lesson") == "lesson"]
    readme = " ".join((root / "README.md").read_text(encoding="utf-8").split())
    assert f"the notation page and {len(lessons)} lessons in order" in readme
    words = ["no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten"]
    assert f"13 lessons, then {words[len(lessons) - 13]} that use them" in readme
    fmt = (root / "docs" / "lessons-format.md").read_text(encoding="utf-8")
    for directive in DIRECTIVES:
        assert f"\n| `{directive}` |" in fmt, f"docs/lessons-format.md's table has no row for the '{directive}' block"


@pytest.mark.parametrize("slug", ["checking-a-derivation", "beyond-two-links", "newton-euler", "control", "identification"])
def test_the_third_editions_lessons_have_a_figure_exercises_and_concept_checks(slug: str) -> None:
    """Issue 21: the five new lessons each come with a figure, exercises and concept checks, in this
    order at the end of the course (what their exercises may show is test_gating's business)."""
    kinds = [name for name, _, _ in _lesson(slug)[1]]
    assert "figure" in kinds and kinds.count("exercise") >= 3 and kinds.count("concept") >= 3, (slug, kinds)
    new = ["checking-a-derivation", "beyond-two-links", "newton-euler", "control", "identification"]
    assert SLUGS[SLUGS.index("acrobot") + 1:] == new
