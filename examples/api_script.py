"""Scripting Lagrange Lab over its REST API, with nothing but the standard library.

Start a server (``make serve``), then run ``python examples/api_script.py`` (or pass
``--url http://host:port`` for another server, such as a class server). The script:

1. derives the two-link arm and prints its mass matrix and the step titles;
2. checks an answer the way a lesson exercise does (a sign error gets named);
3. evaluates M, C, g at a state and compares τ = M q̈ + C q̇ + g with ``tau`` from the server;
4. simulates a batch of initial states (a phase portrait's worth) and prints the energy drift;
5. asks for the feed-forward torques of a trajectory and the open-loop round trip;
6. simulates the Cartesian pendulum with Baumgarte's stabilisation and prints the rod force;
7. writes one simulation as CSV for a spreadsheet.
"""

from __future__ import annotations

import argparse
import json
import urllib.error
import urllib.request
from typing import Any


class Client:
    """A minimal JSON client for the Lagrange Lab API (errors raise ``ApiError``)."""

    def __init__(self, url: str) -> None:
        self.url = url.rstrip("/")

    def call(self, path: str, body: dict[str, Any] | None = None, raw: bool = False) -> Any:
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(self.url + path, data=data, headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(request, timeout=120) as response:
                payload = response.read().decode()
        except urllib.error.HTTPError as err:
            detail = json.loads(err.read().decode() or "{}").get("detail", {})
            raise ApiError(err.code, detail) from None
        return payload if raw else json.loads(payload)


class ApiError(Exception):
    """A 4xx answer in the contract's error shape: ``error``, ``message``, ``where``."""

    def __init__(self, status: int, detail: dict[str, Any]) -> None:
        super().__init__(f"{status} {detail.get('error')}: {detail.get('message')} (at {detail.get('where')!r})")
        self.status, self.detail = status, detail


def matvec(A: list[list[float]], x: list[float]) -> list[float]:
    return [sum(a * b for a, b in zip(row, x)) for row in A]


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the tour against ``--url`` and return the figures it printed (for tests)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--url", default="http://127.0.0.1:8000")
    ap.add_argument("--csv", default="two_link_simulation.csv", help="where to write the CSV (empty: skip)")
    args = ap.parse_args(argv)
    api = Client(args.url)
    out: dict[str, Any] = {}

    print("server:", api.call("/api/health"))
    # 1. the derivation
    d = api.call("/api/derive", {"model": "two_link_arm"})
    print("steps:", ", ".join(s["title"] for s in d["steps"][:5]), "…")
    print("M11 =", d["mass_matrix"]["sympy"][0][0])
    out["M11"] = d["mass_matrix"]["sympy"][0][0]

    # 2. an answer checked symbolically
    answer = "-(I2 + m2*(lc2**2 + l1*lc2*cos(q2)))"
    verdict = api.call("/api/check", {"model": "two_link_arm", "target": "mass_matrix:1,2", "answer": answer})
    print(f"check M12 = {answer}: {verdict['feedback']}")
    out["check_kind"] = verdict.get("kind")

    # 3. numbers at one state: τ = M q̈ + C q̇ + g
    q, qd, qdd = [0.3, -0.7], [0.5, 1.1], [0.2, -0.4]
    ev = api.call("/api/evaluate", {"model": "two_link_arm", "q": q, "qdot": qd, "qddot": qdd})
    tau = [a + b + c for a, b, c in zip(matvec(ev["M"], qdd), matvec(ev["C"], qd), ev["g"])]
    out["tau_error"] = max(abs(a - b) for a, b in zip(tau, ev["tau"]))
    print(f"tau by hand {tau}, from the server {ev['tau']} (difference {out['tau_error']:.1e})")

    # 4. a batch of initial states, one request
    states = [[0.2 * k, 0.0] for k in range(1, 7)]
    sim = api.call("/api/simulate", {"model": "two_link_arm", "q0": states, "qdot0": [0.0, 0.0],
                                     "t_final": 2.0, "dt": 0.001, "integrator": "rk4", "samples": 201})
    drift = max(max(e) - min(e) for e in sim["energy"])
    out["batch_shape"] = [len(sim["q"]), len(sim["q"][0]), len(sim["q"][0][0])]
    out["energy_drift"] = drift
    print(f"batch of {len(states)}: q has shape {out['batch_shape']}; largest energy drift {drift:.1e} J")

    # 5. feed-forward torques and the open-loop replay
    inv = api.call("/api/inverse-dynamics", {"model": "two_link_arm", "trajectory": ["0.5*sin(t)", "0.3*(1 - cos(2*t))"],
                                             "t_final": 2.0, "dt": 0.001, "round_trip": True, "samples": 5})
    out["round_trip_error"] = inv["round_trip"]["max_error"]
    print(f"tau(t = 2 s) = {inv['tau'][-1]}; open-loop replay departs by {out['round_trip_error']:.1e} rad")
    # the same torques sent to an arm whose second link carries 50 % more mass, open loop and
    # with PD feedback on the tracking error added to them
    heavy = {"model": "two_link_arm", "trajectory": ["0.5*sin(t)", "0.3*(1 - cos(2*t))"], "t_final": 2.0,
             "dt": 0.001, "round_trip": True, "samples": 5, "plant_params": {"m2": 1.5}}
    out["heavy_open"] = api.call("/api/inverse-dynamics", heavy)["round_trip"]["max_error"]
    out["heavy_pd"] = api.call("/api/inverse-dynamics", heavy | {"feedback": [100, 20]})["round_trip"]["max_error"]
    print(f"heavier link: the replay departs by {out['heavy_open']:.2f} rad open loop, "
          f"{out['heavy_pd']:.3f} rad with k_p = 100, k_d = 20")

    # 6. a constrained model: the rod force from the multiplier
    pendulum = {"model": "pendulum_xy", "q0": [0.8414709848, -0.5403023059], "qdot0": [0.0, 0.0],
                "t_final": 10.0, "dt": 0.002, "integrator": "semi_implicit_euler", "samples": 6}
    try:
        api.call("/api/simulate", pendulum | {"q0": [0.5, 0.5]})
    except ApiError as err:
        print("refused, as it should be:", err.detail["message"])
        out["refused"] = err.detail["error"]
    loose = api.call("/api/simulate", pendulum)
    tight = api.call("/api/simulate", pendulum | {"stabilization": 20})
    out["drift_loose"] = max(abs(r[0]) for r in loose["constraint_residual"])
    out["drift_tight"] = max(abs(r[0]) for r in tight["constraint_residual"])
    print(f"rod drift over 10 s: {out['drift_loose']:.1e} without, {out['drift_tight']:.1e} with stabilisation; "
          f"tension at t = 0: {-2 * tight['multipliers'][0][0]:.3f} N")

    # 7. CSV for a spreadsheet
    if args.csv:
        text = api.call("/api/simulate", {"model": "two_link_arm", "q0": [0.5, 0.0], "qdot0": [0.0, 0.0],
                                          "t_final": 1.0, "dt": 0.01, "format": "csv"}, raw=True)
        with open(args.csv, "w", encoding="utf-8") as f:
            f.write(text)
        print(f"wrote {args.csv}: {text.splitlines()[0]}")
        out["csv_header"] = text.splitlines()[0]
    return out


if __name__ == "__main__":
    main()
