"""An n-DOF arm in water (or air): rigid body from a URDF through Pinocchio, hydrodynamics per link.

Eq. (1) of the paper, slave arm with n joints:

    H(q) a + C(q, v) v + G(q) + F(q, v) + D(q, v) = tau_s - J_s^T f_s                              (1)

with, per link l (MODEL.md, "The n-DOF system"):

- **added mass** inside H: a constant symmetric 6x6 M_A,l in the link's hydrodynamic frame (origin at the
  centre of buoyancy, axes of the link), the Kirchhoff wrench  -(M_A alpha_h + v_h x* M_A v_h)  applied
  to the body as an external wrench through ``pinocchio.rnea(..., fext)``, and
  H_total = crba + sum_l J_l^T M_A,l J_l.  Added mass acts on the body's velocity relative to still
  water (a current enters the drag only: a uniform current's own acceleration is neglected, ours);
- **buoyancy** rho V g up, at the centre of buoyancy, independent of the link's mass (part of G);
- **drag** D_lin v_rel + D_quad |v_rel| v_rel (elementwise, hydrodynamic frame) on the velocity relative to
  the ocean current v_c (world frame, constant or a function of time);
- **seal friction** F = b v + F_c tanh(v / v_eps) per joint, from the URDF's ``<dynamics damping friction>``
  (tanh: a smooth sign, so the plant is an ODE).

Spatial vectors are Pinocchio's: motion [linear; angular], force [force; moment], in the local frame.
The per-link hydrodynamics is one compiled pass over all links (:func:`fluid_wrenches_kernel`).

Files: ``arm.urdf`` and ``hydro.yaml`` in one folder (see ``docs/ndof.md`` and the presets in
``uwteleop/ndof/data``).  Every loading error names the file, the link and the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml
from numba import njit

from ..errors import ConfigError

__all__ = [
    "Arm",
    "Fluid",
    "load_arm",
    "preset_dir",
    "PRESETS",
    "cylinder_added_mass",
    "cylinder_quadratic_drag",
    "fluid_wrenches_kernel",
    "solve_kernel",
]

DATA = Path(__file__).parent / "data"
PRESETS = ("planar2", "oberon3", "alpha3", "planar2_master", "phantom3")
_AXES = {"x": 0, "y": 1, "z": 2}


def preset_dir(name: str) -> Path:
    """Folder of a preset shipped with the package (``arm.urdf`` + ``hydro.yaml``)."""
    if name not in PRESETS:
        raise ConfigError(f"arm preset {name!r}: must be one of {', '.join(PRESETS)} (or give a folder)")
    return DATA / name


@dataclass(frozen=True)
class Fluid:
    """Truth modifiers of the hydrodynamics at one instant (all 1 and no current: the file's values).

    s_A, s_B, s_D, s_F scale added mass, buoyancy, drag and seal friction; v_c is the ocean current
    [m/s], world frame, shape (3,).
    """

    s_A: float = 1.0
    s_B: float = 1.0
    s_D: float = 1.0
    s_F: float = 1.0
    v_c: tuple = (0.0, 0.0, 0.0)


STILL = Fluid()


# --------------------------------------------------------------------------------------------------
# Closed forms of a circular cylinder (uuv_simulator HydrodynamicModel.cc, Schjolberg 1994, with the two
# bugs MODEL.md names corrected)
# --------------------------------------------------------------------------------------------------
def cylinder_added_mass(rho: float, r: float, L: float, axis: str = "z") -> np.ndarray:
    """6x6 added mass of a slender circular cylinder about its centre, axes of its frame.

    transverse rho pi r^2 L (both axes), axial 0 (slender body), rotation about a transverse axis
    rho pi r^2 L^3 / 12, about its own axis 0 (an ideal fluid does not follow a spinning circle).
    """
    m_t = rho * math.pi * r * r * L
    i_t = m_t * L * L / 12.0
    k = _AXES[axis]
    lin = np.full(3, m_t)
    ang = np.full(3, i_t)
    lin[k] = 0.0
    ang[k] = 0.0
    return np.diag(np.concatenate([lin, ang]))


def cylinder_quadratic_drag(
    rho: float, r: float, L: float, cd: float, cd_axial: float, axis: str = "z"
) -> np.ndarray:
    """Diagonal quadratic drag (6,) of a cylinder: force = -D |v| v per component.

    transverse 1/2 rho C_d (2 r L) (side area 2 r L, MODEL.md), axial 1/2 rho C_ax pi r^2, rotation
    about a transverse axis: the strip integral of 1/2 rho C_d 2 r |w s| w s * s over s in [-L/2, L/2],
    rho C_d r L^4 / 32; about its own axis 0.
    """
    k = _AXES[axis]
    lin = np.full(3, 0.5 * rho * cd * 2.0 * r * L)
    lin[k] = 0.5 * rho * cd_axial * math.pi * r * r
    ang = np.full(3, rho * cd * r * L**4 / 32.0)
    ang[k] = 0.0
    return np.concatenate([lin, ang])


# --------------------------------------------------------------------------------------------------
# Compiled per-link hydrodynamics
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def fluid_wrenches_kernel(V, Acc, Rj, A, Rjh, MA, Dl, Dq, rhoV, v_c, g, WA, WB, WD):
    """Fluid wrenches on every link, in its joint's local frame (filled into WA, WB, WD, shape (nl, 6)).

    Inputs per link l: joint spatial velocity V[l] and acceleration Acc[l] (local, (6,)), joint rotation
    in the world Rj[l] (3x3), motion transform joint -> hydrodynamic frame A[l] (6x6), rotation of the
    hydrodynamic frame in the joint frame Rjh[l], added mass MA[l] (6x6), drag Dl[l], Dq[l] (6,),
    displaced mass rhoV[l]; current v_c (3,) and gravity g (3,), world frame.

        WA = -(M_A alpha_h + v_h x* M_A v_h)          Kirchhoff (added mass), at unit scale
        WB = [R_wh^T (-rho V g); 0]                     buoyancy at the centre of buoyancy
        WD = -(D_lin v_rel + D_quad |v_rel| v_rel),  v_rel = v_h - [R_wh^T v_c; 0]
    and each is brought back to the joint frame by the dual transform A^T.
    """
    nl = V.shape[0]
    vh = np.empty(6)
    ah = np.empty(6)
    p = np.empty(6)
    w = np.empty(6)
    for l in range(nl):
        for i in range(6):
            s = 0.0
            t = 0.0
            for k in range(6):
                s += A[l, i, k] * V[l, k]
                t += A[l, i, k] * Acc[l, k]
            vh[i] = s
            ah[i] = t
        for i in range(6):
            s = 0.0
            for k in range(6):
                s += MA[l, i, k] * vh[k]
            p[i] = s
        # momentum rate M_A a + v x* (M_A v);  v = [u; om], h = [h_f; h_n]:
        #   v x* h = [om x h_f; u x h_f + om x h_n]
        u0, u1, u2, o0, o1, o2 = vh[0], vh[1], vh[2], vh[3], vh[4], vh[5]
        cf0 = o1 * p[2] - o2 * p[1]
        cf1 = o2 * p[0] - o0 * p[2]
        cf2 = o0 * p[1] - o1 * p[0]
        cn0 = u1 * p[2] - u2 * p[1] + o1 * p[5] - o2 * p[4]
        cn1 = u2 * p[0] - u0 * p[2] + o2 * p[3] - o0 * p[5]
        cn2 = u0 * p[1] - u1 * p[0] + o0 * p[4] - o1 * p[3]
        for i in range(6):
            s = 0.0
            for k in range(6):
                s += MA[l, i, k] * ah[k]
            w[i] = s
        w[0] += cf0
        w[1] += cf1
        w[2] += cf2
        w[3] += cn0
        w[4] += cn1
        w[5] += cn2
        for i in range(6):
            w[i] = -w[i]
        _back(A, l, w, WA)
        # R_wh = Rj Rjh; world vectors into the hydrodynamic frame: R_wh^T x
        for i in range(3):
            bw = 0.0
            cw = 0.0
            for k in range(3):
                r_ki = 0.0
                for m in range(3):
                    r_ki += Rj[l, k, m] * Rjh[l, m, i]
                bw += r_ki * g[k]
                cw += r_ki * v_c[k]
            w[i] = -rhoV[l] * bw
            w[i + 3] = 0.0
            p[i] = vh[i] - cw  # relative linear velocity (reuses p)
            p[i + 3] = vh[i + 3]
        _back(A, l, w, WB)
        for i in range(6):
            w[i] = -(Dl[l, i] * p[i] + Dq[l, i] * abs(p[i]) * p[i])
        _back(A, l, w, WD)


@njit(cache=True)
def _back(A, l, w, out):
    """out[l] = A[l]^T w: a wrench of the hydrodynamic frame expressed in the joint frame."""
    for i in range(6):
        s = 0.0
        for k in range(6):
            s += A[l, k, i] * w[k]
        out[l, i] = s


@njit(cache=True)
def added_mass_matrix_kernel(Jj, A, MA, out):
    """out = sum_l (A_l J_l)^T M_A,l (A_l J_l): the added mass inside H (n x n, MODEL.md)."""
    nl, _, n = Jj.shape
    Jh = np.empty((6, n))
    MJ = np.empty((6, n))
    for i in range(n):
        for j in range(n):
            out[i, j] = 0.0
    for l in range(nl):
        for i in range(6):
            for c in range(n):
                s = 0.0
                for k in range(6):
                    s += A[l, i, k] * Jj[l, k, c]
                Jh[i, c] = s
        for i in range(6):
            for c in range(n):
                s = 0.0
                for k in range(6):
                    s += MA[l, i, k] * Jh[k, c]
                MJ[i, c] = s
        for r in range(n):
            for c in range(n):
                s = 0.0
                for k in range(6):
                    s += Jh[k, r] * MJ[k, c]
                out[r, c] += s


@njit(cache=True)
def total_mass_kernel(Hu, HA, s_A, out):
    """out = sym(Hu) + s_A sym(HA): crba's upper triangle completed, plus the added mass."""
    n = Hu.shape[0]
    for i in range(n):
        for j in range(i, n):
            v = Hu[i, j] + s_A * 0.5 * (HA[i, j] + HA[j, i])
            out[i, j] = v
            out[j, i] = v


@njit(cache=True)
def solve_kernel(H, b):
    """x = H^-1 b for a small SPD H (Cholesky; what np.linalg.solve costs 15 us of overhead for)."""
    n = H.shape[0]
    Lm = np.zeros((n, n))
    for j in range(n):
        s = H[j, j]
        for k in range(j):
            s -= Lm[j, k] * Lm[j, k]
        if s <= 0.0:
            return np.linalg.solve(H, b)
        Lm[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = H[i, j]
            for k in range(j):
                s -= Lm[i, k] * Lm[j, k]
            Lm[i, j] = s / Lm[j, j]
    y = np.empty(n)
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= Lm[i, k] * y[k]
        y[i] = s / Lm[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= Lm[k, i] * x[k]
        x[i] = s / Lm[i, i]
    return x


@njit(cache=True)
def kirchhoff_columns_kernel(Jj, Jdv, Jdr, A, MA, v, v_r, a_r, out):
    """out[:, l] = the Kirchhoff (added-mass) joint torque of link l, polarized in (v, v_r)  (MODEL.md):

        J_l^T [ M_A (J_l a_r + 1/2 (Jdot_l(v) v_r + Jdot_l(v_r) v)) + 1/2 (V x* M_A V_r + V_r x* M_A V) ]

    with J_l = A_l J_j (hydrodynamic frame), V = J_l v, V_r = J_l v_r; Jdv, Jdr: the local joint
    Jacobians' time variations along v and v_r.  With v_r = v it is the one-velocity Kirchhoff torque
    J_l^T (M_A alpha + V x* M_A V); it equals the polarization of :func:`fluid_wrenches_kernel`'s WA
    through inverse dynamics, without the forward-kinematics passes.
    """
    nl, _, n = Jj.shape
    Jh = np.empty((6, n))
    V = np.empty(6)
    Vr = np.empty(6)
    al = np.empty(6)
    p = np.empty(6)
    pr = np.empty(6)
    h = np.empty(6)
    for l in range(nl):
        for i in range(6):
            sv = 0.0
            sr = 0.0
            sa = 0.0
            for c in range(n):
                jh = 0.0
                jdv = 0.0
                jdr = 0.0
                for k in range(6):
                    jh += A[l, i, k] * Jj[l, k, c]
                    jdv += A[l, i, k] * Jdv[l, k, c]
                    jdr += A[l, i, k] * Jdr[l, k, c]
                Jh[i, c] = jh
                sv += jh * v[c]
                sr += jh * v_r[c]
                sa += jh * a_r[c] + 0.5 * (jdv * v_r[c] + jdr * v[c])
            V[i] = sv
            Vr[i] = sr
            al[i] = sa
        for i in range(6):
            s1 = 0.0
            s2 = 0.0
            s3 = 0.0
            for k in range(6):
                s1 += MA[l, i, k] * Vr[k]
                s2 += MA[l, i, k] * V[k]
                s3 += MA[l, i, k] * al[k]
            pr[i] = s1
            p[i] = s2
            h[i] = s3
        # h += 1/2 (V x* pr + Vr x* p);  v x* f = [om x f_f; u x f_f + om x f_n]
        for a, b in ((V, pr), (Vr, p)):
            h[0] += 0.5 * (a[4] * b[2] - a[5] * b[1])
            h[1] += 0.5 * (a[5] * b[0] - a[3] * b[2])
            h[2] += 0.5 * (a[3] * b[1] - a[4] * b[0])
            h[3] += 0.5 * (a[1] * b[2] - a[2] * b[1] + a[4] * b[5] - a[5] * b[4])
            h[4] += 0.5 * (a[2] * b[0] - a[0] * b[2] + a[5] * b[3] - a[3] * b[5])
            h[5] += 0.5 * (a[0] * b[1] - a[1] * b[0] + a[3] * b[4] - a[4] * b[3])
        for r in range(n):
            sc = 0.0
            for k in range(6):
                sc += Jh[k, r] * h[k]
            out[r, l] = sc


@njit(cache=True)
def link_columns_kernel(Jj, W, out):
    """out[:, l] = -J_l^T W[l]: the joint torque that inverse dynamics adds for a wrench W[l] on link l."""
    nl, _, n = Jj.shape
    for l in range(nl):
        for r in range(n):
            s = 0.0
            for k in range(6):
                s += Jj[l, k, r] * W[l, k]
            out[r, l] = -s


# --------------------------------------------------------------------------------------------------
# Loading and validation
# --------------------------------------------------------------------------------------------------
def _err(file, msg):
    return ConfigError(f"{file}: {msg}")


def _numbers(file, where, value, n, *, positive=False, nonneg=False):
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise _err(file, f"{where} = {value!r}: must be a list of {n} numbers")
    out = []
    for i, x in enumerate(value):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise _err(file, f"{where}[{i}] = {x!r}: must be a finite number")
        if positive and not x > 0:
            raise _err(file, f"{where}[{i}] = {x!r}: must be > 0")
        if nonneg and not x >= 0:
            raise _err(file, f"{where}[{i}] = {x!r}: must be >= 0")
        out.append(float(x))
    return np.array(out)


def _number(file, where, value, *, positive=False, nonneg=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _err(file, f"{where} = {value!r}: must be a finite number")
    if positive and not value > 0:
        raise _err(file, f"{where} = {value!r}: must be > 0")
    if nonneg and not value >= 0:
        raise _err(file, f"{where} = {value!r}: must be >= 0")
    return float(value)


_CYL_KEYS = {
    "type",
    "radius",
    "length",
    "axis",
    "center_of_buoyancy",
    "volume",
    "drag_coefficient",
    "axial_drag_coefficient",
    "linear_drag",
    "quadratic_drag",
}
_GEN_KEYS = {"added_mass", "linear_drag", "quadratic_drag", "volume", "center_of_buoyancy"}


def _link_hydro(file, name, block, rho):
    """(M_A 6x6, D_lin (6,), D_quad (6,), V, cob (3,), R_jh 3x3) of one link's YAML block."""
    where = f"link {name!r}"
    if not isinstance(block, dict):
        raise _err(file, f"{where}: must be a table of fields, got {block!r}")
    kind = block.get("type", "general")
    if kind == "cylinder":
        unknown = set(block) - _CYL_KEYS
        if unknown:
            raise _err(
                file,
                f"{where}: unknown field(s) {', '.join(sorted(unknown))}; allowed: "
                + ", ".join(sorted(_CYL_KEYS)),
            )
        for key in ("radius", "length"):
            if key not in block:
                raise _err(file, f"{where}: missing field {key!r} (type: cylinder)")
        r = _number(file, f"{where}, field radius", block["radius"], positive=True)
        L = _number(file, f"{where}, field length", block["length"], positive=True)
        axis = block.get("axis", "z")
        if axis not in _AXES:
            raise _err(file, f"{where}, field axis = {axis!r}: must be one of x, y, z")
        cd = _number(
            file, f"{where}, field drag_coefficient", block.get("drag_coefficient", 1.2), nonneg=True
        )
        cda = _number(
            file,
            f"{where}, field axial_drag_coefficient",
            block.get("axial_drag_coefficient", 0.2),
            nonneg=True,
        )
        M_A = cylinder_added_mass(rho, r, L, axis)
        Dq = cylinder_quadratic_drag(rho, r, L, cd, cda, axis)
        if "quadratic_drag" in block:
            Dq = _numbers(file, f"{where}, field quadratic_drag", block["quadratic_drag"], 6, nonneg=True)
        Dl = (
            _numbers(file, f"{where}, field linear_drag", block["linear_drag"], 6, nonneg=True)
            if "linear_drag" in block
            else np.zeros(6)
        )
        V = math.pi * r * r * L
        if "volume" in block:
            V = _number(file, f"{where}, field volume", block["volume"], positive=True)
    elif kind == "general":
        unknown = set(block) - _GEN_KEYS - {"type"}
        if unknown:
            raise _err(
                file,
                f"{where}: unknown field(s) {', '.join(sorted(unknown))}; allowed: "
                + ", ".join(sorted(_GEN_KEYS))
                + " (or type: cylinder)",
            )
        for key in ("added_mass", "volume"):
            if key not in block:
                raise _err(file, f"{where}: missing field {key!r}")
        rows = block["added_mass"]
        if not isinstance(rows, (list, tuple)) or len(rows) != 6:
            raise _err(file, f"{where}, field added_mass: must be 6 rows of 6 numbers")
        M_A = np.array(
            [_numbers(file, f"{where}, field added_mass[{i}]", row, 6) for i, row in enumerate(rows)]
        )
        if not np.allclose(M_A, M_A.T, rtol=1e-9, atol=1e-12):
            raise _err(file, f"{where}, field added_mass: must be symmetric")
        if np.linalg.eigvalsh(M_A).min() < -1e-9 * max(1.0, np.abs(M_A).max()):
            raise _err(file, f"{where}, field added_mass: must be positive semi-definite")
        M_A = 0.5 * (M_A + M_A.T)
        Dl = (
            _numbers(file, f"{where}, field linear_drag", block["linear_drag"], 6, nonneg=True)
            if "linear_drag" in block
            else np.zeros(6)
        )
        Dq = (
            _numbers(file, f"{where}, field quadratic_drag", block["quadratic_drag"], 6, nonneg=True)
            if "quadratic_drag" in block
            else np.zeros(6)
        )
        V = _number(file, f"{where}, field volume", block["volume"], positive=True)
    else:
        raise _err(file, f"{where}, field type = {kind!r}: must be cylinder (or leave it out)")
    cob = (
        _numbers(file, f"{where}, field center_of_buoyancy", block["center_of_buoyancy"], 3)
        if "center_of_buoyancy" in block
        else np.zeros(3)
    )
    return M_A, Dl, Dq, V, cob


def _read_yaml(path: Path):
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: hydrodynamics file not found") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the hydrodynamics file ({exc.strerror or exc})") from None
    try:
        d = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(f"{path}: not valid YAML{at}: {getattr(exc, 'problem', exc)}") from None
    if not isinstance(d, dict):
        raise ConfigError(f"{path}: must be a YAML mapping with medium, task and links, got {d!r}")
    return d


def _urdf_link_masses(urdf: Path) -> dict:
    """{link name: mass [kg]} as written in the URDF (Pinocchio lumps them into joint bodies)."""
    import xml.etree.ElementTree as ET

    out = {}
    for link in ET.parse(urdf).getroot().iter("link"):
        m = link.find("inertial/mass")
        try:
            out[link.get("name")] = float(m.get("value")) if m is not None else 0.0
        except (TypeError, ValueError):
            raise ConfigError(
                f"{urdf}: link {link.get('name')!r}, field inertial/mass: not a number"
            ) from None
    return out


def _build_model(urdf: Path) -> pin.Model:
    if not urdf.is_file():
        raise ConfigError(f"{urdf}: URDF file not found")
    try:
        model = pin.buildModelFromUrdf(str(urdf))
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with the parser's message
        raise ConfigError(
            f"{urdf}: not a valid URDF: {str(exc).strip().splitlines()[0] if str(exc) else exc}"
        ) from None
    if model.nv == 0:
        raise ConfigError(f"{urdf}: the URDF has no moving joint")
    for j in range(1, model.njoints):
        if model.joints[j].nq != model.joints[j].nv or model.joints[j].nv != 1:
            raise ConfigError(
                f"{urdf}: joint {model.names[j]!r} is not a 1-DOF revolute/prismatic joint "
                f"(nq = {model.joints[j].nq}); use type revolute (with limits) or prismatic"
            )
    return model


class Arm:
    """An arm: Pinocchio model + per-link hydrodynamics + task frame.  Its ``data`` is scratch space.

    Two Arm objects built from the same files are independent (the truth plant and the controller's
    nominal model never share a model or data, DESIGN.md).

    Attributes
    ----------
    model, data : pinocchio Model and Data
    n : int                      number of joints (= task dimension)
    task_frame : int             frame id of the tool point
    axes : tuple[int]            world axes of the task coordinates (``x, z`` -> (0, 2))
    q0 : ndarray (n,)            initial posture [rad]
    hydro_links : tuple[str]     names of the links with hydrodynamics, in kernel order
    rho : float                  fluid density [kg/m^3] (0 in air)
    damping, coulomb : ndarray (n,)  seal friction b [N m s/rad], F_c [N m] (URDF <dynamics>)
    """

    def __init__(self, folder: str | Path, *, payload: float = 0.0, v_eps: float = 0.05):
        folder = Path(folder)
        self.folder = folder
        self.urdf = folder / "arm.urdf"
        self.hydro_file = folder / "hydro.yaml"
        if not folder.is_dir():
            raise ConfigError(f"{folder}: arm folder not found (it must hold arm.urdf and hydro.yaml)")
        model = _build_model(self.urdf)
        d = _read_yaml(self.hydro_file)
        hf = self.hydro_file
        allowed_top = {"medium", "fluid_density", "task", "links"}
        unknown = set(d) - allowed_top
        if unknown:
            raise _err(
                hf,
                f"unknown top-level field(s) {', '.join(sorted(unknown))}; allowed: "
                + ", ".join(sorted(allowed_top)),
            )
        medium = d.get("medium", "water")
        if medium not in ("water", "air"):
            raise _err(hf, f"field medium = {medium!r}: must be water or air")
        rho = 0.0
        if medium == "water":
            rho = _number(hf, "field fluid_density", d.get("fluid_density", 1025.0), positive=True)
        # -- task ----------------------------------------------------------------------------------
        task = d.get("task")
        if not isinstance(task, dict):
            raise _err(hf, "missing field task (with frame, axes, q0)")
        for key in ("frame", "axes"):
            if key not in task:
                raise _err(hf, f"task: missing field {key!r}")
        unknown = set(task) - {"frame", "axes", "q0"}
        if unknown:
            raise _err(hf, f"task: unknown field(s) {', '.join(sorted(unknown))}; allowed: frame, axes, q0")
        frame = task["frame"]
        if not isinstance(frame, str) or not model.existFrame(frame):
            raise _err(hf, f"task, field frame = {frame!r}: no such link/frame in {self.urdf.name}")
        axes = task["axes"]
        if not isinstance(axes, list) or not all(a in _AXES for a in axes) or len(set(axes)) != len(axes):
            raise _err(hf, f"task, field axes = {axes!r}: must be distinct names among x, y, z")
        if len(axes) != model.nv:
            raise _err(
                hf,
                f"task, field axes = {axes!r}: {len(axes)} task axes for {model.nv} joints gives a "
                f"non-square Jacobian ({len(axes)}x{model.nv}); the task-space controller of eq. (3) "
                "needs as many task axes as joints",
            )
        q0 = _numbers(hf, "task, field q0", task["q0"], model.nv) if "q0" in task else np.zeros(model.nv)
        # -- links ---------------------------------------------------------------------------------
        links = d.get("links", {})
        if links is None:
            links = {}
        if not isinstance(links, dict):
            raise _err(hf, f"field links: must be a mapping link name -> fields, got {links!r}")
        bodies = {
            model.frames[i].name: i
            for i in range(model.nframes)
            if model.frames[i].type == pin.FrameType.BODY
        }
        if medium == "air" and links:
            raise _err(hf, f"medium = air but links are given ({', '.join(links)}); remove them or use water")
        for name in links:
            if name not in bodies:
                raise _err(hf, f"link {name!r} is not a link of {self.urdf} (links: {', '.join(bodies)})")
        if medium == "water":
            masses = _urdf_link_masses(self.urdf)
            for name, fid in bodies.items():
                fr = model.frames[fid]
                if fr.parentJoint == 0 or name in links:
                    continue
                if masses.get(name, 0.0) > 0.0:
                    raise _err(
                        hf,
                        f"link {name!r} of {self.urdf.name} (mass {masses[name]:g} kg) has no "
                        "hydrodynamics block; add one under links (every moving link in water)",
                    )
        names, MA, Dl, Dq, rhoV, A, Rjh, joints, cobs = [], [], [], [], [], [], [], [], []
        for name, block in links.items():
            M_A, dl, dq, V, cob = _link_hydro(hf, name, block, rho)
            fr = model.frames[bodies[name]]
            if fr.parentJoint == 0:
                raise _err(hf, f"link {name!r} is fixed to the base: its hydrodynamics would do nothing")
            jMh = fr.placement * pin.SE3(np.eye(3), cob)  # joint frame -> hydrodynamic frame
            names.append(name)
            MA.append(M_A)
            Dl.append(dl)
            Dq.append(dq)
            rhoV.append(rho * V)
            A.append(jMh.inverse().action)  # v_h = A v_j
            Rjh.append(jMh.rotation.copy())
            joints.append(fr.parentJoint)
            cobs.append(jMh)
        nl = len(names)
        self.hydro_links = tuple(names)
        self.MA = np.array(MA).reshape(nl, 6, 6)
        self.Dl = np.array(Dl).reshape(nl, 6)
        self.Dq = np.array(Dq).reshape(nl, 6)
        self.rhoV = np.array(rhoV, dtype=float).reshape(nl)
        self.A = np.array(A).reshape(nl, 6, 6)
        self.Rjh = np.array(Rjh).reshape(nl, 3, 3)
        self.hydro_joints = tuple(joints)
        self._jMh = tuple(cobs)
        self.rho = rho
        self.medium = medium
        # payload at the tool (truth modifier): a point mass added to the tool's joint
        self.task_frame = model.getFrameId(frame)
        if payload > 0.0:
            tf = model.frames[self.task_frame]
            model.inertias[tf.parentJoint] = model.inertias[tf.parentJoint] + pin.Inertia(
                payload, tf.placement.translation, np.zeros((3, 3))
            )
        self.model = model
        self.data = model.createData()
        self.n = model.nv
        self.axes = tuple(_AXES[a] for a in axes)
        self.axis_names = tuple(axes)
        self.q0 = q0
        self.damping = np.array(model.damping, dtype=float)
        self.coulomb = np.array(model.friction, dtype=float)
        self.v_eps = float(v_eps)
        self.g = np.array(model.gravity.linear, dtype=float)
        # scratch
        self._V = np.zeros((nl, 6))
        self._Acc = np.zeros((nl, 6))
        self._Rj = np.zeros((nl, 3, 3))
        self._WA = np.zeros((nl, 6))
        self._WB = np.zeros((nl, 6))
        self._WD = np.zeros((nl, 6))
        self._Jj = np.zeros((nl, 6, self.n))
        self._HA = np.zeros((self.n, self.n))
        self._fext = pin.StdVec_Force()
        for _ in range(model.njoints):
            self._fext.append(pin.Force.Zero())
        self._zero = np.zeros(self.n)
        self._unique_joints = len(set(joints)) == len(joints)
        self._ax = np.array(self.axes, dtype=int)

    # ---------------------------------------------------------------------------------------------
    def rigid_parameters(self) -> np.ndarray:
        """Rigid-body parameters (10 per joint body, Pinocchio's order), the theta of Y0 theta = rnea."""
        return np.concatenate(
            [self.model.inertias[j].toDynamicParameters() for j in range(1, self.model.njoints)]
        )

    def friction(self, v: np.ndarray, s_F: float = 1.0) -> np.ndarray:
        """Seal friction F(v) = s_F (b v + F_c tanh(v / v_eps)) [N m] (eq. 1's F, smooth sign)."""
        return s_F * (self.damping * v + self.coulomb * np.tanh(v / self.v_eps))

    def _fluid(self, q, v, a, fluid: Fluid):
        """Kinematics of (q, v, a) then the per-link fluid wrenches (WA unit-scale, WB, WD) in scratch."""
        pin.forwardKinematics(self.model, self.data, q, v, a)
        d = self.data
        for l, j in enumerate(self.hydro_joints):
            self._V[l] = d.v[j].vector
            self._Acc[l] = d.a[j].vector
            self._Rj[l] = d.oMi[j].rotation
        fluid_wrenches_kernel(
            self._V,
            self._Acc,
            self._Rj,
            self.A,
            self.Rjh,
            self.MA,
            self.Dl,
            self.Dq,
            self.rhoV,
            np.asarray(fluid.v_c, dtype=float),
            self.g,
            self._WA,
            self._WB,
            self._WD,
        )

    def inverse_dynamics(self, q, v, a, fluid: Fluid = STILL) -> np.ndarray:
        """tau = H a + C v + G + F + D of eq. (1) (no contact): rigid body by ``rnea`` with the fluid
        wrenches as ``fext`` (Kirchhoff, buoyancy, drag), plus seal friction."""
        if self.hydro_joints:
            self._fluid(q, v, a, fluid)
            W = fluid.s_A * self._WA + fluid.s_B * self._WB + fluid.s_D * self._WD
            fext = self._fext
            if self._unique_joints:
                for l, j in enumerate(self.hydro_joints):
                    fext[j] = pin.Force(W[l])
            else:  # several hydrodynamic links on one joint body (merged by fixed joints): sum them
                for j in set(self.hydro_joints):
                    fext[j] = pin.Force.Zero()
                for l, j in enumerate(self.hydro_joints):
                    fext[j] = fext[j] + pin.Force(W[l])
            tau = pin.rnea(self.model, self.data, q, v, a, fext)
        else:
            tau = pin.rnea(self.model, self.data, q, v, a)
        return tau + self.friction(v, fluid.s_F)

    def joint_jacobians(self, q) -> np.ndarray:
        """Local joint Jacobians (nl, 6, n) of the hydrodynamic links' joints (into scratch)."""
        pin.computeJointJacobians(self.model, self.data, q)
        for l, j in enumerate(self.hydro_joints):
            self._Jj[l] = pin.getJointJacobian(self.model, self.data, j, pin.ReferenceFrame.LOCAL).reshape(
                6, self.n
            )
        return self._Jj

    def joint_jacobians_dot(self, q, w, out) -> np.ndarray:
        """Time variations (nl, 6, n) of the hydrodynamic links' local joint Jacobians along w (into out)."""
        pin.computeJointJacobiansTimeVariation(self.model, self.data, q, w)
        for l, j in enumerate(self.hydro_joints):
            out[l] = pin.getJointJacobianTimeVariation(
                self.model, self.data, j, pin.ReferenceFrame.LOCAL
            ).reshape(6, self.n)
        return out

    def mass_matrix(self, q, s_A: float = 1.0) -> np.ndarray:
        """H_total(q) = crba + s_A sum_l J_l^T M_A,l J_l  (MODEL.md: added mass inside H)."""
        Hu = pin.crba(self.model, self.data, q)
        H = np.empty((self.n, self.n))
        if self.hydro_joints and s_A != 0.0:
            added_mass_matrix_kernel(self.joint_jacobians(q), self.A, self.MA, self._HA)
            total_mass_kernel(Hu, self._HA, s_A, H)
        else:
            total_mass_kernel(Hu, self._HA, 0.0, H)
        return H

    def added_mass_matrix(self, q) -> np.ndarray:
        """sum_l J_l^T M_A,l J_l alone (n x n)."""
        if not self.hydro_joints:
            return np.zeros((self.n, self.n))
        added_mass_matrix_kernel(self.joint_jacobians(q), self.A, self.MA, self._HA)
        return 0.5 * (self._HA + self._HA.T)

    def forward_dynamics(self, q, v, tau, fluid: Fluid = STILL) -> np.ndarray:
        """a = H_total^-1 (tau - ID(q, v, 0)): the exact forward of :meth:`inverse_dynamics`."""
        b = self.inverse_dynamics(q, v, self._zero, fluid)
        return solve_kernel(self.mass_matrix(q, fluid.s_A), tau - b)

    def coriolis_matrix(self, q, v, fluid: Fluid = STILL) -> np.ndarray:
        """C(q, v) with added mass, Christoffel-consistent, by polarization of
        c(q, v) = ID(q, v, 0) - ID(q, 0, 0)
        with drag and friction off: C(q, v) w = 1/2 [c(v + w) - c(v) - c(w)] (MODEL.md)."""
        f = Fluid(s_A=fluid.s_A, s_B=fluid.s_B, s_D=0.0, s_F=0.0)
        z = self._zero
        g0 = self.inverse_dynamics(q, z, z, f)
        cv = self.inverse_dynamics(q, v, z, f) - g0
        C = np.empty((self.n, self.n))
        for j in range(self.n):
            e = np.zeros(self.n)
            e[j] = 1.0
            C[:, j] = 0.5 * (
                self.inverse_dynamics(q, v + e, z, f) - g0 - cv - (self.inverse_dynamics(q, e, z, f) - g0)
            )
        return C

    def energy(self, q, v, fluid: Fluid = STILL) -> float:
        """1/2 v^T H_total v + gravity potential + buoyancy potential  (sum rho V g . p_cob) [J]."""
        H = self.mass_matrix(q, fluid.s_A)
        U = pin.computePotentialEnergy(self.model, self.data, q)
        pin.forwardKinematics(self.model, self.data, q)
        for l, j in enumerate(self.hydro_joints):
            p = (self.data.oMi[j] * self._jMh[l]).translation
            U += fluid.s_B * self.rhoV[l] * float(self.g @ p)
        return 0.5 * float(v @ H @ v) + U

    def task(self, q, v):
        """Task-space kinematics of the tool point: x (n,), J (n, n), Jdot v (n,) (world-aligned axes)."""
        m, d, f = self.model, self.data, self.task_frame
        pin.forwardKinematics(m, d, q, v, self._zero)
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        ax = self._ax
        x = d.oMf[f].translation[ax]
        J = pin.getFrameJacobian(m, d, f, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[ax, :]
        jdv = pin.getFrameClassicalAcceleration(m, d, f, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).linear
        return x, J, jdv[ax]

    def task_jacobian_dot(self, q, v) -> np.ndarray:
        """dJ/dt (n, n) of the task Jacobian along (q, v)."""
        m, d = self.model, self.data
        pin.computeJointJacobiansTimeVariation(m, d, q, v)
        pin.updateFramePlacements(m, d)
        Jd = pin.getFrameJacobianTimeVariation(m, d, self.task_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return Jd[self._ax, :]


def load_arm(name_or_folder: str | Path, **kwargs) -> Arm:
    """An :class:`Arm` from a preset name (``"planar2"``, ``"oberon3"``, ``"alpha3"``, ``"phantom3"``,
    ``"planar2_master"``) or a folder holding ``arm.urdf`` and ``hydro.yaml``."""
    s = str(name_or_folder)
    folder = preset_dir(s) if s in PRESETS else Path(s)
    return Arm(folder, **kwargs)
