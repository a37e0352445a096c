"""Benchmark of the site controllers (issue 10): the cost of one ``update`` and its allocations.

    python benchmarks/bench_deploy.py [--quick]

Measures, after JIT, for the 1-DOF master and slave site controllers:
- ``update(t, ..., msg)`` with a fresh, valid message from the peer every sample (the deployed case:
  check + decode the message, checks of every input, the compiled step, saturation, encode the
  reply), as the median and the minimum over many repeats of N = 1000 samples, per call (the minimum is
  the cost without interference on a shared machine);
- the same with a message every 50 samples (``msg=None`` otherwise) and the compiled kernel alone;
- memory: the peak traced allocation (tracemalloc) over 1000 calls (the returned float and the
  ``bytes`` message are the only objects made per call; they are freed by the caller).
- the n-DOF site controllers on the 3-DOF ``oberon3-contact`` arm: master and slave ``update`` with
  a fresh message every sample, and the n-DOF ASMC step alone (the part the safety layer wraps).
Targets (issue 10): <= 5 us per 1-DOF update, <= 100 us for a 3-DOF arm.  Prints a Markdown report.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from machine import describe  # noqa: E402

from uwteleop.deploy import MasterController, SlaveController  # noqa: E402
from uwteleop.deploy import site as S  # noqa: E402
from uwteleop.deploy import wire as W  # noqa: E402

KEY = bytes(range(32))        # the authenticated cases' pre-shared key


def _streams(n: int):
    """n valid messages each way, as a peer would send them (one per sample, increasing seq)."""
    m, s = MasterController().activate(), SlaveController().activate()
    to_master = [s.publish(k * 1e-3, 1e-3 * k, 0.1, 2.0) for k in range(n)]
    to_slave = [m.publish(k * 1e-3, 1e-3 * k, 0.1, 1.0, 0.5) for k in range(n)]
    return to_master, to_slave


def keyed(cls, n: int):
    """A maker of an authenticated controller (``key=KEY``) with n authentic messages of a peer that
    echo its fresh session (``ctl.bench_msgs``): what it receives once the handshake is done."""
    master = cls is MasterController
    kind, vals = (W.KIND_S2M, (2.0, 0.0, 0.0)) if master else (W.KIND_M2S, (0.0, 0.1, 0.5, 0.0, 0.0))

    def make():
        ctl = cls(key=KEY).activate()
        codec = W.Codec(kind, 1, tag=True)
        ctl.bench_msgs = [codec.encode(k + 1, k * 1e-3, 0, *vals, session=77, echo=ctl.session, key=KEY)
                          for k in range(n)]
        return ctl
    return make


def per_call(make, call, msgs, n: int, repeats: int) -> list[float]:
    """Seconds per call over ``repeats`` fresh controllers, each run for n samples."""
    out = []
    for _ in range(repeats):
        ctl = make()
        own = getattr(ctl, "bench_msgs", msgs)
        t0 = time.perf_counter()
        call(ctl, own, n)
        out.append((time.perf_counter() - t0) / n)
        assert ctl.fault is None, ctl.fault
    return out


def run_master(ctl, msgs, n):
    upd = ctl.update
    for k in range(n):
        upd(k * 1e-3, 1e-3 * k, 0.1, 1.0, msgs[k], 0.5)


def run_master_none(ctl, msgs, n):
    upd = ctl.update
    for k in range(n):
        upd(k * 1e-3, 1e-3 * k, 0.1, 1.0, msgs[k] if k % 50 == 0 else None, 0.5)


def run_slave(ctl, msgs, n):
    upd = ctl.update
    for k in range(n):
        upd(k * 1e-3, 1e-3 * k, 0.1, 2.0, msgs[k])


def run_slave_none(ctl, msgs, n):
    upd = ctl.update
    for k in range(n):
        upd(k * 1e-3, 1e-3 * k, 0.1, 2.0, msgs[k] if k % 50 == 0 else None)


def kernel_only(ctl, msgs, n):
    """The compiled sample alone, fed as update feeds it (time, position, a new message each sample)."""
    w, k_ = ctl._w, ctl._k
    master = isinstance(ctl, MasterController)
    fn = S._master_sample if master else S._slave_sample
    new = S.YM_NEW if master else S.YS_NEW
    for k in range(n):
        w[0] = k * 1e-3
        w[1] = 1e-3 * k
        w[new] = 1.0
        fn(w, k_)


def peak_alloc(make, call, msgs, n: int) -> int:
    ctl = make()
    msgs = getattr(ctl, "bench_msgs", msgs)
    call(ctl, msgs, 100)
    tracemalloc.start()
    tracemalloc.reset_peak()
    call(ctl, msgs, n)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    args = ap.parse_args()
    # many short repeats: on a shared machine the minimum is the cost without interference
    n, repeats = (1000, 30) if args.quick else (1000, 300)
    to_master, to_slave = _streams(n)
    run_master(MasterController().activate(), to_master, 10)        # JIT
    run_slave(SlaveController().activate(), to_slave, 10)
    rows = []
    cases = [
        ("master update, fresh message every sample", MasterController, run_master, to_master),
        ("master update, a message every 50 samples", MasterController, run_master_none, to_master),
        ("master compiled kernel alone", lambda: MasterController().activate(), kernel_only, None),
        ("slave update, fresh message every sample", SlaveController, run_slave, to_slave),
        ("slave update, a message every 50 samples", SlaveController, run_slave_none, to_slave),
        ("slave compiled kernel alone", lambda: SlaveController().activate(), kernel_only, None),
        ("master update, authenticated (HMAC-SHA256), fresh message every sample", keyed(MasterController, n),
         run_master, None),
        ("slave update, authenticated (HMAC-SHA256), fresh message every sample", keyed(SlaveController, n),
         run_slave, None),
    ]
    for name, cls, call, msgs in cases:
        make = (lambda c=cls: c().activate()) if isinstance(cls, type) else cls
        nn = n
        times = per_call(make, call, msgs, nn, repeats)
        peak = peak_alloc(make, call, msgs, nn) if call is not kernel_only else 0
        rows.append((name, statistics.median(times) * 1e6, min(times) * 1e6, peak))
    print("## Site controllers (benchmarks/bench_deploy.py)\n")
    print(f"Machine: {describe('numpy', 'numba')}; N = {n} samples per repeat, {repeats} repeats.\n")
    print("| case | median [us/call] | min [us/call] | peak traced allocation over the run [B] |")
    print("|---|---|---|---|")
    for name, med, mn, peak in rows:
        print(f"| {name} | {med:.2f} | {mn:.2f} | {peak if peak else '-'} |")
    print("\nTarget: <= 5 us per 1-DOF update (issue 10).\n")
    print(ndof_report(args.quick))


def ndof_report(quick: bool) -> str:
    """update() cost of the 3-DOF site controllers (Python + Pinocchio; min and median over repeats)."""
    import numpy as np

    from uwteleop import ndof
    from uwteleop.deploy import NdofMasterController, NdofSlaveController
    from uwteleop.ndof.engine import Setup

    cfg = ndof.resolve("oberon3-contact", None, {"sim.t_final": 1.0})
    S = Setup(cfg)
    n = S.n
    z = np.zeros(n)
    N, reps = (100, 3) if quick else (200, 10)
    to_master = [NdofSlaveController(cfg).activate().publish(k * 1e-3, S.q_s0, z, z) for k in range(1)]
    mk = NdofMasterController(cfg).activate()
    to_slave = [mk.publish(k * 1e-3, S.q_m0, z, z, z) for k in range(N)]
    sk = NdofSlaveController(cfg).activate()
    to_master = [sk.publish(k * 1e-3, S.q_s0, z, z) for k in range(N)]
    res = {}
    for name, make, call in (
            ("3-DOF master update", lambda: NdofMasterController(cfg).activate(),
             lambda c, k: c.update(k * 1e-3, S.q_m0, z, z, to_master[k], z)),
            ("3-DOF slave update", lambda: NdofSlaveController(cfg).activate(),
             lambda c, k: c.update(k * 1e-3, S.q_s0, z, z, to_slave[k]))):
        times = []
        for _ in range(reps):
            c = make()
            call(c, 0)
            t0 = time.perf_counter()
            for k in range(1, N):
                call(c, k)
            times.append((time.perf_counter() - t0) / (N - 1))
            assert c.fault is None, c.fault
        res[name] = times
    st = S.asmc.initial_state(S.q_s0, z)
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for k in range(N):
            S.asmc.step(k * 1e-3, S.q_s0, z, S.x_s0, z, z, z, st)
        times.append((time.perf_counter() - t0) / N)
    res["3-DOF ASMC step alone (uwteleop.ndof.controller.ASMC.step)"] = times
    lines = ["| n-DOF case (oberon3) | median [us/call] | min [us/call] |", "|---|---|---|"]
    for name, times in res.items():
        lines.append(f"| {name} | {statistics.median(times) * 1e6:.0f} | {min(times) * 1e6:.0f} |")
    lines.append("\nTarget: <= 100 us per 3-DOF update (issue 10).")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
