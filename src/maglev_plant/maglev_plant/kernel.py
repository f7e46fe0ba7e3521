"""Compiled RK4 step of the nonlinear plant (numba), the same equations as
:meth:`maglev_plant.model.PlantModel.derivative` line by line.

The Python model stays the reference: ``tests/test_model.py`` checks that both give the
same step to 1e-12. The kernel covers the analytic magnet law; a rig with a tabulated
magnet map (``map_file``) uses the Python path. Without numba installed, ``available`` is
False and everything runs in Python (slower, same results).
"""
from __future__ import annotations

import math

import numpy as np

try:
    from numba import njit
    available = True
except ImportError:            # pragma: no cover - numba is in requirements.txt
    available = False

    def njit(*a, **k):
        return (lambda f: f) if not (a and callable(a[0])) else a[0]

# parameter vector layout (see pack())
_NAMES = ('m', 'Jy', 'h', 'mgh', 'a2', 'hem', 'Ky', 'Kz', 'Kyz', 'Cy', 'Cz', 'vlin', 'gam',
          'd', 'i0', 'R', 'Vs', 'Kcm', 'stop', 'kst', 'cst')
_I = {n: i for i, n in enumerate(_NAMES)}


def pack(c: dict, mh_inv, pts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(parameters, 3x3 inverse mass matrix, quadrature points) as float arrays."""
    return (np.array([float(c[n]) for n in _NAMES]), np.array(mh_inv, dtype=float),
            np.array(pts, dtype=float))


@njit(cache=True)
def _clip(v, lo, hi):
    return min(hi, max(lo, v))


@njit(cache=True)
def pm_point(v, vd, w, wd, wt, ky, kz, kyz, cy, cz, vlin):  # pragma: no cover - compiled
    """(f_y, f_z) [N] of one magnet quadrature point: lateral offset ``v`` [m] from its
    rail and heave ``w`` [m], their rates, the point's weight ``wt``."""
    vc = v if -vlin < v < vlin else math.copysign(vlin, v)
    return (-wt * ((ky + kyz * w) * vc + cy * vd),
            -wt * (kz * w + 0.5 * kyz * vc * vc + cz * wd))


@njit(cache=True)
def coil_volts(i1, i2, i3, i4, dva, dvb, p):  # pragma: no cover - compiled
    """The amplifier's four coil voltages [V]: common-mode loop + half the difference,
    saturated at the supply."""
    r, i0, vs, kcm = p[15], p[14], p[16], p[17]
    base = r * i0
    vca = base + kcm * (i0 - 0.5 * (i1 + i2))
    vcb = base + kcm * (i0 - 0.5 * (i3 + i4))
    return (_clip(vca + 0.5 * dva, -vs, vs), _clip(vca - 0.5 * dva, -vs, vs),
            _clip(vcb + 0.5 * dvb, -vs, vs), _clip(vcb - 0.5 * dvb, -vs, vs))


@njit(cache=True)
def em_axis(ys, yd, ip, ineg, vp, vn, p):  # pragma: no cover - compiled
    """One axis's electromagnet pair and lateral stop at gap offset ``ys`` [m] (rate
    ``yd``): (force [N], di_p/dt, di_n/dt [A/s]); the half-bridge never drives a negative
    current."""
    gam, d, r, stop, kst, cst = p[12], p[13], p[15], p[18], p[19], p[20]
    gmin = d - stop
    gp = max(d - ys, gmin)
    gn = max(d + ys, gmin)
    f = 0.5 * gam * (ip * ip / (gp * gp) - ineg * ineg / (gn * gn))
    pen = abs(ys) - stop
    if pen > 0.0:
        fs = -math.copysign(kst * pen, ys) - cst * yd
        if fs * ys > 0.0:
            fs = 0.0
        f += fs
    dp = (gp / gam) * (vp - r * ip - gam * ip * yd / (gp * gp))
    dn = (gn / gam) * (vn - r * ineg + gam * ineg * yd / (gn * gn))
    return (f, 0.0 if (ip <= 0.0 and dp < 0.0) else dp,
            0.0 if (ineg <= 0.0 and dn < 0.0) else dn)


@njit(cache=True)
def add_pm_point(q, xp, sb, f_y, f_z):  # pragma: no cover - compiled
    """The generalised forces ``q`` = (Q_y, Q_z, Q_phi, Q_theta, Q_psi) [N, N m] with one
    magnet point's (f_y, f_z) [N] at (xp, sb) [m] from the CG added."""
    return (q[0] + f_y, q[1] + f_z, q[2] + sb * f_z, q[3] - xp * f_z, q[4] + xp * f_y)


@njit(cache=True)
def add_weight_and_load(q, phi, th, fy, mz, p):  # pragma: no cover - compiled
    """``q`` with the weight's moments at the tilts ``phi``, ``th`` [rad] and the load
    (F_y [N] at H, M_z [N m]) added."""
    h, mgh = p[2], p[3]
    return (q[0] + fy, q[1], q[2] + mgh * math.sin(phi) - h * fy, q[3] + mgh * math.sin(th),
            q[4] + mz)


@njit(cache=True)
def add_em(q, xs, f, p):  # pragma: no cover - compiled
    """``q`` with an electromagnet pair's lateral force ``f`` [N] at ``xs`` [m] added."""
    hem = p[5]
    return (q[0] + f, q[1], q[2] - hem * f, q[3], q[4] + xs * f)


@njit(cache=True)
def accelerations_into(s, q, p, mi, out):  # pragma: no cover - compiled
    """The rates of the positions and the accelerations from the generalised forces ``q``
    (Q_y, Q_z, Q_phi, Q_theta, Q_psi)."""
    qy, qz, qphi, qth, qpsi = q
    out[0], out[1], out[2], out[3], out[4] = s[5], s[6], s[7], s[8], s[9]
    out[5] = mi[0, 0] * qy + mi[0, 1] * qphi + mi[0, 2] * qpsi
    out[6] = qz / p[0]
    out[7] = mi[1, 0] * qy + mi[1, 1] * qphi + mi[1, 2] * qpsi
    out[8] = qth / p[1]
    out[9] = mi[2, 0] * qy + mi[2, 1] * qphi + mi[2, 2] * qpsi


@njit(cache=True)
def derivative(x, dva, dvb, fy, mz, p, mi, pts):  # pragma: no cover - compiled
    """dx/dt (14,) of state ``x`` with the inputs held (a new array)."""
    out = np.empty(14)
    derivative_into(x, dva, dvb, fy, mz, p, mi, pts, out)
    return out


@njit(cache=True)
def derivative_into(x, dva, dvb, fy, mz, p, mi, pts, out):  # pragma: no cover - compiled
    """:func:`derivative` written into ``out`` (14,): no allocation per call."""
    a2, hem = p[4], p[5]
    ky, kz, kyz, cy, cz, vlin = p[6], p[7], p[8], p[9], p[10], p[11]
    y, z, phi, th, psi = x[0], x[1], x[2], x[3], x[4]
    vy, vz, vphi, vth, vpsi = x[5], x[6], x[7], x[8], x[9]
    q = (0.0, 0.0, 0.0, 0.0, 0.0)
    for k in range(pts.shape[0]):
        xp, sb, wt = pts[k, 0], pts[k, 1], pts[k, 2]
        f_y, f_z = pm_point(y + xp * psi, vy + xp * vpsi, z - xp * th + sb * phi,
                            vz - xp * vth + sb * vphi, wt, ky, kz, kyz, cy, cz, vlin)
        q = add_pm_point(q, xp, sb, f_y, f_z)
    q = add_weight_and_load(q, phi, th, fy, mz, p)
    volts = coil_volts(x[10], x[11], x[12], x[13], dva, dvb, p)
    for ax in range(2):
        xs = a2 if ax == 0 else -a2
        f, out[10 + 2 * ax], out[11 + 2 * ax] = em_axis(
            y + xs * psi - hem * phi, vy + xs * vpsi - hem * vphi, x[10 + 2 * ax],
            x[11 + 2 * ax], volts[2 * ax], volts[2 * ax + 1], p)
        q = add_em(q, xs, f, p)
    accelerations_into(x, q, p, mi, out)


@njit(cache=True)
def step(x, dt, n, dva, dvb, fy, mz, p, mi, pts):  # pragma: no cover - compiled
    """``n`` classic RK4 substeps over ``dt``; currents clamped at zero after each."""
    s = x.copy()
    step_into(s, dt, n, dva, dvb, fy, mz, p, mi, pts, np.empty((5, 14)))
    return s


@njit(cache=True)
def step_into(s, dt, n, dva, dvb, fy, mz, p, mi, pts, w):  # pragma: no cover - compiled
    """:func:`step` in place: ``s`` (14,) is advanced; ``w`` (5, 14) is scratch."""
    hh = dt / n
    half, sixth = 0.5 * hh, hh / 6.0
    k1, k2, k3, k4, t = w[0], w[1], w[2], w[3], w[4]
    for _ in range(n):               # the same operations, in the same order, element-wise
        derivative_into(s, dva, dvb, fy, mz, p, mi, pts, k1)
        for j in range(14):
            t[j] = s[j] + half * k1[j]
        derivative_into(t, dva, dvb, fy, mz, p, mi, pts, k2)
        for j in range(14):
            t[j] = s[j] + half * k2[j]
        derivative_into(t, dva, dvb, fy, mz, p, mi, pts, k3)
        for j in range(14):
            t[j] = s[j] + hh * k3[j]
        derivative_into(t, dva, dvb, fy, mz, p, mi, pts, k4)
        for j in range(14):
            s[j] = s[j] + sixth * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        for j in range(10, 14):
            if s[j] < 0.0:
                s[j] = 0.0


@njit(cache=True)
def sensor_positions(x, a2, hem):  # pragma: no cover - compiled
    """Lateral positions y_a, y_b [m] of the two sensor points for state ``x`` (14,) or
    states (14, N): y ± a2·ψ − hem·φ."""
    return x[0] + a2 * x[4] - hem * x[2], x[0] - a2 * x[4] - hem * x[2]


@njit(cache=True)
def sensor_counts(x, a2, hem, gains, noise, z, lsb, cmax, out):  # pragma: no cover
    """Converter counts of (y_a, y_b, i1..i4) for state ``x`` and standard-normal draws
    ``z`` (6,): gain * (true + noise * z), rounded half to even, clipped to the converter."""
    true0, true1 = sensor_positions(x, a2, hem)
    for j in range(6):
        t = true0 if j == 0 else true1 if j == 1 else x[8 + j]
        c = np.rint(gains[j] * (t + noise[j] * z[j]) / lsb)
        out[j] = min(max(c, -cmax - 1.0), cmax)
