"""The track the platform runs along and the drive that moves it (no ROS; issue 21,
docs/model.md "The moving platform").

A track file gives the track's ``length`` [m], the drive's ``max_acceleration`` [m/s²] and,
along x, the lateral misalignment of the left and right permanent-magnet rails and of the
electromagnets' rail [m]: each a ``sine`` (amplitude, wavelength, phase), a measured
``table`` (x, r: linear between the points) or ``random`` (seeded, a stated spectrum: a
displacement PSD ∝ λ² between two wavelengths, i.e. ∝ Ω⁻², scaled to an RMS), or ``none``.
Every magnet line and sensor reads its rail at its own x.

x is free: the centre of gravity's position X and speed V along the track are integrated
with the plant (``PlantModel.step_along``) under the :class:`Drive`'s force at H and the
end stops' (spring-dampers beyond 0 and ``length``: they push, never pull). The drive
follows a profile: a :class:`Motion` (a speed profile: from ``x0`` at ``v0``, phases of
constant acceleration, each until a time; the drive's servo gives the acceleration the
profile asks and corrects any error, its force limited to m·``max_acceleration``) or a
:class:`ForceProfile` (phases of constant force [N]; the platform coasts after the last).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import yaml

from .entries import Entries


class TrackError(ValueError):
    """A track file or motion profile that cannot be used (names the field, value, fix)."""


class Rail(Protocol):
    def offset(self, x) -> np.ndarray:
        """Lateral misalignment [m] at track positions ``x`` [m]."""

    def slope(self, x) -> np.ndarray:
        """d(offset)/dx [m/m] at ``x``."""

    def wavenumber(self) -> float:
        """The shortest wave's Ω [rad/m] it holds (0: straight)."""


@dataclass(frozen=True)
class SineSum:
    """``Σ a·sin(Ω·x + φ)``: one sine (a ``sine`` rail) or many (``random``)."""

    amplitudes: tuple[float, ...]    # m
    wavenumbers: tuple[float, ...]   # rad/m (Ω = 2π/λ)
    phases: tuple[float, ...]        # rad

    def __post_init__(self) -> None:
        for name, values in (('_a', self.amplitudes), ('_w', self.wavenumbers),
                             ('_p', self.phases)):
            object.__setattr__(self, name, np.asarray(values, float))

    def offset(self, x) -> np.ndarray:
        x = np.asarray(x, float)
        if not len(self._a):
            return np.zeros_like(x)
        return (np.sin(np.multiply.outer(x, self._w) + self._p) * self._a).sum(-1)  # no BLAS

    def slope(self, x) -> np.ndarray:
        x = np.asarray(x, float)
        if not len(self._a):
            return np.zeros_like(x)
        return (np.cos(np.multiply.outer(x, self._w) + self._p) * (self._a * self._w)).sum(-1)

    def wavenumber(self) -> float:
        """The largest Ω [rad/m] (0: straight)."""
        return max((abs(w) for a, w in zip(self.amplitudes, self.wavenumbers) if a),
                   default=0.0)


@dataclass(frozen=True)
class TableRail:
    """A measured misalignment: linear between the points, constant beyond them."""

    x: tuple[float, ...]
    r: tuple[float, ...]

    def offset(self, x) -> np.ndarray:
        return np.interp(np.asarray(x, float), self.x, self.r)

    def slope(self, x) -> np.ndarray:
        xs, rs = np.asarray(self.x), np.asarray(self.r)
        k = np.clip(np.searchsorted(xs, np.asarray(x, float), side='right') - 1, 0,
                    len(xs) - 2)
        inside = (np.asarray(x) >= xs[0]) & (np.asarray(x) <= xs[-1])
        return np.where(inside, (rs[k + 1] - rs[k]) / (xs[k + 1] - xs[k]), 0.0)

    def wavenumber(self) -> float:
        """π over the closest spacing of the points [rad/m]: the shortest wave it holds."""
        return float(np.pi / np.min(np.diff(self.x)))


STRAIGHT = SineSum((), (), ())       # a perfectly aligned rail


@dataclass(frozen=True)
class EndStops:
    """The buffers at the track's ends: beyond X = 0 or X = length (the centre of gravity's
    travel) a spring-damper acting at H along the track; it pushes, never pulls."""

    stiffness: float = 2.0e5         # N/m
    damping: float = 4.0e3           # N·s/m

    def force(self, X: float, V: float, length: float) -> float:
        """Their force along the track [N] on the platform at ``X`` [m], ``V`` [m/s]."""
        if X < 0.0:
            return max(0.0, -self.stiffness * X - self.damping * V)
        if X > length:
            return min(0.0, -self.stiffness * (X - length) - self.damping * V)
        return 0.0


@dataclass(frozen=True)
class Track:
    length: float                    # m, the end stops at 0 and length
    max_acceleration: float          # m/s², the drive's limit
    pm_left: Rail = STRAIGHT         # the PM rail at y = +b
    pm_right: Rail = STRAIGHT        # at y = -b
    em: Rail = STRAIGHT              # the electromagnets' rail (the sensors' target)
    name: str = 'track'
    end_stops: EndStops = EndStops()

    def on_stop(self, X) -> np.ndarray | bool:
        """True where ``X`` [m] is in an end stop (beyond 0 or the length)."""
        return (np.asarray(X) < 0.0) | (np.asarray(X) > self.length)

    def shortest_wavenumber(self) -> float:
        """The largest wavenumber [rad/m] of the magnets' rails (0: both straight)."""
        return max(self.pm_left.wavenumber(), self.pm_right.wavenumber())

    def straight(self) -> bool:
        """True if every rail is perfectly aligned."""
        return all(r == STRAIGHT for r in (self.pm_left, self.pm_right, self.em))


def rail_from_dict(d: Any, where: str) -> Rail:
    """One rail's misalignment from its mapping (``kind`` and its fields)."""
    if d is None or d == 'none' or (isinstance(d, dict) and d.get('kind') == 'none'):
        return STRAIGHT
    if not isinstance(d, dict) or d.get('kind') not in ('sine', 'table', 'random'):
        raise TrackError(f'{where}: give a mapping with kind: sine, table, random or none '
                         f'(got {d!r})')
    kind = d['kind']
    try:
        if kind == 'sine':
            lam = _positive(d, 'wavelength', where)
            return SineSum((float(d['amplitude']),), (2 * math.pi / lam,),
                           (float(d.get('phase', 0.0)),))
        if kind == 'table':
            xs, rs = [float(v) for v in d['x']], [float(v) for v in d['r']]
            if len(xs) < 2 or len(xs) != len(rs) or any(b <= a for a, b in zip(xs, xs[1:])):
                raise TrackError(f'{where}: x and r must be lists of one length (2 or more) '
                                 f'with x increasing; got {len(xs)} x, {len(rs)} r')
            return TableRail(tuple(xs), tuple(rs))
        lo, hi = (float(v) for v in d['wavelengths'])
        if not 0 < lo < hi:
            raise TrackError(f'{where}.wavelengths = {d["wavelengths"]!r}: give [shortest, '
                             f'longest] in m, 0 < shortest < longest')
        return random_rail(_positive(d, 'rms', where), lo, hi, int(d.get('seed', 0)),
                           int(d.get('components', 64)))
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, TrackError):
            raise
        raise TrackError(f'{where}: a {kind} rail needs {_NEEDS[kind]} '
                         f'({type(exc).__name__}: {exc})') from None


_NEEDS = {'sine': 'amplitude and wavelength [m]', 'table': 'x and r [m]',
          'random': 'rms [m], wavelengths [m] and a seed'}


def random_rail(rms: float, shortest: float, longest: float, seed: int = 0,
                components: int = 64) -> SineSum:
    """Seeded irregularity: ``components`` sines at wavenumbers spaced evenly in log
    between 2π/longest and 2π/shortest, each with the power of a displacement PSD ∝ Ω⁻²
    over its band, random phases, scaled to ``rms``."""
    rng = np.random.default_rng(seed)
    edges = np.geomspace(2 * np.pi / longest, 2 * np.pi / shortest, components + 1)
    centres = np.sqrt(edges[:-1] * edges[1:])
    power = 1.0 / edges[:-1] - 1.0 / edges[1:]           # ∫ Ω⁻² dΩ over each band
    amps = np.sqrt(2.0 * power / power.sum()) * rms       # Σ a²/2 = rms²
    return SineSum(tuple(float(a) for a in amps), tuple(float(w) for w in centres),
                   tuple(float(p) for p in rng.uniform(0, 2 * np.pi, components)))


def _positive(d: dict, key: str, where: str) -> float:
    v = float(d[key])
    if not (math.isfinite(v) and v > 0):
        raise TrackError(f'{where}.{key} = {d[key]!r}: must be a positive number')
    return v


def track_from_dict(d: Any, source: str = '<dict>') -> Track:
    if not isinstance(d, dict):
        raise TrackError(f'{source}: a track file is a mapping (length, max_acceleration, '
                         f'rails)')
    rails = d.get('rails') or {}
    unknown = set(rails) - {'pm_left', 'pm_right', 'em'}
    if unknown:
        raise TrackError(f'{source}: rails.{sorted(unknown)[0]}: no such rail; the rails are '
                         f'pm_left, pm_right and em')
    try:
        length = _positive(d, 'length', source)
        acc = _positive(d, 'max_acceleration', source)
    except KeyError as exc:
        raise TrackError(f'{source}: {exc.args[0]} is missing (m, m/s²)') from None
    stops = d.get('end_stops') or {}
    if not isinstance(stops, dict) or set(stops) - {'stiffness', 'damping'}:
        raise TrackError(f'{source}: end_stops is a mapping of stiffness [N/m] and damping '
                         f'[N·s/m] (got {stops!r})')
    default = EndStops()
    try:
        end_stops = EndStops(
            _positive(stops, 'stiffness', f'{source}: end_stops') if 'stiffness' in stops
            else default.stiffness,
            _positive(stops, 'damping', f'{source}: end_stops') if 'damping' in stops
            else default.damping)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, TrackError):
            raise
        raise TrackError(f'{source}: end_stops: give numbers ({exc})') from None
    return Track(length, acc, *(rail_from_dict(rails.get(k), f'{source}: rails.{k}')
                                for k in ('pm_left', 'pm_right', 'em')),
                 name=str(d.get('name', Path(source).stem)), end_stops=end_stops)


def load_track(path: str | Path) -> Track:
    try:
        data = yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise TrackError(f'cannot read the track file {path}: {exc.strerror or exc}') from None
    return track_from_dict(data, str(path))


@dataclass(frozen=True)
class Motion:
    """A speed profile: the centre of gravity from ``x0`` [m] at ``v0`` [m/s], then
    ``phases``: (until [s], acceleration [m/s²]) in order; after the last, constant speed."""

    x0: float = 0.0
    v0: float = 0.0
    phases: tuple[tuple[float, float], ...] = ()

    def at(self, t: float) -> tuple[float, float, float]:
        """(x [m], speed [m/s], acceleration [m/s²]) the profile asks at ``t`` [s]."""
        x, v, start = self.x0, self.v0, 0.0
        for until, acc in self.phases:
            if t < until:
                tau = t - start
                return x + v * tau + 0.5 * acc * tau * tau, v + acc * tau, acc
            tau = until - start
            x, v, start = x + v * tau + 0.5 * acc * tau * tau, v + acc * tau, until
        return x + v * (t - start), v, 0.0

    def extent(self, duration: float) -> tuple[float, float]:
        """(lowest, highest) x [m] the profile asks over ``[0, duration]`` [s]: at the
        phases' ends and where a phase turns the platform round."""
        times, start = [0.0, duration], 0.0
        for until, acc in self.phases:
            v = self.at(start)[1]
            if acc and start < start - v / acc < min(until, duration):
                times.append(start - v / acc)      # v = 0 inside the phase
            times.append(min(until, duration))
            start = until
        xs = [self.at(t)[0] for t in times]
        return min(xs), max(xs)

    def reaches_stop(self, track: Track, duration: float) -> bool:
        """True if the profile runs into an end stop of ``track`` within ``duration`` [s]."""
        lo, hi = self.extent(duration)
        return lo < 0.0 or hi > track.length

    def check(self, track: Track, mass: float | None = None) -> None:
        """TrackError if the profile starts off the track or asks more than the drive's
        acceleration (a profile that runs past an end meets the end stop)."""
        _check_start(self.x0, track)
        for until, acc in self.phases:
            if abs(acc) > track.max_acceleration * (1 + 1e-9):
                raise TrackError(f'motion: acceleration {acc:g} m/s² (until {until:g} s) is '
                                 f'beyond the drive\'s {track.max_acceleration:g} m/s²')


@dataclass(frozen=True)
class ForceProfile:
    """A force profile: from ``x0`` [m] at ``v0`` [m/s], the drive pushes along the track
    with ``phases``: (until [s], force [N]) in order; after the last, none (it coasts)."""

    x0: float = 0.0
    v0: float = 0.0
    phases: tuple[tuple[float, float], ...] = ()

    def force(self, t: float) -> float:
        """The drive's force [N] at ``t`` [s]."""
        for until, f in self.phases:
            if t < until:
                return f
        return 0.0

    def check(self, track: Track, mass: float | None = None) -> None:
        """TrackError if it starts off the track or pushes beyond m·max_acceleration
        (with the platform's ``mass`` [kg] given)."""
        _check_start(self.x0, track)
        if mass is None:
            return
        limit = mass * track.max_acceleration
        for until, f in self.phases:
            if abs(f) > limit * (1 + 1e-9):
                raise TrackError(f'motion: force {f:g} N (until {until:g} s) is beyond the '
                                 f'drive\'s {limit:g} N (the {mass:g} kg platform at '
                                 f'{track.max_acceleration:g} m/s²)')


def _check_start(x0: float, track: Track) -> None:
    if not 0.0 <= x0 <= track.length:
        raise TrackError(f'motion: x0 = {x0:g} m is off the {track.length:g} m track (its end '
                         f'stops at 0 and {track.length:g} m)')


class Drive:
    """The longitudinal dynamics on ``track`` of a platform of ``mass`` [kg]:
    m·dV/dt = F_drive + F_end_stops, the drive following ``profile`` (a :class:`Motion`:
    the servo's force m·(a + 2ω·(v − V) + ω²·(x − X)) from the profile's x, v, a,
    limited to m·max_acceleration, exact feedforward while it tracks; or a
    :class:`ForceProfile`). Both forces act at H (docs/model.md)."""

    def __init__(self, track: Track, mass: float, profile: Motion | ForceProfile,
                 bandwidth: float = 20.0) -> None:
        profile.check(track, mass)
        self.track, self.mass, self.profile, self.bandwidth = track, mass, profile, bandwidth
        self._limit = mass * track.max_acceleration
        self._speed = isinstance(profile, Motion)

    def start(self) -> tuple[float, float]:
        """(X [m], V [m/s]) at t = 0."""
        return float(self.profile.x0), float(self.profile.v0)

    def force(self, t: float, X: float, V: float, phase_t: float | None = None) -> float:
        """The drive's force [N] along the track at ``t`` [s]; ``phase_t``: the time whose
        phase of the profile applies (an integrator's substep midpoint: a phase boundary
        on a substep's edge then falls between substeps, not into a stage)."""
        pt = t if phase_t is None else phase_t
        if not self._speed:
            return self.profile.force(pt)
        x, v, _ = self.profile.at(t)
        a = self.profile.at(pt)[2]
        w = self.bandwidth
        f = self.mass * (a + 2.0 * w * (v - V) + w * w * (x - X))
        return min(self._limit, max(-self._limit, f))

    def acceleration(self, t: float, X: float, V: float,
                     phase_t: float | None = None) -> float:
        """dV/dt [m/s²]: the drive's and the end stops' force over the mass."""
        return (self.force(t, X, V, phase_t)
                + self.track.end_stops.force(X, V, self.track.length)) / self.mass


class EndStopHits(Entries):
    """Counts the platform's runs into an end stop of ``track``: entering a stop is one
    hit, however long the platform stays in it (used by the graph's simulator and the
    offline loop alike)."""

    def __init__(self, track: Track) -> None:
        super().__init__()
        self.track = track

    def at(self, X: float) -> None:
        """The platform's CG is now at ``X`` [m] along the track."""
        self.update(self.track.on_stop(X))
