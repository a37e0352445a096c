"""Benchmark of the 1-DOF core (issue 2), side by side with the peers in one run on this machine.

    python benchmarks/bench_core.py [--quick]

Measures, for the paper's 10 s scenarios at the default settings (T = 1 ms, 1 RK4 substep):
- `uwteleop.simulate` in-process after JIT (median over repeats), per scenario;
- the same closed loop with python-control (`nlsys` + `interconnect` + `input_output_response`) and
  with scipy `solve_ivp` (continuous-time controllers, benchmarks/peers.py), and their ratios;
- whole-process `uwteleop run` time with a warm JIT cache;
- JIT compile time, cold (empty cache) and cached;
- accuracy of the default substeps: max |x_s(substeps=1) - x_s(substeps=16)|, and the sampled loop
  against the continuous-time loop (solve_ivp at rtol 1e-9).
Prints a Markdown report (copy it into benchmarks/RESULTS.md).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import peers  # noqa: E402
from machine import describe, timed  # noqa: E402

import uwteleop  # noqa: E402
from uwteleop.scenarios import get_scenario  # noqa: E402

SCENARIOS = ("free", "contact", "intermittent")


def machine() -> str:
    return describe("numpy", "numba", "scipy", "control")


def subprocess_seconds(code: str, env=None) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, env=env, capture_output=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    args = ap.parse_args()
    rep = 20 if args.quick else 200
    rep_peer = 1 if args.quick else 3

    lines = ["# 1-DOF core benchmark", "", f"Machine: {machine()}", ""]

    # JIT: cold (a fresh cache folder) and cached (same folder again)
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        code = ("import time; t=time.perf_counter(); import uwteleop; t1=time.perf_counter(); "
                "uwteleop.simulate('contact', **{'sim.t_final': 0.01}); "
                "print(time.perf_counter()-t1)")
        cold = float(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                    text=True, check=True).stdout)
        cached = statistics.median(
            float(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                 text=True, check=True).stdout) for _ in range(3))

    # in-process, after JIT
    rows = []
    for name in SCENARIOS:
        uwteleop.simulate(name)
        ts = timed(lambda name=name: uwteleop.simulate(name), rep)
        rows.append((name, statistics.median(ts), min(ts)))

    # peers, on the contact scenario
    cfg = get_scenario("contact").config()
    t_eval = np.arange(int(round(cfg.sim.t_final / cfg.sim.T)) + 1) * cfg.sim.T
    ours = statistics.median(timed(lambda: uwteleop.simulate("contact"), rep))
    t_ct = statistics.median(timed(lambda: peers.python_control_loop(cfg, t_eval), rep_peer))
    t_ivp = statistics.median(timed(lambda: peers.solve_ivp_loop(cfg, t_eval), rep_peer))

    # whole process, warm cache
    out = Path(tempfile.mkdtemp())
    runs = []
    for i in range(3 if args.quick else 7):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "uwteleop.cli", "run", "contact", "--out",
                        str(out / f"r{i}")], check=True, capture_output=True)
        runs.append(time.perf_counter() - t0)
    bare = statistics.median(subprocess_seconds("import uwteleop") for _ in range(3))

    # the two site controllers, called from Python as a user's loop would (zero-delay, in process)
    from uwteleop.deploy import MasterController, SlaveController

    meas = [tuple(float(a_[k]) for a_ in (tr_["x_m"], tr_["v_m"], tr_["a_m"], tr_["f_h"], tr_["x_s"],
                                          tr_["v_s"], tr_["f_s"]))
            for tr_ in [uwteleop.simulate("contact")] for k in range(2000)]
    step_times = []
    for _ in range(5):
        m, s = MasterController(cfg).activate(), SlaveController(cfg).activate()
        to_m = None
        t0 = time.perf_counter()
        for k, (x_m, v_m, a_m, f_h, x_s, v_s, f_s) in enumerate(meas):
            _, to_s = m.update(k * 1e-3, x_m, v_m, f_h, to_m, a_m)
            _, to_m = s.update(k * 1e-3, x_s, v_s, f_s, to_s)
        step_times.append((time.perf_counter() - t0) / len(meas))
    rt_step = statistics.median(step_times)

    # accuracy of the defaults
    a = uwteleop.simulate("contact")
    b = uwteleop.simulate("contact", **{"sim.substeps": 16})
    sub_err = float(np.abs(a["x_s"] - b["x_s"]).max())
    cont = peers.solve_ivp_loop(cfg, t_eval, rtol=1e-9, atol=1e-12)
    samp_err = float(np.abs(a["x_s"] - cont).max())

    lines += ["## A 10 s scenario, in-process after JIT (default T = 1 ms, substeps = 1)", "",
              "| scenario | median [ms] | min [ms] |", "|---|---:|---:|"]
    lines += [f"| {n} | {m * 1e3:.2f} | {mn * 1e3:.2f} |" for n, m, mn in rows]
    lines += ["", "## Side by side: the same closed loop (contact, 10 s)", "",
              "| way of writing it | wall [s] | ratio to uwteleop |", "|---|---:|---:|",
              f"| uwteleop.simulate (sampled, numba) | {ours:.4f} | 1 |",
              f"| python-control interconnect + input_output_response (continuous) | {t_ct:.3f} "
              f"| {t_ct / ours:.0f} |",
              f"| scipy solve_ivp, one ODE (continuous) | {t_ivp:.3f} | {t_ivp / ours:.0f} |",
              "", "## Process and JIT", "",
              "| what | seconds |", "|---|---:|",
              f"| `uwteleop run contact` whole process, warm cache (median of {len(runs)}) | "
              f"{statistics.median(runs):.2f} |",
              f"| `import uwteleop` alone (median of 3) | {bare:.2f} |",
              f"| JIT compile + first run, cold cache | {cold:.2f} |",
              f"| JIT load + first run, cached | {cached:.2f} |",
              f"| both sites' `update` from Python (master + slave), per sample | {rt_step * 1e6:.1f} us |",
              "", "## Accuracy of the defaults (contact, 10 s)", "",
              f"- max |x_s(substeps=1) - x_s(substeps=16)| = {sub_err:.2e} m "
              f"(tracking error max {a.metrics['max_pos_error']:.2e} m)",
              f"- max |x_s(sampled, T = 1 ms) - x_s(continuous loop, solve_ivp rtol 1e-9)| = "
              f"{samp_err:.2e} m (the sampling itself, not the integrator)", ""]
    print("\n".join(lines))


if __name__ == "__main__":
    main()
