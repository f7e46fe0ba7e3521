"""Plant simulator core (no ROS): the nonlinear model, its sensors and the sample clock.

One tick ``k`` covers ``[t_k, t_k+1)``: ``measure()`` reads the sensors at ``t_k``,
``advance(dv, load)`` integrates the interval with the command and load held (ZOH).
"""
from __future__ import annotations

import numpy as np

from .model import PlantModel, Sensors
from .rig import Rig
from .sensor_faults import SensorFaults


class Simulator:
    def __init__(self, rig: Rig, seed: int = 0, rate: float | None = None,
                 sensor_faults: list[str] = (), calibration: Rig | None = None,
                 track=None, motion=None) -> None:
        """``track``, ``motion``: the platform runs along a track (maglev_plant.track;
        the model's Python path), the drive as ``motion`` says."""
        self.rig = rig
        self.model = PlantModel(rig, track=track)
        self.track, self.motion = track, (motion if track is not None else None)
        self.sensors = Sensors(rig, self.model, seed, calibration)
        self.period = 1.0 / (rate or rig.loop.rate)
        self.period_ns = int(round(self.period * 1e9))
        self.faults = SensorFaults.from_specs(sensor_faults, self.sensors, seed)
        self.x = self.model.equilibrium()
        self.model.step(self.x, self.period, 0.0, 0.0)   # compile the kernel now, not mid-run
        self.k = 0
        self.touchdowns = 0
        self.touching = False

    @property
    def stamp_ns(self) -> int:
        """Time of the current sample [ns since the start of the run]."""
        return self.k * self.period_ns

    def drive(self) -> tuple[float, float, float] | None:
        """The drive's (x [m], speed [m/s], acceleration [m/s²]) at ``t_k`` (None: no
        track)."""
        return None if self.motion is None else self.motion.at(self.k * self.period)

    def measure(self) -> tuple[np.ndarray, np.ndarray] | tuple[None, None]:
        """Raw counts and calibrated SI values (y_a, y_b, i1..i4) at ``t_k``, with the
        sensor faults applied (on a track against the electromagnets' rail); ``(None,
        None)`` for a missing sample."""
        rail = None
        if self.motion is not None:
            a2 = self.rig.platform.a2
            rail = tuple(self.track.em.offset(self.drive()[0] + np.array([a2, -a2])))
        counts = self.faults.apply(self.k * self.period, self.sensors.counts(self.x, rail))
        if counts is None:
            return None, None
        return counts, self.sensors.to_si(counts)

    def advance(self, dv, load) -> None:
        """Integrate ``[t_k, t_k+1)`` with differential voltages ``dv`` [V] and the load
        ``(F_y, M_z)`` held; then k += 1."""
        self.x = self.model.step(self.x, self.period, float(dv[0]), float(dv[1]),
                                 float(load[0]), float(load[1]), motion=self.drive())
        touching = self.model.touching(self.x)
        self.touchdowns += int(touching and not self.touching)
        self.touching = touching
        self.k += 1
