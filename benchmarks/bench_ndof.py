"""Benchmark of the n-DOF engine: a 10 s, 1 kHz run (RK4, one substep) of 3-DOF (and 2-DOF) scenarios.

    python benchmarks/bench_ndof.py [--repeats 3] [--t-final 10] [--scenarios oberon3-current,alpha3-current]

Prints a Markdown table with the machine's description: median and min wall time over the repeats (after
one short warm-up run that pays numba's cache load and Pinocchio's first calls), the real-time factor
(simulated / wall), and the time per control period.  Issue 4's target: <= 10 s wall (real time),
ambitiously 1 s.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import cpu_name  # noqa: E402


def machine() -> dict:
    import numba
    import numpy
    import pinocchio

    return dict(
        cpu=cpu_name(),
        cores=os.cpu_count(),
        python=platform.python_version(),
        numpy=numpy.__version__,
        pinocchio=pinocchio.__version__,
        numba=numba.__version__,
        os=platform.platform(),
        load=" ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "?",
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--t-final", type=float, default=10.0)
    ap.add_argument("--scenarios", default="oberon3-current,alpha3-current,planar2-current")
    ap.add_argument("--quick", action="store_true", help="a smoke run: 1 repeat of 1 s")
    args = ap.parse_args(argv)
    if args.quick:
        args.repeats, args.t_final = 1, 1.0

    from uwteleop import ndof

    names = [s for s in args.scenarios.split(",") if s]
    rows = []
    for name in names:
        ndof.simulate(name, **{"sim.t_final": 0.05})  # warm-up
        walls = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            traj = ndof.simulate(name, **{"sim.t_final": args.t_final})
            walls.append(time.perf_counter() - t0)
        med = statistics.median(walls)
        steps = traj.t.size
        rows.append(
            (
                name,
                traj.settings["n_dof"],
                1.0 / traj.settings["T"],
                args.t_final,
                med,
                min(walls),
                args.t_final / med,
                1e6 * med / steps,
                traj.metrics["rms_pos_error"],
            )
        )
    m = machine()
    print(
        f"Machine: {m['cpu']}, {m['cores']} logical cores, load average {m['load']} at start; "
        f"{m['os']}; Python {m['python']}, NumPy {m['numpy']}, "
        f"Pinocchio {m['pinocchio']}, numba {m['numba']}."
    )
    print(
        f"Median of {args.repeats} runs after a warm-up; RK4, 1 substep; wall time includes building the "
        "models (URDF/YAML parsing) and the metrics.\n"
    )
    print(
        "| scenario | DOF | rate [Hz] | simulated [s] | wall median [s] | wall min [s] | real-time factor | "
        "per period [us] | rms pos. error [mm] |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r[0]} | {r[1]} | {r[2]:.0f} | {r[3]:g} | {r[4]:.2f} | {r[5]:.2f} | "
            f"{r[6]:.2f}x | {r[7]:.0f} | "
            f"{r[8] * 1e3:.3f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
