"""The n-DOF sensors (``ndof/sensors.py``): quantisation, encoder velocity and its filter, noise with the
variance a first-order filter leaves (closed forms); the ideal sensor is the identity bit for bit; a
closed loop on realistic sensors still tracks; the reference path refuses what it does not model."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from uwteleop.errors import ConfigError
from uwteleop.ndof import FAMILY
from uwteleop.ndof.config import EXACT_SENSORS, IDEALISED_FILE
from uwteleop.ndof.engine import simulate_config
from uwteleop.ndof.sensors import (is_ideal, joint_resolutions, pack_sensor, read_sensors, seed_sensors,
                                   sensor_state0)

T = 1e-3
ROOT = Path(__file__).resolve().parents[1]


def test_ideal_sensor_is_the_identity():
    ks = pack_sensor(0.0, "ideal", 50.0, 0.0, 0.0, 0.0, T)
    assert is_ideal(ks)
    rng = np.random.default_rng(1)
    q, v, f = rng.standard_normal((3, 4))
    z = sensor_state0(q, v, f, ks)
    qm, vm, fm = read_sensors(q, v, f, z, ks)
    for a, b in ((qm, q), (vm, v), (fm, f)):
        np.testing.assert_array_equal(a, b)


def test_quantisation_and_encoder_velocity_closed_forms():
    res = 2 * math.pi / 2**16
    fc = 50.0
    ks = pack_sensor(res, "encoder", fc, 0.0, 0.0, 0.0, T)
    a = math.exp(-2 * math.pi * fc * T)
    w = 0.3                                             # rad/s, a constant joint rate from rest at q0
    q0 = np.array([0.1234567, -1.0])
    z = sensor_state0(q0, np.zeros(2), np.zeros(2), ks)
    out = []
    for k in range(1, 400):
        q = q0 + w * k * T
        qm, vm, _ = read_sensors(q, np.zeros(2), np.zeros(2), z, ks)
        # a multiple of the resolution, within half a count of the truth
        np.testing.assert_allclose(qm / res, np.round(qm / res), atol=1e-6)
        assert np.all(np.abs(qm - q) <= 0.5 * res * (1 + 1e-9))
        out.append(vm)
    v = np.array(out)
    # the filtered difference of a ramp: w (1 - a^k) to within the quantisation's (res / T) a-weighted
    k = np.arange(1, 400)
    expect = w * (1.0 - a ** k)
    err = np.abs(v[:, 0] - expect)
    assert err.max() <= res / T + 1e-9                  # never worse than one count per period
    assert abs(v[-200:, 0].mean() - w) < 0.02 * w       # and unbiased on average


def test_each_joint_reads_at_its_own_step_linear_axes_in_metres():
    """A 6-D handle's coordinates [x, y, z, roll, pitch, yaw]: the position axes quantised at the linear
    step (10 um), the angles at the rotary one; the encoder velocity of a linear axis moving at 1 cm/s
    has counts of 1e-5 m / T = 1 cm/s, not the rotary step read as metres (9.6 cm/s)."""
    rot, lin = 2 * math.pi / 2**16, 1e-5
    res = joint_resolutions(np.arange(6) < 3, rot, lin)
    assert res.tolist() == [lin] * 3 + [rot] * 3
    assert joint_resolutions(np.arange(6) < 3, 0.0, lin).tolist() == [0.0] * 6   # encoders off: exact
    ks = pack_sensor(rot, "encoder", 50.0, 0.0, 0.0, 0.0, T)
    p0 = np.array([0.1, -0.02, 0.05, 0.3, -0.1, 0.2])
    z = sensor_state0(p0, np.zeros(6), np.zeros(6), ks, res)
    rate = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
    raw = []
    for k in range(1, 200):
        p = p0 + rate * k * T
        qm, _, _ = read_sensors(p, np.zeros(6), np.zeros(6), z, ks)
        np.testing.assert_allclose(qm / res, np.round(qm / res), atol=1e-6)
        assert np.all(np.abs(qm - p) <= 0.5 * res * (1 + 1e-9))
        raw.append(qm[0])
    steps = np.abs(np.diff(raw))
    assert steps.max() <= lin * (1 + 1e-6)          # one linear count per period at most
    with pytest.raises(ValueError, match="one step per joint"):
        sensor_state0(p0, np.zeros(6), np.zeros(6), ks, res[:3])


def test_force_noise_has_the_filtered_variance():
    sigma, fc = 0.1, 100.0
    a = math.exp(-2 * math.pi * fc * T)
    for cutoff, var, pole in ((0.0, sigma**2, 0.0), (fc, sigma**2 * (1 - a) / (1 + a), a)):
        ks = pack_sensor(0.0, "ideal", 50.0, 0.0, cutoff, sigma, T)
        seed_sensors(7)
        z = sensor_state0(np.zeros(1), np.zeros(1), np.zeros(1), ks)
        f = np.array([[read_sensors(np.zeros(1), np.zeros(1), np.array([2.0]), z, ks)[2][0]]
                      for _ in range(40000)])[1000:, 0]
        # the mean of an AR(1) sequence: variance var / N (1 + a) / (1 - a); five standard deviations
        assert abs(f.mean() - 2.0) < 5 * math.sqrt(var / f.size * (1 + pole) / (1 - pole))
        assert abs(f.var() / var - 1.0) < 0.06


REAL = {"sensors.encoder_slave": 2 * math.pi / 2**16, "sensors.encoder_master": 2 * math.pi / 2**16,
        "sensors.velocity": "encoder", "sensors.velocity_cutoff": 50.0, "sensors.force_noise": 0.1,
        "sensors.hand_force_noise": 0.02, "sensors.force_cutoff": 100.0, "sensors.contact_threshold": 0.5,
        "asmc.a_m_source": "filtered"}


def test_the_loop_tracks_on_realistic_sensors():
    """alpha3-contact on 16-bit encoders, velocities by difference at 50 Hz, 0.1 N F/T noise (the
    defaults, REAL): tracking within 2x of the exact states (measured 0.168 vs 0.167 mm RMS, tanh
    friction), reproducible from sim.seed, and the log keeps the true signals (the tool really is where
    the arm's kinematics put it)."""
    ideal = simulate_config(FAMILY.resolve("alpha3-contact", overrides={
        **EXACT_SENSORS, "asmc.a_m_source": "exact", "slave.friction_model": "tanh", "sim.t_final": 4.0}))
    cfg = FAMILY.resolve("alpha3-contact", overrides={**REAL, "slave.friction_model": "tanh",
                                                      "sim.t_final": 4.0})
    real = simulate_config(cfg)
    again = simulate_config(cfg)
    np.testing.assert_array_equal(real["tau_s_0"], again["tau_s_0"])
    assert real.metrics["rms_pos_error"] < 2.0 * ideal.metrics["rms_pos_error"]
    assert real.metrics["rms_force_error"] < 5.0 * ideal.metrics["rms_force_error"] + 0.05
    assert not np.array_equal(real["tau_s_0"], ideal["tau_s_0"])


def test_reference_path_and_bad_sensor_settings_are_refused():
    cfg = FAMILY.resolve("planar2-free", overrides={"sim.t_final": 0.01})
    assert not cfg.sensors.is_ideal()                          # the defaults are the realistic sensors
    for kw in ({"model": "pinocchio"}, {"loop": "python"}):
        with pytest.raises(ConfigError) as exc:
            simulate_config(cfg, **kw)
        msg = str(exc.value)
        assert msg.startswith("sensors: the realistic sensor models (the defaults) run in the compiled loop "
                              "only") and "--config examples/ndof-idealised.toml" in msg and "\n" not in msg
    # what the message says works: the idealised file on the same scenario runs the reference path
    cfg = FAMILY.resolve("planar2-free", str(ROOT / IDEALISED_FILE), {"sim.t_final": 0.01})
    assert cfg.sensors.is_ideal()
    assert simulate_config(cfg, model="pinocchio").t.size == 11
    with pytest.raises(ConfigError, match=r"sensors\.velocity_cutoff = 600.0: must be below the Nyquist"):
        FAMILY.resolve("planar2-free", overrides={"sensors.velocity_cutoff": 600.0})
    with pytest.raises(ConfigError, match=r"sensors\.encoder_slave"):
        FAMILY.resolve("planar2-free", overrides={"sensors.encoder_slave": -1.0})
