"""The closed n-DOF teleoperator: ASMC tracking on every preset with current and contact, the DOB
against master friction, the FAMILY interface the CLI uses, divergence and singularity handling."""

from __future__ import annotations

import json

import numpy as np
import pytest
from matplotlib.figure import Figure

from uwteleop.errors import SimulationDiverged
from uwteleop.ndof import FAMILY, simulate
from uwteleop.ndof.config import EXACT_SENSORS
from uwteleop.ndof.controller import SingularityWarning


def _norm_rows(traj, prefix, n):
    return np.linalg.norm(np.column_stack([traj[f"{prefix}_{i}"] for i in range(n)]), axis=1)


# Bounds (measured over 4 s, 1 kHz: rms 0.02 / 0.14 / 0.13 mm, max 0.07 / 0.20 / 0.36 mm for planar2 /
# alpha3 / oberon3) with a margin of about 3-7x.  Why a fraction of a millimetre, not zero: the unknown
# part rho of eq. (8) here is the 1 Hz added-mass swing (+50 %), +50 % drag, +20 % seal friction (30 N m
# on the Oberon joints), the current's drag, and the contact force while the environment estimates
# converge; the sliding loop answers with a stiffness of about K_d Lambda (40 kN/m planar2, 240 kN/m
# oberon3, 3.2 kN/m alpha3) plus the adaptation.  Oberon's seal friction flips sign (2 x 180 N m) at
# velocity reversals, which no smooth estimate follows at once; alpha3's soft loop gives it the largest
# error relative to its size.
BOUNDS = {"planar2": (2e-4, 5e-4), "alpha3": (5e-4, 1e-3), "oberon3": (5e-4, 1.5e-3)}


@pytest.fixture(scope="module", params=sorted(BOUNDS))
def current_run(request):
    name = f"{request.param}-current"
    return request.param, simulate(name, **{"sim.t_final": 4.0})


def test_asmc_tracks_in_contact_and_current(current_run):
    arm, traj = current_run
    m = traj.metrics
    rms_b, max_b = BOUNDS[arm]
    assert not m["diverged"]
    assert m["rms_pos_error"] < rms_b and m["max_pos_error"] < max_b
    n = traj.settings["n_dof"]
    # there was contact, and a real motion to track (errors small against the excursion)
    assert m["n_contacts"] >= 1 and m["peak_f_s"] > 5.0
    excursion = np.ptp(np.column_stack([traj[f"x_d_{i}"] for i in range(n)]), axis=0).max()
    assert m["rms_pos_error"] < 0.05 * excursion
    # the current was on
    assert np.linalg.norm(traj.params["slave"]["current"]) > 0.2
    # force transparency after the start-up: the operator feels the reflected force (eq. 35)
    f_r = _norm_rows(traj, "f_r", n)
    assert m["rms_force_error_steady"] < 0.05 * max(f_r.max(), 1.0)


def test_trajectory_signals_metrics_figures(current_run):
    arm, traj = current_run
    n = traj.settings["n_dof"]
    for p in ("x_m", "x_s", "f_h", "f_s", "tau_m", "tau_s", "q_m", "q_s", "phi", "d_hat"):
        for i in range(n):
            assert traj[f"{p}_{i}"].shape == traj.t.shape
    json.dumps(traj.metrics)
    for key in (
        "rms_pos_error",
        "max_pos_error",
        "rms_force_error",
        "max_force_error",
        "peak_tau_s",
        "contact_intervals",
        "diverged",
    ):
        assert key in traj.metrics
    if arm == "alpha3":
        figs = FAMILY.figures(traj)
        assert set(figs) == {"paths", "forces", "torques"}
        assert all(isinstance(f, Figure) for f in figs.values())
        header = traj.to_csv_text().split("\n", 1)[0].split(",")
        assert header[0] == "t" and "x_s_2" in header and "tau_s_0" in header


def test_composite_adaptation_helps_in_contact():
    """Eq. (20)'s prediction-error term W^T E_w: several times smaller tracking error in contact than
    the Slotine-Li gradient alone (measured 0.01 vs 0.65 mm rms, planar2).  It does not identify k_e
    itself: with the surface offset as a parameter, k_e and k_e * distance are nearly collinear for a
    short press (tracking is the claim, MODEL.md)."""
    on = simulate("planar2-contact", **{"sim.t_final": 2.0})
    off = simulate("planar2-contact", **{"sim.t_final": 2.0, "asmc.composite": False})
    assert on.metrics["rms_pos_error"] < 0.3 * off.metrics["rms_pos_error"]


def test_dob_reduces_master_friction_felt():
    """Sec. 4: with the DOB, raising the master's seal friction tenfold barely changes what the operator
    feels (f_h) or where the hand goes; without it, it does (by a hundred times more).  The observer's
    claim is on exact states (EXACT_SENSORS): the encoders' quantum would add its own few 0.01 N."""

    def run(dob, friction):
        tr = simulate(
            "alpha3-free", **{**EXACT_SENSORS, "sim.t_final": 2.0, "dob.enabled": dob,
                              "master.friction_scale": friction}
        )
        keep = tr.t >= 0.5
        return np.column_stack([tr[f"f_h_{i}"] for i in range(3)])[keep]

    felt = {
        dob: np.sqrt(np.mean(np.sum((run(dob, 10.0) - run(dob, 0.0)) ** 2, axis=1))) for dob in (True, False)
    }
    assert felt[True] < 0.05 * felt[False]
    assert felt[True] < 0.02  # N, against ~1 N without the observer


def test_family_interface_and_rerun_from_toml(tmp_path):
    assert {
        "planar2-free",
        "planar2-contact",
        "planar2-intermittent",
        "oberon3-contact",
        "oberon3-current",
        "alpha3-contact",
        "alpha3-current",
    } <= set(FAMILY.scenarios)
    assert all(isinstance(v, str) and v for v in FAMILY.scenarios.values())
    cfg = FAMILY.resolve("planar2-intermittent", overrides={"sim.t_final": 0.05})
    a = FAMILY.simulate_config(cfg, "planar2-intermittent")
    p = tmp_path / "run.toml"
    p.write_text(cfg.to_toml())
    b = FAMILY.simulate_config(FAMILY.resolve("planar2-free", str(p)), "planar2-intermittent")
    for k in a.signals:
        np.testing.assert_array_equal(a[k], b[k])
    assert a.settings["scenario"] == "planar2-intermittent" and a.params == cfg.to_dict()


def test_beyond_the_sampled_loop_limit_the_actuators_chatter_at_their_limits():
    # K_d 30x beyond the sampled-loop limit 2 m / T of alpha3's task space (MODEL.md): with the arm's
    # effort limits (9 N m per joint, alpha3's URDF) the loop cannot run away; it chatters at the limits.
    # On the defaults (LuGre, realistic sensors): the chattering joints reach ~9 rad/s, far past the
    # LuGre bristles' RK4 bound at 1 ms (~1.9 rad/s), which the capped relaxation keeps stable
    # (friction.lugre_rate; uncapped, this run diverged at 8 ms)
    over = {"sim.t_final": 1.0}
    with pytest.warns(UserWarning, match="discrete stability limit"):
        traj = simulate("alpha3-free", **{**over, "asmc.K_d": 8000.0, "sim.state_limit": 1e3})
    tau = np.column_stack([traj[f"tau_s_{i}"] for i in range(3)])
    assert np.abs(tau).max() <= 9.0 and traj["sat_s"].mean() > 0.5
    assert traj.metrics["rms_pos_error"] > 10 * simulate("alpha3-free", **over).metrics["rms_pos_error"]


def test_divergence_raises_with_the_samples_so_far():
    # the force-reflection loop 250x beyond k_force k_pos k_e < k_op (docs/ndof.md): no effort limit saves
    # it (the reference-rate governor off: it holds the joints at their ratings, the loop grows slower)
    with pytest.raises(SimulationDiverged) as exc:
        simulate("alpha3-contact", **{"master.k_force": 50.0, "sim.t_final": 1.0, "sim.state_limit": 1e3,
                                      "asmc.v_limit_scale": 0.0})
    err = exc.value
    assert 0.0 < err.t < 1.0 and err.trajectory is not None
    assert err.trajectory.t.size >= 1 and err.trajectory.metrics["diverged"] is True


def test_singularity_warns_and_keeps_running():
    with pytest.warns(SingularityWarning, match="near singular"):
        traj = simulate("alpha3-free", **{"sim.t_final": 0.05, "asmc.sigma_warn": 10.0})
    assert np.isfinite(traj["tau_s_0"]).all()


def test_intermittent_contact_is_met_and_left(tmp_path):
    """Fig. 6 in n-DOF: the surface 4 cm below the start is met about 1 s in and left again."""
    traj = simulate("planar2-intermittent", **{"sim.t_final": 4.0})
    (t0, t1), *_ = traj.metrics["contact_intervals"]
    assert 0.7 < t0 < 1.5 and t1 < 3.95
    # no force while apart, never a pulling force (unilateral eq. 2); normal is -z: f_s_1 <= 0
    f = traj["f_s_1"]
    assert np.all(f <= 0.0) and np.all(traj["f_s_0"] == 0.0)
    assert np.all(f[traj.t < t0 - 0.01] == 0.0)
    # the trajectory saves and loads without loss
    p = traj.save(tmp_path / "run.npz")
    back = type(traj).load(p)
    assert back.metrics == json.loads(json.dumps(traj.metrics)) and back.settings == traj.settings
    np.testing.assert_array_equal(back["x_s_1"], traj["x_s_1"])


def test_unilateral_contact_with_environment_mass():
    """Eq. (2) with m_e > 0: the object's mass moves with the tool only while in contact."""
    from uwteleop.ndof.engine import Setup

    cfg = FAMILY.resolve("alpha3-contact", overrides={"environment.m_e": 0.5, "sim.t_final": 0.1})
    S = Setup(cfg)
    q, v, tau = S.q_s0, np.zeros(3), np.zeros(3)
    a0, f0, *_ = S.slave_accel(0.0, q, v, tau)
    # on the surface at rest: no force; 2 mm in, pressing at 1 cm/s: k_e delta + b_e delta_dot
    assert not f0.any()
    x, J, _ = S.slave.task(q, v)
    x_in, xd_in = x + 0.002 * S.normal, 0.01 * S.normal
    f_n, on = S.contact(x_in, xd_in)
    assert on and f_n == pytest.approx(1000.0 * 0.002 + 50.0 * 0.01)
    assert S.contact(x_in, -5 * xd_in) == (0.0, False)  # leaving fast: the surface cannot pull
    assert S.contact(x - 0.002 * S.normal, xd_in) == (0.0, False)  # apart
    # in contact the object's 0.5 kg moves with the tool: the same push accelerates the tool less
    q_in = q + np.linalg.solve(J, 0.002 * S.normal)
    push = J.T @ (5.0 * S.normal)
    v_in = np.linalg.solve(J, xd_in)
    a_c, f_c, *_ = S.slave_accel(0.0, q_in, v_in, push)
    S2 = Setup(cfg.with_overrides({"environment.m_e": 0.0}))
    a_0, f_0, *_ = S2.slave_accel(0.0, q_in, v_in, push)
    assert f_c[2] < 0.0 and f_c[:2].tolist() == [0.0, 0.0]
    # f_s = n (m_e delta_dd + spring-damper): the extra force is the object's inertia, m_e delta_dd
    _, J_in, jdv_in = S.slave.task(q_in, v_in)
    delta_dd = float(S.normal @ (J_in @ a_c + jdv_in))
    np.testing.assert_allclose(f_c - f_0, S.normal * 0.5 * delta_dd, rtol=1e-9, atol=1e-12)
    # and the push accelerates the tool along the normal less with the object's mass attached
    assert float(S.normal @ (J_in @ a_c + jdv_in)) < float(S.normal @ (J_in @ a_0 + jdv_in))
    traj = FAMILY.simulate_config(cfg, "alpha3-contact")
    assert np.isfinite(traj["f_s_2"]).all()


@pytest.mark.parametrize("name", ["alpha3-free", "planar2-free"])
def test_hand_and_master_are_one_body(name):
    """master_accel (aba with the hand's mass on the handle, its weight cancelled) equals the explicit
    (H_m + m_op J^T J) a = u + J^T (f_op - b_op xd - k_op dx - m_op Jdot v) - c - g - F (MODEL.md)."""
    from uwteleop.ndof.arm import Fluid
    from uwteleop.ndof.engine import Setup

    S = Setup(FAMILY.resolve(name, overrides={"master.friction_scale": 3.0}))
    op, nom = S.cfg.operator, S.master_nom
    rng = np.random.default_rng(11)
    for t in (0.3, 1.7):
        q = S.q_m0 + 0.1 * rng.normal(size=S.n)
        v, u = rng.normal(size=S.n), 0.1 * rng.normal(size=S.n)
        a, f_h, x, xd, xdd, J = S.master_accel(t, q, v, u)
        _, J2, jdv = nom.task(q, v)
        f_ext = S.f_op(t) - op.b_op * J2 @ v - op.k_op * (x - S.x_m0) - op.m_op * jdv
        H = nom.mass_matrix(q) + op.m_op * J2.T @ J2
        b = nom.inverse_dynamics(q, v, 0 * v, Fluid(s_F=3.0))
        a_ref = np.linalg.solve(H, u + J2.T @ f_ext - b)
        np.testing.assert_allclose(a, a_ref, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(
            f_h, f_ext + op.m_op * jdv - op.m_op * (J2 @ a_ref + jdv), rtol=1e-9, atol=1e-9
        )


def test_master_starts_at_rest_held_by_its_dob():
    """Before t = 0 the device is held at q_m0 (u_m = g_m(q_m0), the observer in its steady state): with
    no operator input nothing moves and the hand feels nothing; without the DOB it sags onto the hand.
    On exact states (EXACT_SENSORS): a quantised encoder moves the observer's input by its quantum."""
    on = simulate("alpha3-free", **{**EXACT_SENSORS, "sim.t_final": 0.3, "operator.f_op_variant": "zero"})
    q = np.column_stack([on[f"q_m_{i}"] for i in range(3)])
    assert np.abs(q - q[0]).max() < 1e-9
    assert _norm_rows(on, "f_h", 3).max() < 1e-9
    assert _norm_rows(on, "x_s", 3).max() == pytest.approx(np.linalg.norm(on.settings["x_s0"]), abs=1e-5)
    off = simulate(
        "alpha3-free", **{**EXACT_SENSORS, "sim.t_final": 0.3, "operator.f_op_variant": "zero",
                          "dob.enabled": False}
    )
    assert _norm_rows(off, "f_h", 3)[-1] > 0.1  # the hand now carries the device's weight [N]
