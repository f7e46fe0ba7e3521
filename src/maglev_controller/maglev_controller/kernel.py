"""Compiled per-sample arithmetic of the observer, its sensor checks and the zero-power law.

The one implementation: :class:`~.observer.StateObserver`, :class:`~.sensor_check.SensorMonitor`
and :class:`~.law.ZeroPowerLaw` keep their state in the small arrays below and call these
functions, in the nodes and in the offline loop alike (which also calls them from its
compiled loop). Compiled with numba when it is installed (cached on disk); plain Python
otherwise, with the same results.

State layouts (float64 unless noted):

* observer ``s``: ``x_post[0:4]`` (ẏ_a, ẏ_b, y_a, y_b), ``q[4:6]`` [A*s], last Δi ``[6:8]``
  [A], ``[8]`` 1 once a sample was processed.
* monitor ``mi`` (int64): same-reading runs ``[0:2]``, invalid totals ``[2:4]``, missing
  total ``[4]``, missing run ``[5]``, fault ``[6]``, reason ``[7]`` (:data:`REASONS`), the
  count behind the reason ``[8]``, window fill ``[9]``, window position ``[10]``;
  ``mf``: last readings ``[0:2]`` [m]; ``win`` (int8, 2 x 2*coast_limit): invalid flags.
* limits ``lim``: max_abs_position, innovation_gate, frozen_samples, coast_limit,
  contact_position, missing_limit (see :class:`~.sensor_check.SensorLimits`).
* law ``ls``: applied command ``d[0:2]`` [V], integral offset ``[2:4]`` [A*s], last q
  ``[4:6]``, ``[6]`` 1 once q was seen, saturated ``[7]``, saturated count ``[8]``,
  saturated run ``[9]``, alarms ``[10]``, safe ``[11]``.
"""
from __future__ import annotations

import numpy as np

try:
    from numba import njit
except ImportError:            # pragma: no cover - numba is in requirements.txt
    def njit(*a, **k):
        return (lambda f: f) if not (a and callable(a[0])) else a[0]

REASONS = ('', 'missing', 'y_a', 'y_b')
N_OBS, N_MON, N_LAW = 9, 11, 12

# the slots of the layouts above, by name (a vector's first slot; numba takes these as
# compile-time constants)
OBS_X, OBS_Q, OBS_DI, OBS_STARTED = 0, 4, 6, 8
MON_SAME, MON_INVALID, MON_MISSING, MON_MISSING_RUN = 0, 2, 4, 5
MON_FAULT, MON_REASON, MON_REASON_COUNT, MON_FILL, MON_POS = 6, 7, 8, 9, 10
LIM_MAX_ABS, LIM_GATE, LIM_FROZEN, LIM_COAST, LIM_CONTACT, LIM_MISSING = 0, 1, 2, 3, 4, 5
LAW_D, LAW_Q_OFFSET, LAW_LAST_Q, LAW_HAVE_Q = 0, 2, 4, 6
LAW_SATURATED, LAW_SAT_COUNT, LAW_SAT_RUN, LAW_ALARMS, LAW_SAFE = 7, 8, 9, 10, 11


@njit(cache=True)
def monitor_missing(mi, lim, n):  # pragma: no cover - compiled
    """``n`` more samples in a row never arrived."""
    mi[MON_MISSING] += n
    mi[MON_MISSING_RUN] += n
    if mi[MON_MISSING_RUN] >= lim[LIM_MISSING] and mi[MON_FAULT] == 0:
        mi[MON_FAULT], mi[MON_REASON], mi[MON_REASON_COUNT] = 1, 1, mi[MON_MISSING_RUN]


@njit(cache=True)
def monitor_check(mi, mf, win, lim, y, innov, has_innov, valid):  # pragma: no cover
    """Validity of the readings ``y`` (2,) given ``innov`` (2,) into ``valid`` (2,)."""
    mi[MON_MISSING_RUN] = 0
    for ch in range(2):
        yc = y[ch]
        ok = abs(yc) <= lim[LIM_MAX_ABS]
        mi[MON_SAME + ch] = mi[MON_SAME + ch] + 1 if yc == mf[ch] else 0
        mf[ch] = yc
        if mi[MON_FAULT] == 0:
            if has_innov:
                e = innov[ch]
                at_stop = abs(yc) > lim[LIM_CONTACT] and abs(yc - e) > lim[LIM_CONTACT]
                ok = ok and (abs(e) <= lim[LIM_GATE] or at_stop)
            if lim[LIM_FROZEN] > 0:
                ok = ok and mi[MON_SAME + ch] < lim[LIM_FROZEN] - 1
            win[ch, mi[MON_POS]] = 0 if ok else 1
        valid[ch] = ok
        if not ok:
            mi[MON_INVALID + ch] += 1
    if mi[MON_FAULT] == 0:
        n = win.shape[1]
        mi[MON_POS] = (mi[MON_POS] + 1) % n
        mi[MON_FILL] = min(mi[MON_FILL] + 1, n)
        for ch in range(2):
            bad = 0
            for j in range(n):
                bad += win[ch, j]
            if bad >= lim[LIM_COAST]:
                mi[MON_FAULT], mi[MON_REASON], mi[MON_REASON_COUNT] = 1, 2 + ch, bad
                return


@njit(cache=True)
def observer_coast(s, Phi, G, T, n):  # pragma: no cover - compiled
    """Predict ``n`` samples with the last Δi held (``G`` = G0 + G1)."""
    x = np.empty(4)
    for _ in range(n):
        for i in range(4):
            acc = G[i, 0] * s[OBS_DI] + G[i, 1] * s[OBS_DI + 1]
            for j in range(4):
                acc += Phi[i, j] * s[OBS_X + j]
            x[i] = acc
        s[OBS_X:OBS_X + 4] = x
        s[OBS_Q] += T * s[OBS_DI]
        s[OBS_Q + 1] += T * s[OBS_DI + 1]


@njit(cache=True)
def observer_update(s, Phi, G0, G1, C, L, T, meas, mi, mf, win, lim,
                    z, innov, valid):  # pragma: no cover - compiled
    """Sample k: ``meas`` = [Δi_a, Δi_b, y_a, y_b] -> ``z`` (8,), ``innov`` (2,), ``valid``."""
    prior = np.empty(4)
    first = s[OBS_STARTED] == 0.0
    if first:
        prior[0], prior[1], prior[2], prior[3] = 0.0, 0.0, meas[2], meas[3]
    else:
        for i in range(4):
            acc = (G0[i, 0] * s[OBS_DI] + G0[i, 1] * s[OBS_DI + 1] + G1[i, 0] * meas[0]
                   + G1[i, 1] * meas[1])
            for j in range(4):
                acc += Phi[i, j] * s[OBS_X + j]
            prior[i] = acc
        s[OBS_Q] += T * s[OBS_DI]
        s[OBS_Q + 1] += T * s[OBS_DI + 1]
    for r in range(2):
        acc = 0.0
        for j in range(4):
            acc += C[r, j] * prior[j]
        innov[r] = meas[2 + r] - acc
    monitor_check(mi, mf, win, lim, meas[2:4], innov, not first, valid)
    for i in range(4):
        acc = prior[i]
        for r in range(2):
            if valid[r]:
                acc += L[i, r] * innov[r]
        s[OBS_X + i] = acc
    s[OBS_DI], s[OBS_DI + 1], s[OBS_STARTED] = meas[0], meas[1], 1.0
    z[0], z[1] = meas[0], meas[1]
    z[2], z[3] = s[OBS_X], s[OBS_X + 1]             # velocities
    z[4], z[5] = s[OBS_Q], s[OBS_Q + 1]             # integrals
    z[6], z[7] = s[OBS_X + 2], s[OBS_X + 3]         # positions


@njit(cache=True)
def law_update(ls, K, limit, alarm_samples, z_hat, u):  # pragma: no cover - compiled
    """u = −K·[z; d] with saturation, conditional integration and the safe state."""
    if ls[LAW_SAFE] != 0.0:
        ls[LAW_D], ls[LAW_D + 1], ls[LAW_SATURATED], ls[LAW_SAT_RUN] = 0.0, 0.0, 0.0, 0.0
        u[0], u[1] = 0.0, 0.0
        return
    if ls[LAW_SATURATED] != 0.0 and ls[LAW_HAVE_Q] != 0.0:   # hold the integrals
        ls[LAW_Q_OFFSET] += z_hat[4] - ls[LAW_LAST_Q]
        ls[LAW_Q_OFFSET + 1] += z_hat[5] - ls[LAW_LAST_Q + 1]
    ls[LAW_LAST_Q], ls[LAW_LAST_Q + 1], ls[LAW_HAVE_Q] = z_hat[4], z_hat[5], 1.0
    sat = False
    for r in range(2):
        acc = K[r, 8] * ls[LAW_D] + K[r, 9] * ls[LAW_D + 1]
        for j in range(8):
            zj = z_hat[j] - (ls[LAW_Q_OFFSET + j - 4] if j == 4 or j == 5 else 0.0)
            acc += K[r, j] * zj
        raw = -acc
        v = raw
        if v > limit:
            v = limit
        elif v < -limit:
            v = -limit
        sat = sat or v != raw
        u[r] = v
    ls[LAW_D], ls[LAW_D + 1] = u[0], u[1]
    ls[LAW_SATURATED] = 1.0 if sat else 0.0
    if sat:
        ls[LAW_SAT_COUNT] += 1.0
        ls[LAW_SAT_RUN] += 1.0
    else:
        ls[LAW_SAT_RUN] = 0.0
    if ls[LAW_SAT_RUN] == alarm_samples:
        ls[LAW_ALARMS] += 1.0


# --------------------------------------------------------------------- command horizon
# load estimator state ``hs``: the load estimate [F_y, M_z] (low-passed) and the previous
# velocity estimate, named by these slots.
HS_LOAD, HS_V_PREV, HS_SEEN, N_HS = slice(0, 2), slice(2, 4), 4, 5


@njit(cache=True)
def load_estimate(hs, z, W, T, alpha):  # pragma: no cover - compiled
    """Update the low-passed load estimate in ``hs`` from the estimate ``z`` (8,).

    ``W`` (2, 8) maps ``[Δi, ẏ, ẏ_prev, y]`` to the load [F_y, M_z] that balances them:
    the generalised force ``M·ÿ + C·ẏ + K·y − k_i·Δi`` (ÿ from the velocity difference),
    mapped back to the centre of gravity."""
    if hs[4] == 0.0:
        hs[2], hs[3], hs[4] = z[2], z[3], 1.0
    for r in range(2):
        raw = (W[r, 0] * z[0] + W[r, 1] * z[1] + W[r, 2] * z[2] + W[r, 3] * z[3]
               + W[r, 4] * hs[2] + W[r, 5] * hs[3] + W[r, 6] * z[6] + W[r, 7] * z[7])
        hs[r] += alpha * (raw - hs[r])
    hs[2], hs[3] = z[2], z[3]


@njit(cache=True)
def horizon_predict(hs, z_hat, d, ls, K, Phi, Gam, Gw, Bias, Qshift, limit, offsets,
                    out, meas):  # pragma: no cover - compiled
    """The commands the law would send at the sample offsets ``offsets`` (ascending, ≥ 1)
    if no new measurement came: the closed loop ``ξ ← Φ·ξ + Γ·u + Γ_w·ŵ``, ``u = −K·ξ``
    (clipped) of the design model from ``ξ = [z − bias(ŵ); d]``, with the load estimate
    ``ŵ`` held. ``d`` is the command applied during the sample (the law's input), ``ls``
    the law's state (integral offset, safe state). The observer's known steady-state bias
    under a load (it is blind to the load) is removed from the start state, and the
    integrals are shifted by what they absorbed of it (``Qshift``), so that the law on the
    corrected state answers as the law on the estimate does.
    ``out`` (n, 2) [V]; ``meas`` (n, 4): the predicted measurement of each of those
    samples, ``[Δi_a, Δi_b, y_a, y_b]`` [A, m] (NaN in the safe state: nothing predicted)."""
    n = offsets.shape[0]
    if ls[LAW_SAFE] != 0.0:            # safe state: zero from now on
        for j in range(n):
            out[j, 0], out[j, 1] = 0.0, 0.0
            for c in range(4):
                meas[j, c] = np.nan
        return
    xi = np.empty(10)
    nxt = np.empty(10)
    for i in range(8):
        xi[i] = z_hat[i]
    xi[4] -= ls[LAW_Q_OFFSET]
    xi[5] -= ls[LAW_Q_OFFSET + 1]
    for i in range(4):                 # bias rows: vy_a, vy_b, y_a, y_b
        e = Bias[i, 0] * hs[0] + Bias[i, 1] * hs[1]
        xi[2 + i if i < 2 else 4 + i] += e
    for r in range(2):                 # the integral that absorbed that bias, shifted
        xi[4 + r] -= Qshift[r, 0] * hs[0] + Qshift[r, 1] * hs[1]
    xi[8], xi[9] = d[0], d[1]
    u = np.empty(2)
    step = 0
    for j in range(n):
        while True:
            for r in range(2):
                acc = 0.0
                for c in range(10):
                    acc += K[r, c] * xi[c]
                v = -acc
                if v > limit:
                    v = limit
                elif v < -limit:
                    v = -limit
                u[r] = v
            if step == offsets[j]:
                break
            for i in range(10):
                acc = Gam[i, 0] * u[0] + Gam[i, 1] * u[1] + Gw[i, 0] * hs[0] + Gw[i, 1] * hs[1]
                for c in range(10):
                    acc += Phi[i, c] * xi[c]
                nxt[i] = acc
            xi[:] = nxt
            step += 1
        out[j, 0], out[j, 1] = u[0], u[1]
        meas[j, 0], meas[j, 1], meas[j, 2], meas[j, 3] = xi[0], xi[1], xi[6], xi[7]
