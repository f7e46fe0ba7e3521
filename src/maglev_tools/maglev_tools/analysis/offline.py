"""Closed-loop offline simulation in one process (no ROS): nonlinear plant, sensors,
observer, zero-power law and a scenario, with the same cores and timing as the node graph
in lockstep (command from sample k applied from k+1).

Two drivers of the same per-sample kernels (:mod:`maglev_plant.kernel`,
:mod:`maglev_controller.kernel`): a compiled loop over the whole run (no sensor faults,
analytic magnet law) and the Python loop below, which also injects sensor faults and runs
tabulated magnet maps. Both give the same result (tests/test_offline.py); the compiled
one is about twice as fast (docs/benchmarks.md)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from maglev_controller import kernel as ck
from maglev_controller.gains import Gains
from maglev_controller.law import ZeroPowerLaw
from maglev_controller.observer import StateObserver
from maglev_controller.probe import Probe
from maglev_controller.sensor_check import SensorLimits
from maglev_msgs_py.types import Measurement
from maglev_plant import kernel as pk
from maglev_plant.model import PlantModel, Sensors
from maglev_plant.rig import Rig
from maglev_plant.scenario import Scenario, ScenarioPlayer
from maglev_plant.sensor_faults import SensorFaults
from maglev_plant.track import Drive, EndStopHits, ForceProfile, Motion, Track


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
    # with command drops only (the plant side's hold, see simulate):
    on_horizon: np.ndarray | None = None   # (N,) bool: tick k ran on a horizon point
    touching: np.ndarray | None = None     # (N,) bool: on a stop after tick k
    tripped_at: int | None = None          # tick of the watchdog trip (None: no trip)
    # with a probe only: the probe added to u[k] at the plant input (applied with it)
    probe: np.ndarray | None = None        # (N, 2) V
    # on a track only: the centre of gravity along it at t_k, x [m], speed [m/s],
    # acceleration [m/s²] (the drive's and the end stops' force over the mass)
    motion: np.ndarray | None = None       # (N, 3)
    end_stop_hits: int = 0                 # times the platform ran into an end stop
    # the electromagnets' rail at the sensors, r_a, r_b [m] and their rates [m/s]
    rail: np.ndarray | None = None         # (N, 4)


def simulate(rig: Rig, gains: Gains, scenario: Scenario, seed: int = 0,
             duration: float | None = None, progress: bool = False,
             sensor_faults: tuple[str, ...] = (), limits: SensorLimits | None = None,
             compiled: bool = True, command_drops: tuple[tuple[float, float], ...] = (),
             horizon: int = 0, watchdog_periods: int = 100,
             probe: Probe | None = None, calibration: Rig | None = None,
             track: Track | None = None, motion: Motion | ForceProfile | None = None,
             horizon_feedback: bool = False) -> SimResult:
    """Run the closed loop for ``duration`` [s] (default: the scenario's), optionally with
    sensor faults (:mod:`maglev_plant.sensor_faults`). A missing sample gets no command:
    the previous one is held, as the plant does in the graph. ``compiled=False`` forces
    the Python loop (the compiled one has no progress bar: it is done in seconds).

    ``command_drops``: ``(start, duration)`` windows [s] in which the controller's answers
    (and its command horizons) never reach the plant, as in a stall of the computer side;
    the plant side then runs as in the graph: the plant's :class:`CommandHold` with its
    watchdog (``watchdog_periods``) and the controller's horizon of ``horizon`` samples
    (0: plain hold), :mod:`maglev_controller.horizon`. ``horizon_feedback``: the plant side
    also corrects the horizon's commands by the deviation of its measurements from the
    prediction's (:mod:`maglev_plant.horizon_feedback`; on by default in the graph, off here
    so that a sweep names it as a choice).

    ``probe``: multisines added to the commands at the plant input, unknown to the
    controller (:mod:`maglev_controller.probe`); ``SimResult.probe`` holds it, ``u`` stays
    the controller's own command (the Python loop: ~50x real time).

    ``calibration``: the rig whose sensor gains convert the counts (default ``rig``'s: a
    calibrated sensor; :class:`maglev_plant.model.Sensors`).

    ``track``, ``motion``: the platform runs along ``track``, x free, driven as the profile
    ``motion`` says (default: the scenario's; :mod:`maglev_plant.track`; the Python loop);
    the sensors measure against the electromagnets' rail; ``SimResult.motion`` holds x,
    speed and acceleration per sample, ``end_stop_hits`` the end stops met."""
    T = gains.period
    n = int(round((scenario.duration if duration is None else duration) / T))
    track = track if track is not None else scenario.track
    motion = motion if motion is not None else scenario.motion
    plant = PlantModel(rig, track=track)
    sensors = Sensors(rig, plant, seed, calibration)
    drive = None if track is None else Drive(track, rig.platform.mass, motion or Motion())
    faults = SensorFaults.from_specs(sensor_faults, sensors, seed)
    obs = StateObserver(gains, limits or SensorLimits.for_rig(rig))
    law = ZeroPowerLaw(gains)
    player = ScenarioPlayer(scenario, rig, T)
    x = plant.equilibrium()
    out = SimResult(np.arange(n) * T, np.zeros((n, 14)), np.zeros((n, 6)), np.zeros((n, 8)),
                    np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n, bool),
                    np.zeros((n, 2), bool), np.zeros(n, bool))
    if command_drops:
        if track is not None:
            raise ValueError('simulate: a track and command_drops cannot be combined yet '
                             '(the plant-side loop has no drive); run them one at a time')
        if sensor_faults:
            raise ValueError('simulate: sensor faults and command_drops cannot be combined '
                             '(the plant-side loop injects no sensor faults); run them one '
                             'at a time')
        if probe is not None:
            raise ValueError('simulate: a probe and command_drops cannot be combined; run '
                             'them one at a time')
        return _simulate_plant_side(plant, sensors, obs, law, player, x, out, T, rig, gains,
                                    command_drops, horizon, watchdog_periods,
                                    horizon_feedback)
    if probe is not None:
        out.probe = probe.series(n)
    if track is not None:
        out.motion, out.rail = np.zeros((n, 3)), np.zeros((n, 4))
        along, hits = drive.start(), EndStopHits(track)
    if compiled and not faults.faults and plant.kernel_params is not None and probe is None:
        loads = player.loads(n)
        noise = sensors.rng.standard_normal((n, 6))   # the same stream as per-sample draws
        c, mon = plant.constants, obs.monitor
        _loop(x, _PlantArgs(T, plant.rig.simulation.substeps, *plant.kernel_params),
              _SensorArgs(c['a2'], c['hem'], sensors.gains, sensors.noise,
                          float(sensors.lsb), float(sensors.cmax), sensors.calibration),
              _ObserverArgs(obs.s, *obs.matrices, mon.mi, mon.mf, mon.win, mon.lim),
              _LawArgs(law.ls, law.gain_matrix, law.limit, float(law.alarm_samples)),
              noise, loads, _Series(out.truth, out.meas, out.z_hat, out.u, out.load,
                                    out.saturated, out.valid, out.fault))
        return out
    applied = np.zeros(2)       # command applied during [t_k, t_k+1)
    it = range(n)
    if progress:
        from tqdm import tqdm
        it = tqdm(it, unit='step', desc='offline sim', leave=False)
    for k in it:
        w = player.load(k)
        rail = None
        if drive is not None:
            out.motion[k] = (*along, drive.acceleration(k * T, *along))
            out.rail[k] = plant.sensor_rail(*along)
            rail = out.rail[k, :2]
        counts = faults.apply(k * T, sensors.counts(x, rail))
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
        if drive is None:
            x = plant.step(x, T, applied[0], applied[1], w[0], w[1])
        else:
            x, along = plant.step_along(x, along, drive, k * T, T, applied[0], applied[1],
                                        w[0], w[1])
            hits.at(along[0])
        applied = u
        if out.probe is not None:       # what was added (within the limit; none: no answer)
            if counts is not None:
                applied = law.add_probe(out.probe[k])
            out.probe[k] = applied - u
    if drive is not None:
        out.end_stop_hits = hits.count
    return out


def _simulate_plant_side(plant, sensors, obs, law, player, x, out, T, rig, gains, drops,
                         horizon, watchdog_periods, feedback=False):
    """The loop with the plant side's pacing rules (:class:`~maglev_plant.pacing.PlantPacer`,
    as the plant node: command drops, hold, horizon, watchdog), in lockstep order: each
    sample's answer (unless dropped) reaches the plant before its tick, which applies the
    answer to the sample before (see simulate)."""
    from maglev_controller.horizon import CommandPredictor
    from maglev_plant.horizon_feedback import HorizonFeedback, plant_side_gain
    from maglev_plant.pacing import PlantPacer
    from maglev_plant.watchdog import CommandHold
    period_ns = int(round(T * 1e9))
    n = len(out.t)
    gone = [(int(round(a / T)), int(round((a + d) / T))) for a, d in drops]
    correct = HorizonFeedback(plant_side_gain(law.gain_matrix), T, law.limit) if feedback \
        else None
    pacer = PlantPacer(period_ns, 'lockstep', CommandHold(period_ns, watchdog_periods, correct),
                       n, drops=gone)
    pred = CommandPredictor(rig, gains, horizon)
    out.on_horizon = np.zeros(n, bool)
    out.touching = np.zeros(n, bool)
    for k in range(n):
        w = player.load(k)
        m = sensors.to_si(sensors.counts(x))
        z, _ = obs.update(Measurement(0, m).vector())
        if obs.monitor.fault:
            law.enter_safe_state()
        d = law.d
        u = law.update(z)
        pred.observe(z)
        pacer.command(k * period_ns, u)                     # dropped ones are not offered
        meas = np.empty((len(pred.offsets), 4))
        dvs = pred.predict(z, d, law, meas)
        pacer.horizon(k * period_ns, pred.offsets, dvs, meas if feedback else None)
        assert pacer.may_advance(k)                         # every answer came (or dropped)
        before = pacer.hold.on_horizon
        dv = pacer.applied(k, Measurement(0, m).vector())   # tick k applies the answer to k-1
        out.on_horizon[k] = pacer.hold.on_horizon > before
        out.valid[k] = obs.valid
        out.truth[k], out.meas[k], out.z_hat[k], out.u[k], out.load[k] = x, m, z, u, w
        out.saturated[k] = law.saturated
        out.fault[k] = obs.monitor.fault
        x = plant.step(x, T, dv[0], dv[1], w[0], w[1])
        out.touching[k] = plant.touching(x)
        pacer.after_paced_tick(k + 1, 0)
    out.tripped_at = pacer.hold.tripped_at
    return out


class _PlantArgs(NamedTuple):
    """What the compiled plant step takes (:func:`maglev_plant.kernel.step`)."""

    T: float                 # s, the loop period
    nsub: int                # integration substeps per period
    p: np.ndarray            # packed parameters (maglev_plant.kernel.pack)
    mh: np.ndarray           # 3x3 inverse mass matrix
    pts: np.ndarray          # quadrature points


class _SensorArgs(NamedTuple):
    """What :func:`maglev_plant.kernel.sensor_counts` takes besides the state."""

    a2: float                # m, the model constants 'a2' and 'hem' (sensor geometry)
    hem: float               # m
    gain: np.ndarray         # (6,) V per SI unit (m, A)
    noise_sd: np.ndarray     # (6,) noise standard deviation, SI
    lsb: float               # V per count
    cmax: float              # the ADC's largest count
    calibration: np.ndarray  # (6,) V per SI unit the counts are converted with


class _ObserverArgs(NamedTuple):
    """The observer's state, matrices and monitor (:mod:`maglev_controller.kernel`)."""

    s: np.ndarray
    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    C: np.ndarray
    L: np.ndarray
    mi: np.ndarray           # monitor integers (MON_*)
    mf: np.ndarray           # monitor floats
    win: np.ndarray          # monitor window
    lim: np.ndarray          # sensor limits (LIM_*)


class _LawArgs(NamedTuple):
    """The zero-power law's state and gains (:func:`maglev_controller.kernel.law_update`)."""

    ls: np.ndarray           # law state (LAW_*)
    K: np.ndarray            # (2, 10) gain matrix
    limit: float             # V
    alarm: float             # samples of saturation before the alarm


class _Series(NamedTuple):
    """The output rows the loop fills (the arrays of :class:`SimResult`)."""

    truth: np.ndarray
    meas: np.ndarray
    z_hat: np.ndarray
    u: np.ndarray
    load: np.ndarray
    saturated: np.ndarray
    valid: np.ndarray
    fault: np.ndarray


@pk.njit(cache=True)
def _loop(x, plant, sens, obs, law, noise, loads, out):  # pragma: no cover
    """The Python loop of :func:`simulate` without faults, compiled: same kernels, same
    order (command of sample k applied from k+1). ``plant``, ``sens``, ``obs``, ``law``
    and ``out`` are the named tuples above; ``noise`` (N, 6) the sensor draws, ``loads``
    (N, 2) the scenario."""
    counts = np.empty(6)
    m = np.empty(6)
    work = np.empty((5, 14))
    x = x.copy()
    v = np.empty(4)
    z = np.empty(8)
    innov = np.empty(2)
    ok = np.ones(2, dtype=np.bool_)
    u = np.empty(2)
    applied0, applied1 = 0.0, 0.0
    for k in range(loads.shape[0]):
        pk.sensor_counts(x, sens.a2, sens.hem, sens.gain, sens.noise_sd, noise[k], sens.lsb,
                         sens.cmax, counts)
        for j in range(6):
            m[j] = counts[j] * sens.lsb / sens.calibration[j]
        v[0], v[1], v[2], v[3] = m[2] - m[3], m[4] - m[5], m[0], m[1]
        ck.observer_update(obs.s, obs.Phi, obs.G0, obs.G1, obs.C, obs.L, plant.T, v, obs.mi,
                           obs.mf, obs.win, obs.lim, z, innov, ok)
        if obs.mi[ck.MON_FAULT] != 0:
            law.ls[ck.LAW_SAFE] = 1.0
        ck.law_update(law.ls, law.K, law.limit, law.alarm, z, u)
        out.valid[k, 0], out.valid[k, 1] = ok[0], ok[1]
        out.truth[k] = x
        out.meas[k] = m
        out.z_hat[k] = z
        out.u[k] = u
        out.load[k] = loads[k]
        out.saturated[k] = law.ls[ck.LAW_SATURATED] != 0.0
        out.fault[k] = obs.mi[ck.MON_FAULT] != 0
        pk.step_into(x, plant.T, plant.nsub, applied0, applied1, loads[k, 0], loads[k, 1],
                     plant.p, plant.mh, plant.pts, work)
        applied0, applied1 = u[0], u[1]
