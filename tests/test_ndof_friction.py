"""Stiction, limits and end stops of the n-DOF truth slave (issue 12): the LuGre friction of
``ndof/friction.py`` (Canudas de Wit, Olsson, Astrom, Lischinsky, IEEE TAC 40(3), 1995) against its closed
forms (the Stribeck curve at constant velocity, the quasi-static presliding curve, the bristle bound), its
dissipativity, breakaway and hold on the whole truth plant; the compiled plant against the Pinocchio
reference with the bristle state; the end stops against the energy bound of their stiffness; the limits
and LuGre parameters loaded from the arm files and their bad input; the ASMC's nominal friction."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from uwteleop.errors import ConfigError
from uwteleop.ndof import FAMILY
from uwteleop.ndof import plant as P
from uwteleop.ndof import rbd
from uwteleop.ndof.arm import load_arm
from uwteleop.ndof.config import IDEALISED
from uwteleop.ndof.engine import Setup, simulate_config
from uwteleop.ndof.friction import lugre_passivity_bound, stribeck
from uwteleop.ndof.hydro import Fluid
from uwteleop.ndof.loading import preset_dir

INF = math.inf   # lugre_rate's relaxation cap off: the published equation

SLAVES = ("oberon3", "alpha3", "planar2")


def _setup(name, fm="lugre", **over):
    """A Setup of scenario ``name`` with the slave's friction model ``fm``, 5 s long, the operator
    pushing nothing (the master only sits at rest here)."""
    over = {"slave.friction_model": fm, "sim.t_final": 5.0, "operator.f_op_variant": "zero", **over}
    return Setup(FAMILY.resolve(name, overrides=over))


def _run(S, torque, t_final, y0=None):
    """The truth plants over t_final with the slave torque ``torque(t, q_s, v_s)`` held per period and
    the master at rest (u_m0): the states (N + 1, 4n + n_z)."""
    mc, sc, pp = rbd.pack_chain(S.master), rbd.pack_chain(S.slave), P.pack_plant_params(S)
    lay = P.state_layout(S.n, S.n_z)
    y = S.initial_state() if y0 is None else y0
    T = S.cfg.sim.T
    ys = [y]
    for k in range(int(round(t_final / T))):
        t = k * T
        tau = torque(t, y[lay["q_s"]], y[lay["v_s"]])
        y, ok, *_ = P.rk4_period(mc, sc, pp, y, t, T, 1, S.u_m0, tau, t + T)
        assert ok
        ys.append(y)
    return np.array(ys), lay


def _gravity(S, q=None):
    """G(q) of the truth slave (gravity and buoyancy, no friction) [N m]."""
    z = np.zeros(S.n)
    return S.slave.inverse_dynamics(S.q_s0 if q is None else q, z, z, Fluid(s_F=0.0))


# -- the state layout ---------------------------------------------------------------------------------
@pytest.mark.parametrize("fm, n_z", [("tanh", 0), ("lugre", 3)])
def test_state_layout(fm, n_z):
    S = _setup("oberon3-free", fm)
    assert S.n_z == S.slave.n_z == n_z and S.state_size == P.state_size(3, n_z) == 12 + n_z
    y = S.initial_state()
    lay = P.state_layout(3, n_z)
    assert y.shape == (S.state_size,) and tuple(lay) == P.STATE_BLOCKS
    np.testing.assert_array_equal(y[lay["q_m"]], S.q_m0)
    np.testing.assert_array_equal(y[lay["q_s"]], S.q_s0)
    assert not y[lay["v_m"]].any() and not y[lay["v_s"]].any() and y[lay["z_s"]].shape == (n_z,)
    assert not y[lay["z_s"]].any()  # bristles undeflected at the start


# -- closed forms of the model ------------------------------------------------------------------------
@pytest.mark.parametrize("name", SLAVES)
def test_steady_state_is_the_stribeck_curve(name):
    """At constant v the bristles settle at z = g(v) sgn(v) / sigma0 and F = g(v) sgn(v) + sigma2 v
    (Canudas de Wit et al. 1995): the rate vanishes there (both paths), and integrating dz/dt from z = 0
    at constant v reaches it."""
    arm = load_arm(name, friction_model="lugre")
    c = rbd.pack_chain(arm)
    n = arm.n
    for v0 in (-0.3, -0.02, -0.004, 0.001, 0.01, 0.05, 0.4):
        v = np.full(n, v0)
        g = np.array([stribeck(v0, arm.coulomb[i], arm.static_friction[i], arm.stribeck_velocity[i])
                      for i in range(n)])
        closed = g * math.copysign(1.0, v0) + arm.damping * v
        z_ss = g * math.copysign(1.0, v0) / arm.bristle_stiffness
        np.testing.assert_allclose(arm.bristle_rate(v, z_ss), 0.0, atol=1e-15)
        np.testing.assert_allclose(rbd.bristle_rates(c, v, z_ss), 0.0, atol=1e-15)
        np.testing.assert_allclose(arm.friction(v, 1.0, z_ss), closed, rtol=1e-13)
        np.testing.assert_allclose(rbd.seal_friction(c, v, z_ss, 1.0), closed, rtol=1e-13)
        # the bristle ODE at constant v: time constant g / (sigma0 |v|); RK4 with 1/50 of it, 40 of them
        z = np.zeros(n)
        h = float(np.min(g / (arm.bristle_stiffness * abs(v0)))) / 50.0
        for _ in range(2000):
            k1 = arm.bristle_rate(v, z)
            k2 = arm.bristle_rate(v, z + 0.5 * h * k1)
            k3 = arm.bristle_rate(v, z + 0.5 * h * k2)
            k4 = arm.bristle_rate(v, z + h * k3)
            z = z + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        np.testing.assert_allclose(arm.friction(v, 1.0, z), closed, rtol=1e-9)
    # the curve itself: F_s at rest, F_c far above v_s
    assert stribeck(0.0, 150.0, 200.0, 0.02) == 200.0
    assert stribeck(1.0, 150.0, 200.0, 0.02) == pytest.approx(150.0, abs=1e-300)


@pytest.mark.parametrize("name", SLAVES)
def test_friction_is_dissipative_within_the_passivity_bound(name):
    """With the storage V = sigma0 z^2 / 2, F v - dV/dt >= 0 at every |v| <= v_max and every z (the
    quadratic form of friction.py, positive semi-definite while sigma1^2 |v| <= 4 g(v) (sigma1 + sigma2));
    over closed velocity cycles the friction takes energy out; and the bound is tight: just above it,
    some (v, z) at v_max (where g = F_c) gives energy back."""
    arm = load_arm(name, friction_model="lugre")
    rng = np.random.default_rng(3)
    for i in range(arm.n):
        Fc, Fs, vs, s0, s1, s2 = (arm.coulomb[i], arm.static_friction[i], arm.stribeck_velocity[i],
                                  arm.bristle_stiffness[i], arm.bristle_damping[i], arm.damping[i])
        assert s1 <= lugre_passivity_bound(Fc, s2, arm.v_max[i])
        sel = np.zeros(arm.n, dtype=bool)
        sel[i] = True
        for _ in range(400):
            v = np.where(sel, rng.uniform(-1, 1) * arm.v_max[i], 0.0)
            z = np.where(sel, rng.uniform(-1.5, 1.5) * Fs / s0, 0.0)
            F = arm.friction(v, 1.0, z)[i]
            zd = arm.bristle_rate(v, z)[i]
            assert F * v[i] - s0 * z[i] * zd >= -1e-12 * Fs * arm.v_max[i]
        # closed cycles v = v_max sin(w t): the energy per cycle F v dt > 0
        w = 2 * math.pi
        zz, E, h = 0.0, [], 1e-4
        from uwteleop.ndof.friction import lugre_force, lugre_rate
        for cyc in range(3):
            e = 0.0
            for k in range(int(round(1.0 / h))):
                t = (cyc + k * h)
                v1 = arm.v_max[i] * math.sin(w * t)
                v2 = arm.v_max[i] * math.sin(w * (t + 0.5 * h))
                v3 = arm.v_max[i] * math.sin(w * (t + h))
                k1 = lugre_rate(v1, zz, Fc, Fs, vs, s0, INF)
                k2 = lugre_rate(v2, zz + 0.5 * h * k1, Fc, Fs, vs, s0, INF)
                k3 = lugre_rate(v2, zz + 0.5 * h * k2, Fc, Fs, vs, s0, INF)
                k4 = lugre_rate(v3, zz + h * k3, Fc, Fs, vs, s0, INF)
                e += h / 6.0 * (lugre_force(v1, zz, Fc, Fs, vs, s0, s1, s2, INF) * v1
                                + 2 * lugre_force(v2, zz + 0.5 * h * k1, Fc, Fs, vs, s0, s1, s2, INF) * v2
                                + 2 * lugre_force(v2, zz + 0.5 * h * k2, Fc, Fs, vs, s0, s1, s2, INF) * v2
                                + lugre_force(v3, zz + h * k3, Fc, Fs, vs, s0, s1, s2, INF) * v3)
                zz = zz + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            E.append(e)
        # at least the Coulomb work 4 F_c v_max / w per cycle (|F| >= ... on the sliding part): > 0
        assert min(E[1:]) > 0.5 * 4 * Fc * arm.v_max[i] / w, E
        # tightness at sigma1' = 1.05 x the bound: at v = v_max (g = F_c), r = sigma0 v / F_c, the form
        # sigma1 zd^2 + sigma1 r z zd + r sigma0 z^2 + sigma2 (zd + r z)^2 has a negative direction
        b = 1.05 * lugre_passivity_bound(Fc, s2, arm.v_max[i])
        r = s0 * arm.v_max[i] / Fc
        Q = np.array([[b + s2, 0.5 * b * r + s2 * r], [0.5 * b * r + s2 * r, r * s0 + s2 * r * r]])
        assert np.linalg.eigvalsh(Q).min() < 0
        b = lugre_passivity_bound(Fc, s2, arm.v_max[i])
        Q = np.array([[b + s2, 0.5 * b * r + s2 * r], [0.5 * b * r + s2 * r, r * s0 + s2 * r * r]])
        assert np.linalg.eigvalsh(Q).min() >= -1e-9 * np.abs(Q).max()


# -- breakaway and hold on the whole truth plant ------------------------------------------------------
def _breakaway(fm, rate, t_final):
    S = _setup("oberon3-free", fm, **{"sim.t_final": t_final})
    G = _gravity(S)
    Y, lay = _run(S, lambda t, q, v: G + np.array([rate * t, 0.0, 0.0]), t_final)
    return S, Y, lay


def test_breakaway_under_a_torque_ramp():
    """The Oberon azimuth (vertical axis: no gravity), the other joints held at G(q0), a torque ramp of
    F_s' / 4 per second (18 N m/s): below the static level F_s' = s_F F_s the joint only deflects its
    bristles, along the quasi-static presliding curve q = (F_s/sigma0) ln(F_s'/(F_s' - tau))
    (friction.py) to 2 %; it breaks away (|v| > v_s) below F_s', within 5 % of it (measured 70.4
    against 72 N m), the peak friction within 5 % too; the gap is the rate dependence of the breakaway
    force (Canudas de Wit et al. 1995): a three times slower ramp breaks away closer to F_s'.  The tanh
    model of the same arm creeps from the first newton metre."""
    cfg = FAMILY.resolve("oberon3-free")
    rate = 0.25 * cfg.slave.friction_scale * load_arm("oberon3", friction_model="lugre").static_friction[0]
    out = {fm: _breakaway(fm, rate, 4.5) for fm in ("lugre", "tanh")}
    S, Y, lay = out["lugre"]
    arm, s_F = S.slave, S.cfg.slave.friction_scale
    Fs, s0, vs = s_F * arm.static_friction[0], s_F * arm.bristle_stiffness[0], arm.stribeck_velocity[0]
    tau = rate * np.arange(Y.shape[0]) * S.cfg.sim.T
    dq = Y[:, lay["q_s"]][:, 0] - S.q_s0[0]
    v = Y[:, lay["v_s"]][:, 0]
    k_break = int(np.argmax(np.abs(v) > vs))
    assert k_break > 0
    tau_break = tau[k_break]
    assert 0.95 * Fs < tau_break < Fs, (tau_break, Fs)
    c = rbd.pack_chain(arm)
    F = np.array([rbd.seal_friction(c, y[lay["v_s"]], y[lay["z_s"]], s_F)[0] for y in Y[: k_break + 200]])
    assert 0.95 * Fs < F.max() < Fs, (F.max(), Fs)
    S3, Y3, _ = _breakaway("lugre", rate / 3.0, 4.5 * 3.0)
    k3 = int(np.argmax(np.abs(Y3[:, lay["v_s"]][:, 0]) > vs))
    tau3 = rate / 3.0 * k3 * S.cfg.sim.T
    assert tau_break < tau3 < Fs, (tau_break, tau3, Fs)
    for f in (0.25, 0.5, 0.75, 0.9):
        k = int(np.searchsorted(tau, f * Fs))
        closed = (Fs / s0) * math.log(1.0 / (1.0 - f))
        assert abs(dq[k] / closed - 1.0) < 0.02, (f, dq[k], closed)
    below = tau < 0.9 * Fs
    assert np.abs(dq[below]).max() <= (Fs / s0) * math.log(10.0) * 1.02  # milliradians, no motion
    assert np.abs(Y[:k_break, lay["z_s"]]).max() <= arm.static_friction.max() / arm.bristle_stiffness.min()
    assert dq[-1] > 0.1  # after breakaway it slides
    # the other joints stay stuck meanwhile (within their bristles)
    assert np.abs(Y[:k_break, lay["q_s"]][:, 1:] - S.q_s0[1:]).max() < 1e-6
    # tanh: no stiction, the joint is already sliding at a quarter of the load
    S_t, Y_t, lay_t = out["tanh"]
    k = int(np.searchsorted(tau, 0.25 * Fs))
    assert Y_t[k, lay_t["q_s"]][0] - S.q_s0[0] > 10 * (Fs / s0) * math.log(1.0 / 0.75)


def test_unpowered_oberon_holds_its_load():
    """Issue 12's example: the unpowered Oberon (tau_s = 0), its shoulder carrying G = 59 N m below the
    80 N m Coulomb level (the preset's; 150 N m when the issue was written).  tanh creeps (several
    degrees in 5 s); LuGre holds within the bristle
    deflection F_s / sigma0 = 1 mrad, the bristles never beyond it (Property 1 of the 1995 paper), at rest
    at the end with sigma0' z = -G (the static balance of eq. 1)."""
    S = _setup("oberon3-free", "tanh")
    Y, lay = _run(S, lambda t, q, v: np.zeros(3), 5.0)
    G = _gravity(S)
    assert 50.0 < abs(G[1]) < S.slave.coulomb[1]
    creep = np.degrees(abs(Y[-1, lay["q_s"]][1] - S.q_s0[1]))
    assert creep > 3.0, creep  # measured 10.0 deg (4.9 with the earlier 150 N m)

    S = _setup("oberon3-free", "lugre")
    Y, lay = _run(S, lambda t, q, v: np.zeros(3), 5.0)
    arm, s_F = S.slave, S.cfg.slave.friction_scale
    bristle = arm.static_friction / arm.bristle_stiffness  # 1 mrad
    dq = np.abs(Y[:, lay["q_s"]] - S.q_s0).max(axis=0)
    assert np.all(dq <= bristle), dq  # measured 0.96 mrad on the shoulder (0.36 with the earlier preset)
    assert np.all(np.abs(Y[:, lay["z_s"]]) <= bristle)
    assert np.abs(Y[-1, lay["v_s"]]).max() < 1e-9
    G_end = _gravity(S, Y[-1, lay["q_s"]])
    np.testing.assert_allclose(s_F * arm.bristle_stiffness * Y[-1, lay["z_s"]], -G_end, rtol=1e-6, atol=1e-9)


# -- the compiled plant against the Pinocchio reference ----------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("name", ["oberon3-contact", "alpha3-current", "planar2-intermittent"])
def test_compiled_plant_matches_the_reference_with_bristles_and_stops(name):
    """Accelerations and contact forces of plant.slave_accel (compiled) and Setup.slave_accel (Pinocchio)
    at random states with bristle deflections and some joints past their end stops, to 1e-10; the
    bristle rates and the end-stop torques of both paths equal."""
    S = _setup(name, "lugre", **{"environment.m_e": 0.4})
    sc, pp = rbd.pack_chain(S.slave), P.pack_plant_params(S)
    arm = S.slave
    rng = np.random.default_rng(11)
    past = 0
    for _ in range(12):
        t = 0.0005 * rng.integers(0, 2000)
        q = S.q_s0 + 0.05 * rng.normal(size=S.n)
        j = rng.integers(0, S.n)  # one joint near (often beyond) a stop
        q[j] = (arm.upper[j] if rng.random() < 0.5 else arm.lower[j]) + 0.02 * rng.normal()
        v, tau = 0.2 * rng.normal(size=S.n), 20.0 * rng.normal(size=S.n)
        z = rng.uniform(-1, 1, size=S.n) * arm.static_friction / arm.bristle_stiffness
        ref = S.slave_accel(t, q, v, tau, z=z)
        got = P.slave_accel(sc, pp, t, q, v, tau, z)
        for x, r in zip(got, ref, strict=True):
            np.testing.assert_allclose(x, r, rtol=0, atol=1e-10 * max(1.0, np.abs(r).max()))
        stop = arm.end_stop_torque(q, v)
        np.testing.assert_array_equal(rbd.end_stops(sc, q, v), stop)
        past += bool(stop.any())
        np.testing.assert_allclose(rbd.bristle_rates(sc, v, z), arm.bristle_rate(v, z), rtol=1e-14, atol=0)
        np.testing.assert_allclose(rbd.rnea(sc, q, v, tau, 1.1, 0.9, 1.3, 1.2, np.zeros(3), z),
                                   arm.inverse_dynamics(q, v, tau, Fluid(1.1, 0.9, 1.3, 1.2), z),
                                   rtol=0, atol=1e-10 * max(1.0, np.abs(tau).max()))
    assert past > 3


def test_whole_lugre_trajectory_equals_the_pinocchio_path():
    """The closed loop with the LuGre truth plant: every logged signal of the compiled run within 1e-9
    (times its size above 1) of the reference run (the bristle state carried through both RK4s)."""
    # the reference path reads exact states: the idealised sensors, the LuGre plant (the default) kept
    cfg = FAMILY.resolve("oberon3-contact", overrides={**IDEALISED, "slave.friction_model": "lugre",
                                                       "sim.t_final": 0.4})
    a = simulate_config(cfg, model="compiled")
    b = simulate_config(cfg, model="pinocchio")
    assert np.abs(b["q_s_1"] - b["q_s_1"][0]).max() > 1e-4
    for key, ref in b.signals.items():
        dev = float(np.max(np.abs(a[key] - ref)))
        assert dev <= 1e-9 * max(1.0, float(np.max(np.abs(ref)))), (key, dev)


# -- end stops ------------------------------------------------------------------------------------
@pytest.mark.parametrize("v0", [0.0, 0.25, 0.5])
def test_driven_joint_stays_within_the_compliance_of_its_end_stop(v0):
    """The Alpha's base joint (vertical axis) arriving at its upper stop at v0 <= its 0.5 rad/s limit,
    driven in at its full effort tau = 9 N m, the other joints held at G(q), the added mass constant:
    the penetration delta never exceeds the energy bound k delta^2 / 2 <= KE0 + tau delta, i.e.
    delta <= tau/k + sqrt((tau/k)^2 + 2 KE0 / k), KE0 = v^T H v / 2 at the contact (friction.py; 2 tau / k
    from rest), and at rest it settles at delta = (tau - F) / k with |F| <= F_s'."""
    S = _setup("alpha3-free", "lugre", **{"slave.added_mass_var": 0.0})
    arm = S.slave
    n = S.n
    tau0, k_stop = arm.tau_max[0], arm.stop_stiffness[0]
    y0 = S.initial_state()
    lay = P.state_layout(n, S.n_z)
    y0[lay["q_s"]][0] = arm.upper[0]
    y0[lay["v_s"]][0] = v0
    q_start, v_start = y0[lay["q_s"]].copy(), y0[lay["v_s"]].copy()
    G = _gravity(S, q_start)
    Y, lay = _run(S, lambda t, q, v: G + np.array([tau0, 0.0, 0.0]), 3.0, y0=y0)
    delta = Y[:, lay["q_s"]][:, 0] - arm.upper[0]
    KE0 = 0.5 * v_start @ arm.mass_matrix(q_start, S.cfg.slave.added_mass_scale) @ v_start
    bound = tau0 / k_stop + math.sqrt((tau0 / k_stop) ** 2 + 2 * KE0 / k_stop)
    assert delta.max() > 0.5 * tau0 / k_stop  # it reached the stop
    assert delta.max() <= bound, (delta.max(), bound)
    assert abs(Y[-1, lay["v_s"]][0]) < 1e-6
    F = S.cfg.slave.friction_scale * arm.static_friction[0]
    assert (tau0 - F) / k_stop - 1e-9 <= delta[-1] <= (tau0 + F) / k_stop + 1e-9
    # the other joints stayed put (to their bristles)
    assert np.abs(Y[:, lay["q_s"]][:, 1:] - q_start[1:]).max() < 1e-2


def test_end_stop_torque_only_pushes_back():
    arm = load_arm("oberon3")
    up, lo, k, c = arm.upper, arm.lower, arm.stop_stiffness, arm.stop_damping
    z = np.zeros(3)
    np.testing.assert_array_equal(arm.end_stop_torque(arm.q0, np.ones(3)), z)  # inside: nothing
    np.testing.assert_allclose(arm.end_stop_torque(up + 0.01, z), -k * 0.01, rtol=1e-12)
    np.testing.assert_allclose(arm.end_stop_torque(lo - 0.01, z), k * 0.01, rtol=1e-12)
    np.testing.assert_allclose(arm.end_stop_torque(up + 0.01, 0.1 * np.ones(3)), -k * 0.01 - 0.1 * c)
    # leaving fast: the damper would pull towards the stop; a contact does not pull (0)
    np.testing.assert_array_equal(arm.end_stop_torque(up + 1e-4, -10.0 * np.ones(3)), z)


# -- limits and parameters from the arm files ---------------------------------------------------------
def test_preset_limits_are_loaded():
    a = load_arm("oberon3")
    np.testing.assert_allclose(a.lower, [-1.047, -1.571, 0.0])
    np.testing.assert_allclose(a.upper, [1.047, 1.571, 2.618])
    np.testing.assert_allclose(a.v_max, [0.17, 0.17, 0.15])
    np.testing.assert_allclose(a.tau_max, [400.0, 800.0, 400.0])
    b = load_arm("alpha3")
    np.testing.assert_allclose(b.tau_max, 9.0)
    np.testing.assert_allclose(b.v_max, 0.5)
    for name in SLAVES:
        arm = load_arm(name, friction_model="lugre")
        assert np.all(arm.lower < arm.q0) and np.all(arm.q0 < arm.upper)
        assert np.all(arm.static_friction >= arm.coulomb) and np.all(arm.stop_stiffness > 0)


def _copy(tmp_path, name="oberon3"):
    d = tmp_path / name
    shutil.copytree(preset_dir(name), d)
    return d


def _edited_file_is_one_line(tmp_path, name, old, new, msg):
    """The arm folder with ``old`` replaced by ``new`` in its file ``name``: load_arm refuses it in one
    line naming the file and saying ``msg``."""
    d = _copy(tmp_path)
    f = d / name
    text = f.read_text()
    assert old in text
    f.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError) as exc:
        load_arm(d)
    s = str(exc.value)
    assert "\n" not in s and str(f) in s and msg in s, s


URDF_BAD = [
    ('effort="800"', 'effort="0"', "'shoulder', field limit/effort = 0: must be > 0"),
    ('velocity="0.15"', 'velocity="-1"', "'elbow', field limit/velocity = -1: must be > 0"),
    ('lower="0.0" upper="2.618"', 'lower="2.7" upper="2.618"',
     "'elbow', field limit/lower = 2.7: must be < limit/upper = 2.618"),
    ('lower="-1.047" upper="1.047" effort="400"', 'upper="1.047" effort="400"',
     "'azimuth', field limit/lower: missing"),
    ('<limit lower="-1.571" upper="1.571" effort="800" velocity="0.17"/>', '',
     "'shoulder': missing <limit lower upper velocity effort>"),
    ('effort="400"', 'effort="lots"', "'azimuth', field limit/effort = 'lots': must be a number"),
]


@pytest.mark.parametrize("old, new, msg", URDF_BAD)
def test_bad_limits_are_one_line_naming_joint_and_field(tmp_path, old, new, msg):
    _edited_file_is_one_line(tmp_path, "arm.urdf", old, new, msg)


YAML_BAD = [
    ("static_friction: 60.0", "static_friction: 30.0",
     "joint 'azimuth', field static_friction = 30: must be >= the Coulomb friction F_c = 40"),
    ("bristle_stiffness: 60000.0", "bristle_stiffness: 0.0",
     "joint 'azimuth', field bristle_stiffness = 0.0: must be > 0"),
    ("bristle_damping: 500.0", "bristle_damping: -1.0",
     "joint 'azimuth', field bristle_damping = -1.0: must be > 0"),
    ("bristle_damping: 500.0", "bristle_damping: 5000.0",
     "joint 'azimuth', field bristle_damping = 5000: must be <= 988.77, the passivity bound"),
    ("stribeck_velocity: 0.02, ", "", "joint 'azimuth': missing field(s) stribeck_velocity"),
    ("stop_stiffness: 40000.0", "stop_stiffness: -5.0",
     "joint 'azimuth', field stop_stiffness = -5.0: must be > 0"),
    ("stop_damping: 741.0", "stop_damping: -1", "joint 'azimuth', field stop_damping = -1: must be >= 0"),
    ("  azimuth:  {", "  wrist:  {", "joints: 'wrist' is not a moving joint of the URDF"),
    ("static_friction: 60.0,", "static_friction: 60.0, stiction: 1,",
     "joint 'azimuth': unknown field(s) stiction"),
]


@pytest.mark.parametrize("old, new, msg", YAML_BAD)
def test_bad_friction_and_stops_are_one_line_naming_joint_and_field(tmp_path, old, new, msg):
    _edited_file_is_one_line(tmp_path, "hydro.yaml", old, new, msg)


def test_lugre_without_parameters_is_refused(tmp_path):
    d = _copy(tmp_path)
    f = d / "hydro.yaml"
    text = f.read_text()
    f.write_text(text[: text.index("joints:")])
    assert load_arm(d).stop_stiffness.tolist() == [0.0, 0.0, 0.0]  # tanh: fine, no stops
    with pytest.raises(ConfigError) as exc:
        load_arm(d, friction_model="lugre")
    assert "joint 'azimuth': no LuGre friction parameters" in str(exc.value) and str(f) in str(exc.value)
    with pytest.raises(ConfigError, match="slave.friction_model = 'coulomb'"):
        FAMILY.resolve("oberon3-free", overrides={"slave.friction_model": "coulomb"})


# -- the controller's nominal friction ----------------------------------------------------------------
def test_nominal_friction_is_not_the_truth():
    """The ASMC's nominal arm keeps tanh friction at asmc.friction_nominal_scale x the file's values and
    its own smoothing velocity, whatever the truth's model; the adaptation starts from those."""
    S = _setup("oberon3-free", "lugre", **{"asmc.friction_nominal_scale": 0.8, "asmc.friction_v_eps": 0.02,
                                          "slave.v_eps": 0.07})
    assert S.slave.friction_model == "lugre" and S.slave_nom.friction_model == "tanh"
    assert S.slave_nom.v_eps == 0.02 and S.slave.v_eps == 0.07
    np.testing.assert_allclose(S.slave_nom.coulomb, 0.8 * S.slave.coulomb)
    np.testing.assert_allclose(S.slave_nom.damping, 0.8 * S.slave.damping)
    g = S.asmc.reg.groups["friction"]
    np.testing.assert_allclose(S.asmc.reg.theta_nominal[g], 0.8 * np.concatenate([S.slave.damping,
                                                                                  S.slave.coulomb]))
    v = np.array([0.01, -0.03, 0.1])
    np.testing.assert_allclose(S.slave_nom.friction(v), 0.8 * (S.slave.damping * v + S.slave.coulomb
                                                               * np.tanh(v / 0.02)), rtol=1e-14)


def test_bad_limit_through_the_cli_is_exit_code_2(tmp_path):
    """The command line: a slave folder whose URDF has a limit <= 0 is one line on stderr, exit code 2."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    d = _copy(tmp_path, "planar2")
    f = d / "arm.urdf"
    f.write_text(f.read_text().replace('effort="200"', 'effort="-3"', 1))
    src = str(Path(__file__).resolve().parents[1] / "src")
    env = {**os.environ, "PYTHONPATH": src + os.pathsep + os.environ.get("PYTHONPATH", "")}
    res = subprocess.run([sys.executable, "-m", "uwteleop.cli", "run", "planar2-free", "--set",
                          f"arm.slave_dir={d}", "--set", "sim.t_final=0.01", "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert "joint 'joint1', field limit/effort = -3: must be > 0" in res.stderr and str(f) in res.stderr


@pytest.mark.parametrize("v", [0.5, 3.0, 20.0])
def test_bristle_relaxation_cap_keeps_rk4_stable_and_the_steady_state(v):
    """At a constant speed v the bristles relax at r = sigma0 |v| / g(v) to z_ss = g(v) sgn(v) / sigma0
    (the Stribeck curve F = g(v) sgn(v) + sigma2 v).  RK4 at the 1 ms step is stable for h r <= 2.785:
    an oberon3 joint's sigma0 = 1500 F_c leaves the published equation unstable above ~1.9 rad/s (it
    diverges there); with the cap r_max = LUGRE_HR_MAX / h the bristles still reach z_ss and the force
    the Stribeck curve, to rounding; below the cap (0.5 rad/s) the capped rate is the published one, bit
    for bit."""
    from uwteleop.ndof.friction import LUGRE_HR_MAX, lugre_force, lugre_rate, stribeck

    Fc, Fs, vs, s0, s1, s2 = 40.0, 60.0, 0.01, 60000.0, 300.0, 50.0
    h = 1e-3
    r_max = LUGRE_HR_MAX / h

    def run(cap):
        z = 0.0
        for _ in range(200):
            k1 = lugre_rate(v, z, Fc, Fs, vs, s0, cap)
            k2 = lugre_rate(v, z + 0.5 * h * k1, Fc, Fs, vs, s0, cap)
            k3 = lugre_rate(v, z + 0.5 * h * k2, Fc, Fs, vs, s0, cap)
            k4 = lugre_rate(v, z + h * k3, Fc, Fs, vs, s0, cap)
            z += h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            if not math.isfinite(z) or abs(z) > 1e6:
                return math.inf
        return z

    g = stribeck(v, Fc, Fs, vs)
    z_ss = g / s0
    z = run(r_max)
    assert z == pytest.approx(z_ss, rel=1e-12)
    assert lugre_force(v, z, Fc, Fs, vs, s0, s1, s2, r_max) == pytest.approx(g + s2 * v, rel=1e-9)
    r = s0 * v / g
    if h * r <= LUGRE_HR_MAX:           # below the cap: the published equation, the same numbers
        assert run(INF) == z
        for zz in (0.0, 0.3 * z_ss, -z_ss):
            assert lugre_rate(v, zz, Fc, Fs, vs, s0, r_max) == v - s0 * abs(v) * zz / g
    else:                               # beyond RK4's limit the uncapped bristles blow up
        assert h * r > 2.785 and run(INF) == math.inf


def test_setup_caps_the_bristle_relaxation_at_the_rk4_step():
    """The truth slave's chain carries r_max = LUGRE_HR_MAX / h for the run's RK4 step h = T / substeps."""
    from uwteleop.ndof.engine import Setup
    from uwteleop.ndof.friction import LUGRE_HR_MAX

    for sub in (1, 4):
        S = Setup(FAMILY.resolve("oberon3-free", overrides={"sim.substeps": sub}))
        assert S.slave.friction_model == "lugre"
        assert S.slave.lugre_rate_max == pytest.approx(LUGRE_HR_MAX * sub / 1e-3, rel=1e-12)
        assert rbd.pack_chain(S.slave).f[-1] == S.slave.lugre_rate_max      # the packed chain's last float
