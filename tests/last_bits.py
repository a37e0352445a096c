"""How much a result moves when the last bits of its inputs do: the measure behind every tolerance a
test or a document gives a switching quantity (TDPA, a diverging run's time, ...).

Another machine of the same kind computes the time-only signals (the operator's force, the added mass,
the disturbance: ``cos``/``sin``/``exp`` of the time grid, vectorised by numpy) with another SIMD code
path or another libm, which may differ in the last bit of any value.  That is what ``last_bit_noise``
mimics: every value of every signal column is moved by -1, 0 or +1 ulp (uniformly, seeded by the
seed, the column and its keys, so that a column computed twice, by the single run and by the batch,
moves the same way, as it would on one machine), a relative perturbation of at most 2.2e-16 at each
sample.  A smooth quantity moves by about that much; one whose loop switches (TDPA's damping on or
off, a packet played or dropped) can move by a visible amount.

    python tests/last_bits.py [N]        # N perturbed runs (default 200) of each documented quantity
    python tests/last_bits.py --batch [N] # README's 101-delay batch (raw, contact): verdicts, N seeds
    PYTHONPATH=tests pytest -p last_bits tests/...   # tests with the last bits moved (LAST_BITS_SEED)

The last one is how a test is found to be fragile to another machine's last bits: a test that fails
with the signals' last bits moved asserts digits that the machine decides (the bit-for-bit tests
between two paths in one process still pass: both paths read the same moved signals).

prints, for each quantity, the unperturbed value, the perturbed ones' min, max and standard deviation,
and the largest distance from the unperturbed value.  ``tests/test_tutorial.py`` and the documents
write a sensitive number as ``A±B``; ``B`` comes from that table (see ``tolerance``).

Measured (2026-12-25, AMD EPYC, numpy 2.4.6, numba 0.68.1; 200 perturbations; RMS after 1 s):

    quantity               metric        nominal   min      max      std      max|dx|  B
    contact 0 ms tdpa      force [N]     0.5873    0.5824   0.5934   0.002    0.0061   0.02
    contact 10 ms tdpa     pos [mm]      10.21     10.18    10.24    0.012    0.037    0.08
                           force [N]     5.489     5.363    5.961    0.15     0.47     0.9
    contact 20 ms tdpa     pos [mm]      26.33     26.17    26.53    0.062    0.2      0.4
                           force [N]     8.124     7.854    8.212    0.068    0.27     0.4
    contact 50 ms tdpa     pos [mm]      73.75     73.33    74.27    0.18     0.51     2
                           force [N]     17.06     16.21    18.51    0.55     1.5      4
                           min E_ch [J]  0         -1.2e-4  0        1e-05    1.2e-4   2e-4 (4 of 200 < 0)
    contact 100 ms tdpa    pos [mm]      117.8     116.2    118.8    0.42     1.6      3
                           force [N]     17.75     17.57    17.95    0.071    0.2      0.4
    contact 200 ms tdpa    pos [mm]      179.7     179.7    179.7    0.004    0.012    0.03
                           force [N]     15.38     15.33    15.41    0.013    0.054    0.08
    contact-tether-tdpa    pos [mm]      7.712     7.237    8.132    0.18     0.48     2
                           force [N]     4.972     4.867    5.236    0.082    0.26     0.5
    contact 50 ms raw      diverges at   4.052 s   4.049    7.008    0.56     3.0      (all 200 diverge)

Every raw and wave row, free motion with TDPA, and contact-tether(-wave) moved by less than 2e-12 of
their value (smooth: no switching).  The 101-delay batch: 58 flagged at every seed; 13 diverged and
45 unstable unperturbed, 14 and 44 in 27 of 30 seeds (54 ms diverges), 64 ms ends unstable in 2.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import zlib

import numpy as np


@contextlib.contextmanager
def last_bit_noise(seed: int):
    """Within the block every signal column has its values moved by -1, 0 or +1 ulp (rng ``seed``)."""
    from uwteleop.engine import signals as S

    original = S.signal_column

    def perturbed(col, cfg, t):
        y = np.asarray(original(col, cfg, t), dtype=float)
        key = zlib.crc32(repr((col, S.column_key(col, cfg), t.size, float(t[-1]))).encode())
        r = np.random.default_rng([seed, key]).integers(-1, 2, size=y.shape)
        return np.where(r > 0, np.nextafter(y, np.inf), np.where(r < 0, np.nextafter(y, -np.inf), y))

    S._TABLES.clear()
    S.signal_column = perturbed
    try:
        yield
    finally:
        S.signal_column = original
        S._TABLES.clear()


def pytest_configure(config):
    """As a pytest plugin (``-p last_bits``): every test runs with the signals' last bits moved."""
    noise = last_bit_noise(int(os.environ.get("LAST_BITS_SEED", "1000")))
    noise.__enter__()
    config.add_cleanup(lambda: noise.__exit__(None, None, None))


def tolerance(nominal: float, perturbed: np.ndarray) -> float:
    """The bound a test asserts for a quantity whose unperturbed value is ``nominal`` and whose
    last-bit perturbed values are ``perturbed``: a machine's result is one more draw from the same
    spread, and the documented value is one draw too, so their difference has about sqrt(2) times
    the spread's standard deviation s; the bound is the larger of 4 sqrt(2) s (a normal spread exceeds
    it with probability 6e-5) and the largest distance seen, max |x_k - nominal| (a spread with
    heavy tails or two modes), rounded up to one significant digit."""
    p = np.asarray(perturbed, dtype=float)
    b = max(4.0 * math.sqrt(2.0) * float(np.std(p, ddof=1)), float(np.max(np.abs(p - nominal))))
    if b == 0.0:
        return 0.0
    e = math.floor(math.log10(b))
    return math.ceil(b / 10.0 ** e) * 10.0 ** e


# The documented switching quantities: (label, simulate's arguments, what is reported, unit scale).
def _contact(delay, layer):
    return ("contact", {"channel.delay_fwd": delay, "channel.delay_bwd": delay, "channel.passivity": layer})


# docs/tutorial.md section 6 and README's channel table (contact at 0-200 ms each way), its free-motion
# TDPA figure, and the tether scenarios
QUANTITIES = []
for _d in (0.0, 0.01, 0.02, 0.05, 0.1, 0.2):
    for _layer in ("none", "wave", "tdpa"):
        QUANTITIES.append((f"contact d={_d * 1e3:.0f} ms {_layer}", *_contact(_d, _layer)))
QUANTITIES.append(("free d=50 ms tdpa", "free",
                   {"channel.delay_fwd": 0.05, "channel.delay_bwd": 0.05, "channel.passivity": "tdpa"}))
for _name in ("contact-tether", "contact-tether-wave", "contact-tether-tdpa"):
    QUANTITIES.append((_name, _name, {}))


def measure(n: int = 200, quantities=QUANTITIES):
    """For each quantity: {metric: (nominal, perturbed array)} over ``n`` seeds."""
    import uwteleop

    def one(scenario, over):
        try:
            tr = uwteleop.simulate(scenario, **over)
        except uwteleop.SimulationDiverged as err:
            return {"unstable": 1.0, "t_diverged": float(err.trajectory.t[-1])}
        m = tr.metrics
        return {"unstable": float(m["verdict"] != "stable"),
                "rms_pos_error_steady [mm]": m["rms_pos_error_steady"] * 1e3,
                "rms_force_error_steady [N]": m["rms_force_error_steady"],
                "min E_channel [J]": float(tr["E_channel"].min())}

    out = {}
    for label, scenario, over in quantities:
        nominal = one(scenario, over)
        runs = []
        for k in range(n):
            with last_bit_noise(k):
                runs.append(one(scenario, over))
        out[label] = {key: (v, np.array([r.get(key, np.nan) for r in runs])) for key, v in nominal.items()}
    return out


def delay_batch_verdicts(seeds):
    """README's batch: contact, raw link, 101 delays 0-200 ms each way, 10 s.  For the unperturbed run
    and each seed: (diverged, unstable) counts and the delays [ms] whose verdict differs from the
    unperturbed one."""
    from uwteleop.config.resolve import resolve
    from uwteleop.engine.batch import run_batch

    base = resolve("contact")
    delays = np.linspace(0.0, 0.2, 101)
    cfgs = [base.with_overrides({"channel.delay_fwd": float(d), "channel.delay_bwd": float(d)})
            for d in delays]
    v0 = np.asarray(run_batch(cfgs).verdict)
    rows = [("nominal", int((v0 == "diverged").sum()), int((v0 == "unstable").sum()), {})]
    for k in seeds:
        with last_bit_noise(k):
            v = np.asarray(run_batch(cfgs).verdict)
        moved = {round(float(delays[i]) * 1e3): str(v[i]) for i in np.nonzero(v != v0)[0]}
        rows.append((k, int((v == "diverged").sum()), int((v == "unstable").sum()), moved))
    return rows


if __name__ == "__main__":
    if sys.argv[1:2] == ["--batch"]:
        n = int(sys.argv[2]) if len(sys.argv) > 2 else 30
        for seed, n_div, n_unst, moved in delay_batch_verdicts(range(n)):
            print(f"seed {seed}: {n_div} diverged, {n_unst} unstable; changed: {moved or 'none'}")
        sys.exit(0)
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    print(f"{n} runs each, every signal value moved by -1/0/+1 ulp\n")
    print(f"{'quantity':28s} {'metric':28s} {'nominal':>10s} {'min':>10s} {'max':>10s} {'std':>9s} "
          f"{'max|dx|':>9s} {'tolerance':>9s}")
    for label, metrics in measure(n).items():
        for key, (v, p) in metrics.items():
            print(f"{label:28s} {key:28s} {v:10.4g} {np.nanmin(p):10.4g} {np.nanmax(p):10.4g} "
                  f"{np.nanstd(p, ddof=1):9.2g} {np.nanmax(np.abs(p - v)):9.2g} {tolerance(v, p):9.2g}")
