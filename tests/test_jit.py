"""The compiled path equals the pure-Python path (NUMBA_DISABLE_JIT=1): one source, two ways to run."""

import json
import os
import subprocess
import sys

import numpy as np

import uwteleop

SCRIPT = r"""
import json, sys, numpy as np, uwteleop
out = {}
for name in ("free", "contact", "intermittent"):
    tr = uwteleop.simulate(name, **{"sim.t_final": 0.4, "master.F_c": 1.0, "master.F_s": 1.5,
                                    "sim.noise_x": 1e-5, "sim.seed": 3})
    out[name] = {k: tr[k].tolist() for k in tr.names}
json.dump(out, sys.stdout)
"""


def test_compiled_equals_uncompiled():
    """Bit for bit: the kernels use only IEEE-exact operations and libm calls (tanh, exp) that numba and
    CPython both take from the C library; every time-only signal comes from the same numpy code."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    res = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True,
                         timeout=600, check=True)
    slow = json.loads(res.stdout)
    for name, signals in slow.items():
        fast = uwteleop.simulate(name, **{"sim.t_final": 0.4, "master.F_c": 1.0, "master.F_s": 1.5,
                                          "sim.noise_x": 1e-5, "sim.seed": 3})
        for key, values in signals.items():
            np.testing.assert_array_equal(fast[key], np.array(values), err_msg=f"{name}: {key}")
