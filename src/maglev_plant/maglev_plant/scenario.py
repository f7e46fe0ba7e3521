"""Load-disturbance scenarios (no ROS): file format, validation, profiles and the limiter.

A scenario is a duration and a list of segments that add up. Each segment has a
``start`` [s], an optional ``end`` [s], ``force_y`` [N] and/or ``torque_z`` [N*m], the
``x`` [m] along the platform where the force acts (default 0: the centre of gravity), and
a ``shape``: ``step``, ``ramp`` (``rise`` [s]), ``sine`` (``frequency`` [Hz]), ``chirp``
(``f0``, ``f1`` [Hz], needs ``end``) or ``noise`` (seeded, band-limited: ``bandwidth``
[Hz], ``seed``; force/torque are then RMS values). The load is the equivalent wrench at
the centre of gravity: ``F_y`` and ``M_z = torque_z + x*force_y``.

On a track (issue 21; docs/model.md, "The moving platform"): ``track`` names a track file
(a path relative to the scenario, or a shipped name in ``maglev_plant/tracks``) and
``motion`` the drive's profile: ``x0`` [m] (default mid-track), ``v0`` or ``speed``
[m/s], and either ``phases``: ``[until [s], acceleration [m/s²]]`` in order, constant speed
after the last (a speed profile, the drive's servo follows it), or ``forces``: ``[until
[s], force [N]]`` (a force profile; the platform coasts after the last). x is free: a
profile that runs past an end meets the end stop. `maglev sim` and the simulator of
`maglev run` run them; the hardware path refuses them (the rig's drive is not driven by
this software).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from maglev_plant.rig import Rig

SHAPES = ('step', 'ramp', 'sine', 'chirp', 'noise')


class ScenarioError(ValueError):
    """A scenario file is malformed or asks for more than the rig allows."""


@dataclass(frozen=True)
class Segment:
    start: float
    end: float | None
    force_y: float
    torque_z: float
    x: float
    shape: str
    params: dict[str, float] = field(default_factory=dict)

    def unit(self, t: float) -> float:
        """Shape value at time t (dimensionless; 0 outside the segment)."""
        if t < self.start or (self.end is not None and t >= self.end):
            return 0.0
        tau = t - self.start
        p = self.params
        if self.shape == 'step':
            return 1.0
        if self.shape == 'ramp':
            return min(1.0, tau / p['rise']) if p['rise'] > 0 else 1.0
        if self.shape == 'sine':
            return math.sin(2 * math.pi * p['frequency'] * tau)
        if self.shape == 'chirp':
            span = self.end - self.start
            k = (p['f1'] - p['f0']) / span
            return math.sin(2 * math.pi * (p['f0'] * tau + 0.5 * k * tau * tau))
        freqs, phases, amp = p['_freqs'], p['_phases'], p['_amp']
        return float(amp * np.sum(np.sin(2 * math.pi * freqs * tau + phases)))

    def units(self, t: np.ndarray) -> np.ndarray:
        """:meth:`unit` at every time of ``t`` [s]: the same values (steps and ramps by
        array arithmetic, the periodic shapes sample by sample)."""
        if self.shape not in ('step', 'ramp'):
            return np.array([self.unit(float(v)) for v in t])
        active = t >= self.start
        if self.end is not None:
            active &= t < self.end
        if self.shape == 'step' or self.params['rise'] <= 0:
            return np.where(active, 1.0, 0.0)
        return np.where(active, np.minimum(1.0, (t - self.start) / self.params['rise']), 0.0)


@dataclass(frozen=True)
class Scenario:
    name: str
    duration: float
    segments: tuple[Segment, ...]
    text: str = ''
    track: Any = None        # maglev_plant.track.Track, on a track
    motion: Any = None       # maglev_plant.track.Motion, the drive's profile there

    def wrench(self, t: float) -> tuple[float, float]:
        """Requested (F_y [N], M_z [N*m]) at the centre of gravity at time t [s]."""
        fy = mz = 0.0
        for s in self.segments:
            u = s.unit(t)
            fy += s.force_y * u
            mz += (s.torque_z + s.x * s.force_y) * u
        return fy, mz

    def wrenches(self, t: np.ndarray) -> np.ndarray:
        """:meth:`wrench` at every time of ``t`` [s], (n, 2): the same values."""
        fy, mz = np.zeros(len(t)), np.zeros(len(t))
        for s in self.segments:
            u = s.units(t)
            fy = fy + s.force_y * u
            mz = mz + (s.torque_z + s.x * s.force_y) * u
        return np.column_stack([fy, mz])

    def peak(self, period: float = 1e-3) -> tuple[float, float]:
        """Largest |F_y| and |M_z| requested over the duration (sampled at ``period``)."""
        ts = np.arange(0.0, self.duration, period)
        w = np.array([self.wrench(t) for t in ts]) if len(ts) else np.zeros((1, 2))
        return float(np.max(np.abs(w[:, 0]))), float(np.max(np.abs(w[:, 1])))


def _num(where: str, seg: dict, key: str, default: float | None = None,
         positive: bool = False) -> float:
    raw = seg.get(key, default)
    if raw is None:
        raise ScenarioError(f'{where}: {key} is required')
    try:
        v = float(raw)
    except (TypeError, ValueError):
        raise ScenarioError(f'{where}: {key} = {raw!r} is not a number') from None
    if isinstance(raw, bool) or not math.isfinite(v) or (positive and v <= 0):
        raise ScenarioError(f'{where}: {key} = {raw!r} must be a finite'
                            f'{" positive" if positive else ""} number')
    return v


_ALLOWED = {'start', 'end', 'force_y', 'torque_z', 'x', 'shape', 'rise', 'frequency', 'f0',
            'f1', 'bandwidth', 'seed'}


def scenario_from_dict(data: Any, source: str = '<dict>', text: str = '') -> Scenario:
    """Validate a parsed scenario mapping."""
    if not isinstance(data, dict):
        raise ScenarioError(f'{source}: a scenario is a mapping with duration and segments')
    duration = _num(source, data, 'duration', positive=True)
    raw_segs = data.get('segments', [])
    if not isinstance(raw_segs, list):
        raise ScenarioError(f'{source}: segments must be a list')
    segs = []
    for i, seg in enumerate(raw_segs):
        where = f'{source}: segments[{i}]'
        if not isinstance(seg, dict):
            raise ScenarioError(f'{where}: each segment is a mapping')
        extra = set(seg) - _ALLOWED
        if extra:
            raise ScenarioError(f'{where}: unknown field(s) {sorted(extra)}; allowed: '
                                f'{", ".join(sorted(_ALLOWED))}')
        shape = seg.get('shape', 'step')
        if shape not in SHAPES:
            raise ScenarioError(f'{where}: shape = {shape!r}; allowed: {", ".join(SHAPES)}')
        if 'force_y' not in seg and 'torque_z' not in seg:
            raise ScenarioError(f'{where}: give force_y [N] and/or torque_z [N*m]')
        start = _num(where, seg, 'start', 0.0)
        end = _num(where, seg, 'end') if seg.get('end') is not None else None
        if start < 0 or (end is not None and end <= start):
            raise ScenarioError(f'{where}: need 0 <= start < end, got start={start}, end={end}')
        if start >= duration:
            raise ScenarioError(f'{where}: start = {start:g} s is not before the scenario\'s '
                                f'end (duration = {duration:g} s), so it would never be '
                                f'applied; move it or lengthen the duration')
        params: dict[str, Any] = {}
        if shape == 'ramp':
            params['rise'] = _num(where, seg, 'rise', positive=True)
        elif shape == 'sine':
            params['frequency'] = _num(where, seg, 'frequency', positive=True)
        elif shape == 'chirp':
            if end is None:
                raise ScenarioError(f'{where}: a chirp needs an end time')
            params['f0'] = _num(where, seg, 'f0', positive=True)
            params['f1'] = _num(where, seg, 'f1', positive=True)
        elif shape == 'noise':
            bw = _num(where, seg, 'bandwidth', positive=True)
            rng = np.random.default_rng(int(_num(where, seg, 'seed', 0)))
            n = 32
            params['_freqs'] = rng.uniform(0.0, bw, n)
            params['_phases'] = rng.uniform(0.0, 2 * math.pi, n)
            params['_amp'] = math.sqrt(2.0 / n)  # unit RMS
        segs.append(Segment(start, end, _num(where, seg, 'force_y', 0.0),
                            _num(where, seg, 'torque_z', 0.0), _num(where, seg, 'x', 0.0),
                            shape, params))
    track, motion = _track_and_motion(data, source)
    return Scenario(str(data.get('name', Path(source).stem)), duration, tuple(segs), text,
                    track, motion)


def _track_and_motion(data: dict, source: str):
    """The scenario's track and the drive's motion on it (both None: at rest, no track)."""
    if data.get('track') is None:
        if data.get('motion') is not None:
            raise ScenarioError(f'{source}: motion needs a track: name a track file '
                                f'(track: FILE) for the platform to move along')
        return None, None
    from maglev_plant.paths import shipped_yaml
    from maglev_plant.track import ForceProfile, Motion, TrackError, load_track
    name = str(data['track'])
    here = Path(source).parent / name
    try:
        track = load_track(here if here.suffix in ('.yaml', '.yml') and here.exists() else
                           shipped_yaml(name, 'maglev_plant', 'tracks', 'track',
                                        ScenarioError))
        m = data.get('motion') or {}
        if (not isinstance(m, dict) or set(m) - {'x0', 'v0', 'speed', 'phases', 'forces'}
                or ('phases' in m and 'forces' in m)):
            raise ScenarioError(f'{source}: motion is a mapping of x0 [m], v0 or speed '
                                f'[m/s] and either phases ([until s, acceleration m/s²], '
                                f'...: a speed profile) or forces ([until s, force N], ...)')
        key = 'forces' if 'forces' in m else 'phases'
        phases = tuple((float(u), float(a)) for u, a in (m.get(key) or ()))
        if any(b[0] <= a[0] for a, b in zip(phases, phases[1:])):
            raise ScenarioError(f'{source}: motion.{key}: the until times must increase')
        motion = (ForceProfile if key == 'forces' else Motion)(
            float(m.get('x0', track.length / 2)), float(m.get('v0', m.get('speed', 0.0))),
            phases)
        motion.check(track)          # the force limit needs the rig's mass: check_limits
    except TrackError as exc:
        raise ScenarioError(f'{source}: {exc}') from None
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ScenarioError):
            raise
        raise ScenarioError(f'{source}: motion: {exc}') from None
    return track, motion


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """A shipped scenario name (``step100``) or a path to a YAML file."""
    from maglev_plant.paths import shipped_yaml
    return shipped_yaml(name_or_path, 'maglev_plant', 'scenarios', 'scenario', ScenarioError)


def load_scenario(name_or_path: str | Path, rig: Rig | None = None) -> Scenario:
    """Load, validate and (with ``rig``) check a scenario against the rig's load limits."""
    from maglev_plant.files import read_yaml
    path = resolve_scenario_path(name_or_path)
    data, text = read_yaml(path, ScenarioError, 'scenario')
    sc = scenario_from_dict(data, str(path), text)
    if rig is not None:
        check_limits(sc, rig, str(path))
    return sc


def check_limits(sc: Scenario, rig: Rig, source: str = 'scenario') -> None:
    """Refuse a scenario that asks for more than the rig's maximum load."""
    fmax, mmax = sc.peak(rig.period)
    lim = rig.limits
    if sc.track is not None:
        from maglev_plant.track import TrackError
        try:
            sc.motion.check(sc.track, rig.platform.mass)
        except TrackError as exc:
            raise ScenarioError(f'{source}: {exc}') from None
    if fmax > lim.max_force * (1 + 1e-9):
        raise ScenarioError(f'{source}: peak lateral force {fmax:g} N exceeds the rig limit '
                            f'limits.max_force = {lim.max_force:g} N')
    if mmax > lim.max_torque * (1 + 1e-9):
        raise ScenarioError(f'{source}: peak yaw moment {mmax:g} N*m exceeds the rig limit '
                            f'limits.max_torque = {lim.max_torque:g} N*m')


def _limit(requested, value, top, step, out) -> int:
    """The limiter's ticks over the rows of ``requested``: each value moves towards the
    request (NaN as 0, clipped to ±top) by at most ``step``; ``value`` (2,) is updated, the
    loads go to ``out``; returns the ticks where a value differs from its request. Plain
    Python for a tick; compiled, the same operations, for a whole run (:func:`_kernel`)."""
    clamped = 0
    for k in range(requested.shape[0]):
        hit = False
        for j in range(2):
            r = requested[k, j]
            q = 0.0 if math.isnan(r) else r          # NaN -> 0, +-Inf -> the limit
            q = min(max(q, -top[j]), top[j])
            v = value[j]
            v = v + min(max(q - v, -step[j]), step[j])
            hit |= not (abs(v - r) <= 1e-12)
            value[j] = v
            out[k, j] = v
        clamped += int(hit)
    return clamped


_COMPILED: list = []       # the compiled _limit, once a long run asked for it


def _kernel(n: int):
    """:func:`_limit` for ``n`` ticks: compiled for a long run (numba is imported only then,
    so a process that plays tick by tick, the injector, never imports it)."""
    if n < 256:
        return _limit
    if not _COMPILED:
        try:
            from numba import njit
            _COMPILED.append(njit(cache=True)(_limit))
        except ImportError:                      # pragma: no cover - numba is required
            _COMPILED.append(_limit)
    return _COMPILED[0]


class LoadLimiter:
    """Enforces the rig's maximum load and rate of change, whatever is requested."""

    def __init__(self, rig: Rig, period: float) -> None:
        lim = rig.limits
        self.max = (float(lim.max_force), float(lim.max_torque))
        self.step = (lim.max_force_rate * period, lim.max_torque_rate * period)
        self.value = np.zeros(2)
        self.clamped = 0
        self._max, self._step = np.array(self.max), np.array(self.step)

    def __call__(self, requested) -> np.ndarray:
        """The limited load after one tick that asked for ``requested`` (F_y, M_z)."""
        return self.run(np.asarray(requested, dtype=float).reshape(1, 2))[0]

    def run(self, requested: np.ndarray) -> np.ndarray:
        """The limited loads (n, 2) of ``n`` ticks in order, each asking for one row of
        ``requested`` (n, 2)."""
        out = np.empty((len(requested), 2))
        value = self.value.copy()
        self.clamped += int(_kernel(len(requested))(
            np.ascontiguousarray(requested, dtype=float), value, self._max, self._step, out))
        self.value = value
        return out


class ScenarioPlayer:
    """Limited load per loop tick: ``player.load(k)`` for tick k (time k*period).

    It can be changed while it plays (the injector's live parameters): :meth:`replace`
    starts another scenario at the next tick, :meth:`pause` makes the scenario's time
    stand still (the load stays where it is) until :meth:`resume`. The rig's rate limits
    apply across every change: a replaced scenario is reached at the limited rate."""

    def __init__(self, sc: Scenario, rig: Rig, period: float | None = None) -> None:
        self.sc = sc
        self.period = rig.period if period is None else period
        self.limiter = LoadLimiter(rig, self.period)
        self._next = 0
        self._origin = 0                 # the tick at the scenario's time 0
        self._paused_since: int | None = None
        self._paused_ticks = 0           # ticks the current scenario stood still

    @property
    def paused(self) -> bool:
        return self._paused_since is not None

    def scenario_time(self, k: int) -> float:
        """The scenario's own time [s] at tick k (k >= the next tick to be played)."""
        n = k if self._paused_since is None else self._paused_since
        return (n - self._origin - self._paused_ticks) * self.period

    def replace(self, sc: Scenario) -> None:
        """Play ``sc`` from its start at the next tick (not paused)."""
        self.sc, self._origin = sc, self._next
        self._paused_since, self._paused_ticks = None, 0

    def pause(self) -> None:
        """From the next tick on, the scenario's time stands still."""
        if self._paused_since is None:
            self._paused_since = self._next

    def resume(self) -> None:
        if self._paused_since is not None:
            self._paused_ticks += self._next - self._paused_since
            self._paused_since = None

    def loads(self, n: int) -> np.ndarray:
        """The loads of ticks 0 .. n-1 (n, 2) of a player that has played nothing yet: the
        values :meth:`load` gives tick by tick, computed at once."""
        if self._next != 0 or self._origin != 0 or self.paused:
            raise ValueError('ScenarioPlayer.loads: the player has already played; use '
                             'load(k) tick by tick')
        out = self.limiter.run(self.sc.wrenches(np.arange(n) * self.period))
        self._next = n
        return out

    def load(self, k: int) -> np.ndarray:
        """Load for tick k; ticks must be asked in order (the limiter is stateful)."""
        if k < self._next - 1:
            raise ValueError(f'tick {k} asked after {self._next - 1}')
        if k == self._next - 1:
            return self.limiter.value.copy()
        out = self.limiter.value
        while self._next <= k:
            out = self.limiter(self.sc.wrench(self.scenario_time(self._next)))
            self._next += 1
        return out.copy()
