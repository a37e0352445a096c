"""The one compilation setting of every kernel.

``error_model="numpy"``: a float division by zero gives inf/nan as IEEE says (caught by the divergence
check) instead of a Python exception, which spares a branch at every division of the hot loop.  No
fastmath: results stay bit-identical to the uncompiled source (``NUMBA_DISABLE_JIT=1``).
"""

from numba import njit

jit = njit(cache=True, error_model="numpy")

# Small per-sample stages that the loop calls with array arguments: inlined into their caller at
# numba's level, so that no array struct is passed per call (measured: 2.8 -> see benchmarks).
jit_inline = njit(cache=True, error_model="numpy", inline="always")
