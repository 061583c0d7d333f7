"""Every request that worked before the one-engine restructure gives the same answer.

tests/golden/<model>.json holds the answers of the code before the restructure (recorded by
tests/make_golden.py) for each built-in: the model, its derivation, evaluate, simulate (rk4 and
dop853) and inverse dynamics with a round trip. The comparison is exact for structure, names
and flags; an expression string may be printed differently only if it is the same expression
(equal at random points to 1e-12); numbers agree to 1e-8 relative (the mobile robots' motion
now runs through the general generated kernels instead of their own loop, so rounding
differs). Timings and prose ('seconds', 'text') and LaTeX (printed from the compared sympy
form) are left out. New fields may appear (the contract grows), none may vanish.
"""

from __future__ import annotations

import json
import math
import random
from pathlib import Path
from typing import Any

import pytest
import sympy as sp

from golden_requests import requests_for, strip

GOLDEN = Path(__file__).resolve().parent / "golden"
MODELS = sorted(p.stem for p in GOLDEN.glob("*.json"))
SKIP_KEYS = {"latex", "lhs_latex"}


def _same_expression(a: str, b: str) -> bool:
    try:
        ea, eb = sp.sympify(a), sp.sympify(b)
    except (sp.SympifyError, SyntaxError, TypeError):
        return False
    syms = sorted(ea.free_symbols | eb.free_symbols, key=str)
    rng = random.Random(7)
    for _ in range(3):
        point = {s: sp.Float(rng.uniform(0.3, 1.3), 30) for s in syms}
        va, vb = complex(ea.evalf(30, subs=point)), complex(eb.evalf(30, subs=point))
        if abs(va - vb) > 1e-12 * (1 + abs(va)):
            return False
    return True


def _compare(old: Any, new: Any, where: str, problems: list[str]) -> None:
    if len(problems) > 20:
        return
    if isinstance(old, dict):
        if not isinstance(new, dict):
            problems.append(f"{where}: was an object")
            return
        for k, v in old.items():
            if k in SKIP_KEYS:
                continue
            if k not in new:
                problems.append(f"{where}.{k}: missing")
                continue
            _compare(v, new[k], f"{where}.{k}", problems)
    elif isinstance(old, list) and where.endswith(".steps"):
        # steps are matched by id: every old step is still there; new ones may be added
        ids = {st.get("id"): st for st in new} if isinstance(new, list) else {}
        for st in old:
            if st["id"] not in ids:
                problems.append(f"{where}: step {st['id']} missing")
            else:
                _compare(st, ids[st["id"]], f"{where}.{st['id']}", problems)
    elif isinstance(old, list):
        if not isinstance(new, list) or len(new) != len(old):
            problems.append(f"{where}: length {len(old)} -> {len(new) if isinstance(new, list) else type(new).__name__}")
            return
        for i, (a, b) in enumerate(zip(old, new)):
            _compare(a, b, f"{where}[{i}]", problems)
    elif isinstance(old, bool) or old is None:
        if old != new:
            problems.append(f"{where}: {old!r} -> {new!r}")
    elif isinstance(old, (int, float)):
        if not isinstance(new, (int, float)) or isinstance(new, bool) or not math.isclose(old, new, rel_tol=1e-8, abs_tol=1e-8):
            problems.append(f"{where}: {old!r} -> {new!r}")
    elif isinstance(old, str) and old != new and not (isinstance(new, str) and _same_expression(old, new)):
        problems.append(f"{where}: {old!r} -> {new!r}")


@pytest.fixture(scope="module")
def client():
    from fastapi.testclient import TestClient

    from lagrangelab.api.app import create_app

    with TestClient(create_app()) as c:
        yield c


@pytest.mark.parametrize("mid", MODELS)
def test_answers_unchanged(client, mid: str) -> None:
    golden = json.loads((GOLDEN / f"{mid}.json").read_text())
    requests = requests_for(mid)
    assert set(requests) == set(golden)
    problems: list[str] = []
    for name, (path, body) in requests.items():
        r = client.post(path, json=body) if body is not None else client.get(path)
        want = golden[name]
        assert r.status_code == want["status"], (name, r.text[:300])
        _compare(want["body"], strip(r.json()), f"{mid}.{name}", problems)
    assert not problems, "\n".join(problems)
