"""The 1-DOF teleoperator as the composition of its blocks (Sec. 6 of the paper).

:class:`Config` holds one frozen section per block, in the order of the block diagram, and the
engine's settings; :func:`pack` turns it into the blocks' compiled vectors and :func:`initial_state`
into their states at t = 0.  Registering a new block means adding its section(s) here and its vectors
to :class:`Packed` / :class:`State`.

    [operator] [master] [dob] [channel] [slave] [environment] [asmc] [sim]
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from .blocks.channel import (N_BWD, N_FWD, ChannelParams, channel_state0, link_samples, pack_channel,
                             ring_sizes, schedule)
from .blocks.environment import EnvironmentParams, pack_environment
from .blocks.master import (DOBParams, MasterParams, master_state0, pack_master_controller,
                            pack_master_device)
from .blocks.operator import OperatorParams, pack_operator
from .blocks.slave import (ASMCParams, SlaveParams, asmc_state0, boundary_layer_gain_limit, check_leakage,
                           boundary_layer_message, pack_asmc, pack_slave_arm)
from .config.base import ConfigBase, check_timing, checked_sections
from .engine.settings import SimParams

__all__ = ["Config", "Packed", "State", "Link", "pack", "initial_state", "link", "SECTIONS"]

SECTIONS = {
    "operator": OperatorParams,
    "master": MasterParams,
    "dob": DOBParams,
    "channel": ChannelParams,
    "slave": SlaveParams,
    "environment": EnvironmentParams,
    "asmc": ASMCParams,
    "sim": SimParams,
}

# the longest run a Config allows: 5e7 samples (a 10 s run at 1 ms has 1e4)
MAX_SAMPLES = 5.0e7


@checked_sections
@dataclass(frozen=True)
class Config(ConfigBase):
    """The whole 1-DOF set-up: one frozen section per block of the loop."""

    SECTIONS = SECTIONS

    operator: OperatorParams = field(default_factory=OperatorParams)
    master: MasterParams = field(default_factory=MasterParams)
    dob: DOBParams = field(default_factory=DOBParams)
    channel: ChannelParams = field(default_factory=ChannelParams)
    slave: SlaveParams = field(default_factory=SlaveParams)
    environment: EnvironmentParams = field(default_factory=EnvironmentParams)
    asmc: ASMCParams = field(default_factory=ASMCParams)
    sim: SimParams = field(default_factory=SimParams)

    def __post_init__(self):
        self._check_across_sections()

    # -- cross-field rules (MODEL.md) -------------------------------------------------------------
    def _check_across_sections(self) -> None:
        check_timing(self.sim, self.dob, max_samples=MAX_SAMPLES)
        link_samples(self.channel, self.sim.T)          # the link's rate against the period
        check_leakage(self.asmc, self.sim.T, self.asmc.Gamma)
        limit = self.boundary_layer_gain_limit()
        gain = self.asmc.K_d + max(self.asmc.eta_hat0[0], 1e-300) / self.asmc.eps
        if gain > limit:
            warnings.warn(
                f"asmc.eps = {self.asmc.eps!r}: "
                + boundary_layer_message("the loop gain inside the boundary layer, K_d + eta1/eps", gain,
                                         limit),
                stacklevel=3,
            )

    def boundary_layer_gain_limit(self) -> float:
        """Largest K_d + eta/eps the sampled slave loop tolerates
        (:func:`uwteleop.blocks.slave.boundary_layer_gain_limit`) with the smallest mass the slave
        moves, m_s (+ m_e of an object)."""
        return boundary_layer_gain_limit(self.slave_mass_min(), self.sim.T)

    def slave_mass_min(self) -> float:
        """The smallest mass the slave moves [kg]: m_s (+ m_e of an object)."""
        return self.slave.m_s + (self.environment.m_e if self.environment.enabled else 0.0)


@dataclass(frozen=True)
class Packed:
    """The blocks' compiled parameter vectors of one Config (each 1-D float64; layouts in the blocks)."""

    po: np.ndarray      # operator (hand impedance), blocks.operator.PO_*
    pm: np.ndarray      # master device, blocks.master.PM_*
    ps: np.ndarray      # slave arm, blocks.slave.PS_*
    pe: np.ndarray      # environment, blocks.environment.PE_*
    km: np.ndarray      # master controller (DOB + force reflection), blocks.master.KM_*
    ks: np.ndarray      # slave controller (ASMC), blocks.slave.KS_*
    kc: np.ndarray      # channel and its passivity layer, blocks.channel.KC_*
    grid: np.ndarray    # engine: [T, h, state_limit], engine.step.G_*


@dataclass(frozen=True)
class State:
    """The states at t = 0: plant x = [x_m, v_m, x_s, v_s], master controller zm, slave controller zs,
    channel zc."""

    x: np.ndarray
    zm: np.ndarray
    zs: np.ndarray
    zc: np.ndarray


@dataclass(frozen=True)
class Link:
    """The channel's arrays of one run: the send histories (R_f, N_FWD) and (R_b, N_BWD), and the
    schedule ((n + 1, 2) int64, or (0, 2) for a pure delay); blocks.channel."""

    ring_f: np.ndarray
    ring_b: np.ndarray
    sched: np.ndarray


def pack(cfg: Config) -> Packed:
    """Every block's vector of ``cfg``."""
    from .engine.step import pack_grid

    T = cfg.sim.T
    return Packed(
        po=pack_operator(cfg.operator),
        pm=pack_master_device(cfg.operator, cfg.master),
        ps=pack_slave_arm(cfg.slave),
        pe=pack_environment(cfg.environment),
        km=pack_master_controller(cfg.dob, cfg.master.reflection, T, f_max=cfg.master.f_max),
        ks=pack_asmc(cfg.asmc, T, tau_max=cfg.slave.tau_max, m_min=cfg.slave_mass_min()),
        kc=pack_channel(cfg.channel, T),
        grid=pack_grid(cfg.sim),
    )


def initial_state(cfg: Config) -> State:
    """Plant at (x0, v0) of master and slave; DOB at rest at the master's x0 (a constant q_m passes
    through Q Z_m^q as 0); alpha_hat(0), eta_hat(0); the regressor filters and the reference filter at
    the initial state (a bumpless start, :func:`uwteleop.blocks.slave.asmc_restart`)."""
    return State(
        x=np.array([cfg.master.x0, cfg.master.v0, cfg.slave.x0, cfg.slave.v0]),
        zm=master_state0(cfg.dob, cfg.sim.T, cfg.master.x0),
        zs=asmc_state0(cfg.asmc, pack_asmc(cfg.asmc, cfg.sim.T, m_min=cfg.slave_mass_min()),
                       cfg.slave.x0, cfg.slave.v0, cfg.master.x0, cfg.master.v0),
        zc=channel_state0(cfg.master.x0, cfg.master.v0),
    )


def link(cfg: Config, n_samples: int) -> Link:
    """The channel's send histories and schedule for a run of n_samples periods."""
    r_f, r_b = ring_sizes(cfg.channel, cfg.sim.T)
    return Link(ring_f=np.zeros((r_f, N_FWD)), ring_b=np.zeros((r_b, N_BWD)),
                sched=schedule(cfg.channel, cfg.sim.T, n_samples, cfg.sim.seed))
