"""The closed loop's response to the track (issue 21; docs/model.md, "The moving
platform"): at constant speed V over a rail misaligned as a sine of wavelength λ, every
point of the platform sees the sine at f = V/λ, each with the phase of its own x. This is
the steady-state response of the sampled loop of :func:`.verify.closed_loop` (plant,
observer, integrators, delay) to that input, exact at the sampling instants: the forcing
over each period is integrated for the sine itself, not held.

The rails enter the 8-state model as in the nonlinear one: the magnets' lines pull toward
their rail with their (negative) stiffness and damping, ``(k + jω·c)·r`` per unit length
over each line; the electromagnets' bias stiffness acts on the gap to their rail,
``−2·k_b·r_e``, the back-EMF sees the rail's rate, ``+2·k_i·ṙ_e``; and the position sensors
measure against that rail, ``y − r_e``. Roll is left out, as in the design model (a rig
with h = 0 decouples it exactly)."""
from __future__ import annotations

import numpy as np

from maglev_plant.linear import PHYS, linear_model, load_map
from maglev_plant.rig import Rig

from .verify import closed_loop

RAILS = ('pm_left', 'pm_right', 'em')


def _line_integrals(a1: float, a2: float, wavenumber: float) -> tuple[complex, complex]:
    """∫ e^{jΩξ} dξ and ∫ ξ·e^{jΩξ} dξ over [a1, a2]."""
    w = wavenumber
    if abs(w) < 1e-12:
        return complex(a2 - a1), complex(0.5 * (a2 * a2 - a1 * a1))
    e1, e2 = np.exp(1j * w * a1), np.exp(1j * w * a2)
    i0 = (e2 - e1) / (1j * w)
    i1 = (a2 * e2 - a1 * e1) / (1j * w) + (e2 - e1) / (w * w)
    return complex(i0), complex(i1)


def rail_forcing(rig: Rig, rail: str, wavelength: float, speed: float) -> tuple[np.ndarray,
                                                                                np.ndarray]:
    """(F, m): the continuous forcing of the physical states ``[Δi, ẏ, y]`` (6,) and the
    measured positions' offset (2,) per unit complex amplitude of ``rail``'s sine at the
    centre of gravity's x (the sine ``Im(R·e^{jΩ(x−X)}·e^{jωt})``, Ω = 2π/λ, ω = Ω·V)."""
    if rail not in RAILS:
        raise ValueError(f'rail {rail!r}: one of {", ".join(RAILS)}')
    p, pm = rig.platform, rig.permanent_magnets
    w = 2 * np.pi / wavelength
    om = w * speed
    lm = linear_model(rig)
    Minv = np.linalg.inv(lm.M)
    F = np.zeros(6, complex)
    meas = np.zeros(2, complex)
    if rail == 'em':
        r = np.array([np.exp(1j * w * p.a2), np.exp(-1j * w * p.a2)])   # at axes a, b
        F[0:2] = 2 * rig.k_i * 1j * om * r / rig.inductance
        F[2:4] = Minv @ (-2 * rig.k_b * r)
        meas = -r
    else:
        length = p.a2 - p.a1
        k, c = pm.K_y / length, pm.C_y / length          # per unit length of one line
        front, rear = _line_integrals(p.a1, p.a2, w), _line_integrals(-p.a2, -p.a1, w)
        qy = (k + 1j * om * c) * (front[0] + rear[0])
        qpsi = (k + 1j * om * c) * (front[1] + rear[1])
        F[2:4] = Minv @ (load_map(rig) @ np.array([qy, qpsi]))
    return F, meas


def rail_response(design, rig: Rig, rail: str, wavelength: float, speed: float
                  ) -> np.ndarray:
    """The steady-state sensor-point positions ``(y_a, y_b)`` [m, complex, absolute] per
    unit complex amplitude of ``rail``'s sine, at constant ``speed`` [m/s]: the response
    at the sampling instants is ``Im(H·R·e^{jωkT})``."""
    dm = design.model
    T = dm.period
    om = 2 * np.pi / wavelength * speed
    F, meas = rail_forcing(rig, rail, wavelength, speed)
    Ap = linear_model(rig).A[np.ix_(PHYS, PHYS)]
    z = np.exp(1j * om * T)
    # ∫_0^T e^{A(T−s)}·F·e^{jωs} ds = (jωI − A)⁻¹·(e^{jωT}·I − Φ)·F
    Gd = np.linalg.solve(1j * om * np.eye(6) - Ap, (z * np.eye(6) - dm.Phi_p) @ F)
    A = closed_loop(design)
    L = design.L
    Kv, Ky = design.K[:, 2:4], design.K[:, 6:8]
    Km = np.hstack([Kv, Ky])
    Si = np.zeros((2, 6)); Si[:, 0:2] = np.eye(2)   # noqa: E702
    b = np.zeros(14, complex)
    b[0:6] = Gd
    # the observer's prior: Φ_m·L·(measured offset) now, G1·Δi[k+1] with the forcing
    b[6:10] = dm.Phi_m @ (L @ meas) + dm.G1_m @ (Si @ Gd)
    b[12:14] = -Km @ (L @ meas)                        # the command on the estimate
    X = np.linalg.solve(z * np.eye(14) - A, b)
    return X[4:6]
