"""Benchmark of the channel block (issue 9), side by side in one run on this machine.

    python benchmarks/bench_channel.py [--quick]

Measures:
- a 10 s contact run with 100 ms one-way delay and TDPA against the same run without a channel
  (median over repeats, in-process after JIT); target: at most 2x;
- the batch engine on a Monte Carlo of 10 000 ten-second runs drawn over channel.delay_fwd,
  channel.delay_bwd, asmc.K_d and asmc.Lambda, in trajectory-seconds per second; target >= 10 000;
- the same with every member's own added-mass amplitude (slave.m_ad_amp drawn): the time-only signals
  are tabulated as shapes and their amplitudes are parameters, so the members share one table;
- issue 22's study: delay, bursty loss and passivity layer (none, wave, TDPA, MMT) drawn per member over
  an acoustic modem's packet rate; target >= 10 000.
Prints a Markdown report (copy it into benchmarks/RESULTS.md).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from machine import describe, timed  # noqa: E402

import uwteleop  # noqa: E402
from uwteleop.engine.batch import run_batch  # noqa: E402
from uwteleop.scenarios import get_scenario  # noqa: E402


LAYERS = ("none", "wave", "tdpa", "mmt")


def monte_carlo(n: int, seed: int, m_ad_drawn: bool, link: bool = False) -> list:
    """``link``: issue 22's study instead -- delay both ways, loss in bursts of 3 packets and the
    passivity layer drawn per member, over the acoustic modem's 4 packets/s and 0.15 s jitter buffer."""
    rng = np.random.default_rng(seed)
    base = get_scenario("contact").config()
    if link:
        base = base.with_overrides({"channel.rate": 4.0, "channel.jitter": 0.05,
                                    "channel.jitter_buffer": 0.15, "channel.burst": 3.0})
    cfgs = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in range(n):
            o = {"channel.delay_fwd": float(rng.uniform(0.0, 0.03)),
                 "channel.delay_bwd": float(rng.uniform(0.0, 0.03)),
                 "asmc.K_d": float(rng.uniform(50.0, 200.0)), "asmc.Lambda": float(rng.uniform(40.0, 100.0))}
            if m_ad_drawn:
                o["slave.m_ad_amp"] = float(rng.uniform(2.0, 8.0))
            if link:
                d = float(rng.uniform(0.0, 0.7))
                o = {"channel.delay_fwd": d, "channel.delay_bwd": d,
                     "channel.loss": float(rng.uniform(0.0, 0.3)),
                     "channel.passivity": LAYERS[i % len(LAYERS)]}
            cfgs.append(base.with_overrides(o))
    return cfgs


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    repeats = 3 if args.quick else 11
    n_mc = 500 if args.quick else 10_000

    plain = get_scenario("contact").config()
    delayed = plain.with_overrides({"channel.delay_fwd": 0.1, "channel.delay_bwd": 0.1,
                                    "channel.passivity": "tdpa"})
    for cfg in (plain, delayed):                       # compile
        uwteleop.simulate(cfg)
    t_plain = statistics.median(timed(lambda: uwteleop.simulate(plain), repeats))
    t_delay = statistics.median(timed(lambda: uwteleop.simulate(delayed), repeats))

    rows = []
    for drawn in (False, True, "link"):
        cfgs = monte_carlo(n_mc, 1, drawn is True, link=drawn == "link")
        run_batch(cfgs[:8])                            # compile
        t0 = time.perf_counter()
        res = run_batch(cfgs)
        wall = time.perf_counter() - t0
        traj_s = sum(c.sim.t_final for c in cfgs)
        rows.append((drawn, len(cfgs), wall, traj_s / wall, int(res.diverged.sum())))

    print("## Channel (issue 9)\n")
    print(describe("numpy", "numba"))
    print()
    print("| run (10 s contact, T = 1 ms) | median wall [ms] | ratio |")
    print("|---|---:|---:|")
    print(f"| no channel | {t_plain * 1e3:.2f} | 1.00 |")
    print(f"| 100 ms each way + TDPA | {t_delay * 1e3:.2f} | {t_delay / t_plain:.2f} (target <= 2) |")
    print()
    print("| batch: Monte Carlo over delays and gains | runs | wall [s] | trajectory-s per s | diverged |")
    print("|---|---:|---:|---:|---:|")
    for drawn, n, wall, rate, ndiv in rows:
        what = ("delay (0-0.7 s both ways), loss (0-30 %, bursts of 3 packets), layer (none/wave/TDPA/MMT) "
                "drawn, 4 packets/s" if drawn == "link" else
                "+ slave.m_ad_amp drawn per member" if drawn else "delays, K_d, Lambda drawn")
        print(f"| {what} | {n} | {wall:.2f} | {rate:,.0f} (target >= 10 000) | {ndiv} |")


if __name__ == "__main__":
    main()
