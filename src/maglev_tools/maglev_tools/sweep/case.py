"""One case of a sweep: the design (once, or for this rig), the linear check of the loop on
this plant and the offline closed loop (the same kernels as ``maglev sim``), judged.

The rig of a case is the true plant; the controller knows the nominal rig (the file): with
``controller: fixed`` its gains, its observer model, its sensor limits and the sensor
calibration are the nominal rig's, so a plant that is not what the file says shows.
"""
from __future__ import annotations

import functools
import math
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from .cases import Case
from .spec import SweepSpec

# the judged figures of a case, in column order, with their Arrow types
FIGURES: tuple[tuple[str, str], ...] = (
    ('passed', 'bool'), ('failed', 'string'), ('error', 'string'),
    ('stable', 'bool'), ('spectral_radius', 'float64'),
    ('gain_margin_lower', 'float64'), ('gain_margin_upper', 'float64'),
    ('phase_margin_deg', 'float64'), ('delay_margin_s', 'float64'),
    ('levitated', 'bool'), ('touchdowns', 'int64'), ('zero_power', 'bool'),
    ('zero_power_after_s', 'float64'), ('offset_ok', 'bool'), ('offset_error', 'float64'),
    ('peak_command_v', 'float64'), ('peak_current_a', 'float64'),
    ('peak_position_m', 'float64'), ('saturation_time_s', 'float64'),
    ('unsaturated', 'bool'),
)
RUNTIME = 'runtime_s'     # wall time of the case: the one column that is not reproducible


class CaseRunner:
    """Runs the cases of one spec. Built once, where the sweep starts: it loads the rig and
    the scenarios and (``controller: fixed``) designs the nominal loop for every pole set,
    so a bad file fails before any case runs and no worker designs again; an engine ships
    it to its workers (it pickles)."""

    def __init__(self, spec: SweepSpec) -> None:
        from maglev_controller.sensor_check import SensorLimits
        from maglev_plant.rig import load_rig
        from maglev_plant.scenario import load_scenario
        self.spec = spec
        self.rig = load_rig(spec.rig)
        self.limits = SensorLimits.for_rig(self.rig)
        self.scenarios = {name: load_scenario(name, self.rig)
                          for name in spec.choice('scenario')}
        if spec.gains is not None:
            from maglev_controller.gains import load_gains
            self.designs = {None: design_of_gains(self.rig, load_gains(spec.gains, self.rig))}
        elif spec.controller == 'fixed':
            self.designs = {poles: nominal_design(self.rig, poles)
                            for poles in spec.choice('poles')}
        else:
            self.designs = {}

    def run(self, case: Case) -> dict[str, Any]:
        """The case's row: its number, values, choices and judged figures."""
        t0 = time.perf_counter()
        row: dict[str, Any] = {'case': case.case, 'nominal': case.nominal, 'seed': case.seed,
                               **case.value_map(self.spec)}
        row.update({k: _label(v) for k, v in case.choice})
        try:
            row.update(self._judged(case))
        except ValueError as exc:          # a rig out of its schema, a design that fails
            row.update(_failed_row(f'{type(exc).__name__}: {exc}'))
        row[RUNTIME] = time.perf_counter() - t0
        return row

    def _judged(self, case: Case) -> dict[str, Any]:
        from maglev_plant.rig import perturbed
        choice = dict(case.choice)
        rig = perturbed(self.rig, case.value_map(self.spec), name=f'case-{case.case}')
        if self.spec.controller == 'fixed':
            d, gains = self.designs[choice.get('poles')]
            limits, calibration = self.limits, self.rig
        else:
            d, gains = _design(rig, choice.get('poles'))
            limits, calibration = None, None
        out = linear_check(d, rig, calibration)
        out.update(closed_loop_run(rig, gains, self.scenarios[choice['scenario']],
                                   self.spec.duration, case.seed,
                                   tuple(choice.get('sensor_faults') or ()), limits,
                                   calibration, choice.get('command_drops') or (),
                                   _horizon(choice.get('horizon')),
                                   bool(choice.get('horizon_feedback', True))))   # the graph's
        return judge(self.spec, out)


def _design(rig, poles: str | None):
    """The design (and its gains) for ``rig`` with the pole set file ``poles``."""
    from maglev_controller.design import design, load_poles
    from maglev_controller.gains import gains_of
    d = design(rig, load_poles(poles))
    return d, gains_of(d)


def nominal_design(rig, poles: str | None):
    """:func:`_design` through the gain cache (:mod:`maglev_controller.gaincache`): the same
    gains, in milliseconds when this rig and pole set were designed before (a design takes
    seconds). The design's matrices come from the gains and the rig's discrete model."""
    from maglev_controller.design import load_poles
    from maglev_controller.gaincache import write_designed_gains
    from maglev_controller.gains import load_gains
    pole_set = load_poles(poles)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'gains.yaml'
        write_designed_gains(rig, pole_set, path)
        return design_of_gains(rig, load_gains(path, rig), pole_set)


def design_of_gains(rig, gains, poles=None):
    """(design, gains) of a gains file made for ``rig``: its feedback and observer gains on
    the rig's discrete model (what :func:`linear_check` reads)."""
    from maglev_controller.design import Design, PoleSet, discretize
    from maglev_plant.linear import linear_model
    model = discretize(linear_model(rig), 1.0 / gains.rate_hz)
    return Design(rig=rig, poles=poles or PoleSet((), (), ()), model=model, K=gains.K,
                  L=gains.L), gains


def linear_check(d, rig, calibration=None) -> dict[str, Any]:
    """Stability and margins of design ``d`` on the linearised ``rig`` (its own model when
    ``d`` was designed for it); ``calibration``: the rig whose sensor gains convert."""
    from maglev_controller.design import discretize
    from maglev_controller.verify import closed_loop, loop_margins
    from maglev_plant.linear import linear_model
    plant = discretize(linear_model(rig), d.period) if rig is not d.rig else None
    scale = (1.0, 1.0)
    if calibration is not None:
        scale = (rig.sensors.position_gain / calibration.sensors.position_gain,
                 rig.sensors.current_gain / calibration.sensors.current_gain)
    radius = float(np.max(np.abs(np.linalg.eigvals(closed_loop(d, None, plant, scale)))))
    out = {'stable': radius < 1.0, 'spectral_radius': radius}
    per = ([loop_margins(d, ch, 1000, plant, scale, bisections=20) for ch in (0, 1)]
           if radius < 1.0 else [])
    if per and all(m['stable'] for m in per):
        out['gain_margin_lower'] = max(m['gain_margin_lower'] for m in per)
        out['gain_margin_upper'] = min(m['gain_margin_upper'] for m in per)
        out['phase_margin_deg'] = min(m.get('phase_margin_deg', math.nan) for m in per)
        out['delay_margin_s'] = min(m.get('delay_margin_s', math.nan) for m in per)
    return out


def _horizon(option: int | None) -> int:
    """The command horizon [samples]: the controller node's default unless chosen."""
    from maglev_controller.horizon import DEFAULT_SAMPLES
    return DEFAULT_SAMPLES if option is None else int(option)


def closed_loop_run(rig, gains, scenario, duration, seed, faults, limits, calibration,
                    drops=(), horizon=0, horizon_feedback=False) -> dict[str, Any]:
    """The offline closed loop (:func:`maglev_tools.analysis.offline.simulate`) and its
    verdict (:func:`maglev_tools.analysis.metrics.summarize`); ``drops``: windows [s] of
    lost commands, ridden through on a ``horizon`` of that many samples as in the graph
    (and, with ``horizon_feedback``, the plant side's correction of it, the graph's
    default: :mod:`maglev_plant.horizon_feedback`)."""
    from maglev_tools.analysis.metrics import summarize
    from maglev_tools.analysis.offline import simulate
    from maglev_tools.analysis.offline_cli import series_of
    res = simulate(rig, gains, scenario, seed=seed, duration=duration, sensor_faults=faults,
                   limits=limits, calibration=calibration, command_drops=tuple(drops),
                   horizon=horizon if drops else 0, horizon_feedback=horizon_feedback)
    if not (np.isfinite(res.truth).all() and np.isfinite(res.u).all()):
        return {'levitated': False, 'zero_power': False, 'offset_ok': False,
                'unsaturated': False, 'error': 'the simulation diverged'}
    m = summarize(series_of(res, rig), rig)
    v, axes = m['verdict'], m['axes'].values()
    loaded = [g['offset_error'] for g in m['segments'] if not g.get('offset_error_is_absolute_m')
              and g.get('offset_error') is not None]
    di = np.abs(np.column_stack([res.meas[:, 2] - res.meas[:, 3],
                                 res.meas[:, 4] - res.meas[:, 5]]))
    sat = max(a['saturation_time_s'] for a in axes)
    return {'levitated': bool(v['levitated']), 'touchdowns': int(m['touchdown_events']),
            'zero_power': bool(v['zero_power']), 'zero_power_after_s': v['zero_power_after_s'],
            'offset_ok': bool(v['offset_ok']),
            'offset_error': max(loaded) if loaded else None,
            'peak_command_v': max(a['peak_command_v'] for a in axes),
            'peak_current_a': float(np.nanmax(di)),
            'peak_position_m': max(a['peak_position_m'] for a in axes),
            'saturation_time_s': sat, 'unsaturated': sat == 0.0}


def judge(spec: SweepSpec, out: dict[str, Any]) -> dict[str, Any]:
    """``out`` with ``passed`` and ``failed`` (the criteria it missed, comma-separated)."""
    j = spec.judge
    missed = [c for c in j.require if not out.get(c)]
    if j.max_peak_command_v is not None and not (out.get('peak_command_v', math.inf)
                                                 <= j.max_peak_command_v):
        missed.append('peak_command')
    if j.min_delay_margin_s is not None and not (out.get('delay_margin_s', -math.inf)
                                                 >= j.min_delay_margin_s):
        missed.append('delay_margin')
    if out.get('error'):
        missed.append('error')
    return {**out, 'passed': not missed, 'failed': ','.join(missed)}


def _failed_row(error: str) -> dict[str, Any]:
    return {'passed': False, 'failed': 'error', 'error': error}


def _label(option: Any) -> str:
    """A choice option as one column value."""
    if option is None:
        return 'default'
    if isinstance(option, bool):
        return 'on' if option else 'off'
    if isinstance(option, tuple):
        return ';'.join(f'drop:{w[0]:g}:{w[1]:g}' if isinstance(w, tuple) else w
                        for w in option) or 'none'
    return str(option)


@functools.lru_cache(maxsize=4)
def _runner(spec: SweepSpec) -> CaseRunner:
    return CaseRunner(spec)


def run_case(spec: SweepSpec, case: Case) -> dict[str, Any]:
    """One case's row (the runner of ``spec`` kept for the next call)."""
    return _runner(spec).run(case)


def run_batch(runner: CaseRunner, batch: list[Case]) -> list[dict[str, Any]]:
    """Rows of several cases (one task of an engine: fewer round trips)."""
    return [runner.run(c) for c in batch]
