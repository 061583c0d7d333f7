"""Replicas: two ``lagrangelab serve`` processes give the same answers; shutdown is clean.

The API is stateless (a derivation depends on the model's content only), so several replicas
can sit behind a load balancer. Two real servers on two ports (one configured by flags, one by
``LAGRANGELAB_*`` environment variables, one behind a path prefix) derive the same custom model;
their JSON must be identical, byte for byte once parsed. SIGTERM stops each one and its worker
processes.
"""

from __future__ import annotations

import copy
import os
import signal
import subprocess
import sys
import time

import httpx
import psutil
import pytest

from lagrangelab.core.model.builtin import builtin_data
from live_server import free_port


def _start(args: list[str], env: dict[str, str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "lagrangelab.cli", "serve", *args],
                            env=os.environ | env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _wait(base: str, proc: subprocess.Popen, timeout_s: float = 40) -> None:
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"server exited: {proc.stdout.read()[-2000:]}")
        try:
            if httpx.get(base + "/api/health", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise AssertionError("server did not start")


@pytest.fixture(scope="module")
def replicas():
    port_a, port_b = free_port(), free_port()
    a = _start(["--host", "127.0.0.1", "--port", str(port_a), "--workers", "1", "--no-warm-builtins"], {})
    b = _start([], {"LAGRANGELAB_HOST": "127.0.0.1", "LAGRANGELAB_PORT": str(port_b), "LAGRANGELAB_WORKERS": "1",
                    "LAGRANGELAB_WARM_BUILTINS": "0", "LAGRANGELAB_ROOT_PATH": "/dynamics",
                    "LAGRANGELAB_LOG_REQUESTS": "1"})
    procs = [a, b]
    try:
        _wait(f"http://127.0.0.1:{port_a}", a)
        _wait(f"http://127.0.0.1:{port_b}", b)
        yield [(f"http://127.0.0.1:{port_a}", a), (f"http://127.0.0.1:{port_b}", b)]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(10)


def _without_timings(value):
    """The derivation minus its ``seconds`` (how long each step took differs per run)."""
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if k != "seconds"}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


def test_two_replicas_serve_the_same_derivation(replicas):
    model = copy.deepcopy(builtin_data("two_link_arm"))
    model["name"] = "replicated_arm"
    model["parameters"]["lc2"] = 0.4  # a custom model neither replica has seen
    answers = []
    for base, _ in replicas:
        r = httpx.post(base + "/api/derive", json={"model": model}, timeout=60)
        assert r.status_code == 200, r.text[:300]
        answers.append(_without_timings(r.json()))
    assert answers[0] == answers[1]
    assert len(answers[0]["steps"]) >= 15
    ev = [httpx.post(base + "/api/evaluate", json={"model": model, "q": [0.3, -0.7], "qdot": [0.1, 0.2]}, timeout=30).json()
          for base, _ in replicas]
    assert ev[0] == ev[1]
    # independent check: M11 of a two-link arm = I1 + I2 + m1 lc1² + m2 (l1² + lc2² + 2 l1 lc2 cos q2)
    p = model["parameters"]
    import math

    m11 = p["I1"] + p["I2"] + p["m1"] * p["lc1"] ** 2 + p["m2"] * (p["l1"] ** 2 + p["lc2"] ** 2 + 2 * p["l1"] * p["lc2"] * math.cos(-0.7))
    assert ev[0]["M"][0][0] == pytest.approx(m11, rel=1e-12)


def test_root_path_replica_advertises_its_prefix(replicas):
    base, _ = replicas[1]
    spec = httpx.get(base + "/openapi.json", timeout=10).json()
    assert spec.get("servers") == [{"url": "/dynamics"}]
    assert "/dynamics/openapi.json" in httpx.get(base + "/docs", timeout=10).text


def test_sigterm_stops_the_server_and_its_workers(replicas):
    for base, proc in replicas:
        # make sure the worker pool is up, then look at the process tree
        httpx.post(base + "/api/derive", json={"model": "pendulum"}, timeout=60)
        children = psutil.Process(proc.pid).children(recursive=True)
        assert children, "the derivation workers should be child processes"
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=20)
        # uvicorn re-raises the signal after its graceful shutdown, so -SIGTERM is a clean exit
        assert proc.returncode in (0, -signal.SIGTERM), out[-2000:]
        assert "Application shutdown complete" in out
        _, alive = psutil.wait_procs(children, timeout=10)
        assert not alive, [c.pid for c in alive]
    # the one with request logging on wrote one line per request
    assert "POST /dynamics/api/derive 200" in out  # uvicorn puts the root path in front
