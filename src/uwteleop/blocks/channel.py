"""Channel block: the link between the master site and the slave site, and its passivity layer
(MODEL.md, "Communication channel and passivity"; beyond the paper, which assumes a perfect wire).

Ports, per control period k:

    forward  (master site -> slave site):  x_m, v_m, a_m  ->  x_m_rx, v_m_rx, a_m_rx  (the slave's reference)
    backward (slave site -> master site):  f_s            ->  f_s_rx                  (the force reflected)

Power convention: positive into the channel; master port P_m = f_s_rx v_m, slave port P_s = -f_s v_m_rx.
The energy the channel two-port has absorbed since t = 0,

    E_channel(t_k) = T sum_{j <= k} (f_s_rx[j] v_m[j] - f_s[j] v_m_rx[j])                   (MODEL.md)

is >= 0 for a passive channel.  A raw delay is not passive.

The link (time-only, drawn once per run by :func:`schedule`): a packet sent at sample k with one-way
delay d arrives at k + round(d / T) + a jitter of whole samples, drawn per packet from an exponential
distribution of mean ``jitter`` (truncated at 10 x its mean), and a receiver with a ``jitter_buffer``
takes it no earlier than that buffer after its nominal arrival (a fixed play-out delay that late
packets can still make); packets are lost independently
(``burst = 1``) or in Gilbert-Elliott bursts of mean length ``burst``; a sender with a ``rate`` sends
every round(1 / (rate T)) samples.  The receiver keeps the newest packet that has arrived (hold last
sample); one that arrives after a newer one is dropped.  Every site sends at the start of its sample,
right after sensing, so a zero delay is today's perfect wire, bit for bit.

Passivity layers (``passivity``):

- ``"none"``: the raw link.
- ``"wave"`` (Niemeyer & Slotine 1991, 2004), impedance b:
      master:  F_m = b v_m - sqrt(2b) w_m,   u_m = sqrt(2b) v_m - w_m
      slave:   xd_s = (sqrt(2b) u_s - f_s) / b,   w_s = u_s - sqrt(2/b) f_s
  with F_m the reflected force f_s_rx and xd_s the slave's reference velocity v_m_rx (x_m_rx its
  integral).  Each received wave passes a first-order low-pass (``wave_filter`` [rad/s], |H| <= 1, so
  passivity holds; 0 = off).  A packet's wave is used for the samples its sender's interval covers (the
  mean of the waves over it: passive by Cauchy-Schwarz), a lost or late one is replaced by zero, never
  held (Berestesky, Chopra, Spong 2004).  The master's wave is computed from the backward wave it has
  received before its own sample, so the backward path carries at least one sample of delay.
- ``"tdpa"`` (Ryu, Kwon, Hannaford 2004; Artigas, Ryu, Preusche 2010), time-domain passivity for the
  delayed position-force link: each port counts its input and output energy, E_in += T max(P, 0),
  E_out += T max(-P, 0), and sends its cumulative E_in with its packets (so a lost packet only makes the
  other side conservative).  With the other side's E_in as received,
      left to right:  E_in_m(t - d_fwd) - E_out_s(t) >= 0,  kept by the slave-side controller on the
                      received velocity (v_m_rx reduced; the position reference follows it, x_m_rx =
                      the received x_m - the drift that the reduction accumulates),
      right to left:  E_in_s(t - d_bwd) - E_out_m(t) >= 0,  kept by the master-side controller, a
                      damper on the reflected force (f_s_rx + alpha v_m),
  each in the exact-budget form: when a sample would overdraw, that port's output is set so the
  sample's output energy equals the remaining budget.  The master's added damping is capped at
  ``tdpa_b_max`` and its velocity floored at ``tdpa_v_floor`` (a device can render only so much).

Opt-in, 0 = off (every result of before, bit for bit; MODEL.md, both ours):

- ``wave_drift_gain`` k_w (wave drift compensation, :func:`wave_drift_correct`): the slave corrects its
  received wave toward the received master position, u_s' = u_s + k_w (x_m_rx - x_ref) sqrt(b/2), and
  holds a missing wave instead of zeroing it, both within the energy the master's forward wave carried
  (T/2 sum u_m^2, sent cumulative in the energy field): T/2 sum u_s'^2 <= it at every sample, so
  E_channel >= E_in_m - E_out_s >= 0 (the port identities f v = (u^2 - w^2)/2, Niemeyer & Slotine 2004).
- ``tdpa_reserve`` D (TDPA without force steps, :func:`master_pc`): the master's budget B may be
  overdrawn down to -D and the reflected force is faded by what is left, f' = f clip((B + D)/D, 0, 1),
  in either direction of motion; the exact-budget guard then holds B + D >= 0: E_channel >= -D.

Vectors: ``kc`` parameters (``KC_*``), ``zc`` state (``ZC_*``), the send histories ``ring_f`` (R_f,
N_FWD) and ``ring_b`` (R_b, N_BWD) sized at run time, and the schedule (:func:`schedule`): the send
sample of the newest packet each side holds at sample k (-1: none yet).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import jit
from ..config.fields import P, Section
from ..errors import ConfigError
from ._layout import fill_layout

__all__ = ["ChannelParams", "PRESETS", "pack_channel", "channel_state0", "schedule", "link_samples",
           "link_delays", "ring_sizes", "has_schedule", "is_perfect_wire", "rx_index", "master_port",
           "master_pc", "master_send", "slave_send", "wave_drift_correct",
           "slave_port", "account", "mmt_estimate", "mmt_render", "KC_NAMES", "ZC_NAMES", "N_FWD", "N_BWD",
           "MODES"]

MODES = ("none", "wave", "tdpa", "mmt")

# The links users have.  Tether: copper/fibre Ethernet through the vehicle's multiplexer and two network
# stacks, a few ms each way, rare losses.  Acoustic: sound at ~1500 m/s (0.67 s one way per km), packets
# of ~0.5 s at a few kbit/s, half duplex: a few packets per second, 10 % loss in bursts (MODEL.md).
PRESETS = {
    "ideal": dict(delay_fwd=0.0, delay_bwd=0.0, jitter=0.0, jitter_buffer=0.0, loss=0.0, burst=1.0,
                  rate=0.0),
    "tether": dict(delay_fwd=0.005, delay_bwd=0.005, jitter=0.001, jitter_buffer=0.003, loss=0.001,
                   burst=1.0, rate=0.0),
    "acoustic": dict(jitter=0.05, jitter_buffer=0.15, loss=0.1, burst=3.0, rate=4.0),   # + range / c
}


@dataclass(frozen=True)
class ChannelParams(Section):
    """The link between the sites and its passivity layer (MODEL.md, "Communication channel").

    ``preset`` sets the link keys in one key: ``"ideal"`` (the paper's perfect wire), ``"tether"``,
    ``"acoustic"`` (delays range / sound_speed); keys set beside it win over the preset's values, and a
    link key set without it makes the preset ``"custom"``.
    """

    SECTION = "channel"
    preset: str = P("ideal", "", "link preset: ideal | tether | acoustic | custom (ours)",
                    choices=("ideal", "tether", "acoustic", "custom"))
    delay_fwd: float = P(0.0, "s", "one-way delay master -> slave", ge=0.0, le=60.0)
    delay_bwd: float = P(0.0, "s", "one-way delay slave -> master", ge=0.0, le=60.0)
    jitter: float = P(0.0, "s", "mean extra delay per packet (exponential, cut at 10x)", ge=0.0, le=10.0)
    jitter_buffer: float = P(0.0, "s", "play-out delay added at each receiver against jitter", ge=0.0,
                             le=60.0)
    loss: float = P(0.0, "", "probability that a packet is lost", ge=0.0)
    burst: float = P(1.0, "", "mean length of a loss burst (1: independent losses)", ge=1.0)
    rate: float = P(0.0, "1/s", "packets per second each way (0: every sample)", ge=0.0)
    range: float = P(1000.0, "m", "acoustic range (preset 'acoustic': delay = range / sound_speed)",
                     gt=0.0, le=1.0e5)
    sound_speed: float = P(1500.0, "m/s", "speed of sound in sea water", gt=0.0)
    passivity: str = P("none", "", "passivity layer: none | wave | tdpa | mmt (model-mediated)",
                       choices=MODES)
    b_wave: float = P(200.0, "N s/m", "wave impedance b (passivity = wave)", gt=0.0)
    wave_filter: float = P(200.0, "rad/s", "low-pass on each received wave, 0 = off (MODEL.md)", ge=0.0)
    tdpa_v_floor: float = P(1.0e-3, "m/s", "velocity floor of the master's TDPA damper", gt=0.0)
    tdpa_b_max: float = P(2.0e4, "N s/m", "largest damping the master's TDPA may add", gt=0.0)
    tdpa_drift_gain: float = P(0.0, "1/s", "rate at which the slave's TDPA feeds its drift back", ge=0.0)
    tdpa_reserve: float = P(0.0, "J", "smooth TDPA: the energy the master's passivity controller may lend "
                            "the hand, the reflected force faded as the loan is drawn (0: the exact-budget "
                            "switch; E_channel >= -tdpa_reserve; MODEL.md, ours)", ge=0.0, le=1.0e3,
                            why="a loan of more than a kilojoule is no passivity layer")
    wave_drift_gain: float = P(0.0, "1/s", "wave drift compensation: the rate at which the slave's received "
                               "wave is corrected toward the received master position, within the energy "
                               "the master's forward wave has carried (0: off; MODEL.md, ours)", ge=0.0,
                               le=1.0e3, why="a correction faster than a millisecond is a position jump")
    timeout: float = P(0.1, "s", "a deployed site's watchdog: no valid message for this long -> fault",
                       gt=0.0, le=3600.0)
    resume: str = P("latched", "", "a deployed site after a lost link: latched (until reset) | auto (resumes "
                    "by itself after a clean handshake, within resume_max of the fault)",
                    choices=("latched", "auto"))
    resume_max: float = P(1.0, "s", "resume = auto: the longest a lost link may last and still resume by "
                          "itself (longer ones latch)", gt=0.0, le=3600.0)
    a_filter: float = P(200.0, "rad/s", "bandwidth of the slave's derivative of the wave channel's v_m_rx "
                        "(wave only: under TDPA the slave takes the received a_m as sent)", gt=0.0)
    mmt_memory: float = P(1.0, "s", "mmt: the time constant of the slave's estimator's forgetting, "
                          "T / (1 - lambda) (ours)", gt=0.0, le=3600.0)
    mmt_f_contact: float = P(1.0, "N", "mmt: the contact force above which the slave's samples estimate the "
                             "object (ours)", gt=0.0)
    mmt_settle: float = P(0.05, "s", "mmt: the contact time the slave's estimator needs before it sends "
                          "a model (a first guess from a few samples can be far off; ours)", ge=0.0, le=60.0)
    mmt_surface_rate: float = P(0.05, "m/s", "mmt: the fastest the master's model surface moves toward a "
                                "new estimate (ours)", gt=0.0)
    mmt_f_max: float = P(200.0, "N", "mmt: the slave's contact-force limit; its reference stops at the "
                         "estimated surface + f_max / k_hat (ours)", gt=0.0)
    mmt_k_max: float = P(3000.0, "N/m", "mmt: the stiffest model the master renders (ours; what desktop "
                         "haptic devices render; the local loop's sampled limit: "
                         "uwteleop.linear.mmt_stiffness_limit)", gt=0.0)
    mmt_b_max: float = P(500.0, "N s/m", "mmt: the largest model damping the master renders (ours)",
                         ge=0.0)

    LINK_KEYS = ("delay_fwd", "delay_bwd", "jitter", "jitter_buffer", "loss", "burst", "rate")

    def __post_init__(self):
        super().__post_init__()
        if not self.loss < 1.0:
            raise ConfigError(f"channel.loss = {self.loss!r}: must be in [0, 1)")
        if self.burst > 1.0 and self.loss > 0.0 and self.loss / (1.0 - self.loss) / self.burst > 1.0:
            raise ConfigError(
                f"channel.burst = {self.burst!r}: with channel.loss = {self.loss!r} bursts must be at "
                f"least loss / (1 - loss) = {self.loss / (1.0 - self.loss):.4g} long on average")

    @classmethod
    def expand(cls, keys: dict, current: dict | None = None) -> dict:
        """The keys of a ``[channel]`` table with its preset's values filled in where not given.
        On a configuration whose preset is "acoustic" (``current``), a new ``range`` or
        ``sound_speed`` moves both delays with it (range / sound_speed) unless the delays are given
        too: ``contact-acoustic --set channel.range=100`` is the link at 100 m (it kept 0.67 s), and a
        study over ``channel.range`` sweeps the delay."""
        keys = dict(keys)
        preset = keys.get("preset")
        if preset is None:
            if any(k in keys for k in cls.LINK_KEYS):
                keys["preset"] = "custom"
            if current is not None and current.get("preset") == "acoustic" and \
                    ("range" in keys or "sound_speed" in keys):
                rng = keys.get("range", current.get("range"))
                c = keys.get("sound_speed", current.get("sound_speed"))
                if isinstance(rng, (int, float)) and isinstance(c, (int, float)) and c > 0:
                    keys.setdefault("delay_fwd", rng / c)
                    keys.setdefault("delay_bwd", rng / c)
            return keys
        if preset in PRESETS:
            values = dict(PRESETS[preset])
            if preset == "acoustic":
                rng = keys.get("range", cls.__dataclass_fields__["range"].default)
                c = keys.get("sound_speed", cls.__dataclass_fields__["sound_speed"].default)
                if isinstance(rng, (int, float)) and isinstance(c, (int, float)) and c > 0:
                    values.update(delay_fwd=rng / c, delay_bwd=rng / c)
            for k, v in values.items():
                keys.setdefault(k, v)
        return keys


# -- compiled vectors ------------------------------------------------------------------------------
# payloads: forward [x_m, v_m, a_m, u_m (wave), E_in_m (TDPA, cumulative)], backward [f_s, w_s, E_in_s]
N_FWD, N_BWD = 5, 3
F_X, F_V, F_A, F_U, F_E = 0, 1, 2, 3, 4
B_F, B_W, B_E = 0, 1, 2
B_MB, B_MK, B_MX = 0, 1, 2      # mmt: the backward packet carries the model (b_hat, k_hat, x_hat) instead

# kc: MODE 0 none, 1 wave, 2 tdpa; T; B the wave impedance; WA the received waves' filter pole
# exp(-wave_filter T); AA the pole of the slave's derivative of v_m_rx and LA its bandwidth;
# NH the samples a packet covers (1 / (rate T), 1 at every sample); V_FLOOR, B_MAX the TDPA's limits
# NF, NB the delays in whole samples (the receivers' packet when the link has no schedule table); KD the
# slave TDPA's drift feedback gain
# WIRE 1: the perfect wire (is_perfect_wire), whose ports are the identity: the engine skips them
# MMT_LAM the slave estimator's forgetting factor per sample, MMT_FC its contact threshold [N],
# MMT_RATE the master's surface rate [m/s], MMT_FMAX the slave's force limit [N], MMT_KMAX, MMT_BMAX
# the model's bounds, MMT_NMIN the contact samples before a model is sent (passivity = "mmt",
# :func:`mmt_estimate`, :func:`mmt_render`)
# RESERVE the master TDPA's energy loan [J] (0: the exact-budget switch, :func:`master_pc`); KW the wave
# drift compensation's gain [1/s] (0: off, :func:`wave_drift_correct`) and KEEP the samples of held wave
# whose energy its correction leaves in the budget (NH + the jitter's cut: a late packet's wait)
KC_NAMES = ("MODE", "T", "B", "WA", "AA", "LA", "NH", "V_FLOOR", "B_MAX", "NF", "NB", "KD", "WIRE",
            "MMT_LAM", "MMT_FC", "MMT_RATE", "MMT_FMAX", "MMT_KMAX", "MMT_BMAX", "MMT_NMIN", "RESERVE", "KW",
            "KEEP")
(KC_MODE, KC_T, KC_B, KC_WA, KC_AA, KC_LA, KC_NH, KC_V_FLOOR, KC_B_MAX, KC_NF, KC_NB, KC_KD,
 KC_WIRE, KC_MMT_LAM, KC_MMT_FC, KC_MMT_RATE, KC_MMT_FMAX, KC_MMT_KMAX, KC_MMT_BMAX, KC_MMT_NMIN,
 KC_RESERVE, KC_KW, KC_KEEP) = range(23)
N_KC = 23

# zc: the payloads each side holds and the send index they came from; the wave receivers' hold
# counters, filter states and the slave's reference integrator; the senders' wave sums over the
# current interval; the ports' energies; the slave's filtered v_m_rx; the drift; E_channel; the energy
# the passivity layer dissipated
ZC_NAMES = ("RX_F_J", "X_RX", "V_RX", "A_RX", "U_RX", "E_IN_M_RX", "RX_B_J", "F_RX", "W_RX", "E_IN_S_RX",
            "U_HOLD", "W_HOLD", "U_FILT", "W_FILT", "X_REF", "U_SUM", "U_N", "W_SUM", "W_N",
            "E_IN_M", "E_OUT_M", "E_IN_S", "E_OUT_S", "V_RXF", "DRIFT", "E_CHANNEL", "E_PC",
            "W_M", "PC_M", "PC_S",
            "TH0", "TH1", "TH2", "P00", "P01", "P02", "P11", "P12", "P22", "XC", "K_HAT", "B_HAT", "X_HAT",
            "K_A", "B_A", "X_A", "K_R", "B_R", "X_R", "E_MODEL", "SEEN", "N_CONTACT", "S2", "W")
(ZC_RX_F_J, ZC_X_RX, ZC_V_RX, ZC_A_RX, ZC_U_RX, ZC_E_IN_M_RX, ZC_RX_B_J, ZC_F_RX, ZC_W_RX, ZC_E_IN_S_RX,
 ZC_U_HOLD, ZC_W_HOLD, ZC_U_FILT, ZC_W_FILT, ZC_X_REF, ZC_U_SUM, ZC_U_N, ZC_W_SUM, ZC_W_N,
 ZC_E_IN_M, ZC_E_OUT_M, ZC_E_IN_S, ZC_E_OUT_S, ZC_V_RXF, ZC_DRIFT, ZC_E_CHANNEL, ZC_E_PC,
 ZC_W_M, ZC_PC_M, ZC_PC_S,
 ZC_TH0, ZC_TH1, ZC_TH2, ZC_P00, ZC_P01, ZC_P02, ZC_P11, ZC_P12, ZC_P22, ZC_XC, ZC_K_HAT, ZC_B_HAT,
 ZC_X_HAT, ZC_K_A, ZC_B_A, ZC_X_A, ZC_K_R, ZC_B_R, ZC_X_R, ZC_E_MODEL, ZC_SEEN, ZC_N_CONTACT,
 ZC_S2, ZC_W) = range(54)
N_ZC = 54
# (mmt: the slave's estimator theta = TH0..2 of f = k (x - x_c) + b v + c and its covariance P (upper
# triangle), x_c the first contact's position, the estimate K_HAT, B_HAT, X_HAT it sends (K_HAT 0: no
# object seen yet); the master's applied model K_A, B_A, X_A, the received one K_R, B_R, X_R, and
# E_MODEL the sum of what the model's updates changed its spring's energy 1/2 K_A p^2 by: never > 0;
# SEEN 1.0 once the slave has felt the object, N_CONTACT its samples in contact so far, S2 the
# estimator's forgotten sum of squared residuals [N^2] and W its forgotten count: their ratio is the
# residual's variance)


MAX_HOLD_SAMPLES = float(2**31 - 1)
# mmt: the estimator's initial covariance for (k [N/m], b [N s/m], c [N]) (far above any object's
# information: a stiffness of 1000 N/m is fixed to 1 % by ~1 mm of pressing), and the cap of its trace
# that keeps the forgetting from winding it up while the contact is not excited (ours, MODEL.md)
MMT_P0 = (1.0e10, 1.0e6, 1.0e4)
# the model's predicted force, in units of the contact threshold, above which a slave that feels none
# moves the estimated surface to itself (at 1x, noise and the damping of a retreat moved it falsely)
MMT_MOVED = 3.0
# the largest relative standard error of k_hat (sqrt(P00) times the residual's RMS) at which it is sent
MMT_K_REL = 0.1
MMT_P_TRACE_MAX = 1.0e10 + 1.0e6 + 1.0e4


def link_samples(ch: ChannelParams, T: float) -> dict:
    """The link in whole samples: delays, the jitter's cut, the packet interval (checked against T)."""
    if ch.rate > 0.0 and ch.rate > 1.0 / T * (1.0 + 1e-9):
        raise ConfigError(f"channel.rate = {ch.rate!r}: must be <= 1 / sim.T = {1.0 / T:.6g} packets/s "
                          "(or 0: every sample)")
    if ch.rate > 0.0 and 1.0 / (ch.rate * T) > MAX_HOLD_SAMPLES:
        # the packet interval in samples is a machine integer of the compiled step
        raise ConfigError(f"channel.rate = {ch.rate!r}: must be 0 (every sample) or between "
                          f"{1.0 / (MAX_HOLD_SAMPLES * T):.3g} and 1 / sim.T = {1.0 / T:.6g} packets/s "
                          f"(at most {MAX_HOLD_SAMPLES:.3g} samples between packets)")
    n_hold = 1 if ch.rate == 0.0 else max(1, int(round(1.0 / (ch.rate * T))))
    n_buf = int(round(ch.jitter_buffer / T))
    n_bwd = int(round(ch.delay_bwd / T)) + n_buf
    if ch.passivity == "wave":
        n_bwd = max(n_bwd, 1)            # the master's wave needs the slave's of an earlier sample
    # n_fwd, n_bwd: the play-out delays (a packet sent at j is taken no earlier than j + n)
    return dict(n_fwd=int(round(ch.delay_fwd / T)) + n_buf, n_bwd=n_bwd, n_buf=n_buf,
                n_jit=int(math.ceil(10.0 * ch.jitter / T)) if ch.jitter > 0.0 else 0, n_hold=n_hold)


def link_delays(ch: ChannelParams, T: float) -> dict:
    """The one-way delays [s] that a linear analysis of this link must use (``uwteleop analyze``), as
    :func:`link_samples` makes them in the simulator: the configured delay, plus the receivers' jitter
    buffer (a fixed play-out delay), plus the mean age of a held packet when the link sends at a
    ``rate``: a value sent every n_hold samples and held is, averaged over the sample's phase, the moving
    average (1 / n_hold) sum_{i < n_hold} z^-i, whose phase is exactly a delay of (n_hold - 1) T / 2 and
    whose gain is <= 1 (so the delay alone is the conservative reading).  Not in them: packets later than
    the buffer (``late``: the fraction of packets whose jitter, exponential of mean ``jitter`` clipped at
    10x and rounded to samples, exceeds the buffer's n_buf samples: exp(-(n_buf + 1/2) T / jitter); each
    leaves the previous packet held a while longer) and losses (``loss``).

    Returns dict(d_fwd, d_bwd [s], delay_fwd, delay_bwd, buffer, hold [s] the parts, late, loss)."""
    ls = link_samples(ch, T)
    hold = 0.5 * (ls["n_hold"] - 1) * T
    late = 0.0
    if ls["n_jit"] > ls["n_buf"]:     # schedule(): late iff rint(jitter / T) > n_buf (clipped at n_jit)
        late = math.exp(-(ls["n_buf"] + 0.5) * T / ch.jitter)
    return dict(d_fwd=ch.delay_fwd + ch.jitter_buffer + hold, d_bwd=ch.delay_bwd + ch.jitter_buffer + hold,
                delay_fwd=ch.delay_fwd, delay_bwd=ch.delay_bwd, buffer=ch.jitter_buffer, hold=hold,
                late=late, loss=ch.loss)


def pack_channel(ch: ChannelParams, T: float) -> np.ndarray:
    """``kc`` of the channel at period T."""
    ls = link_samples(ch, T)
    return fill_layout(KC_NAMES, dict(
        MODE=float(MODES.index(ch.passivity)), T=T, B=ch.b_wave,
        WA=math.exp(-ch.wave_filter * T) if ch.wave_filter > 0.0 else 0.0,
        AA=math.exp(-ch.a_filter * T), LA=ch.a_filter, NH=float(ls["n_hold"]), V_FLOOR=ch.tdpa_v_floor,
        B_MAX=ch.tdpa_b_max, NF=float(ls["n_fwd"]), NB=float(ls["n_bwd"]), KD=ch.tdpa_drift_gain,
        WIRE=float(is_perfect_wire(ch)), MMT_LAM=math.exp(-T / ch.mmt_memory), MMT_FC=ch.mmt_f_contact,
        MMT_RATE=ch.mmt_surface_rate, MMT_FMAX=ch.mmt_f_max, MMT_KMAX=ch.mmt_k_max, MMT_BMAX=ch.mmt_b_max,
        MMT_NMIN=float(round(ch.mmt_settle / T)), RESERVE=ch.tdpa_reserve, KW=ch.wave_drift_gain,
        KEEP=float(ls["n_hold"] + ls["n_jit"])))


def channel_state0(x_m0: float, v_m0: float) -> np.ndarray:
    """``zc`` at t = 0: nothing received yet (the slave's reference at the master's initial state)."""
    zc = np.zeros(N_ZC)
    zc[ZC_RX_F_J] = -1.0
    zc[ZC_RX_B_J] = -1.0
    zc[ZC_X_RX], zc[ZC_V_RX], zc[ZC_X_REF], zc[ZC_V_RXF] = x_m0, v_m0, x_m0, v_m0
    zc[ZC_P00], zc[ZC_P11], zc[ZC_P22] = MMT_P0          # a weak prior: the first contact decides
    return zc


def ring_sizes(ch: ChannelParams, T: float) -> tuple[int, int]:
    """Rows of the send histories: the oldest packet a receiver can still take is that many samples old."""
    ls = link_samples(ch, T)
    return ls["n_fwd"] + ls["n_jit"] + 1, ls["n_bwd"] + ls["n_jit"] + 1


# --------------------------------------------------------------------------------------------------
# The link's schedule (time-only, numpy, once per run)
# --------------------------------------------------------------------------------------------------
def _losses(n: int, loss: float, burst: float, u: np.ndarray) -> np.ndarray:
    """Lost flags of n packets from uniform draws u (one per packet): Bernoulli(loss), or a
    Gilbert-Elliott chain whose bad state (all lost) lasts ``burst`` packets on average, with the
    stationary loss ``loss``.  The chain steps once per *packet* (:func:`schedule` passes the draws of
    the samples a packet is sent at): at a packet rate it stepped once per sample, and a burst of 3
    lasted 3 ms, not 3 packets (at the acoustic preset's 4 packets/s the losses were independent:
    1.12 packets per burst, measured)."""
    if loss == 0.0:
        return np.zeros(n, dtype=bool)
    if burst == 1.0:
        return u < loss
    return _gilbert_elliott(np.ascontiguousarray(u[:n]), loss, burst)


@jit
def _gilbert_elliott(u, loss, burst):
    """:func:`_losses`' chain, compiled (one step per packet: 60 001 in a 60 s run at every sample)."""
    n = u.shape[0]
    r = 1.0 / burst                      # bad -> good
    p = loss * r / (1.0 - loss)          # good -> bad: stationary P(bad) = p / (p + r) = loss
    lost = np.empty(n, dtype=np.bool_)
    bad = u[0] < loss                    # start in the stationary distribution
    for i in range(n):
        lost[i] = bad
        bad = (u[i] >= r) if bad else (u[i] < p)
    return lost


def _receiver(n_samples: int, sent: np.ndarray, arrival: np.ndarray) -> np.ndarray:
    """rx[k] = the largest send index j with a packet sent at j arriving by k (-1: none)."""
    rx = np.full(n_samples + 1, -1, dtype=np.int64)
    j = np.flatnonzero(sent)
    a = arrival[j]
    keep = a <= n_samples
    np.maximum.at(rx, a[keep], j[keep])
    return np.maximum.accumulate(rx)


def is_perfect_wire(ch: ChannelParams) -> bool:
    """No delay, jitter, buffer, loss, packet rate or passivity layer: the paper's perfect wire."""
    return (ch.delay_fwd == 0.0 and ch.delay_bwd == 0.0 and ch.jitter_buffer == 0.0
            and not has_schedule(ch) and ch.passivity == "none")


def has_schedule(ch: ChannelParams) -> bool:
    """Whether the link needs a schedule table (loss, jitter or a packet rate); a pure delay has none:
    the receivers hold the packet sent NF (NB) samples ago, :func:`rx_index`."""
    return not (ch.loss == 0.0 and ch.jitter == 0.0 and ch.rate == 0.0)


def schedule(ch: ChannelParams, T: float, n_samples: int, seed: int) -> np.ndarray:
    """The schedule, (n_samples + 1, 2) int64: at sample k the slave holds the forward packet sent at
    [k, 0] and the master the backward packet sent at [k, 1] (-1: none yet); (0, 2) for a pure delay.

    Draws come from ``numpy.random.default_rng([seed, 7])``, a stream of its own (the measurement noise
    uses ``default_rng(seed)``): same seed, same link.
    """
    ls = link_samples(ch, T)
    if not has_schedule(ch):
        return np.zeros((0, 2), dtype=np.int64)
    n = n_samples + 1
    k = np.arange(n)
    rng = np.random.default_rng([seed, 7])
    u = rng.random((4, n))
    out = []
    for d, row in ((ls["n_fwd"], 0), (ls["n_bwd"], 1)):
        sent = (k % ls["n_hold"]) == 0
        at = np.flatnonzero(sent)                                       # the packets, one draw each
        sent[at[_losses(at.size, ch.loss, ch.burst, u[row][at])]] = False
        jit = np.zeros(n, dtype=np.int64)
        if ch.jitter > 0.0:
            e = -ch.jitter * np.log1p(-u[row + 2])                       # exponential, mean jitter
            jit = np.minimum(np.rint(e / T).astype(np.int64), ls["n_jit"])
        # a packet arrives after its delay and jitter, and is played out no earlier than j + n (the
        # delay plus the jitter buffer): the receiver takes the newest packet that is both
        out.append(_receiver(n_samples, sent, np.maximum(k + d - ls["n_buf"] + jit, k + d)))
    return np.ascontiguousarray(np.column_stack(out))


@jit
def rx_index(k, sched, col, n_delay):
    """The send sample of the newest packet a receiver holds at sample k: from the schedule table, or
    k - n_delay for a pure delay (-1: none yet)."""
    if sched.shape[0] > 0:
        return sched[k, col]
    if k >= n_delay:
        return k - n_delay
    return -1


# --------------------------------------------------------------------------------------------------
# The two ports (compiled, every period)
# --------------------------------------------------------------------------------------------------
@jit
def master_port(k, j, x_m, v_m, a_m, zc, kc, ring_f, ring_b):
    """Master site, sample k, after sensing: take in the backward packet sent at sample j (the newest
    held; -1 none), give the force to reflect and send the forward packet.  Returns f_s_rx before the
    master's passivity controller (:func:`master_pc`).  ``x_m, v_m, a_m`` as the master site measures
    them.  The forward packet is written after :func:`master_pc` (:func:`master_send`)."""
    mode = kc[KC_MODE]
    fresh = j > zc[ZC_RX_B_J]
    if fresh:
        r = ring_b[j % ring_b.shape[0]]
        zc[ZC_RX_B_J] = j
        if mode == 3.0:                                   # the slave's model of the object
            zc[ZC_B_R], zc[ZC_K_R], zc[ZC_X_R] = r[B_MB], r[B_MK], r[B_MX]
        else:
            zc[ZC_F_RX], zc[ZC_W_RX], zc[ZC_E_IN_S_RX] = r[B_F], r[B_W], r[B_E]
    f_rx = zc[ZC_F_RX]
    if mode == 3.0:
        f_rx = mmt_render(x_m, v_m, zc, kc)               # the hand feels the model, never a delayed force
    u_send = 0.0
    if mode == 1.0:
        # the backward wave: a fresh packet's for the samples it covers, then zero; low-passed
        w = 0.0
        if fresh:
            zc[ZC_W_HOLD] = kc[KC_NH]
        if zc[ZC_W_HOLD] > 0.0:
            w = zc[ZC_W_RX]
            zc[ZC_W_HOLD] -= 1.0
        if kc[KC_WA] > 0.0:
            zc[ZC_W_FILT] = kc[KC_WA] * zc[ZC_W_FILT] + (1.0 - kc[KC_WA]) * w
            w = zc[ZC_W_FILT]
        zc[ZC_W_M] = w
        b = kc[KC_B]
        s2b = math.sqrt(2.0 * b)
        f_rx = b * v_m - s2b * w                          # F_m = b v_m - sqrt(2b) w_m   (MODEL.md)
        u_m = s2b * v_m - w                               # u_m = sqrt(2b) v_m - w_m
        if kc[KC_KW] > 0.0:
            # drift compensation: the forward wave's energy T/2 sum u_m^2, sent cumulative in the
            # packet's energy field (the slave's budget, :func:`wave_drift_correct`)
            zc[ZC_E_IN_M] += 0.5 * kc[KC_T] * u_m * u_m
        zc[ZC_U_SUM] += u_m
        zc[ZC_U_N] += 1.0
        u_send = zc[ZC_U_SUM] / zc[ZC_U_N]                # the interval's mean wave (passive)
        if k % int(kc[KC_NH]) == 0:
            zc[ZC_U_SUM] = 0.0
            zc[ZC_U_N] = 0.0
    row = ring_f[k % ring_f.shape[0]]
    row[F_X], row[F_V], row[F_A], row[F_U] = x_m, v_m, a_m, u_send
    return f_rx


@jit
def master_send(k, zc, ring_f):
    """The forward packet of sample k gets the master port's cumulative input energy through k."""
    ring_f[k % ring_f.shape[0], F_E] = zc[ZC_E_IN_M]


@jit
def master_pc(v_m, f_rx, zc, kc):
    """The master's side of the passivity layer: TDPA's damper on the reflected force (right to left,
    E_in_s(t - d_bwd) - E_out_m(t) >= 0; Ryu, Kwon, Hannaford 2004), then the master port's energies.
    With ``tdpa_reserve`` D > 0 (ours, MODEL.md "TDPA without force steps") the budget B may go down to
    -D and the force is first faded, f' = f clip((B + D) / D, 0, 1), whatever the sign of v_m; the same
    exact-budget damper then keeps B + D >= 0, so E_in_s - E_out_m >= -D.  Returns f_s_rx."""
    T = kc[KC_T]
    f_s_rx = f_rx
    if kc[KC_MODE] == 2.0:
        budget = zc[ZC_E_IN_S_RX] - zc[ZC_E_OUT_M]
        if kc[KC_RESERVE] > 0.0:
            # smooth TDPA (ours, MODEL.md "TDPA without force steps"): the budget may be overdrawn by
            # the loan D, and the reflected force is faded by the loan's remainder, in either direction
            # of motion: f' = f clip((budget + D) / D, 0, 1), continuous in the budget (no switch on
            # the sign of v_m); the exact-budget guard below then holds budget + D >= 0
            budget += kc[KC_RESERVE]
            f_s_rx = f_rx * min(max(budget / kc[KC_RESERVE], 0.0), 1.0)     # f' = f clip((B+D)/D, 0, 1)
            zc[ZC_E_PC] += (f_s_rx - f_rx) * v_m * T
        out = -f_s_rx * v_m * T                           # energy this sample would give the master
        if out > 0.0 and out > budget:
            # exact budget: f' v_m T = -budget (v_m != 0 here), a damper alpha = (f' - f) / v_m >= 0 ...
            pc = -max(budget, 0.0) / (T * v_m) - f_s_rx
            # ... that the device can render: alpha <= b_max, with |v_m| floored (at a crawl the damper
            # may give at most b_max v_floor); a capped sample is not passive, and its pc_m shows it
            cap = kc[KC_B_MAX] * max(abs(v_m), kc[KC_V_FLOOR])
            if abs(pc) > cap:
                pc = cap if pc > 0.0 else -cap
            f_s_rx = f_s_rx + pc
            zc[ZC_E_PC] += pc * v_m * T
        zc[ZC_PC_M] = f_s_rx - f_rx
        p = f_s_rx * v_m                                  # P_m, into the channel
        if p > 0.0:
            zc[ZC_E_IN_M] += T * p
        else:
            zc[ZC_E_OUT_M] -= T * p
    return f_s_rx


@jit
def slave_port(k, j, f_s, zc, kc, ring_f, ring_b):
    """Slave site, sample k, after sensing and :func:`slave_send`: take in the forward packet sent at
    sample j (the newest held; -1 none), give the slave's reference (x_m_rx, v_m_rx, a_m_rx) and put
    the wave into the backward packet.  ``f_s`` as the slave site measures it."""
    mode = kc[KC_MODE]
    T = kc[KC_T]
    fresh = j > zc[ZC_RX_F_J]
    if fresh:
        r = ring_f[j % ring_f.shape[0]]
        zc[ZC_RX_F_J] = j
        zc[ZC_X_RX], zc[ZC_V_RX], zc[ZC_A_RX] = r[F_X], r[F_V], r[F_A]
        zc[ZC_U_RX], zc[ZC_E_IN_M_RX] = r[F_U], r[F_E]
    x_rx, v_rx, a_rx = zc[ZC_X_RX], zc[ZC_V_RX], zc[ZC_A_RX]
    w_send = 0.0
    if mode == 1.0:
        u = 0.0
        if fresh:
            zc[ZC_U_HOLD] = kc[KC_NH]
        if zc[ZC_U_HOLD] > 0.0:
            u = zc[ZC_U_RX]
            zc[ZC_U_HOLD] -= 1.0
        elif kc[KC_KW] > 0.0:
            # drift compensation: a missing wave is the held one, within the energy budget that
            # wave_drift_correct enforces (a reconstruction bounded in energy, not a free hold)
            u = zc[ZC_U_RX]
        if kc[KC_WA] > 0.0:
            zc[ZC_U_FILT] = kc[KC_WA] * zc[ZC_U_FILT] + (1.0 - kc[KC_WA]) * u
            u = zc[ZC_U_FILT]
        if kc[KC_KW] > 0.0:
            u = wave_drift_correct(u, zc, kc)
        b = kc[KC_B]
        xd = (math.sqrt(2.0 * b) * u - f_s) / b           # xd_s = (sqrt(2b) u_s - f_s) / b   (MODEL.md)
        w_s = u - math.sqrt(2.0 / b) * f_s                # w_s = u_s - sqrt(2/b) f_s
        zc[ZC_W_SUM] += w_s
        zc[ZC_W_N] += 1.0
        w_send = zc[ZC_W_SUM] / zc[ZC_W_N]
        if k % int(kc[KC_NH]) == 0:
            zc[ZC_W_SUM] = 0.0
            zc[ZC_W_N] = 0.0
        zc[ZC_X_REF] += T * xd                            # the reference: x_m_rx = integral of xd_s
        v_rx = xd
        x_rx = zc[ZC_X_REF]
    elif mode == 2.0:
        # TDPA, left to right: E_in_m(t - d_fwd) - E_out_s(t) >= 0 on the received velocity
        # the drift the reductions accumulated is fed back while the budget allows (Artigas et al.)
        v_new = v_rx + kc[KC_KD] * zc[ZC_DRIFT]
        out = f_s * v_new * T                             # energy this sample would give the slave side
        budget = zc[ZC_E_IN_M_RX] - zc[ZC_E_OUT_S]
        if out > 0.0 and out > budget:
            v_new = max(budget, 0.0) / (T * f_s)          # exact budget (f_s != 0 here)
        zc[ZC_PC_S] = v_rx - v_new
        zc[ZC_E_PC] += f_s * (v_rx - v_new) * T           # can be < 0 while the drift is fed back
        zc[ZC_DRIFT] += T * (v_rx - v_new)
        v_rx = v_new
        x_rx = x_rx - zc[ZC_DRIFT]
    elif mode == 3.0:
        # mmt: the held packet's motion carried on at its velocity over the packet's age (a packet every
        # quarter second held still while its velocity says 60 mm/s made the slave run past it), and
        # stopped where the estimated object would push back with f_max
        if zc[ZC_RX_F_J] >= 0.0:
            x_rx = x_rx + v_rx * (k - zc[ZC_RX_F_J]) * T
        zc[ZC_PC_S] = 0.0
        if zc[ZC_K_HAT] > 0.0:
            x_lim = zc[ZC_X_HAT] + kc[KC_MMT_FMAX] / zc[ZC_K_HAT]
            if x_rx > x_lim:
                zc[ZC_PC_S] = x_rx - x_lim
                x_rx, v_rx, a_rx = x_lim, 0.0, 0.0
    if mode == 1.0:
        # the reference acceleration from the received signals, filtered (MODEL.md)
        a_rx = kc[KC_LA] * (v_rx - zc[ZC_V_RXF])
        zc[ZC_V_RXF] = kc[KC_AA] * zc[ZC_V_RXF] + (1.0 - kc[KC_AA]) * v_rx
        zc[ZC_DRIFT] = zc[ZC_X_RX] - x_rx
    if mode == 2.0:                                       # TDPA's observers
        p = -f_s * v_rx                                   # P_s, into the channel
        if p > 0.0:
            zc[ZC_E_IN_S] += T * p
        else:
            zc[ZC_E_OUT_S] -= T * p
    if mode == 1.0:                                       # f_s and E_in_s went out in slave_send
        ring_b[k % ring_b.shape[0], B_W] = w_send
    return x_rx, v_rx, a_rx


@jit
def wave_drift_correct(u, zc, kc):
    """Wave drift compensation, the slave's side (ours; MODEL.md "Wave drift compensation"): the
    received wave u_s (held, filtered) corrected before the slave's wave transform so that the reference
    velocity xd_s = (sqrt(2b) u_s - f_s) / b gains k_w (x_m_rx - x_ref), k_w = ``wave_drift_gain``:

        u_s' = u_s + k_w (x_m_rx - x_ref) sqrt(b / 2)

    (x_m_rx the master position of the packet held, x_ref the slave's reference, the integral of
    xd_s).  What the correction adds to the wave's energy, (u_s'^2 - u_s^2) T / 2, comes only from
    the budget beyond KEEP samples of u_s (so that a late packet's held wave, :func:`slave_port`, finds
    its energy), and in any case |u_s'| <= sqrt(2 (E_u_rx - E_u_s) / T) (exact budget): the wave energy the
    slave's transform has taken, E_u_s = T/2 sum u_s'^2 (kept in E_OUT_S), never passes the energy
    E_u_rx = T/2 sum u_m^2 that the master's forward wave carried through the packet held (the
    master's E_IN_M, sent cumulative).  The forward line is then passive by this budget alone, whatever
    was lost, and with the backward line E_channel = T/2 sum (u_m^2 - u_s'^2) + T/2 sum (w_s^2 - w_m^2)
    >= 0 (the port identities f v = (u^2 - w^2) / 2, Niemeyer & Slotine 2004).  Returns u_s'; pc_s <-
    xd_s - xd_s' [m/s], what the correction took off the reference velocity."""
    T = kc[KC_T]
    r = math.sqrt(0.5 * kc[KC_B])
    u_c = u + kc[KC_KW] * (zc[ZC_X_RX] - zc[ZC_X_REF]) * r     # u_s' = u_s + k_w drift sqrt(b/2) (ours)
    cap2 = 2.0 * (zc[ZC_E_IN_M_RX] - zc[ZC_E_OUT_S]) / T     # u_s'^2 T / 2 <= E_u_rx - E_u_s
    extra = u * u + max(cap2 - kc[KC_KEEP] * u * u, 0.0)      # the correction's share: beyond KEEP u^2
    if u_c * u_c > u * u and u_c * u_c > extra:
        a = math.sqrt(extra)
        u_c = a if u_c > 0.0 else -a
    if u_c * u_c > cap2:
        a = math.sqrt(max(cap2, 0.0))
        u_c = a if u_c > 0.0 else -a
    zc[ZC_E_OUT_S] += 0.5 * T * u_c * u_c
    zc[ZC_PC_S] = (u - u_c) / r                                # sqrt(2b) / b = 1 / sqrt(b / 2)
    return u_c


@jit
def slave_send(k, f_s, zc, ring_b):
    """Slave site, sample k, right after sensing: the backward packet's force f_s[k] and the slave
    port's cumulative input energy through sample k - 1 (its wave follows in :func:`slave_port`; the
    master takes a wave no earlier than one sample later)."""
    row = ring_b[k % ring_b.shape[0]]
    row[B_F], row[B_W], row[B_E] = f_s, 0.0, zc[ZC_E_IN_S]


@jit
def mmt_estimate(k, x_s, v_s, f_s, zc, kc, ring_b):
    """Model-mediated teleoperation, the slave's side (MODEL.md "Model-mediated teleoperation"): estimate
    the object from the slave's own x_s, v_s, f_s and put the estimate into the backward packet of sample
    k (after :func:`slave_send`), in place of the force.

    While in contact (f_s > ``mmt_f_contact``): recursive least squares with exponential forgetting
    lambda = exp(-T / ``mmt_memory``) on eq. (2) without the object's mass, written as a regression
    linear in theta = (k_e, b_e, c),

        f_s = k_e (x_s - x_c) + b_e v_s + c,        x_wall = x_c - c / k_e

    (x_c: where the first contact was felt, so that the regressors are small and well conditioned);
    gain g = P phi / (lambda + phi^T P phi), theta += g (f_s - phi^T theta), P = (P - g phi^T P) / lambda,
    the division by lambda skipped once trace P would pass its start (a bounded covariance against the
    wind-up of forgetting while the contact is not excited; Ljung and Soderstrom 1983).  Out of contact,
    a slave where the estimate predicts more than MMT_MOVED x ``mmt_f_contact`` proves the surface has moved
    away: it is moved to the slave.  The estimate sent: k_hat in [0, k_max], b_hat in [0, b_max],
    x_hat, once ``mmt_settle`` of contact has been seen and k_hat is identified (its standard error,
    sqrt(P00) times the residual's RMS, within MMT_K_REL of it); until then the last estimate sent
    stands (k_hat 0 before the first: no object, nothing rendered)."""
    lam = kc[KC_MMT_LAM]
    if f_s > kc[KC_MMT_FC]:
        if zc[ZC_SEEN] == 0.0:
            zc[ZC_XC], zc[ZC_SEEN] = x_s, 1.0              # the first contact
        p0, p1, p2 = x_s - zc[ZC_XC], v_s, 1.0
        P00, P01, P02, P11, P12, P22 = (zc[ZC_P00], zc[ZC_P01], zc[ZC_P02], zc[ZC_P11], zc[ZC_P12],
                                        zc[ZC_P22])
        q0 = P00 * p0 + P01 * p1 + P02 * p2                # P phi
        q1 = P01 * p0 + P11 * p1 + P12 * p2
        q2 = P02 * p0 + P12 * p1 + P22 * p2
        den = lam + p0 * q0 + p1 * q1 + p2 * q2
        g0, g1, g2 = q0 / den, q1 / den, q2 / den
        err = f_s - (zc[ZC_TH0] * p0 + zc[ZC_TH1] * p1 + zc[ZC_TH2] * p2)
        zc[ZC_TH0] += g0 * err
        zc[ZC_TH1] += g1 * err
        zc[ZC_TH2] += g2 * err
        P00, P01, P02 = P00 - g0 * q0, P01 - g0 * q1, P02 - g0 * q2      # P - g (P phi)^T
        P11, P12, P22 = P11 - g1 * q1, P12 - g1 * q2, P22 - g2 * q2
        div = lam if (P00 + P11 + P22) / lam <= MMT_P_TRACE_MAX else 1.0
        zc[ZC_P00], zc[ZC_P01], zc[ZC_P02] = P00 / div, P01 / div, P02 / div
        zc[ZC_P11], zc[ZC_P12], zc[ZC_P22] = P11 / div, P12 / div, P22 / div
        zc[ZC_N_CONTACT] += 1.0
        zc[ZC_S2] = lam * zc[ZC_S2] + err * err                 # the residual's variance: forgotten sum ...
        zc[ZC_W] = lam * zc[ZC_W] + 1.0                         # ... over its forgotten count
        s2 = zc[ZC_S2] / zc[ZC_W]
        k_hat = min(max(zc[ZC_TH0], 0.0), kc[KC_MMT_KMAX])
        # sent only once identified: k_hat's standard error sqrt(P00 s^2) within MMT_K_REL of it (a
        # contact that barely moves leaves k unidentified, and a near-zero k_hat would put the surface,
        # and the slave's force-limited reference x_hat + f_max / k_hat, metres away)
        if (k_hat > 0.0 and zc[ZC_N_CONTACT] >= kc[KC_MMT_NMIN]
                and zc[ZC_P00] * s2 <= (MMT_K_REL * k_hat) ** 2):
            zc[ZC_K_HAT] = k_hat
            zc[ZC_B_HAT] = min(max(zc[ZC_TH1], 0.0), kc[KC_MMT_BMAX])
            zc[ZC_X_HAT] = zc[ZC_XC] - zc[ZC_TH2] / zc[ZC_TH0]
    elif zc[ZC_K_HAT] * (x_s - zc[ZC_X_HAT]) + zc[ZC_B_HAT] * v_s > MMT_MOVED * kc[KC_MMT_FC]:
        # no force where the model predicts several times the contact threshold: the object is not
        # where the model has it (it moved, or was lost)
        zc[ZC_TH2] += zc[ZC_TH0] * (zc[ZC_X_HAT] - x_s)   # x_c - c / k = x_s
        zc[ZC_X_HAT] = x_s
    row = ring_b[k % ring_b.shape[0]]
    row[B_MB], row[B_MK], row[B_MX] = zc[ZC_B_HAT], zc[ZC_K_HAT], zc[ZC_X_HAT]


@jit
def mmt_render(x_m, v_m, zc, kc):
    """Model-mediated teleoperation, the master's side: update the applied model (K_A, B_A, X_A) toward
    the received one (K_R, B_R, X_R) without giving the hand energy, then render it at the master's
    position.  Returns the force the master reflects (in place of f_s_rx).

    The model spring holds E = 1/2 K_A p^2 at the proxy's penetration p = x_m - X_A > 0.  An update may
    not raise it: while p > 0 the stiffness may only fall (K_A = min(K_R, K_A)) and the surface may
    only move out of the proxy (X_A >= its value), out of contact it may not move into the proxy
    (X_A >= x_m); the surface moves toward X_R at most ``mmt_surface_rate`` T per sample (the
    literature's bounded-rate update: Mitra and Niemeyer 2008; Xu et al. 2016).  The damping changes
    at once (it stores no energy).  The force is eq. (2)'s, unilateral:
    f = max(K_A p + B_A v_m, 0) while p > 0, else 0.  E_MODEL sums what the updates changed E by, at the
    proxy's position of each sample: <= 0 and never rising (tests check it)."""
    T = kc[KC_T]
    k_a, x_a = zc[ZC_K_A], zc[ZC_X_A]
    k_r, x_r = zc[ZC_K_R], zc[ZC_X_R]
    e_before = 0.5 * k_a * (x_m - x_a) ** 2 if (k_a > 0.0 and x_m > x_a) else 0.0
    if k_r > 0.0:
        inside = k_a > 0.0 and x_m > x_a
        if k_a == 0.0:
            x_a = max(x_r, x_m)                            # the first model: its surface not in the proxy
        else:
            step = min(max(x_r - x_a, -kc[KC_MMT_RATE] * T), kc[KC_MMT_RATE] * T)
            x_a = max(x_a + step, min(x_a, x_m))
        k_a = min(k_r, k_a) if inside else k_r
        zc[ZC_K_A], zc[ZC_X_A], zc[ZC_B_A] = k_a, x_a, zc[ZC_B_R]
    p = x_m - x_a
    if k_a <= 0.0 or p <= 0.0:
        zc[ZC_E_MODEL] -= e_before
        return 0.0
    zc[ZC_E_MODEL] += 0.5 * k_a * p * p - e_before
    return max(k_a * p + zc[ZC_B_A] * v_m, 0.0)


@jit
def account(f_s_rx, v_m, f_s, v_m_rx, zc, kc):
    """E_channel += T (f_s_rx v_m - f_s v_m_rx): the energy the two-port absorbed (MODEL.md)."""
    zc[ZC_E_CHANNEL] += kc[KC_T] * (f_s_rx * v_m - f_s * v_m_rx)
