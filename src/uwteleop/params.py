"""Physical parameters and gains of the 1-DOF teleoperator of Sec. 6, as frozen dataclasses.

Field names are the paper's symbols; the comment of every field gives its unit and where its default
comes from ("paper" = Sec. 6 of Kwon, Ryu, Lee, Hong; "ours" = a value the paper leaves open, see
``MODEL.md``).  Validation happens here, once: every error names the key, the value and what is
allowed.  A :class:`Config` is the whole set-up; it reads and writes TOML with one section per block::

    [operator] [master] [dob] [slave] [environment] [asmc] [sim]

and the same keys work as ``--set section.key=value`` on the command line.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from .errors import ConfigError

__all__ = [
    "OperatorParams",
    "MasterParams",
    "DOBParams",
    "SlaveParams",
    "EnvironmentParams",
    "ASMCParams",
    "SimParams",
    "Config",
    "ConfigBase",
    "parse_assignment",
    "read_toml",
    "split_key",
]


def P(default, unit: str = "", doc: str = "", *, gt=None, ge=None, le=None, choices=None,
      length=None, integer=False):
    """A parameter field: default, unit, one-line doc and the allowed range."""
    return field(default=default, metadata=dict(unit=unit, doc=doc, gt=gt, ge=ge, le=le,
                                                choices=choices, length=length, integer=integer))


def _kind(default):
    if isinstance(default, bool):
        return bool
    if isinstance(default, int):
        return int
    if isinstance(default, float):
        return float
    if isinstance(default, str):
        return str
    if isinstance(default, tuple):
        return tuple
    raise TypeError(default)


def _check_number(key: str, value, meta) -> None:
    if not math.isfinite(value):
        raise ConfigError(f"{key} = {value!r}: must be a finite number")
    lo_gt, lo_ge, hi_le = meta["gt"], meta["ge"], meta["le"]
    if lo_gt is not None and not value > lo_gt:
        raise ConfigError(f"{key} = {value!r}: must be > {lo_gt}")
    if lo_ge is not None and not value >= lo_ge:
        raise ConfigError(f"{key} = {value!r}: must be >= {lo_ge}")
    if hi_le is not None and not value <= hi_le:
        raise ConfigError(f"{key} = {value!r}: must be <= {hi_le}")


def _coerce(key: str, value, f: dataclasses.Field):
    """Check type and range of one value; return it in its canonical Python type."""
    meta = f.metadata
    kind = _kind(f.default)
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key} = {value!r}: must be true or false")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise ConfigError(f"{key} = {value!r}: must be a whole number")
        _check_number(key, value, meta)
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key} = {value!r}: must be a number")
        value = float(value)
        _check_number(key, value, meta)
        return value
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key} = {value!r}: must be one of {', '.join(meta['choices'])}")
        if meta["choices"] is not None and value not in meta["choices"]:
            raise ConfigError(f"{key} = {value!r}: must be one of {', '.join(meta['choices'])}")
        return value
    # tuple of floats
    if not isinstance(value, (list, tuple)) or isinstance(value, str):
        raise ConfigError(f"{key} = {value!r}: must be an array of {meta['length']} numbers")
    if meta["length"] is not None and len(value) != meta["length"]:
        raise ConfigError(f"{key} = {value!r}: must be an array of {meta['length']} numbers")
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{key}[{i}] = {v!r}: must be a number")
        v = float(v)
        _check_number(f"{key}[{i}]", v, meta)
        out.append(v)
    return tuple(out)


class _Section:
    """Mixin: per-field validation of a frozen parameter dataclass."""

    SECTION = ""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            key = f"{self.SECTION}.{f.name}"
            object.__setattr__(self, f.name, _coerce(key, getattr(self, f.name), f))

    @classmethod
    def from_dict(cls, d: dict) -> _Section:
        names = {f.name for f in dataclasses.fields(cls)}
        for k in d:
            if k not in names:
                raise ConfigError(
                    f"unknown key {cls.SECTION}.{k}; allowed keys in [{cls.SECTION}]: "
                    + ", ".join(sorted(names))
                )
        return cls(**d)

    def to_dict(self) -> dict:
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v)
                for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class OperatorParams(_Section):
    """Operator hand, Sec. 6:  f_h = f_op*(t) - (m_op a_m + b_op v_m + k_op x_m),  Z_op = s + 50 + 2000/s.

    The hand holds the handle rigidly (x_h = x_m), so hand and master are one body (MODEL.md).
    Intention force f_op*(t) = A1 (1 - cos(w1 t)) + A2 (sin(w2 t) + sin(pi t / 8)) (Sec. 6) with the
    printed garble of w2 read as ``"literal"``: w2 = pi^2/4, or ``"pi_t_over_4"``: w2 = pi/4 (MODEL.md).
    ``"sine"``: f_op* = f_op_amp sin(2 pi f_op_freq t) and ``"zero"`` are test inputs.
    """

    SECTION = "operator"
    m_op: float = P(1.0, "kg", "hand mass (paper)", ge=0.0)
    b_op: float = P(50.0, "N s/m", "hand damping (paper)", ge=0.0)
    k_op: float = P(2000.0, "N/m", "hand stiffness (paper)", ge=0.0)
    f_op_variant: str = P("literal", "", "reading of the garbled sine term of f_op* (MODEL.md)",
                          choices=("literal", "pi_t_over_4", "sine", "zero"))
    f_op_amp1: float = P(200.0, "N", "amplitude A1 of the 1 - cos(pi t / 2) term (paper)")
    f_op_amp2: float = P(50.0, "N", "amplitude A2 of the two sine terms (paper)")
    f_op_amp: float = P(10.0, "N", "amplitude of the 'sine' test input (ours)")
    f_op_freq: float = P(1.0, "Hz", "frequency of the 'sine' test input (ours)", ge=0.0)


@dataclass(frozen=True)
class MasterParams(_Section):
    """Master device (true plant):  m_m a_m + b_m v_m + f_fric(v_m) = u_m + f_h + tau_dist(t).

    Z_m = 2 s + 0.2 (Sec. 6).  f_fric = F_c tanh(v/v_eps) + F_v v + (F_s - F_c) exp(-(v/v_st)^2) tanh(v/v_eps)
    (Coulomb, viscous, Stribeck; off in the paper's Sec. 6, on in variants that show what the DOB is for).
    tau_dist(t) = dist_amp sin(2 pi dist_freq t) (dist_freq = 0: a constant) is an optional external
    disturbance force, the tau_f input of eq. (28).
    """

    SECTION = "master"
    m_m: float = P(2.0, "kg", "master mass (paper)", gt=0.0)
    b_m: float = P(0.2, "N s/m", "master damping (paper)", ge=0.0)
    F_c: float = P(0.0, "N", "Coulomb friction (ours; paper: none)", ge=0.0)
    F_v: float = P(0.0, "N s/m", "extra viscous friction (ours; paper: none)", ge=0.0)
    F_s: float = P(0.0, "N", "Stribeck static friction, used when > F_c (ours)", ge=0.0)
    v_st: float = P(0.01, "m/s", "Stribeck velocity (ours)", gt=0.0)
    v_eps: float = P(0.01, "m/s", "smoothing velocity of the friction's sign (ours)", gt=0.0)
    dist_amp: float = P(0.0, "N", "external disturbance force amplitude (ours; test input)")
    dist_freq: float = P(0.0, "Hz", "external disturbance frequency, 0 = constant (ours)", ge=0.0)
    reflection: bool = P(True, "", "force reflection tau_m = Zhat_m q_m - f_s, eq. (34); false: tau_m = 0")
    x0: float = P(0.0, "m", "initial position (paper: at rest)")
    v0: float = P(0.0, "m/s", "initial velocity (paper: at rest)")


@dataclass(frozen=True)
class DOBParams(_Section):
    """Disturbance observer on the master, eqs. (28)-(33) with the measured handle force (MODEL.md).

        d_hat = Q(s) [ (m_n s^2 + b_n s) q_m - u_m - f_h ],   u_m = tau_m - d_hat,
        Q(s) = 3 (tau_c s + 1/3) / (tau_c s + 1)^3                                      (eq. 32)
    """

    SECTION = "dob"
    enabled: bool = P(True, "", "use the DOB (false: u_m = tau_m)")
    tau_c: float = P(0.005, "s", "Q-filter time constant (ours: the paper gives none)", gt=0.0)
    m_n: float = P(2.0, "kg", "nominal master mass of Z_m (paper's Z_m)", gt=0.0)
    b_n: float = P(0.2, "N s/m", "nominal master damping of Z_m (paper's Z_m)", ge=0.0)
    method: str = P("tustin", "", "discretisation of the observer (control.dob_discrete)",
                    choices=("tustin", "zoh"))


@dataclass(frozen=True)
class SlaveParams(_Section):
    """Slave (true plant), Sec. 6, eq. (1) in 1-DOF form:

        (m_s + m_ad(t)) a_s + b_s v_s = tau_s + d(t) - f_s        (disturbance = "force")
        (m_s + m_ad(t)) a_s + (b_s - d(t)) v_s = tau_s - f_s       (disturbance = "damping")

    m_ad(t) = m_ad_amp (1 - cos 2 pi m_ad_freq t), d(t) = d_amp cos 2 pi d_freq t.  The print's
    "Z_s = (2 + m_ad) s + 0.2 - d" admits both readings of d (MODEL.md).  mass_rate adds m_ad_dot v_s
    (d/dt of the momentum m v): a modelling choice the paper does not make, off by default.
    """

    SECTION = "slave"
    m_s: float = P(2.0, "kg", "slave mass (paper)", gt=0.0)
    b_s: float = P(0.2, "N s/m", "slave damping (paper)", ge=0.0)
    m_ad_amp: float = P(5.0, "kg", "added-mass amplitude (paper)", ge=0.0)
    m_ad_freq: float = P(1.0, "Hz", "added-mass frequency (paper)", ge=0.0)
    d_amp: float = P(30.0, "N or N s/m", "disturbance amplitude (paper)")
    d_freq: float = P(1.0, "Hz", "disturbance frequency (paper)", ge=0.0)
    disturbance: str = P("force", "", "reading of d in Z_s (MODEL.md)", choices=("force", "damping"))
    mass_rate: bool = P(False, "", "add m_ad_dot v_s to the slave dynamics (ours)")
    x0: float = P(0.0, "m", "initial position (paper: at rest)")
    v0: float = P(0.0, "m/s", "initial velocity (paper: at rest)")


@dataclass(frozen=True)
class EnvironmentParams(_Section):
    """Environment, eq. (2) in 1-DOF form, Z_e = 50 + 1000/s (Sec. 6), with delta = x_s - x_wall:

        f_s = m_e a_s + b_e v_s + k_e delta   while delta > 0 and that force is >= 0, else 0
    (unilateral: a wall cannot pull).  unilateral = false makes it a spring-damper attached to the slave.
    """

    SECTION = "environment"
    enabled: bool = P(True, "", "is there an object (false: free motion)")
    m_e: float = P(0.0, "kg", "environment mass (paper: Z_e has none)", ge=0.0)
    b_e: float = P(50.0, "N s/m", "environment damping (paper)", ge=0.0)
    k_e: float = P(1000.0, "N/m", "environment stiffness (paper)", ge=0.0)
    x_wall: float = P(0.0, "m", "position of the object's surface")
    unilateral: bool = P(True, "", "contact can only push")


@dataclass(frozen=True)
class ASMCParams(_Section):
    """Adaptive sliding mode slave controller, eqs. (16)-(25), signs as MODEL.md corrects them.

        phi = e_dot + Lambda e,  e = x_s - x_m                                   (16)
        tau_s = Phi_r alpha_hat - K_d phi - (eta1 + eta2 |q| + eta3 |q_dot|^2) sat(phi/eps)   (18)-(19)
        alpha_hat_dot = -Gamma (Phi_r^T phi + W^T E_w)                            (20)
        eta_i_dot = Omega_i |phi| {1, |q|, |q_dot|^2}   (only while |phi| > eps)  (21)-(23)

    The boundary layer eps and the dead zone are our additions (MODEL.md).  Special cases: Gamma = 0 and
    Omega = 0 give PD with nominal feed-forward (eta_hat0 = 0) or fixed-gain sliding mode (eta_hat0 > 0);
    composite = false drops the W^T E_w term (Slotine-Li adaptation).
    """

    SECTION = "asmc"
    Lambda: float = P(70.0, "1/s", "sliding-surface slope (paper)", gt=0.0)
    K_d: float = P(100.0, "N s/m", "sliding-variable gain (paper)", ge=0.0)
    Gamma: tuple = P((2.0, 20.0, 2000.0), "", "adaptation gains diag (paper)", ge=0.0, length=3)
    Omega: tuple = P((100.0, 200.0, 200.0), "", "switching-gain learning rates (paper)", ge=0.0, length=3)
    lambda_f: float = P(100.0, "rad/s", "regressor filter bandwidth (paper's lambda_r)", gt=0.0)
    eps: float = P(0.05, "m/s", "boundary-layer width of sat(phi/eps) (ours)", gt=0.0)
    alpha_hat0: tuple = P((2.0, 0.2, 0.0), "", "initial [m_hat, b_hat, k_hat] (ours: nominal)", length=3)
    eta_hat0: tuple = P((0.0, 0.0, 0.0), "", "initial switching gains (ours)", ge=0.0, length=3)
    composite: bool = P(True, "", "use the prediction-error term W^T E_w of eq. (20)")
    a_m_source: str = P("exact", "", "master acceleration used in a_r (ours)",
                        choices=("exact", "filtered"))
    lambda_a: float = P(200.0, "rad/s", "bandwidth of the filtered derivative of v_m (ours)", gt=0.0)


@dataclass(frozen=True)
class SimParams(_Section):
    """Sampled-data engine: controllers every T with zero-order hold, plant by RK4 in `substeps` steps.

    Measurement noise (ours): the controllers see x + noise_x n, v + noise_v n, f + noise_f n with n
    standard normal, drawn per sample from ``numpy.random.default_rng(seed)``; the log keeps true values.
    """

    SECTION = "sim"
    T: float = P(0.001, "s", "control period (ours; the paper gives none)", gt=0.0)
    substeps: int = P(1, "", "RK4 steps per control period (ours; justified in benchmarks/RESULTS.md)",
                      ge=1, integer=True)
    t_final: float = P(10.0, "s", "run length (ours: 2.5 periods of the 4 s main term)", gt=0.0)
    state_limit: float = P(1.0e4, "m, m/s, N", "beyond this a signal counts as diverged (ours)", gt=0.0)
    t_transient: float = P(1.0, "s", "start-up transient left out of the 'steady' metrics (ours)", ge=0.0)
    noise_x: float = P(0.0, "m", "std of white noise on measured x_m, x_s (ours)", ge=0.0)
    noise_v: float = P(0.0, "m/s", "std of white noise on measured v_m, v_s (ours)", ge=0.0)
    noise_f: float = P(0.0, "N", "std of white noise on measured f_h, f_s (ours)", ge=0.0)
    seed: int = P(0, "", "seed of the measurement noise (numpy default_rng)", ge=0, integer=True)


_SECTIONS = {
    "operator": OperatorParams,
    "master": MasterParams,
    "dob": DOBParams,
    "slave": SlaveParams,
    "environment": EnvironmentParams,
    "asmc": ASMCParams,
    "sim": SimParams,
}


def read_toml(path: str | Path, what: str = "config file") -> dict:
    """Read a TOML file into a dict; ConfigError naming the file if it cannot be read or parsed."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {str(path)!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"cannot read {what} {str(path)!r}: not UTF-8 text") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {str(path)!r} is not valid TOML: {exc}") from None


def split_key(key: str, sections: dict | None = None) -> tuple[str, str]:
    """``"asmc.K_d"`` (or ``"asmc__K_d"``) -> ``("asmc", "K_d")``, checked against ``sections`` (default:
    the 1-DOF Config's), with a clear error otherwise."""
    sections = _SECTIONS if sections is None else sections
    section, name = _split_form(key)
    if section not in sections:
        raise ConfigError(
            f"key {key!r}: unknown section {section!r}; allowed: " + ", ".join(sections)
        )
    names = {f.name for f in dataclasses.fields(sections[section])}
    if name not in names:
        raise ConfigError(
            f"unknown key {section}.{name}; allowed keys in [{section}]: " + ", ".join(sorted(names))
        )
    return section, name


def _split_form(key) -> tuple[str, str]:
    if not isinstance(key, str):
        raise ConfigError(f"a key must be 'section.key', got {key!r}")
    sep = "." if "." in key else "__"
    parts = key.split(sep)
    if len(parts) != 2 or not all(parts):
        raise ConfigError(f"key {key!r}: must be 'section.key', e.g. 'asmc.K_d'")
    return parts[0], parts[1]


def check_timing(sim, dob, max_samples: float) -> None:
    """Rules that tie the run and the observer to the control period T (MODEL.md)."""
    T = sim.T
    if sim.t_final < T:
        raise ConfigError(f"sim.t_final = {sim.t_final!r}: must be >= sim.T = {T!r}")
    if sim.t_final / T > max_samples:
        raise ConfigError(
            f"sim.t_final / sim.T = {sim.t_final / T:.3g}: must be <= {max_samples:.0e} samples"
        )
    if dob.enabled and dob.tau_c < 2.0 * T:
        raise ConfigError(
            f"dob.tau_c = {dob.tau_c!r}: must be >= 2 sim.T = {2.0 * T!r} "
            "(a Q filter as fast as the sampling is no observer, MODEL.md)"
        )


class ConfigBase:
    """A configuration made of frozen sections (class attribute ``SECTIONS``: name -> section class):
    the dict, TOML and override machinery shared by the 1-DOF :class:`Config` and the n-DOF
    ``uwteleop.ndof.NdofConfig``."""

    SECTIONS: dict = {}

    @classmethod
    def split_key(cls, key: str) -> tuple[str, str]:
        return split_key(key, cls.SECTIONS)

    @classmethod
    def _check_tables(cls, d) -> None:
        if not isinstance(d, dict):
            raise ConfigError(f"a configuration must be a table of sections, got {type(d).__name__}")
        for name, keys in d.items():
            if name not in cls.SECTIONS:
                raise ConfigError(
                    f"unknown section [{name}]; allowed: " + ", ".join(f"[{s}]" for s in cls.SECTIONS)
                )
            if not isinstance(keys, dict):
                raise ConfigError(f"[{name}] must be a table of keys, got {keys!r}")

    @classmethod
    def from_dict(cls, d: dict):
        cls._check_tables(d)
        return cls(**{n: c.from_dict(d.get(n, {})) for n, c in cls.SECTIONS.items()})

    def to_dict(self) -> dict:
        return {n: getattr(self, n).to_dict() for n in self.SECTIONS}

    def to_toml(self) -> str:
        return tomli_w.dumps(self.to_dict())

    @classmethod
    def from_toml(cls, path: str | Path, base=None):
        """Read a TOML file; keys it does not set keep their value in ``base`` (default: defaults)."""
        return (base or cls()).merged(read_toml(path, "config file"))

    def merged(self, d: dict):
        """A copy with the sections/keys of the nested dict ``d`` replaced."""
        self._check_tables(d)
        full = self.to_dict()
        for name, keys in d.items():
            full[name].update(keys)
        return type(self).from_dict(full)

    def with_overrides(self, overrides: dict[str, Any]):
        """A copy with dotted keys replaced: ``{"asmc.K_d": 50.0, "sim.T": 5e-4}``."""
        nested: dict[str, dict] = {}
        for key, value in (overrides or {}).items():
            section, name = self.split_key(key)
            nested.setdefault(section, {})[name] = value
        return self.merged(nested)

    def get(self, key: str):
        section, name = self.split_key(key)
        return getattr(getattr(self, section), name)

    @classmethod
    def keys(cls) -> list[str]:
        """Every dotted key, in section order."""
        return [f"{s}.{f.name}" for s, c in cls.SECTIONS.items() for f in dataclasses.fields(c)]

    @classmethod
    def describe(cls, key: str) -> dict:
        """Unit, doc and allowed range of a dotted key."""
        section, name = cls.split_key(key)
        f = next(f for f in dataclasses.fields(cls.SECTIONS[section]) if f.name == name)
        return dict(f.metadata) | {"default": f.default}


@dataclass(frozen=True)
class Config(ConfigBase):
    """The whole 1-DOF set-up: one frozen section per block of the loop."""

    SECTIONS = _SECTIONS

    operator: OperatorParams = field(default_factory=OperatorParams)
    master: MasterParams = field(default_factory=MasterParams)
    dob: DOBParams = field(default_factory=DOBParams)
    slave: SlaveParams = field(default_factory=SlaveParams)
    environment: EnvironmentParams = field(default_factory=EnvironmentParams)
    asmc: ASMCParams = field(default_factory=ASMCParams)
    sim: SimParams = field(default_factory=SimParams)

    def __post_init__(self):
        self._check_across_sections()

    # -- cross-field rules (MODEL.md) -------------------------------------------------------------
    def _check_across_sections(self) -> None:
        check_timing(self.sim, self.dob, max_samples=5.0e7)
        limit = self.boundary_layer_gain_limit()
        gain = self.asmc.K_d + max(self.asmc.eta_hat0[0], 1e-300) / self.asmc.eps
        if gain > limit:
            warnings.warn(
                f"asmc.eps = {self.asmc.eps!r}: the loop gain inside the boundary layer, K_d + eta1/eps = "
                f"{gain:.4g} N s/m, exceeds the discrete stability limit 2 m_min / T = {limit:.4g} "
                "(MODEL.md); expect chattering at the sample rate",
                stacklevel=3,
            )

    def boundary_layer_gain_limit(self) -> float:
        """Largest K_d + eta/eps the sampled slave loop tolerates: T (K_d + eta/eps) / m_min < 2.

        MODEL.md, "Slave controller": inside the boundary layer the switching term is a gain eta/eps.
        """
        m_min = self.slave.m_s + (self.environment.m_e if self.environment.enabled else 0.0)
        return 2.0 * m_min / self.sim.T


def parse_assignment(text: str) -> tuple[str, Any]:
    """``"asmc.K_d=50"`` -> ``("asmc.K_d", 50)``.  The value is read as a TOML value (numbers, true/false,
    arrays, quoted strings); a bare word is taken as a string (``slave.disturbance=damping``)."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: must be section.key=value, e.g. asmc.K_d=50")
    key, raw = text.split("=", 1)
    key, raw = key.strip(), raw.strip()
    _split_form(key)                  # its section and key are checked by the configuration it sets
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        low = raw.lower()
        if low in ("nan", "+nan", "-nan", "inf", "+inf", "-inf"):
            value = float(low)
        else:
            value = raw
    return key, value
