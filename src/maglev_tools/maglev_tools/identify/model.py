"""The physical parameters that the lateral signals determine, and the sampled plant they
make (no ROS).

The lateral signals (coil current differences, the sensor points' positions) are fixed
mostly by eight rig values: the platform's mass and
yaw inertia, the magnets' lateral stiffness and damping per line, the coils' Γ = μ0·N²·A/2
and nominal gap (with the bias current i0, which the amplifier holds, they give L = Γ/d,
k_i = L·i0/d and k_b = k_i·i0/d), the coil resistance, and the position sensors' gain
(k_i enters both the force and the back-EMF, so the positions' scale is fixed against the
currents'; the current sensors are the reference). :func:`response` is the simulator's plant
linearised at rest (:func:`linearised`, the other rig values kept) and sampled as the loop
runs it: the load of sample k acts from t_k, the command answering
sample k from t_(k+1) (the computation delay), both held for one period (exact ZOH), so
that its transfer at the DFT bins of a record is exact, not a continuous-time
approximation.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from maglev_plant.rig import MU0, Rig, rig_from_dict


@dataclass(frozen=True)
class Parameter:
    """One identified rig value: its name, where it lives in the rig file, its unit and
    sign (the fit works on log|value|)."""

    name: str
    section: str
    key: str
    unit: str
    sign: float = 1.0


PARAMETERS = (
    Parameter('mass', 'platform', 'mass', 'kg'),
    Parameter('J_z', 'platform', 'J_z', 'kg*m^2'),
    Parameter('K_y', 'permanent_magnets', 'K_y', 'N/m', -1.0),
    Parameter('C_y', 'permanent_magnets', 'C_y', 'N*s/m'),
    Parameter('gamma', 'electromagnets', 'gamma', 'H*m'),
    Parameter('gap', 'electromagnets', 'gap', 'm'),
    Parameter('resistance', 'electromagnets', 'resistance', 'ohm'),
    Parameter('position_gain', 'sensors', 'position_gain', 'V/m'),
)
NAMES = tuple(p.name for p in PARAMETERS)

# what the lateral signals do not determine: kept from the input rig (docs/identification.md)
NOT_IDENTIFIED = {
    'platform.J_x, J_y, J_xz, h': 'heave, roll and pitch are passive and not measured',
    'permanent_magnets.K_z, C_z, K_yz': 'the vertical motion is not measured',
    'electromagnets.turns, area': 'only Γ = μ0·N²·A/2 enters (area is written from it, '
                                  'turns kept)',
    'electromagnets.bias_current': 'held by the amplifier; it sets the scale of k_i and k_b',
    'sensors.current_gain, shunt': 'the current sensors are the scale reference: one '
                                   'common factor on both sensor gains, Γ, R, mass, J_z, '
                                   'K_y and C_y changes the signals only through the roll '
                                   'coupling and gravity (a quarter as much as one value '
                                   'alone), whose values are kept, not identified',
    'sensors.noise, adc': 'the converter and the noise are not in the transfer',
    'platform.a1, a2, b': 'geometry, measured with a ruler',
}


def values_of(rig: Rig) -> np.ndarray:
    """The values of ``rig`` in :data:`PARAMETERS` order (SI)."""
    em = rig.electromagnets
    return np.array([rig.platform.mass, rig.platform.J_z, rig.permanent_magnets.K_y,
                     rig.permanent_magnets.C_y, rig.gamma, em.gap, em.resistance,
                     rig.sensors.position_gain])


def rig_with(rig: Rig, values: np.ndarray, name: str | None = None) -> Rig:
    """``rig`` with the ``values`` of :data:`PARAMETERS` (Γ is written as the area for
    its turns)."""
    d = rig.to_file_dict()
    d.get('permanent_magnets', {}).pop('map_file', None)
    for p, v in zip(PARAMETERS, values):
        if p.name == 'gamma':
            d['electromagnets']['area'] = float(2.0 * v / (MU0 * rig.electromagnets.turns ** 2))
        else:
            d[p.section][p.key] = float(v)
    if name is not None:
        d['name'] = name
    return rig_from_dict(d, 'identified rig')


# central-difference steps of the linearisation, per state [m, rad, m/s, rad/s, A] and input
_STATE_STEP = np.array([1e-7] * 2 + [1e-6] * 3 + [1e-5] * 2 + [1e-4] * 3 + [1e-5] * 4)
_INPUT_STEP = np.array([1e-3, 1e-3, 1e-2, 1e-2])          # V, V, N, N*m


def linearised(rig: Rig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The simulator's nonlinear plant (:class:`maglev_plant.model.PlantModel`, all six
    rigid-body motions, the four coils and the amplifiers' common-mode loops) linearised
    at rest by central differences: (A (14, 14), B (14, 4) for [dv_a, dv_b, F_y, M_z],
    C (4, 14) for [Δi_a, Δi_b, y_a, y_b]). Unlike the design's 8-state model it keeps the
    roll that a lateral force at the magnet plane excites below the centre of gravity
    (the passive roll mode near 5 Hz on the default rig)."""
    from maglev_plant.model import PlantModel
    m = PlantModel(rig, compiled=False)
    x0 = m.equilibrium()
    n = len(x0)

    def f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.asarray(m.derivative(x, *u), dtype=float)
    u0 = np.zeros(4)
    A = np.empty((n, n))
    for j, h in enumerate(_STATE_STEP):
        e = np.zeros(n); e[j] = h
        A[:, j] = (f(x0 + e, u0) - f(x0 - e, u0)) / (2 * h)
    B = np.empty((n, 4))
    for j, h in enumerate(_INPUT_STEP):
        e = np.zeros(4); e[j] = h
        B[:, j] = (f(x0, e) - f(x0, -e)) / (2 * h)
    a2, hem = rig.platform.a2, rig.electromagnets.height
    C = np.zeros((4, n))
    C[0, 10], C[0, 11], C[1, 12], C[1, 13] = 1.0, -1.0, 1.0, -1.0
    C[2, 0], C[2, 4], C[2, 2] = 1.0, a2, -hem                # as PlantModel.sensor_positions
    C[3, 0], C[3, 4], C[3, 2] = 1.0, -a2, -hem
    return A, B, C


def response(rig: Rig, freq_hz: np.ndarray, period: float,
             calibration: float | None = None) -> np.ndarray:
    """The sampled plant at ``freq_hz``: (M, 4, 4) complex, from [the command answering a
    sample: dv_a, dv_b [V]; that sample's load: F_y [N], M_z [N*m]] to the samples'
    measured [Δi_a, Δi_b [A], y_a, y_b [m]]. The positions are converted with the
    ``calibration`` gain [V/m] (the rig file's that recorded them; default ``rig``'s own),
    so a sensor whose true gain (``rig.sensors.position_gain``) differs reads
    true/calibration times the position."""
    from scipy.linalg import expm
    A, B, C = linearised(rig)
    if calibration is not None:
        C = C.copy()
        C[2:] *= rig.sensors.position_gain / calibration
    n = A.shape[0]
    blk = np.zeros((n + 4, n + 4))
    blk[:n, :n], blk[:n, n:] = A, B
    ex = expm(blk * period)
    Phi, Gam = ex[:n, :n], ex[:n, n:]
    z = np.exp(2j * np.pi * np.asarray(freq_hz, dtype=float) * period)
    out = np.empty((len(z), 4, 4), complex)
    eye = np.eye(n)
    delay = np.array([1.0, 1.0, 0.0, 0.0])       # the commands act one sample later
    for k, zk in enumerate(z):
        G = Gam * np.where(delay > 0, 1.0 / zk, 1.0)
        out[k] = C @ np.linalg.solve(zk * eye - Phi, G)
    return out
