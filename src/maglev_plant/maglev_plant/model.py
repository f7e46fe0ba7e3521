"""Nonlinear rigid-body + electromagnet plant model (no ROS).

State vector ``x`` (14, SI units), see ``STATE_NAMES``:
    y, z, phi, theta, psi            lateral [m], heave [m], roll, pitch, yaw [rad] of H
    vy, vz, vphi, vtheta, vpsi       their rates
    i1, i2, i3, i4                   coil currents [A]; coils 1/3 pull +y, 2/4 pull -y
Axis a is at x = +a2 (coils 1, 2), axis b at x = -a2 (coils 3, 4). Displacements are
referred to the static equilibrium (the PM preload balances the weight).

Inputs held over a step (zero-order hold): differential voltage commands
``dv = (dv_a, dv_b)`` [V] and the external load at the centre of gravity
``(F_y [N], M_z [N*m])``. On a track (:mod:`.track`, issue 21) x is free:
:meth:`PlantModel.step_along` integrates the centre of gravity's position and speed along
the track with the rest under the drive's and the end stops' force; every magnet point
and sensor reads its rail at its own x, and the acceleration acts through the force at H
(docs/model.md, "The moving platform"). Without a track nothing changes. The amplifier
adds the common-mode loop, saturates each coil voltage at the supply and, as an
asymmetric half-bridge, never drives a negative current.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

from .rig import GRAVITY, Rig

STATE_NAMES: tuple[str, ...] = (
    'y', 'z', 'phi', 'theta', 'psi', 'vy', 'vz', 'vphi', 'vtheta', 'vpsi',
    'i1', 'i2', 'i3', 'i4',
)
N_STATE = len(STATE_NAMES)
_G2 = (-1.0 / math.sqrt(3.0), 1.0 / math.sqrt(3.0))  # 2-point Gauss-Legendre nodes


def _bilinear(m, v: float, w: float) -> tuple[float, float]:
    """Tabulated (f_y, f_z) [N/m] at (v, w), clamped to the grid."""
    import bisect
    vs, ws = m.v, m.w
    v = min(max(v, vs[0]), vs[-1])
    w = min(max(w, ws[0]), ws[-1])
    i = min(max(bisect.bisect_right(vs, v) - 1, 0), len(vs) - 2)
    j = min(max(bisect.bisect_right(ws, w) - 1, 0), len(ws) - 2)
    a = (v - vs[i]) / (vs[i + 1] - vs[i])
    b = (w - ws[j]) / (ws[j + 1] - ws[j])
    out = []
    for t in (m.f_y, m.f_z):
        out.append((1 - a) * ((1 - b) * t[i][j] + b * t[i][j + 1])
                   + a * ((1 - b) * t[i + 1][j] + b * t[i + 1][j + 1]))
    return out[0], out[1]


def line_nodes(track, length: float) -> int:
    """Gauss-Legendre nodes per magnet line on ``track``: n-point quadrature of a sine of
    Ω·l radians over the line errs by ~(Ω·l/2)^(2n)/(2n)!, below 1e-4 with n = Ω·l/2 + 4
    (2 without misalignment: the magnet law alone is exact with 2)."""
    omega = track.shortest_wavenumber()
    return 2 if omega == 0 else min(48, max(2, int(np.ceil(omega * length / 2)) + 4))


def _compiled():
    """The compiled kernels (:mod:`.kernel`), imported on first use: numba's import takes
    seconds, and the model's Python path (the static rest, the analysis) does not need it."""
    from . import kernel
    return kernel


class PlantModel:
    """Continuous nonlinear dynamics and a fixed-step RK4 integrator.

    Parameters
    ----------
    rig : Rig
        Validated rig parameters.
    """

    def __init__(self, rig: Rig, compiled: bool = True, track=None) -> None:
        """``track``: a :class:`.track.Track` to run along (:meth:`step_along`; compiled by
        :mod:`.track_kernel` with the rails tabulated, unless ``compiled`` is False or the
        rig has a PM map)."""
        self.rig = rig
        self.track = track
        p, pm, em = rig.platform, rig.permanent_magnets, rig.electromagnets
        m, h = p.mass, p.h
        mh = np.array([[m, -m * h, 0.0],
                       [-m * h, p.J_x + m * h * h, -p.J_xz],
                       [0.0, -p.J_xz, p.J_z]])
        self._mh_inv = tuple(tuple(float(v) for v in row) for row in np.linalg.inv(mh))
        length = p.a2 - p.a1
        half, mid = length / 2.0, (p.a1 + p.a2) / 2.0
        # quadrature points (x, side, weight*per-unit-length factor): 4 lines x 2 nodes,
        # exact for the magnet law; on a track the rails vary along a line, and the line
        # takes as many Gauss nodes as its shortest wavelength needs (line_nodes)
        nodes, weights = (_G2, (1.0, 1.0)) if track is None else \
            np.polynomial.legendre.leggauss(line_nodes(track, length))
        pts = []
        for front in (1.0, -1.0):
            for side in (1.0, -1.0):
                for g, gw in zip(nodes, weights):
                    pts.append((front * (mid + half * float(g)), side * p.b,
                                float(gw) * half / length))
        self._pts = tuple(pts)  # weight half/length: integral of (K/l) over the line = K
        self._map = rig.pm_map
        self._len = length
        self._c = dict(
            m=m, Jy=p.J_y, h=h, mgh=m * GRAVITY * h, a2=p.a2, hem=em.height,
            Ky=pm.K_y, Kz=pm.K_z, Kyz=pm.K_yz, Cy=pm.C_y, Cz=pm.C_z, vlin=pm.linear_range,
            gam=rig.gamma, d=em.gap, i0=em.bias_current, R=em.resistance,
            Vs=rig.amplifier.supply_voltage, Kcm=rig.amplifier.common_mode_gain,
            stop=rig.stops.lateral, kst=rig.stops.stiffness, cst=rig.stops.damping,
        )
        self._kernel = None
        if track is not None:   # where each point reads its rail, in x from the CG
            self._rail_x = (np.array([q[0] for q in pts]), np.array([q[1] > 0 for q in pts]),
                            np.array([p.a2, -p.a2]))
        self._rails = track is not None and not track.straight()   # any rail to read
        self._track_kernel = None
        self._drive_packed: tuple = (None, None)
        if compiled and self._map is None:      # numba: only for the analytic law (seconds)
            kernel = _compiled()
            if kernel.available:
                packed = kernel.pack(self._c, self._mh_inv, self._pts)
                if track is None:
                    self._kernel = packed
                else:                           # reach: the farthest point, and a metre
                    from .track_kernel import rail_tables
                    reach = max(abs(q[0]) for q in pts) + p.a2 + 1.0
                    self._track_kernel = packed + rail_tables(track, reach)

    @property
    def constants(self) -> Mapping[str, float]:
        """The model's derived constants by name (mass, geometry, magnet and coil
        constants, stops), read-only."""
        return MappingProxyType(self._c)

    @property
    def kernel_params(self) -> tuple | None:
        """The packed parameters of the compiled step (:func:`.kernel.pack`), or None
        when the step is not compiled (no numba, or a tabulated PM map)."""
        return self._kernel

    def equilibrium(self) -> np.ndarray:
        """Centred state with all coils at the bias current."""
        x = np.zeros(N_STATE)
        x[10:14] = self.rig.electromagnets.bias_current
        return x

    def coil_voltages(self, x, dv_a: float, dv_b: float) -> tuple[float, float, float, float]:
        """Amplifier output [V] per coil: common-mode loop + half the difference, saturated."""
        c = self._c
        i1, i2, i3, i4 = x[10], x[11], x[12], x[13]
        vs, base, kcm, i0 = c['Vs'], c['R'] * c['i0'], c['Kcm'], c['i0']
        vca = base + kcm * (i0 - 0.5 * (i1 + i2))
        vcb = base + kcm * (i0 - 0.5 * (i3 + i4))
        return (min(vs, max(-vs, vca + 0.5 * dv_a)), min(vs, max(-vs, vca - 0.5 * dv_a)),
                min(vs, max(-vs, vcb + 0.5 * dv_b)), min(vs, max(-vs, vcb - 0.5 * dv_b)))

    def rails(self, motion) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """At the drive's ``motion`` (x [m], speed [m/s], ...): each magnet point's rail
        offset [m] and its rate [m/s] (the points of ``_pts`` in order), and the
        electromagnets' rail at axes a and b, offset and rate."""
        t, (X, V) = self.track, (motion[0], motion[1])
        xp, left, xe = self._rail_x
        off = np.where(left, t.pm_left.offset(X + xp), t.pm_right.offset(X + xp))
        rate = np.where(left, t.pm_left.slope(X + xp), t.pm_right.slope(X + xp)) * V
        return off, rate, t.em.offset(X + xe), t.em.slope(X + xe) * V

    def sensor_rail(self, X: float, V: float = 0.0) -> tuple[float, float, float, float]:
        """The electromagnets' rail (the sensors' target) at axes a and b with the centre
        of gravity at ``X`` [m] along the track, moving at ``V`` [m/s]: offsets r_a, r_b [m]
        and their rates [m/s] (zeros without a track)."""
        if self.track is None:
            return (0.0, 0.0, 0.0, 0.0)
        a2 = self._c['a2']
        if self._track_kernel is not None:      # the rail the compiled step's coils see
            from .track_kernel import rail_at
            (ra, sa), (rb, sb) = (rail_at(*self._track_kernel[3:], 2, X + xs)
                                  for xs in (a2, -a2))
            return ra, rb, sa * V, sb * V
        at = X + np.array([a2, -a2])
        r, slope = self.track.em.offset(at), self.track.em.slope(at)
        return float(r[0]), float(r[1]), float(slope[0] * V), float(slope[1] * V)

    def derivative(self, x, dv_a: float, dv_b: float, fy: float, mz: float,
                   motion=None) -> list[float]:
        """dx/dt for state ``x`` under held inputs (pure Python floats for speed);
        ``motion``: (x [m], speed [m/s], acceleration [m/s²]) of the drive (the rails
        only on a track; the acceleration's forces on any)."""
        c = self._c
        y, z, phi, th, psi, vy, vz, vphi, vth, vpsi, i1, i2, i3, i4 = (float(v) for v in x)
        ky, kz, kyz, cy, cz, vlin = c['Ky'], c['Kz'], c['Kyz'], c['Cy'], c['Cz'], c['vlin']
        r_em = rd_em = (0.0, 0.0)
        if self._rails and motion is not None:     # every point against its own rail
            r_pm, rd_pm, r_em, rd_em = (a.tolist() for a in self.rails(motion))
        else:
            r_pm = rd_pm = (0.0,) * len(self._pts)
        # --- permanent magnet lines (2-point Gauss per line, exact for this law; more
        # on a track: line_nodes) ---
        qy = qz = qphi = qth = qpsi = 0.0
        for (xp, sb, wt), rp, rpd in zip(self._pts, r_pm, rd_pm):
            v = y + xp * psi - rp            # against its rail
            vd = vy + xp * vpsi - rpd
            w = z - xp * th + sb * phi
            wd = vz - xp * vth + sb * vphi
            if self._map is None:
                vc = v if -vlin < v < vlin else math.copysign(vlin, v)
                f_y = -wt * ((ky + kyz * w) * vc + cy * vd)
                f_z = -wt * (kz * w + 0.5 * kyz * vc * vc + cz * wd)
            else:   # tabulated static law per unit length, linear damping
                sy, sz = _bilinear(self._map, v, w)
                f_y = wt * (sy * self._len - cy * vd)
                f_z = wt * (sz * self._len - cz * wd)
            qy += f_y
            qpsi += xp * f_y
            qz += f_z
            qth -= xp * f_z
            qphi += sb * f_z
        acc = 0.0 if motion is None else float(motion[2])
        qphi += c['mgh'] * math.sin(phi)
        qth += c['mgh'] * math.sin(th)
        if acc:   # the drive force m·a at H, along the track: its work at H = CG − h(θ + ψφ)
            mha = c['m'] * c['h'] * acc
            qth -= mha
            qphi -= mha * psi
            qpsi -= mha * phi
        # --- external load at the centre of gravity (height h above H) ---
        qy += fy
        qphi -= c['h'] * fy
        qpsi += mz
        # --- electromagnets and stops at the two axes (sensor points) ---
        gam, d, hem, a2 = c['gam'], c['d'], c['hem'], c['a2']
        gmin = d - c['stop']
        va1, va2, vb1, vb2 = self.coil_voltages(x, dv_a, dv_b)
        r = c['R']
        didt = []
        for xs, ip, ineg, vp, vn, re, red in ((a2, i1, i2, va1, va2, r_em[0], rd_em[0]),
                                               (-a2, i3, i4, vb1, vb2, r_em[1], rd_em[1])):
            ys = y + xs * psi - hem * phi - re      # against the electromagnets' rail
            yd = vy + xs * vpsi - hem * vphi - red
            # the coils see at most the stop's clearance: a platform pressed into a stop
            # is held by it (the penetration is a contact-model artefact), so the 1/g^2
            # pull cannot run away and drag it through the stop
            gp = max(d - ys, gmin)
            gn = max(d + ys, gmin)
            f = 0.5 * gam * (ip * ip / (gp * gp) - ineg * ineg / (gn * gn))
            pen = abs(ys) - c['stop']
            if pen > 0.0:
                fs = -math.copysign(c['kst'] * pen, ys) - c['cst'] * yd
                if fs * ys > 0.0:  # a stop pushes, never pulls
                    fs = 0.0
                f += fs
            qy += f
            qpsi += xs * f
            qphi -= hem * f
            # flux linkage Γ·i/g: Γ/g·di/dt − Γ·i/g²·dg/dt = v − R·i, dg_p/dt = −yd
            dp = (gp / gam) * (vp - r * ip - gam * ip * yd / (gp * gp))
            dn = (gn / gam) * (vn - r * ineg + gam * ineg * yd / (gn * gn))
            # asymmetric half-bridge: bipolar voltage, but the current cannot reverse
            didt.append(0.0 if ip <= 0.0 and dp < 0.0 else dp)
            didt.append(0.0 if ineg <= 0.0 and dn < 0.0 else dn)
        mi = self._mh_inv
        ay = mi[0][0] * qy + mi[0][1] * qphi + mi[0][2] * qpsi
        aphi = mi[1][0] * qy + mi[1][1] * qphi + mi[1][2] * qpsi
        apsi = mi[2][0] * qy + mi[2][1] * qphi + mi[2][2] * qpsi
        return [vy, vz, vphi, vth, vpsi, ay, qz / c['m'], aphi, qth / c['Jy'], apsi,
                didt[0], didt[1], didt[2], didt[3]]

    def step(self, x, dt: float, dv_a: float, dv_b: float, fy: float = 0.0,
             mz: float = 0.0, substeps: int | None = None) -> np.ndarray:
        """Advance ``x`` by ``dt`` [s] with classic RK4 in ``substeps`` equal substeps
        (compiled by :mod:`.kernel` where it applies; the Python below is the reference).
        On a track, :meth:`step_along`."""
        n = substeps or self.rig.simulation.substeps
        if self._kernel is not None:
            from .kernel import step
            return step(np.asarray(x, dtype=float), float(dt), int(n), float(dv_a),
                        float(dv_b), float(fy), float(mz), *self._kernel)
        h = dt / n
        s = [float(v) for v in x]
        f = self.derivative
        for _ in range(n):
            k1 = f(s, dv_a, dv_b, fy, mz)
            k2 = f([a + 0.5 * h * b for a, b in zip(s, k1)], dv_a, dv_b, fy, mz)
            k3 = f([a + 0.5 * h * b for a, b in zip(s, k2)], dv_a, dv_b, fy, mz)
            k4 = f([a + h * b for a, b in zip(s, k3)], dv_a, dv_b, fy, mz)
            s = [a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                 for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
            for j in range(10, 14):  # unidirectional amplifier
                if s[j] < 0.0:
                    s[j] = 0.0
        return np.array(s)

    def step_along(self, x, along: tuple[float, float], drive, t: float, dt: float,
                   dv_a: float, dv_b: float, fy: float = 0.0, mz: float = 0.0,
                   substeps: int | None = None) -> tuple[np.ndarray, tuple[float, float]]:
        """:meth:`step` on the track with x free: ``along`` = (X [m], V [m/s]) of the
        centre of gravity at ``t`` [s], integrated in the same RK4 stages under ``drive``
        (:class:`.track.Drive`: the drive's and the end stops' force); returns the state
        and (X, V) at ``t + dt``."""
        n = substeps or self.rig.simulation.substeps
        if self._track_kernel is not None:
            from .track_kernel import pack_drive, step_along
            if self._drive_packed[0] is not drive:
                self._drive_packed = (drive, pack_drive(drive))
            s = step_along(np.concatenate([np.asarray(x, float), along]), float(t),
                           float(dt), int(n), float(dv_a), float(dv_b), float(fy),
                           float(mz), *self._track_kernel, *self._drive_packed[1])
            return s[:14], (float(s[14]), float(s[15]))
        h = dt / n
        s = [float(v) for v in x] + [float(along[0]), float(along[1])]
        acc = drive.acceleration

        def f(q, tau, mid):
            X, V = q[14], q[15]
            a = acc(tau, X, V, mid)
            return self.derivative(q[:14], dv_a, dv_b, fy, mz, (X, V, a)) + [V, a]
        for j in range(n):
            t0 = t + j * h
            mid = t0 + 0.5 * h        # the profile's phase of this substep
            k1 = f(s, t0, mid)
            k2 = f([a + 0.5 * h * b for a, b in zip(s, k1)], mid, mid)
            k3 = f([a + 0.5 * h * b for a, b in zip(s, k2)], mid, mid)
            k4 = f([a + h * b for a, b in zip(s, k3)], t0 + h, mid)
            s = [a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                 for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
            for i in range(10, 14):
                if s[i] < 0.0:
                    s[i] = 0.0
        return np.array(s[:14]), (s[14], s[15])

    def sensor_positions(self, x) -> tuple[float, float]:
        """True lateral positions y_a, y_b [m] at the two sensor/actuator points."""
        x = np.asarray(x, dtype=float)
        a2, hem = self._c['a2'], self._c['hem']      # as kernel.sensor_positions
        ya = x[0] + a2 * x[4] - hem * x[2]
        yb = x[0] - a2 * x[4] - hem * x[2]
        return (float(ya), float(yb)) if np.ndim(ya) == 0 else (ya, yb)

    def touching(self, x) -> bool:
        """True while either sensor point is at or beyond a touchdown stop."""
        ya, yb = self.sensor_positions(x)
        return max(abs(ya), abs(yb)) >= self._c['stop']


class Sensors:
    """Sensor chain: gain, seeded Gaussian noise, ADC quantisation and calibration back to SI.

    ``counts(x)`` gives raw converter counts (what an I/O board sends) for
    ``(y_a, y_b, i1, i2, i3, i4)`` with the sensors' true gains (``rig``);
    ``to_si(counts)`` applies the calibration: the gains of ``calibration`` (the rig file
    the software was given, as the hardware driver converts a board's counts), by default
    the true ones. A calibration that differs is a miscalibrated sensor.
    """

    def __init__(self, rig: Rig, model: PlantModel, seed: int = 0,
                 calibration: Rig | None = None) -> None:
        s = rig.sensors
        cal = (calibration or rig).sensors
        self.model = model
        self.rng = np.random.default_rng(seed)
        self.lsb = 2.0 * s.adc_range / 2 ** s.adc_bits  # V per count
        self.cmax = 2 ** (s.adc_bits - 1) - 1
        self.gains = np.array([s.position_gain] * 2 + [s.current_gain] * 4)  # V per SI unit
        self.noise = np.array([s.position_noise] * 2 + [s.current_noise] * 4)
        self.calibration = np.array([cal.position_gain] * 2 + [cal.current_gain] * 4)
        self._sensor_counts = None   # the compiled kernel, looked up once (per tick after)

    def counts(self, x, rail: tuple[float, float] | None = None) -> np.ndarray:
        """Raw signed converter counts for the six channels (noise drawn from the seed);
        ``rail``: the electromagnets' rail offsets at axes a and b [m] (on a track): the
        position sensors measure against it."""
        if rail is not None and (rail[0] or rail[1]):
            x = np.array(x, dtype=float)
            a2 = self.model.constants['a2']
            x[0] -= 0.5 * (rail[0] + rail[1])           # y_a - r_a, y_b - r_b
            x[4] -= 0.5 * (rail[0] - rail[1]) / a2
        return self.counts_for(x, self.rng.standard_normal(6))

    def counts_for(self, x, z) -> np.ndarray:
        """Counts for state ``x`` with the standard-normal draws ``z`` (6,) given
        (:func:`.kernel.sensor_counts`)."""
        c = self.model.constants
        out = np.empty(6)
        if self._sensor_counts is None:
            self._sensor_counts = _compiled().sensor_counts
        self._sensor_counts(np.asarray(x, dtype=float), c['a2'], c['hem'], self.gains,
                             self.noise, np.asarray(z, dtype=float), self.lsb,
                             float(self.cmax), out)
        return out.astype(np.int64)

    def to_si(self, counts) -> np.ndarray:
        """Calibrate counts back to SI units (m, m, A, A, A, A)."""
        return np.asarray(counts, dtype=float) * self.lsb / self.calibration
