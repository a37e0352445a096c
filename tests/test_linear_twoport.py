"""The 4-channel two-port: hybrid matrix derived with sympy, the presets' published closed forms
(Lawrence 1993; Hashtrudi-Zaad & Salcudean 2001), transparency, Z-width, Llewellyn vs closed-loop poles."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
import sympy as sp

import uwteleop
from uwteleop.errors import ConfigError
from uwteleop.linear import (
    architecture,
    closed_loop,
    force_position,
    four_channel,
    frequency_grid,
    hybrid_expressions,
    hybrid_matrix,
    impedance,
    llewellyn,
    paper_architecture,
    position_force,
    position_position,
    transmitted_impedance,
    transmitted_impedance_response,
    transparency_error,
    z_width,
)

s = ct.tf("s")
W = np.logspace(-1, 3.5, 40)
# a generic (asymmetric) master/slave pair with PI-velocity (PD-position) local controllers
Z_M, Z_S = 2 * s + 0.2, 3 * s + 1.0
C_M, C_S = 50 + 400 / s, 100 + 7000 / s


def _r(G, w=W):
    return np.asarray(G(1j * w), dtype=complex)


def test_hybrid_matrix_equals_sympy_derivation():
    """Solve the master/slave equations of MODEL.md's convention for [f_h, -v_s] in terms of [v_h, f_e]."""
    Zm, Zs, Cm, Cs, C1, C2, C3, C4, C5, C6 = sp.symbols("Z_m Z_s C_m C_s C1 C2 C3 C4 C5 C6")
    v_h, v_s, f_h, f_e = sp.symbols("v_h v_s f_h f_e")
    tau_m = -Cm * v_h - C4 * v_s + C6 * f_h - C2 * f_e
    tau_s = -Cs * v_s + C1 * v_h + C3 * f_h - C5 * f_e
    sol = sp.solve([sp.Eq(Zm * v_h, f_h + tau_m), sp.Eq(Zs * v_s, tau_s - f_e)], [f_h, v_s], dict=True)[0]
    f_h_expr, minus_v_s = sol[f_h], -sol[v_s]
    derived = [[sp.diff(f_h_expr, v_h), sp.diff(f_h_expr, f_e)],
               [sp.diff(minus_v_s, v_h), sp.diff(minus_v_s, f_e)]]
    ours = hybrid_expressions(Zm + Cm, Zs + Cs, C1, C2, C3, C4, C5, C6)
    for (i, j), h in zip([(0, 0), (0, 1), (1, 0), (1, 1)], ours, strict=False):
        assert sp.simplify(derived[i][j] - h) == 0, f"h{i + 1}{j + 1}"
    # the relation is linear: no constant terms left
    assert sp.simplify(f_h_expr - derived[0][0] * v_h - derived[0][1] * f_e) == 0


def test_position_position_closed_form():
    """Lawrence 1993 / Hashtrudi-Zaad & Salcudean 2001, position-position (C1 = C_s, C4 = -C_m):
    h11 = (Z_cm Z_cs - C_m C_s) / Z_cs, h12 = C_m / Z_cs, h21 = -C_s / Z_cs, h22 = 1 / Z_cs."""
    H = hybrid_matrix(position_position(Z_M, Z_S, C_M, C_S))(W)
    Zcm, Zcs, Cm, Cs = _r(Z_M + C_M), _r(Z_S + C_S), _r(C_M), _r(C_S)
    ref = np.array([[(Zcm * Zcs - Cm * Cs) / Zcs, Cm / Zcs], [-Cs / Zcs, 1 / Zcs]])
    assert np.allclose(H, ref, rtol=1e-9)


def test_position_force_closed_form():
    """Position-force (C1 = C_s, C2 = k_f): h11 = Z_cm, h12 = k_f, h21 = -C_s / Z_cs, h22 = 1 / Z_cs."""
    k_f = 0.7
    H = hybrid_matrix(position_force(Z_M, Z_S, C_S, C_m=C_M, k_f=k_f))(W)
    Zcm, Zcs, Cs = _r(Z_M + C_M), _r(Z_S + C_S), _r(C_S)
    ref = np.array([[Zcm, np.full_like(Zcm, k_f)], [-Cs / Zcs, 1 / Zcs]])
    assert np.allclose(H, ref, rtol=1e-9)


def test_force_position_closed_form():
    """Force-position (C3 = k_f, C4 = -C_m), D = Z_cs + k_f C_m:
    h11 = Z_cm Z_cs / D, h12 = C_m / D, h21 = -k_f Z_cm / D, h22 = 1 / D."""
    k_f = 1.3
    H = hybrid_matrix(force_position(Z_M, Z_S, C_M, C_s=C_S, k_f=k_f))(W)
    Zcm, Zcs, Cm = _r(Z_M + C_M), _r(Z_S + C_S), _r(C_M)
    D = Zcs + k_f * Cm
    ref = np.array([[Zcm * Zcs / D, Cm / D], [-k_f * Zcm / D, 1 / D]])
    assert np.allclose(H, ref, rtol=1e-9)


@pytest.mark.parametrize("C5, C6", [(0.0, 0.0), (-0.3, 0.5), (2.0, 1.0)])
def test_four_channel_is_perfectly_transparent(C5, C6):
    """Lawrence's conditions C1 = Z_cs, C2 = 1 + C6, C3 = 1 + C5, C4 = -Z_cm: H = [[0, 1], [-1, 0]] and
    Z_t = Z_e for every environment."""
    arch = four_channel(Z_M, Z_S, C_M, C_S, C5=C5, C6=C6)
    H = arch.hybrid()
    for h, ref in zip((H.h11, H.h12, H.h21, H.h22), (0.0, 1.0, -1.0, 0.0), strict=False):
        assert np.allclose(_r(h), ref, atol=1e-9)
    for Z_e in (impedance(0, 50, 1000), impedance(0.5, 0, 1e5), impedance(0, 5, 0), impedance(3, 1, 10)):
        _, Zt = transmitted_impedance_response(arch, Z_e, W)
        assert np.allclose(Zt, _r(Z_e), rtol=1e-9)
        assert transparency_error(arch, Z_e, W)["max_rel_error"] < 1e-9
    assert z_width(arch, W).width == float("inf")


def test_transmitted_impedance_limits_and_z_width():
    """Z_t(Z_e = 0) = h11 (free space) and Z_t(Z_e -> inf) = h11 - h12 h21 / h22 (rigid wall)."""
    arch = position_position(Z_M, Z_S, C_M, C_S)
    (h11, h12), (h21, h22) = hybrid_matrix(arch)(W)
    _, free = transmitted_impedance_response(arch, 0.0, W)
    _, wall = transmitted_impedance_response(arch, impedance(0, 0, 1e12), W)
    zw = z_width(arch, W)
    assert np.allclose(free, h11, rtol=1e-9) and np.allclose(zw.Z_t_min, h11, rtol=1e-9)
    assert np.allclose(wall, h11 - h12 * h21 / h22, rtol=1e-4)
    assert np.allclose(zw.Z_t_max, wall, rtol=1e-4)
    gap = np.log10(np.abs(zw.Z_t_max)) - np.log10(np.abs(zw.Z_t_min))
    assert zw.width == pytest.approx(np.trapezoid(gap, np.log10(W)))
    # Z_t of a TF environment as a TF agrees with the grid evaluation
    Zt = transmitted_impedance(arch, impedance(0, 50, 1000))
    assert np.allclose(_r(Zt), transmitted_impedance_response(arch, impedance(0, 50, 1000), W)[1], rtol=1e-6)


def _passive_pairs(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (impedance(10 ** rng.uniform(-3, 1), 10 ** rng.uniform(-2, 3), 10 ** rng.uniform(-1, 5)),
               impedance(10 ** rng.uniform(-3, 1), 10 ** rng.uniform(-2, 3), 10 ** rng.uniform(-1, 6)))


@pytest.mark.parametrize("name", ["position-position", "four-channel"])
def test_llewellyn_absolutely_stable_means_every_passive_pair_is_stable(name):
    arch = architecture(name, uwteleop.Config())
    L = llewellyn(arch)
    assert L.absolutely_stable and L.pole_condition and L.fails_at.size == 0
    for Z_h, Z_e in _passive_pairs(25, seed=1):
        cl = closed_loop(arch, Z_h, Z_e)
        assert cl.stable, (name, cl.poles)


def test_llewellyn_failure_is_found_by_a_passive_pair():
    """Position-force with the ASMC's PD gains fails Llewellyn's criterion; a light, stiff hand against a
    stiff object then destabilises it, while the paper's own operator/object pair is stable."""
    cfg = uwteleop.get_scenario("contact").config()
    arch = architecture("position-force", cfg)
    L = llewellyn(arch)
    assert not L.absolutely_stable and L.margin < -0.5 and L.fails_at.size > 0
    unstable = [closed_loop(arch, Z_h, Z_e).stable is False for Z_h, Z_e in _passive_pairs(60, seed=0)]
    assert any(unstable)
    bad = closed_loop(arch, impedance(0.2045, 10.26, 59503.0), impedance(0.0019, 3.16, 16169.0))
    assert not bad.stable and bad.poles.real.max() > 1.0
    from uwteleop.linear import environment_impedance, operator_impedance

    assert closed_loop(arch, operator_impedance(cfg), environment_impedance(cfg)).stable


def test_llewellyn_on_a_physical_spring_damper_coupling():
    """Position-position with C_m = C_s = B + K/s is a physical spring-damper between two damped masses:
    a passive network, hence absolutely stable; eta evaluated by hand at one frequency agrees."""
    C = 30 + 500 / s
    arch = position_position(Z_M, Z_S, C, C)
    L = llewellyn(arch, W)
    assert L.absolutely_stable and np.all(L.eta >= 1 - 1e-9)
    (h11, h12), (h21, h22) = hybrid_matrix(arch)(W[:1])
    p = h12[0] * h21[0]
    eta = (2 * h11[0].real * h22[0].real - p.real) / abs(p)
    assert L.eta[0] == pytest.approx(eta)
    # an active element (negative damping in the master) breaks it
    active = position_position(2 * s - 5.0, Z_S, C, C)
    La = llewellyn(active, W)
    assert not La.absolutely_stable and La.margin < 0
    assert La.fails_at.min() == pytest.approx(W[0])


def test_closed_loop_statespace_matches_transfer_functions():
    cfg = uwteleop.get_scenario("contact").config()
    from uwteleop.linear import environment_impedance, operator_impedance

    for name in ("paper", "position-position", "four-channel"):
        cl = closed_loop(architecture(name, cfg), operator_impedance(cfg), environment_impedance(cfg))
        ss = cl.statespace()
        assert isinstance(ss, ct.StateSpace) and ss.ninputs == 2 and ss.noutputs == 6
        fr = ss(1j * W[::5])
        for i, o in enumerate(cl.OUTPUTS):
            for j, inp in enumerate(cl.INPUTS):
                assert np.allclose(fr[i, j], _r(cl.tf[o][inp], W[::5]), rtol=1e-7, atol=1e-14), (o, inp)
        ev = np.linalg.eigvals(ss.A)
        # every state-space eigenvalue is a closed-loop pole
        assert all(np.min(np.abs(cl.poles - e)) <= 1e-6 * max(1.0, abs(e)) for e in ev)


def test_bad_input_names_what_is_wrong():
    with pytest.raises(ConfigError, match="unknown architecture 'bogus'.*position-force"):
        architecture("bogus")
    with pytest.raises(ConfigError, match=r"C2.*numerator degree 1.*denominator degree 0.*proper"):
        position_force(Z_M, Z_S, C_S, k_f=s)
    with pytest.raises(ConfigError, match=r"C_s.*numerator degree 2.*at most a measured acceleration"):
        position_force(Z_M, Z_S, s**2)
    with pytest.raises(ConfigError, match="frequencies must be positive"):
        frequency_grid([1.0, 0.0, 10.0])
    with pytest.raises(ConfigError, match="frequencies must be positive"):
        llewellyn(architecture("paper"), w=[-1.0, 1.0])
    with pytest.raises(ConfigError, match="SISO"):
        position_force(Z_M, Z_S, ct.tf([[[1]], [[1]]], [[[1]], [[1]]]))
    with pytest.raises(ConfigError, match="eq41"):
        paper_architecture(eq41="x")
    with pytest.raises(ConfigError, match="unknown option.*eq41"):
        architecture("paper", eq41="printed")
    with pytest.raises(ConfigError, match="estimates"):
        architecture("paper", which_estimates="sometimes")


def test_closed_loop_poles_are_the_roots_of_the_characteristic_polynomial():
    """Independent derivation with sympy: for position-position with PD-position controllers, a
    mass-damper-spring hand and object, s^2 det([[Z_cm + Z_h, C4], [-C1, Z_cs + Z_e]]) is the
    characteristic polynomial of the closed loop (one s per spring/integral pair); its roots are the
    poles that :func:`closed_loop` reports."""
    x = sp.symbols("s")
    Zm, Zs = 2 * x + sp.Rational(1, 5), 3 * x + 1
    Cm, Cs = 50 + 400 / x, 100 + 7000 / x
    Zh, Ze = x + 50 + 2000 / x, sp.Rational(1, 2) * x + 5 + 30000 / x
    det = (Zm + Cm + Zh) * (Zs + Cs + Ze) - (-Cm) * (-Cs)
    poly = sp.Poly(sp.expand(sp.cancel(det * x**2)), x)
    roots = np.roots([float(c) for c in poly.all_coeffs()])
    cl = closed_loop(position_position(Z_M, Z_S, C_M, C_S), impedance(1, 50, 2000), impedance(0.5, 5, 3e4))
    assert len(cl.poles) == len(roots) == 4
    for r in roots:
        assert np.min(np.abs(cl.poles - r)) < 1e-6 * abs(r)
    assert cl.stable == bool(np.all(roots.real < 0))


def test_transparency_error_band_and_channel_replacement():
    arch = position_force(Z_M, Z_S, C_S)
    Z_e = impedance(0, 50, 1000)
    te = transparency_error(arch, Z_e, W, band=10.0)
    assert te["max_rel_error_band"] == pytest.approx(te["rel_error"][W <= 10.0].max())
    assert te["max_rel_error_band"] < te["max_rel_error"]
    # replacing channels gives a new, validated architecture; the original is untouched (frozen)
    fc = arch.with_channels(C1=Z_S + C_S, C3=1.0, C4=-(Z_M + 0.0), name="mine")
    assert transparency_error(fc, Z_e, W)["max_rel_error"] < 1e-9
    assert np.allclose(_r(arch.C3), 0.0)
    with pytest.raises(ConfigError, match="unknown channel"):
        arch.with_channels(C7=1.0)
    with pytest.raises(ConfigError, match=r"mine\.C3.*proper"):
        arch.with_channels(C3=s, name="mine")
