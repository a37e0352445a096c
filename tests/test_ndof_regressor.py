"""The Slotine-Li regressor of eq. (17) by polarization (MODEL.md), with hydrodynamic, friction and
environment columns: Y theta = H a_r + C(q, v) v_r + G + F + D (+ J^T f_e), against independent
computations, and against a sympy closed form of the planar two-link arm."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from uwteleop.ndof.arm import Fluid, load_arm
from uwteleop.ndof.controller import Regressor


@pytest.mark.parametrize("name", ["planar2", "oberon3", "alpha3", "phantom3"])
def test_regressor_times_nominal_parameters(name):
    arm = load_arm(name)
    n = arm.n
    reg = Regressor(arm, normal=np.ones(n) / math.sqrt(n), x_s0=np.zeros(n))
    rng = np.random.default_rng(3)
    still = Fluid(s_D=0.0, s_F=0.0)
    for _ in range(5):
        q, v, v_r, a_r = (rng.normal(size=n) for _ in range(4))
        Y = reg.columns(q, v, v_r, a_r)
        H, C = arm.mass_matrix(q), arm.coriolis_matrix(q, v)
        z = np.zeros(n)
        G = arm.inverse_dynamics(q, z, z, still)
        D = arm.inverse_dynamics(q, v, z, Fluid(s_F=0.0)) - arm.inverse_dynamics(q, v, z, still)
        ref = H @ a_r + C @ v_r + G + D + arm.friction(v)
        np.testing.assert_allclose(Y @ reg.theta_nominal, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
        # the one-velocity case is inverse dynamics itself
        np.testing.assert_allclose(
            reg.columns_actual(q, v, a_r) @ reg.theta_nominal,
            arm.inverse_dynamics(q, v, a_r, Fluid()),
            rtol=1e-9,
            atol=1e-9 * np.abs(ref).max(),
        )


def test_regressor_is_linear_in_each_group():
    """Scaling a group's parameters scales exactly its contribution (columns are linear in theta)."""
    arm = load_arm("alpha3")
    reg = Regressor(arm)
    rng = np.random.default_rng(4)
    q, v, v_r, a_r = (rng.normal(size=3) for _ in range(4))
    Y = reg.columns(q, v, v_r, a_r)
    th = reg.theta_nominal.copy()
    th[reg.groups["added_mass"]] = 2.0
    # twice the added mass: H_A a_r + C_A v_r once more
    HA = arm.added_mass_matrix(q)
    extra = Y[:, reg.groups["added_mass"]].sum(axis=1)
    CA = arm.coriolis_matrix(q, v, Fluid(s_A=1.0)) - arm.coriolis_matrix(q, v, Fluid(s_A=0.0))
    np.testing.assert_allclose(extra, HA @ a_r + CA @ v_r, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(Y @ th - Y @ reg.theta_nominal, extra, rtol=1e-12, atol=1e-14)


def test_environment_columns():
    arm = load_arm("oberon3")
    nrm = np.array([0.0, 0.0, -1.0])
    x0 = np.array([0.8, 0.0, 0.0])
    reg = Regressor(arm, normal=nrm, x_s0=x0)
    q, v = arm.q0, np.array([0.1, 0.2, -0.1])
    x, J, _ = arm.task(q, v)
    xd, xdd_r = J @ v, np.array([0.0, 0.0, 0.5])
    z = np.zeros(3)
    Y = reg.columns(q, v, z, z, x, xd, xdd_r, J, gate=1.0)
    th = np.zeros(reg.p)
    m_e, b_e, k_e, dist = 0.5, 50.0, 1000.0, 0.02
    th[reg.groups["environment"]] = [m_e, b_e, k_e, k_e * dist]
    delta = float(nrm @ (x - x0)) - dist
    f_n = m_e * float(nrm @ xdd_r) + b_e * float(nrm @ xd) + k_e * delta
    np.testing.assert_allclose(Y @ th, J.T @ nrm * f_n, rtol=1e-12)
    assert not reg.columns(q, v, z, z, x, xd, xdd_r, J, gate=0.0)[:, reg.groups["environment"]].any()


@pytest.fixture(scope="module")
def planar_closed_form():
    """H, C (Christoffel), g of the planar2 URDF's rigid two-link arm in the vertical x-z plane, by sympy.

    Joints rotate about +y, so a link at angle th points along (cos th, 0, -sin th); gravity -9.81 z.
    Link 1: m1 = 1, lc1 = 0.5, I1 = 0.12; link 2 (Slotine-Li's m_e = 2, lc_e = 0.6 at delta_e = 30 deg,
    I_e = 0.25) at l1 = 1.
    """
    q1, q2, d1, d2 = sp.symbols("q1 q2 d1 d2")
    m1, lc1, I1, l1 = 1, sp.Rational(1, 2), sp.Rational(12, 100), 1
    m2, I2 = 2, sp.Rational(25, 100)
    a, b = sp.Rational(6, 10) * sp.cos(sp.pi / 6), sp.Rational(6, 10) * sp.sin(sp.pi / 6)
    g0 = sp.Rational(981, 100)

    def rot(th, px, pz):
        return sp.Matrix([px * sp.cos(th) + pz * sp.sin(th), -px * sp.sin(th) + pz * sp.cos(th)])

    qv, dv = sp.Matrix([q1, q2]), sp.Matrix([d1, d2])
    p1 = rot(q1, lc1, 0)
    p2 = rot(q1, l1, 0) + rot(q1 + q2, a, b)
    v1, v2 = p1.jacobian(qv) * dv, p2.jacobian(qv) * dv
    Tk = (m1 * (v1.T * v1)[0] + I1 * d1**2 + m2 * (v2.T * v2)[0] + I2 * (d1 + d2) ** 2) / 2
    U = g0 * (m1 * p1[1] + m2 * p2[1])
    H = sp.hessian(Tk, dv).applyfunc(sp.simplify)
    Cm = sp.zeros(2, 2)
    for i in range(2):
        for j in range(2):
            Cm[i, j] = sum(
                sp.Rational(1, 2)
                * (sp.diff(H[i, j], qv[k]) + sp.diff(H[i, k], qv[j]) - sp.diff(H[j, k], qv[i]))
                * dv[k]
                for k in range(2)
            )
    G = sp.Matrix([sp.diff(U, x) for x in qv])
    return (
        sp.lambdify((q1, q2), H, "numpy"),
        sp.lambdify((q1, q2, d1, d2), Cm, "numpy"),
        sp.lambdify((q1, q2), G, "numpy"),
    )


def test_planar_regressor_matches_sympy_closed_form(planar_closed_form):
    Hf, Cf, Gf = planar_closed_form
    arm = load_arm("planar2")
    reg = Regressor(arm)
    rig = reg.groups["rigid"]
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, v, v_r, a_r = (rng.normal(size=2) for _ in range(4))
        Y = reg.columns(q, v, v_r, a_r)[:, rig]
        ref = (
            np.array(Hf(*q), float) @ a_r
            + np.array(Cf(*q, *v), float) @ v_r
            + np.array(Gf(*q), float).ravel()
        )
        np.testing.assert_allclose(Y @ reg.theta_nominal[rig], ref, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(
            arm.mass_matrix(q, s_A=0.0), np.array(Hf(*q), float), rtol=1e-12, atol=1e-12
        )
