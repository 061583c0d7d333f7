"""sympy's own equations for the systems of sympy's mechanics tests (issue 23), built the way
sympy's tests build them (``KanesMethod``, ``LagrangesMethod``, ``JointsMethod`` and
``sympy.physics.mechanics.models``), in plain real symbols: each builder returns ``(M, F)`` with
M ẍ = F (F the forcing at ẍ = 0; for a holonomic constraint, ``LagrangesMethod.rhs()``'s
accelerations instead, see :func:`disc_on_incline`). Nothing here imports the engine.
"""

from __future__ import annotations

import warnings

import sympy as sp
from sympy.physics import mechanics as me
from sympy.physics.mechanics import models

from mechanics_reference import R

t = me.dynamicsymbols._t


def plain(expr, functions, rates: dict | None = None):
    """q(t) → q, q'(t) → q_dot, q''(t) → q_ddot; ``rates`` maps a speed u(t) to its q's name."""
    sub = {}
    for f in functions:
        sub[f.diff(t, 2)] = R(f"{f.name}_ddot")
        sub[f.diff(t)] = R(f"{f.name}_dot")
        sub[f] = R(f.name)
    for u, name in (rates or {}).items():
        sub[u.diff(t)] = R(f"{name}_ddot")
        sub[u] = R(f"{name}_dot")
    params = {s: R(s.name) for s in sp.Matrix(expr).free_symbols if isinstance(s, sp.Symbol) and s != t}
    return me.msubs(sp.Matrix(expr), sub).xreplace(params)


def multi_mass_spring_damper():
    kane = models.multi_mass_spring_damper(3, apply_gravity=True, apply_external_forces=True)
    x, v = me.dynamicsymbols("x:3"), me.dynamicsymbols("v:3")
    f = me.dynamicsymbols("f:3")
    rates = {vi: xi.name for vi, xi in zip(v, x)}
    return plain(kane.mass_matrix, [*x, *f], rates), plain(kane.forcing, [*x, *f], rates)


def n_link_pendulum_on_cart():
    kane = models.n_link_pendulum_on_cart(2, cart_force=True, joint_torques=True)
    q, u = me.dynamicsymbols("q:3"), me.dynamicsymbols("u:3")
    inputs = me.dynamicsymbols("F T1 T2")
    rates = {ui: qi.name for ui, qi in zip(u, q)}
    return plain(kane.mass_matrix, [*q, *inputs], rates), plain(kane.forcing, [*q, *inputs], rates)


def double_pendulum():
    """test_lagrange.py's test_dub_pen: two particles, absolute angles, the potentials given."""
    q1, q2 = me.dynamicsymbols("q1 q2")
    l, m, g = sp.symbols("l m g")
    N = me.ReferenceFrame("N")
    A, B = N.orientnew("A", "Axis", [q1, N.z]), N.orientnew("B", "Axis", [q2, N.z])
    O = me.Point("O")
    O.set_vel(N, 0)
    P = O.locatenew("P", l * A.x)
    Rp = P.locatenew("R", l * B.x)
    P.v2pt_theory(O, N, A)
    Rp.v2pt_theory(P, N, B)
    ParP, ParR = me.Particle("ParP", P, m), me.Particle("ParR", Rp, m)
    ParP.potential_energy = -m * g * l * sp.cos(q1)
    ParR.potential_energy = -m * g * l * sp.cos(q1) - m * g * l * sp.cos(q2)
    lm = me.LagrangesMethod(me.Lagrangian(N, ParP, ParR), [q1, q2])
    lm.form_lagranges_equations()
    return plain(lm.mass_matrix, [q1, q2]), plain(lm.forcing, [q1, q2])


def two_damped_springs():
    """test_lagrange2.py's test_lagrange_2forces: two particles, springs as potentials, friction forces."""
    q1, q2 = me.dynamicsymbols("q1 q2")
    m, k, nu = sp.symbols("m k nu")
    N, O = me.ReferenceFrame("N"), me.Point("O")
    P1, P2 = O.locatenew("P1", q1 * N.x), O.locatenew("P2", q2 * N.x)
    P1.set_vel(N, q1.diff() * N.x)
    P2.set_vel(N, q2.diff() * N.x)
    p1, p2 = me.Particle("p1", P1, m), me.Particle("p2", P2, m)
    p1.potential_energy = k * q1 ** 2 / 2
    p2.potential_energy = k * (q1 - q2) ** 2 / 2
    forces = [(P1, -nu * q1.diff() * N.x), (P2, -nu * q2.diff() * N.x)]
    lm = me.LagrangesMethod(me.Lagrangian(N, p1, p2), (q1, q2), forcelist=forces, frame=N)
    lm.form_lagranges_equations()
    return plain(lm.mass_matrix, [q1, q2]), plain(lm.forcing, [q1, q2])


def chaos_pendulum():
    """test_jointsmethod.py's test_chaos_pendulum: two pin joints, JointsMethod (speeds u = q̇)."""
    mA, mB, lA, lB, IAxx, IBxx, IByy, IBzz, g = sp.symbols("mA mB lA lB IAxx IBxx IByy IBzz g")
    theta, phi, omega, alpha = me.dynamicsymbols("theta phi omega alpha")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        A, B = me.ReferenceFrame("A"), me.ReferenceFrame("B")
        rod = me.Body("rod", mass=mA, frame=A, central_inertia=me.inertia(A, IAxx, IAxx, 0))
        plate = me.Body("plate", mass=mB, frame=B, central_inertia=me.inertia(B, IBxx, IByy, IBzz))
        C = me.Body("C")
        J1 = me.PinJoint("J1", C, rod, coordinates=theta, speeds=omega, child_point=-lA * rod.z, joint_axis=C.y)
        J2 = me.PinJoint("J2", rod, plate, coordinates=phi, speeds=alpha, parent_point=(lB - lA) * rod.z,
                         joint_axis=rod.z)
        rod.apply_force(mA * g * C.z)
        plate.apply_force(mB * g * C.z)
        method = me.JointsMethod(C, J1, J2)
        method.form_eoms()
    rates = {omega: "theta", alpha: "phi"}
    return plain(method.mass_matrix, [theta, phi], rates), plain(method.forcing, [theta, phi], rates)


def disc_on_incline():
    """test_lagrange.py's test_disc_on_an_incline_plane: LagrangesMethod with the holonomic
    constraint y = R θ; returns (None, the accelerations (ÿ, θ̈) of ``rhs()``)."""
    y, theta = me.dynamicsymbols("y theta")
    m, g, Rr, l, alpha = sp.symbols("m g R l alpha")
    N = me.ReferenceFrame("N")
    A = N.orientnew("A", "Axis", [sp.pi / 2 - alpha, N.z])
    B = A.orientnew("B", "Axis", [-theta, A.z])
    Do = me.Point("Do")
    Do.set_vel(N, y.diff() * A.x)
    D = me.RigidBody("D", Do, B, m, (m * Rr ** 2 / 2 * (B.z | B.z), Do))
    D.potential_energy = m * g * (l - y) * sp.sin(alpha)
    lm = me.LagrangesMethod(me.Lagrangian(N, D), [y, theta], hol_coneqs=[y - Rr * theta])
    lm.form_lagranges_equations()
    return None, plain(lm.rhs()[2:4, 0], [y, theta])


def _kane(frame, q, u, bodies, loads, kd=None):
    """KanesMethod with u = q̇ (or the kinematic equations ``kd``), in plain symbols."""
    km = me.KanesMethod(frame, q, u, kd or [qi.diff() - ui for qi, ui in zip(q, u)])
    km.kanes_equations(bodies, loads)
    rates = {ui: qi.name for ui, qi in zip(u, q)}
    specified = sorted(me.find_dynamicsymbols(km.forcing) - set(q) - set(u) - {x.diff() for x in [*q, *u]}, key=str)
    return plain(km.mass_matrix, [*q, *specified], rates), plain(km.forcing, [*q, *specified], rates)


def kane_two_dof():
    """test_kane.py's test_two_dof: P2 moves with u1 + u2, springs and dampers as forces (kd q̇1/2 = u1/2, 2 q̇2 = 2 u2)."""
    q1, q2, u1, u2 = me.dynamicsymbols("q1 q2 u1 u2")
    m, c1, c2, k1, k2 = sp.symbols("m c1 c2 k1 k2")
    N, P1, P2 = me.ReferenceFrame("N"), me.Point("P1"), me.Point("P2")
    P1.set_vel(N, u1 * N.x)
    P2.set_vel(N, (u1 + u2) * N.x)
    loads = [(P1, (-k1 * q1 - c1 * u1 + k2 * q2 + c2 * u2) * N.x), (P2, (-k2 * q2 - c2 * u2) * N.x)]
    kd = [q1.diff() / 2 - u1 / 2, 2 * q2.diff() - 2 * u2]
    return _kane(N, [q1, q2], [u1, u2], [me.Particle("pa1", P1, m), me.Particle("pa2", P2, m)], loads, kd)


def kane_pendulum():
    """test_kane.py's test_pend: the particle's velocity given, gravity m g N.x."""
    q, u = me.dynamicsymbols("q u")
    m, l, g = sp.symbols("m l g")
    N, P = me.ReferenceFrame("N"), me.Point("P")
    P.set_vel(N, -l * u * sp.sin(q) * N.x + l * u * sp.cos(q) * N.y)
    return _kane(N, [q], [u], [me.Particle("pa", P, m)], [(P, m * g * N.x)])


def parallel_axis():
    """test_kane.py's test_parallel_axis: the pendulum's inertia about the cart point C."""
    g, k, ls, a, mA, mC = sp.symbols("g k ls a mA mC")
    F = me.dynamicsymbols("F")
    Ix, Iy, Iz = sp.symbols("Ix Iy Iz")
    q1, q2, u1, u2 = me.dynamicsymbols("q1 q2 u1 u2")
    N, A = me.ReferenceFrame("N"), me.ReferenceFrame("A")
    A.orient(N, "Axis", [-q2, N.z])
    A.set_ang_vel(N, -u2 * N.z)
    O = me.Point("O")
    C = O.locatenew("C", q1 * N.x)
    Ao = C.locatenew("Ao", a * A.y)
    O.set_vel(N, 0)
    C.set_vel(N, u1 * N.x)
    Ao.v2pt_theory(C, N, A)
    bodies = [me.Particle("Cart", C, mC), me.RigidBody("Pendulum", Ao, A, mA, (me.inertia(A, Ix, Iy, Iz), C))]
    loads = [(Ao, -N.y * g * mA), (C, -N.y * g * mC), (C, -N.x * k * (q1 - ls)), (C, N.x * F)]
    return _kane(N, [q1, q2], [u1, u2], bodies, loads)


def torsion_double_pendulum():
    """test_kane4.py's test_replace_qdots_in_force: the torque σ q2 + δ q̇2 between the rods."""
    q1, q2, u1, u2 = me.dynamicsymbols("q1 q2 u1 u2")
    l, m, sig, delta = sp.symbols("l m sigma delta")
    N = me.ReferenceFrame("N")
    A = N.orientnew("A", "Axis", (q1, N.z))
    B = A.orientnew("B", "Axis", (q2, N.z))
    O = me.Point("O")
    O.set_vel(N, 0)
    P = O.locatenew("P", l * A.x)
    P.v2pt_theory(O, N, A)
    Q = P.locatenew("Q", l * B.x)
    Q.v2pt_theory(P, N, B)
    Ta = (sig * q2 + delta * q2.diff()) * N.z
    return _kane(N, [q1, q2], [u1, u2], [me.Particle("Ap", P, m), me.Particle("Bp", Q, m)], [(A, Ta), (B, -Ta)])


def cart_pendulum():
    """test_system_class.py's test_cart_pendulum_kanes: System with a PrismaticJoint, a PinJoint,
    gravity, the force F and a TorqueActuator k qp (before its holonomic constraint is added)."""
    g, l, mc, mp, k = sp.symbols("g l mc mp k")
    F, qp, qc, up, uc = me.dynamicsymbols("F qp qc up uc")
    rail, cart, bob = me.RigidBody("rail"), me.RigidBody("cart", mass=mc), me.Particle("bob", mass=mp)
    bob_frame = me.ReferenceFrame("bob_frame")
    system = me.System.from_newtonian(rail)
    slider = me.PrismaticJoint("slider", rail, cart, qc, uc, joint_axis=rail.x)
    pin = me.PinJoint("pin", cart, bob, qp, up, joint_axis=cart.z, child_interframe=bob_frame,
                      child_point=l * bob_frame.y)
    system.add_joints(slider, pin)
    system.apply_uniform_gravity(-g * system.y)
    system.add_loads((cart.masscenter, F * rail.x))
    system.add_actuators(me.TorqueActuator(k * qp, cart.z, bob_frame, cart))
    system.form_eoms()
    rates = {uc: "qc", up: "qp"}
    return plain(system.mass_matrix, [qc, qp, F], rates), plain(system.forcing, [qc, qp, F], rates)


def nonminimal_pendulum():
    """test_lagrange.py's test_nonminimal_pendulum: LagrangesMethod with q1² + q2² = L², g = 9.8
    (here 49/5, exact); returns (None, the accelerations of ``rhs()``)."""
    q1, q2 = me.dynamicsymbols("q1:3")
    L, m = sp.symbols("L m")
    N, pN = me.ReferenceFrame("N"), me.Point("N*")
    pN.set_vel(N, 0)
    P = pN.locatenew("P1", q1 * N.x + q2 * N.y)
    P.set_vel(N, P.pos_from(pN).dt(N))
    pP = me.Particle("pP", P, m)
    LM = me.LagrangesMethod(me.Lagrangian(N, pP), [q1, q2], hol_coneqs=sp.Matrix([q1 ** 2 + q2 ** 2 - L ** 2]),
                            forcelist=[(P, m * sp.Rational(49, 5) * N.x)], frame=N)
    LM.form_lagranges_equations()
    return None, plain(LM.rhs()[2:4, 0], [q1, q2])


def spherical_pendulum():
    """test_kane.py's test_issue_24887: speeds the A-frame components of A's angular velocity
    (body-fixed z-x-y angles), in the speeds' own symbols u1..u3 (its mass matrix is singular)."""
    g, l, m = sp.symbols("g l m")
    q1, q2, q3, u1, u2, u3 = me.dynamicsymbols("q1:4 u1:4")
    N, A = me.ReferenceFrame("N"), me.ReferenceFrame("A")
    A.orient_body_fixed(N, (q1, q2, q3), "zxy")
    w = A.ang_vel_in(N)
    kdes = [w.dot(A.x) - u1, w.dot(A.y) - u2, w.dot(A.z) - u3]
    O = me.Point("O")
    O.set_vel(N, 0)
    Po = O.locatenew("Po", -l * A.y)
    Po.set_vel(A, 0)
    kane = me.KanesMethod(N, [q1, q2, q3], [u1, u2, u3], kdes, bodies=[me.Particle("P", Po, m)],
                          forcelist=[(Po, -m * g * N.y)])
    kane.kanes_equations()
    functions = [q1, q2, q3, u1, u2, u3]
    return plain(kane.mass_matrix, functions), plain(kane.forcing, functions)


def lagrange_rolling_disc():
    """test_lagrange.py's test_rolling_disc: the centre's velocity by v2pt from a contact point of
    zero velocity, the potential −m g r cos q2 as the test writes it, LagrangesMethod on that L."""
    q1, q2, q3 = me.dynamicsymbols("q1 q2 q3")
    r, m, g = sp.symbols("r m g")
    N = me.ReferenceFrame("N")
    Y = N.orientnew("Y", "Axis", [q1, N.z])
    L = Y.orientnew("L", "Axis", [q2, Y.x])
    Rf = L.orientnew("R", "Axis", [q3, L.y])
    C = me.Point("C")
    C.set_vel(N, 0)
    Dmc = C.locatenew("Dmc", r * L.z)
    Dmc.v2pt_theory(C, N, Rf)
    body = me.RigidBody("BodyD", Dmc, Rf, m, (me.inertia(L, m / 4 * r ** 2, m / 2 * r ** 2, m / 4 * r ** 2), Dmc))
    body.potential_energy = -m * g * r * sp.cos(q2)
    lm = me.LagrangesMethod(me.Lagrangian(N, body), [q1, q2, q3])
    lm.form_lagranges_equations()
    return plain(lm.mass_matrix, [q1, q2, q3]), plain(lm.forcing, [q1, q2, q3])


def four_bar_linkage():
    """test_jointsmethod.py's four-bar linkage: three PinJoints, the loop's two rows as configuration
    constraints, KanesMethod with q2, q3 (u2, u3) dependent; (mass_matrix, forcing): its rows
    are the constraints' derivatives and the dynamic row, M u̇ = F in all three speeds."""
    q1, q2, q3, u1, u2, u3 = me.dynamicsymbols("q1:4, u1:4")
    l1, l2, l3, l4, rho = sp.symbols("l1:5, rho")
    N = me.ReferenceFrame("N")
    links = [me.RigidBody(f"Link{i + 1}", frame=N if i == 0 else None, mass=rho * li) for i, li in enumerate((l1, l2, l3, l4))]
    for b, li in zip(links, (l1, l2, l3, l4)):
        b.central_inertia = me.inertia(b.frame, 0, 0, rho * li ** 3 / 12)
    joints = [me.PinJoint(f"J{i + 1}", links[i], links[i + 1], coordinates=q, speeds=u, joint_axis=links[i].z,
                          parent_point=lp / 2 * links[i].x, child_point=-lc / 2 * links[i + 1].x)
              for i, (q, u, lp, lc) in enumerate(zip((q1, q2, q3), (u1, u2, u3), (l1, l2, l3), (l2, l3, l4)))]
    system = me.System.from_newtonian(links[0])
    system.add_joints(*joints)
    loop = links[3].masscenter.pos_from(links[0].masscenter) + l1 / 2 * links[0].x + l4 / 2 * links[3].x
    fh = sp.Matrix([loop.dot(links[0].x), loop.dot(links[0].y)])
    qdots = sp.solve(system.kdes, [q1.diff(t), q2.diff(t), q3.diff(t)])
    kane = me.KanesMethod(N, q_ind=[q1], u_ind=[u1], q_dependent=[q2, q3], u_dependent=[u2, u3],
                          kd_eqs=system.kdes, configuration_constraints=fh, velocity_constraints=fh.diff(t).subs(qdots),
                          bodies=system.bodies)
    kane.kanes_equations()
    rates = {u1: "q1", u2: "q2", u3: "q3"}
    return plain(kane.mass_matrix, [q1, q2, q3], rates), plain(kane.forcing, [q1, q2, q3], rates)


def linearize_rolling_disc():
    """test_linearize.py's test_linearize_rolling_disc_kane: KanesMethod with q6 dependent by the
    configuration constraint and u4..u6 by the contact point's velocity; (mass_matrix, forcing,
    A_rs): M u̇ = F in all six speeds, u_dep = A_rs u_ind."""
    r, m, g = sp.symbols("r m g")
    q = me.dynamicsymbols("q1:7")
    u = me.dynamicsymbols("u1:7")
    qd = [qi.diff(t) for qi in q]
    N, NO = me.ReferenceFrame("N"), me.Point("NO")
    A = N.orientnew("A", "Axis", [q[0], N.z])
    B = A.orientnew("B", "Axis", [q[1], A.x])
    C = B.orientnew("C", "Axis", [q[2], B.y])
    CO = NO.locatenew("CO", q[3] * N.x + q[4] * N.y + q[5] * N.z)
    w_c_n_qd, w_b_n_qd = C.ang_vel_in(N), B.ang_vel_in(N)
    C.set_ang_vel(N, u[0] * B.x + u[1] * B.y + u[2] * B.z)
    v_co_n_qd = CO.pos_from(NO).dt(N)
    CO.set_vel(N, u[3] * C.x + u[4] * C.y + u[5] * C.z)
    P = CO.locatenew("P", r * B.z)
    P.v2pt_theory(CO, N, C)
    f_c = sp.Matrix([q[5] - me.dot(CO.pos_from(P), N.z)])
    f_v = sp.Matrix([me.dot(P.vel(N), uv) for uv in C])
    kindiffs = sp.Matrix([me.dot(w_c_n_qd - C.ang_vel_in(N), uv) for uv in B]
                         + [me.dot(v_co_n_qd - CO.vel(N), uv) for uv in N])
    qdots = sp.solve(kindiffs, qd)
    B.set_ang_vel(N, w_b_n_qd.subs(qdots))
    C.set_ang_acc(N, C.ang_vel_in(N).dt(B) + me.cross(B.ang_vel_in(N), C.ang_vel_in(N)))
    disc = me.RigidBody("Disc", CO, C, m, (me.inertia(C, m * r ** 2 / 4, m * r ** 2 / 2, m * r ** 2 / 4), CO))
    km = me.KanesMethod(N, q[:5], u[:3], kd_eqs=kindiffs, q_dependent=[q[5]], configuration_constraints=f_c,
                        u_dependent=u[3:], velocity_constraints=f_v)
    km.kanes_equations([disc], [(CO, m * g * A.z)])
    functions = [*q, *u]
    return plain(km.mass_matrix, functions), plain(km.forcing, functions), plain(km._Ars, functions)


#: fixture name → its reference (fixtures/sympy_mechanics/<name>.json)
BUILDERS = {f.__name__: f for f in (multi_mass_spring_damper, n_link_pendulum_on_cart, double_pendulum,
                                    two_damped_springs, chaos_pendulum, disc_on_incline, kane_two_dof,
                                    kane_pendulum, parallel_axis, torsion_double_pendulum, cart_pendulum,
                                    nonminimal_pendulum, spherical_pendulum,
                                    lagrange_rolling_disc, four_bar_linkage)}
