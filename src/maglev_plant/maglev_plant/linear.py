"""The paper's 8-state linear electromechanical model, with the corrections of
docs/model.md (mass matrix ¼, K_y not 4·K_y, −R/L, M⁻¹ computed numerically).

State ``z = [Δi_a, Δi_b, ẏ_a, ẏ_b, q_a, q_b, y_a, y_b]`` with ``q = ∫Δi dt``,
input ``u = [Δv_a, Δv_b]`` [V], measured output ``[R_s·Δi_a, R_s·Δi_b, K_s·y_a, K_s·y_b]``
[V] (``C``) or the same in SI units (``C_si``), load input ``w = [F_y, M_z]`` at the centre.
Roll is neglected here (it is uncontrollable and unobservable from the two axes).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rig import Rig

Z_NAMES: tuple[str, ...] = ('di_a', 'di_b', 'vy_a', 'vy_b', 'q_a', 'q_b', 'y_a', 'y_b')
I_DI, I_V, I_Q, I_Y = slice(0, 2), slice(2, 4), slice(4, 6), slice(6, 8)
PHYS = (0, 1, 2, 3, 6, 7)  # indices of the physical (non-integrator) states in z


@dataclass(frozen=True)
class LinearModel:
    """Continuous-time matrices of the 8-state model (SI units)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    C_si: np.ndarray
    E: np.ndarray
    M: np.ndarray
    K_net: np.ndarray
    C_pm: np.ndarray

    def open_loop_poles(self) -> np.ndarray:
        """Eigenvalues of the physical 6-state part (the integrators add two at 0)."""
        return np.linalg.eigvals(self.A[np.ix_(PHYS, PHYS)])


def mechanics(rig: Rig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, net stiffness (PM + electromagnet bias) and PM damping matrices in (y_a, y_b).

    Returns
    -------
    M, K_net, C_pm : (2, 2) arrays
        ``M·q̈ + C_pm·q̇ + K_net·q = k_i·Δi + Q_ext``.
    """
    p, pm = rig.platform, rig.permanent_magnets
    jr = p.J_z / p.a2 ** 2
    M = 0.25 * np.array([[p.mass + jr, p.mass - jr], [p.mass - jr, p.mass + jr]])
    r = rig.dbar2 / p.a2 ** 2
    shape = np.array([[1 + r, 1 - r], [1 - r, 1 + r]])
    K_net = pm.K_y * shape - 2.0 * rig.k_b * np.eye(2)
    return M, K_net, pm.C_y * shape


def load_map(rig: Rig) -> np.ndarray:
    """Generalised forces on (y_a, y_b) per unit [F_y, M_z] at the centre (2×2)."""
    a2 = rig.platform.a2
    return np.array([[0.5, 0.5 / a2], [0.5, -0.5 / a2]])


def linear_model(rig: Rig) -> LinearModel:
    """Build the 8-state model from the rig parameters."""
    L, R, ki = rig.inductance, rig.electromagnets.resistance, rig.k_i
    M, K_net, C_pm = mechanics(rig)
    Minv = np.linalg.inv(M)
    A = np.zeros((8, 8))
    A[I_DI, I_DI] = -R / L * np.eye(2)
    A[I_DI, I_V] = -2.0 * ki / L * np.eye(2)
    A[I_V, I_DI] = ki * Minv
    A[I_V, I_V] = -Minv @ C_pm
    A[I_V, I_Y] = -Minv @ K_net
    A[I_Q, I_DI] = np.eye(2)
    A[I_Y, I_V] = np.eye(2)
    B = np.zeros((8, 2))
    B[I_DI, :] = np.eye(2) / L
    E = np.zeros((8, 2))
    E[I_V, :] = Minv @ load_map(rig)
    C_si = np.zeros((4, 8))
    C_si[0:2, I_DI] = np.eye(2)
    C_si[2:4, I_Y] = np.eye(2)
    scale = np.diag([rig.sensors.shunt] * 2 + [rig.sensors.position_gain] * 2)
    return LinearModel(A=A, B=B, C=scale @ C_si, C_si=C_si, E=E, M=M, K_net=K_net,
                       C_pm=C_pm)


def zero_power_offset(rig: Rig, force_y: float = 0.0, torque_z: float = 0.0) -> np.ndarray:
    """Steady-state sensor positions (y_a, y_b) [m] at zero current under a constant load.

    Only the negative stiffness balances the load: ``K_net·q_ss = Q_ext``; for a centred
    force this is ``y_ss = −F/(4·|K_y| + 4·k_b)``: toward the side the load comes from.
    """
    _, K_net, _ = mechanics(rig)
    q = load_map(rig) @ np.array([force_y, torque_z])
    return np.linalg.solve(K_net, q)


def to_platform(rig: Rig, y_a, y_b):
    """Convert sensor positions to platform lateral position y [m] and yaw ψ [rad]."""
    a2 = rig.platform.a2
    return (np.asarray(y_a) + np.asarray(y_b)) / 2.0, (np.asarray(y_a) - np.asarray(y_b)) / (2 * a2)
