"""Benchmark: the full step-by-step derivation against sympy's LagrangesMethod and KanesMethod.

Planar n-link arm (n = 2..6; relative angles, gravity along −y):

* ``derive_equations``: all 18 steps, simplification and every check included;
* ``LagrangesMethod`` and ``KanesMethod`` (generalized speeds u_i = q̇_i) forming their mass
  matrix and forcing vector, no simplification (the bare equations of motion);
* the size (``count_ops``) of M and of C q̇ + g against LagrangesMethod's M and forcing.

Spatial arms from URDF (``robots/elbow_arm.urdf``, ``robots/pan_tilt.urdf`` and
``tests/urdf_random.random_chain``: 4 joints with symbolic parameters, 6 joints with numeric
ones, each with joint axes along ±x, ±y, ±z and rpy in quarter turns (``aligned``) and with
arbitrary axes and rpy):

* ours: ``import_urdf`` → ``load_model`` → ``derive_equations`` (all steps), from the text;
* KanesMethod on the same chain built from the same text by ``bench/kane_urdf.py`` (its own
  XML reading; no Lagrange Lab code);
* both M(q) and h(q, q̇) = C q̇ + g (= −F of Kane) at random states, to 1e-9 relative, so that
  the two timed the same equations.

Over real HTTP (uvicorn on 127.0.0.1, the app's default worker processes, a new server for each
measurement so that nothing is cached): ``POST /api/models/import`` then ``POST /api/derive`` of
the 6-joint numeric and the 4-joint symbolic chains.

Every timed derivation runs in a fresh process (``spawn``), after a warm-up of the same method
on a one-joint system and sympy's cache cleared, and is stopped after ``--max-seconds``
("timeout"). Times are medians of ``--repeat`` runs; a case whose first run took over
``LONG_S`` seconds is run once. Ratios are ours / theirs: below 1 is faster or smaller.

    .venv/bin/python bench/derive.py [--max-n 6] [--repeat 3] [--max-seconds 300] [--quick] [--no-http]

``--quick``: no 6-joint chain (neither in process nor over HTTP) and no published arms.

Published arms (``--published`` for this table alone): ``tests/urdf_published.published_arm``
(6 and 7 joints in the style of vendors' files: four-digit lengths, quarter turns rounded to
1.5708 and -3.1416, six- and seven-digit full inertia tensors, a flange and tool merged, one with
a prismatic joint) and the arbitrary-axis ``random_chain(0, 6)``, numeric parameters: wall and
CPU seconds in process (the load average printed), M(q) and h(q, q̇) against pinocchio on the
file as the importer read it (the rounded turns written back as the multiples of pi/2 they were
snapped to) at 5 random states, and the cold HTTP total (import + derive on a new server), in full
and with ``"detail": "outline"`` (large expressions deferred; each on its own new server).
``--no-pinocchio`` leaves out the in-process run (only the HTTP columns).

Your own URDF files (``--urdf PATH...`` for this table alone; ``bench/urdf_files.py``): each
imported with numeric parameters over HTTP cold, its warnings, the outline's and the full
derivation's seconds and the first 10 s, 1 kHz simulation, on new servers whose derivation limit
is ``--max-seconds``.

sympy's rolling discs in Kane's speeds (``--discs`` for this table alone; ``bench/mechanics_discs.py``):
in process and over HTTP cold on a server with the default 30 s limit, against KanesMethod.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import socket
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import mpmath
import numpy as np
import sympy as sp
from sympy.core.cache import clear_cache
from sympy.physics import mechanics as me

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "server"), str(ROOT / "tests"), str(ROOT / "bench")]
# the app's worker processes (forkserver) import lagrangelab by PYTHONPATH, not by this sys.path:
# without it they run whatever checkout the venv's editable install points to
os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT / "server"), str(ROOT / "tests"), *filter(None, [os.environ.get("PYTHONPATH")])])
from kane_urdf import kanes_method_urdf  # noqa: E402  (bench/kane_urdf.py)
from mechanics_discs import bench_discs  # noqa: E402  (bench/mechanics_discs.py)
from urdf_files import bench_urdf_files  # noqa: E402  (bench/urdf_files.py)

from lagrangelab.core import derive_equations, load_model, planar_arm  # noqa: E402
from lagrangelab.core.model.urdf import import_urdf  # noqa: E402
from urdf_published import pinocchio_disagreement, published_arm, written_back  # noqa: E402
from urdf_random import random_chain  # noqa: E402  (tests/urdf_random.py)

ROBOTS = ROOT / "server" / "lagrangelab" / "core" / "model" / "robots"
#: a case whose first run took longer than this (seconds) is not repeated
LONG_S = 60.0
#: agreement of ours with KanesMethod, relative to the largest entry
TOLERANCE = 1e-9
#: seconds a child process may take beyond ``--max-seconds`` (start, imports, warm-up, checks)
OVERHEAD_S = 120.0


# ---- the planar arm ---------------------------------------------------------------------------

def _planar_chain(n: int, q: list, rates: list) -> tuple[Any, list, list]:
    """The arm in sympy.physics.mechanics: frame N, the rigid bodies (link i turning by q_i about
    z relative to link i − 1, its centre at lc_i along its x axis, ω_i = Σ_{j≤i} rates_j ẑ) and the
    weights −m_i g ŷ."""
    m = sp.symbols(f"m1:{n + 1}")
    l = sp.symbols(f"l1:{n + 1}")
    lc = sp.symbols(f"lc1:{n + 1}")
    inertia = sp.symbols(f"I1:{n + 1}")
    g = sp.Symbol("g")
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    bodies, loads = [], []
    prev_frame, joint = N, O
    for i in range(n):
        A = prev_frame.orientnew(f"A{i}", "Axis", [q[i], prev_frame.z])
        A.set_ang_vel(N, sum(rates[: i + 1], 0) * N.z)
        G = joint.locatenew(f"G{i}", lc[i] * A.x)
        G.v2pt_theory(joint, N, A)
        bodies.append(me.RigidBody(f"B{i}", G, A, m[i], (me.inertia(A, 0, 0, inertia[i]), G)))
        loads.append((G, -m[i] * g * N.y))
        nxt = joint.locatenew(f"P{i}", l[i] * A.x)
        nxt.v2pt_theory(joint, N, A)
        prev_frame, joint = A, nxt
    return N, bodies, loads


def lagranges_method(n: int) -> tuple[float, sp.Matrix, sp.Matrix]:
    """LagrangesMethod for the same arm: build, form the equations, read M and forcing."""
    t0 = time.perf_counter()
    q = me.dynamicsymbols(f"q1:{n + 1}")
    N, bodies, loads = _planar_chain(n, q, [qi.diff() for qi in q])
    LM = me.LagrangesMethod(me.Lagrangian(N, *bodies), q, forcelist=loads, frame=N)
    LM.form_lagranges_equations()
    return time.perf_counter() - t0, LM.mass_matrix, LM.forcing


def kanes_method(n: int) -> tuple[float, sp.Matrix, sp.Matrix, list, list]:
    """KanesMethod for the same arm, u_i = q̇_i: build, form the equations, read M and forcing."""
    t0 = time.perf_counter()
    q = me.dynamicsymbols(f"q1:{n + 1}")
    u = me.dynamicsymbols(f"u1:{n + 1}")
    N, bodies, loads = _planar_chain(n, q, u)
    KM = me.KanesMethod(N, q_ind=q, u_ind=u, kd_eqs=[qi.diff() - ui for qi, ui in zip(q, u)])
    KM.kanes_equations(bodies, loads)
    return time.perf_counter() - t0, KM.mass_matrix, KM.forcing, q, u


def ours(n: int) -> tuple[float, Any, sp.Matrix, sp.Matrix]:
    model = load_model(planar_arm(n))
    t0 = time.perf_counter()
    d = derive_equations(model)
    seconds = time.perf_counter() - t0
    assert d.checks.canonical_matches and d.properties["mdot_minus_2c_skew_symmetric"]
    h = d.coriolis_matrix * sp.Matrix(model.qd) + d.gravity_vector
    return seconds, model, d.mass_matrix, h


# ---- numbers to compare -----------------------------------------------------------------------

def _at(M: sp.Matrix, h: sp.Matrix, q: list, qd: list, values: dict[str, float],
        points: list[tuple[list[float], list[float]]]) -> list[tuple[np.ndarray, np.ndarray]]:
    """M(q) and h(q, q̇) at each point; ``q``, ``qd`` the symbols (or dynamicsymbols) they are in,
    every other symbol replaced by its value in ``values`` (by name)."""
    x, v = sp.symbols(f"x:{len(q)}"), sp.symbols(f"v:{len(q)}")
    rep = dict(zip(q, x)) | dict(zip(qd, v))
    free = (M.free_symbols | h.free_symbols) - set(x) - set(v)
    Mx, hx = M.xreplace(rep), h.xreplace(rep)
    numbers = {s: sp.Float(values[s.name]) for s in (Mx.free_symbols | hx.free_symbols) - set(x) - set(v)}
    assert len(numbers) <= len(free)
    # mpmath at 600 digits: exact rotations leave integers of hundreds of digits in the
    # coefficients (too large for a float, and they may cancel)
    fM = sp.lambdify([x], Mx.xreplace(numbers), modules="mpmath", cse=True)
    fh = sp.lambdify([x, v], hx.xreplace(numbers), modules="mpmath", cse=True)
    out = []
    with mpmath.workdps(600):
        for qv, uv in points:
            qm, um = [mpmath.mpf(a) for a in qv], [mpmath.mpf(a) for a in uv]
            out.append((np.array(sp.Matrix(fM(qm)).tolist(), dtype=float), np.array(sp.Matrix(fh(qm, um)).tolist(), dtype=float).ravel()))
    return out


def _checked(M: sp.Matrix, h: sp.Matrix, q: list, qd: list, values: dict[str, float], n: int) -> dict[str, Any]:
    """``{"at": M and h at the bench's points}``, or the reason they could not be evaluated."""
    try:
        return {"at": _at(M, h, q, qd, values, _points(n))}
    except (OverflowError, ValueError, TypeError, RecursionError) as exc:  # RecursionError: lambdify's compile of a huge sum
        return {"at": None, "check_error": f"{type(exc).__name__}: {str(exc)[:120]}"}


def _agreement(a: dict[str, Any] | None, b: dict[str, Any] | None) -> str:
    if a is None or b is None:
        return "-"
    if a.get("at") is None or b.get("at") is None:
        return "not checked: " + (a.get("check_error") or b.get("check_error", "?"))
    dm, dh = _disagreement(a["at"], b["at"], -1.0)
    return f"{dm:.0e}, {dh:.0e} {'OK' if max(dm, dh) < TOLERANCE else 'DIFFERENT'}"


def _disagreement(a: list[tuple[np.ndarray, np.ndarray]], b: list[tuple[np.ndarray, np.ndarray]], sign: float) -> tuple[float, float]:
    """Largest relative difference of M and of h between two sides (``sign``: b's h is −h)."""
    dm = max(np.abs(Ma - Mb).max() / np.abs(Mb).max() for (Ma, _), (Mb, _) in zip(a, b))
    dh = max(np.abs(ha - sign * hb).max() / max(np.abs(hb).max(), 1e-300) for (_, ha), (_, hb) in zip(a, b))
    return float(dm), float(dh)


def _planar_values(n: int, seed: int = 1) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    values = {"g": 9.81}
    for i in range(1, n + 1):
        values |= {f"m{i}": rng.uniform(0.5, 2), f"l{i}": rng.uniform(0.5, 1.5), f"lc{i}": rng.uniform(0.2, 0.8),
                   f"I{i}": rng.uniform(0.01, 0.2)}
    return values


def _points(n: int, seed: int = 2, count: int = 2) -> list[tuple[list[float], list[float]]]:
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-1.5, 1.5, n).tolist(), rng.uniform(-1, 1, n).tolist()) for _ in range(count)]


# ---- jobs, each in a fresh process ------------------------------------------------------------

def job_ours_planar(n: int) -> dict[str, Any]:
    ours(1)
    clear_cache()
    seconds, model, M, h = ours(n)
    points = _points(n)
    return {"seconds": seconds, "ops_M": sp.count_ops(M), "ops_h": sp.count_ops(h),
            "at": _at(M, h, model.q, model.qd, _planar_values(n), points)}


def job_lagrange_planar(n: int) -> dict[str, Any]:
    lagranges_method(1)
    clear_cache()
    seconds, M, F = lagranges_method(n)
    return {"seconds": seconds, "ops_M": sp.count_ops(M), "ops_h": sp.count_ops(F)}


def job_kane_planar(n: int) -> dict[str, Any]:
    kanes_method(1)
    clear_cache()
    seconds, M, F, q, u = kanes_method(n)
    return {"seconds": seconds, "ops_M": sp.count_ops(M), "at": _at(M, F, q, u, _planar_values(n), _points(n))}


_WARM_URDF = random_chain(99, 1, prismatic=None, fixed=False)


def ours_urdf(text: str, parameters: str) -> tuple[float, Any, Any]:
    """Seconds from the URDF text to the derivation (import, model, all 18 steps)."""
    t0 = time.perf_counter()
    data, _ = import_urdf(text, parameters=parameters)
    model = load_model(data)
    d = derive_equations(model)
    return time.perf_counter() - t0, model, d


def job_ours_urdf(text: str, parameters: str) -> dict[str, Any]:
    ours_urdf(_WARM_URDF, parameters)
    clear_cache()
    seconds, model, d = ours_urdf(text, parameters)
    h = d.coriolis_matrix * sp.Matrix(model.qd) + d.gravity_vector
    values = {s.name: v for s, v in model.parameters.items()}
    return {"seconds": seconds, "basis": getattr(d, "trig_basis", "?")} | _checked(d.mass_matrix, h, model.q, model.qd, values, model.n)


def job_kane_urdf(text: str, parameters: str) -> dict[str, Any]:
    kanes_method_urdf(_WARM_URDF, parameters)
    clear_cache()
    K = kanes_method_urdf(text, parameters)
    values = {s.name: v for s, v in K.defaults.items()} | {"g": 9.81}
    return {"seconds": K.seconds} | _checked(K.mass_matrix, K.forcing, K.q, K.u, values, len(K.q))


def isolated(job: Any, args: tuple, timeout_s: float) -> dict[str, Any] | None:
    """``job(*args)`` in a new interpreter; None if it has not answered within ``timeout_s``
    (the process is then terminated)."""
    with mp.get_context("spawn").Pool(1) as pool:
        result = pool.apply_async(job, args)
        try:
            return result.get(timeout_s)
        except mp.TimeoutError:
            return None
        except Exception as exc:  # noqa: BLE001 - a failed case must not stop the others
            print(f"  {job.__name__}: {type(exc).__name__}: {str(exc)[:200]}", flush=True)
            return None


def timed(job: Any, args: tuple, repeat: int, max_seconds: float) -> dict[str, Any] | None:
    """The first run's result with ``seconds`` the median over the runs (one run past LONG_S);
    None on a timeout."""
    first = isolated(job, args, max_seconds + OVERHEAD_S)
    if first is None or first["seconds"] > max_seconds:
        return None
    times = [first["seconds"]]
    for _ in range(repeat - 1 if first["seconds"] <= LONG_S else 0):
        again = isolated(job, args, max_seconds + OVERHEAD_S)
        if again is not None:
            times.append(again["seconds"])
    return first | {"seconds": statistics.median(times), "runs": len(times)}


def _s(r: dict[str, Any] | None) -> str:
    return "timeout" if r is None else f"{r['seconds']:.2f}"


def _ratio(a: dict[str, Any] | None, b: dict[str, Any] | None) -> str:
    return "-" if a is None or b is None else f"{a['seconds'] / b['seconds']:.2f}"


def bench_planar(max_n: int, repeat: int, max_seconds: float) -> None:
    print("== planar n-link arm: seconds (median), ratios ours/theirs; ops = count_ops")
    print(f"{'n':>2} {'ours s':>8} {'LM s':>8} {'Kane s':>8} {'ours/LM':>8} {'ours/Kane':>9} {'ops M':>7} {'ops M LM':>8} "
          f"{'ratio':>6} {'ops Cq+g':>8} {'ops F LM':>8} {'ratio':>6} {'ops M Kane':>10}  Kane agrees (M, h)")
    for n in range(2, max_n + 1):
        reps = repeat if n <= 4 else 1
        o = timed(job_ours_planar, (n,), reps, max_seconds)
        lm = timed(job_lagrange_planar, (n,), reps, max_seconds)
        k = timed(job_kane_planar, (n,), reps, max_seconds)
        ops = (f"{o['ops_M']:7d} {lm['ops_M']:8d} {o['ops_M'] / lm['ops_M']:6.2f} {o['ops_h']:8d} {lm['ops_h']:8d} "
               f"{o['ops_h'] / lm['ops_h']:6.2f}" if o and lm else f"{'-':>7} {'-':>8} {'-':>6} {'-':>8} {'-':>8} {'-':>6}")
        agree = "-"
        if o and k:
            dm, dh = _disagreement(o["at"], k["at"], -1.0)
            agree = f"{dm:.0e}, {dh:.0e} {'OK' if max(dm, dh) < TOLERANCE else 'DIFFERENT'}"
        print(f"{n:>2} {_s(o):>8} {_s(lm):>8} {_s(k):>8} {_ratio(o, lm):>8} {_ratio(o, k):>9} {ops} "
              f"{k['ops_M'] if k else '-':>10}  {agree}", flush=True)


# ---- spatial arms from URDF -------------------------------------------------------------------

def spatial_arms(quick: bool) -> list[tuple[str, str, str]]:
    """(label, URDF text, parameters) of every spatial case."""
    arms = [("elbow_arm.urdf", (ROBOTS / "elbow_arm.urdf").read_text(), "numeric"),
            ("elbow_arm.urdf", (ROBOTS / "elbow_arm.urdf").read_text(), "symbolic"),
            ("pan_tilt.urdf", (ROBOTS / "pan_tilt.urdf").read_text(), "symbolic")]
    if not quick:  # the 6-DOF industrial-style built-in (axis-aligned joints, as most real arms)
        arms.append(("six_axis_arm.urdf", (ROBOTS / "six_axis_arm.urdf").read_text(), "numeric"))
    for n, parameters in ((4, "symbolic"), (6, "numeric")):
        if n == 6 and quick:
            continue
        for aligned in (True, False):
            arms.append((f"random_chain(0, {n}{', aligned' if aligned else ''})", random_chain(0, n, aligned=aligned), parameters))
    return arms


def bench_spatial(arms: list[tuple[str, str, str]], repeat: int, max_seconds: float) -> set[tuple[str, str]]:
    """Print the table; return the (label, parameters) whose derivation (ours) timed out."""
    print("\n== spatial arms from URDF: ours = import + all steps; Kane = parse + build + kanes_equations")
    print(f"{'arm':<32} {'dof':>3} {'params':<8} {'ours s':>8} {'Kane s':>8} {'ours/Kane':>9}  Kane agrees (M, h)")
    timeouts = set()
    for label, text, parameters in arms:
        o = timed(job_ours_urdf, (text, parameters), repeat, max_seconds)
        if o is None:
            timeouts.add((label, parameters))
        k = timed(job_kane_urdf, (text, parameters), repeat, max_seconds)
        agree = _agreement(o, k)
        dof = len(import_urdf(text, parameters="numeric")[0]["coordinates"])
        runs = "" if o is None else f" ({o['runs']} run{'s' if o['runs'] > 1 else ''}, basis {o['basis']})"
        print(f"{label:<32} {dof:>3} {parameters:<8} {_s(o):>8} {_s(k):>8} {_ratio(o, k):>9}  {agree}{runs}", flush=True)
    return timeouts


# ---- published arms: the style of vendors' files, against pinocchio -------------------------------

def published_arms() -> list[tuple[str, str, str, str]]:
    """(label, URDF text as imported, the text pinocchio reads, parameters) of the published-style
    arms (``tests/urdf_published.py``) and the arbitrary-axis chains (numeric 4 and 6 joints,
    symbolic 4); pinocchio reads the rounded quarter turns written back as the multiples of pi/2
    the importer snapped them to."""
    arms = [(f"published_arm({seed}, {n}{', prismatic 3' if p is not None else ''})", published_arm(seed, n, prismatic=p), par)
            for seed, n, p, par in ((0, 6, None, "numeric"), (0, 7, None, "numeric"), (2, 7, 2, "numeric"),
                                    (0, 4, None, "symbolic"))]
    out = [(label, text, written_back(text), par) for label, text, par in arms]
    chains = [(f"random_chain(0, {n}), arbitrary axes", random_chain(0, n), par)
              for n, par in ((4, "numeric"), (6, "numeric"), (4, "symbolic"))]
    return [*out, *[(label, text, text, par) for label, text, par in chains]]


def job_published(text: str, pin_text: str, parameters: str = "numeric") -> dict[str, Any]:
    """Wall and CPU seconds of import → load → derive, and the agreement of M(q) and h(q, q̇)
    (symbolic parameters set to the file's numbers) with pinocchio on ``pin_text`` at 5 random
    states (relative)."""
    ours_urdf(_WARM_URDF, parameters)
    clear_cache()
    c0 = time.process_time()
    seconds, _, d = ours_urdf(text, parameters)
    cpu = time.process_time() - c0
    err_M, err_h = pinocchio_disagreement(pin_text, d)
    return {"seconds": seconds, "cpu": cpu, "err_M": err_M, "err_h": err_h, "algebra": d.algebra}


def _cold_text(text: str, parameters: str, max_seconds: float, detail: str) -> str:
    out = http_cold(text, parameters, max_seconds, detail)
    if isinstance(out, str):
        return out
    return f"{out[0] + out[1]:.1f}{'' if out[0] + out[1] < 30 else ' (over 30)'} ({out[2] / 1e6:.1f} MB)"


def bench_published(repeat: int, max_seconds: float, http: bool, only: str = "", in_process: bool = True) -> None:
    """The "published arms" table: in-process seconds (wall and CPU, the machine's load printed),
    pinocchio's agreement, and over HTTP cold when ``http`` (full, and the outline)."""
    load = " ".join(Path("/proc/loadavg").read_text().split()[:3]) if Path("/proc/loadavg").exists() else "?"
    print(f"\n== published arms (load average {load}): import + load + all steps")
    print(f"{'arm':<40} {'dof':>3} {'params':<8} {'wall s':>8} {'cpu s':>8}  pinocchio (M, h) rel.  algebra  HTTP cold s (answer): full; outline")
    for label, text, pin_text, par in [a for a in published_arms() if only in a[0]]:
        dof = len(import_urdf(text, parameters="numeric")[0]["coordinates"])
        o = timed(job_published, (text, pin_text, par), repeat, max_seconds) if in_process else {}
        if o is None:
            print(f"{label:<40} {dof:>3} {par:<8} {'timeout':>8}", flush=True)
            continue
        here = (f"{o['seconds']:8.2f} {o['cpu']:8.2f}  {o['err_M']:.0e}, {o['err_h']:.0e} "
                f"{'OK' if max(o['err_M'], o['err_h']) < TOLERANCE else 'DIFFERENT':<9} {o['algebra']}") if o else f"{'-':>8} {'-':>8}  {'-':<21}"
        cold = f"{_cold_text(text, par, max_seconds, 'full')}; {_cold_text(text, par, max_seconds, 'outline')}" if http else "-"
        print(f"{label:<40} {dof:>3} {par:<8} {here}  {cold}", flush=True)


# ---- over HTTP --------------------------------------------------------------------------------

class _Server:
    """The app on uvicorn in a thread, 127.0.0.1 and a free port, a fresh data dir."""

    def __init__(self, derive_timeout_s: float) -> None:
        import uvicorn

        from lagrangelab.api.app import create_app
        from lagrangelab.app.config import Settings

        self._tmp = tempfile.TemporaryDirectory(prefix="lagrangelab-bench-")
        settings = Settings.from_env(data_dir=self._tmp.name, derive_timeout_s=derive_timeout_s, log_level="warning",
                                     log_requests=False)
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self.server = uvicorn.Server(uvicorn.Config(create_app(settings), host="127.0.0.1", port=self.port, log_level="warning"))
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    def __enter__(self) -> str:
        self.thread.start()
        while not self.server.started:
            time.sleep(0.02)
        return f"http://127.0.0.1:{self.port}"

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=30)
        self._tmp.cleanup()


def http_cold(text: str, parameters: str, max_seconds: float, detail: str = "full") -> tuple[float, float, int] | str:
    """(import s, derive s, answer bytes) of a URDF on a new server (``detail``: the derive
    request's), or the error the server answered."""
    import httpx

    with _Server(max_seconds) as base, httpx.Client(base_url=base, timeout=max_seconds + 60) as client:
        t0 = time.perf_counter()
        r = client.post("/api/models/import", json={"source": text, "parameters": parameters})
        t_import = time.perf_counter() - t0
        r.raise_for_status()
        t0 = time.perf_counter()
        r = client.post("/api/derive", json={"model": r.json()["model"], "detail": detail})
        t_derive = time.perf_counter() - t0
        if r.status_code != 200:
            try:
                error = r.json()["detail"]["error"]
            except (ValueError, KeyError, TypeError):
                error = r.text[:80]
            return f"{r.status_code} {error} after {t_derive:.1f} s"
        return t_import, t_derive, len(r.content)


def bench_http(arms: list[tuple[str, str, str]], repeat: int, max_seconds: float, skip: set[tuple[str, str]]) -> None:
    """Print the table; the arms in ``skip`` (timed out in process) are not sent."""
    print(f"\n== over HTTP, cold (a new server each time; its derivation limit set to {max_seconds:g} s)")
    print(f"{'arm':<32} {'params':<8} {'import s':>8} {'derive s':>8} {'total s':>8}  under 30 s")
    for label, text, parameters in arms:
        if (label, parameters) in skip:
            print(f"{label:<32} {parameters:<8} not sent: the derivation timed out in process (> {max_seconds:g} s)")
            continue
        runs = []
        for _ in range(repeat):
            out = http_cold(text, parameters, max_seconds)
            if isinstance(out, str):
                print(f"{label:<32} {parameters:<8} {out}", flush=True)
                break
            runs.append(out[:2])
            if sum(out[:2]) > LONG_S:
                break
        else:
            t_import = statistics.median(r[0] for r in runs)
            t_derive = statistics.median(r[1] for r in runs)
            total = statistics.median(sum(r) for r in runs)
            print(f"{label:<32} {parameters:<8} {t_import:8.2f} {t_derive:8.2f} {total:8.2f}  "
                  f"{'yes' if total < 30 else 'NO'} ({len(runs)} run{'s' if len(runs) > 1 else ''})", flush=True)


def http_cached(repeat: int = 50) -> float:
    """Median seconds of a cached POST /api/derive for two_link_arm over loopback HTTP."""
    import httpx

    with _Server(30.0) as base, httpx.Client(base_url=base) as client:
        client.post("/api/derive", json={"model": "two_link_arm"}).raise_for_status()
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            client.post("/api/derive", json={"model": "two_link_arm"}).raise_for_status()
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-n", type=int, default=6, help="largest planar arm")
    parser.add_argument("--repeat", type=int, default=3, help="runs per case (the median is printed)")
    parser.add_argument("--max-seconds", type=float, default=300.0, help="a derivation taking longer prints 'timeout'")
    parser.add_argument("--quick", action="store_true", help="skip the 6-joint chains")
    parser.add_argument("--no-planar", action="store_true")
    parser.add_argument("--no-spatial", action="store_true")
    parser.add_argument("--no-http", action="store_true")
    parser.add_argument("--arms", default="", help="only the spatial arms whose label contains this")
    parser.add_argument("--published", action="store_true", help="only the published arms table (--arms filters it too)")
    parser.add_argument("--no-pinocchio", action="store_true", help="published arms: the HTTP columns only")
    parser.add_argument("--discs", action="store_true", help="only sympy's rolling discs (bench/mechanics_discs.py)")
    parser.add_argument("--urdf", nargs="+", metavar="PATH", help="only these URDF files over HTTP cold (bench/urdf_files.py)")
    args = parser.parse_args()
    import subprocess

    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    print(f"commit {commit or '?'}, sympy {sp.__version__}, {mp.cpu_count()} cores; --max-seconds {args.max_seconds:g}")
    if args.published:
        bench_published(args.repeat, args.max_seconds, not args.no_http, args.arms, not args.no_pinocchio)
        return
    if args.urdf:
        bench_urdf_files(_Server, args.urdf, args.max_seconds)
        return
    if args.discs:
        bench_discs(timed, _Server, args.repeat, args.max_seconds, not args.no_http)
        return
    if not args.no_planar:
        bench_planar(args.max_n, args.repeat, args.max_seconds)
    arms = [a for a in spatial_arms(args.quick) if args.arms in a[0]]
    timeouts = set() if args.no_spatial else bench_spatial(arms, args.repeat, args.max_seconds)
    if not args.quick:
        bench_published(args.repeat, args.max_seconds, not args.no_http)
    bench_discs(timed, _Server, args.repeat, args.max_seconds, not args.no_http)
    if not args.no_http:
        bench_http([a for a in arms if a[0].startswith(("random_chain", "six_axis"))], args.repeat, args.max_seconds, timeouts)
        print(f"\ncached POST /api/derive (two_link_arm, loopback HTTP): {http_cached() * 1000:.2f} ms median")


if __name__ == "__main__":
    main()
