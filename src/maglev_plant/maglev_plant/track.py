"""The track the platform runs along and the drive that moves it (no ROS; issue 21,
docs/model.md "The moving platform").

A track file gives the track's ``length`` [m], the drive's ``max_acceleration`` [m/s²] and,
along x, the lateral misalignment of the left and right permanent-magnet rails and of the
electromagnets' rail [m]: each a ``sine`` (amplitude, wavelength, phase), a measured
``table`` (x, r: linear between the points) or ``random`` (seeded, a stated spectrum: a
displacement PSD ∝ λ² between two wavelengths, i.e. ∝ Ω⁻², scaled to an RMS), or ``none``.
Every magnet line and sensor reads its rail at its own x.

A :class:`Motion` is the drive's profile: the longitudinal position of the centre of
gravity from ``x0`` with speed ``v0``, then phases of constant acceleration, each until a
time; the drive force at H along the track is what gives the centre of gravity that
acceleration.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import yaml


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
        return np.sin(np.multiply.outer(x, self._w) + self._p) @ self._a

    def slope(self, x) -> np.ndarray:
        x = np.asarray(x, float)
        if not len(self._a):
            return np.zeros_like(x)
        return np.cos(np.multiply.outer(x, self._w) + self._p) @ (self._a * self._w)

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
class Track:
    length: float                    # m, the end stops at 0 and length
    max_acceleration: float          # m/s², the drive's limit
    pm_left: Rail = STRAIGHT         # the PM rail at y = +b
    pm_right: Rail = STRAIGHT        # at y = -b
    em: Rail = STRAIGHT              # the electromagnets' rail (the sensors' target)
    name: str = 'track'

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
    return Track(length, acc, *(rail_from_dict(rails.get(k), f'{source}: rails.{k}')
                                for k in ('pm_left', 'pm_right', 'em')),
                 name=str(d.get('name', Path(source).stem)))


def load_track(path: str | Path) -> Track:
    try:
        data = yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise TrackError(f'cannot read the track file {path}: {exc.strerror or exc}') from None
    return track_from_dict(data, str(path))


@dataclass(frozen=True)
class Motion:
    """The centre of gravity's longitudinal motion: from ``x0`` [m] at ``v0`` [m/s], then
    ``phases``: (until [s], acceleration [m/s²]) in order; after the last, constant speed."""

    x0: float = 0.0
    v0: float = 0.0
    phases: tuple[tuple[float, float], ...] = ()

    def at(self, t: float) -> tuple[float, float, float]:
        """(x [m], speed [m/s], acceleration [m/s²]) at time ``t`` [s]."""
        x, v, start = self.x0, self.v0, 0.0
        for until, acc in self.phases:
            if t < until:
                tau = t - start
                return x + v * tau + 0.5 * acc * tau * tau, v + acc * tau, acc
            tau = until - start
            x, v, start = x + v * tau + 0.5 * acc * tau * tau, v + acc * tau, until
        return x + v * (t - start), v, 0.0

    def check(self, track: Track, duration: float) -> None:
        """TrackError if the profile leaves the track within ``duration`` or asks more
        than the drive's acceleration."""
        for until, acc in self.phases:
            if abs(acc) > track.max_acceleration * (1 + 1e-9):
                raise TrackError(f'motion: acceleration {acc:g} m/s² (until {until:g} s) is '
                                 f'beyond the drive\'s {track.max_acceleration:g} m/s²')
        ts = sorted({0.0, duration, *(u for u, _ in self.phases if u < duration)})
        for t in ts + [t for t in np.linspace(0, duration, 200)]:
            x = self.at(t)[0]
            if not 0.0 <= x <= track.length:
                raise TrackError(f'motion: the platform is at x = {x:.3f} m at t = {t:.2f} s, '
                                 f'off the {track.length:g} m track (its end stops at 0 and '
                                 f'{track.length:g} m): shorten the run or the speed')
