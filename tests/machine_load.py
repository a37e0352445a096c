"""Is the machine quiet enough to hold a 1 ms period?  For the tests that assert wall-clock behaviour
(the two sites over loopback keep their period): they assert it on a quiet machine and, on a loaded
one, skip with the measurements instead of failing for a reason that is not the code's.

Two measures, both taken by the test itself:

- ``reference_loop``: a loop of the sites' shape (sleep to the deadlines t0 + i T, T = 1 ms) for
  ``n`` periods, before the test; its lateness past each deadline.  Measured on this project's machine
  (2 cores, shared): p99 0.25-3 ms at a load average of 1.1 per core, 9-12 ms with two busy processes
  added (``python3 -c "while True: pass"``).
- the sites' own count of missed deadlines during the test (``metrics.json`` ``missed_deadlines``).

and the 1-minute load average per core (``os.getloadavg``), which lags, so it only adds to the two.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

# A machine is "loaded" for a 1 ms loop when any of these is exceeded: half a period late at the 99th
# percentile, a missed deadline in a hundred, more runnable processes than cores.
P99_LATENESS_MAX = 0.5e-3     # [s] the reference loop's 99th percentile lateness, half a period
MISSED_FRACTION_MAX = 0.01    # the sites' missed deadlines, of their samples
LOAD_PER_CORE_MAX = 1.0       # 1-minute load average per core


@dataclass(frozen=True)
class Load:
    p99_lateness: float      # [s]
    load_per_core: float

    def loaded(self, missed: int = 0, samples: int = 1) -> bool:
        return (self.p99_lateness > P99_LATENESS_MAX or self.load_per_core > LOAD_PER_CORE_MAX
                or missed > MISSED_FRACTION_MAX * samples)

    def describe(self, missed: int | None = None, samples: int | None = None) -> str:
        s = (f"reference 1 ms loop p99 lateness {self.p99_lateness * 1e3:.2f} ms (quiet: < "
             f"{P99_LATENESS_MAX * 1e3:.1f}), load average {self.load_per_core:.2f} per core (< "
             f"{LOAD_PER_CORE_MAX:.1f})")
        if missed is not None:
            s += f", the sites missed {missed} of {samples} deadlines (< {MISSED_FRACTION_MAX:.0%})"
        return s


def reference_loop(n: int = 500, T: float = 1e-3) -> Load:
    """Run ``n`` periods of a deadline loop and measure its lateness; with the load average."""
    late = np.empty(n)
    t0 = time.perf_counter()
    for i in range(n):
        deadline = t0 + (i + 1) * T
        wait = deadline - time.perf_counter()
        if wait > 0:
            time.sleep(wait)
        late[i] = max(0.0, time.perf_counter() - deadline)
    return Load(float(np.percentile(late, 99)), os.getloadavg()[0] / (os.cpu_count() or 1))
