"""Verification of a design: the closed loop, the separation principle and per-loop stability
margins. Imports nothing of :mod:`.design` (it verifies what design made: anything with the
attributes of :class:`Design`)."""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np


class Design(Protocol):
    """What the checks read of a design (:class:`maglev_controller.design.Design`)."""

    model: Any              # the discrete model (design.DiscreteModel)
    K: np.ndarray           # (2, 10) state feedback
    L: np.ndarray           # (4, 2) observer gain

    @property
    def period(self) -> float: ...

    def requested_z(self) -> tuple[np.ndarray, np.ndarray]: ...


def pole_distance(requested: Sequence[complex], achieved: Sequence[complex]) -> float:
    """Largest distance between requested and achieved poles after optimal pairing."""
    from scipy.optimize import linear_sum_assignment
    r, a = np.asarray(requested), np.asarray(achieved)
    cost = np.abs(r[:, None] - a[None, :])
    i, j = linear_sum_assignment(cost)
    return float(cost[i, j].max())


class TruePlant(Protocol):
    """The plant the controller runs on, where it differs from its design model (a
    :class:`maglev_controller.design.DiscreteModel` of another rig has these)."""

    Phi_p: np.ndarray       # (6, 6) physical states [Δi, ẏ, y]
    Gam_p: np.ndarray       # (6, 2)


def closed_loop(d: Design, break_channel: int | None = None, plant: TruePlant | None = None,
                sensor_scale: tuple[float, float] = (1.0, 1.0)
                ) -> np.ndarray | tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed loop of the discrete plant, observer, integrators and delay.

    State ``X = [x_p(6), x̄_m(4), q(2), d(2)]`` (plant, observer prior, integrators, applied
    command); the measured currents drive the observer, the integrators and the Δi
    feedback. With ``break_channel = j`` returns ``(A, b, c)`` of the loop broken at plant
    input ``j``: ``d_j[k+1] = w[k]`` and ``c·X = u_j[k]``; closing ``w = u_j`` gives the loop.

    ``plant``: the true plant's ``Phi_p``, ``Gam_p`` when they are not the design model's
    (a design tested on a perturbed rig; the observer keeps its own model).
    ``sensor_scale``: (position, current) measured per true value (a sensor whose gain is
    not the one its calibration assumes; 1: calibrated).
    """
    dm = d.model
    T, L = dm.period, d.L
    Phi_p, Gam_p = (dm.Phi_p, dm.Gam_p) if plant is None else (plant.Phi_p, plant.Gam_p)
    Kz, Kd = d.K[:, :8], d.K[:, 8:]
    Ki, Kv, Kq, Ky = Kz[:, 0:2], Kz[:, 2:4], Kz[:, 4:6], Kz[:, 6:8]
    Si = np.zeros((2, 6)); Si[:, 0:2] = sensor_scale[1] * np.eye(2)   # measured Δi = Si·x_p
    Sy = np.zeros((2, 6)); Sy[:, 4:6] = sensor_scale[0] * np.eye(2)   # measured y = Sy·x_p
    # x̂_m = (I − L·C_m)·x̄_m + L·Sy·x_p
    Xh_xb, Xh_xp = np.eye(4) - L @ dm.C_m, L @ Sy
    Km = np.hstack([Kv, Ky])                                # gains on [ẏ, y]
    U = np.hstack([-(Ki @ Si + Km @ Xh_xp), -(Km @ Xh_xb), -Kq, -Kd])   # (2, 14)
    A = np.zeros((14, 14))
    A[0:6, 0:6], A[0:6, 12:14] = Phi_p, Gam_p
    # x̄_m[k+1] = Φ_m·x̂_m[k] + G0·Δi[k] + G1·Δi[k+1],  Δi[k+1] = Si·(Φ_p·x_p + Γ_p·d)
    A[6:10, 0:6] = dm.Phi_m @ Xh_xp + dm.G0_m @ Si + dm.G1_m @ Si @ Phi_p
    A[6:10, 6:10] = dm.Phi_m @ Xh_xb
    A[6:10, 12:14] = dm.G1_m @ Si @ Gam_p
    A[10:12, 0:6], A[10:12, 10:12] = T * Si, np.eye(2)
    if break_channel is None:
        A[12:14, :] = U
        return A
    j, o = break_channel, 1 - break_channel
    A[12 + o, :] = U[o]
    b = np.zeros(14); b[12 + j] = 1.0
    return A, b, U[j].copy()


def separation(d: Design, acl: np.ndarray | None = None) -> float:
    """Largest distance (in z) between the closed loop with observer and the union of the
    requested controller and observer poles (0 means exact separation)."""
    acl = closed_loop(d) if acl is None else acl
    zc, zo = d.requested_z()
    return pole_distance(np.concatenate([zc, zo]), np.linalg.eigvals(acl))


def _stable(A: np.ndarray) -> bool:
    return bool(np.max(np.abs(np.linalg.eigvals(A))) < 1.0)


def _edge(A, bc, lo: float, hi: float, stable_at_lo: bool, iterations: int = 40) -> float:
    """Bisect the gain where stability changes between lo and hi (log scale)."""
    for _ in range(iterations):
        mid = np.sqrt(lo * hi)
        if _stable(A + mid * bc) == stable_at_lo:
            lo = mid
        else:
            hi = mid
    return float(np.sqrt(lo * hi))


def loop_margins(d: Design, channel: int, n_freq: int = 4000, plant: TruePlant | None = None,
                 sensor_scale: tuple[float, float] = (1.0, 1.0), bisections: int = 40
                 ) -> dict[str, Any]:
    """Margins of the loop broken at plant input ``channel`` (the other loop closed).

    Returns the gain interval ``[gm_lower, gm_upper]`` over which the closed loop stays
    stable (an open-loop unstable plant has a lower gain margin), the phase margin [deg]
    at the gain crossover, and the delay margin [s] = phase margin / crossover frequency.
    ``plant``, ``sensor_scale``: the design on another plant, as :func:`closed_loop`.
    ``bisections``: halvings of each gain margin's bracket (a bracket within a factor 2:
    20 give it to 1e-6 relative, 40 to the float's precision).
    """
    A, b, c = closed_loop(d, channel, plant, sensor_scale)
    bc = np.outer(b, c)
    out: dict[str, Any] = {'channel': 'ab'[channel]}
    if not _stable(A + bc):
        return {**out, 'stable': False}
    lo = 1.0
    while lo > 1e-4 and _stable(A + lo * bc):
        lo /= 2.0
    out['gain_margin_lower'] = _edge(A, bc, 1.0, lo, True, bisections) if lo > 1e-4 else 0.0
    hi = 1.0
    while hi < 1e4 and _stable(A + hi * bc):
        hi *= 2.0
    out['gain_margin_upper'] = (_edge(A, bc, 1.0, hi, True, bisections) if hi < 1e4
                                 else float('inf'))
    T = d.period
    w = np.linspace(1e-3, np.pi / T * 0.999, n_freq)
    Lw = _loop(A, b, c, np.exp(1j * w * T))
    mag = np.abs(Lw)
    cross = np.where(np.diff(np.sign(mag - 1.0)) != 0)[0]
    pms, dms = [], []
    for i in cross:
        ph = np.degrees(np.angle(Lw[i]))
        pm = 180.0 + ph if ph <= 0 else ph - 180.0
        pm = (pm + 180.0) % 360.0 - 180.0
        pms.append(abs(pm))
        dms.append(np.radians(abs(pm)) / w[i])
    if pms:
        k = int(np.argmin(pms))
        out['phase_margin_deg'] = float(pms[k])
        out['crossover_rad_s'] = float(w[cross[k]])
        out['delay_margin_s'] = float(min(dms))
    out['stable'] = True
    return out


def loop_response(d: Design, channel: int, freq_hz) -> np.ndarray:
    """The designed loop transfer at plant input ``channel`` (the other loop closed) at the
    frequencies ``freq_hz`` [Hz]: ``L(e^{jωT})``, with ``u_own = −L·u_applied`` (what a probe
    at the plant input measures, :mod:`maglev_tools.analysis.response`)."""
    A, b, c = closed_loop(d, channel)
    return _loop(A, b, c, np.exp(2j * np.pi * np.asarray(freq_hz, dtype=float) * d.period))


def _loop(A: np.ndarray, b: np.ndarray, c: np.ndarray, z: np.ndarray) -> np.ndarray:
    """−c·(zI − A)⁻¹·b at each z (the negative-feedback loop transfer)."""
    z = np.atleast_1d(z)
    M = z[:, None, None] * np.eye(A.shape[0]) - A          # one (zI − A) per frequency
    return -(np.linalg.solve(M, np.broadcast_to(b, (len(z), len(b)))[..., None])[..., 0] @ c)


def margins(d: Design) -> list[dict[str, Any]]:
    """Margins for both axes."""
    return [loop_margins(d, 0), loop_margins(d, 1)]
