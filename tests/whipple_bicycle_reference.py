"""sympy's Whipple bicycle (``test_kane3.py``), built the way that test builds it, for checking the
model fixture ``fixtures/sympy_mechanics/whipple_bicycle.json`` (issue 23). Nothing here imports
the engine.

:func:`kane_bicycle` is test_kane3's ``KanesMethod`` (the same frames, points, inertias, loads,
q_ind = (q1, q2, q5), q_dep = (q4), u_ind = (u2, u3, u5), u_dep = (u1, u4, u6), the three velocity
constraints of the front contact, Cramer's rule), with the benchmark's numbers (``BENCHMARK``,
test_kane3's ``val_dict``) substituted before the equations are formed, so that sympy forms them in
seconds. :data:`SYMPY_A` is the matrix test_kane3 asserts: the linearized lean and steer equations
at forward speed v, x = (q2, q5, u2, u5), ẋ = A x.
"""

from __future__ import annotations

from functools import cache

import sympy as sp
from sympy import acos, cos, pi, sin, sqrt
from sympy.physics.mechanics import (
    KanesMethod,
    Point,
    ReferenceFrame,
    RigidBody,
    dot,
    dynamicsymbols,
    inertia,
    msubs,
)

from mechanics_reference import R


def _benchmark() -> dict[str, sp.Float]:
    """test_kane3's val_dict (Meijaard et al. 2007 in the model's frames), as it computes it."""
    rad_rear, rad_front = 0.3, 0.35
    hta = (pi / 2 - pi / 10).evalf()
    trail = 0.08
    rake = (-(trail * sin(hta) - (rad_front * cos(hta)))).evalf()
    wb, frame_x, frame_z, fork_x, fork_z = 1.02, 0.3, 0.9, 0.9, 0.7
    frame_length = (wb * sin(hta) - (rake - (rad_front - rad_rear) * cos(hta))).evalf()
    frame_norm = ((frame_z - rad_rear - (frame_x / sin(hta)) * cos(hta)) * sin(hta)).evalf()
    frame_par = (frame_x / sin(hta) + (frame_z - rad_rear - frame_x / sin(hta) * cos(hta)) * cos(hta)).evalf()
    ta, tb = fork_z - rad_front, wb - fork_x
    tc = sqrt(ta ** 2 + tb ** 2).evalf()
    fork_l = (wb * cos(hta) - (rad_front - rad_rear) * sin(hta)).evalf()
    fork_norm = (rake + (tc * sin(pi / 2 - hta - acos(ta / tc)))).evalf()
    fork_par = (tc * cos((pi / 2 - hta) - acos(ta / tc)) - fork_l).evalf()
    values = {"WFrad": rad_front, "WRrad": rad_rear, "htangle": hta, "forkoffset": rake, "forklength": fork_l,
              "framelength": frame_length, "forkcg1": fork_par, "forkcg3": fork_norm, "framecg1": frame_norm,
              "framecg3": frame_par, "Iwr11": 0.0603, "Iwr22": 0.12, "Iwf11": 0.1405, "Iwf22": 0.28,
              "Ifork11": 0.05892, "Ifork22": 0.06, "Ifork33": 0.00708, "Ifork31": 0.00756, "Iframe11": 9.2,
              "Iframe22": 11, "Iframe33": 2.8, "Iframe31": -2.4, "mfork": 4, "mframe": 85, "mwf": 3, "mwr": 2,
              "g": 9.81}
    return {k: sp.Float(v, 15) for k, v in values.items()}


BENCHMARK = _benchmark()

_v = R("v")
#: test_kane3's ``Res``: ẋ = A x, x = (q2, q5, u2, u5), at forward speed v (its tolerance 1e-12, v = 0..5)
SYMPY_A = sp.Matrix([
    [0, 0, 1.0, 0],
    [0, 0, 0, 1.0],
    [9.48977444677355, -0.891197738059089 * _v ** 2 - 0.571523173729245, -0.105522449805691 * _v, -0.330515398992311 * _v],
    [11.7194768719633, -1.97171508499972 * _v ** 2 + 30.9087533932407, 3.67680523332152 * _v, -3.08486552743311 * _v],
])


@cache
def kane_bicycle() -> dict[str, sp.Matrix]:
    """test_kane3's bicycle by KanesMethod at the benchmark's numbers, in plain symbols q1, q2, q4, q5,
    u1..u6 (and u1_dot..): ``mass_matrix``, ``forcing`` (M u̇ = F, all six speeds, the velocity
    constraints' rows included), with :func:`bicycle_constraints`'s two."""
    kane, bodies, loads, plain, _ = _system()
    kane.kanes_equations(bodies, loads)
    return bicycle_constraints() | {k: msubs(v, plain) for k, v in (("mass_matrix", kane.mass_matrix), ("forcing", kane.forcing))}


@cache
def bicycle_constraints() -> dict[str, sp.Matrix]:
    """test_kane3's ``velocity_constraints`` (the front contact's velocity along Y.x, Y.y, Y.z: 3
    rows, linear in u) and ``configuration_constraint`` (its height, 1 row), in plain symbols."""
    *_, plain, constraints = _system()
    return {k: msubs(v, plain) for k, v in constraints.items()}


@cache
def _system():
    """(the KanesMethod before its equations, bodies, loads, the map to plain symbols, the constraints)."""
    q1, q2, q4, q5 = dynamicsymbols("q1 q2 q4 q5")
    q1d, q2d, q4d, q5d = dynamicsymbols("q1 q2 q4 q5", 1)
    u1, u2, u3, u4, u5, u6 = dynamicsymbols("u1 u2 u3 u4 u5 u6")
    p = {k: v for k, v in BENCHMARK.items()}
    WFrad, WRrad, htangle, forkoffset = (p[k] for k in ("WFrad", "WRrad", "htangle", "forkoffset"))
    forklength, framelength, forkcg1, forkcg3 = (p[k] for k in ("forklength", "framelength", "forkcg1", "forkcg3"))
    framecg1, framecg3, g = p["framecg1"], p["framecg3"], p["g"]
    mframe, mfork, mwf, mwr = p["mframe"], p["mfork"], p["mwf"], p["mwr"]

    N = ReferenceFrame("N")
    Y = N.orientnew("Y", "Axis", [q1, N.z])
    Rl = Y.orientnew("R", "Axis", [q2, Y.x])
    Frame = Rl.orientnew("Frame", "Axis", [q4 + htangle, Rl.y])
    WR = ReferenceFrame("WR")
    TempFrame = Frame.orientnew("TempFrame", "Axis", [-htangle, Frame.y])
    Fork = Frame.orientnew("Fork", "Axis", [q5, Frame.x])
    TempFork = Fork.orientnew("TempFork", "Axis", [-htangle, Fork.y])
    WF = ReferenceFrame("WF")
    WR_cont = Point("WR_cont")
    WR_mc = WR_cont.locatenew("WR_mc", WRrad * Rl.z)
    Steer = WR_mc.locatenew("Steer", framelength * Frame.z)
    Frame_mc = WR_mc.locatenew("Frame_mc", -framecg1 * Frame.x + framecg3 * Frame.z)
    Fork_mc = Steer.locatenew("Fork_mc", -forkcg1 * Fork.x + forkcg3 * Fork.z)
    WF_mc = Steer.locatenew("WF_mc", forklength * Fork.x + forkoffset * Fork.z)
    WF_cont = WF_mc.locatenew("WF_cont", WFrad * (dot(Fork.y, Y.z) * Fork.y - Y.z).normalize())
    Y.set_ang_vel(N, u1 * Y.z)
    Rl.set_ang_vel(Y, u2 * Rl.x)
    WR.set_ang_vel(Frame, u3 * Frame.y)
    Frame.set_ang_vel(Rl, u4 * Frame.y)
    Fork.set_ang_vel(Frame, u5 * Fork.x)
    WF.set_ang_vel(Fork, u6 * Fork.y)
    WR_cont.set_vel(N, 0)
    WR_mc.v2pt_theory(WR_cont, N, WR)
    Steer.v2pt_theory(WR_mc, N, Frame)
    Frame_mc.v2pt_theory(WR_mc, N, Frame)
    Fork_mc.v2pt_theory(Steer, N, Fork)
    WF_mc.v2pt_theory(Steer, N, Fork)
    WF_cont.v2pt_theory(WF_mc, N, WF)
    frame_I = (inertia(TempFrame, p["Iframe11"], p["Iframe22"], p["Iframe33"], 0, 0, p["Iframe31"]), Frame_mc)
    fork_I = (inertia(TempFork, p["Ifork11"], p["Ifork22"], p["Ifork33"], 0, 0, p["Ifork31"]), Fork_mc)
    bodies = [RigidBody("BodyFrame", Frame_mc, Frame, mframe, frame_I),
              RigidBody("BodyFork", Fork_mc, Fork, mfork, fork_I),
              RigidBody("BodyWR", WR_mc, WR, mwr, (inertia(Frame, p["Iwr11"], p["Iwr22"], p["Iwr11"]), WR_mc)),
              RigidBody("BodyWF", WF_mc, WF, mwf, (inertia(Fork, p["Iwf11"], p["Iwf22"], p["Iwf11"]), WF_mc))]
    kd = [q1d - u1, q2d - u2, q4d - u4, q5d - u5]
    speed_cons = [WF_cont.vel(N) & Y.x, WF_cont.vel(N) & Y.y, WF_cont.vel(N) & Y.z]
    coord_cons = [WF_cont.pos_from(WR_cont) & Y.z]
    loads = [(Frame_mc, -mframe * g * Y.z), (Fork_mc, -mfork * g * Y.z), (WF_mc, -mwf * g * Y.z),
             (WR_mc, -mwr * g * Y.z)]
    kane = KanesMethod(N, q_ind=[q1, q2, q5], q_dependent=[q4], configuration_constraints=coord_cons,
                       u_ind=[u2, u3, u5], u_dependent=[u1, u4, u6], velocity_constraints=speed_cons,
                       kd_eqs=kd, constraint_solver="CRAMER")
    funcs = [q1, q2, q4, q5, u1, u2, u3, u4, u5, u6]
    plain = {f.diff(): R(f"{f.name}_dot") for f in funcs} | {f: R(f.name) for f in funcs}
    constraints = {"velocity_constraints": sp.Matrix(speed_cons), "configuration_constraint": sp.Matrix(coord_cons)}
    return kane, bodies, loads, plain, constraints
