"""Index layout of the flat float64 arrays the compiled loop works on.

The compiled kernels take the parameters as one vector ``p`` (so a batch is a 2-D array, one row a run),
the plant state as four scalars and the controller state as one vector ``c``.  These module constants
are read by numba at compile time.  ``pack`` in :mod:`uwteleop.sim` fills ``p`` from a Config.
"""

from __future__ import annotations

_P = """
M_TOT M_OP B_OP K_OP B_M F_C F_V F_S V_ST V_EPS
M_S B_S DIST_DAMPING ENV_ON M_E B_E K_E X_WALL UNILATERAL
REFLECT B_N DOB_ON
DOB_A00 DOB_A01 DOB_A02 DOB_A10 DOB_A11 DOB_A12 DOB_A20 DOB_A21 DOB_A22
DOB_BQ0 DOB_BQ1 DOB_BQ2 DOB_BW0 DOB_BW1 DOB_BW2 DOB_C0 DOB_C1 DOB_C2 DOB_DQ DOB_DW
LAMBDA K_D GAMMA0 GAMMA1 GAMMA2 OMEGA0 OMEGA1 OMEGA2 EPS COMPOSITE LAMBDA_F AF
A_M_FILTERED LAMBDA_A AA
T H STATE_LIMIT
""".split()

_C = """
Z0 Z1 Z2 ALPHA0 ALPHA1 ALPHA2 ETA0 ETA1 ETA2 VSF XSF TAUF VMF
""".split()

# Logged signals, one column each, in this order (the CSV's order after t).
LOG_NAMES = (
    "t", "x_m", "v_m", "a_m", "x_s", "v_s", "f_op", "f_h", "f_s", "tau_m", "u_m", "tau_s",
    "d_hat", "e", "phi", "alpha_hat_0", "alpha_hat_1", "alpha_hat_2",
    "eta_hat_0", "eta_hat_1", "eta_hat_2", "m_ad", "d", "tau_dist",
)

for _i, _n in enumerate(_P):
    globals()["P_" + _n] = _i
for _i, _n in enumerate(_C):
    globals()["C_" + _n] = _i
for _i, _n in enumerate(LOG_NAMES):
    globals()["L_" + _n.upper()] = _i

N_P = len(_P)
N_C = len(_C)
N_LOG = len(LOG_NAMES)
P_NAMES = tuple(_P)
C_NAMES = tuple(_C)

# Signals that the divergence check watches, by the code the kernel returns.
WATCHED = ("x_m", "v_m", "x_s", "v_s", "u_m", "tau_s", "alpha_hat", "eta_hat")
