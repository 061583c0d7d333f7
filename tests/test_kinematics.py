"""``core/symbolic/kinematics.py``: Jacobians, time derivatives and the body angular velocity.

References: the ZYX Euler-angle rate matrix W(q) written out by hand (ω_b = W q̇, singular at
pitch ±90°), ``sympy.physics.mechanics`` (a frame oriented by body-fixed ZYX rotations, its
angular velocity in body components), and ``sympy.diff`` along ``dynamicsymbols`` for the
Jacobian and the chain-rule time derivative.
"""

from __future__ import annotations

import pytest
import sympy as sp
from sympy.physics import mechanics as me

from lagrangelab.core.symbolic.kinematics import (
    angular_velocity_body,
    body_rate_matrix,
    jacobian,
    skew,
    time_derivative,
    vee,
)


def R(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


phi, theta, psi = R("phi"), R("theta"), R("psi")
phid, thetad, psid = R("phi_dot"), R("theta_dot"), R("psi_dot")
Q, QD = [phi, theta, psi], [phid, thetad, psid]


def rot_x(a: sp.Expr) -> sp.Matrix:
    return sp.Matrix([[1, 0, 0], [0, sp.cos(a), -sp.sin(a)], [0, sp.sin(a), sp.cos(a)]])


def rot_y(a: sp.Expr) -> sp.Matrix:
    return sp.Matrix([[sp.cos(a), 0, sp.sin(a)], [0, 1, 0], [-sp.sin(a), 0, sp.cos(a)]])


def rot_z(a: sp.Expr) -> sp.Matrix:
    return sp.Matrix([[sp.cos(a), -sp.sin(a), 0], [sp.sin(a), sp.cos(a), 0], [0, 0, 1]])


#: body-to-inertial rotation of yaw ψ, pitch θ, roll φ (ZYX): R = R_z(ψ) R_y(θ) R_x(φ)
R_ZYX = rot_z(psi) * rot_y(theta) * rot_x(phi)

#: ω_b = W(q) q̇ for q = (φ, θ, ψ), by hand: ω_b = φ̇ e_x + θ̇ R_x(φ)ᵀ e_y + ψ̇ (R_y(θ) R_x(φ))ᵀ e_z
W_HAND = sp.Matrix([
    [1, 0, -sp.sin(theta)],
    [0, sp.cos(phi), sp.sin(phi) * sp.cos(theta)],
    [0, -sp.sin(phi), sp.cos(phi) * sp.cos(theta)],
])


def assert_matrix_zero(mat: sp.Matrix) -> None:
    for e in mat:
        assert sp.simplify(e) == 0, e


def test_zyx_body_angular_velocity_is_the_hand_derived_rate_matrix() -> None:
    omega = angular_velocity_body(R_ZYX, Q, QD)
    assert omega.shape == (3, 1)
    assert_matrix_zero(omega - W_HAND * sp.Matrix(QD))
    W = body_rate_matrix(omega, QD)
    assert_matrix_zero(W - W_HAND)
    assert not (W.free_symbols & set(QD)), "W depends on q only"
    # the simplification reaches the closed form: no stray products of angles are left
    assert W[0, 2] == -sp.sin(theta)
    assert W[1, 1] == sp.cos(phi)


def test_zyx_matches_sympy_physics_mechanics() -> None:
    """A frame oriented by body-fixed Z, Y, X rotations: its DCM is R_ZYX and its angular
    velocity in body components is the engine's ω_b."""
    t = me.dynamicsymbols._t
    fphi, ftheta, fpsi = me.dynamicsymbols("phi theta psi")
    N = me.ReferenceFrame("N")
    B = N.orientnew("B", "Body", (fpsi, ftheta, fphi), "ZYX")
    plain = {fphi.diff(t): phid, ftheta.diff(t): thetad, fpsi.diff(t): psid}
    plain |= {fphi: phi, ftheta: theta, fpsi: psi}
    dcm = N.dcm(B).xreplace(plain)  # components in N of B's unit vectors: body to inertial
    assert_matrix_zero(dcm - R_ZYX)
    omega_me = B.ang_vel_in(N).to_matrix(B).xreplace(plain)
    assert_matrix_zero(angular_velocity_body(R_ZYX, Q, QD) - omega_me)


def test_zyx_rate_matrix_is_singular_at_pitch_plus_minus_90_degrees() -> None:
    W = body_rate_matrix(angular_velocity_body(R_ZYX, Q, QD), QD)
    assert sp.simplify(W.det() - sp.cos(theta)) == 0  # det W = cos θ, by hand
    for pitch in (sp.pi / 2, -sp.pi / 2):
        at = W.subs(theta, pitch)
        assert at.rank() == 2
        # roll and yaw rates then turn the body about the same axis (gimbal lock)
        assert sp.simplify(at[:, 0] + sp.sign(pitch) * at[:, 2]) == sp.zeros(3, 1)
    assert W.subs({theta: sp.pi / 3, phi: sp.pi / 5}).rank() == 3


def test_planar_body_angular_velocity() -> None:
    q1, q2, q1d, q2d = R("q1"), R("q2"), R("q1_dot"), R("q2_dot")
    omega = angular_velocity_body(rot_z(q1 + q2), [q1, q2], [q1d, q2d])
    assert omega == sp.Matrix([0, 0, q1d + q2d])
    assert body_rate_matrix(omega, [q1d, q2d]) == sp.Matrix([[0, 0], [0, 0], [1, 1]])


def _to_plain(expr, funcs, q, qd, qdd):
    t = me.dynamicsymbols._t
    sub = {}
    for f, a, b, c in zip(funcs, q, qd, qdd):
        sub[f.diff(t, 2)] = c
        sub[f.diff(t)] = b
        sub[f] = a
    return expr.xreplace(sub)


def test_jacobian_maps_rates_to_the_velocity_of_dynamicsymbols() -> None:
    """v = d r(q(t))/dt, by sympy's diff, equals J(q) q̇."""
    t = me.dynamicsymbols._t
    q = [R("q1"), R("q2"), R("q3")]
    qd = [R("q1_dot"), R("q2_dot"), R("q3_dot")]
    qdd = [R("q1_ddot"), R("q2_ddot"), R("q3_ddot")]
    l1, l2, d = R("l1"), R("l2"), R("d")
    r = sp.Matrix([
        l1 * sp.cos(q[0]) + l2 * sp.cos(q[0] + q[1]) + q[2],
        l1 * sp.sin(q[0]) + l2 * sp.sin(q[0] + q[1]),
        d * q[2] ** 2 * sp.sin(q[1]),
    ])
    J = jacobian(r, q)
    assert J.shape == (3, 3)
    funcs = me.dynamicsymbols("q1 q2 q3")
    r_t = r.xreplace(dict(zip(q, funcs)))
    v_ref = _to_plain(r_t.diff(t), funcs, q, qd, qdd)
    assert (J * sp.Matrix(qd) - v_ref).applyfunc(sp.expand) == sp.zeros(3, 1)
    assert J[:, 2] == sp.Matrix([1, 0, 2 * d * q[2] * sp.sin(q[1])])


@pytest.mark.parametrize("explicit_time", [False, True])
def test_time_derivative_is_the_chain_rule_along_dynamicsymbols(explicit_time: bool) -> None:
    t = me.dynamicsymbols._t
    q, qd, qdd = [R("x"), R("y")], [R("x_dot"), R("y_dot")], [R("x_ddot"), R("y_ddot")]
    k = R("k")
    f = q[0] ** 2 * qd[1] + k * sp.sin(q[1]) * qd[0] ** 2 + sp.exp(q[0]) * q[1]
    if explicit_time:
        f += sp.cos(t) * q[0] * qd[1]
    funcs = me.dynamicsymbols("x y")
    sub = dict(zip(q, funcs)) | {v: fn.diff(t) for v, fn in zip(qd, funcs)}
    ref = _to_plain(sp.diff(f.xreplace(sub), t), funcs, q, qd, qdd)
    got = time_derivative(f, q, qd, qdd, t=t if explicit_time else None)
    assert sp.expand(got - ref) == 0
    # a matrix, entrywise
    mat = sp.Matrix([[f, q[0] * qd[0]], [k * q[1] ** 3, 0]])
    got_m = time_derivative(mat, q, qd, qdd, t=t if explicit_time else None)
    ref_m = _to_plain(sp.diff(mat.xreplace(sub), t), funcs, q, qd, qdd)
    assert (got_m - ref_m).applyfunc(sp.expand) == sp.zeros(2, 2)


def test_time_derivative_of_a_configuration_function_needs_no_accelerations() -> None:
    q, qd = [R("x")], [R("x_dot")]
    assert time_derivative(sp.sin(q[0]) ** 2, q, qd) == 2 * sp.sin(q[0]) * sp.cos(q[0]) * qd[0]


def test_skew_is_the_cross_product_and_vee_inverts_it() -> None:
    w = sp.Matrix(sp.symbols("w1:4", real=True))
    r = sp.Matrix(sp.symbols("r1:4", real=True))
    S = skew(list(w))
    assert S * r == w.cross(r)
    assert S.T == -S
    assert vee(S) == w
