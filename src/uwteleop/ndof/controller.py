"""Controllers of the n-DOF teleoperator, at the control period T.

Slave: the adaptive sliding mode controller of eqs. (16)-(25) in task space with the environment folded
in (eq. 3, Pi = [J_s^-1; I_n]), on a **nominal** :class:`~uwteleop.ndof.arm.Arm` of its own (never the
truth plant's objects).  Written in joint space, eq. (18) is

    tau_s = J^T (Pi^T Phi_r alpha_hat - K_d phi - tau_d) = Y(q, v, v_r, a_r) theta_hat - J^T (K_d phi + tau_d)

with q_dot_r = J^-1 x_dot_r, q_ddot_r = J^-1 (x_ddot_r - Jdot q_dot_r): Pi x_dot_r and its derivative.
Signs as MODEL.md corrects them (the print has +K_d phi in eq. 18 and no minus in eq. 20).

Master: one disturbance observer per joint (eqs. 28-33) with force reflection (eq. 34), each the 1-DOF
:func:`uwteleop.control.master_control` on its own parameter/state vectors, designed by
:func:`uwteleop.control.dob_discrete`: one implementation of those equations for 1 and n DOF.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin

from .. import layout as L1
from ..control import dob_discrete, master_control
from .arm import Arm, Fluid, fluid_wrenches_kernel, link_columns_kernel

__all__ = ["Regressor", "ASMC", "JointDOB", "damped_inverse", "SingularityWarning"]


class SingularityWarning(UserWarning):
    """The slave's task Jacobian is close to singular: the damped inverse is in use."""


def damped_inverse(J: np.ndarray, damping: float, sigma_warn: float):
    """(J^-1 or its damped least-squares stand-in J^T (J J^T + d^2 I)^-1, sigma_min).

    The exact inverse while sigma_min(J) >= sigma_warn; below it the damped one (bounded joint rates at
    the cost of a tracking error ~ d^2 / sigma^2), and the caller warns (ours; the paper assumes J_s
    invertible, eq. 3).
    """
    s = np.linalg.svd(J, compute_uv=False)
    smin = float(s[-1])
    if smin >= sigma_warn:
        return np.linalg.inv(J), smin
    n = J.shape[0]
    return J.T @ np.linalg.inv(J @ J.T + damping * damping * np.eye(n)), smin


class Regressor:
    """Y(q, v, v_r, a_r, ...) theta = H a_r + C(q, v) v_r + G + F + D + J^T f_e   (eqs. 1-3, 17).

    Columns, in this order (``groups`` gives the slices):

    - ``rigid``: Pinocchio's joint-torque regressor (10 per body), two velocities by polarization
      (MODEL.md): Y(q, v, v_r, a_r) = Y0(q, 0, a_r) + 1/2 [Y0(q, v + v_r, 0) - Y0(q, v, 0) - Y0(q, v_r, 0)
      + Y0(q, 0, 0)];
    - ``added_mass``: one per hydrodynamic link, the Kirchhoff torque of its nominal M_A (theta: a scale,
      nominally 1), through the same polarization;
    - ``buoyancy``: one per link, its nominal buoyancy torque (a scale);
    - ``drag``: two per link, its nominal linear and quadratic drag torque at v (still water: the
      controller does not know the current; the current is part of rho, eq. 8);
    - ``friction``: b_i v_i and F_c,i tanh(v_i / v_eps) per joint (theta: b, F_c);
    - ``environment``: J^T n [n . a_r^x, n . xd_s, n . (x_s - x_s0), -1] while in contact (theta:
      m_e, b_e, k_e, k_e * distance; the surface normal n is assumed known).
    """

    def __init__(self, arm: Arm, normal=None, x_s0=None):
        self.arm = arm
        n, nl = arm.n, len(arm.hydro_links)
        self.n, self.nl = n, nl
        nb = arm.model.njoints - 1
        sizes = dict(rigid=10 * nb, added_mass=nl, buoyancy=nl, drag=2 * nl, friction=2 * n, environment=4)
        self.groups = {}
        i = 0
        for k, s in sizes.items():
            self.groups[k] = slice(i, i + s)
            i += s
        self.p = i
        self.normal = np.zeros(n) if normal is None else np.asarray(normal, float)
        self.x_s0 = np.zeros(n) if x_s0 is None else np.asarray(x_s0, float)
        theta = np.zeros(self.p)
        theta[self.groups["rigid"]] = arm.rigid_parameters()
        theta[self.groups["added_mass"]] = 1.0
        theta[self.groups["buoyancy"]] = 1.0
        theta[self.groups["drag"]] = 1.0
        theta[self.groups["friction"]] = np.concatenate([arm.damping, arm.coulomb])
        self.theta_nominal = theta  # environment: unknown, 0
        self._Z6 = np.zeros((nl, 6))
        self._WA = np.zeros((nl, 6))
        self._WB = np.zeros((nl, 6))
        self._WD = np.zeros((nl, 6))
        self._cols = np.zeros((n, nl))
        self._zero = np.zeros(n)
        self._still = np.zeros(3)
        self._still_fluid = Fluid()
        self._n_rigid = sizes["rigid"]
        self._n_inertial = sizes["rigid"] + nl

    def _inertial(self, q, v, a, Jj):
        """[rigid | added mass] columns of one-velocity inverse dynamics ID(q, v, a) (gravity included)."""
        arm = self.arm
        Yr = pin.computeJointTorqueRegressor(arm.model, arm.data, q, v, a)
        if not self.nl:
            return Yr
        out = np.empty((self.n, self._n_inertial))
        out[:, : self._n_rigid] = Yr
        arm._fluid(q, v, a, self._still_fluid)
        link_columns_kernel(Jj, arm._WA, self._cols)
        out[:, self._n_rigid :] = self._cols
        return out

    def columns(self, q, v, v_r, a_r, x=None, xd=None, xdd_r=None, J=None, gate=0.0):
        """Y (n, p) at the state (q, v) with the references (v_r, a_r); task terms for the environment."""
        arm, nl = self.arm, self.nl
        Jj = arm.joint_jacobians(q) if nl else None
        z = self._zero
        Y0 = self._inertial
        Yi = Y0(q, z, a_r, Jj) + 0.5 * (
            Y0(q, v + v_r, z, Jj) - Y0(q, v, z, Jj) - Y0(q, v_r, z, Jj) + Y0(q, z, z, Jj)
        )
        return self._assemble(Yi, q, v, Jj, x, xd, xdd_r, J, gate)

    def columns_actual(self, q, v, a, x=None, xd=None, xdd=None, J=None, gate=0.0):
        """Y(q, v, v, a): the regressor of the actual motion (one Pinocchio call; for W of eq. 24)."""
        Jj = self.arm.joint_jacobians(q) if self.nl else None
        return self._assemble(self._inertial(q, v, a, Jj), q, v, Jj, x, xd, xdd, J, gate)

    def _assemble(self, Yi, q, v, Jj, x, xd, xdd_r, J, gate):
        arm, nl, n = self.arm, self.nl, self.n
        Y = np.zeros((n, self.p))
        g = self.groups
        Y[:, : g["added_mass"].stop] = Yi
        if nl:
            # buoyancy and drag at (q, v), still water: one kernel pass with linear drag, one with quadratic
            pin.forwardKinematics(arm.model, arm.data, q, v)
            for l, j in enumerate(arm.hydro_joints):
                arm._V[l] = arm.data.v[j].vector
                arm._Rj[l] = arm.data.oMi[j].rotation
            fluid_wrenches_kernel(
                arm._V,
                self._Z6,
                arm._Rj,
                arm.A,
                arm.Rjh,
                arm.MA,
                arm.Dl,
                self._Z6,
                arm.rhoV,
                self._still,
                arm.g,
                self._WA,
                self._WB,
                self._WD,
            )
            link_columns_kernel(Jj, self._WB, self._cols)
            Y[:, g["buoyancy"]] = self._cols
            link_columns_kernel(Jj, self._WD, self._cols)
            d = g["drag"]
            Y[:, d.start : d.start + nl] = self._cols
            fluid_wrenches_kernel(
                arm._V,
                self._Z6,
                arm._Rj,
                arm.A,
                arm.Rjh,
                arm.MA,
                self._Z6,
                arm.Dq,
                arm.rhoV,
                self._still,
                arm.g,
                self._WA,
                self._WB,
                self._WD,
            )
            link_columns_kernel(Jj, self._WD, self._cols)
            Y[:, d.start + nl : d.stop] = self._cols
        f = g["friction"]
        Y[np.arange(n), f.start + np.arange(n)] = v
        Y[np.arange(n), f.start + n + np.arange(n)] = np.tanh(v / arm.v_eps)
        if gate and J is not None:
            nrm = self.normal
            jn = J.T @ nrm
            e = g["environment"]
            Y[:, e.start + 0] = jn * float(nrm @ xdd_r)
            Y[:, e.start + 1] = jn * float(nrm @ xd)
            Y[:, e.start + 2] = jn * float(nrm @ (x - self.x_s0))
            Y[:, e.start + 3] = -jn
        return Y


class ASMC:
    """Task-space ASMC (eqs. 16-25).  State is a dict passed in and returned (DESIGN.md):

    ``theta_hat`` (p,), ``eta_hat`` (3,), ``W`` (n, p) filtered regressor, ``tau_f`` (n,) filtered torque,
    ``v_prev`` (n,) last joint velocity (backward-difference acceleration for W), ``v_mf`` (n,).
    """

    def __init__(self, arm: Arm, asmc, T: float, normal, x_s0):
        self.arm = arm
        self.reg = Regressor(arm, normal, x_s0)
        self.a = asmc
        self.T = T
        self.af = math.exp(-asmc.lambda_f * T)
        g = self.reg.groups
        gam = np.zeros(self.reg.p)
        for k, G in zip(("rigid", "added_mass", "buoyancy", "drag", "friction"), asmc.Gamma, strict=True):
            gam[g[k]] = G
        gam[g["environment"]] = asmc.Gamma_e
        self.Gamma = gam
        # parameters that are physically non-negative: projected onto >= 0 after each update (ours)
        pos = np.zeros(self.reg.p, dtype=bool)
        for k in ("added_mass", "buoyancy", "drag", "friction"):
            pos[g[k]] = True
        pos[g["environment"].start : g["environment"].start + 3] = True
        self.positive = pos
        self.warned = False
        self.sigma_min = math.inf

    def initial_state(self, q0, v0):
        n, p = self.arm.n, self.reg.p
        return dict(
            theta_hat=self.reg.theta_nominal.copy(),
            eta_hat=np.array(self.a.eta_hat0, float),
            W=np.zeros((n, p)),
            tau_f=np.zeros(n),
            v_prev=np.array(v0, float),
            v_mf=None,
        )

    def step(self, t, q, v, x_d, xd_d, xdd_d, f_s, st):
        """tau_s at one sample and the new state.  Returns (tau_s, phi, e, st)."""
        a, T, arm, reg = self.a, self.T, self.arm, self.reg
        x, J, _ = arm.task(q, v)
        Jd = arm.task_jacobian_dot(q, v)
        Jinv, smin = damped_inverse(J, a.damping, a.sigma_warn)
        self.sigma_min = min(self.sigma_min, smin)
        if smin < a.sigma_warn and not self.warned:
            warnings.warn(
                f"t = {t:.4g} s: the slave's task Jacobian is near singular (sigma_min = {smin:.3g} < "
                f"asmc.sigma_warn = {a.sigma_warn}); using the damped inverse with asmc.damping = "
                f"{a.damping} (tracking degrades near the singularity)",
                SingularityWarning,
                stacklevel=3,
            )
            self.warned = True
        xd = J @ v
        lam = a.Lambda
        e = x - x_d
        e_dot = xd - xd_d
        phi = e_dot + lam * e  # eq. (16)
        xd_r = xd_d - lam * e  # eq. (16)
        xdd_r = xdd_d - lam * e_dot
        qd_r = Jinv @ xd_r  # Pi x_dot_r, eq. (3)
        qdd_r = Jinv @ (xdd_r - Jd @ qd_r)  # d/dt (Pi x_dot_r)
        s = Jinv @ phi  # Pi phi (joint part)
        gate = 1.0 if float(f_s @ f_s) > 0.0 else 0.0
        Y = reg.columns(q, v, qd_r, qdd_r, x, xd, xdd_r, J, gate)  # eq. (17)
        th = st["theta_hat"]
        eta_h = st["eta_hat"]
        qn = float(np.linalg.norm(q))
        vn2 = float(v @ v)
        eta = eta_h[0] + eta_h[1] * qn + eta_h[2] * vn2
        nphi = float(np.linalg.norm(phi))
        tau_d = eta * phi / max(nphi, a.eps)  # eq. (19), boundary layer
        tau_s = Y @ th - J.T @ (a.K_d * phi + tau_d)  # eq. (18), -K_d: MODEL.md
        # composite term: W = lambda_f/(s + lambda_f) [Y(q, v, v, a)], E_w = W theta_hat - tau_f   (24), (25)
        grad = Y.T @ s
        if a.composite:
            acc = (v - st["v_prev"]) / T
            xdd = J @ acc + Jd @ v
            Ya = reg.columns_actual(q, v, acc, x, xd, xdd, J, gate)
            W = self.af * st["W"] + (1.0 - self.af) * Ya  # eq. (24)
            e_w = W @ th - st["tau_f"]  # eq. (25), joint space
            grad = grad + W.T @ e_w
            st["W"] = W
        th = th - T * self.Gamma * grad  # eq. (20), sign: MODEL.md
        th[self.positive] = np.maximum(th[self.positive], 0.0)
        if nphi > a.eps:  # dead zone (ours)
            eta_h = eta_h + T * np.array(a.Omega) * nphi * np.array([1.0, qn, vn2])  # eqs. (21)-(23)
        st["theta_hat"] = th
        st["eta_hat"] = eta_h
        st["tau_f"] = self.af * st["tau_f"] + (1.0 - self.af) * tau_s  # tau_f of eq. (25)
        st["v_prev"] = v.copy()
        return tau_s, phi, e, st


class JointDOB:
    """Per-joint DOB + force reflection of the master (eqs. 28-34), each joint the 1-DOF kernel.

        tau_m,i = Zhat_m,i q_m,i - (J_m^T f_r)_i,   Zhat_m,i q_m,i = b_n,i v_i           (34), MODEL.md
        d_hat_i = Q (Z^q_m,i q_m,i - u_m,i - tau_h,i),   u_m,i = tau_m,i - d_hat_i       (28)-(33)

    with the measured hand torque tau_h = J_m^T f_h, m_n,i = the diagonal of the nominal master inertia at
    q_m0 and b_n,i its URDF damping.  Coupling, gravity and friction are the disturbance it cancels.
    """

    def __init__(self, m_n, b_n, dob, T: float, reflection: bool, q0):
        n = len(m_n)
        self.n = n
        self.p = np.zeros((n, L1.N_P))
        self.c = np.zeros((n, L1.N_C))
        for i in range(n):
            p = self.p[i]
            p[L1.P_REFLECT] = float(reflection)
            p[L1.P_B_N] = b_n[i]
            p[L1.P_DOB_ON] = float(dob.enabled)
            Ad, Bd, Cd, Dd = dob_discrete(dob.tau_c, m_n[i], b_n[i], T, dob.method)
            p[L1.P_DOB_A00 : L1.P_DOB_A22 + 1] = Ad.ravel()
            p[L1.P_DOB_BQ0 : L1.P_DOB_BQ2 + 1] = Bd[:, 0]
            p[L1.P_DOB_BW0 : L1.P_DOB_BW2 + 1] = Bd[:, 1]
            p[L1.P_DOB_C0 : L1.P_DOB_C2 + 1] = Cd[0]
            p[L1.P_DOB_DQ], p[L1.P_DOB_DW] = Dd[0, 0], Dd[0, 1]
            if dob.enabled and q0[i] != 0.0:
                # at rest at q0: a constant q_m passes through Q Z^q as 0 (as the 1-DOF engine does)
                self.c[i, L1.C_Z0 : L1.C_Z2 + 1] = np.linalg.solve(np.eye(3) - Ad, Bd[:, 0] * q0[i])

    def step(self, q, v, tau_h, tau_r):
        """(tau_m, u_m, d_hat), each (n,), at one sample; updates the observer states."""
        tau_m = np.empty(self.n)
        u_m = np.empty(self.n)
        d_hat = np.empty(self.n)
        for i in range(self.n):
            tau_m[i], u_m[i], d_hat[i] = master_control(
                float(q[i]), float(v[i]), float(tau_h[i]), float(tau_r[i]), self.c[i], self.p[i]
            )
        return tau_m, u_m, d_hat
