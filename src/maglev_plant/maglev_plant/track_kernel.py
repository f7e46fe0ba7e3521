"""Compiled RK4 step on a track (numba): :meth:`maglev_plant.model.PlantModel.step_along`'s
equations, x free, with each rail tabulated and the drive packed (no ROS).

Every rail (the two PM rails and the electromagnets') is sampled once, offset and slope,
on a grid of ``GRID_STEP`` along the track (and ``reach`` beyond each end) and read by cubic
Hermite interpolation: for a sine of wavelength λ the error is about (2π·step/λ)⁴/384 of
its amplitude, 3e-9 at λ = 0.2 m, against the 64 sines of a random rail evaluated at every
magnet point in every stage by the Python path. Beyond the grid a rail keeps its edge
value. The Python path stays the reference: ``tests/test_track.py`` checks both steps agree.
"""
from __future__ import annotations

import math

import numpy as np

from .kernel import (
    accelerations_into,
    add_em,
    add_pm_point,
    add_weight_and_load,
    coil_volts,
    em_axis,
    njit,
    pm_point,
)

GRID_STEP = 1e-3        # m
_SPEED, _FORCE = 0.0, 1.0


def rail_tables(track, reach: float, step: float = GRID_STEP
                ) -> tuple[float, float, np.ndarray]:
    """(first x [m], step [m], table (6, N)): offset and slope of pm_left, pm_right, em on
    a grid from ``-reach`` to ``length + reach`` [m]."""
    n = int(math.ceil((track.length + 2 * reach) / step)) + 1
    x = -reach + step * np.arange(n)
    rows = []
    for rail in (track.pm_left, track.pm_right, track.em):
        rows += [rail.offset(x), rail.slope(x)]
    return float(x[0]), float(step), np.ascontiguousarray(np.array(rows, dtype=float))


def pack_drive(drive) -> tuple[np.ndarray, np.ndarray]:
    """(parameters, phases (n, 2)) of a :class:`.track.Drive`: kind (0 speed profile, 1
    force profile), mass, force limit, servo bandwidth, end stops' stiffness and damping,
    track length, x0, v0; phases (until, acceleration or force)."""
    from .track import Motion
    prof, stops = drive.profile, drive.track.end_stops
    p = np.array([_SPEED if isinstance(prof, Motion) else _FORCE, drive.mass,
                  drive.mass * drive.track.max_acceleration, drive.bandwidth,
                  stops.stiffness, stops.damping, drive.track.length, prof.x0, prof.v0])
    ph = np.array(prof.phases, dtype=float).reshape(-1, 2)
    return p, ph


@njit(cache=True)
def _hermite(tab, row, x0, dx, x):  # pragma: no cover - compiled
    """(offset, slope) of rail ``row`` (0, 1, 2) at ``x``."""
    n = tab.shape[1]
    u = (x - x0) / dx
    if u <= 0.0:
        return tab[2 * row, 0], 0.0
    if u >= n - 1:
        return tab[2 * row, n - 1], 0.0
    k = int(u)
    u -= k
    r0, r1 = tab[2 * row, k], tab[2 * row, k + 1]
    s0, s1 = tab[2 * row + 1, k] * dx, tab[2 * row + 1, k + 1] * dx
    u2 = u * u
    u3 = u2 * u
    r = (2 * u3 - 3 * u2 + 1) * r0 + (u3 - 2 * u2 + u) * s0 + (3 * u2 - 2 * u3) * r1 \
        + (u3 - u2) * s1
    s = ((6 * u2 - 6 * u) * r0 + (3 * u2 - 4 * u + 1) * s0 + (6 * u - 6 * u2) * r1
         + (3 * u2 - 2 * u) * s1) / dx
    return r, s


@njit(cache=True)
def rail_at(x0, dx, tab, row, x):  # pragma: no cover - compiled
    """(offset [m], slope) of rail ``row`` (0 pm_left, 1 pm_right, 2 em) at ``x`` [m]."""
    return _hermite(tab, row, x0, dx, x)


@njit(cache=True)
def _drive_acc(dp, ph, t, X, V, mid):  # pragma: no cover - compiled
    """:meth:`.track.Drive.acceleration` (the phase of ``mid``)."""
    m, limit, bw = dp[1], dp[2], dp[3]
    if dp[0] == _FORCE:
        f = 0.0
        for j in range(ph.shape[0]):
            if mid < ph[j, 0]:
                f = ph[j, 1]
                break
    else:
        xr, vr, start = dp[7], dp[8], 0.0       # Motion.at(t): x and v; the phase at mid
        done = False
        for j in range(ph.shape[0]):
            until, acc = ph[j, 0], ph[j, 1]
            if t < until:
                tau = t - start
                xr, vr, done = xr + vr * tau + 0.5 * acc * tau * tau, vr + acc * tau, True
                break
            tau = until - start
            xr, vr, start = xr + vr * tau + 0.5 * acc * tau * tau, vr + acc * tau, until
        if not done:
            xr += vr * (t - start)
        a = 0.0
        for j in range(ph.shape[0]):
            if mid < ph[j, 0]:
                a = ph[j, 1]
                break
        f = min(limit, max(-limit, m * (a + 2.0 * bw * (vr - V) + bw * bw * (xr - X))))
    k, c, length = dp[4], dp[5], dp[6]
    if X < 0.0:
        f += max(0.0, -k * X - c * V)
    elif X > length:
        f += min(0.0, -k * (X - length) - c * V)
    return f / m


@njit(cache=True)
def derivative_into(s, dva, dvb, fy, mz, p, mi, pts, x0g, dxg, tab, acc, out
                    ):  # pragma: no cover - compiled
    """d(state, X, V)/dt (16,) into ``out`` with the drive's acceleration ``acc``: the
    plain kernel's law with every point against its rail and the force at H."""
    m, h, a2, hem = p[0], p[2], p[4], p[5]
    ky, kz, kyz, cy, cz, vlin = p[6], p[7], p[8], p[9], p[10], p[11]
    y, z, phi, th, psi = s[0], s[1], s[2], s[3], s[4]
    vy, vz, vphi, vth, vpsi = s[5], s[6], s[7], s[8], s[9]
    X, V = s[14], s[15]
    q = (0.0, 0.0, 0.0, 0.0, 0.0)
    for k in range(pts.shape[0]):
        xp, sb, wt = pts[k, 0], pts[k, 1], pts[k, 2]
        rp, rs = _hermite(tab, 0 if sb > 0.0 else 1, x0g, dxg, X + xp)
        f_y, f_z = pm_point(y + xp * psi - rp, vy + xp * vpsi - rs * V,
                            z - xp * th + sb * phi, vz - xp * vth + sb * vphi, wt,
                            ky, kz, kyz, cy, cz, vlin)
        q = add_pm_point(q, xp, sb, f_y, f_z)
    q = add_weight_and_load(q, phi, th, fy, mz, p)
    mha = m * h * acc                    # the drive's and end stops' force at H
    q = (q[0], q[1], q[2] - mha * psi, q[3] - mha, q[4] - mha * phi)
    volts = coil_volts(s[10], s[11], s[12], s[13], dva, dvb, p)
    for ax in range(2):
        xs = a2 if ax == 0 else -a2
        re, rse = _hermite(tab, 2, x0g, dxg, X + xs)
        f, out[10 + 2 * ax], out[11 + 2 * ax] = em_axis(
            y + xs * psi - hem * phi - re, vy + xs * vpsi - hem * vphi - rse * V,
            s[10 + 2 * ax], s[11 + 2 * ax], volts[2 * ax], volts[2 * ax + 1], p)
        q = add_em(q, xs, f, p)
    accelerations_into(s, q, p, mi, out)
    out[14] = V
    out[15] = acc


@njit(cache=True)
def step_along(s, t, dt, n, dva, dvb, fy, mz, p, mi, pts, x0g, dxg, tab, dp, ph
               ):  # pragma: no cover - compiled
    """``n`` RK4 substeps over ``dt`` from ``t`` of ``s`` (16,: the state, X, V), a new
    array; currents clamped at zero after each substep."""
    s = s.copy()
    w = np.empty((5, 16))
    k1, k2, k3, k4, q = w[0], w[1], w[2], w[3], w[4]
    hh = dt / n
    half, sixth = 0.5 * hh, hh / 6.0
    for i in range(n):
        t0 = t + i * hh
        mid = t0 + half
        derivative_into(s, dva, dvb, fy, mz, p, mi, pts, x0g, dxg, tab,
                        _drive_acc(dp, ph, t0, s[14], s[15], mid), k1)
        for j in range(16):
            q[j] = s[j] + half * k1[j]
        derivative_into(q, dva, dvb, fy, mz, p, mi, pts, x0g, dxg, tab,
                        _drive_acc(dp, ph, mid, q[14], q[15], mid), k2)
        for j in range(16):
            q[j] = s[j] + half * k2[j]
        derivative_into(q, dva, dvb, fy, mz, p, mi, pts, x0g, dxg, tab,
                        _drive_acc(dp, ph, mid, q[14], q[15], mid), k3)
        for j in range(16):
            q[j] = s[j] + hh * k3[j]
        derivative_into(q, dva, dvb, fy, mz, p, mi, pts, x0g, dxg, tab,
                        _drive_acc(dp, ph, t0 + hh, q[14], q[15], mid), k4)
        for j in range(16):
            s[j] = s[j] + sixth * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        for j in range(10, 14):
            if s[j] < 0.0:
                s[j] = 0.0
    return s
