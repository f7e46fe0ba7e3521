"""A sweep spec: what rig, what varies and how, what is judged (docs/sweeps.md).

The spec file is YAML; :func:`load_spec` validates it into a :class:`SweepSpec` (plain,
picklable values: a worker on another machine rebuilds everything from it) and resolves
the files it names relative to the spec's own folder.
"""
from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

METHODS = ('grid', 'lhs', 'montecarlo')
CONTROLLERS = ('fixed', 'redesign')
DISTRIBUTIONS = ('uniform', 'normal')
CRITERIA = ('stable', 'levitated', 'zero_power', 'offset_ok', 'unsaturated')
CHOICE_KEYS = ('scenario', 'poles', 'sensor_faults', 'command_drops', 'horizon',
               'horizon_feedback')
NORMAL_95 = 1.959963984540054     # half-width of a 95 % interval in standard deviations


class SweepSpecError(ValueError):
    """A sweep spec that cannot be run (names the field, the value and the fix)."""


@dataclass(frozen=True)
class Varied:
    """One rig field that varies over ``[low, high]`` (SI): evenly (grid), or drawn
    (``uniform``; ``normal``: the interval is the 95 % one, the mean at its middle)."""

    name: str                 # rig field, section.key
    low: float
    high: float
    nominal: float            # the rig file's value
    distribution: str = 'uniform'

    @property
    def sigma(self) -> float:
        """Standard deviation of the ``normal`` distribution [SI]."""
        return (self.high - self.low) / 2.0 / NORMAL_95


@dataclass(frozen=True)
class Judge:
    """What a case must show to pass."""

    require: tuple[str, ...] = ('stable', 'levitated', 'zero_power', 'offset_ok')
    max_peak_command_v: float | None = None
    min_delay_margin_s: float | None = None


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep (every path absolute; ``None``: the shipped default)."""

    name: str
    rig: str | None
    controller: str
    duration: float            # s per case
    seed: int
    method: str
    cases: int                 # lhs, montecarlo: drawn cases (the nominal comes on top)
    points: int                # grid: points per parameter
    parameters: tuple[Varied, ...]
    choices: tuple[tuple[str, tuple[Any, ...]], ...] = ()   # (key, options), CHOICE_KEYS
    judge: Judge = field(default_factory=Judge)
    plot_map: tuple[str, str] | None = None
    worst: int = 5
    identified: str | None = None
    gains: str | None = None   # a gains file: the fixed controller (instead of designing)

    def choice(self, key: str) -> tuple[Any, ...]:
        """The options of ``key`` (one: the default ``None``)."""
        return dict(self.choices).get(key, (None,))

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(asdict(self)))

    def digest(self) -> str:
        """SHA-256 of what decides the results (a resumed sweep must have the same)."""
        d = self.to_dict()
        for k in ('plot_map', 'worst', 'name'):
            d.pop(k)
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def _number(where: str, raw: Any, positive: bool = False) -> float:
    if isinstance(raw, bool) or not isinstance(raw, (int, float)) or not math.isfinite(raw):
        raise SweepSpecError(f'{where}: got {raw!r}; expected a finite number')
    if positive and raw <= 0:
        raise SweepSpecError(f'{where}: got {raw!r}; expected a positive number')
    return float(raw)


def _count(where: str, raw: Any, least: int) -> int:
    if isinstance(raw, bool) or not isinstance(raw, int) or raw < least:
        raise SweepSpecError(f'{where}: got {raw!r}; expected a whole number >= {least}')
    return raw


def _path(base: Path, where: str, raw: Any) -> str | None:
    if raw in (None, 'default'):
        return None
    if not isinstance(raw, str):
        raise SweepSpecError(f'{where}: got {raw!r}; expected a file path or "default"')
    p = Path(raw)
    return str(p if p.is_absolute() else (base / p).resolve())


def _varied(where: str, name: str, raw: Any, nominal: float) -> Varied:
    if not isinstance(raw, Mapping):
        raise SweepSpecError(f'{where}: expected a mapping such as {{scale: [0.8, 1.2]}}')
    unknown = set(raw) - {'scale', 'range', 'distribution'}
    if unknown or ('scale' in raw) == ('range' in raw):
        raise SweepSpecError(f'{where}: give one of scale: [LOW, HIGH] (factors of the rig '
                             f'value) or range: [LOW, HIGH] (SI), and optionally '
                             f'distribution: uniform|normal; got {dict(raw)!r}')
    key = 'scale' if 'scale' in raw else 'range'
    pair = raw[key]
    if not isinstance(pair, (list, tuple)) or len(pair) != 2:
        raise SweepSpecError(f'{where}.{key}: got {pair!r}; expected [LOW, HIGH]')
    lo, hi = (_number(f'{where}.{key}', v) for v in pair)
    if key == 'scale':
        lo, hi = sorted((lo * nominal, hi * nominal))
    if not lo < hi:
        raise SweepSpecError(f'{where}.{key}: got {pair!r}; LOW must be below HIGH')
    dist = raw.get('distribution', 'uniform')
    if dist not in DISTRIBUTIONS:
        raise SweepSpecError(f'{where}.distribution: got {dist!r}; allowed: '
                             f'{", ".join(DISTRIBUTIONS)}')
    return Varied(name, lo, hi, nominal, dist)


def _identified(base: Path, raw: Any, rig) -> tuple[str, dict[str, Varied]]:
    """The identified values' 95 % intervals (``maglev identify --report``'s
    identification.json) as normal distributions about the rig's values."""
    from maglev_tools.identify.model import PARAMETERS
    path = _path(base, 'identified', raw)
    try:
        doc = json.loads(Path(path).read_text())
        params = doc['parameters']
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SweepSpecError(f'identified: {raw!r} is not an identification.json of '
                             f'`maglev identify --report` ({exc})') from None
    out = {}
    for p in PARAMETERS:
        if p.name not in params:
            continue
        value, ci = float(params[p.name]['value']), float(params[p.name]['ci95'])
        # Γ = μ0·N²·A/2 with the turns kept: Γ varies as the area does
        name, scale = ((f'{p.section}.area', rig.electromagnets.area / value)
                       if p.name == 'gamma' else (f'{p.section}.{p.key}', 1.0))
        have = _field(rig, name) / scale
        if not math.isclose(have, value, rel_tol=1e-5):
            raise SweepSpecError(f'identified: {p.name} = {value:g} in {path}, but the rig '
                                 f'file has {have:g}; give the rig file that `maglev '
                                 f'identify --out` wrote with it')
        lo, hi = sorted(((value - ci) * scale, (value + ci) * scale))
        out[name] = Varied(name, lo, hi, _field(rig, name), 'normal')
    return path, out


def _field(rig, name: str) -> float:
    sec, _, key = name.partition('.')
    return float(getattr(getattr(rig, sec), key))


def _choices(where: str, raw: Any, base: Path) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    if raw is None:
        return ()
    if not isinstance(raw, Mapping) or set(raw) - set(CHOICE_KEYS):
        raise SweepSpecError(f'{where}: expected a mapping with keys among '
                             f'{", ".join(CHOICE_KEYS)}; got {raw!r}')
    out = []
    for key, options in raw.items():
        if not isinstance(options, list) or not options:
            raise SweepSpecError(f'{where}.{key}: expected a non-empty list of options')
        if key == 'poles':
            options = [_path(base, f'{where}.poles', o) for o in options]
        elif key == 'sensor_faults':
            if not all(isinstance(o, list) and all(isinstance(s, str) for s in o)
                       for o in options):
                raise SweepSpecError(f'{where}.sensor_faults: each option is a list of fault '
                                     f'specs KIND:CHANNEL:START:DURATION[:MAGNITUDE] ([] for '
                                     f'none)')
            options = [tuple(o) for o in options]
        elif key == 'command_drops':
            options = [_drops(f'{where}.command_drops', o) for o in options]
        elif key == 'horizon':
            options = [_count(f'{where}.horizon', o, 0) for o in options]
        elif key == 'horizon_feedback':
            if not all(isinstance(o, bool) for o in options):
                raise SweepSpecError(f'{where}.horizon_feedback: each option is true or '
                                     f'false; got {options!r}')
        elif not all(isinstance(o, str) for o in options):
            raise SweepSpecError(f'{where}.{key}: each option is a name or a file')
        out.append((key, tuple(options)))
    return tuple(out)


def _drops(where: str, raw: Any) -> tuple[tuple[float, float], ...]:
    """One option of ``command_drops``: a list of [START, DURATION] windows [s] in which
    the controller's answers never reach the plant (``[]``: none)."""
    if not isinstance(raw, list) or not all(isinstance(w, list) and len(w) == 2 for w in raw):
        raise SweepSpecError(f'{where}: each option is a list of [START, DURATION] windows '
                             f'in seconds ([] for none); got {raw!r}')
    out = []
    for a, d in raw:
        a, d = _number(where, a), _number(where, d, positive=True)
        if a < 0:
            raise SweepSpecError(f'{where}: a window starts at {a:g} s; START must be >= 0')
        out.append((a, d))
    return tuple(out)


def spec_from_dict(data: Any, source: str = '<dict>', base: Path | None = None) -> SweepSpec:
    """Validate a parsed spec (see the module doc); ``base`` resolves relative paths."""
    from maglev_plant.rig import RigConfigError, field_unit, load_rig
    base = Path.cwd() if base is None else base
    if not isinstance(data, Mapping):
        raise SweepSpecError(f'{source}: a sweep spec is a mapping; got {type(data).__name__}')
    known = {'name', 'rig', 'identified', 'controller', 'duration', 'seed', 'sampling',
             'parameters', 'choices', 'scenario', 'poles', 'gains', 'judge', 'report'}
    unknown = set(data) - known
    if unknown:
        raise SweepSpecError(f'{source}: unknown key(s) {sorted(unknown)}; allowed: '
                             f'{", ".join(sorted(known))}')
    rig_path = _path(base, f'{source}: rig', data.get('rig'))
    try:
        rig = load_rig(rig_path)
    except RigConfigError as exc:
        raise SweepSpecError(f'{source}: rig: {exc}') from None
    controller = data.get('controller', 'fixed')
    if controller not in CONTROLLERS:
        raise SweepSpecError(f'{source}: controller: got {controller!r}; allowed: fixed (one '
                             f'design on the nominal rig, tested on every case) or redesign '
                             f'(designed per case)')
    sampling = data.get('sampling', {})
    if not isinstance(sampling, Mapping):
        raise SweepSpecError(f'{source}: sampling: expected a mapping such as '
                             f'{{method: lhs, cases: 1000}}')
    method = sampling.get('method', 'lhs')
    if method not in METHODS:
        raise SweepSpecError(f'{source}: sampling.method: got {method!r}; allowed: '
                             f'{", ".join(METHODS)}')
    identified, varied = None, {}
    if data.get('identified') is not None:
        identified, varied = _identified(base, data['identified'], rig)
    params = data.get('parameters') or {}
    if not isinstance(params, Mapping):
        raise SweepSpecError(f'{source}: parameters: expected a mapping of rig fields')
    for name, raw in params.items():
        try:
            field_unit(str(name))
        except RigConfigError as exc:
            raise SweepSpecError(f'{source}: parameters: {exc}') from None
        varied[name] = _varied(f'{source}: parameters.{name}', name, raw, _field(rig, name))
    if not varied:
        raise SweepSpecError(f'{source}: nothing varies; give parameters (rig fields) or '
                             f'identified (an identification.json)')
    if controller == 'fixed' and 'loop.rate' in varied:
        raise SweepSpecError(f'{source}: parameters.loop.rate varies, but fixed gains are for '
                             f'one rate; use controller: redesign')
    choices = dict(_choices(f'{source}: choices', data.get('choices'), base))
    for key in ('scenario', 'poles'):
        if data.get(key) is not None:
            if key in choices:
                raise SweepSpecError(f'{source}: {key} is given both alone and in choices')
            choices[key] = _choices(source, {key: [data[key]]}, base)[0][1]
    if any(choices.get('sensor_faults', ())) and any(choices.get('command_drops', ())):
        raise SweepSpecError(f'{source}: choices: sensor_faults and command_drops cannot be '
                             f'combined (the offline loop with lost commands injects no '
                             f'sensor faults); sweep them one at a time')
    gains = _path(base, f'{source}: gains', data.get('gains'))
    if gains is not None and (controller != 'fixed' or 'poles' in choices):
        raise SweepSpecError(f'{source}: gains: a gains file is the fixed controller; give '
                             f'it without poles and with controller: fixed')
    choices.setdefault('scenario', ('step100',))
    judge = _judge(f'{source}: judge', data.get('judge', {}))
    report = data.get('report', {}) or {}
    plot_map = report.get('map')
    if plot_map is not None and (not isinstance(plot_map, list) or len(plot_map) != 2
                                 or not set(plot_map) <= set(varied)):
        raise SweepSpecError(f'{source}: report.map: got {plot_map!r}; name two of the '
                             f'varied fields ({", ".join(varied)})')
    if plot_map is None and len(varied) >= 2:
        plot_map = list(varied)[:2]
    spec = SweepSpec(
        name=str(data.get('name', Path(source).stem)), rig=rig_path, controller=controller,
        duration=_number(f'{source}: duration', data.get('duration', 5.0), positive=True),
        seed=_count(f'{source}: seed', data.get('seed', 0), 0), method=method,
        cases=_count(f'{source}: sampling.cases', sampling.get('cases', 100), 1),
        points=_count(f'{source}: sampling.points', sampling.get('points', 5), 2),
        parameters=tuple(varied.values()), choices=tuple(choices.items()), judge=judge,
        plot_map=tuple(plot_map) if plot_map else None,
        worst=_count(f'{source}: report.worst', report.get('worst', 5), 0),
        identified=identified, gains=gains)
    return spec


def _judge(where: str, raw: Any) -> Judge:
    if not isinstance(raw, Mapping) or set(raw) - {'require', 'max_peak_command_v',
                                                  'min_delay_margin_s'}:
        raise SweepSpecError(f'{where}: expected require: [...], max_peak_command_v, '
                             f'min_delay_margin_s; got {raw!r}')
    require = tuple(raw.get('require', Judge.require))
    bad = set(require) - set(CRITERIA)
    if bad:
        raise SweepSpecError(f'{where}.require: unknown criteria {sorted(bad)}; allowed: '
                             f'{", ".join(CRITERIA)}')
    limit = {k: None if raw.get(k) is None else _number(f'{where}.{k}', raw[k], True)
             for k in ('max_peak_command_v', 'min_delay_margin_s')}
    return Judge(require, **limit)


def spec_path(name_or_path: str | Path) -> Path:
    """A shipped spec name (``robust20``) or a path to a YAML file."""
    from maglev_plant.paths import shipped_yaml
    return shipped_yaml(name_or_path, 'maglev_tools', 'sweeps', 'sweep spec', SweepSpecError)


def load_spec(path: str | Path) -> SweepSpec:
    """Load and validate a sweep spec file (or a shipped one by name)."""
    from maglev_plant.files import read_yaml
    path = spec_path(path)
    data, _ = read_yaml(path, SweepSpecError, 'sweep spec')
    return spec_from_dict(data, str(path), path.resolve().parent)
