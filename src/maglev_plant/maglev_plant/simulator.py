"""Plant simulator core (no ROS): the nonlinear model, its sensors and the sample clock.

One tick ``k`` covers ``[t_k, t_k+1)``: ``measure()`` reads the sensors at ``t_k``,
``advance(dv, load)`` integrates the interval with the command and load held (ZOH).
"""
from __future__ import annotations

import numpy as np

from .entries import Entries
from .model import PlantModel, Sensors
from .rig import Rig
from .sensor_faults import SensorFaults
from .track import Drive, EndStopHits, Motion


class Simulator:
    def __init__(self, rig: Rig, seed: int = 0, rate: float | None = None,
                 sensor_faults: list[str] = (), calibration: Rig | None = None,
                 track=None, motion=None) -> None:
        """``track``, ``motion``: the platform runs along a track (maglev_plant.track,
        x free: PlantModel.step_along), driven as the profile ``motion`` says (a Motion or a
        ForceProfile; default: standing at x = 0)."""
        self.rig = rig
        self.model = PlantModel(rig, track=track)
        self.sensors = Sensors(rig, self.model, seed, calibration)
        self.period = 1.0 / (rate or rig.loop.rate)
        self.period_ns = int(round(self.period * 1e9))
        self.faults = SensorFaults.from_specs(sensor_faults, self.sensors, seed)
        self.x = self.model.equilibrium()
        self.model.step(self.x, self.period, 0.0, 0.0)   # compile the kernel now, not mid-run
        self.k = 0
        self.touch = Entries()             # touchdowns on the stops
        self.track_drive = None if track is None else Drive(track, rig.platform.mass,
                                                        motion or Motion())
        self.along = None if track is None else self.track_drive.start()   # X [m], V [m/s]
        if track is not None:                      # compile the track's step now, too
            self.model.step_along(self.x, self.along, self.track_drive, 0.0, self.period,
                                  0.0, 0.0)
        self.stop_hits = None if track is None else EndStopHits(track)
        self._rail = self._sensor_rail()

    @property
    def stamp_ns(self) -> int:
        """Time of the current sample [ns since the start of the run]."""
        return self.k * self.period_ns

    @property
    def touchdowns(self) -> int:
        """How many times the platform touched down on the stops."""
        return self.touch.count

    @property
    def touching(self) -> bool:
        """The platform is on the stops now."""
        return self.touch.inside

    @property
    def end_stop_hits(self) -> int:
        """How many times the platform ran into an end stop (0 without a track)."""
        return 0 if self.stop_hits is None else self.stop_hits.count

    def rail(self) -> tuple[float, float, float, float]:
        """The electromagnets' rail at the sensors at ``t_k``: offsets [m] and rates [m/s]
        at axes a and b (zeros without a track; PlantModel.sensor_rail)."""
        return self._rail

    def _sensor_rail(self) -> tuple[float, float, float, float]:
        """The rail at the sensors for the current X, V (once per tick, when x moves)."""
        return (0.0,) * 4 if self.along is None else self.model.sensor_rail(*self.along)

    def truth(self) -> np.ndarray:
        """The true state at ``t_k`` as contract.TRUTH_CHANNELS: the plant's 14, x and
        speed along the track, the sensors' rail."""
        return np.concatenate([self.x, self.along or (0.0, 0.0), self.rail()])

    def measure(self) -> tuple[np.ndarray, np.ndarray] | tuple[None, None]:
        """Raw counts and calibrated SI values (y_a, y_b, i1..i4) at ``t_k``, with the
        sensor faults applied (on a track against the electromagnets' rail); ``(None,
        None)`` for a missing sample."""
        rail = None if self.along is None else self.rail()[:2]
        counts = self.faults.apply(self.k * self.period, self.sensors.counts(self.x, rail))
        if counts is None:
            return None, None
        return counts, self.sensors.to_si(counts)

    def advance(self, dv, load) -> None:
        """Integrate ``[t_k, t_k+1)`` with differential voltages ``dv`` [V] and the load
        ``(F_y, M_z)`` held; then k += 1."""
        args = (float(dv[0]), float(dv[1]), float(load[0]), float(load[1]))
        if self.along is None:
            self.x = self.model.step(self.x, self.period, *args)
        else:
            self.x, self.along = self.model.step_along(self.x, self.along, self.track_drive,
                                                       self.k * self.period, self.period,
                                                       *args)
            self.stop_hits.at(self.along[0])
            self._rail = self._sensor_rail()
        self.touch.update(self.model.touching(self.x))
        self.k += 1
