"""The one compilation setting of every kernel.

``error_model="numpy"``: a float division by zero gives inf/nan as IEEE says (caught by the divergence
check) instead of a Python exception, which spares a branch at every division of the hot loop.  No
fastmath: results stay bit-identical to the uncompiled source (``NUMBA_DISABLE_JIT=1``).
"""

import warnings

from numba import njit
from numba.core.errors import NumbaPerformanceWarning

# jit_loop below asks for parallel=True on purpose, for its compilation pipeline, with nothing to split
warnings.filterwarnings("ignore", message=r"\s*The keyword argument 'parallel=True' was specified",
                        category=NumbaPerformanceWarning)

jit = njit(cache=True, error_model="numpy")

# Small per-sample stages that the loop calls with array arguments: inlined into their caller at
# numba's level, so that no array struct is passed per call (measured: 2.6 -> 2.0 ms per 10 s run).
jit_inline = njit(cache=True, error_model="numpy", inline="always")

# The run loop.  parallel=True without any prange: no work is split over threads, but numba's
# parallel pipeline compiles this loop over the inlined stages markedly faster (measured 2.2 -> 1.4 ms
# per 10 s run, same results bit for bit; benchmarks/RESULTS.md).
jit_loop = njit(cache=True, error_model="numpy", parallel=True)
