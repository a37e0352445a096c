"""The compiled path equals the pure-Python path (NUMBA_DISABLE_JIT=1): one source, two ways to run."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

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


NDOF_SCRIPT = r"""
import gc, json, sys
import numpy as np
import pytest
from numba.core.runtime import rtsys
from uwteleop import _jit
from uwteleop.ndof import load_arm, rbd

arm = load_arm("oberon3", payload=0.25)
c = rbd.pack_chain(arm)
v_c = np.array([0.4, -0.2, 0.1])

def run():
    rng = np.random.default_rng(12)
    out = []
    for _ in range(100):
        q, v, a = (rng.normal(size=arm.n) for _ in range(3))
        out += [rbd.rnea(c, q, v, a, 1.3, 0.9, 1.5, 1.2, v_c), rbd.crba(c, q, 1.3).ravel(),
                rbd.forward_dynamics(c, q, v, a, 1.3, 0.9, 1.5, 1.2, v_c), *rbd.task_kinematics(c, q, v)]
    return [np.asarray(x).ravel().tolist() for x in out]

out = run()                               # (compiles, or loads the cache)
gc.collect()
s0 = rtsys.get_allocation_stats()
for _ in range(3):
    run()
gc.collect()
s1 = rtsys.get_allocation_stats()
json.dump({"patched": _jit.REFPRUNE_PATCHED, "log": out,
           "alloc": s1.alloc - s0.alloc, "free": s1.free - s0.free,
           "mi_alloc": s1.mi_alloc - s0.mi_alloc, "mi_free": s1.mi_free - s0.mi_free}, sys.stdout)
"""


def _ndof_run(tmp_path, **env):
    env = dict(os.environ, NUMBA_NRT_STATS="1", **env)
    res = subprocess.run([sys.executable, "-c", NDOF_SCRIPT], env=env, capture_output=True, text=True,
                         timeout=900, check=True, cwd=tmp_path)
    return json.loads(res.stdout)


@pytest.mark.slow
def test_refprune_patch_changes_no_result_and_leaks_nothing(tmp_path):
    """The reference-count patch (``_jit._mark_propagated_errors``) removes increments and decrements,
    never arithmetic: the arm's compiled dynamics (rnea, crba, forward dynamics, task kinematics: a
    call graph of ~20 compiled functions over the chain's record and its arrays, where the pruned
    pairs were) give, on 100 states, the numbers they give compiled without it, from a cold cache of
    their own; and numba's runtime counts every array they allocated during three passes as freed
    (a pruned increment that was needed would free an array twice or early, a kept decrement's loss
    would leak it).  This used to compile the whole n-DOF loop cold, 80 s and 21 % of the suite (issue
    24); these kernels compile cold in about a third of it.  The loop's other stages take the same
    patched path (one mechanism, the same metadata on every propagated error); the 1-DOF loop is held
    to its unpatched plain-Python source by test_compiled_equals_uncompiled."""
    patched = _ndof_run(tmp_path)
    plain = _ndof_run(tmp_path, UWTELEOP_NUMBA_REFPRUNE="0", NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    assert patched["patched"] and not plain["patched"]
    assert len(patched["log"]) == len(plain["log"]) == 700          # 100 states x 7 results
    for i, (a, b) in enumerate(zip(patched["log"], plain["log"], strict=True)):
        np.testing.assert_array_equal(np.array(a), np.array(b), err_msg=f"state {i // 7}, result {i % 7}")
    for run in (patched, plain):
        assert run["alloc"] > 1000                    # the kernels allocate (their small arrays) ...
        assert run["free"] == run["alloc"]            # ... and free every one
        assert run["mi_free"] == run["mi_alloc"]
