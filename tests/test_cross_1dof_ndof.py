"""Cross-test (issue 8): a one-joint prismatic arm run through ``uwteleop.ndof`` reproduces
``uwteleop.simulate`` of the paper's 1-DOF system (Sec. 6) to 1e-9.

The arms are ``tests/data/prismatic1_slave`` and ``tests/data/prismatic1_master``: carriages of 2 kg
sliding along the horizontal x axis (gravity and buoyancy do no work on them), the master with the
paper's b_m = 0.2 N s/m.  Block by block, the map from the 1-DOF Config to the NdofConfig:

- operator: m_op, b_op, k_op, f_op* (A1 = 200, A2 = 50, literal) per axis; x_m0 = 0;
- master: m_m = link mass, b_m = URDF damping (friction_scale 1); the hand's mass rides on the handle;
  DOB m_n = diag H_m(q0) = 2 kg, b_n = URDF damping, tau_c = 0.005 s, tustin; k_pos = k_force = 1;
- slave: m_s = link mass; m_ad(t) = 5 (1 - cos 2 pi t) = s_A(t) M_A with the file's M_A = 5 kg and
  s_A(t) = 0 + 2 (1 - cos 2 pi t) / 2; d(t) = 30 cos 2 pi t by ``slave.d_amp`` (the n-DOF option added
  for this); no drag, no seal friction;
- environment: normal +x through x_s0 = 0, b_e = 50, k_e = 1000, unilateral;
- ASMC: Lambda, K_d, Omega, eps, lambda_f, composite, a_m exact as the paper's; the regressors are
  [a_r, v_r, x_s] (1-DOF) and rigid mass a_r + added-mass scale M_A a_r + the environment's x_s column
  (n-DOF);
- engine: both sample at T = 1 ms with zero-order hold and integrate by classical RK4 in
  ``sim.substeps`` steps per period (the 1-DOF's only integrator; ``settings["integrator"] == "rk4"``
  on both), with the same substeps.

Four differences of the two controllers' regressors are structural; the settings below make each of
them vanish, and each is measured when it does not (the report of issue 8's cross-test):

1. the damping estimate: the 1-DOF's column is v_r (eq. 17's Phi_r), the n-DOF's viscous-friction column
   is v; and the n-DOF knows the files' values as its nominal model.  So the slave has b_s = 0 here
   (no seal friction in the file; 1-DOF ``slave.b_s = 0``, ``alpha_hat0[1] = 0``, ``Gamma[1] = 0``).
2. the nominal mass: the n-DOF's nominal model holds the file's added mass (scale 1), so the 1-DOF's
   m_hat(0) is m_s + 5 = 7 kg; the n-DOF adapts the rigid mass (Gamma 2) and not the added-mass scale.
3. the stiffness column: always on in the 1-DOF, only while in contact in the n-DOF.  Free motion runs
   with Gamma[2] = 0; in contact the object is never left (asserted), so both see x_s at every sample.
4. projection: the n-DOF projects k_hat onto >= 0, the 1-DOF m_hat onto >= 1 kg and b_hat, k_hat onto
   >= 0 (their 'physical' sets differ); ``asmc.projection = "none"`` on both here (k_hat starts at 0 and
   dips below it).  The other parts of the safe law (the eta_hat bounds, the 1-DOF's reference filter)
   do not bind: eta_hat stays far below its bounds and the run starts with the slave on the master.

Tolerance: 1e-9 absolute on every signal.  The signals are 1e-3 .. 1.4e3 in size; absolute 1e-9 is
stricter than relative 1e-9 for all of them above 1 (f_s, tau_s, k_hat), and the smallest (e, ~4e-3 m)
agree to ~1e-15; so no signal needs a relative tolerance.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from uwteleop.engine.single import simulate_config as simulate_1dof
from uwteleop.errors import ConfigError
from uwteleop.ndof.config import IDEALISED, NdofConfig
from uwteleop.ndof.engine import Setup
from uwteleop.ndof.engine import simulate_config as simulate_ndof
from uwteleop.ndof.plant import pack_plant_params, slave_accel
from uwteleop.ndof.rbd import pack_chain
from uwteleop.scenarios import get_scenario

DATA = Path(__file__).parent / "data"
TOL = 1e-9
M_A_FILE = 5.0  # kg, the added mass in prismatic1_slave/hydro.yaml

# (1-DOF signal, n-DOF signal): logged at the same sample
SAME_SAMPLE = [("x_m", "x_m_0"), ("v_m", "v_m_0"), ("x_s", "x_s_0"), ("v_s", "v_s_0"), ("f_h", "f_h_0"),
               ("f_s", "f_s_0"), ("tau_m", "tau_m_0"), ("u_m", "u_m_0"), ("d_hat", "d_hat_0"),
               ("tau_s", "tau_s_0"), ("e", "e_0"), ("phi", "phi_0")]
# estimates: the 1-DOF logs them before the sample's update, the n-DOF after it (one sample later)
ESTIMATES = [("eta_hat_0", "eta_hat_0"), ("eta_hat_1", "eta_hat_1"), ("eta_hat_2", "eta_hat_2"),
             ("alpha_hat_2", "k_e_hat")]


def configs(scenario: str, t_final: float, substeps: int = 1, disturbance: str = "force"):
    """The 1-DOF Config and the NdofConfig of the same system (module docstring)."""
    contact = scenario == "contact"
    g_k = 2000.0 if contact else 0.0
    c1 = get_scenario(scenario).config().with_overrides({
        "slave.b_s": 0.0, "slave.disturbance": disturbance,
        "asmc.Gamma": (2.0, 0.0, g_k), "asmc.alpha_hat0": (7.0, 0.0, 0.0), "asmc.projection": "none",
        "sim.t_final": t_final, "sim.substeps": substeps,
    })
    op, sl, env, a = c1.operator, c1.slave, c1.environment, c1.asmc
    # the 1-DOF simulator reads exact states and has no stiction: the n-DOF's idealised set-up
    cn = NdofConfig().with_overrides({
        **IDEALISED,
        "arm.slave_dir": str(DATA / "prismatic1_slave"), "arm.master_dir": str(DATA / "prismatic1_master"),
        "operator.m_op": op.m_op, "operator.b_op": op.b_op, "operator.k_op": op.k_op,
        "operator.f_op_variant": op.f_op_variant,
        "operator.f_op_amp1": (op.f_op_amp1,), "operator.f_op_amp2": (op.f_op_amp2,),
        "master.k_pos": 1.0, "master.k_force": 1.0, "master.friction_scale": 1.0,
        "master.reflection": c1.master.reflection,
        "dob.tau_c": c1.dob.tau_c, "dob.method": c1.dob.method,
        "slave.added_mass_scale": 0.0, "slave.added_mass_var": 2.0 * sl.m_ad_amp / M_A_FILE,
        "slave.added_mass_freq": sl.m_ad_freq,
        "slave.d_amp": (sl.d_amp,), "slave.d_freq": sl.d_freq, "slave.disturbance": sl.disturbance,
        "environment.enabled": env.enabled, "environment.normal": (1.0,),
        "environment.distance": env.x_wall, "environment.m_e": env.m_e, "environment.b_e": env.b_e,
        "environment.k_e": env.k_e,
        "asmc.Lambda": a.Lambda, "asmc.K_d": a.K_d, "asmc.Gamma": (a.Gamma[0], 0.0, 0.0, 0.0, 0.0),
        "asmc.Gamma_e": (0.0, 0.0, a.Gamma[2], 0.0), "asmc.Omega": a.Omega, "asmc.eta_hat0": a.eta_hat0,
        "asmc.eps": a.eps, "asmc.composite": a.composite, "asmc.lambda_f": a.lambda_f,
        "asmc.a_m_source": a.a_m_source, "asmc.projection": "none",
        "sim.T": c1.sim.T, "sim.substeps": substeps, "sim.t_final": t_final,
    })
    return c1, cn


def deviations(t1, tn) -> dict:
    """max |1-DOF - n-DOF| per signal."""
    out = {a: float(np.max(np.abs(t1[a] - tn[b]))) for a, b in SAME_SAMPLE}
    for a, b in ESTIMATES:
        out[a] = float(np.max(np.abs(t1[a][1:] - tn[b][:-1])))
    return out


@pytest.mark.parametrize(
    "scenario, model, t_final, substeps",
    [("free", "compiled", 10.0, 1), ("contact", "compiled", 10.0, 1), ("contact", "compiled", 2.0, 4),
     ("free", "pinocchio", 1.0, 1), ("contact", "pinocchio", 1.0, 1)],
)
def test_prismatic_arm_matches_1dof(scenario, model, t_final, substeps):
    """The whole run, every comparable signal, to 1e-9 (the paper's m_ad(t) and d(t) on)."""
    c1, cn = configs(scenario, t_final, substeps)
    t1 = simulate_1dof(c1)
    tn = simulate_ndof(cn, model=model)
    assert t1.settings["integrator"] == tn.settings["integrator"] == "rk4"
    assert t1.settings["substeps"] == tn.settings["substeps"] == substeps
    assert t1.t.shape == tn.t.shape and np.array_equal(t1.t, tn.t)
    assert np.ptp(t1["m_ad"]) > 9.9 and np.ptp(t1["d"]) > 59.9       # both time-varying terms act
    if scenario == "contact":
        # precondition of difference 3: the object is pressed at every sample after t = 0
        assert np.all(t1["f_s"][1:] > 0.0) and t1["alpha_hat_2"].max() > 1000.0
    dev = deviations(t1, tn)
    assert all(v < TOL for v in dev.values()), dev


def test_damping_reading_of_d_matches():
    """The print's other reading of d, (b_s - d(t)) v_s, through the n-DOF's ``disturbance = damping``."""
    c1, cn = configs("contact", 2.0, disturbance="damping")
    dev = deviations(simulate_1dof(c1), simulate_ndof(cn))
    assert all(v < TOL for v in dev.values()), dev


def test_filtered_acceleration_identity():
    """The z-domain identity behind the n-DOF's W (ndof.controller.ASMC): the 1-DOF's filtered
    acceleration lambda_f (v_k - v_f,k), v_f the ZOH filter before its update, equals the n-DOF's filter
    (after its update) of c (v_k - v_k-1) / T with c = lambda_f T / (1 - af), af = exp(-lambda_f T)."""
    rng = np.random.default_rng(3)
    lam, T = 100.0, 1e-3
    af = math.exp(-lam * T)
    c = lam * T / (1.0 - af)
    v = np.cumsum(rng.standard_normal(500))
    vf, w, v_prev = v[0], 0.0, v[0]
    for vk in v:
        one_dof = lam * (vk - vf)                         # blocks.slave.slave_control, eq. (24)
        w = af * w + (1.0 - af) * c * (vk - v_prev) / T  # ndof.controller.ASMC.step
        assert abs(one_dof - w) <= 1e-12 * max(1.0, abs(one_dof))
        vf = af * vf + (1.0 - af) * vk
        v_prev = vk
    # the brief's c = lambda_f T af / (1 - af) is off by af (5 % here)
    assert abs(lam * T * af / (1.0 - af) / c - af) < 1e-15


@pytest.mark.slow
def test_disturbance_closed_form_both_plant_paths():
    """The n-DOF slave's d(t) (eq. 1 plus Sec. 6's d): on the one-joint arm at rest, a_s =
    (tau + d(t)) / (m_s + m_ad(t)), on the compiled plant and on the Pinocchio reference alike."""
    for reading in ("force", "damping"):
        _, cn = configs("free", 1.0, disturbance=reading)
        S = Setup(cn, "pinocchio")
        sc, pp = pack_chain(S.slave), pack_plant_params(S)
        for t, v in ((0.1, 0.0), (0.37, 0.2), (0.8, -0.3)):
            q, vv, tau = np.zeros(1), np.array([v]), np.array([3.0])
            d = 30.0 * math.cos(2.0 * math.pi * t)
            f_d = d * v if reading == "damping" else d
            expect = (3.0 + f_d) / (2.0 + 5.0 * (1.0 - math.cos(2.0 * math.pi * t)))
            a_ref = S.slave_accel(t, q, vv, tau)[0][0]
            a_jit = slave_accel(sc, pp, t, q, vv, tau)[0][0]
            assert abs(a_ref - expect) < 1e-12 and abs(a_jit - expect) < 1e-12


def test_disturbance_keys_are_validated():
    """Bad d keys: one ConfigError naming the key, the value and what is allowed."""
    with pytest.raises(ConfigError, match="slave.disturbance"):
        NdofConfig().with_overrides({"slave.disturbance": "wind"})
    with pytest.raises(ConfigError, match="slave.d_freq"):
        NdofConfig().with_overrides({"slave.d_freq": -1.0})
    cfg = NdofConfig().with_overrides({"slave.d_amp": (1.0, 2.0)})
    with pytest.raises(ConfigError, match=r"slave.d_amp = \[1.0, 2.0\]: must have 3 entries \(or 1"):
        cfg.check_dof(3, 3)
    NdofConfig().with_overrides({"slave.d_amp": (5.0,)}).check_dof(3, 3)  # one for all axes
