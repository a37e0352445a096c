"""Configuration of the n-DOF teleoperator: one frozen section per block of the loop.

    [arm] [operator] [master] [dob] [channel] [slave] [environment] [asmc] [sensors] [sim]

Keys are the paper's symbols where the paper has one; units and the source of every default are in the
field's doc ("paper" = Kwon, Ryu, Lee, Hong; "ours" = a value the paper leaves open).  Per-axis values
(``operator.f_op_amp1``, ``environment.normal``, ...) are arrays with one entry per task axis; their
length is checked against the arm.  Errors name the key, the value and what is allowed
(:class:`uwteleop.errors.ConfigError`).  Built from :func:`uwteleop.config.P` and ``Section`` like the
1-DOF :class:`uwteleop.system.Config`, with the same methods.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field


from ..errors import ConfigError
from ..blocks.channel import ChannelParams, link_samples
from ..blocks.slave import check_leakage, safe_law_field
from ..config import ConfigBase, P, check_timing
from ..config.base import checked_sections
from ..config import Section as _Section
from ..config import split_key as _split_key
from .sensors import VELOCITY_METHODS

__all__ = [
    "NdofConfig",
    "IDEALISED",
    "IDEALISED_FILE",
    "EXACT_SENSORS",
    "ENCODER_16BIT",
    "ArmParams",
    "OperatorParams",
    "MasterParams",
    "DOBParams",
    "SlaveParams",
    "EnvironmentParams",
    "ASMCParams",
    "SensorParams",
    "SimParams",
    "PoseParams",
]

SLAVE_PRESETS = ("planar2", "oberon3", "alpha3", "alpha5", "oberon7")
MASTER_PRESETS = ("planar2_master", "phantom3")

ENCODER_16BIT = 2.0 * math.pi / 2**16   # rad: one count of a 16-bit absolute joint encoder

# The idealised set-up (the scenarios' defaults before issue 12 made the realistic ones the defaults):
# the controllers read the plants' exact states, the seal friction is the smooth tanh, the master's
# acceleration is the plant's, eq. (20) is the paper's (no sigma-modification).  The same keys as
# examples/ndof-idealised.toml (tests/test_ndof_defaults.py checks they agree); the reference path
# (model = "pinocchio") needs at least its sensors.
IDEALISED = {
    "slave.friction_model": "tanh",
    "sensors.encoder_slave": 0.0,
    "sensors.encoder_master": 0.0,
    "sensors.velocity": "ideal",
    "sensors.master_velocity": "ideal",
    "sensors.velocity_noise": 0.0,
    "sensors.force_noise": 0.0,
    "sensors.hand_force_noise": 0.0,
    "sensors.force_cutoff": 0.0,
    "sensors.contact_threshold": 0.0,
    "asmc.a_m_source": "exact",
    "asmc.robust": "none",
}
IDEALISED_FILE = "examples/ndof-idealised.toml"
# its sensor keys alone: the controllers read the exact states, the plants keep the defaults (LuGre)
EXACT_SENSORS = {k: v for k, v in IDEALISED.items() if k.startswith("sensors.")}


class _NSection(_Section):
    """_Section plus free-text fields (``P(..., choices=None)`` on a str: any string) and per-axis arrays
    of free length (checked against the arm by :meth:`NdofConfig.check_dof`)."""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(f.default, str) and f.metadata["choices"] is None and not isinstance(v, str):
                raise ConfigError(f"{self.SECTION}.{f.name} = {v!r}: must be a string")
            if isinstance(f.default, tuple) and f.metadata["length"] is None:
                if isinstance(v, str) or not isinstance(v, (list, tuple)) or not v:
                    raise ConfigError(
                        f"{self.SECTION}.{f.name} = {v!r}: must be an array of numbers, one per task axis"
                    )
        super().__post_init__()


@dataclass(frozen=True)
class ArmParams(_NSection):
    """Which arms: a preset of ``uwteleop/ndof/data`` or a folder with ``arm.urdf`` + ``hydro.yaml``."""

    SECTION = "arm"
    slave: str = P("oberon3", "", "slave arm preset", choices=SLAVE_PRESETS)
    slave_dir: str = P("", "", "folder of your own slave arm (arm.urdf + hydro.yaml); overrides slave")
    master: str = P("phantom3", "", "master device preset", choices=MASTER_PRESETS)
    master_dir: str = P("", "", "folder of your own master device; overrides master")


@dataclass(frozen=True)
class OperatorParams(_NSection):
    """Operator hand, one 1-DOF impedance per task axis of the master (MODEL.md, n-DOF form of Sec. 6):

        f_h = f_op*(t) - (m_op a_m + b_op v_m + k_op (x_m - x_m0))       (per axis)
        f_op*_i(t) = A1_i (1 - cos(pi t / 2)) + A2_i (sin(w2 t) + sin(pi t / 8))   (Sec. 6's profile)

    The hand holds the handle rigidly: hand and master are one body.  The paper's 200/50 N and
    Z_op = s + 50 + 2000/s are for a 2 kg 1-DOF master; a desk haptic device and a relaxed grasp take
    a few N and a few hundred N/m (ours).
    """

    SECTION = "operator"
    m_op: float = P(0.2, "kg", "hand mass per axis (ours)", ge=0.0)
    b_op: float = P(5.0, "N s/m", "hand damping per axis (ours)", ge=0.0)
    k_op: float = P(200.0, "N/m", "hand stiffness per axis (ours)", ge=0.0)
    f_op_variant: str = P(
        "literal",
        "",
        "reading of the garbled sine term of f_op* (MODEL.md)",
        choices=("literal", "pi_t_over_4", "zero"),
    )
    f_op_amp1: tuple = P((2.0, 1.0, -2.0), "N", "A1 per axis, the 1 - cos(pi t/2) term (ours)")
    f_op_amp2: tuple = P((1.0, 1.0, -0.5), "N", "A2 per axis, the two sine terms (ours)")


@dataclass(frozen=True)
class MasterParams(_NSection):
    """Master device (true plant), joint space, with the hand attached (MODEL.md):

        (H_m + J^T M_op J) a + c_m + g_m + F_m(v) = u_m + J^T (f_op* - M_op Jdot v - B_op xd - K_op dx)

    F_m = friction_scale (b v + F_c tanh(v / v_eps)), b and F_c from the device's URDF.  Force reflection
    (eq. 34) per joint: tau_m,i = Zhat_m,i v_i - (J_m^T f_r)_i with f_r = k_force f_s.  Workspace
    scaling: the slave's command is x_d = x_s0 + k_pos (x_m - x_m0) (same axes, no rotation); with a 6-D
    slave task and ``mapping = "position_hold_orientation"`` the same on the position, R_d = R_s0.
    """

    SECTION = "master"
    friction_scale: float = P(1.0, "", "true seal friction / the URDF's (ours)", ge=0.0)
    v_eps: float = P(0.01, "rad/s", "smoothing velocity of the friction's sign (ours)", gt=0.0)
    reflection: bool = P(True, "", "force reflection eq. (34); false: tau_m = 0")
    k_pos: float = P(5.0, "", "slave/master position scale (ours)", gt=0.0)
    k_force: float = P(0.02, "", "master/slave force scale of the reflected force (ours)", ge=0.0)
    f_max: float = P(float("inf"), "N m", "actuator limit per master joint on u_m, with anti-windup of the "
                     "DOB (inf: the device file's effort limit only)", gt=0.0, inf_ok=True)
    mapping: str = P("same", "", "master task -> slave task: 'same' (the same axes), "
                     "'position_hold_orientation' (a 3-axis master drives a 6-D slave's position, its "
                     "orientation held at the start; ndof/pose.py), 'position_orientation' (a 6-D "
                     "handle drives a 6-D slave's position and orientation; ndof/pose_loop.py)",
                     choices=("same", "position_hold_orientation", "position_orientation"))


@dataclass(frozen=True)
class DOBParams(_NSection):
    """One disturbance observer per master joint, eqs. (28)-(33), nominal model m_n,i s^2 + b_n,i s with
    m_n,i the diagonal of the nominal inertia at x_m0 and b_n,i the URDF damping (MODEL.md); the design is
    :func:`uwteleop.blocks.master.dob_discrete`, the per-sample step
    :func:`uwteleop.blocks.master.master_control`."""

    SECTION = "dob"
    enabled: bool = P(True, "", "use the DOB (false: u_m = tau_m)")
    tau_c: float = P(0.01, "s", "Q-filter time constant (ours: the paper gives none)", gt=0.0)
    method: str = P("tustin", "", "discretisation (blocks.master.dob_discrete)", choices=("tustin", "zoh"))
    m_n_scale: float = P(1.0, "", "nominal inertia = m_n_scale * diag H_m(q_m0) (ours)", gt=0.0)


@dataclass(frozen=True)
class SlaveParams(_NSection):
    """True slave vs the files' (nominal) values: the uncertainties rho of eq. (8) (ours, MODEL.md).

    added mass s_A(t) = added_mass_scale + added_mass_var (1 - cos 2 pi f t) / 2   (the paper's m_ad(t),
    generalised); current v_c(z, t) = current (1 + current_var sin 2 pi current_freq t) at the height
    z = current_z_ref, world frame, its horizontal part times the profile f(z) (``current_profile``:
    uniform; linear 1 + current_shear (z - z_ref); power ((z - z_bed) / (z_ref - z_bed))^(1/7) above the
    seabed at current_z_bed), evaluated at each drag strip's height; its time derivative drives the
    Froude-Krylov and added-mass forces (``ndof/hydro.py``).  ``strips`` and ``drag_law`` override the
    arm's hydro.yaml for the truth plant (the controller's model keeps one point per link).

    Disturbance (the paper's 1-DOF d(t) of Sec. 6, per task axis, on the tool; off by default):
    d(t) = d_amp cos 2 pi d_freq t, acting as the task force J^T f_d with f_d = d (``disturbance =
    "force"``) or f_d = d xd (``"damping"``: the print's other reading, (b_s - d) v_s; MODEL.md).
    ``d_amp`` has one entry per task axis, or one for all.

    Actuators (off by default: ideal torque sources): with ``actuator = "first_order"`` each joint's
    torque tau_a follows the held, saturated command tau_s with the time constant T_a = 1 / (2 pi f_a),
    d tau_a/dt = (tau_s - tau_a) / T_a (a hydraulic servo-valve joint, an electric joint's current loop
    and gearbox), f_a = ``actuator_bandwidth`` or, at 0, the arm file's per-joint values.
    """

    SECTION = "slave"
    added_mass_scale: float = P(1.0, "", "true added mass / the file's, at t = 0 (ours)", ge=0.0)
    added_mass_var: float = P(0.5, "", "peak extra added-mass fraction, 1 Hz like m_ad(t) (ours)", ge=0.0)
    added_mass_freq: float = P(1.0, "Hz", "frequency of the added-mass variation (paper's m_ad)", ge=0.0)
    buoyancy_scale: float = P(1.0, "", "true buoyancy / the file's (ours)", ge=0.0)
    drag_scale: float = P(1.5, "", "true drag / the file's (ours)", ge=0.0)
    friction_scale: float = P(1.2, "", "true seal friction / the URDF's (ours)", ge=0.0)
    payload: float = P(0.0, "kg", "unmodelled point mass at the tool (ours)", ge=0.0)
    v_eps: float = P(0.05, "rad/s", "smoothing velocity of the seal friction's sign, tanh model (ours)",
                     gt=0.0)
    friction_model: str = P(
        "lugre", "", "seal friction of the truth plant: lugre (stiction, breakaway; Canudas de Wit et al. "
        "1995; parameters in the arm's hydro.yaml; the default) or tanh (smooth, no stiction: the "
        "idealised set-up, examples/ndof-idealised.toml)",
        choices=("tanh", "lugre"),
    )
    current: tuple = P((0.0, 0.0, 0.0), "m/s", "ocean current, world x y z (ours)", length=3)
    current_var: float = P(0.0, "", "relative amplitude of the current's variation (ours)", ge=0.0)
    current_freq: float = P(0.5, "Hz", "frequency of the current's variation (ours)", ge=0.0)
    tau_max: float = P(float("inf"), "N m", "actuator limit per joint on tau_s, no adaptation while "
                       "saturated (inf: the arm file's effort limit only)", gt=0.0, inf_ok=True)
    safe_ramp: float = P(0.05, "s", "a deployed site's ramp from its last command into its safe one, and "
                         "of the master's force back in after a reset (uwteleop.deploy; 0: a step)", ge=0.0)
    current_profile: str = P(
        "uniform",
        "",
        "current's variation with depth (ndof/hydro.py)",
        choices=("uniform", "linear", "power"),
    )
    current_shear: float = P(0.0, "1/m", "linear profile: relative change of the current per m of height")
    current_z_ref: float = P(0.0, "m", "world height where the current is `current` (ours)")
    current_z_bed: float = P(-20.0, "m", "power profile: world height of the seabed, below z_ref (ours)")
    strips: int = P(0, "", "drag strips per cylinder link of the truth plant; 0: hydro.yaml's", ge=0,
                    integer=True)
    drag_law: str = P(
        "file",
        "",
        "quadratic drag across the cylinders: per axis, cross-flow, or hydro.yaml's",
        choices=("file", "per_axis", "cross_flow"),
    )
    d_amp: tuple = P((0.0,), "N or N s/m", "disturbance amplitude per task axis, or one for all "
                     "(paper's 1-DOF d: 30 N; ours: off)")
    d_freq: float = P(1.0, "Hz", "disturbance frequency (paper's 1-DOF d: 1 Hz)", ge=0.0)
    disturbance: str = P("force", "", "reading of d in Z_s (MODEL.md)", choices=("force", "damping"))
    actuator: str = P("torque", "", "joint actuators of the truth plant: 'torque' (ideal torque sources, "
                      "tau = tau_s) or 'first_order' (tau_a lags the saturated command: d tau_a/dt = "
                      "(tau_s - tau_a) / T_a; ndof/plant.py)", choices=("torque", "first_order"))
    actuator_bandwidth: float = P(0.0, "Hz", "corner frequency f_a of the first-order actuators, T_a = "
                                  "1 / (2 pi f_a), every joint; 0: the arm's hydro.yaml "
                                  "actuator_bandwidth (per joint, with its source)", ge=0.0)

    def __post_init__(self):
        super().__post_init__()
        if self.current_profile == "power" and not self.current_z_bed < self.current_z_ref:
            raise ConfigError(
                f"slave.current_z_bed = {self.current_z_bed!r}: must be below slave.current_z_ref = "
                f"{self.current_z_ref!r} (the seabed of the power profile)"
            )


@dataclass(frozen=True)
class EnvironmentParams(_NSection):
    """Environment, eq. (2) in task space, unilateral: a flat surface with unit normal n (task axes),
    through the point x_s0 + distance n (x_s0: the slave's initial tool position).  With
    delta = n . (x_s - p):

        f_s = n (m_e delta_dd + max(0, b_e delta_d + k_e delta))   while delta > 0, else 0

    i.e. M_e = m_e n n^T, D_e = b_e n n^T, K_e = k_e n n^T (a frictionless surface: rank one, so only
    positive semi-definite, not the paper's PD).  Z_e = 50 + 1000/s (paper, Sec. 6).
    """

    SECTION = "environment"
    enabled: bool = P(False, "", "is there a surface (false: free motion)")
    normal: tuple = P((0.0, 0.0, -1.0), "", "surface normal, pointing into the object, task axes")
    distance: float = P(0.0, "m", "surface position along the normal from x_s0 (ours)")
    m_e: float = P(0.0, "kg", "environment mass (paper: Z_e has none)", ge=0.0)
    b_e: float = P(50.0, "N s/m", "environment damping (paper)", ge=0.0)
    k_e: float = P(1000.0, "N/m", "environment stiffness (paper)", ge=0.0)


@dataclass(frozen=True)
class ASMCParams(_NSection):
    """Task-space adaptive sliding mode slave controller, eqs. (16)-(25) with eq. (3)'s Pi = [J^-1; I]
    and the signs of MODEL.md (see :mod:`uwteleop.ndof.controller`).

    Gamma: adaptation gains of the parameter groups [rigid body (10 per link), added-mass scale per link,
    buoyancy scale per link, drag scales (linear, quadratic) per link, seal friction (b, F_c) per joint];
    Gamma_e: of the environment's [m_e, b_e, k_e, k_e * distance].
    """

    SECTION = "asmc"
    Lambda: float = P(20.0, "1/s", "sliding-surface slope (ours; paper 70 for its 1-DOF)", gt=0.0)
    K_d: float = P(300.0, "N s/m", "sliding-variable gain, task space (ours)", ge=0.0)
    Gamma: tuple = P((0.05, 0.5, 0.5, 0.5, 0.5), "", "adaptation gains per group (ours)", ge=0.0, length=5)
    Gamma_e: tuple = P(
        (0.0, 20.0, 2000.0, 200.0), "", "environment adaptation gains (paper's 20, 2000)", ge=0.0, length=4
    )
    Omega: tuple = P((20.0, 0.0, 0.0), "", "switching-gain learning rates (ours)", ge=0.0, length=3)
    eta_hat0: tuple = P((0.0, 0.0, 0.0), "", "initial switching gains (ours)", ge=0.0, length=3)
    eps: float = P(0.02, "m/s", "boundary layer of sat(phi/eps) and dead zone of eta (ours)", gt=0.0)
    composite: bool = P(True, "", "use the prediction-error term W^T E_w of eq. (20) (paper)")
    lambda_f: float = P(100.0, "rad/s", "filter bandwidth of W and tau_f, eqs. (24)-(25) (paper)", gt=0.0)
    a_m_source: str = P(
        "filtered", "", "master acceleration in the reference: a filtered derivative of v_m (the default: "
        "a real master measures no acceleration) or the plant's exact one (ours)",
        choices=("exact", "filtered"),
    )
    lambda_a: float = P(200.0, "rad/s", "bandwidth of the filtered derivative of v_m (ours)", gt=0.0)
    damping: float = P(
        0.01, "m", "damped least squares at singularities, J^T (J J^T + d^2 I)^-1 (ours)", gt=0.0
    )
    sigma_warn: float = P(
        0.02, "m", "warn when the smallest singular value of J_s falls below (ours)", gt=0.0
    )
    projection: str = P(
        "physical", "", "what eq. (20)'s estimates are projected onto: 'physical' (each link's "
        "pseudo-inertia positive definite, Wensing et al. 2018; scales in [0, scale_max]), 'positive' "
        "(scales and environment >= 0 only), 'none' (no projection, as the 1-DOF)",
        choices=("physical", "positive", "none"))
    scale_max: float = P(3.0, "", "upper bound of the added-mass, buoyancy, drag and friction estimates, "
                         "a multiple of their nominal values ('physical' projection; ours)", gt=0.0)
    robust: str = P(
        "sigma", "", "robust modification of eq. (20)'s update against drift under measurement noise: "
        "'none' (the paper's law), 'dead_zone' (no update of theta_hat while |phi| < dead_zone: Slotine & "
        "Li 1991, Sec. 8.7; Ioannou & Sun 1996, Ch. 8), 'sigma' (leakage -sigma Gamma (theta_hat - "
        "theta_0) toward the nominal theta_0 of the arm's parameters, not the environment's: Ioannou & "
        "Kokotovic 1983; Ioannou & Sun 1996, Ch. 8), 'dead_zone+sigma' (both).  Default 'sigma' (ours: with "
        "the realistic sensors 'none' drifts, oberon3-free 0.77 mm rms over 60 s; the idealised set keeps "
        "'none'; docs/ndof.md)",
        choices=("none", "dead_zone", "sigma", "dead_zone+sigma"))
    dead_zone: float = P(
        0.04, "m/s", "the dead zone of robust = 'dead_zone': theta_hat is not updated while the task-space "
        "|phi| (eq. 16; rad/s mixed in for a 6-D task) is below it; must lie above the noise on phi, which "
        "depends on the arm and its sensors (ours: oberon3 on the realistic sensors, |phi| 13-42 mm/s "
        "between its 10th and 90th percentiles)", gt=0.0)
    sigma: float = P(
        3.0, "1/s", "the leakage rate of robust = 'sigma': d theta_hat/dt gets -sigma Gamma (theta_hat - "
        "theta_0); below 1 / (sim.T max(Gamma)) so that the sampled leakage decays monotonically (ours)",
        gt=0.0)
    eta_max: tuple = safe_law_field("eta_max")
    sigma_eta: float = safe_law_field("sigma_eta")
    reference_filter: str = safe_law_field("reference_filter")
    ref_jump: float = safe_law_field("ref_jump")
    ref_omega: float = safe_law_field("ref_omega")
    ref_a_max: float = safe_law_field("ref_a_max")
    v_limit_scale: float = P(
        1.0, "", "the reference-rate governor (ours; step.limit_rates): the reference joint rates of eq. (3) "
        "are scaled, direction kept, so that none exceeds this fraction of its joint's URDF velocity limit "
        "(the arm file's <limit velocity>); the adaptation holds while it binds; 0: off (the paper's law)",
        ge=0.0)
    friction_nominal_scale: float = P(
        1.0, "", "nominal seal friction (b, F_c) / the arm file's, i.e. the datasheet value (ours)", ge=0.0
    )
    friction_v_eps: float = P(
        0.05, "rad/s", "smoothing velocity of the nominal model's tanh friction (ours)", gt=0.0
    )


@dataclass(frozen=True)
class SensorParams(_NSection):
    """What the controllers read (:mod:`uwteleop.ndof.sensors`): encoder quantisation, joint velocities
    by difference of the encoders and a filter, noisy and filtered force sensors (the tool's F/T sensor,
    the handle's).  The defaults are a real arm's (ours: 16-bit absolute encoders differenced at 1 kHz
    and filtered at 50 Hz, 0.1 N / 0.02 N of noise on the F/T / handle sensors, 100 Hz filters, a 0.5 N
    contact threshold, five noise standard deviations).  All 0 / 'ideal' (:data:`IDEALISED`,
    ``examples/ndof-idealised.toml``): the controllers read the plants' exact states (bit for bit)."""

    SECTION = "sensors"
    encoder_slave: float = P(ENCODER_16BIT, "rad", "slave joint encoder resolution, 2 pi / 2^16 (0: exact)",
                             ge=0.0)
    encoder_master: float = P(ENCODER_16BIT, "rad", "master joint encoder resolution, 2 pi / 2^16 (0: exact)",
                              ge=0.0)
    encoder_linear: float = P(1e-5, "m", "encoder resolution of prismatic joints and of the 6-D handle's "
                              "position axes on a site whose encoders are on (encoder_slave / encoder_master "
                              "> 0; 0 there: every coordinate exact): a linear scale's 10 um (a 6-D haptic "
                              "handle resolves 1-10 um; ours) (0: exact)", ge=0.0)
    velocity: str = P("encoder", "", "the slave's joint velocities: 'encoder' (difference of the "
                      "quantised positions, low-passed at velocity_cutoff), 'tracking' (a tracking loop on "
                      "the quantised positions, natural frequency velocity_cutoff, damping 1/sqrt 2: inside "
                      "the K_d loop its phase can destabilise a light wrist, alpha5-handle-contact; "
                      "docs/ndof.md) or 'ideal' (exact)", choices=VELOCITY_METHODS)
    velocity_cutoff: float = P(50.0, "Hz", "the slave's velocity estimate: the encoder filter's cut-off or "
                               "the tracking loop's natural frequency", gt=0.0)
    master_velocity: str = P("tracking", "", "the master's joint (or handle) velocities, as 'velocity': the "
                             "default tracking loop keeps the encoder's step out of the velocity feed-"
                             "forward the slave receives (ours: alpha3-contact's ~80 Hz force shake; "
                             "docs/ndof.md)", choices=VELOCITY_METHODS)
    master_velocity_cutoff: float = P(30.0, "Hz", "the master's velocity estimate: the encoder filter's "
                                      "cut-off or the tracking loop's natural frequency (ours: a hand's "
                                      "motion lies below 10 Hz)", gt=0.0)
    velocity_noise: float = P(0.0, "rad/s", "white noise on the joint velocities (std, both sites)", ge=0.0)
    force_noise: float = P(0.1, "N", "white noise on the tool's force sensor, per axis (std)", ge=0.0)
    hand_force_noise: float = P(0.02, "N", "white noise on the handle's force sensor, per axis (std)", ge=0.0)
    force_cutoff: float = P(100.0, "Hz", "cut-off of both force sensors' first-order filters (0: none)",
                            ge=0.0)
    contact_threshold: float = P(0.5, "N", "|f_s| above which the ASMC counts contact (its environment "
                                 "columns on; 0: any force)", ge=0.0)

    def is_ideal(self) -> bool:
        """Do the controllers read the exact states?"""
        return (self.encoder_slave == 0.0 and self.encoder_master == 0.0 and self.velocity == "ideal"
                and self.master_velocity == "ideal"
                and self.velocity_noise == 0.0 and self.force_noise == 0.0 and self.hand_force_noise == 0.0
                and self.force_cutoff == 0.0)


@dataclass(frozen=True)
class SimParams(_NSection):
    """Sampled-data engine: both controllers every T with zero-order hold, plants by RK4 substeps."""

    SECTION = "sim"
    T: float = P(0.001, "s", "control period (ours)", gt=0.0)
    substeps: int = P(1, "", "RK4 steps per period (ours)", ge=1, integer=True)
    t_final: float = P(10.0, "s", "run length (ours: 2.5 periods of the 4 s main term)", gt=0.0)
    state_limit: float = P(1.0e5, "rad, rad/s, N, N m", "beyond this a signal counts as diverged", gt=0.0)
    t_transient: float = P(1.0, "s", "start-up transient left out of the 'steady' metrics (ours)", ge=0.0)
    seed: int = P(0, "", "seed of the channel's losses and jitter", ge=0, integer=True)


@dataclass(frozen=True)
class PoseParams(_NSection):
    """The 6-D task (position + orientation, :mod:`uwteleop.ndof.pose`, :mod:`uwteleop.ndof.pose_loop`):
    the null-space behaviour of a redundant slave, the master that drives it (``master``: a prescribed
    handle motion x_m0 + amp (1 - cos 2 pi f t) / 2, the 3-DOF master arm ``arm.master``, or the 6-D
    handle whose axes are the paper's 1-DOF master each), the mapping's rotational scale, the clutch and
    the contact point of the tool."""

    SECTION = "pose"
    length: float = P(0.05, "m", "length scale of the orientation in the task: coordinates ell e_o [m], "
                      "ell omega [m/s], so K_d acts as K_d ell^2 on the orientation (ours)", gt=0.0)
    k_null: float = P(1.0, "1/s", "joint-centering gain of the null-space motion q_dot_0 = -k_null (q - "
                      "q_mid), redundant arms only (0: none; ours)", ge=0.0)
    K_null: float = P(20.0, "1/s", "null-space damping rate: -K_null H N s in the redundant arm's torque, "
                      "no task acceleration (ours; T K_null < 2)", ge=0.0)
    master: str = P("arm", "", "what drives the 6-D slave: 'motion' (the handle motion of master_amp, "
                    "master_freq; slave side only), 'arm' (the 3-DOF master arm.master, bilateral), "
                    "'handle6' (a 6-D handle, 3 translational + 3 rotational axes, bilateral)",
                    choices=("motion", "arm", "handle6"))
    master_amp: tuple = P((0.02, 0.02, -0.02), "m", "master handle motion amplitude per axis (ours)",
                          length=3)
    master_freq: float = P(0.25, "Hz", "master handle motion frequency (ours)", gt=0.0)
    q_offset: tuple = P((0.0,), "rad", "the slave's start q0 + q_offset, per joint (one 0: none), so "
                        "that the run starts with a pose error (the command starts at q0's pose)")
    gamma_scaling: str = P("length", "", "the rigid-body adaptation gains of each link: 'length' "
                           "(asmc.Gamma[0] on the mass, times L^2 on the first moments, L^4 on the "
                           "inertias, L the link's nominal radius of gyration about its frame; ours), 'none' "
                           "(asmc.Gamma[0] on all, as the 3-axis arms)", choices=("length", "none"))
    k_rot: float = P(1.0, "", "slave/master rotation scale of 'position_orientation' (ours)", gt=0.0)
    k_torque: float = P(0.1, "", "master/slave scale of the reflected torque, 6-D handle (ours)", ge=0.0)
    clutch: tuple = P((0.0, 0.0), "s", "clutch (indexing) schedule: pairs [t_release, t_engage, ...], "
                      "non-decreasing; released in [t_release, t_engage) (a foot pedal; (0, 0): never)")
    tip: tuple = P((0.0, 0.0, 0.0), "m", "the tool's contact point in the tool frame (0: the tool point; "
                   "off it, the contact's force gives a torque on the tool; ours)", length=3)
    handle_mass: float = P(0.2, "kg", "6-D handle: mass per translational axis (ours: a desktop 6-DOF "
                           "haptic device)", gt=0.0)
    handle_inertia: float = P(1.0e-3, "kg m^2", "6-D handle: inertia per rotational axis (ours)", gt=0.0)
    handle_damping: tuple = P((0.2, 2.0e-3), "N s/m, N m s/rad", "6-D handle: damping, translational "
                              "and rotational axes (ours)", ge=0.0, length=2)
    handle_friction: tuple = P((0.05, 1.0e-3), "N, N m", "6-D handle: Coulomb friction (tanh, "
                               "master.v_eps), translational and rotational axes (ours)", ge=0.0, length=2)
    op_rot: tuple = P((2.0e-4, 0.05, 2.0), "kg m^2, N m s/rad, N m/rad", "the operator's wrist on a "
                      "rotational handle axis: inertia, damping, stiffness (ours)", ge=0.0, length=3)

    def __post_init__(self):
        super().__post_init__()
        c = self.clutch
        if isinstance(c, (list, tuple)) and len(c) % 2 != 0:
            raise ConfigError(f"pose.clutch = {list(c)!r}: must be pairs [t_release, t_engage, ...] (an even "
                              f"number of times), got {len(c)}")
        for i in range(1, len(c)):
            if not c[i] >= c[i - 1]:
                raise ConfigError(f"pose.clutch = {list(c)!r}: the times must be non-decreasing "
                                  f"(entry {i}: {c[i]!r} < {c[i - 1]!r})")
        if len(c) and not c[0] >= 0.0:
            raise ConfigError(f"pose.clutch = {list(c)!r}: the times must be >= 0 s")


_SECTIONS = {
    "arm": ArmParams,
    "operator": OperatorParams,
    "master": MasterParams,
    "dob": DOBParams,
    "channel": ChannelParams,
    "slave": SlaveParams,
    "environment": EnvironmentParams,
    "asmc": ASMCParams,
    "sensors": SensorParams,
    "sim": SimParams,
    "pose": PoseParams,
}

# per-task-axis arrays: their length must equal the arm's DOF (BROADCAST: or 1, one value for all)
PER_AXIS = ("operator.f_op_amp1", "operator.f_op_amp2", "environment.normal", "slave.d_amp")
BROADCAST = ("slave.d_amp",)


def split_key(key: str) -> tuple[str, str]:
    """``"asmc.K_d"`` or ``"asmc__K_d"`` -> ``("asmc", "K_d")``; unknown section/key -> ConfigError."""
    return _split_key(key, _SECTIONS)


@checked_sections
@dataclass(frozen=True)
class NdofConfig(ConfigBase):
    """The whole n-DOF set-up (see the module docstring); dict/TOML/overrides from ConfigBase."""

    SECTIONS = _SECTIONS

    arm: ArmParams = field(default_factory=ArmParams)
    operator: OperatorParams = field(default_factory=OperatorParams)
    master: MasterParams = field(default_factory=MasterParams)
    dob: DOBParams = field(default_factory=DOBParams)
    channel: ChannelParams = field(default_factory=ChannelParams)
    slave: SlaveParams = field(default_factory=SlaveParams)
    environment: EnvironmentParams = field(default_factory=EnvironmentParams)
    asmc: ASMCParams = field(default_factory=ASMCParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    sim: SimParams = field(default_factory=SimParams)
    pose: PoseParams = field(default_factory=PoseParams)

    def __post_init__(self):
        check_timing(self.sim, self.dob, max_samples=1.0e7)
        link_samples(self.channel, self.sim.T)
        if self.channel.passivity == "mmt":
            raise ConfigError("channel.passivity = 'mmt': model-mediated teleoperation is built for the "
                              "1-DOF system (its simulator, batch, real-time controllers and sites), not "
                              "yet per task axis of an n-DOF arm; use none, wave or tdpa here")
        for key in ("tdpa_reserve", "wave_drift_gain"):
            if getattr(self.channel, key) != 0.0:
                raise ConfigError(f"channel.{key} = {getattr(self.channel, key)!r}: built and tested for "
                                  "the 1-DOF system only, not yet per task axis of an n-DOF arm; use 0 (off) "
                                  "here")
        nyquist = 0.5 / self.sim.T
        for key in ("velocity_cutoff", "master_velocity_cutoff", "force_cutoff"):
            fc = getattr(self.sensors, key)
            if fc >= nyquist:
                raise ConfigError(f"sensors.{key} = {fc!r}: must be below the Nyquist frequency "
                                  f"1 / (2 sim.T) = {nyquist:.6g} Hz")
        check_leakage(self.asmc, self.sim.T, self.asmc.Gamma)   # the arm's estimates leak, not Gamma_e
        nrm = math.sqrt(sum(c * c for c in self.environment.normal))
        if self.environment.enabled and not nrm > 0.0:
            raise ConfigError(
                f"environment.normal = {list(self.environment.normal)!r}: must be a non-zero vector"
            )

    def check_dof(self, n_slave: int, n_master: int) -> None:
        """Per-axis arrays must have one entry per task axis; master and slave must have the same task."""
        if n_slave != n_master:
            raise ConfigError(
                f"arm: the slave has {n_slave} task axes and the master {n_master}; "
                "they must be equal (e.g. planar2 with planar2_master)"
            )
        for key in PER_AXIS:
            v = self.get(key)
            if len(v) != n_slave and not (key in BROADCAST and len(v) == 1):
                one = " (or 1, for all)" if key in BROADCAST else ""
                raise ConfigError(
                    f"{key} = {list(v)!r}: must have {n_slave} entries{one}, one per task axis of "
                    f"the {n_slave}-DOF arm"
                )

