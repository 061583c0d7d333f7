"""The systems of sympy's mechanics tests, in the model format or not, and how fast (issue 23).

For every system sympy's mechanics tests build (``sympy/physics/mechanics/tests``: test_kane*.py,
test_lagrange*.py, test_jointsmethod.py, test_system*.py, test_linearize.py, test_models.py): the
fixture of ``tests/fixtures/sympy_mechanics/`` that writes it in the model format, or the concept
the format lacks. For each fixture (``tests/test_sympy_mechanics_systems.py`` and
``tests/test_rolling_disc.py`` check them):

* in process: ``load_model`` + ``derive_equations`` (all steps and every check), wall and CPU
  seconds after a one-joint warm-up with sympy's cache cleared, the slowest step;
* sympy: its method built the way its test builds it, seconds, and the largest relative
  disagreement with ours at 3 random states (45 digits; the test's own comparison; the rolling disc
  and the Whipple bicycle are compared in their own tests, test_rolling_disc.py and
  test_whipple_bicycle.py);
* over HTTP cold: one ``POST /api/derive`` per fixture on one new server with the default limits
  (30 s for a derivation), each model derived there for the first time: seconds and status.

    PYTHONPATH=server:tests .venv/bin/python bench/mechanics_systems.py [--no-http]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "server"), str(ROOT / "tests")]
os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT / "server"), str(ROOT / "tests"),
                                            *filter(None, [os.environ.get("PYTHONPATH")])])
FIXTURES = ROOT / "tests" / "fixtures" / "sympy_mechanics"

#: (sympy's test, the system, the fixture or None, why not / what it covers)
CATALOGUE = [
    ("test_kane: test_one_dof, test_input_format", "mass-spring-damper", "kane_two_dof", "its one-mass case"),
    ("test_kane: test_two_dof", "two masses, springs, dampers", "kane_two_dof", ""),
    ("test_kane: test_pend; test_lagrange: test_simp_pen; test_jointsmethod: test_simple_pedulum; "
     "test_linearize: pendulum minimal", "simple pendulum", "kane_pendulum", ""),
    ("test_kane: test_rolling_disc", "rolling disc, lean-frame speeds, 2 no-slip rows", "rolling_disc_lean_frame", ""),
    ("test_kane: test_aux; test_kane2: test_aux_dep", "rolling disc with auxiliary speeds",
     "pivot_disc / rolling_disc", "the dynamics only: auxiliary speeds (constraint forces from speeds held at 0) "
     "are not in the format"),
    ("test_kane: test_parallel_axis", "cart and pendulum, inertia about the hinge", "parallel_axis",
     "inertia about the centre of mass: Iz - mA a^2 written by hand"),
    ("test_kane: test_implicit_kinematics", "free rigid body in quaternions", None,
     "coordinates with a dependent one (quaternion norm) and 6 speeds for 7 coordinates: the format's "
     "speed map P is square"),
    ("test_kane: test_issue_24887", "spherical pendulum, body-frame speeds (singular M)", "spherical_pendulum", ""),
    ("test_kane2: test_non_central_inertia, test_sub_qdot", "two-wheeled assembly on an inclined plane", None,
     "a speed with no coordinate (u2, the point D's velocity along A.y: sympy never says where D is) "
     "and an auxiliary speed (u3, for a constraint force)"),
    ("test_kane2: test_sub_qdot2", "rolling disc with dependent speeds", "rolling_disc", "the same disc"),
    ("test_kane3: test_bicycle", "Whipple bicycle (Meijaard et al. 2007 benchmark)", "whipple_bicycle",
     "8 coordinates (sympy's 4 with both wheels' spins and the rear contact point), the front contact's height "
     "as a holonomic constraint with a square root (sympy: pitch a dependent coordinate), 4 no-slip rows with "
     "multipliers (sympy: 3 dependent speeds); not in 30 s"),
    ("test_kane4: test_replace_qdots_in_force", "double pendulum, elbow spring-damper", "torsion_double_pendulum", ""),
    ("test_kane5: rolling disc", "rolling disc, disc-frame speeds", "rolling_disc", ""),
    ("test_lagrange: test_disc_on_an_incline_plane", "disc on an incline, y = R theta", "disc_on_incline", ""),
    ("test_lagrange: test_nonminimal_pendulum; test_linearize: pendulum nonminimal; test_system",
     "Cartesian pendulum, holonomic constraint", "nonminimal_pendulum", ""),
    ("test_lagrange: test_dub_pen; test_jointsmethod: test_complete_simple_double_pendulum",
     "double pendulum", "double_pendulum", ""),
    ("test_lagrange: test_rolling_disc; test_linearize: rolling disc lagrange", "rolling disc, rolling in L",
     "lagrange_rolling_disc", "kinetic_energy given (sympy's Lagrangian)"),
    ("test_lagrange2", "two damped springs in series", "two_damped_springs", ""),
    ("test_jointsmethod: test_two_dof_joints", "two prismatic joints, springs and dampers as reactions", "kane_two_dof", "the same chain"),
    ("test_jointsmethod: test_chaos_pendulum", "chaos pendulum", "chaos_pendulum", ""),
    ("test_jointsmethod: test_four_bar_linkage_with_manual_constraints", "four-bar linkage", "four_bar_linkage",
     "the loop as 2 holonomic constraints with multipliers (sympy: 2 dependent coordinates)"),
    ("test_system_class: test_cart_pendulum_kanes/_lagrange", "cart pendulum, torque actuator", "cart_pendulum",
     "before its holonomic constraint is added"),
    ("test_system_class: test_box_on_ground", "box with Coulomb friction", None,
     "an auxiliary speed for the normal force N (the friction is mu N): the format has no auxiliary equations"),
    ("test_linearize: test_linearize_rolling_disc_kane", "rolling disc with its centre as coordinates",
     "linearize_rolling_disc", "sympy solves q6 from a configuration constraint: here the height is a "
     "holonomic constraint with a multiplier, the 2 horizontal no-slip rows Pfaffian (sympy's third velocity "
     "row is the height's derivative)"),
    ("test_models: multi_mass_spring_damper", "n masses in series", "multi_mass_spring_damper", "n = 3"),
    ("test_models: n_link_pendulum_on_cart", "n-link pendulum on a cart", "n_link_pendulum_on_cart", "n = 2"),
]


def load_average() -> str:
    path = Path("/proc/loadavg")
    return " ".join(path.read_text().split()[:3]) if path.exists() else "?"


def in_process(name: str) -> dict:
    """Seconds of load + derive in this process after a warm-up, the slowest step, sympy's seconds
    and the disagreement."""
    from sympy.core.cache import clear_cache

    import test_rolling_disc as disc
    import test_sympy_mechanics_systems as t
    from lagrangelab.core import derive_equations, load_model, planar_arm

    derive_equations(load_model(planar_arm(1)))
    clear_cache()
    data = json.loads((FIXTURES / f"{name}.json").read_text())
    c0, t0 = time.process_time(), time.perf_counter()
    d = derive_equations(load_model(data))
    out = {"wall": time.perf_counter() - t0, "cpu": time.process_time() - c0}
    slow = max(d.steps, key=lambda s: s.seconds)
    out["slowest"] = f"{slow.id} {slow.seconds:.2f} s"
    t0 = time.perf_counter()
    if name in t.ALL:
        t.BUILDERS.get(name, t.linearize_rolling_disc)()
        out["sympy_s"] = time.perf_counter() - t0
        out["err"] = t.disagreement(name, d)
    elif name == "rolling_disc":
        disc.kane_disc()
        out["sympy_s"] = time.perf_counter() - t0
    elif name == "whipple_bicycle":
        from whipple_bicycle_reference import kane_bicycle

        kane_bicycle()
        out["sympy_s"] = time.perf_counter() - t0
    return out


def http_cold(names: list[str]) -> dict[str, str]:
    """Seconds of the first ``POST /api/derive`` of each model on one new default server."""
    import httpx

    from lagrangelab.api.app import create_app
    from lagrangelab.app import config
    from live_server import serve

    out = {}
    with serve(create_app(config.Settings(log_requests=False))) as port, \
            httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=120) as client:
        for name in names:
            data = json.loads((FIXTURES / f"{name}.json").read_text())
            t0 = time.perf_counter()
            r = client.post("/api/derive", json={"model": data})
            seconds = time.perf_counter() - t0
            out[name] = f"{seconds:.2f}" if r.status_code == 200 else f"{r.status_code} after {seconds:.1f} s"
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-http", action="store_true", help="skip the cold derivations over HTTP")
    args = parser.parse_args()
    print(f"== sympy's mechanics tests' systems (load average {load_average()})")
    for test, system, fixture, note in CATALOGUE:
        print(f"- {test}: {system} -> {fixture or 'no fixture'}{'; ' + note if note else ''}")
    names = sorted({f for _, _, f, _ in CATALOGUE if f} - {"pivot_disc / rolling_disc"} | {"pivot_disc"})
    cold = http_cold(names) if not args.no_http else {}
    print(f"\n{'fixture':<26} {'wall s':>7} {'cpu s':>7}  {'slowest step':<30} {'sympy s':>7} {'rel. diff':>9} "
          f"{'HTTP cold s':>11}")
    for name in names:
        o = in_process(name)
        err = f"{o['err']:9.0e}" if "err" in o else f"{'(test)':>9}"
        sym = f"{o['sympy_s']:7.2f}" if "sympy_s" in o else f"{'-':>7}"
        print(f"{name:<26} {o['wall']:7.2f} {o['cpu']:7.2f}  {o['slowest']:<30} {sym} {err} {cold.get(name, '-'):>11}",
              flush=True)
    print(f"(load average after: {load_average()})")


if __name__ == "__main__":
    main()
