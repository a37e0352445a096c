"""The compiled path equals the pure-Python path (NUMBA_DISABLE_JIT=1): one source, two ways to run.
And ``_jit``'s two mechanisms: the reference-count patch (same results, no leak, the exception path,
the check of the numba source it replaces) and the cache folder's key (what it covers, what not)."""

import ast
import hashlib
import inspect
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import uwteleop
from uwteleop import _jit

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


# -- the exception path, patched --------------------------------------------------------------------
# A module of the package (``uwteleop._raise_probe``, from a folder put on the package's __path__) so
# that its functions' mangled names carry ``8uwteleop``, where the patch applies: a compiled caller
# that holds array references (its arguments, a view, a local array) around calls to a compiled callee
# that raises.
PROBE = r'''
import numpy as np
from uwteleop._jit import jit

@jit
def entry(x, i):
    if i >= x.shape[0]:
        raise IndexError("probe: index out of range")
    if x[i] < 0.0:
        raise ValueError("probe: negative entry")
    return x[i]

@jit
def total(x, idx):
    v = x[1:]
    w = np.empty(3)
    s = 0.0
    for k in range(idx.shape[0]):
        s += entry(v, idx[k]) + w.shape[0]
    return s
'''

RAISE_SCRIPT = r"""
import gc, json, sys
import numpy as np
import uwteleop
uwteleop.__path__.append(sys.argv[1])
from numba.core.runtime import rtsys
from uwteleop import _jit
from uwteleop import _raise_probe as P

x = np.array([1.0, 2.0, -3.0, 4.0])
cases = {"ok": np.array([0, 2]), "index": np.array([0, 2, 7]), "value": np.array([0, 1])}
out = {"patched": _jit.REFPRUNE_PATCHED, "sum": P.total(x, cases["ok"])}
ir = P.total.inspect_llvm(P.total.signatures[0])
out["marked"] = ir.count("!numba_exception_output")     # the propagation stores the patch marks
for name, idx in cases.items():
    gc.collect()
    refs0 = (sys.getrefcount(x), sys.getrefcount(idx))
    s0 = rtsys.get_allocation_stats()
    raised = []
    for _ in range(2000):
        try:
            P.total(x, idx)
            raised.append(None)
        except (IndexError, ValueError) as exc:
            raised.append([type(exc).__name__, str(exc)])
    gc.collect()
    s1 = rtsys.get_allocation_stats()
    out[name] = {"raised": sorted({json.dumps(r) for r in raised}),
                 "refs": [sys.getrefcount(x) - refs0[0], sys.getrefcount(idx) - refs0[1]],
                 "unfreed": (s1.alloc - s0.alloc) - (s1.free - s0.free)}
json.dump(out, sys.stdout)
"""


def _raise_run(tmp_path, flag):
    probe = tmp_path / "probe"
    probe.mkdir(exist_ok=True)
    (probe / "_raise_probe.py").write_text(PROBE)
    env = dict(os.environ, NUMBA_NRT_STATS="1", UWTELEOP_NUMBA_REFPRUNE=flag,
               NUMBA_CACHE_DIR=str(tmp_path / f"numba-{flag}"))
    res = subprocess.run([sys.executable, "-c", RAISE_SCRIPT, str(probe)], env=env, capture_output=True,
                         text=True, timeout=600, check=True, cwd=tmp_path)
    return json.loads(res.stdout)


def test_refprune_patch_keeps_exceptions_from_a_callee_and_leaks_no_reference(tmp_path):
    """Beside the leak test above, the path the patch marks: a compiled function whose compiled callee
    raises (an explicit IndexError, a ValueError) still raises that exception, with its message, to
    Python, 2000 times in a row, and the reference counts of its array arguments are unchanged after:
    the pruned increments had no decrement on the error path to pair with.  From cold caches of their
    own.  Numba's exception paths free no local allocation, patched or not (the local array here):
    the patched run leaves no more unfreed than the plain one.  (Measured, numba 0.68.1: without the
    patch every raise leaks a reference to each argument and all three arrays, 2000 references and
    6000 arrays per case; with it, the local array only.)"""
    patched, plain = _raise_run(tmp_path, "1"), _raise_run(tmp_path, "0")
    assert patched["patched"] and not plain["patched"]
    assert patched["marked"] > 0 and plain["marked"] == 0       # the patch reached these functions
    assert patched["sum"] == plain["sum"] == 2.0 + 4.0 + 2 * 3                 # v[0] + v[2] + 2 w.size
    expected = {"ok": ["null"], "index": ['["IndexError", "probe: index out of range"]'],
                "value": ['["ValueError", "probe: negative entry"]']}
    for run in (patched, plain):
        for name, raised in expected.items():
            assert run[name]["raised"] == raised, name
    for name in expected:
        assert patched[name]["refs"] == [0, 0], name
        assert patched[name]["unfreed"] <= plain[name]["unfreed"], name
    assert patched["ok"]["unfreed"] == plain["ok"]["unfreed"] == 0


# -- the cache's key ----------------------------------------------------------------------------------
PACKAGE = Path(_jit.__file__).resolve().parent


@pytest.fixture
def tree(tmp_path):
    """A copy of the package's source tree (its .py files), to edit."""
    root = tmp_path / "uwteleop"
    shutil.copytree(PACKAGE, root, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return root


def _edit(path, text="\n# an edit\n"):
    path.write_text(path.read_text() + text)


COMPILERS = {"jit", "jit_inline", "jit_loop", "njit", "record_type"}


def _applies_a_compiler(tree) -> bool:
    """A function decorated by one of COMPILERS, or record_type / njit called."""
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef):
            for d in node.decorator_list:
                f = d.func if isinstance(d, ast.Call) else d
                if isinstance(f, ast.Name) and f.id in COMPILERS:
                    return True
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in COMPILERS:
            return True
    return False


def test_the_compiled_closure_holds_the_compiled_modules_and_what_they_import():
    """Every module that applies a compiler (``_jit``'s decorators, ``record_type``, numba's ``njit``),
    found here by its decorators and calls, not by its imports as the closure is, is in the closure,
    with the modules whose constants they read (system, the layouts); the command line, the reports,
    the studies and the linear analysis are not."""
    closure = set(_jit._compiled_modules(PACKAGE))
    applying = {p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob("*.py")
                if p.name != "_jit.py" and _applies_a_compiler(ast.parse(p.read_text()))}
    assert {"engine/step.py", "ndof/rbd.py", "blocks/slave.py", "engine/batch.py", "analysis/metrics.py",
            "ndof/hydro.py", "ndof/plant.py", "deploy/site.py"} <= applying
    assert applying <= closure, applying - closure
    assert {"_jit.py", "system.py", "blocks/_layout.py", "engine/log.py"} <= closure
    for outside in ("app.py", "htmlreport.py", "config_docs.py", "compare.py", "scenarios.py",
                    "cli/__init__.py", "cli/run.py", "io/report.py", "io/figures.py", "study/api.py",
                    "linear/twoport.py", "__init__.py"):
        assert outside not in closure, outside


def test_the_closure_follows_a_new_import_transitively(tree):
    """An import added to a compiled module, inside a function, brings the imported module and what it
    imports in turn: cli/run.py imports config/resolve.py, io/report.py, scenarios.py, ...;
    io/run_files.py (from cli/run.py) does ``import uwteleop``, which brings the package's __init__ and
    the studies it imports.  What none of them imports stays out."""
    before = set(_jit._compiled_modules(tree))
    _edit(tree / "engine" / "step.py", "\n\ndef _later():\n    from ..cli import run\n    return run\n")
    added = set(_jit._compiled_modules(tree)) - before
    assert {"cli/run.py", "config/resolve.py", "io/report.py", "scenarios.py", "config_docs.py",
            "io/run_files.py", "__init__.py", "study/api.py"} <= added
    assert not added & {"cli/__init__.py", "app.py", "htmlreport.py", "linear/twoport.py"}


def test_cache_key_covers_the_compiled_source_the_patch_and_not_the_rest(tree):
    """The key changes with the patch flag and with the source of a compiled module or of one it
    imports, and comes back with the source; an edit outside the closure (a help string of the
    command line, the app, the HTML report, the config docs) keeps it, so the cache stays warm."""
    key = _jit._cache_key(tree, True)
    modules = _jit._compiled_modules(tree)
    assert _jit._cache_key(tree, False, modules) != key
    outside = ("cli/__init__.py", "cli/run.py", "app.py", "htmlreport.py", "config_docs.py", "io/report.py")
    for rel in outside:
        _edit(tree / rel)
    assert _jit._cache_key(tree, True) == key
    for inside in ("engine/step.py", "ndof/rbd.py", "blocks/slave.py", "system.py", "_jit.py"):
        original = (tree / inside).read_text()
        _edit(tree / inside)
        assert _jit._cache_key(tree, True) != key, inside
        (tree / inside).write_text(original)
        assert _jit._cache_key(tree, True, modules) == key, inside


def test_cache_dir_is_the_key_remembers_the_closure_and_clears_week_old_folders(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    base = tmp_path / "uwteleop" / "numba"
    base.mkdir(parents=True)
    old, recent, old_memo = base / "0123456789abcdef", base / "fedcba9876543210", base / "modules-old.txt"
    old.mkdir(), recent.mkdir(), old_memo.write_text("x.py")
    eight_days_ago = time.time() - 8 * 24 * 3600
    for p in (old, old_memo):
        os.utime(p, (eight_days_ago, eight_days_ago))
    here = _jit._cache_dir(True)
    assert here == base / _jit._cache_key(PACKAGE, True)[:16]
    assert here.is_dir() and recent.is_dir() and not old.exists() and not old_memo.exists()
    (memo,) = base.glob("modules-*.txt")
    assert memo.read_text().split("\n") == _jit._compiled_modules(PACKAGE)
    memo.write_text("_jit.py")               # the remembered closure is what the second call hashes
    assert _jit._cache_dir(True) == base / _jit._cache_key(PACKAGE, True, ["_jit.py"])[:16]
    assert _jit._cache_dir(False) != here


def test_unpatched_processes_use_their_own_cache_folder(tmp_path):
    """The bug this key fixes: ``UWTELEOP_NUMBA_REFPRUNE=0`` loaded the patched machine code from a warm
    cache.  Now the flag, known before the folder is chosen at import, picks the folder."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    script = ("import json, numba; from uwteleop import _jit; "
              "print(json.dumps([numba.config.CACHE_DIR, _jit.REFPRUNE_PATCHED]))")
    folders = {}
    for flag in ("1", "0"):
        res = subprocess.run([sys.executable, "-c", script], env=dict(env, XDG_CACHE_HOME=str(tmp_path),
                             UWTELEOP_NUMBA_REFPRUNE=flag), capture_output=True, text=True, timeout=300,
                             check=True)
        folder, patched = json.loads(res.stdout)
        assert patched is (flag == "1")
        assert Path(folder) == tmp_path / "uwteleop" / "numba" / _jit._cache_key(PACKAGE, patched)[:16]
        folders[flag] = folder
    assert folders["0"] != folders["1"]


# -- the patch checks what it replaces ----------------------------------------------------------------
def _numbas_method():
    from numba.core import callconv

    method = callconv.CPUCallConv.return_status_propagate
    return getattr(method, "__wrapped__", method)


def test_the_pinned_hash_is_numbas_method_and_with_it_the_patch_applies(monkeypatch, recwarn):
    from numba.core import callconv

    original = _numbas_method()
    assert hashlib.sha256(inspect.getsource(original).encode()).hexdigest() == _jit._PROPAGATE_SHA256
    monkeypatch.delenv("UWTELEOP_NUMBA_REFPRUNE", raising=False)
    monkeypatch.setattr(callconv.CPUCallConv, "return_status_propagate", original)
    assert _jit._mark_propagated_errors() is True
    patched = callconv.CPUCallConv.return_status_propagate
    assert patched._uwteleop and patched.__wrapped__ is original
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_another_numbas_method_is_not_replaced_and_one_line_says_so(monkeypatch):
    from numba.core import callconv

    def return_status_propagate(self, builder, status):         # a numba whose method changed
        return _numbas_method()(self, builder, status)

    monkeypatch.delenv("UWTELEOP_NUMBA_REFPRUNE", raising=False)
    monkeypatch.setattr(callconv.CPUCallConv, "return_status_propagate", return_status_propagate)
    with pytest.warns(RuntimeWarning) as caught:
        assert _jit._mark_propagated_errors() is False
    assert callconv.CPUCallConv.return_status_propagate is return_status_propagate   # left alone
    (w,) = caught
    message = str(w.message)
    assert "\n" not in message and "patch off" in message and "return_status_propagate" in message
    assert _jit._PROPAGATE_SHA256[:12] in message
