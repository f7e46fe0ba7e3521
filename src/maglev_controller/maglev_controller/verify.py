"""Verification of a design: separation principle and per-loop stability margins."""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .design import Design


def separation(d: 'Design', acl: np.ndarray | None = None) -> float:
    """Largest distance (in z) between the closed loop with observer and the union of the
    requested controller and observer poles (0 means exact separation)."""
    from .design import _match, closed_loop
    acl = closed_loop(d) if acl is None else acl
    zc, zo = d.requested_z()
    return _match(np.concatenate([zc, zo]), np.linalg.eigvals(acl))


def _stable(A: np.ndarray) -> bool:
    return bool(np.max(np.abs(np.linalg.eigvals(A))) < 1.0)


def _edge(A, bc, lo: float, hi: float, stable_at_lo: bool) -> float:
    """Bisect the gain where stability changes between lo and hi (log scale)."""
    for _ in range(40):
        mid = np.sqrt(lo * hi)
        if _stable(A + mid * bc) == stable_at_lo:
            lo = mid
        else:
            hi = mid
    return float(np.sqrt(lo * hi))


def loop_margins(d: 'Design', channel: int, n_freq: int = 4000) -> dict[str, Any]:
    """Margins of the loop broken at plant input ``channel`` (the other loop closed).

    Returns the gain interval ``[gm_lower, gm_upper]`` over which the closed loop stays
    stable (an open-loop unstable plant has a lower gain margin), the phase margin [deg]
    at the gain crossover, and the delay margin [s] = phase margin / crossover frequency.
    """
    from .design import closed_loop
    A, b, c = closed_loop(d, channel)
    bc = np.outer(b, c)
    out: dict[str, Any] = {'channel': 'ab'[channel]}
    if not _stable(A + bc):
        return {**out, 'stable': False}
    lo = 1.0
    while lo > 1e-4 and _stable(A + lo * bc):
        lo /= 2.0
    out['gain_margin_lower'] = _edge(A, bc, 1.0, lo, True) if lo > 1e-4 else 0.0
    hi = 1.0
    while hi < 1e4 and _stable(A + hi * bc):
        hi *= 2.0
    out['gain_margin_upper'] = _edge(A, bc, 1.0, hi, True) if hi < 1e4 else float('inf')
    T = d.period
    w = np.linspace(1e-3, np.pi / T * 0.999, n_freq)
    z = np.exp(1j * w * T)
    n = A.shape[0]
    G = np.array([c @ np.linalg.solve(zi * np.eye(n) - A, b) for zi in z])
    Lw = -G  # negative-feedback loop transfer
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


def margins(d: 'Design') -> list[dict[str, Any]]:
    """Margins for both axes."""
    return [loop_margins(d, 0), loop_margins(d, 1)]
