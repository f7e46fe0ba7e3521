"""Closed-loop offline simulation in one process (no ROS): nonlinear plant, sensors,
observer, zero-power law and a scenario, with the same cores and timing as the node graph
in lockstep (command from sample k applied from k+1)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from maglev_controller.gains import Gains
from maglev_controller.law import ZeroPowerLaw
from maglev_controller.observer import StateObserver
from maglev_controller.sensor_check import SensorLimits
from maglev_msgs_py.types import Measurement
from maglev_plant.model import PlantModel, Sensors
from maglev_plant.rig import Rig
from maglev_plant.sensor_faults import SensorFaults

from maglev_plant.scenario import Scenario, ScenarioPlayer


@dataclass
class SimResult:
    """Time series sampled at the loop rate (row k = sample at t_k)."""

    t: np.ndarray          # (N,) s
    truth: np.ndarray      # (N, 14) plant state, see maglev_plant.model.STATE_NAMES
    meas: np.ndarray       # (N, 6) y_a, y_b [m], i1..i4 [A] as measured
    z_hat: np.ndarray      # (N, 8) observer output
    u: np.ndarray          # (N, 2) command computed at t_k [V]
    load: np.ndarray       # (N, 2) F_y [N], M_z [N*m] applied during [t_k, t_k+1)
    saturated: np.ndarray  # (N,) bool
    valid: np.ndarray      # (N, 2) bool: position reading used by the observer
    fault: np.ndarray      # (N,) bool: sensor fault declared (controller in safe state)


def simulate(rig: Rig, gains: Gains, scenario: Scenario, seed: int = 0,
             duration: float | None = None, progress: bool = False,
             sensor_faults: tuple[str, ...] = (), limits: SensorLimits | None = None
             ) -> SimResult:
    """Run the closed loop for ``duration`` [s] (default: the scenario's), optionally with
    sensor faults (:mod:`maglev_plant.sensor_faults`). A missing sample gets no command:
    the previous one is held, as the plant does in the graph."""
    T = gains.period
    n = int(round((scenario.duration if duration is None else duration) / T))
    plant = PlantModel(rig)
    sensors = Sensors(rig, plant, seed)
    faults = SensorFaults.from_specs(sensor_faults, sensors, seed)
    obs = StateObserver(gains, limits or SensorLimits.for_rig(rig))
    law = ZeroPowerLaw(gains)
    player = ScenarioPlayer(scenario, rig, T)
    x = plant.equilibrium()
    out = SimResult(np.arange(n) * T, np.zeros((n, 14)), np.zeros((n, 6)), np.zeros((n, 8)),
                    np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n, bool),
                    np.zeros((n, 2), bool), np.zeros(n, bool))
    applied = np.zeros(2)       # command applied during [t_k, t_k+1)
    it = range(n)
    if progress:
        from tqdm import tqdm
        it = tqdm(it, unit='step', desc='offline sim', leave=False)
    for k in it:
        w = player.load(k)
        counts = faults.apply(k * T, sensors.counts(x))
        if counts is None:           # never delivered: predicted through, no new command
            obs.coast(1)
            m, z = np.full(6, np.nan), np.full(8, np.nan)
            u = applied
        else:
            m = sensors.to_si(counts)
            z, _ = obs.update(Measurement(0, m).vector())
            if obs.monitor.fault:
                law.enter_safe_state()
            u = law.update(z)
            out.valid[k] = obs.valid
        out.truth[k], out.meas[k], out.z_hat[k], out.u[k], out.load[k] = x, m, z, u, w
        out.saturated[k] = law.saturated
        out.fault[k] = obs.monitor.fault
        x = plant.step(x, T, applied[0], applied[1], w[0], w[1])
        applied = u
    return out
