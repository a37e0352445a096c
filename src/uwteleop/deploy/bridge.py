"""``uwteleop serve master | slave``: one site controller, its device and a UDP socket, at 1 / T Hz.

    uwteleop serve slave  --listen 127.0.0.1:9870  --plant sim  --scenario contact --duration 5 --out s/
    uwteleop serve master --connect 127.0.0.1:9870 --device sim --scenario contact --duration 5 --out m/

The scenario can be of either family: a 1-DOF one (``contact``: :class:`~.site.MasterController`,
:class:`~.site.SlaveController` and the 1-DOF devices) or an n-DOF one (``--scenario alpha3-contact``:
:class:`~.ndof_site.NdofMasterController`, :class:`~.ndof_site.NdofSlaveController` and the n-DOF
devices of :mod:`uwteleop.deploy.devices`).  Both sites must run the same family and number of joints:
the master's hellos say which (their ``n`` and the n-DOF flag of :mod:`uwteleop.deploy.wire`); a slave
that gets a hello of another family answers with a hello of its own and stops, and each site says so in
one line (``scenario family mismatch: ...``, exit code 2).

Start-up: each site warms its compiled code up first (seconds; minutes on a cold compile cache), and
meanwhile tells the peer it is there (:class:`_Announcer`: the settings datagram), so that ``--wait``
counts only silence: a peer still warming up is waited for.  The slave binds and waits (``--wait`` s)
for the master's hello (a message with sequence number 0); it then starts its loop and answers every
period.  The master sends hellos every 10 ms
until the slave's first message *without* the fault flag, then starts its loop.  Each loop period:
wait for the deadline (sleep, then spin the last ``--spin`` us), drain the socket into the controller
(``receive``; at most :data:`RECV_MAX` datagrams), read the device, ``update``, write the command,
send the message, log.  A period whose work ends after the next deadline skips to the first
deadline ahead (never a burst of back-to-back periods); the skipped deadlines count as missed.  The controller
sees the loop's clock (wall time since its start); the simulated devices advance one period per write.

Faults are printed as they happen (``<site>: fault at t = ... s: <cause>``) and logged per sample.
Reset after a fault: send SIGUSR1 to the process (``kill -USR1 PID``); the controller resets at the
next period.  A slave that lost its master holds; restart the master (it waits in its start-up until
the slave's messages carry no fault flag), then reset the slave: the two resynchronise, bumplessly
(each controller restarts from its device's measurement, the slave keeps its estimates:
docs/deployment.md, "Start, reset and the safe ramp").

Outputs (``--out DIR``): ``trajectory.csv`` (one row per period: t, measurements, the peer's values
used, the command, the fault code of :mod:`uwteleop.deploy.safety`, the loop's actual period and
the sample's compute time; n DOF: one column per joint or task axis, ``q_s_0 .. q_s_{n-1}``) and
``metrics.json`` (tracking or force error over the link -- n DOF: of the task-space vectors, as the
n-DOF simulator's metrics --, the simulator's errors for the same scenario and duration, loop period
p50/p99/max, missed deadlines, messages sent/received/dropped/rejected/lost, the fault events).
The trajectory is streamed while the loop runs (:class:`_Stream`: every 0.5 s from a thread), so that a
crash or ``kill -9`` leaves every row up to the last half second; a clean end replaces it with the
complete log.

A device's own fault (a real arm's link: :mod:`uwteleop.deploy.reach`) ends the loop: the device is
stopped (left safe), the outputs of the periods run are written (the fault in ``faults``), and the
command exits with the device's line, code 2.

Exit codes: 0 the run completed (faults included: they are in the outputs), 2 a usage or start-up
error (port in use, unreachable or silent peer, a peer that sends junk or another wire version, a peer
that runs another scenario family or number of joints, limits <= 0), each one line.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import signal
import socket
import sys
import threading
import time
from pathlib import Path

import numpy as np

from ..errors import ConfigError, UwteleopError
from . import safety as Z
from . import wire as W
from .session import load_key, parse_settings, settings_message, settings_mismatch
from .devices import DEVICES, NDOF_DEVICES, NDOF_PLANTS, PLANTS
from .site import YM_F_S, YS_V_M, YS_X_M, YS_XM_NEW, MasterController, SlaveController

__all__ = ["add_subcommand", "parse_address", "run_master", "run_slave"]

HELLO_INTERVAL = 0.01         # s between the master's start-up hellos
ANNOUNCE_EVERY = 0.25         # s between a warming site's settings datagrams (_Announcer)
# the settings both sites must agree on, beside sim.T, the family and n (_Family.settings)
AGREED_CHANNEL = ("passivity", "b_wave", "wave_filter", "tdpa_v_floor", "tdpa_b_max", "tdpa_drift_gain",
                  "tdpa_reserve", "wave_drift_gain",
                  "a_filter", "rate", "jitter_buffer", "mmt_memory", "mmt_f_contact", "mmt_settle",
                  "mmt_surface_rate", "mmt_f_max", "mmt_k_max", "mmt_b_max")
AGREED_1DOF = ("master.x0", "master.v0")
AGREED_NDOF = ("arm.slave", "arm.master", "master.k_pos", "master.k_force", "master.mapping", "pose.master",
               "pose.length", "pose.k_rot", "pose.k_torque", "pose.clutch", "pose.tip", "pose.op_rot")
MAX_DATAGRAM = 2048
RECV_MAX = 32                 # datagrams a period takes from the socket at most (the peer sends one)
ANSWER_EVERY = 0.5            # s between two answers to a master of another family at one address

MASTER_COLUMNS = ("t", "x_m", "v_m", "a_m", "f_h", "f_s", "u_m", "fault", "period", "compute")
SLAVE_COLUMNS = ("t", "x_s", "v_s", "f_s", "x_m", "v_m", "tau_s", "fault", "period", "compute")
# n DOF: each name one column per joint (q, v, a, u_m, tau_s) or task axis (f_h, f_s, x_m, x_s, x_d)
NDOF_MASTER_FIELDS = ("q_m", "v_m", "a_m", "f_h", "x_m", "f_s", "u_m")
NDOF_SLAVE_FIELDS = ("q_s", "v_s", "f_s", "x_s", "x_d", "tau_s")


def parse_address(text: str, option: str) -> tuple[str, int]:
    """``"127.0.0.1:9870"`` -> ("127.0.0.1", 9870); ConfigError naming the option otherwise."""
    host, sep, port = str(text).rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"{option} {text!r}: must be HOST:PORT with PORT in 1..65535")
    return host, int(port)


class _Signals:
    """SIGUSR1 -> reset at the next period; SIGTERM / SIGINT -> stop after this period."""

    def __init__(self):
        self.reset = False
        self.stop = False
        self._old = {}

    def install(self) -> None:
        for num, fn in ((signal.SIGUSR1, self._on_reset), (signal.SIGTERM, self._on_stop),
                        (signal.SIGINT, self._on_stop)):
            self._old[num] = signal.signal(num, fn)

    def restore(self) -> None:
        """The handlers from before :meth:`install` (``serve`` called in-process leaves none behind)."""
        for num, fn in self._old.items():
            signal.signal(num, fn)
        self._old.clear()

    def _on_reset(self, *_):
        self.reset = True

    def _on_stop(self, *_):
        self.stop = True


def _say(site: str, text: str) -> None:
    print(f"{site}: {text}", file=sys.stderr, flush=True)


# --------------------------------------------------------------------------------------------------
# The two families: what differs between a 1-DOF and an n-DOF site (controller, device, hello, log)
# --------------------------------------------------------------------------------------------------
def _family_text(n: int, ndof: bool) -> str:
    return f"an n-DOF scenario with {n} joint{'s' if n != 1 else ''}" if ndof else "a 1-DOF scenario"


class _Family:
    """One site of one family: its controller, device, log layout, errors and the simulator's."""

    ndof = False

    def __init__(self, site: str, cfg, limits, device_name: str, n_samples: int, scenario: str, key=None):
        self.site, self.cfg, self.limits, self.scenario = site, cfg, limits, scenario
        self.key = key
        self.n_samples = n_samples
        self.is_slave = site == "slave"
        self.device_name = device_name
        self.kind_out = W.KIND_S2M if self.is_slave else W.KIND_M2S
        self.kind_in = W.KIND_M2S if self.is_slave else W.KIND_S2M
        self.device_options: dict = {}      # a real device's (--arm for --plant alpha5)
        self.device = None
        self.device_error: UwteleopError | None = None    # the device's own fault that ended the loop

    def _device_class(self, registry: dict):
        try:
            return registry[self.device_name]
        except KeyError:
            opt = "--plant" if self.is_slave else "--device"
            raise ConfigError(f"{opt} {self.device_name!r}: not a device for {self.text} (these are: "
                              f"{', '.join(sorted(registry))})") from None

    # -- the handshake ------------------------------------------------------------------------------
    @property
    def text(self) -> str:
        return _family_text(self.n, self.ndof)

    link = None                 # the controller's session (:class:`~.session.Link`), once built

    def hello(self) -> bytes:
        """This site's start-up hello: sequence number 0, its kind, n and family flag, no fault; of the
        controller's session (authenticated with its key) once it is built."""
        if self.link is not None:
            return self.link.encode(0, 0.0, W.FLAG_NDOF if self.ndof else 0, [0.0] * self.link.out.n_values)
        codec = W.Codec(self.kind_out, self.n)
        return codec.encode(0, 0.0, W.FLAG_NDOF if self.ndof else 0, *([0.0] * codec.n_values))

    def mismatch(self, data) -> str | None:
        """The peer's family, if ``data`` is a well-formed message of the peer's kind of another
        family or number of joints (a hello says its family; a later message only its n); else None."""
        h = W.header(data)
        if h is None or h[0] != W.WIRE_VERSION or h[1] != self.kind_in:
            return None
        _, _, n, flags, seq = h
        ndof = bool(flags & W.FLAG_NDOF) if seq == 0 else n > 1
        if n != self.n or (seq == 0 and ndof != self.ndof):
            return _family_text(n, ndof)
        return None

    def settings(self) -> dict:
        """The settings both sites must agree on (the bridge's start-up exchange,
        :func:`~.session.settings_message`): the period, the channel's passivity layer and its parameters
        and, per family, what the slave's reference takes from the master's configuration."""
        if getattr(self, "_settings", None) is not None:
            return dict(self._settings)
        keys = ("sim.T", *(f"channel.{k}" for k in AGREED_CHANNEL),
                *(AGREED_NDOF if self.ndof else AGREED_1DOF))
        out = self._settings = {"family": "ndof" if self.ndof else "1dof", "n": self.n}
        for key in keys:
            try:
                value = self.cfg.get(key)
            except (KeyError, AttributeError, ConfigError):
                continue
            out[key] = np.asarray(value).tolist() if isinstance(value, (tuple, list, np.ndarray)) else value
        return dict(out)

    def settings_message(self) -> bytes:
        return settings_message(self.settings(), self.link.session if self.link else 0, self.key)

    def mismatch_error(self, peer_text: str, addr) -> UwteleopError:
        peer = "master" if self.is_slave else "slave"
        return UwteleopError(
            f"scenario family mismatch: the {peer} at {addr[0]}:{addr[1]} runs {peer_text}, this "
            f"{self.site} {self.text} (--scenario {self.scenario}); both sites need the same family "
            "and number of joints")

    def fault_code(self) -> int:
        raise NotImplementedError

    # -- the operator-to-arm error, aligned by device sample (the slave) ---------------------------
    _x_sent = None

    def note_received(self, ctl) -> None:
        """The obeyed message's master sample index j = seq - 1 and its x_m, into the table of the
        master's positions by sample (the slave's loop; made at the first message)."""
        if self._x_sent is None:
            self._x_sent = np.full((self.n_samples, self.n if self.ndof else 1), np.nan)
        j = ctl._link.seq_in - 1
        if 0 <= j < self._x_sent.shape[0]:
            self._x_sent[j] = self.sent_position(ctl)

    def operator_to_arm(self, log: np.ndarray) -> dict:
        """The tracking error against the master's position *at the same device sample* (x_m(k) as the
        master sent it from its sample k, whenever it arrived), over the samples without fault that have
        it: what the simulator's ``rms_pos_error`` measures.  The received-reference error
        (``rms_pos_error``) hides the link's delay; this one includes it."""
        x_sent = self._x_sent
        if x_sent is None or not self.is_slave:
            return dict(rms=math.nan, max=math.nan, samples=0)
        k = min(x_sent.shape[0], log.shape[0])
        ok = (log[:k, self.fault_col] == 0) & np.all(np.isfinite(x_sent[:k]), axis=1)
        e = self.aligned_error(log[:k][ok], x_sent[:k][ok])
        return dict(rms=_rms(e), max=float(e.max()) if e.size else math.nan, samples=int(ok.sum()))

    def finish(self, log: np.ndarray) -> None:
        """Complete the log after the loop (the n-DOF sites defer their per-joint columns)."""
        self.fill_rows(log, 0, log.shape[0])

    def fill_rows(self, log: np.ndarray, start: int, stop: int) -> None:
        """Complete the rows start .. stop - 1 of the log (the loop has written them): nothing to do for
        1 DOF; n DOF: the per-joint and task-space columns (:meth:`_Ndof.bind`)."""
        return None


class _OneDof(_Family):
    """The 1-DOF sites (:mod:`uwteleop.deploy.site`) and devices (``DEVICES``, ``PLANTS``)."""

    ndof = False
    n = 1

    def __init__(self, *args):
        super().__init__(*args)
        self.columns = SLAVE_COLUMNS if self.is_slave else MASTER_COLUMNS
        self.device_cls = self._device_class(PLANTS if self.is_slave else DEVICES)
        self.fault_col = 7

    def build(self):
        """(controller, device)."""
        cls = SlaveController if self.is_slave else MasterController
        ctl = cls(self.cfg, self.limits, key=self.key)
        self.link = ctl._link
        return ctl, self.device_cls(self.cfg, self.n_samples)

    def warm_up(self) -> None:
        _warm_up(self.site, self.cfg, self.limits, self.device_cls, 2)

    def bind(self, ctl, dev):
        """The per-period step(t) -> message and log(row) of this site (closures over its objects)."""
        self.ctl = ctl
        read, write, update, y = dev.read, dev.write, ctl.update, ctl._y
        last = [None]
        if self.is_slave:
            def step(t):
                x, v, f = read()
                cmd, out = update(t, x, v, f, None)
                write(cmd)
                last[0] = (t, x, v, f, cmd)
                return out

            def log(row):
                row[0], row[1], row[2], row[3], row[6] = last[0]
                row[4], row[5] = y[YS_X_M], y[YS_V_M]            # x_m, v_m: the slave's reference used
        else:
            def step(t):
                x, v, f, a = read()
                cmd, out = update(t, x, v, f, None, a)
                write(cmd)
                last[0] = (t, x, v, a, f, cmd)
                return out

            def log(row):
                row[0], row[1], row[2], row[3], row[4], row[6] = last[0]
                row[5] = y[YM_F_S]                                 # f_s the master reflected
        return step, log

    def fault_code(self) -> int:
        return int(self.ctl._s[Z.S_FAULT])

    def sent_position(self, ctl):
        return ctl._y[YS_XM_NEW]

    def aligned_error(self, rows, x_sent):
        return np.abs(x_sent[:, 0] - rows[:, 1])           # x_m(k) - x_s(k)

    def errors(self, log: np.ndarray) -> dict:
        ok = log[:, self.fault_col] == 0
        if self.is_slave:
            e = log[ok, 4] - log[ok, 1]
            return dict(rms_pos_error=_rms(e), max_pos_error=float(np.abs(e).max()) if e.size else math.nan)
        e = log[ok, 4] - log[ok, 5]
        return dict(rms_force_error=_rms(e), max_force_error=float(np.abs(e).max()) if e.size else math.nan)

    def simulate(self, cfg):
        from ..engine.single import simulate_config
        return simulate_config(cfg)

    def master_hello(self, dev) -> bytes:
        x_m, v_m, _, a_m = dev.read()
        return self.link.encode(0, 0.0, 0, [x_m, v_m, a_m, 0.0, 0.0])


def _snap(a):
    return a.copy() if isinstance(a, np.ndarray) else a


def _usable(a, n: int) -> bool:
    return isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == (n,) and \
        bool(np.all(np.isfinite(a)))


class _Ndof(_Family):
    """The n-DOF sites (:mod:`uwteleop.deploy.ndof_site`) and devices (``NDOF_DEVICES``,
    ``NDOF_PLANTS``): measurements and commands arrays of shape (n,)."""

    ndof = True

    def __init__(self, *args):
        super().__init__(*args)
        from .ndof_site import NdofMasterController, NdofSlaveController

        self.ctl_cls = NdofSlaveController if self.is_slave else NdofMasterController
        self._first = self.ctl_cls(self.cfg, self.limits, key=self.key)   # its Setup: n, the arm's joints
        self.n = n = self._first.n
        self.device_cls = self._device_class(NDOF_PLANTS if self.is_slave else NDOF_DEVICES)
        fields = NDOF_SLAVE_FIELDS if self.is_slave else NDOF_MASTER_FIELDS
        self.columns = ("t", *(f"{f}_{i}" for f in fields for i in range(n)), "fault", "period", "compute")
        self.fault_col = 1 + len(fields) * n

    def build(self):
        ctl, self._first = self._first or self.ctl_cls(self.cfg, self.limits, key=self.key), None
        self.link = ctl._link
        dev = self.device = self.device_cls(self.cfg, self.n_samples, **self.device_options)
        if getattr(dev, "n", self.n) != self.n:
            raise UwteleopError(f"--{'plant' if self.is_slave else 'device'} {self.device_name}: a device "
                                f"of n = {dev.n} joints for {self.text}")
        return ctl, dev

    def warm_up(self) -> None:
        """Load the compiled kernels of the site, its device and the kinematics before the loop starts."""
        from ..ndof.rbd import pack_chain, tool_kinematics

        ctl = self.ctl_cls(self.cfg, self.limits).activate()
        # a real arm (``hardware``) is not commanded before the loop: the controller alone, at q0
        dev = None if getattr(self.device_cls, "hardware", False) else self.device_cls(self.cfg, 2)
        if self.is_slave:
            if dev is None:
                q, v, f = ctl.S.q_s0.copy(), np.zeros(self.n), np.zeros(self.n)
            else:
                q, v, f = dev.read()
            cmd, _ = ctl.update(0.0, q, v, f, None)
            arm = ctl.S.slave_nom
        else:
            q, v, f, a = dev.read()
            cmd, _ = ctl.update(0.0, q, v, f, None, a)
            arm = ctl.S.master_nom
        if dev is not None:
            dev.write(cmd)
        ctl.receive(b"")
        tool_kinematics(pack_chain(arm), q, v)

    def bind(self, ctl, dev):
        from ..ndof.rbd import pack_chain, tool_kinematics

        self.ctl = ctl
        n, S = self.n, ctl.S
        read, write, update = dev.read, dev.write, ctl.update
        chain = pack_chain(S.slave_nom if self.is_slave else S.master_nom)
        nan = np.full(n, np.nan)

        def task(q, v):           # the task-space position of the nominal model (the controller's)
            return tool_kinematics(chain, q, v)[0] if _usable(q, n) and _usable(v, n) else nan

        def cols(a):
            return a if _usable(a, n) else nan
        last = [None]
        rows = self._rows = []    # the loop keeps each period's arrays; finish() writes the log after
        if self.is_slave:
            def step(t):
                q, v, f = read()
                cmd, out = update(t, q, v, f, None)
                write(cmd)
                last[0] = (t, q, v, f, cmd)
                return out

            def log(row):              # copies: a device may fill the same buffers every period
                t, q, v, f, cmd = last[0]
                rows.append((t, _snap(q), _snap(v), _snap(f), _snap(cmd), ctl.x_d.copy()))

            def fill(log, start, stop):
                # x_d: the reference the ASMC used, x_s0 + k_pos (x_m - x_m0), or the reference filter's
                # after a (re)start until it has caught up (ndof_site)
                for row, (t, q, v, f, cmd, x_d) in zip(log[start:stop], rows[start:stop], strict=True):
                    row[0] = t
                    row[1:1 + 6 * n] = np.concatenate([cols(q), cols(v), cols(f), task(q, v), x_d,
                                                       cols(cmd)])
        else:
            def step(t):
                q, v, f, a = read()
                cmd, out = update(t, q, v, f, None, a)
                write(cmd)
                last[0] = (t, q, v, f, a, cmd)
                return out

            def log(row):
                t, q, v, f, a, cmd = last[0]
                rows.append((t, _snap(q), _snap(v), _snap(f), _snap(a), _snap(cmd), ctl._f_s.copy()))

            def fill(log, start, stop):
                for row, (t, q, v, f, a, cmd, f_s) in zip(log[start:stop], rows[start:stop], strict=True):
                    row[0] = t
                    row[1:1 + 7 * n] = np.concatenate([cols(q), cols(v), cols(a), cols(f), task(q, v),
                                                       f_s, cols(cmd)])
        self.fill_rows = fill
        return step, log

    def fault_code(self) -> int:
        f = self.ctl._fault
        return 0 if f is None else int(f[0])

    def _block(self, log, name):
        i = 1 + (NDOF_SLAVE_FIELDS if self.is_slave else NDOF_MASTER_FIELDS).index(name) * self.n
        return log[:, i:i + self.n]

    def sent_position(self, ctl):
        return ctl._new[:self.n]                          # the master's task position x_m

    def aligned_error(self, rows, x_sent):
        S = self.ctl.S
        x_d = S.x_s0 + self.cfg.master.k_pos * (x_sent - S.x_m0)   # the slave's reference of eq. (16)
        i = 1 + NDOF_SLAVE_FIELDS.index("x_s") * self.n
        return np.linalg.norm(x_d - rows[:, i:i + self.n], axis=1)

    def errors(self, log: np.ndarray) -> dict:
        """The n-DOF simulator's error norms (uwteleop.ndof.engine.compute_metrics): |x_d - x_s| and
        |f_h - k_force f_s| of the task-space vectors, over the samples without fault."""
        ok = log[:, self.fault_col] == 0
        b = self._block
        if self.is_slave:
            e = np.linalg.norm(b(log, "x_d")[ok] - b(log, "x_s")[ok], axis=1)
            return dict(rms_pos_error=_rms(e), max_pos_error=float(e.max()) if e.size else math.nan)
        e = np.linalg.norm(b(log, "f_h")[ok] - self.cfg.master.k_force * b(log, "f_s")[ok], axis=1)
        return dict(rms_force_error=_rms(e), max_force_error=float(e.max()) if e.size else math.nan)

    def simulate(self, cfg):
        from ..ndof.engine import simulate_config
        return simulate_config(cfg)

    def master_hello(self, dev) -> bytes:
        return self.hello()


def _family(site: str, cfg, limits, device_name: str, n_samples: int, scenario: str, key=None) -> _Family:
    from ..config.kinds import kind_of

    kind = kind_of(cfg)
    if kind == "1dof":
        return _OneDof(site, cfg, limits, device_name, n_samples, scenario, key)
    if kind == "ndof":
        return _Ndof(site, cfg, limits, device_name, n_samples, scenario, key)
    raise ConfigError(f"--scenario {scenario}: a {kind} scenario; serve runs 1-DOF and n-DOF ones")


# --------------------------------------------------------------------------------------------------
# start-up
# --------------------------------------------------------------------------------------------------
def _refuse(data, addr, link, junk: list) -> None:
    """A start-up packet that is not a valid message: a version mismatch stops at once, junk counts."""
    version = W.peer_version(data)
    if version is not None and version != W.WIRE_VERSION:
        raise UwteleopError(f"peer {addr[0]}:{addr[1]} speaks wire-format version {version}; this site "
                            f"speaks version {W.WIRE_VERSION}")
    junk[0] += 1
    r = link.inc.check(data)
    junk[1] = W.REJECT_REASONS[r if r != W.R_OK else W.R_TAG]


def _open_socket(bind=None, connect=None) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        if bind is not None:
            sock.bind(bind)
        if connect is not None:
            sock.connect(connect)
    except OSError as exc:
        sock.close()
        host, port = bind if bind is not None else connect
        where = f"{'--listen' if bind is not None else '--connect'} {host}:{port}"
        if exc.errno == errno.EADDRINUSE:
            raise UwteleopError(f"{where}: address already in use") from None
        raise UwteleopError(f"{where}: {exc.strerror or exc}") from None
    sock.setblocking(False)
    return sock


_SETTINGS_KIND = bytes((W.KIND_SETTINGS,))


def _remember(answered: dict, addr, when: float) -> None:
    """When ``addr`` was answered (a bounded table: a flood from many addresses cannot grow it)."""
    if len(answered) >= 64:
        answered.clear()
    answered[addr] = when


def _send_thrice(sock, msg: bytes, addr) -> None:
    """An answer at start-up, three times (UDP: a lost answer would leave the master guessing)."""
    for _ in range(3):
        try:
            sock.sendto(msg, addr)
        except OSError:
            break


def _answer_settings(sock, fam: _Family, addr) -> None:
    """This slave's settings to a master of other settings (so that it can name them too)."""
    _send_thrice(sock, fam.settings_message(), addr)


def _answer_mismatch(sock, fam: _Family, data, addr) -> str | None:
    """A master's message of another family: answer with this slave's hello (so that the master can
    name the mismatch too) and return the master's family; None for anything else."""
    peer = fam.mismatch(data)
    if peer is not None:
        _send_thrice(sock, fam.hello(), addr)
    return peer


def _settings_error(fam: _Family, theirs: dict, peer: str, addr) -> UwteleopError | None:
    """The start-up's error for a peer's settings ``theirs``, or None if they agree: another family or
    number of joints is named as such (``scenario family mismatch``), any other key by
    :func:`~.session.settings_mismatch`."""
    if theirs.get("family") in ("1dof", "ndof") and isinstance(theirs.get("n"), int) and \
            (theirs["family"] != ("ndof" if fam.ndof else "1dof") or theirs["n"] != fam.n):
        return fam.mismatch_error(_family_text(theirs["n"], theirs["family"] == "ndof"), addr)
    line = settings_mismatch(fam.settings(), theirs, f"this {fam.site}", f"the {peer} at {addr[0]}:{addr[1]}")
    return UwteleopError(line) if line is not None else None


class _Announcer:
    """While a site builds and warms its compiled code up (minutes on a cold cache), a thread that tells
    the peer it is there: the master sends its settings to the slave every :data:`ANNOUNCE_EVERY` s, the slave
    answers each master's settings with its own.  Each waiting site counts a peer's settings (that agree)
    as an answer (:func:`_wait_for_hello`, :func:`_wait_for_slave`: ``--wait`` is the silence allowed,
    not the warm-up's time), so that two sites started together on a cold cache find each other
    however long either compiles.  Settings that differ are found here too, before the warm-up ends:
    leaving the ``with`` block raises the mismatch (one line naming the keys or the family).  Only
    settings datagrams are sent; every datagram read here is one of the peer's start-up messages, which
    it repeats."""

    def __init__(self, sock, fam: _Family, peer=None):
        self.sock, self.fam, self.peer = sock, fam, peer
        self.message = fam.settings_message()
        self.mismatch: UwteleopError | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"uwteleop-{fam.site}-announcer", daemon=True)

    def __enter__(self) -> _Announcer:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        if exc[0] is None and self.mismatch is not None:
            raise self.mismatch

    def _run(self) -> None:
        answered: dict = {}                  # address -> when this slave last answered it
        next_send = 0.0
        while not self._stop.wait(0.005):
            now = time.monotonic()
            try:
                if self.peer is not None and now >= next_send:
                    self.sock.send(self.message)
                    next_send = now + ANNOUNCE_EVERY
                while True:
                    data, addr = self.sock.recvfrom(MAX_DATAGRAM)
                    self._heard(data, addr, now, answered)
            except (BlockingIOError, ConnectionRefusedError):
                continue                     # nothing (more) to read; no peer bound there yet
            except OSError:
                return                       # the socket is closed: the site is ending

    def _heard(self, data, addr, now: float, answered: dict) -> None:
        theirs = parse_settings(data, self.fam.key)
        if theirs is None:
            return
        error = _settings_error(self.fam, theirs, "slave" if self.peer is not None else "master", addr)
        if error is not None and self.mismatch is None:
            self.mismatch = error
        if self.peer is None and now - answered.get(addr, -math.inf) >= ANNOUNCE_EVERY:
            _remember(answered, addr, now)
            with contextlib.suppress(OSError):
                self.sock.sendto(self.message, addr)


def _build_announced(sock, fam: _Family, peer=None):
    """``fam.build()`` and ``fam.warm_up()`` (both compile: minutes on a cold cache) with the
    :class:`_Announcer` telling the peer this site is there; returns what ``build`` returns."""
    with _Announcer(sock, fam, peer):
        built = fam.build()
        fam.warm_up()
    return built


def _wait_for_hello(sock, link, wait: float, sig: _Signals, fam: _Family | None = None):
    """Slave start-up: (address, message) of the first valid master message within ``wait`` s (of this
    slave's family: else each site says so, see :func:`_answer_mismatch`; authentic with a key: the
    controller's :class:`~.session.Link` ``link`` checks it)."""
    junk = [0, ""]
    agreed = fam is None              # the master's settings heard and equal to this slave's
    hello = None
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline and not sig.stop:
        try:
            data, addr = sock.recvfrom(MAX_DATAGRAM)
        except BlockingIOError:
            time.sleep(0.001)
            continue
        if fam is not None:
            peer = _answer_mismatch(sock, fam, data, addr)
            if peer is not None:
                raise fam.mismatch_error(peer, addr)
            theirs = parse_settings(data, link.key)
            if theirs is not None:
                error = _settings_error(fam, theirs, "master", addr)
                if error is not None:
                    _answer_settings(sock, fam, addr)
                    raise error
                agreed = True
                deadline = time.monotonic() + wait        # a master that is there (still warming up)
                if hello is not None:
                    return hello
                continue
        if link.valid(data):
            if agreed:
                return addr, data
            hello = (addr, data)          # the settings come with the next hellos
            continue
        _refuse(data, addr, link, junk)
    if junk[0]:
        raise UwteleopError(f"the peer sent {junk[0]} packets that are not uwteleop master messages "
                            f"(last: {junk[1]}) and no valid one within --wait {wait:g} s")
    raise UwteleopError(f"no master connected within --wait {wait:g} s")


def _wait_for_slave(sock, peer, link, hello: bytes, wait: float, sig: _Signals,
                    fam: _Family | None = None):
    """Master start-up: hellos until the slave's first message without the fault flag; returns it.
    A slave of another family answers with its hello: the mismatch, named.  "Connection refused" (no
    socket bound there yet: a slave still starting, loading its arm) is retried until --wait; only
    then is it the error."""
    junk = [0, ""]
    settings = fam.settings_message() if fam is not None else None
    refused = -math.inf             # when a hello was last refused (no socket bound there)
    deadline = time.monotonic() + wait
    next_hello = 0.0
    draining = False                # after a refusal: read what is queued before the next hello
    where = f"{peer[0]}:{peer[1]}"
    while time.monotonic() < deadline and not sig.stop:
        now = time.monotonic()
        try:
            if now >= next_hello and not draining:
                sock.send(hello)
                if settings is not None:
                    sock.send(settings)
                next_hello = now + HELLO_INTERVAL
            data = sock.recv(MAX_DATAGRAM)
        except BlockingIOError:
            draining = False
            time.sleep(0.001)
            continue
        except ConnectionRefusedError:
            # the port's "unreachable" is reported once, before the datagrams queued: a slave that
            # answered and stopped (settings it refuses) left its answer there; each new hello would
            # bring a new refusal ahead of it
            refused = time.monotonic()
            draining = True
            continue
        except OSError as exc:
            raise UwteleopError(f"cannot reach the slave at {where}: {exc.strerror or exc}") from None
        if fam is not None:
            other = fam.mismatch(data)
            if other is not None:
                raise fam.mismatch_error(other, peer)
            theirs = parse_settings(data, link.key)
            if theirs is not None:
                error = _settings_error(fam, theirs, "slave", peer)
                if error is not None:
                    raise error
                deadline = time.monotonic() + wait        # a slave that is there (still warming up)
                continue
        if link.valid(data):
            flags, seq = link.inc.decode(data)[:2]
            if flags & W.FLAG_FAULT or seq == 0:
                continue            # the slave is in its fault state: wait for its reset
            return data
        _refuse(data, peer, link, junk)
    if junk[0]:
        raise UwteleopError(f"the peer at {where} sent {junk[0]} packets that are not uwteleop slave "
                            f"messages (last: {junk[1]}) and no valid one within --wait {wait:g} s")
    if time.monotonic() - refused < 3.0 * HELLO_INTERVAL + 0.5 and not sig.stop:   # still refused at the end
        raise UwteleopError(f"cannot reach the slave at {where}: connection refused "
                            "(is `uwteleop serve slave` running there?)")
    raise UwteleopError(f"no answer from a ready slave at {where} within --wait {wait:g} s")


def _warm_up(site: str, cfg, limits, device_cls, n: int) -> None:
    """Load the compiled kernels of the site, its device and the wire format before the loop starts
    (the first call of a numba function costs up to ~0.2 s: longer than the watchdog's timeout)."""
    dev = device_cls(cfg, 2)
    if site == "master":
        ctl = MasterController(cfg, limits).activate()
        x, v, f, a = dev.read()
        cmd, _ = ctl.update(0.0, x, v, f, None, a)
    else:
        ctl = SlaveController(cfg, limits).activate()
        x, v, f = dev.read()
        cmd, _ = ctl.update(0.0, x, v, f, None)
    dev.write(cmd)
    ctl.receive(b"")


def _sleep_until(deadline: float, spin: float) -> None:
    while True:
        rem = deadline - time.perf_counter()
        if rem <= 0.0:
            return
        if rem > spin:
            time.sleep(rem - spin)


def _loop(fam: _Family, ctl, step, log_row, sock, peer, n, T, spin, sig, log, first_msg=None, stream=None):
    """The real-time loop of one site; fills ``log`` (n, columns), telling ``stream`` (a :class:`_Stream`,
    or None) how many rows are finished.  A period takes at most :data:`RECV_MAX` datagrams from the
    socket and answers a master of another family at most once per :data:`ANSWER_EVERY` s per address,
    so that a flood cannot stall the loop (2000 queued packets of another family stalled it for 105 ms).
    Returns (n_done, missed, events, capped: the periods that stopped at RECV_MAX)."""
    site = fam.site
    events = []
    last_fault = None
    missed = capped = 0
    answered = {}                                # address -> when a mismatched master was last answered
    is_slave = fam.is_slave
    recv = sock.recvfrom if is_slave else sock.recv
    receive = ctl.receive
    link = ctl._link
    note = fam.note_received
    fault_code = fam.fault_code
    i_fault, i_period, i_compute = fam.fault_col, fam.fault_col + 1, fam.fault_col + 2
    if first_msg is not None:
        receive(first_msg)
    t0 = time.perf_counter()
    prev = t0
    deadline = t0
    k = 0
    while k < n and not sig.stop:
        _sleep_until(deadline, spin)
        start = time.perf_counter()
        if sig.reset:
            sig.reset = False
            ctl.reset()
            _say(site, f"reset at t = {start - t0:.4f} s")
        for _ in range(RECV_MAX):                # drain what arrived, at most RECV_MAX datagrams
            try:
                got = recv(MAX_DATAGRAM)
            except (BlockingIOError, ConnectionRefusedError):
                break
            if is_slave:
                data, addr = got
                if data[5:6] == _SETTINGS_KIND and data[:4] == W.MAGIC:
                    # a master starting up sends its settings with its hellos: other ones are told, once
                    # per ANSWER_EVERY (they are not control messages: not the controller's to count)
                    if start - answered.get(addr, -math.inf) >= ANSWER_EVERY:
                        theirs = parse_settings(data, link.key)
                        line = None if theirs is None else settings_mismatch(fam.settings(), theirs,
                                                                             "this slave", "it")
                        if line is not None:
                            _answer_settings(sock, fam, addr)
                            _remember(answered, addr, start)
                            _say(site, f"refused the master at {addr[0]}:{addr[1]}: {line}")
                    continue
                if receive(data):
                    peer = addr                   # answer the peer the session protocol heard
                    note(ctl)
                elif link.adopted:
                    peer = addr
                elif not link.valid(data) and start - answered.get(addr, -math.inf) >= ANSWER_EVERY:
                    other = _answer_mismatch(sock, fam, data, addr)   # another family: tell it (it stops)
                    if other is not None:
                        _remember(answered, addr, start)
                        _say(site, f"refused the master at {addr[0]}:{addr[1]}: it runs {other}")
            else:
                receive(got)
        else:
            capped += 1                           # a flood: the rest waits in the socket's buffer
        t = start - t0
        try:
            out = step(t)
        except UwteleopError as exc:            # the device's own fault (a real arm's link): the loop ends
            fam.device_error = exc
            events.append(dict(t=t, fault=f"device: {exc}"))
            _say(site, f"device fault at t = {t:.4f} s: {exc}")
            break
        if peer is not None:
            try:
                sock.sendto(out, peer) if is_slave else sock.send(out)
            except (ConnectionRefusedError, BlockingIOError, OSError):
                pass                              # the watchdog of the peer and of this site decide
        code = fault_code()
        if code != (last_fault or 0):
            cause = ctl.fault
            events.append(dict(t=t, fault=cause))
            _say(site, f"fault at t = {t:.4f} s: {cause}" if cause else f"fault cleared at t = {t:.4f} s")
            last_fault = code
        end = time.perf_counter()
        row = log[k]
        log_row(row)
        row[i_fault] = code
        row[i_period] = start - prev if k else T
        row[i_compute] = end - start
        deadline += T
        if end > deadline:
            # overran: skip to the next deadline ahead (no burst of back-to-back periods to catch up:
            # the controllers assume periods of T); the skipped deadlines count as missed
            skipped = int((end - deadline) / T) + 1
            missed += skipped
            deadline += skipped * T
        prev = start
        k += 1
        if stream is not None:
            stream.done = k
    return k, missed, events, capped


# --------------------------------------------------------------------------------------------------
# the log, streamed
# --------------------------------------------------------------------------------------------------
STREAM_EVERY = 0.5            # s between the writer thread's appends to trajectory.csv
STREAM_CHUNK = 10             # rows formatted at a time, the GIL given up between chunks
STREAM_PAUSE = 2e-4           # s the writer sleeps between chunks (the loop takes the GIL meanwhile)


def _csv_rows(rows: np.ndarray, i_fault: int) -> str:
    """CSV lines of log rows: every float by ``repr`` (it reads back to the same float), the fault code
    as an integer."""
    return "".join(",".join(repr(float(v)) if i != i_fault else str(int(v)) for i, v in enumerate(r)) + "\n"
                   for r in rows)


class _Stream:
    """``trajectory.csv`` appended to while the loop runs, from a thread, so that a crash or ``kill -9``
    leaves every half second up to the last.  Every :data:`STREAM_EVERY` s the thread completes and
    formats the rows the loop has finished since (``done``, set by the loop: an int, no lock, no queue:
    the loop never waits for it), :data:`STREAM_CHUNK` rows at a time with a :data:`STREAM_PAUSE` sleep
    between (formatting holds the GIL; the pauses keep the loop's wait for it to about a chunk's
    0.1-0.3 ms), then writes them in one write, flushes and fsyncs.  A write error (disk full) stops
    the stream with a message, never the loop.  ``close`` writes the rest; at a clean end the complete
    log replaces the file (``_write``: the same lines)."""

    def __init__(self, path: Path, fam: _Family, log: np.ndarray, site: str):
        from ..io.files import open_stream

        self.fam, self.log, self.site = fam, log, site
        self.done = 0                 # rows the loop has finished (written by the loop thread only)
        self.written = 0
        self.error = None
        self._fh = open_stream(path)
        self._fh.write((",".join(fam.columns) + "\n").encode())
        self._fh.flush()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"uwteleop-{site}-log", daemon=True)
        self._thread.start()

    def _append(self) -> None:
        """The rows finished since the last append, in one write (a kill leaves whole lines)."""
        done, start = self.done, self.written
        parts = []
        while start < done:
            stop = min(start + STREAM_CHUNK, done)
            self.fam.fill_rows(self.log, start, stop)
            parts.append(_csv_rows(self.log[start:stop], self.fam.fault_col))
            start = stop
            time.sleep(STREAM_PAUSE)
        if parts:
            self._fh.write("".join(parts).encode())
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self.written = done

    def _run(self) -> None:
        while not self._stop.wait(STREAM_EVERY):
            try:
                self._append()
            except OSError as exc:
                self.error = exc
                _say(self.site, f"the streamed log stopped at row {self.written}: {exc.strerror or exc} "
                                "(the loop goes on; the whole log is written at the end)")
                return

    def close(self) -> None:
        """Stop the thread and write the rows not yet written."""
        self._stop.set()
        self._thread.join()
        try:
            if self.error is None:
                self._append()
        except OSError as exc:
            self.error = exc
        finally:
            self._fh.close()


def _percentiles(period: np.ndarray) -> dict:
    if period.size < 2:
        return dict(period_p50=math.nan, period_p99=math.nan, period_max=math.nan)
    p = period[1:]
    return dict(period_p50=float(np.percentile(p, 50)), period_p99=float(np.percentile(p, 99)),
                period_max=float(p.max()))


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def _simulated(fam: _Family, duration: float) -> dict:
    """The simulator's errors for the same scenario and duration (the yardstick of the bridge)."""
    from ..errors import SimulationDiverged

    if not duration > 0.0:                     # no period ran (a device's fault at the first)
        return dict.fromkeys(("rms_pos_error", "max_pos_error", "rms_force_error", "max_force_error"),
                             math.nan)
    try:
        traj = fam.simulate(fam.cfg.with_overrides({"sim.t_final": duration}))
    except SimulationDiverged as exc:
        traj = exc.trajectory
    m = traj.metrics
    return dict(rms_pos_error=m["rms_pos_error"], max_pos_error=m["max_pos_error"],
                rms_force_error=m["rms_force_error"], max_force_error=m["max_force_error"])


def _yield_cpu() -> None:
    """The rest of the process at a lower priority (nice +10): the post-run work (the log, the
    simulator's run of the same scenario: seconds of CPU for n DOF) must not take the CPU from the
    peer's loop, still running on a shared machine.  ``serve`` is meant to be its own process."""
    try:
        os.nice(10)
    except OSError:
        pass


def _write(out: Path, fam: _Family, log, n_done, missed, events, ctl, T, duration, capped=0):
    from ..io.files import atomic_write_text, claim

    _yield_cpu()

    log = log[:n_done]
    fam.finish(log)
    i_fault = fam.fault_col
    claim(out / "trajectory.csv")                 # the streamed file (_Stream): replaced by the whole log
    atomic_write_text(out / "trajectory.csv", ",".join(fam.columns) + "\n" + _csv_rows(log, i_fault))
    stats = ctl.stats
    lost = stats["lost"]
    compute = log[:, i_fault + 2]
    metrics = dict(site=fam.site, scenario=fam.scenario, family="ndof" if fam.ndof else "1dof",
                   n_dof=fam.n, samples=int(n_done), T=T, duration=duration, missed_deadlines=int(missed),
                   **_percentiles(log[:, i_fault + 1]),
                   compute_p99=float(np.percentile(compute, 99)) if n_done else math.nan,
                   compute_p50=float(np.percentile(compute, 50)) if n_done else math.nan,
                   messages=dict(stats, lost=int(lost), capped_periods=int(capped)),
                   rejected_by_reason={k: v for k, v in ctl.rejected_by_reason.items() if v},
                   dropped_by_reason={k: v for k, v in ctl.dropped_by_reason.items() if v},
                   authenticated=ctl.key is not None,
                   faults=events, fault=ctl.fault)
    metrics.update(fam.errors(log))
    if fam.is_slave:
        metrics["operator_to_arm"] = fam.operator_to_arm(log)
    if hasattr(fam.device, "stats"):          # a real device's own counts (reach.ReachAlpha5)
        metrics["device"] = fam.device.stats()
    metrics["simulated"] = _simulated(fam, duration)
    if fam.is_slave:
        sim = metrics["simulated"]["rms_pos_error"]
        op = metrics["operator_to_arm"]
        op["vs_simulated"] = op["rms"] / sim if sim else math.nan
    from ..provenance import versions

    metrics["versions"] = versions()
    atomic_write_text(out / "metrics.json", json.dumps(metrics, indent=2) + "\n")


def _arm_option(args, site) -> dict:
    """The options of a real device: ``--arm`` only with ``--plant alpha5``, and required by it."""
    arm = getattr(args, "arm", None)
    plant = getattr(args, "plant", None) if site == "slave" else None
    if plant == "alpha5":
        if arm is None:
            raise ConfigError("--plant alpha5 needs --arm udp://HOST[:PORT] (the arm's address; its default "
                              "port is 6789; `uwteleop emulate alpha5` serves one on loopback)")
        from .reach import parse_arm_url

        parse_arm_url(arm)
        return {"arm": arm}
    if arm is not None:
        raise ConfigError(f"--arm {arm!r}: only for --plant alpha5 (a real arm's address); --plant "
                          f"{plant} needs none")
    return {}


# --------------------------------------------------------------------------------------------------
# real-time set-up (--cpu, --mlockall, --rt-priority)
# --------------------------------------------------------------------------------------------------
def pin_cpu(cpu: int) -> None:
    """This process on CPU ``cpu`` alone (``sched_setaffinity``; ``--cpu`` of ``serve`` and ``emulate``),
    refused with one line naming the CPUs it may use."""
    cpus = os.sched_getaffinity(0)
    if cpu not in cpus:
        usable = ", ".join(map(str, sorted(cpus)))
        raise ConfigError(f"--cpu {cpu}: not a CPU this process may use ({usable})")
    os.sched_setaffinity(0, {cpu})


def _realtime_setup(args) -> None:
    """Before the warm-up: pin the process to ``--cpu`` (``sched_setaffinity``), lock its memory
    (``--mlockall``: ``mlockall(MCL_CURRENT | MCL_FUTURE)``, no page fault in the loop), and check that
    ``--rt-priority`` may be set (set, then put back: the warm-up's compilation must not run at a
    real-time priority).  Each refused with one line that says what the system needs."""
    if args.cpu is not None:
        pin_cpu(args.cpu)
    if args.mlockall:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(1 | 2) != 0:                      # MCL_CURRENT | MCL_FUTURE
            err = ctypes.get_errno()
            raise ConfigError(f"--mlockall: {os.strerror(err)} (the locked-memory limit: ulimit -l, or "
                              "memlock in /etc/security/limits.conf; or CAP_IPC_LOCK)")
    if args.rt_priority is not None:
        lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
        if not lo <= args.rt_priority <= hi:
            raise ConfigError(f"--rt-priority {args.rt_priority}: must be {lo} .. {hi} (SCHED_FIFO)")
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
        except PermissionError:
            raise ConfigError(f"--rt-priority {args.rt_priority}: not permitted (needs CAP_SYS_NICE or an "
                              "rtprio limit: ulimit -r, rtprio in /etc/security/limits.conf)") from None
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def _realtime_start(args, site: str) -> None:
    """Right before the loop: SCHED_FIFO at ``--rt-priority`` (checked by :func:`_realtime_setup`)."""
    if args.rt_priority is not None:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
        _say(site, f"SCHED_FIFO priority {args.rt_priority}")


def _leave_realtime(args) -> None:
    """After the loop: the normal scheduler again (the post-run work must not starve the machine)."""
    if args.rt_priority is not None:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def _setup(args, site):
    from ..config.resolve import resolve_scenario
    from ..io.files import prepare_out_dir

    options = _arm_option(args, site)
    cfg = resolve_scenario(args.scenario, args.config, args.set).config
    if options and hasattr(cfg, "arm"):       # the arm's joints for this n-DOF scenario, before any socket
        from .reach import joints_for

        joints_for(cfg)
    limits = Z.SiteLimits.from_config(cfg, f_max=args.f_max, tau_max=args.tau_max, timeout=args.timeout,
                                      safe_mode=args.safe_mode)
    for opt, value in (("--duration", args.duration), ("--wait", args.wait)):
        if not (math.isfinite(value) and value > 0.0):
            raise ConfigError(f"{opt} {value!r}: must be a finite number > 0")
    if not (math.isfinite(args.spin) and args.spin >= 0.0):
        raise ConfigError(f"--spin {args.spin!r}: must be a number >= 0 [us]")
    _realtime_setup(args)
    out = prepare_out_dir(Path(args.out), args.force, expected=("trajectory.csv", "metrics.json")) \
        if args.out else None
    n = int(round(args.duration / cfg.sim.T))
    device = args.plant if site == "slave" else args.device
    key = load_key(args.key) if args.key is not None else None
    fam = _family(site, cfg, limits, device, n, args.scenario, key)
    if options:
        # a reply from the arm staler than the watchdog's channel.timeout is a fault, as a silent peer
        fam.device_options = {**options, "timeout": limits.timeout}
    if key is None:                   # after every check: a refused start says one line
        _say(site, "insecure mode: messages are not authenticated, anyone on the network can drive this "
                   "site (--key FILE: docs/deployment.md, Authentication)")
    return fam, cfg, out, n


def run_slave(args) -> int:
    """``uwteleop serve slave``."""
    fam, cfg, out, n = _setup(args, "slave")
    listen = parse_address(args.listen, "--listen")
    sock = _open_socket(bind=listen)
    sig = _Signals()
    sig.install()
    stream = None
    try:
        _say("slave", f"warming up on {listen[0]}:{listen[1]} (a cold compile cache takes minutes; a "
                      "master's settings are answered meanwhile)")
        ctl, plant = _build_announced(sock, fam)
        _say("slave", f"listening on {listen[0]}:{listen[1]}, pid {os.getpid()} ({fam.text})")
        peer, hello = _wait_for_hello(sock, ctl._link, args.wait, sig, fam)
        ctl.receive(hello)                # the master's session, adopted: the replies echo it
        _say("slave", f"master at {peer[0]}:{peer[1]}; running {args.duration:g} s at {1 / cfg.sim.T:g} Hz")
        ctl.activate()
        plant.start()
        _realtime_start(args, "slave")
        step, log_row = fam.bind(ctl, plant)
        log = np.zeros((n, len(fam.columns)))
        stream = _Stream(out / "trajectory.csv", fam, log, "slave") if out is not None else None
        n_done, missed, events, capped = _loop(fam, ctl, step, log_row, sock, peer, n, cfg.sim.T,
                                               args.spin * 1e-6, sig, log, stream=stream)
        if fam.device_error is not None:       # its fault (a real arm's link): leave it safe
            with contextlib.suppress(UwteleopError):
                plant.stop()
        else:
            plant.stop()
    finally:
        _leave_realtime(args)
        sock.close()
        sig.restore()
        if stream is not None:
            stream.close()
    if out is not None:
        _write(out, fam, log, n_done, missed, events, ctl, cfg.sim.T, n_done * cfg.sim.T, capped)
        _say("slave", f"wrote {out}/")
    if fam.device_error is not None:           # the outputs of the periods it ran, then its one line
        raise fam.device_error
    return 0


def run_master(args) -> int:
    """``uwteleop serve master``."""
    fam, cfg, out, n = _setup(args, "master")
    peer = parse_address(args.connect, "--connect")
    sock = _open_socket(connect=peer)
    sig = _Signals()
    sig.install()
    stream = None
    try:
        ctl, device = _build_announced(sock, fam, peer)
        hello = fam.master_hello(device)
        _say("master", f"waiting for a ready slave at {peer[0]}:{peer[1]}, pid {os.getpid()} ({fam.text})")
        first = _wait_for_slave(sock, peer, ctl._link, hello, args.wait, sig, fam)
        _say("master", f"slave at {peer[0]}:{peer[1]}; running {args.duration:g} s at {1 / cfg.sim.T:g} Hz")
        ctl.activate()
        device.start()
        _realtime_start(args, "master")
        step, log_row = fam.bind(ctl, device)
        log = np.zeros((n, len(fam.columns)))
        stream = _Stream(out / "trajectory.csv", fam, log, "master") if out is not None else None
        n_done, missed, events, capped = _loop(fam, ctl, step, log_row, sock, peer, n, cfg.sim.T,
                                               args.spin * 1e-6, sig, log, first_msg=first, stream=stream)
        if fam.device_error is not None:
            with contextlib.suppress(UwteleopError):
                device.stop()
        else:
            device.stop()
    finally:
        _leave_realtime(args)
        sock.close()
        sig.restore()
        if stream is not None:
            stream.close()
    if out is not None:
        _write(out, fam, log, n_done, missed, events, ctl, cfg.sim.T, n_done * cfg.sim.T, capped)
        _say("master", f"wrote {out}/")
    if fam.device_error is not None:
        raise fam.device_error
    return 0


def cmd_serve(args) -> int:
    return run_master(args) if args.site == "master" else run_slave(args)


def add_subcommand(sub) -> None:
    """Register ``uwteleop serve master | slave`` (called by :mod:`uwteleop.cli`)."""
    from ..cli.run import add_config_args as _add_config_args

    p = sub.add_parser("serve", help="run the master or the slave site over UDP (docs/deployment.md)")
    ss = p.add_subparsers(dest="site", metavar="SITE", required=True)
    for site in ("master", "slave"):
        thing = "device" if site == "master" else "plant"
        q = ss.add_parser(site, help=f"the {site} site controller against a {thing}")
        if site == "master":
            q.add_argument("--connect", required=True, metavar="HOST:PORT", help="the slave's address")
            q.add_argument("--device", choices=sorted(set(DEVICES) | set(NDOF_DEVICES)), default="sim",
                           help="master device (sim: operator + master of the scenario, simulated)")
        else:
            q.add_argument("--listen", required=True, metavar="HOST:PORT", help="address to listen on")
            q.add_argument("--plant", choices=sorted(set(PLANTS) | set(NDOF_PLANTS)), default="sim",
                           help="slave plant (sim: slave + environment of the scenario, simulated; alpha5: "
                                "the Reach Alpha 5 at --arm, an alpha3-* scenario)")
            q.add_argument("--arm", default=None, metavar="udp://HOST[:PORT]",
                           help="the real arm's address, for --plant alpha5 (default port 6789)")
        q.add_argument("--scenario", default="free",
                       help="scenario, 1-DOF (default free) or n-DOF (e.g. alpha3-contact)")
        _add_config_args(q)
        q.add_argument("--duration", type=float, default=5.0, metavar="S", help="run length [s] (default 5)")
        q.add_argument("--wait", type=float, default=10.0, metavar="S",
                       help="start-up: give up after this long without a word from the peer [s]; a "
                            "peer still warming up its compiled code says it is there (default 10)")
        q.add_argument("--out", metavar="DIR", help="write trajectory.csv and metrics.json here")
        q.add_argument("--force", action="store_true", help="write into a folder that holds an earlier run")
        q.add_argument("--f-max", type=float, default=None, metavar="N",
                       help="master.f_max, the limit of |u_m| [N; N m per joint for n DOF] (default 500)")
        q.add_argument("--tau-max", type=float, default=None, metavar="N",
                       help="slave.tau_max, the limit of |tau_s| [N; N m per joint for n DOF] (default 1000)")
        q.add_argument("--timeout", type=float, default=None, metavar="S",
                       help="channel.timeout of the watchdog [s] (default 0.1)")
        q.add_argument("--safe-mode", choices=Z.SAFE_MODES, default=None,
                       help="the slave's safe command (default hold)")
        q.add_argument("--key", metavar="FILE", default=None,
                       help="pre-shared key (>= 16 bytes, the same file on both sites): every message "
                            "authenticated with HMAC-SHA256; without it the insecure mode")
        q.add_argument("--rt-priority", type=int, default=None, metavar="N",
                       help="run the loop at SCHED_FIFO priority N (1..99; needs CAP_SYS_NICE or an rtprio "
                            "limit; the warm-up and the outputs at the normal priority)")
        q.add_argument("--cpu", type=int, default=None, metavar="N", help="pin the process to CPU N")
        q.add_argument("--mlockall", action="store_true",
                       help="lock the process's memory (no page fault in the loop; needs a memlock limit)")
        q.add_argument("--spin", type=float, default=200.0, metavar="US",
                       help="busy-wait the last US microseconds before a deadline (default 200)")
        q.set_defaults(func=cmd_serve)
