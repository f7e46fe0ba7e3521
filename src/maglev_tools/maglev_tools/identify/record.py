"""An identification run's bag as averaged spectra (no ROS): the commands the plant got and
the load from the injector as inputs, the measured current differences and positions as
outputs, over the whole periods of the probe (:mod:`.spectra`). Nothing here needs
``/truth``: a hardware driver's bag identifies as a simulator's does."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from maglev_msgs_py import contract as c
from maglev_plant.rig import Rig
from maglev_tools.analysis.probe_record import probe_record
from maglev_tools.analysis.response import ResponseError
from maglev_tools.identify.spectra import IdentifyError, Spectra, averaged, periodic_bins

if TYPE_CHECKING:      # annotations only: the reader (rosbags) loads when a bag is read
    from maglev_tools.bag.read import BagData

SKIP = 2        # probe periods left out at its start: the loop's and the magnets' transient


@dataclass(frozen=True)
class Signals:
    """Per sample from stamp 0: ``inputs`` (N, 4) [dv_a, dv_b [V], F_y [N], M_z [N*m]],
    ``outputs`` (N, 4) [Δi_a, Δi_b [A], y_a, y_b [m]], ``ok`` (N,) the answer applied on
    time and both sensor points clear of the stops (within 90 % of their travel); the
    probe's start and period [samples]; the sample period [s]."""

    inputs: np.ndarray
    outputs: np.ndarray
    ok: np.ndarray
    start: int
    period: int
    sample_s: float
    probe_bins: np.ndarray


def _held(col, period_ns: int, n: int) -> np.ndarray:
    """A topic published on change or at a fraction of the rate (the load in realtime):
    each sample holds the newest value (as the plant does), zero before the first."""
    v = col.per_sample(period_ns, n)
    idx = np.where(np.isfinite(v).all(axis=1), np.arange(n), 0)
    np.maximum.accumulate(idx, out=idx)
    out = v[idx]
    out[~np.isfinite(out).all(axis=1)] = 0.0
    return out


def _applied_load(bag: BagData, rig: Rig, period_ns: int, n: int) -> np.ndarray:
    """The load the plant applied at each sample: on the hardware the board plays the
    scenario itself on its own clock (docs/architecture.md), so it is the scenario's
    limited profile per tick (the recorded /load is the injector's copy, published at a
    tenth of the rate in realtime: a staircase the board never applied); in the simulator
    the newest load received, held (what the plant does)."""
    text = bag.context.get('scenario')
    if bag.context.get('plant') == 'hardware' and text:
        import yaml

        from maglev_plant.scenario import ScenarioPlayer, scenario_from_dict
        sc = scenario_from_dict(yaml.safe_load(text), 'the bag\'s scenario', text)
        player = ScenarioPlayer(sc, rig, period_ns / 1e9)
        return player.loads(n)
    if c.LOAD.name in bag.columns:
        return _held(bag.columns[c.LOAD.name], period_ns, n)
    return np.zeros((n, 2))


def signals(bag: BagData, rig: Rig) -> Signals:
    """The identification signals of ``bag``, recorded with ``rig`` (:class:`Signals`)."""
    try:
        rec = probe_record(bag)
    except ResponseError as exc:
        raise IdentifyError(f'{exc} (identification needs the probe: the excitation\'s '
                            'period and timing come from it)') from None
    n, pns = len(rec.own), rec.period_ns
    if c.MEASUREMENT.name not in bag.columns:
        raise IdentifyError(f'{bag.path}: no measurement messages')
    m = bag.columns[c.MEASUREMENT.name].per_sample(pns, n)
    outputs = np.column_stack([m[:, 2] - m[:, 3], m[:, 4] - m[:, 5], m[:, 0], m[:, 1]])
    load = _applied_load(bag, rig, pns, n)
    ex = rec.excitation
    bins = np.unique(np.concatenate([np.asarray(b) for b in ex.bins_of.values()]))
    near = 0.9 * rig.stops.lateral          # at a stop the plant is not the model
    free = np.all(np.abs(np.nan_to_num(outputs[:, 2:])) < near, axis=1)
    return Signals(np.column_stack([rec.command, load]), outputs,
                   rec.applied & np.isfinite(outputs).all(axis=1) & free, ex.start,
                   ex.period, rec.sample_s, bins)


def spectra(s: Signals, skip: int = SKIP) -> Spectra:
    """The averaged spectra at the probe's and the load's bins. The load must repeat with
    the probe's period (the identification scenario does), or it is noise to the fit."""
    n, start = s.period, s.start
    load = s.inputs[start:, 2:]
    periods = len(load) // n
    if periods >= 2:
        one = load[:n]
        rest = load[n:periods * n].reshape(periods - 1, n, 2)
        scale = max(1.0, float(np.abs(one).max()))
        if np.abs(rest - one).max() > 1e-6 * scale:
            raise IdentifyError(f'the load does not repeat with the probe\'s period ({n} '
                                'samples) from its start: run the identification scenario '
                                '(`--scenario identify`, its sines are multiples of 0.5 Hz '
                                'from 1 s, as the default probe)')
    bins = np.union1d(s.probe_bins, periodic_bins(load[n:2 * n], n) if periods >= 2 else [])
    return averaged(s.inputs, s.outputs, s.ok, start, n, bins.astype(int), s.sample_s, skip)
