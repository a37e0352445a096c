"""What made a result: the library versions and the CPU, recorded in every run folder (``metrics.json``
``versions``), every study (``study.nc`` attribute ``versions``) and shown by ``uwteleop report``.

Why the CPU: a switching quantity (TDPA's force after a packet loss) amplifies last-bit differences,
and the last bits depend on the CPU's vector features, the libm and the numpy build (issue 24: 5.83 N
on one AMD EPYC where another machine printed 5.53 N).  Recording them makes such a difference
explainable after the fact.

    versions()  ->  {"uwteleop", "python", "numpy", "scipy", "numba", ["pinocchio", "control"] if the
                     process imported them, "machine", "cpu", "numpy_simd", [OPENBLAS_CORETYPE, ...]}
    versions(optional=(), installed=("xarray", ...))  ->  the same with the named distributions'
                     installed versions (a study: the same keys whatever the process imported before,
                     so two runs of one study give identical datasets)

Every value is a string; a library that is absent is left out.
"""

from __future__ import annotations

import os
import platform
import sys

__all__ = ["versions", "cpu_model"]

# optional libraries of a run's numerics: recorded when the process has imported them (a 1-DOF run
# never imports pinocchio, so importing it here would only cost time and say nothing about the result)
_OPTIONAL = ("pinocchio", "control")
# distribution names where they differ from the module's
_DIST = {"pinocchio": "pin"}
# environment variables that change numerical results on the same machine (not OMP_NUM_THREADS:
# Dask's LocalCluster sets it in this process, and the loops are single-threaded)
_ENV = ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES", "NUMBA_DISABLE_JIT", "NUMBA_CPU_NAME")


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; else ``platform.processor()``; else "unknown")."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip() or "unknown"
    except OSError:
        pass
    return platform.processor() or "unknown"


def _numpy_simd() -> str:
    """numpy's baseline and the dispatched CPU features this CPU has (the kernels numpy picks)."""
    try:
        from numpy._core import _multiarray_umath as m
    except ImportError:                      # numpy 1.x
        try:
            from numpy.core import _multiarray_umath as m
        except ImportError:
            return "unknown"
    base = list(getattr(m, "__cpu_baseline__", []))
    feats = getattr(m, "__cpu_features__", {})
    have = [k for k in getattr(m, "__cpu_dispatch__", []) if feats.get(k)]
    return " ".join([*base, *have]) or "none"


def versions(optional=_OPTIONAL, installed=()) -> dict[str, str]:
    """The versions of the software in this process and the machine it runs on (see the module):
    ``optional`` libraries if imported, ``installed`` ones if installed (no import)."""
    import importlib.metadata

    import numba
    import numpy
    import scipy

    from ._version import __version__

    out = {"uwteleop": __version__, "python": platform.python_version(), "numpy": numpy.__version__,
           "scipy": scipy.__version__, "numba": numba.__version__}
    for name in optional:
        mod = sys.modules.get(name)
        if mod is not None and isinstance(getattr(mod, "__version__", None), str):
            out[name] = mod.__version__
    for name in installed:
        try:
            out[name] = importlib.metadata.version(_DIST.get(name, name))
        except importlib.metadata.PackageNotFoundError:
            pass
    out.update(machine=platform.machine() or "unknown", cpu=cpu_model(), numpy_simd=_numpy_simd())
    for var in _ENV:
        if os.environ.get(var):
            out[var] = os.environ[var]
    return out
