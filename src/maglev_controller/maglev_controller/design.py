"""Discrete-time zero-power controller and observer design (no ROS).

Design model, at the loop period T (see docs/design.md):

* the physical states ``x_p = [Δi_a, Δi_b, ẏ_a, ẏ_b, y_a, y_b]`` are discretised exactly
  with a zero-order hold on the differential voltages;
* the integral states are the controller's own digital integrators of the *measured*
  current, ``q[k+1] = q[k] + T·Δi[k]`` (not estimated: an estimated integral is a lag);
* the one-sample computation delay is modelled by the input state ``d[k] = u[k−1]``: the
  command computed from the sample at ``t_k`` is applied from ``t_{k+1}``.

The state feedback ``u = −K·[z; d]`` places 10 poles (8 of the paper's model, 2 of the
delay). As in the paper, the currents are measured, not estimated: a current-form observer
of the mechanical states ``x_m = [ẏ_a, ẏ_b, y_a, y_b]``, driven by the *measured* Δi
(first-order hold between samples), filters the positions and supplies the velocities,
with 4 poles of ``Φ_m − L·C_m·Φ_m``. It needs no voltage command and is blind only to the
external load, which then costs a position error of about F/(m·ω_obs²).
"""
from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from maglev_plant.linear import PHYS, LinearModel, linear_model, zero_power_offset
from maglev_plant.rig import Rig

from .verify import closed_loop, margins, pole_distance, separation

N_CTRL, N_DELAY, N_OBS = 8, 2, 4


class DesignError(ValueError):
    """The model or the requested poles do not allow a design."""


class PoleSetError(DesignError):
    """A requested pole set is malformed, unstable or cannot be placed."""


# ----------------------------------------------------------------------------- poles
@dataclass(frozen=True)
class PoleSet:
    """Requested continuous-time poles [rad/s] (mapped to z = exp(s·T) for the design)."""

    controller: tuple[complex, ...]
    delay: tuple[complex, ...]
    observer: tuple[complex, ...]

    def to_dict(self) -> dict[str, list[str]]:
        return {k: [_fmt(p) for p in getattr(self, k)] for k in ('controller', 'delay', 'observer')}


def _fmt(p: complex) -> str:
    p = complex(p)
    return f'{p.real:g}' if p.imag == 0 else f'{p.real:g}{p.imag:+g}j'


def _parse_pole(where: str, raw: Any) -> complex:
    try:
        if isinstance(raw, (list, tuple)) and len(raw) == 2:
            value = complex(float(raw[0]), float(raw[1]))
        elif isinstance(raw, bool):
            raise TypeError
        else:
            value = complex(str(raw).replace(' ', '')) if isinstance(raw, str) else complex(raw)
    except (TypeError, ValueError):
        raise PoleSetError(f'{where}: cannot read {raw!r} as a pole; write -40, "-40+30j" '
                           f'or [-40, 30] (rad/s)') from None
    if not np.isfinite(value):
        raise PoleSetError(f'{where}: pole {raw!r} is not finite')
    return value


def pole_set_from_dict(data: Any, source: str = '<dict>') -> PoleSet:
    """Validate a pole-set mapping: counts, conjugate pairs, stability, multiplicity."""
    if not isinstance(data, dict):
        raise PoleSetError(f'{source}: a pole file is a mapping with keys controller, delay, '
                           f'observer')
    counts = {'controller': N_CTRL, 'delay': N_DELAY, 'observer': N_OBS}
    max_mult = {'controller': 2, 'delay': 2, 'observer': 2}  # rank of B, B, C_m
    out = {}
    for key, n in counts.items():
        raw = data.get(key)
        if not isinstance(raw, list) or len(raw) != n:
            got = len(raw) if isinstance(raw, list) else raw
            raise PoleSetError(f'{source}: {key} needs a list of {n} poles in rad/s, got {got!r}')
        poles = [_parse_pole(f'{source}: {key}[{i}]', v) for i, v in enumerate(raw)]
        for i, s in enumerate(poles):
            if s.real >= 0:
                raise PoleSetError(f'{source}: {key}[{i}] = {_fmt(s)} rad/s is not stable; '
                                   f'every requested pole needs a negative real part')
            if s.imag != 0 and not any(np.isclose(s.conjugate(), o) for o in poles):
                raise PoleSetError(f'{source}: {key}[{i}] = {_fmt(s)} has no conjugate '
                                   f'{_fmt(s.conjugate())} in the set')
        for s in poles:
            mult = sum(np.isclose(s, o) for o in poles)
            if mult > max_mult[key]:
                raise PoleSetError(
                    f'{source}: {key} repeats {_fmt(s)} {mult} times; with '
                    f'{max_mult[key]} independent {"inputs" if key != "observer" else "outputs"}'
                    f' a pole can be placed at most {max_mult[key]} times')
        out[key] = tuple(poles)
    return PoleSet(**out)


def load_poles(path: str | Path | None = None) -> PoleSet:
    """Load a pole-set YAML file (default: the shipped ``config/poles.yaml``)."""
    if path is None:
        from maglev_plant.paths import share_path
        path = share_path('maglev_controller', 'config', 'poles.yaml')
    from maglev_plant.files import read_yaml
    data, _ = read_yaml(path, PoleSetError, 'pole file')
    return pole_set_from_dict(data, str(path))


# ----------------------------------------------------------------------------- model
@dataclass(frozen=True)
class DiscreteModel:
    """ZOH discretisation with integrators and the one-sample delay, plus the observer's
    mechanical model with the measured current as a first-order-hold input."""

    period: float
    Phi_p: np.ndarray     # (6, 6) physical states [Δi, ẏ, y]
    Gam_p: np.ndarray     # (6, 2)
    Phi: np.ndarray       # (10, 10) [z(8); d(2)]
    Gam: np.ndarray       # (10, 2)
    Phi_m: np.ndarray     # (4, 4) mechanical states [ẏ, y]
    G0_m: np.ndarray      # (4, 2) weight of Δi[k]
    G1_m: np.ndarray      # (4, 2) weight of Δi[k+1]
    C_m: np.ndarray       # (2, 4) measured positions


def discretize(lin: LinearModel, period: float) -> DiscreteModel:
    """Exact ZOH of the physical part; digital integrators; delay state; FOH observer model."""
    p = list(PHYS)
    Ap, Bp = lin.A[np.ix_(p, p)], lin.B[p, :]
    n, m = Ap.shape[0], Bp.shape[1]
    blk = np.zeros((n + m, n + m))
    blk[:n, :n], blk[:n, n:] = Ap, Bp
    from scipy.linalg import expm  # here, not at import: a cached design needs no scipy
    ex = expm(blk * period)
    Phi_p, Gam_p = ex[:n, :n], ex[:n, n:]
    Phi = np.zeros((10, 10))
    Gam = np.zeros((10, 2))
    Phi[np.ix_(p, p)] = Phi_p
    Phi[np.ix_(p, [8, 9])] = Gam_p       # applied input is the delayed command d
    Phi[4:6, 4:6] = np.eye(2)            # q[k+1] = q[k] + T·Δi[k]
    Phi[4:6, 0:2] = period * np.eye(2)
    Gam[8:10, :] = np.eye(2)             # d[k+1] = u[k]
    mech = [2, 3, 6, 7]
    Am, Bm = lin.A[np.ix_(mech, mech)], lin.A[np.ix_(mech, [0, 1])]
    blk = np.zeros((8, 8))
    blk[0:4, 0:4], blk[0:4, 4:6], blk[4:6, 6:8] = Am * period, Bm * period, np.eye(2)
    ex = expm(blk)                       # FOH: Δi(t) = Δi[k] + (Δi[k+1] − Δi[k])·τ/T
    Phi_m, Ga, Gb = ex[0:4, 0:4], ex[0:4, 4:6], ex[0:4, 6:8]
    C_m = np.zeros((2, 4)); C_m[:, 2:4] = np.eye(2)
    return DiscreteModel(period, Phi_p, Gam_p, Phi, Gam, Phi_m, Ga - Gb, Gb, C_m)


def _pbh(A: np.ndarray, B: np.ndarray, tol: float = 1e-9) -> list[complex]:
    """Eigenvalues of A that (A, B) cannot move (PBH rank test)."""
    bad = []
    n = A.shape[0]
    for lam in np.linalg.eigvals(A):
        sv = np.linalg.svd(np.hstack([lam * np.eye(n) - A, B]), compute_uv=False)
        if sv[-1] < tol * max(1.0, sv[0]):
            bad.append(complex(lam))
    return bad


def _place(A: np.ndarray, B: np.ndarray, poles_z: Sequence[complex], what: str) -> np.ndarray:
    import scipy.signal
    try:
        with warnings.catch_warnings():  # YT's robustness iteration may stop early;
            warnings.simplefilter('ignore', UserWarning)  # placement is verified below
            res = scipy.signal.place_poles(A, B, np.array(poles_z), method='YT', maxiter=200)
    except ValueError as exc:
        raise PoleSetError(f'{what}: scipy could not place the poles: {exc}') from None
    return np.real(res.gain_matrix)


# ----------------------------------------------------------------------------- design
@dataclass
class Design:
    """Result of :func:`design`: gains, matrices and the verification report."""

    rig: Rig
    poles: PoleSet
    model: DiscreteModel
    K: np.ndarray                      # (2, 10) u = −K·[z; d]
    L: np.ndarray                      # (4, 2) current-form observer gain
    report: dict[str, Any] = field(default_factory=dict)

    @property
    def period(self) -> float:
        return self.model.period

    def requested_z(self) -> tuple[np.ndarray, np.ndarray]:
        T = self.period
        ctrl = np.exp(np.array(self.poles.controller + self.poles.delay) * T)
        return ctrl, np.exp(np.array(self.poles.observer) * T)


def design(rig: Rig, poles: PoleSet, rate: float | None = None,
           model: LinearModel | None = None) -> Design:
    """Place controller and observer poles and verify the result.

    Parameters
    ----------
    rig : Rig
        Rig parameters (the model is derived from them).
    poles : PoleSet
        Requested s-plane poles [rad/s].
    rate : float, optional
        Loop rate [Hz]; defaults to ``rig.loop.rate``.
    model : LinearModel, optional
        Continuous model to design on (e.g. an identified one); default: derived from rig.

    Raises
    ------
    DesignError
        Uncontrollable or unobservable model; :class:`PoleSetError` for poles that
        cannot be placed or are not achieved to 1e-6.
    """
    rate = rig.loop.rate if rate is None else float(rate)
    if not (np.isfinite(rate) and rate > 0):
        raise DesignError(f'rate = {rate!r} Hz: the loop rate must be a positive number')
    T = 1.0 / rate
    lin = linear_model(rig) if model is None else model
    dm = discretize(lin, T)
    bad = _pbh(dm.Phi, dm.Gam)
    if bad:
        raise DesignError(f'the discrete model is not controllable: modes {bad} cannot be '
                          f'moved (check k_i, the inductance and the rate)')
    bad = _pbh(dm.Phi_m.T, (dm.C_m @ dm.Phi_m).T)
    if bad:
        raise DesignError(f'the mechanical model is not observable from the positions: '
                          f'modes {bad}')
    d = Design(rig=rig, poles=poles, model=dm, K=np.zeros((2, 10)), L=np.zeros((4, 2)))
    zc, zo = d.requested_z()
    if np.any(np.abs(zc) < 1e-12):
        raise PoleSetError('a controller pole maps to z = 0 at this rate; choose slower poles')
    d.K = _place(dm.Phi, dm.Gam, zc, 'controller poles')
    d.L = _place(dm.Phi_m.T, (dm.C_m @ dm.Phi_m).T, zo, 'observer poles').T
    ach_c = np.linalg.eigvals(dm.Phi - dm.Gam @ d.K)
    ach_o = np.linalg.eigvals(dm.Phi_m - d.L @ dm.C_m @ dm.Phi_m)
    err_c, err_o = pole_distance(zc, ach_c), pole_distance(zo, ach_o)
    if err_c > 1e-6 or err_o > 1e-6:
        raise PoleSetError(f'poles not achieved: controller error {err_c:.2e}, observer '
                           f'error {err_o:.2e} (in z); the set is too ill-conditioned, '
                           f'spread repeated poles apart')
    acl = closed_loop(d)
    unit = zero_power_offset(rig, 1.0, 0.0)
    unit_t = zero_power_offset(rig, 0.0, 1.0)
    d.report = {
        'rate_hz': rate,
        'open_loop_poles': [complex(p) for p in lin.open_loop_poles()],
        'controller_requested_z': [complex(p) for p in zc],
        'controller_achieved_z': [complex(p) for p in ach_c],
        'observer_requested_z': [complex(p) for p in zo],
        'observer_achieved_z': [complex(p) for p in ach_o],
        'controller_error': err_c,
        'observer_error': err_o,
        'separation_error': separation(d, acl),
        'closed_loop_spectral_radius': float(np.max(np.abs(np.linalg.eigvals(acl)))),
        'margins': margins(d),
        'offset_per_newton_m': float(unit[0]),
        'yaw_per_newton_metre_rad': float((unit_t[0] - unit_t[1]) / (2 * rig.platform.a2)),
    }
    return d
