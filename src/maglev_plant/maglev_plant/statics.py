"""The nonlinear plant's zero-power equilibrium under a constant load (no ROS).

The linear prediction (:func:`maglev_plant.linear.zero_power_offset`) balances the load
with the linearised negative stiffness alone. The nonlinear plant settles elsewhere: the
coils' pull grows as 1/g², the magnets' lateral stiffness changes with heave (``K_yz``) and
is linear only within ``linear_range``, the load at the centre of gravity rolls the
platform (height ``h``), and roll moves the sensor points (``height``). This module solves
the same static balance on :meth:`maglev_plant.model.PlantModel.derivative`, the
simulator's own equations, so the two cannot drift apart.

At a zero-power rest the controller's integrators have driven both current differences to
zero. The amplifier's common-mode loop then holds every coil at the bias current and the
difference voltages are zero (``R·i = v`` per coil at rest), so what remains is the
platform's pose: five unknowns (y, z, φ, θ, ψ) and five equations (no net force or
moment). Solved by Newton's method with a central-difference Jacobian, starting from the
linear prediction.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .linear import to_platform, zero_power_offset
from .model import PlantModel
from .rig import Rig

_POSE = slice(0, 5)      # y, z, phi, theta, psi in the model's state
_ACCEL = slice(5, 10)    # their accelerations in its derivative


class NoEquilibrium(ValueError):
    """The load has no zero-power rest inside the stops (or Newton's method failed)."""


@dataclass(frozen=True)
class ZeroPowerRest:
    """The platform at rest, every coil at the bias current, under ``force_y`` [N] and
    ``torque_z`` [N·m] at the centre of gravity."""

    force_y: float
    torque_z: float
    pose: np.ndarray          # y [m], z [m], phi, theta, psi [rad]
    y_a: float                # sensor position of axis a [m] (y + a2·ψ − height·φ)
    y_b: float                # sensor position of axis b [m]
    y: float                  # platform position from the sensors [m], as the analysis reads
    psi: float                # platform yaw from the sensors [rad]
    iterations: int


def zero_power_rest(rig: Rig, force_y: float = 0.0, torque_z: float = 0.0,
                    model: PlantModel | None = None, tol: float = 1e-12,
                    max_iter: int = 30, acceleration: float = 0.0) -> ZeroPowerRest:
    """The nonlinear zero-power equilibrium under a constant load.

    Parameters
    ----------
    rig : Rig
        Validated rig parameters.
    force_y, torque_z : float
        Constant lateral force [N] and yaw torque [N·m] at the centre of gravity.
    model : PlantModel, optional
        The plant model to solve on (default: one built from ``rig``).
    tol : float
        Newton's step [m or rad] below which the rest is found.
    acceleration : float
        A held acceleration of the drive along the track [m/s²] (docs/model.md, "The
        moving platform"): its pitch moment tilts the platform, and the tilt changes the
        magnets' lateral stiffness front and rear.

    Raises
    ------
    NoEquilibrium
        If the rest lies at or beyond the lateral stops, or Newton's method does not
        converge (a load the magnets cannot hold).
    """
    pm = model if model is not None else PlantModel(rig, compiled=False)
    drive = (0.0, 0.0, float(acceleration)) if acceleration else None
    x = pm.equilibrium()
    i0 = rig.electromagnets.bias_current

    def residual(pose: np.ndarray) -> np.ndarray:
        x[_POSE] = pose
        return np.asarray(pm.derivative(x, 0.0, 0.0, force_y, torque_z,
                                        motion=drive)[_ACCEL])

    pose = _linear_start(rig, force_y, torque_z)
    h = 1e-7
    iterations = 0
    while iterations < max_iter:
        iterations += 1
        r = residual(pose)
        jac = np.empty((5, 5))
        for j in range(5):
            e = np.zeros(5)
            e[j] = h
            jac[:, j] = (residual(pose + e) - residual(pose - e)) / (2 * h)
        try:
            step = np.linalg.solve(jac, -r)
        except np.linalg.LinAlgError:
            raise NoEquilibrium(f'no zero-power rest for F_y = {force_y:g} N, M_z = '
                                f'{torque_z:g} N*m: singular stiffness') from None
        pose = pose + step
        if np.max(np.abs(step)) < tol:
            break
    if np.max(np.abs(step)) >= tol:
        raise NoEquilibrium(f'no zero-power rest for F_y = {force_y:g} N, M_z = '
                            f'{torque_z:g} N*m: Newton did not converge in {max_iter} steps '
                            '(a load beyond what the magnets can hold: try a smaller one)')
    x[_POSE] = pose
    x[10:14] = i0
    y_a, y_b = pm.sensor_positions(x)
    stop = rig.stops.lateral
    if max(abs(y_a), abs(y_b)) >= stop:
        raise NoEquilibrium(f'the zero-power rest for F_y = {force_y:g} N, M_z = '
                            f'{torque_z:g} N*m is at the stops (y_a = {y_a * 1e3:.3f} mm, '
                            f'y_b = {y_b * 1e3:.3f} mm, stops at ±{stop * 1e3:g} mm)')
    py, ppsi = to_platform(rig, y_a, y_b)
    return ZeroPowerRest(float(force_y), float(torque_z), pose.copy(), float(y_a),
                         float(y_b), float(py), float(ppsi), iterations)


def _linear_start(rig: Rig, force_y: float, torque_z: float) -> np.ndarray:
    """The linear zero-power pose (y, 0, 0, 0, ψ): Newton's first guess."""
    y, psi = to_platform(rig, *zero_power_offset(rig, force_y, torque_z))
    return np.array([float(y), 0.0, 0.0, 0.0, float(psi)])


@dataclass(frozen=True)
class Prediction:
    """The predicted zero-power rest under one load: sensor positions [m], platform y [m]
    and ψ [rad], from the ``model`` named ('nonlinear', or 'linear' where the nonlinear
    plant has no rest: ``note`` says why)."""

    y_a: float
    y_b: float
    y: float
    psi: float
    model: str
    note: str = ''


class RestPredictor:
    """Zero-power rests by load for one rig, nonlinear (:func:`zero_power_rest`) where the
    plant has one and linear otherwise, each load solved once; the ``keep`` newest loads
    are kept (a live view of hours of changing loads stays flat)."""

    def __init__(self, rig: Rig, keep: int = 1024) -> None:
        self.rig = rig
        self.keep = keep
        self._model = None
        self._cache: dict[tuple[float, float], Prediction] = {}

    def linear(self, force_y: float, torque_z: float) -> Prediction:
        """The linear model's rest (:func:`maglev_plant.linear.zero_power_offset`)."""
        a, b = zero_power_offset(self.rig, force_y, torque_z)
        y, psi = to_platform(self.rig, a, b)
        return Prediction(float(a), float(b), float(y), float(psi), 'linear')

    def __call__(self, force_y: float, torque_z: float) -> Prediction:
        key = (float(force_y), float(torque_z))
        if key not in self._cache:
            if len(self._cache) >= self.keep:          # the oldest out (insertion order)
                del self._cache[next(iter(self._cache))]
            if self._model is None:
                self._model = PlantModel(self.rig, compiled=False)
            try:
                r = zero_power_rest(self.rig, *key, model=self._model)
                self._cache[key] = Prediction(r.y_a, r.y_b, r.y, r.psi, 'nonlinear')
            except NoEquilibrium as exc:
                lin = self.linear(*key)
                self._cache[key] = Prediction(lin.y_a, lin.y_b, lin.y, lin.psi, 'linear',
                                              str(exc))
        return self._cache[key]
