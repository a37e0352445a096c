"""Force reflection, eqs. (34)-(35): tau_m = Zhat_m q_m - f_s with the first-order Zhat_m q_m = b_n v_m
gives f_h = (Z_m - Zhat_m) q_m + f_s = m_n a_m + f_s: the operator feels the slave's force plus the
master's inertia only (Sec. 6, free motion: "operator feels master impedance at high frequency")."""

import numpy as np
import pytest

import uwteleop


def residual(traj):
    """f_h - (m_n a_m + f_s): what eq. (35) says should vanish."""
    cfg = traj.config
    return traj["f_h"] - (cfg.dob.m_n * traj["a_m"] + traj["f_s"])


def rms(x):
    return float(np.sqrt(np.mean(x * x)))


def test_free_motion_operator_feels_master_inertia_only():
    """Exact nominal model, no friction: eq. (35) holds to the DOB's numerical residue.  Measured:
    RMS 1.3e-5 N, max 1.3e-3 N, against an RMS hand force of 0.37 N (= m_n a_m)."""
    traj = uwteleop.simulate("free")
    r = residual(traj)
    steady = traj.t >= 1.0
    assert rms(r[steady]) < 1e-4
    assert np.abs(r).max() < 5e-3
    assert rms(traj["f_h"][steady]) > 100 * rms(r[steady])     # there is a felt force: the inertia
    assert (traj["f_s"] == 0.0).all()


def test_contact_operator_feels_the_environment_force():
    """Continuous contact: f_h follows f_s (~90 N RMS) to within 0.05 N RMS (measured 0.025 N) after
    the start-up."""
    traj = uwteleop.simulate("contact")
    steady = traj.t >= 1.0
    assert rms(residual(traj)[steady]) < 0.05
    assert rms(traj["f_s"][steady]) > 50.0


@pytest.mark.parametrize("scenario", ["free-friction", "contact"])
def test_dob_removes_master_friction_from_the_felt_force(scenario):
    """Sec. 4: the DOB cancels the master's friction (Coulomb 2 N, Stribeck 3 N, viscous 1 N s/m).
    Without it the operator feels that friction on top of eq. (35) (measured residual 1.9-2.0 N RMS);
    with it the residual falls below 0.1 N RMS (measured 0.027-0.030 N)."""
    friction = {"master.F_c": 2.0, "master.F_s": 3.0, "master.F_v": 1.0}
    with_dob = uwteleop.simulate(scenario, **friction)
    without = uwteleop.simulate(scenario, **friction, **{"dob.enabled": False})
    steady = with_dob.t >= 1.0
    r_with, r_without = rms(residual(with_dob)[steady]), rms(residual(without)[steady])
    assert r_without > 1.5
    assert r_with < 0.1
    assert r_with < r_without / 20.0
