"""A cold derivation with two idle workers is printed in the second while the first derives it
(``app/step_printing.py``), and the answer is the one printed in one process after the
derivation, byte for byte but for the seconds each step took: in full and as an outline,
printed once, pickled once, never unpickled in the server."""

from __future__ import annotations

import json
from typing import Any

import pytest

from lagrangelab.app.service import ModelService
from lagrangelab.app.workers import WorkerPool
from lagrangelab.core.model.builtin import builtin_data, planar_arm


def _timings_blanked(node: Any) -> Any:
    if isinstance(node, dict):
        return {k: None if k == "seconds" else _timings_blanked(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_timings_blanked(v) for v in node]
    return node


@pytest.fixture(scope="module")
def pool():
    pool = WorkerPool(2, timeout_s=300.0)
    pool.start()
    yield pool
    pool.close()


@pytest.mark.parametrize("detail", ["full", "outline"])
@pytest.mark.parametrize("model", [planar_arm(2) | {"name": "printed_beside"},
                                   builtin_data("pan_tilt") | {"name": "pan_tilt_printed_beside"}])
def test_an_answer_printed_beside_its_derivation_is_the_one_printed_after_it(pool, model, detail) -> None:
    service = ModelService()
    service.use_pool(pool)
    jobs = pool.stats["jobs"]
    text = service.derive_json_bytes(model, detail)
    answer = json.loads(text)
    # one derive job, one print job per step, one for the rest: the steps were printed elsewhere
    assert pool.stats["jobs"] - jobs == 1 + len(answer["steps"]) + 1
    printed = "serialized" if detail == "full" else "outlined"
    assert {k: service.stats[k] for k in ("derivations", printed, "pickled", "unpickled")} == \
        {"derivations": 1, printed: 1, "pickled": 1, "unpickled": 0}
    alone = ModelService().derive_json_bytes(model, detail)  # no pool: derived, then printed
    assert _timings_blanked(answer) == _timings_blanked(json.loads(alone))
    assert text == json.dumps(json.loads(text), separators=(",", ":")).encode()  # the compact text
    assert service.derive_json_bytes(model, detail) is text  # cached


def test_a_deferred_part_is_printed_by_a_worker_that_holds_the_derivation(pool) -> None:
    service = ModelService()
    service.use_pool(pool)
    model = builtin_data("elbow_arm") | {"name": "elbow_printed_beside"}
    outline = json.loads(service.derive_json_bytes(model, "outline"))
    step = outline["steps"][0]["id"]
    part = service.derive_part(model, f"steps/{step}")
    alone = ModelService()
    assert _timings_blanked(part) == _timings_blanked(alone.derive_part(model, f"steps/{step}"))
    assert service.stats["unpickled"] == 0
