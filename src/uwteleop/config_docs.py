"""What every configuration key means: unit, the paper's symbol, allowed range and a one-line doc.

``describe_config(cfg)`` gives one row per key of a 1-DOF :class:`~uwteleop.system.Config` or an n-DOF
``NdofConfig`` (its value, unit, symbol, allowed range, meaning); ``describe_markdown(cfg)`` is the
table ``uwteleop config SCENARIO --describe`` prints.  Units and docs come from the fields
(:meth:`ConfigBase.describe`); the paper's symbols are here, one table per configuration class, and a
test checks that every key has one ("-" where the paper has no symbol: a choice of ours).
"""

from __future__ import annotations

__all__ = ["SYMBOLS", "UNITS", "allowed_range", "describe_config", "describe_markdown"]

# key -> the paper's symbol (Kwon, Ryu, Lee, Hong; equation numbers as in MODEL.md); "-": none

# the channel is beyond the paper (MODEL.md, "Communication channel and passivity"); 1-DOF and n-DOF
_CHANNEL = {
    "channel.preset": "-", "channel.delay_fwd": "d_fwd (MODEL.md)", "channel.delay_bwd": "d_bwd (MODEL.md)",
    "channel.jitter": "-", "channel.jitter_buffer": "-", "channel.loss": "-", "channel.burst": "-",
    "channel.rate": "-", "channel.range": "-", "channel.sound_speed": "-", "channel.passivity": "-",
    "channel.b_wave": "b (wave impedance, MODEL.md)", "channel.wave_filter": "-",
    "channel.tdpa_v_floor": "-", "channel.tdpa_b_max": "alpha_max (TDPA damper, MODEL.md)",
    "channel.tdpa_drift_gain": "-", "channel.tdpa_reserve": "D, the smooth TDPA's energy loan (MODEL.md)",
    "channel.wave_drift_gain": "k_w, the wave drift compensation's gain (MODEL.md)",
    "channel.a_filter": "-", "channel.timeout": "-", "channel.resume": "-",
    "channel.resume_max": "-",
    "channel.mmt_memory": "T / (1 - lambda), the RLS forgetting (MODEL.md)",
    "channel.mmt_f_contact": "-", "channel.mmt_settle": "-", "channel.mmt_surface_rate": "-",
    "channel.mmt_f_max": "-", "channel.mmt_k_max": "-", "channel.mmt_b_max": "-",
}

_ONE_DOF = {
    "operator.m_op": "m_op in Z_op = m_op s + b_op + k_op/s (Sec. 6)",
    "operator.b_op": "b_op in Z_op", "operator.k_op": "k_op in Z_op",
    "operator.f_op_variant": "f_op*(t) (Sec. 6)", "operator.f_op_amp1": "A1 in f_op*(t)",
    "operator.f_op_amp2": "A2 in f_op*(t)", "operator.f_op_amp": "-", "operator.f_op_freq": "-",
    "master.m_m": "m_m in Z_m = m_m s + b_m", "master.b_m": "b_m in Z_m",
    "master.F_c": "- (master friction, ours)", "master.F_v": "- (ours)",
    "master.F_s": "- (ours)", "master.v_st": "-", "master.v_eps": "-",
    "master.dist_amp": "tau_f (eq. 28)", "master.dist_freq": "-", "master.reflection": "eq. (34)",
    "master.f_max": "-", "master.x0": "x_m(0)", "master.v0": "v_m(0)",
    "dob.enabled": "DOB (eqs. 28-33)", "dob.tau_c": "tau_c in Q(s) (eq. 32)",
    "dob.m_n": "m_n in Zhat_m (eq. 28)", "dob.b_n": "b_n in Zhat_m (eq. 28)", "dob.method": "-",

    "slave.m_s": "m_s in Z_s = (m_s + m_ad) s + b_s - d", "slave.b_s": "b_s in Z_s",
    "slave.m_ad_amp": "m_ad(t) = 5 (1 - cos 2 pi t) (Sec. 6)", "slave.m_ad_freq": "m_ad(t)",
    "slave.d_amp": "d(t) = 30 cos 2 pi t (Sec. 6)", "slave.d_freq": "d(t)",
    "slave.disturbance": "d in Z_s", "slave.mass_rate": "-", "slave.x0": "x_s(0)", "slave.v0": "v_s(0)",
    "slave.tau_max": "-", "slave.safe_mode": "-",
    "environment.enabled": "Z_e (eq. 2)", "environment.m_e": "M_e (eq. 2)",
    "environment.b_e": "D_e (eq. 2); 50 in Z_e", "environment.k_e": "K_e (eq. 2); 1000 in Z_e",
    "environment.x_wall": "x_e (eq. 2)", "environment.unilateral": "-",
    "environment.x_wall_move": "-", "environment.t_move": "-", "environment.move_time": "-",
    "asmc.Lambda": "Lambda (eq. 16)", "asmc.K_d": "K_d (eq. 18)", "asmc.Gamma": "Gamma (eq. 20)",
    "asmc.Omega": "Omega_1..3 (eqs. 21-23)", "asmc.lambda_f": "lambda_r (eqs. 24-25)",
    "asmc.eps": "- (boundary layer of sat(phi/eps), ours)", "asmc.alpha_hat0": "alpha_hat(0) (eq. 17)",
    "asmc.eta_hat0": "eta_hat(0) (eq. 19)", "asmc.composite": "W^T E_w in eq. (20)",
    "asmc.a_m_source": "q_m double dot in a_r (eq. 16)", "asmc.lambda_a": "-",
    "asmc.alpha_min": "- (lower bounds of alpha_hat, eq. 20; ours)",
    "asmc.alpha_max": "- (upper bounds of alpha_hat, eq. 20; ours)",
    "sim.T": "- (sample period)", "sim.substeps": "-", "sim.t_final": "-", "sim.state_limit": "-",
    "sim.t_transient": "-", "sim.noise_x": "-", "sim.noise_v": "-", "sim.noise_f": "-", "sim.seed": "-",
}

_N_DOF = {
    "arm.slave": "-", "arm.slave_dir": "-", "arm.master": "-", "arm.master_dir": "-",
    "operator.m_op": "m_op in Z_op (Sec. 6, per axis)", "operator.b_op": "b_op in Z_op",
    "operator.k_op": "k_op in Z_op", "operator.f_op_variant": "f_op*(t) (Sec. 6)",
    "operator.f_op_amp1": "A1 in f_op*(t)", "operator.f_op_amp2": "A2 in f_op*(t)",
    "master.friction_scale": "- (master friction, ours)", "master.v_eps": "-",
    "master.reflection": "eq. (34)", "master.k_pos": "-", "master.k_force": "-",
    "dob.enabled": "DOB (eqs. 28-33)", "dob.tau_c": "tau_c in Q(s) (eq. 32)", "dob.method": "-",
    "dob.m_n_scale": "nominal inertia of Zhat_m (eq. 28)",
    "slave.added_mass_scale": "added mass in H(q), C(q, q_dot) (eq. 1)",
    "slave.added_mass_var": "m_ad(t) (Sec. 6)", "slave.added_mass_freq": "m_ad(t) (Sec. 6)",
    "slave.buoyancy_scale": "buoyancy in G(q) (eq. 1)", "slave.drag_scale": "D(q, q_dot) (eq. 1)",
    "slave.friction_scale": "F(q, q_dot) (eq. 1)", "slave.payload": "-", "slave.v_eps": "-",
    "slave.friction_model": "F(q, q_dot) (eq. 1): tanh or LuGre",
    "slave.current": "ocean current in D(q, q_dot) (eq. 1)", "slave.current_var": "-",
    "slave.current_freq": "-", "slave.current_profile": "- (v_c(z), ours)", "slave.current_shear": "-",
    "slave.current_z_ref": "-", "slave.current_z_bed": "-", "slave.strips": "- (strip theory of D)",
    "slave.drag_law": "- (D per axis or cross-flow)",
    "slave.d_amp": "d(t) (Sec. 6, per axis; J^T d in eq. 1)", "slave.d_freq": "d(t) (Sec. 6)",
    "slave.disturbance": "d in Z_s (Sec. 6)",
    "environment.enabled": "eq. (2)", "environment.normal": "-", "environment.distance": "x_e (eq. 2)",
    "environment.m_e": "M_e (eq. 2)", "environment.b_e": "D_e (eq. 2)", "environment.k_e": "K_e (eq. 2)",
    "asmc.Lambda": "Lambda (eq. 16)", "asmc.K_d": "K_d (eq. 18)", "asmc.Gamma": "Gamma (eq. 20)",
    "asmc.Gamma_e": "Gamma (eq. 20), environment entries", "asmc.Omega": "Omega_1..3 (eqs. 21-23)",
    "asmc.eta_hat0": "eta_hat(0) (eq. 19)", "asmc.eps": "- (boundary layer, ours)",
    "asmc.composite": "W^T E_w in eq. (20)", "asmc.lambda_f": "lambda_r (eqs. 24-25)",
    "asmc.a_m_source": "q_m double dot in a_r (eq. 16)", "asmc.lambda_a": "-", "asmc.damping": "-",
    "asmc.sigma_warn": "-", "asmc.friction_nominal_scale": "nominal F in theta_hat(0) (eq. 20)",
    "asmc.friction_v_eps": "-", "asmc.scale_max": "- (bound of eq. 20's scale estimates, ours)",
    "master.f_max": "- (|u_m| limit, ours)", "slave.tau_max": "- (|tau_s| limit, ours)",
    "slave.actuator": "- (tau in eq. 1: tau_s, or its first-order lag tau_a; ours)",
    "slave.actuator_bandwidth": "f_a, T_a = 1 / (2 pi f_a) (actuator lag, ours)",
    "sensors.encoder_slave": "- (q_s quantum)", "sensors.encoder_master": "- (q_m quantum)",
    "sensors.encoder_linear": "- (quantum of prismatic q and the handle's position)",
    "asmc.v_limit_scale": "kappa: |kappa q_dot_r| <= scale x v_max (eq. 3's q_dot_r, ours)",
    "sensors.velocity": "- (how v_s is measured)", "sensors.velocity_cutoff": "- (v_s estimate's bandwidth)",
    "sensors.master_velocity": "- (how v_m is measured: the feed-forward of eq. 16)",
    "sensors.master_velocity_cutoff": "- (v_m estimate's bandwidth)",
    "sensors.velocity_noise": "- (noise on v)", "sensors.force_noise": "- (noise on f_s)",
    "sensors.hand_force_noise": "- (noise on f_h)", "sensors.force_cutoff": "- (force filters)",
    "sensors.contact_threshold": "- (contact gate of eq. 17's environment columns)",
    "sim.T": "- (sample period)", "sim.substeps": "-", "sim.t_final": "-", "sim.state_limit": "-",
    "sim.t_transient": "-",
    "master.mapping": "- (master -> slave task, ours)",
    "pose.length": "ell (orientation scale of the 6-D task, ours)",
    "pose.k_null": "k_0 in q_dot_0 = -k_0 (q - q_mid) (ours)", "pose.K_null": "- (null-space damping, ours)",
    "pose.master_amp": "-", "pose.master_freq": "-", "pose.q_offset": "-",
    "pose.master": "- (what drives the 6-D slave, ours)",
    "pose.gamma_scaling": "- (Gamma of eq. 20 per rigid-body parameter, ours)",
    "pose.k_rot": "- (rotation scale, ours)",
    "pose.k_torque": "- (reflected torque scale, ours)", "pose.clutch": "- (indexing schedule, ours)",
    "pose.tip": "- (contact point in the tool frame, ours)",
    "pose.handle_mass": "m_m (per axis, as the 1-DOF master)", "pose.handle_inertia": "- (m_m's rotational "
    "counterpart)", "pose.handle_damping": "b_m (per axis)", "pose.handle_friction": "F_c (per axis)",
    "pose.op_rot": "- (Z_op's rotational counterpart)",
}

# the safe adaptation law's keys of both families (blocks.slave.safe_law_field and its siblings)
_SAFE_LAW = {
    "asmc.projection": "- (projection of eq. 20's update, ours)",
    "asmc.eta_max": "- (bounds of eta_hat, eqs. 21-23; ours)",
    "asmc.robust": "- (robust modification of eqs. 20-23: dead zone, sigma-modification)",
    "asmc.dead_zone": "- (dead zone on |phi| of eq. 20's update)",
    "asmc.sigma": "sigma of the sigma-modification of eq. (20)",
    "asmc.sigma_eta": "sigma of the leakage of eqs. (21)-(23)",
    "asmc.reference_filter": "- (shaping of the reference of eq. 16, ours)", "asmc.ref_jump": "-",
    "asmc.ref_omega": "-", "asmc.ref_a_max": "-", "slave.safe_ramp": "-",
}

_ONE_DOF.update(_CHANNEL)
_N_DOF.update(_CHANNEL)
_ONE_DOF.update(_SAFE_LAW)
_N_DOF.update(_SAFE_LAW)
_N_DOF["sim.seed"] = "-"
SYMBOLS = {"Config": _ONE_DOF, "NdofConfig": _N_DOF}

# Units the fields leave empty because they differ per component (1-DOF, from eqs. 17-23 with
# Phi_r = [a_r, v_r, x_s], alpha = [m, b, k_e], phi in m/s); "1" = dimensionless.
UNITS = {
    "Config": {
        "asmc.Gamma": "kg s^2/m^2, N s^2/m^3, N/m^3",
        "asmc.Omega": "N/m, N/m^3, N s^4/m^5",
        "asmc.alpha_hat0": "kg, N s/m, N/m",
        "asmc.eta_hat0": "N, N/m, N s^2/m^2",
        "sim.substeps": "1", "sim.seed": "1",
    },
    "NdofConfig": {
        "master.friction_scale": "1", "master.k_pos": "1", "master.k_force": "1", "dob.m_n_scale": "1",
        "slave.added_mass_scale": "1", "slave.added_mass_var": "1", "slave.buoyancy_scale": "1",
        "slave.drag_scale": "1", "slave.friction_scale": "1", "slave.current_var": "1",
        "environment.normal": "1 (unit vector)", "asmc.Gamma": "per parameter group (docs/ndof.md)",
        "asmc.Gamma_e": "per parameter group (docs/ndof.md)", "asmc.Omega": "as eqs. (21)-(23)",
        "asmc.eta_hat0": "N, N/m, N s^2/m^2 (task space)", "sim.substeps": "1",
    },
}

# rules across keys, checked by the configuration (params.check_timing)
_CROSS = {"dob.tau_c": ">= 2 sim.T (when dob.enabled)", "sim.t_final": ">= sim.T"}


def allowed_range(meta: dict, default) -> str:
    """The allowed values of a field, from its metadata (``P(..., gt=, ge=, le=, choices=, ...)``)."""
    if isinstance(default, bool):
        return "true or false"
    if isinstance(default, str):
        return "one of " + ", ".join(meta["choices"]) if meta.get("choices") else "a string"
    def num(x) -> str:          # whole bounds in full (2**63 - 1 is not 9.22337e+18), others by %g
        return str(int(x)) if float(x).is_integer() and abs(x) < 1e20 else f"{x:g}"

    parts = []
    if meta.get("gt") is not None:
        parts.append(f"> {num(meta['gt'])}")
    if meta.get("ge") is not None:
        parts.append(f">= {num(meta['ge'])}")
    if meta.get("le") is not None:
        parts.append(f"<= {num(meta['le'])}")
    bound = " and ".join(parts) if parts else "any finite number"
    if meta.get("inf_ok"):
        bound += ", or inf (off)"
    if isinstance(default, tuple):
        n = meta.get("length")
        what = f"array of {n}" if n else "array, one per task axis"
        return f"{what}, each {bound}"
    if meta.get("integer") or isinstance(default, int):
        return f"whole number {bound}" if parts else "whole number"
    return bound


def describe_config(cfg) -> list[dict]:
    """One dict per key of ``cfg``: key, value, unit, symbol, allowed, meaning."""
    kind = type(cfg).__name__
    symbols, units = SYMBOLS[kind], UNITS.get(kind, {})
    rows = []
    for key in cfg.keys():
        d = cfg.describe(key)
        meta = {k: v for k, v in d.items() if k != "default"}
        value = cfg.get(key)
        unit = units.get(key) or d.get("unit") or ("-" if isinstance(d["default"], (bool, str)) else "1")
        allowed = allowed_range(meta, d["default"])
        if key in _CROSS:
            allowed += f"; {_CROSS[key]}"
        rows.append(dict(key=key, value=value, unit=unit, symbol=symbols[key], allowed=allowed,
                         meaning=d.get("doc", "")))
    return rows


def _value_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_value_text(x) for x in v) + "]"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def describe_markdown(cfg) -> str:
    """:func:`describe_config` as a Markdown table (``uwteleop config SCENARIO --describe``)."""
    from .io.report import markdown_table

    heads = ["key", "value", "unit", "paper's symbol", "allowed", "meaning"]
    rows = [[r["key"], _value_text(r["value"]), r["unit"], r["symbol"], r["allowed"], r["meaning"]]
            for r in describe_config(cfg)]
    return markdown_table(heads, rows, numeric=[False] * len(heads))
