"""Independent references for the derivation engine's tests.

Nothing here imports the engine's derivation code: the built-in systems are rebuilt by hand with
``sympy.physics.mechanics`` (``LagrangesMethod`` over ``Particle``/``RigidBody`` with gravity,
springs and dampers as applied forces), and the zero test is the plain
``simplify(expand(TR8(e))) == 0`` with a 30-digit random-point fallback for large expressions.

Symbols follow the contract: a coordinate ``q1`` is ``Symbol("q1", real=True)``, its rate
``q1_dot``, its acceleration ``q1_ddot``; parameters are real symbols by name.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import sympy as sp
from sympy.physics import mechanics as me
from sympy.simplify.fu import TR8

__all__ = [
    "R", "plain_symbols", "to_plain", "is_identically_zero", "assert_identically_zero",
    "Reference", "REFERENCES", "planar_reference", "spong_two_link", "STEP_IDS",
]

#: The contract's step ids, in order (written out here, not taken from the engine).
STEP_IDS = [
    "kinematics", "virtual_displacements", "generalized_forces", "dalembert", "kinetic_energy",
    "potential_energy", "lagrangian", "partial_qdot", "time_derivative", "partial_q",
    "euler_lagrange", "mass_matrix", "christoffel", "coriolis", "gravity", "canonical_form",
    "skew_symmetry", "regressor",
]


def R(name: str) -> sp.Symbol:
    """A real symbol, as the engine declares every name of a model."""
    return sp.Symbol(name, real=True)


def plain_symbols(names: Sequence[str]) -> tuple[list[sp.Symbol], list[sp.Symbol], list[sp.Symbol]]:
    """(q, q̇, q̈) as plain real symbols ``x``, ``x_dot``, ``x_ddot``."""
    return [R(n) for n in names], [R(f"{n}_dot") for n in names], [R(f"{n}_ddot") for n in names]


def to_plain(expr, dyn: Sequence[sp.Function], names: Sequence[str]):
    """Replace q(t), q'(t), q''(t) by the plain symbols (second derivatives first)."""
    t = me.dynamicsymbols._t
    q, qd, qdd = plain_symbols(names)
    sub = {}
    for f, a, b, c in zip(dyn, q, qd, qdd):
        sub[f.diff(t, 2)] = c
        sub[f.diff(t)] = b
        sub[f] = a
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(lambda e: sp.sympify(e).xreplace(sub))
    return sp.sympify(expr).xreplace(sub)


def _numeric_zero(expr: sp.Expr, trials: int = 6, seed: int = 2024) -> bool:
    rng = random.Random(seed)
    syms = sorted(expr.free_symbols, key=str)
    scale = 1
    for _ in range(trials):
        point = {s: sp.Float(rng.uniform(0.2, 1.9) * rng.choice((1, -1)), 30) for s in syms}
        value = sp.N(expr.xreplace(point), 30)
        if abs(complex(value)) > sp.Float("1e-20") * scale:
            return False
    return True


def is_identically_zero(expr: sp.Expr, numeric_fallback_ops: int = 400) -> bool:
    """``simplify(expand(TR8(e))) == 0``; past ``numeric_fallback_ops`` operations a 30-digit
    evaluation at 6 random points decides (a random point refutes a non-zero expression first)."""
    expr = sp.sympify(expr)
    e = sp.expand(expr)
    if e == 0:
        return True
    if not _numeric_zero(e, trials=2, seed=99):
        return False
    e = sp.expand(TR8(e))
    if e == 0:
        return True
    if sp.count_ops(e) <= numeric_fallback_ops and sp.simplify(e) == 0:
        return True
    return _numeric_zero(e)


def assert_identically_zero(expr: sp.Expr, what: str = "") -> None:
    assert is_identically_zero(expr), f"{what} is not identically zero: {sp.expand(expr)}"


@dataclass
class Reference:
    """A system built with LagrangesMethod, in plain symbols.

    ``mass_matrix`` is LM's M; ``eom`` the Euler-Lagrange expressions with every applied force
    (gravity, springs, dampers, the model's own forces) moved to the left: eom = 0 is the motion
    with zero inputs. ``raw_mass_matrix`` is LM's M before any simplification.
    """

    coordinates: list[str]
    mass_matrix: sp.Matrix
    eom: sp.Matrix
    kinetic_energy: sp.Expr
    extra: dict = field(default_factory=dict)
    potential_energy: sp.Expr = sp.Integer(0)  # −Σ m_i g·r_i (+ springs, added by the builder)


def planar_reference(
    coordinates: Sequence[str],
    bodies: Callable[[dict[str, sp.Function]], list[dict]],
    gravity: tuple | None = None,
    forces: Callable[[dict, me.ReferenceFrame, dict], list] | None = None,
    nonhol: Callable[[dict], list] | None = None,
    hol: Callable[[dict], list] | None = None,
) -> Reference:
    """LagrangesMethod for bodies given as dicts ``{name, mass, com: (x, y, z), angle?, izz?}``
    in dynamicsymbols; gravity (a vector in N components) enters as a force m·g at each centre."""
    t = me.dynamicsymbols._t
    dyn = {n: me.dynamicsymbols(n) for n in coordinates}
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    parts, forcelist, points = [], [], {}
    V = sp.Integer(0)
    for b in bodies(dyn):
        P = O.locatenew(b["name"], b["com"][0] * N.x + b["com"][1] * N.y + b["com"][2] * N.z)
        P.set_vel(N, P.pos_from(O).dt(N))
        points[b["name"]] = P
        if b.get("angle") is not None:
            B = me.ReferenceFrame(f"F_{b['name']}")
            B.orient_axis(N, N.z, b["angle"])
            body = me.RigidBody(b["name"], P, B, b["mass"], (me.inertia(B, 0, 0, b["izz"]), P))
        else:
            body = me.Particle(b["name"], P, b["mass"])
        parts.append(body)
        if gravity is not None:
            forcelist.append((P, b["mass"] * (gravity[0] * N.x + gravity[1] * N.y + gravity[2] * N.z)))
            V -= b["mass"] * sum((gk * rk for gk, rk in zip(gravity, b["com"])), sp.Integer(0))
    if forces is not None:
        forcelist += forces(dyn, N, {"O": O, **points})
    L = me.Lagrangian(N, *parts)
    qs = [dyn[n] for n in coordinates]
    kwargs = {}
    if nonhol is not None:
        kwargs["nonhol_coneqs"] = nonhol(dyn)
    if hol is not None:
        kwargs["hol_coneqs"] = hol(dyn)
    LM = me.LagrangesMethod(L, qs, forcelist=forcelist or None, frame=N, **kwargs)
    eom = LM.form_lagranges_equations()
    K = sum((p.kinetic_energy(N) for p in parts), sp.Integer(0))
    extra = {"raw_mass_matrix": LM.mass_matrix, "dyn": dyn}
    if nonhol is not None or hol is not None:
        extra["lam"] = list(LM.lam_vec)
    names = list(coordinates)
    out = Reference(names, to_plain(LM.mass_matrix, qs, names), to_plain(eom, qs, names), to_plain(K, qs, names), extra)
    out.potential_energy = to_plain(V, qs, names)
    out.extra["lagrangian_dyn"] = K - V  # in dynamicsymbols, for d/dt
    if nonhol is not None or hol is not None:
        out.extra["lam"] = [to_plain(lam, qs, names) for lam in extra["lam"]]
    _ = t
    return out


# ---- the built-in systems, rebuilt by hand -------------------------------------------------------


def _mass_spring_damper() -> Reference:
    m, b, k = R("m"), R("b"), R("k")
    t = me.dynamicsymbols._t

    def forces(dyn, N, pts):
        x = dyn["x"]
        return [(pts["mass"], (-k * x - b * x.diff(t)) * N.x)]

    ref = planar_reference(["x"], lambda d: [{"name": "mass", "mass": m, "com": (d["x"], 0, 0)}], forces=forces)
    ref.potential_energy += k * R("x") ** 2 / 2
    ref.extra["lagrangian_dyn"] -= k * ref.extra["dyn"]["x"] ** 2 / 2
    return ref


def _pendulum() -> Reference:
    m, l, g = R("m"), R("l"), R("g")
    return planar_reference(
        ["theta"],
        lambda d: [{"name": "bob", "mass": m, "com": (l * sp.sin(d["theta"]), -l * sp.cos(d["theta"]), 0)}],
        gravity=(0, -g, 0),
    )


def _pendulum_xy() -> Reference:
    """The bob as a free particle at (x, y); LagrangesMethod's own holonomic constraint."""
    m, l, g = R("m"), R("l"), R("g")
    return planar_reference(
        ["x", "y"],
        lambda d: [{"name": "bob", "mass": m, "com": (d["x"], d["y"], 0)}],
        gravity=(0, -g, 0),
        hol=lambda d: [d["x"] ** 2 + d["y"] ** 2 - l**2],
    )


def _two_link_point_masses() -> Reference:
    m1, m2, l1, l2, g = (R(n) for n in ("m1", "m2", "l1", "l2", "g"))

    def bodies(d):
        q1, q2 = d["q1"], d["q2"]
        A = (l1 * sp.cos(q1), l1 * sp.sin(q1), 0)
        return [
            {"name": "A", "mass": m1, "com": A},
            {"name": "B", "mass": m2, "com": (A[0] + l2 * sp.cos(q1 + q2), A[1] + l2 * sp.sin(q1 + q2), 0)},
        ]

    return planar_reference(["q1", "q2"], bodies, gravity=(0, -g, 0))


def _arm(n: int) -> Reference:
    g = R("g")

    def bodies(d):
        out, x, y, angle = [], sp.Integer(0), sp.Integer(0), sp.Integer(0)
        for i in range(1, n + 1):
            angle = angle + d[f"q{i}"]
            lc = R(f"lc{i}")
            out.append({
                "name": f"link{i}", "mass": R(f"m{i}"), "angle": angle, "izz": R(f"I{i}"),
                "com": (x + lc * sp.cos(angle), y + lc * sp.sin(angle), 0),
            })
            if i < n:
                x, y = x + R(f"l{i}") * sp.cos(angle), y + R(f"l{i}") * sp.sin(angle)
        return out

    return planar_reference([f"q{i}" for i in range(1, n + 1)], bodies, gravity=(0, -g, 0))


def _cart_pole() -> Reference:
    mc, mp, lp, Ip, g = (R(n) for n in ("mc", "mp", "lp", "Ip", "g"))

    def bodies(d):
        x, th = d["x"], d["theta"]
        return [
            {"name": "cart", "mass": mc, "com": (x, 0, 0)},
            {"name": "pole", "mass": mp, "com": (x - lp * sp.sin(th), lp * sp.cos(th), 0), "angle": th, "izz": Ip},
        ]

    return planar_reference(["x", "theta"], bodies, gravity=(0, -g, 0))


def _chassis(d):
    m, Iz, xb, yb = R("m"), R("I_z"), R("x_bc"), R("y_bc")
    X, Y, psi = d["X"], d["Y"], d["psi"]
    return [{
        "name": "chassis", "mass": m, "angle": psi, "izz": Iz,
        "com": (X + xb * sp.cos(psi) - yb * sp.sin(psi), Y + xb * sp.sin(psi) + yb * sp.cos(psi), 0),
    }]


def _mobile_robot() -> Reference:
    return planar_reference(["X", "Y", "psi"], _chassis)


def _differential_drive() -> Reference:
    b, rho, tR, tL = R("b"), R("rho"), R("tau_R"), R("tau_L")
    t = me.dynamicsymbols._t

    def forces(d, N, pts):
        X, Y, psi = d["X"], d["Y"], d["psi"]
        out = []
        for name, sgn, tau in (("right", 1, tR), ("left", -1, tL)):
            P = pts["O"].locatenew(name, (X + sgn * b * sp.sin(psi)) * N.x + (Y - sgn * b * sp.cos(psi)) * N.y)
            P.set_vel(N, P.pos_from(pts["O"]).dt(N))
            out.append((P, tau / rho * (sp.cos(psi) * N.x + sp.sin(psi) * N.y)))
        return out

    def nonhol(d):
        X, Y, psi = d["X"], d["Y"], d["psi"]
        return [-sp.sin(psi) * X.diff(t) + sp.cos(psi) * Y.diff(t)]

    return planar_reference(["X", "Y", "psi"], _chassis, forces=forces, nonhol=nonhol)


#: builtin id → builder of its independent reference
REFERENCES: dict[str, Callable[[], Reference]] = {
    "mass_spring_damper": _mass_spring_damper,
    "pendulum": _pendulum,
    "two_link_point_masses": _two_link_point_masses,
    "two_link_arm": lambda: _arm(2),
    "three_link_arm": lambda: _arm(3),
    "cart_pole": _cart_pole,
    "pendulum_xy": _pendulum_xy,
    "mobile_robot": _mobile_robot,
    "differential_drive": _differential_drive,
}


def spong_two_link() -> dict[str, sp.Expr | sp.Matrix]:
    """The two-link arm by hand (Spong, Hutchinson & Vidyasagar, §7.4), gravity along −y.

    M11 = m1 lc1² + m2(l1² + lc2² + 2 l1 lc2 cos q2) + I1 + I2, M12 = m2(lc2² + l1 lc2 cos q2) + I2,
    M22 = m2 lc2² + I2; h = −m2 l1 lc2 sin q2, C = [[h q̇2, h(q̇1 + q̇2)], [−h q̇1, 0]];
    g1 = (m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1 + q2), g2 = m2 lc2 g cos(q1 + q2).
    """
    m1, m2, l1, lc1, lc2, I1, I2, g = (R(n) for n in ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2", "g"))
    (q1, q2), (qd1, qd2), (qdd1, qdd2) = plain_symbols(["q1", "q2"])
    M = sp.Matrix([
        [m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * sp.cos(q2)) + I1 + I2, m2 * (lc2**2 + l1 * lc2 * sp.cos(q2)) + I2],
        [m2 * (lc2**2 + l1 * lc2 * sp.cos(q2)) + I2, m2 * lc2**2 + I2],
    ])
    h = -m2 * l1 * lc2 * sp.sin(q2)
    C = sp.Matrix([[h * qd2, h * (qd1 + qd2)], [-h * qd1, 0]])
    gv = sp.Matrix([
        (m1 * lc1 + m2 * l1) * g * sp.cos(q1) + m2 * lc2 * g * sp.cos(q1 + q2),
        m2 * lc2 * g * sp.cos(q1 + q2),
    ])
    qd, qdd = sp.Matrix([qd1, qd2]), sp.Matrix([qdd1, qdd2])
    K = (qd.T * M * qd)[0, 0] / 2
    V = m1 * g * lc1 * sp.sin(q1) + m2 * g * (l1 * sp.sin(q1) + lc2 * sp.sin(q1 + q2))
    Mdot = M.diff(q2) * qd2
    # c[i][j][k] (0-based), C_kj = Σ_i c_ijk q̇_i
    c = [[[sp.Integer(0)] * 2 for _ in range(2)] for _ in range(2)]
    c[1][0][0] = c[0][1][0] = c[1][1][0] = h
    c[0][0][1] = -h
    return {
        "M": M, "C": C, "g": gv, "h": h, "K": K, "V": V, "L": K - V,
        "partial_qdot": M * qd, "time_derivative": M * qdd + Mdot * qd,
        "partial_q": sp.Matrix([-gv[0], h * qd1**2 + h * qd1 * qd2 - gv[1]]),
        "equations": M * qdd + C * qd + gv, "christoffel": c,
    }
