"""Safety of a site controller: its limits, its fault state, the checks of every input, saturation with
anti-windup, the projection of the estimates and the link watchdog.

Limits (:class:`SiteLimits`)
    ``f_max`` [N] bounds the master's actuator force u_m, ``tau_max`` [N] the slave's tau_s;
    ``timeout`` [s] is the watchdog's; ``safe_mode`` is what the slave does in its fault state.
    Every measurement must be finite and within ``sensor_limit`` (default ``sim.state_limit``).

Fault state
    The first failed check of a sample puts the site into its fault state *at that sample*: from that
    sample on the command ramps from the last one applied to the safe one, ``.fault`` names the cause,
    and the site stays there until ``reset()``.  Safe commands: master u_m = 0 (no force on the
    operator's hand); slave ``"hold"``: the PD part of the ASMC about the position held at the fault,
    tau_s = -K_d (v_s + Lambda (x_s - x_hold))  (eqs. 16, 18 with alpha_hat = 0, eta_hat = 0 and the
    reference frozen), saturated to tau_max, or 0 when x_s or v_s are not usable; ``"zero"``: tau_s = 0.
    x_hold is the measured position: the first valid x_s after activation or reset is taken before
    any check of that sample can fault (a fault on the very first sample holds where the arm is), then
    the x_s of every sample that did not fault; with no valid x_s ever measured the hold is tau_s = 0.

Ramp into the safe command (:func:`ramp_to_safe`)
    On the i-th sample of the fault state (i = 1 at the faulty one) the command is
    c_i = c_0 + min(i / n, 1) (c_safe,i - c_0), c_0 the command applied before the fault (0 if it was
    not finite), n = ceil(safe_ramp / T) (0: at once), clipped to the command limit: the safe command is
    reached at the n-th sample, safe_ramp after the fault.  A step there was a step of force on the hand
    (93 N in one sample on a link loss, the handle lurched 68 mm) and on the arm (it dropped its contact
    force and yielded 12-24 mm).

Checks, in this order, at every sample
    1. type: each measurement a real scalar (not None, bool, str, array) -- in Python, before the kernel;
    2. time: finite and strictly increasing;
    3. each measurement finite and |value| <= sensor_limit;
    4. a new message from the peer: the peer's fault flag, then its payload (finite, within the limit);
    5. watchdog: the last valid message (or the first sample after activation/reset, before the first
       message) not older than ``timeout``;
    6. stuck sensor: the site's position reading bit-identical over ``stuck_samples`` consecutive
       samples while the command applied over each of those periods was |cmd| >= stuck_fraction x
       the command limit.  A position sensor on a moving actuator pushed that hard changes its reading;
       a reading that does not change then is a dead encoder (the issue's example: tau_s -> 1.4e10 N).
       A robot at rest with small effort never trips it.

Saturation with anti-windup
    |u_m| <= f_max: when the DOB's command is clipped, its state update uses the applied force
    (the observer's input w = u_m + f_h, eq. 33, is what acts on the device).  |tau_s| <= tau_max: on a
    clipped sample the estimates alpha_hat, eta_hat are not updated (restored to their pre-step values:
    no adaptation while saturated), and the torque filter tau_f of eq. (25) filters the applied torque.
    The estimates stay in their physical sets by the slave block's own law (asmc.projection,
    asmc.alpha_min/alpha_max, asmc.eta_max: uwteleop.blocks.slave, MODEL.md "Adaptation that stays
    physical"), the same in the simulator and the sites; the restored pre-step values lie in them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import jit
from ..blocks._numeric import clip  # (the sites also call it as safety.clip)
from ..blocks.master import limit_master  # noqa: F401  (the sites call it as safety.limit_master)
from ..blocks.slave import limit_slave  # noqa: F401  (the sites call it as safety.limit_slave)
from ..errors import ConfigError

__all__ = ["SiteLimits", "FAULT_NAMES", "limit_vector"]

# fault codes (0 = no fault)
F_NONE, F_NONFINITE, F_RANGE, F_TIME, F_STUCK, F_LINK, F_PEER, F_TYPE, F_MSG = range(9)
FAULT_NAMES = ("", "non-finite input", "input out of range", "time went backwards", "stuck sensor",
               "link lost", "peer fault", "wrong input type", "bad message")

# safety-state vector s of a site (one float64 array, preallocated)
(S_FAULT, S_FAULT_FIELD, S_FAULT_VALUE, S_FAULT_T, S_T_PREV, S_T_SET, S_T_REF, S_HAVE_MSG, S_X_PREV,
 S_STUCK_N, S_LAST_CMD, S_X_HOLD, S_SAT, S_N_SAT, S_HOLD_SET, S_START, S_RAMP_I, S_RAMP_FROM,
 S_IN_I) = range(19)
N_S = 19
# S_HOLD_SET: S_X_HOLD is a measured position; S_START: a restart of the controller is due at the next
# sample that does not fault (START_CLEAN: the first after configure, START_RAMP: after reset or a
# re-activation, the master's command then ramps in from the last applied one); S_RAMP_I, S_RAMP_FROM:
# the samples spent in the fault state and the command applied before it (ramp_to_safe); S_IN_I: the
# samples of the master's ramp-in so far (0: none)
START_CLEAN, START_RAMP = 1.0, 2.0

# limit vector of a site
(LIM_CMD, LIM_TIMEOUT, LIM_SENSOR, LIM_STUCK_N, LIM_STUCK_EFFORT, LIM_HOLD, LIM_RAMP_N, LIM_X0, LIM_V0,
 LIM_T) = range(10)
N_LIM = 10
# LIM_RAMP_N: samples of the ramps, ceil(safe_ramp / T); LIM_X0, LIM_V0: the configured start of the
# site's own position and velocity (a first measurement there keeps the configured, the simulator's,
# controller state: the restart's state to the last bit); LIM_T: the control period [s]

SAFE_MODES = ("hold", "zero")


def _positive(key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key} = {value!r}: must be a number > 0")
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ConfigError(f"{key} = {value!r}: must be a finite number > 0")
    return value


@dataclass(frozen=True)
class SiteLimits:
    """Limits of the two site controllers.

    Parameters
    ----------
    f_max : float
        Largest |u_m| the master actuator is commanded [N] (key ``master.f_max``).
    tau_max : float
        Largest |tau_s| the slave actuator is commanded [N] (key ``slave.tau_max``).
    timeout : float
        Watchdog: no valid message for this long -> fault "link lost" [s] (key ``channel.timeout``).
    safe_mode : str
        The slave's safe command: ``"hold"`` (PD about the position at the fault) or ``"zero"``.
    sensor_limit : float
        Largest |measurement| accepted, in its unit [m, m/s, m/s^2, N]; default ``sim.state_limit``.
    stuck_samples : int
        Samples a position reading may stay bit-identical under a large command (stuck-sensor rule).
    stuck_fraction : float
        "Large command": |command| >= stuck_fraction x (f_max or tau_max); in (0, 1].
    resume : str
        After a lost link (``link lost``, or ``peer fault`` of a peer that lost it): ``"latched"``, the
        fault holds until ``reset()``; ``"auto"``, the site starts a new session at once and resumes by
        itself, bumplessly, when the peer answers it (a clean handshake: :mod:`uwteleop.deploy.session`)
        within ``resume_max`` of the fault.  Key ``channel.resume``.
    resume_max : float
        The longest a lost link may last and still resume by itself [s] (key ``channel.resume_max``).
    safe_ramp : float
        Time over which a site's command ramps from the last applied one to the safe one when it enters
        its fault state, and the master's command in again after a reset [s] (>= 0; 0: at once).  Long
        enough for the hand and the arm to take the change (the default 0.05 s is ~3 time constants of
        a hand's grip), short against the watchdog's own delay so that a fault still stops the arm
        promptly.  Key ``slave.safe_ramp`` (1-DOF and n-DOF).
    """

    f_max: float = 500.0
    tau_max: float = 1000.0
    timeout: float = 0.1
    safe_mode: str = "hold"
    sensor_limit: float = 1.0e4
    stuck_samples: int = 100
    stuck_fraction: float = 0.5
    safe_ramp: float = 0.05
    resume: str = "latched"
    resume_max: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "f_max", _positive("master.f_max", self.f_max))
        object.__setattr__(self, "tau_max", _positive("slave.tau_max", self.tau_max))
        object.__setattr__(self, "timeout", _positive("channel.timeout", self.timeout))
        object.__setattr__(self, "sensor_limit", _positive("sensor_limit", self.sensor_limit))
        if self.safe_mode not in SAFE_MODES:
            raise ConfigError(f"slave.safe_mode = {self.safe_mode!r}: must be one of hold, zero")
        n = self.stuck_samples
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            raise ConfigError(f"stuck_samples = {n!r}: must be a whole number >= 2")
        frac = _positive("stuck_fraction", self.stuck_fraction)
        if frac > 1.0:
            raise ConfigError(f"stuck_fraction = {frac!r}: must be in (0, 1]")
        r = self.safe_ramp
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not (math.isfinite(r) and r >= 0.0):
            raise ConfigError(f"safe_ramp = {r!r}: must be a finite number >= 0 [s]")
        object.__setattr__(self, "safe_ramp", float(r))
        if self.resume not in ("latched", "auto"):
            raise ConfigError(f"channel.resume = {self.resume!r}: must be one of latched, auto")
        object.__setattr__(self, "resume_max", _positive("channel.resume_max", self.resume_max))

    @classmethod
    def from_config(cls, cfg, **overrides) -> SiteLimits:
        """The limits a Config sets (``master.f_max``, ``slave.tau_max``, ``channel.timeout``,
        ``slave.safe_mode``; a limit that is off in the simulator, inf, is the default above here: a
        deployed site never runs without one), then ``overrides`` (keyword names of the fields; None =
        keep)."""
        d = cls()

        def finite(v, default):   # the simulator's "off" (inf): a deployed site always has a limit
            return v if math.isfinite(v) else default

        vals = dict(
            f_max=finite(getattr(cfg.master, "f_max", d.f_max), d.f_max),
            tau_max=finite(getattr(cfg.slave, "tau_max", d.tau_max), d.tau_max),
            timeout=getattr(getattr(cfg, "channel", None), "timeout", d.timeout),
            safe_mode=getattr(cfg.slave, "safe_mode", d.safe_mode),
            sensor_limit=cfg.sim.state_limit,
            safe_ramp=getattr(cfg.slave, "safe_ramp", d.safe_ramp),
            resume=getattr(getattr(cfg, "channel", None), "resume", d.resume),
            resume_max=getattr(getattr(cfg, "channel", None), "resume_max", d.resume_max),
        )
        vals.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**vals)


def limit_vector(limits: SiteLimits, cfg, site: str) -> np.ndarray:
    """The limit vector (layout LIM_*) of ``site`` ("master" or "slave")."""
    lim = np.zeros(N_LIM)
    cmd = limits.f_max if site == "master" else limits.tau_max
    lim[LIM_CMD] = cmd
    lim[LIM_TIMEOUT] = limits.timeout
    lim[LIM_SENSOR] = limits.sensor_limit
    lim[LIM_STUCK_N] = limits.stuck_samples
    lim[LIM_STUCK_EFFORT] = limits.stuck_fraction * cmd
    lim[LIM_HOLD] = float(limits.safe_mode == "hold")
    lim[LIM_RAMP_N] = ramp_samples(limits.safe_ramp, cfg.sim.T)
    part = cfg.master if site == "master" else cfg.slave
    lim[LIM_X0], lim[LIM_V0] = float(getattr(part, "x0", 0.0)), float(getattr(part, "v0", 0.0))
    lim[LIM_T] = cfg.sim.T
    return lim


def ramp_samples(safe_ramp: float, T: float) -> int:
    """n = ceil(safe_ramp / T): the samples a ramp takes (a relative 1e-9 spared so that 0.05 / 0.001
    is 50, not 51)."""
    return int(math.ceil(safe_ramp / T * (1.0 - 1e-9))) if safe_ramp > 0.0 else 0


# --------------------------------------------------------------------------------------------------
# compiled checks (shared by both sites)
# --------------------------------------------------------------------------------------------------
@jit
def check_value(v, limit):
    """F_NONE if v is finite and |v| <= limit, else F_NONFINITE or F_RANGE."""
    if not math.isfinite(v):
        return F_NONFINITE
    if abs(v) > limit:
        return F_RANGE
    return F_NONE


@jit
def enter_fault(s, code, field, value, t):
    """Put the site into its fault state (the first cause is kept)."""
    if s[S_FAULT] == 0.0:
        s[S_FAULT] = code
        s[S_FAULT_FIELD] = field
        s[S_FAULT_VALUE] = value
        s[S_FAULT_T] = t


@jit
def check_time(t, s):
    """Check 2 (finite, strictly increasing); arms the watchdog at the first sample.  Returns a code."""
    if not math.isfinite(t):
        return F_NONFINITE
    if s[S_T_SET] != 0.0 and not t > s[S_T_PREV]:
        return F_TIME
    if s[S_T_SET] == 0.0:
        s[S_T_REF] = t                    # watchdog starts at the first sample after activation
        s[S_T_SET] = 1.0
    s[S_T_PREV] = t
    return F_NONE


@jit
def watchdog(t, s, lim):
    """Check 5: F_LINK if the last valid message (or the start) is older than the timeout."""
    if t - s[S_T_REF] > lim[LIM_TIMEOUT]:
        return F_LINK
    return F_NONE


@jit
def stuck(x, s, lim):
    """Check 6: counts samples with x bit-identical while the last applied |command| was large."""
    if s[S_T_SET] != 0.0 and x == s[S_X_PREV] and abs(s[S_LAST_CMD]) >= lim[LIM_STUCK_EFFORT]:
        s[S_STUCK_N] += 1.0
    else:
        s[S_STUCK_N] = 0.0
    s[S_X_PREV] = x
    if s[S_STUCK_N] >= lim[LIM_STUCK_N]:
        return F_STUCK
    return F_NONE


@jit
def ramp_to_safe(safe, s, lim):
    """The command of one sample in the fault state: from the last applied command to ``safe`` over
    LIM_RAMP_N samples (module docstring), clipped to the command limit.  Call once per sample."""
    if s[S_RAMP_I] == 0.0:            # the faulty sample: the command the actuator held until now
        c0 = s[S_LAST_CMD]
        s[S_RAMP_FROM] = c0 if math.isfinite(c0) else 0.0
    n = lim[LIM_RAMP_N]
    if s[S_RAMP_I] < n:
        s[S_RAMP_I] += 1.0
    if not s[S_RAMP_I] < n:
        return clip(safe, -lim[LIM_CMD], lim[LIM_CMD])
    c0 = s[S_RAMP_FROM]
    return clip(c0 + s[S_RAMP_I] / n * (safe - c0), -lim[LIM_CMD], lim[LIM_CMD])


@jit
def ramp_in(cmd, s, lim):
    """The master's command on a sample of its ramp-in after a reset: from the command applied before
    (S_RAMP_FROM) to the controller's ``cmd`` over LIM_RAMP_N samples; ``cmd`` once S_IN_I is 0."""
    if s[S_IN_I] == 0.0:
        return cmd
    n = lim[LIM_RAMP_N]
    i = s[S_IN_I]
    if i >= n:
        s[S_IN_I] = 0.0
        return cmd
    s[S_IN_I] = i + 1.0
    c0 = s[S_RAMP_FROM]
    return clip(c0 + i / n * (cmd - c0), -lim[LIM_CMD], lim[LIM_CMD])


_FLOAT_MAX = float(np.finfo(np.float64).max)


def real_scalar(v) -> bool:
    """A real scalar a sensor can give: int or float (numpy's too), not bool, None, str or array, and
    within the float range (a Python int beyond +-1.8e308 has no float: it is none)."""
    if isinstance(v, (bool, np.bool_)):
        return False
    if isinstance(v, (float, np.floating)):
        return True
    if isinstance(v, (int, np.integer)):
        return -_FLOAT_MAX <= v <= _FLOAT_MAX          # exact comparison of an int with a float
    return False


def scalar_rule(v) -> str:
    """The rule an input that is not :func:`real_scalar` broke, for the fault message."""
    if isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)):
        return f"an integer beyond the float range: must be a real scalar with |value| <= {_FLOAT_MAX:.4g}"
    return "must be a real scalar"


def describe_input(v) -> str:
    """How a fault message names an input it refused (its type, value or shape), at most 80 chars."""
    if isinstance(v, np.ndarray):
        return f"array of shape {v.shape}, dtype {v.dtype}"
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > _FLOAT_MAX:
        return f"int of {v.bit_length()} bits (|value| >= 2^{v.bit_length() - 1})"
    return f"{type(v).__name__} {v!r}"[:80]


def fault_text(code: int, field: str, value: float, limits: SiteLimits, peer: str, t_prev: float,
               type_msg: str, stuck_msg: str) -> str:
    """The fault cause a site reports (``.fault``), one wording for the 1-DOF and the n-DOF sites:
    the fault's name, then the input, its value and the rule it broke.  type_msg: what an F_TYPE input
    was; stuck_msg: what held an F_STUCK sensor stuck (the site's own wording of its command)."""
    name = FAULT_NAMES[code]
    if code == F_TYPE:
        return f"{name}: {type_msg}"
    if code == F_NONFINITE:
        return f"{name}: {field} = {value!r}"
    if code == F_RANGE:
        return f"{name}: {field} = {value!r} (|{field}| <= {limits.sensor_limit:g})"
    if code == F_TIME:
        return f"{name}: t = {value!r} after t = {t_prev!r}"
    if code == F_STUCK:
        return f"{name}: {stuck_msg}"
    if code == F_LINK:
        return (f"{name}: no valid message from the {peer} for {value:.4g} s "
                f"(channel.timeout = {limits.timeout:g} s)")
    if code == F_PEER:
        return f"{name}: the {peer} is in its fault state"
    return f"{name}: {field} = {value!r} from the {peer}"
