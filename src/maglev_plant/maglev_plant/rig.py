"""Rig parameter schema, loader and validator: the one place rig numbers enter the code.

Every other module takes a :class:`Rig` (never a raw dict). Derived electromagnet and
stiffness constants (Γ, L, k_i, k_b, d̄², ...) are computed here once, as properties.

Why one module: the schema table, the unit conversion and the range and cross-field checks
serve both ways a rig comes to be, a file (:func:`rig_from_dict`) and a perturbed copy
(:func:`perturbed`, for sweeps); split, the checks would have to leave the schema's module.
"""
from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from .io_map import IoMap, parse_io

MU0 = 4e-7 * math.pi  # H/m, vacuum permeability
GRAVITY = 9.81  # m/s^2



def default_rig_path() -> Path:
    """The shipped default rig file."""
    from .paths import share_path
    return share_path('maglev_plant', 'config', 'rig.yaml')


class RigConfigError(ValueError):
    """A rig parameter file is malformed or physically impossible."""


# Unit strings accepted in a rig file and their factor to the SI unit of the field.
_UNITS: dict[str, dict[str, float]] = {
    'kg': {'kg': 1.0, 'g': 1e-3},
    'kg*m^2': {'kg*m^2': 1.0, 'kg*m2': 1.0},
    'm': {'m': 1.0, 'mm': 1e-3, 'um': 1e-6, 'cm': 1e-2},
    'm^2': {'m^2': 1.0, 'm2': 1.0, 'mm^2': 1e-6, 'cm^2': 1e-4},
    'N/m': {'N/m': 1.0, 'N/mm': 1e3, 'kN/m': 1e3},
    'N/m^2': {'N/m^2': 1.0, 'N/m2': 1.0},
    'N*s/m': {'N*s/m': 1.0, 'Ns/m': 1.0},
    'A': {'A': 1.0, 'mA': 1e-3},
    'ohm': {'ohm': 1.0, 'Ohm': 1.0, 'mohm': 1e-3},
    'V': {'V': 1.0, 'mV': 1e-3},
    'V/A': {'V/A': 1.0},
    'V/m': {'V/m': 1.0, 'V/mm': 1e3},
    'Hz': {'Hz': 1.0, 'kHz': 1e3},
    'N': {'N': 1.0, 'kN': 1e3},
    'N*m': {'N*m': 1.0, 'Nm': 1.0},
    'N/s': {'N/s': 1.0},
    'N*m/s': {'N*m/s': 1.0, 'Nm/s': 1.0},
    '1': {'': 1.0},
}

# section -> field -> (unit, lower bound, lower inclusive, upper bound, integer?)
_INF = math.inf
_SCHEMA: dict[str, dict[str, tuple[str, float, bool, float, bool]]] = {
    'platform': {
        'mass': ('kg', 0.0, False, _INF, False),
        'J_x': ('kg*m^2', 0.0, False, _INF, False),
        'J_y': ('kg*m^2', 0.0, False, _INF, False),
        'J_z': ('kg*m^2', 0.0, False, _INF, False),
        'J_xz': ('kg*m^2', -_INF, False, _INF, False),
        'h': ('m', -_INF, False, _INF, False),
        'a1': ('m', 0.0, True, _INF, False),
        'a2': ('m', 0.0, False, _INF, False),
        'b': ('m', 0.0, False, _INF, False),
    },
    'permanent_magnets': {
        'K_z': ('N/m', 0.0, False, _INF, False),
        'K_y': ('N/m', -_INF, False, 0.0, False),
        'C_z': ('N*s/m', 0.0, True, _INF, False),
        'C_y': ('N*s/m', 0.0, True, _INF, False),
        'K_yz': ('N/m^2', -_INF, False, _INF, False),
        'linear_range': ('m', 0.0, False, _INF, False),
    },
    'electromagnets': {
        'turns': ('1', 1.0, True, _INF, True),
        'area': ('m^2', 0.0, False, _INF, False),
        'gap': ('m', 0.0, False, _INF, False),
        'bias_current': ('A', 0.0, False, _INF, False),
        'resistance': ('ohm', 0.0, False, _INF, False),
        'height': ('m', -_INF, False, _INF, False),
    },
    'amplifier': {
        'supply_voltage': ('V', 0.0, False, _INF, False),
        'common_mode_gain': ('V/A', 0.0, True, _INF, False),
    },
    'stops': {
        'lateral': ('m', 0.0, False, _INF, False),
        'stiffness': ('N/m', 0.0, False, _INF, False),
        'damping': ('N*s/m', 0.0, True, _INF, False),
    },
    'sensors': {
        'position_gain': ('V/m', 0.0, False, _INF, False),
        'position_noise': ('m', 0.0, True, _INF, False),
        'shunt': ('ohm', 0.0, False, _INF, False),
        'current_noise': ('A', 0.0, True, _INF, False),
        'adc_bits': ('1', 2.0, True, 32.0, True),
        'adc_range': ('V', 0.0, False, _INF, False),
        'current_gain': ('V/A', 0.0, False, _INF, False),
    },
    'loop': {
        'rate': ('Hz', 0.0, False, 1e5, False),
    },
    'limits': {
        'max_force': ('N', 0.0, True, _INF, False),
        'max_torque': ('N*m', 0.0, True, _INF, False),
        'max_force_rate': ('N/s', 0.0, False, _INF, False),
        'max_torque_rate': ('N*m/s', 0.0, False, _INF, False),
    },
    'simulation': {
        'substeps': ('1', 1.0, True, 1000.0, True),
    },
}


def _section_class(name: str, spec: Mapping[str, Any]) -> type:
    """Build a frozen dataclass for one schema section (fields in schema order)."""
    ns = {'__annotations__': {k: (int if v[4] else float) for k, v in spec.items()}}
    return dataclass(frozen=True)(type(name, (), ns))


Platform = _section_class('Platform', _SCHEMA['platform'])
PermanentMagnets = _section_class('PermanentMagnets', _SCHEMA['permanent_magnets'])
Electromagnets = _section_class('Electromagnets', _SCHEMA['electromagnets'])
Amplifier = _section_class('Amplifier', _SCHEMA['amplifier'])
Stops = _section_class('Stops', _SCHEMA['stops'])
Sensors = _section_class('Sensors', _SCHEMA['sensors'])
Loop = _section_class('Loop', _SCHEMA['loop'])
Limits = _section_class('Limits', _SCHEMA['limits'])
Simulation = _section_class('Simulation', _SCHEMA['simulation'])
_SECTION_CLASSES = {
    'platform': Platform, 'permanent_magnets': PermanentMagnets,
    'electromagnets': Electromagnets, 'amplifier': Amplifier, 'stops': Stops,
    'sensors': Sensors, 'loop': Loop, 'limits': Limits, 'simulation': Simulation,
}


@dataclass(frozen=True)
class Rig:
    """Validated rig parameters (SI units) and the constants derived from them."""

    name: str
    platform: Any
    permanent_magnets: Any
    electromagnets: Any
    amplifier: Any
    stops: Any
    sensors: Any
    loop: Any
    limits: Any
    simulation: Any
    pm_map: PmMap | None = None   # optional tabulated PM force law (map_file)
    io: IoMap = IoMap()             # I/O board wiring and offsets (not physics: not hashed)

    # --- derived electromagnet constants (linearised about y = 0, i = i0) ---
    @property
    def gamma(self) -> float:
        """Γ = μ0·N²·A/2 [H·m]: coil inductance is L(g) = Γ/g."""
        em = self.electromagnets
        return MU0 * em.turns ** 2 * em.area / 2.0

    @property
    def inductance(self) -> float:
        """L = Γ/d [H], nominal coil inductance."""
        return self.gamma / self.electromagnets.gap

    @property
    def k_i(self) -> float:
        """k_i = L·i0/d [N/A], force per ampere of current difference."""
        em = self.electromagnets
        return self.inductance * em.bias_current / em.gap

    @property
    def k_b(self) -> float:
        """k_b = k_i·i0/d [N/m], negative stiffness of one coil at bias (2·k_b per pair)."""
        em = self.electromagnets
        return self.k_i * em.bias_current / em.gap

    @property
    def dbar2(self) -> float:
        """d̄² = (a1² + a1·a2 + a2²)/3 [m²], mean square lever arm of a magnet line."""
        p = self.platform
        return (p.a1 ** 2 + p.a1 * p.a2 + p.a2 ** 2) / 3.0

    @property
    def period(self) -> float:
        """Loop period [s]."""
        return 1.0 / self.loop.rate

    @property
    def dv_limit(self) -> float:
        """Largest differential voltage |v1 − v2| [V] with the bias voltage R·i0 kept."""
        em = self.electromagnets
        return 2.0 * (self.amplifier.supply_voltage - em.resistance * em.bias_current)

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict in SI units (the canonical form used for hashing)."""
        out: dict[str, Any] = {'name': self.name}
        for sec in _SCHEMA:
            obj = getattr(self, sec)
            out[sec] = {f.name: getattr(obj, f.name) for f in fields(obj)}
        return out

    def to_file_dict(self) -> dict[str, Any]:
        """Like :meth:`to_dict`, with a tabulated PM map inlined (a run folder's rig.yaml
        stands alone)."""
        out = self.to_dict()
        if self.pm_map is not None:
            out['permanent_magnets']['map_file'] = 'pm_map.yaml'
        if self.io != IoMap():
            out['io'] = self.io.to_dict()
        return out

    def digest(self) -> str:
        """SHA-256 of the physical parameters (name excluded), to tie gains to a rig."""
        d = self.to_dict()
        d.pop('name')
        if self.pm_map is not None:
            d['pm_map'] = self.pm_map.to_dict()
        blob = json.dumps(d, sort_keys=True, separators=(',', ':')).encode()
        return hashlib.sha256(blob).hexdigest()


@dataclass(frozen=True)
class PmMap:
    """Tabulated static force per unit length of one magnet line [N/m] on a grid of
    lateral v [m] and vertical w [m] displacement (bilinear interpolation)."""

    v: tuple[float, ...]
    w: tuple[float, ...]
    f_y: tuple[tuple[float, ...], ...]   # [i_v][i_w]
    f_z: tuple[tuple[float, ...], ...]

    def to_dict(self) -> dict[str, Any]:
        return {'v': list(self.v), 'w': list(self.w), 'f_y': [list(r) for r in self.f_y],
                'f_z': [list(r) for r in self.f_z]}


def load_pm_map(path: Path, where: str) -> PmMap:
    """Load and validate a map file (YAML with v, w, f_y, f_z)."""
    from .files import read_yaml
    data, _ = read_yaml(path, RigConfigError, f'map file of {where}')
    if not isinstance(data, Mapping):
        raise RigConfigError(f'{where}: {path} must map v, w, f_y, f_z')
    grid = {}
    for key in ('v', 'w'):
        try:
            g = tuple(float(x) for x in data[key])
        except (KeyError, TypeError, ValueError):
            raise RigConfigError(f'{where}: {path}: {key} must be a list of numbers [m]') from None
        if len(g) < 2 or any(b <= a for a, b in zip(g, g[1:])) or not all(map(math.isfinite, g)):
            raise RigConfigError(f'{where}: {path}: {key} must be finite and strictly '
                                 f'ascending with at least 2 points')
        if not g[0] <= 0.0 <= g[-1]:
            raise RigConfigError(f'{where}: {path}: {key} must span 0 (the equilibrium)')
        grid[key] = g
    tables = {}
    for key in ('f_y', 'f_z'):
        try:
            t = tuple(tuple(float(x) for x in row) for row in data[key])
        except (KeyError, TypeError, ValueError):
            raise RigConfigError(f'{where}: {path}: {key} must be a table of numbers '
                                 '[N/m]') from None
        if len(t) != len(grid['v']) or any(len(r) != len(grid['w']) for r in t) or \
                not all(math.isfinite(x) for r in t for x in r):
            raise RigConfigError(f'{where}: {path}: {key} must be a finite '
                                 f'{len(grid["v"])}x{len(grid["w"])} table (rows: v, columns: w)')
        tables[key] = t
    return PmMap(grid['v'], grid['w'], tables['f_y'], tables['f_z'])


def _to_si(where: str, raw: Any, unit: str, is_int: bool) -> float:
    """Convert one raw YAML value (number or '<number> <unit>') to SI."""
    if isinstance(raw, bool) or raw is None:
        raise RigConfigError(f'{where}: got {raw!r}; expected a number in {unit}')
    if isinstance(raw, str):
        parts = raw.strip().split(None, 1)
        try:
            number = float(parts[0])
        except (ValueError, IndexError):
            raise RigConfigError(
                f'{where}: got {raw!r}; expected a number in {unit} such as "1.5 {unit}"'
            ) from None
        given = parts[1].strip() if len(parts) > 1 else ''
        table = {'': 1.0, **_UNITS[unit]}  # a bare number string ('5.0e4') is SI
        if given not in table:
            allowed = ', '.join(repr(u) for u in table if u) or 'none (dimensionless)'
            raise RigConfigError(
                f'{where}: unit {given!r} in {raw!r} is not a unit of {unit}; '
                f'allowed: {allowed}'
            )
        value = number * table[given]
    elif isinstance(raw, (int, float)):
        value = float(raw)
    else:
        raise RigConfigError(f'{where}: got {raw!r} ({type(raw).__name__}); '
                             f'expected a number in {unit}')
    if not math.isfinite(value):
        raise RigConfigError(f'{where}: got {raw!r}; the value must be finite')
    if is_int:
        if value != int(value):
            raise RigConfigError(f'{where}: got {raw!r}; expected a whole number')
        return int(value)
    return value


def _check_range(where: str, value: float, spec: tuple) -> None:
    unit, lo, lo_incl, hi, _ = spec
    ok_lo = value >= lo if lo_incl else value > lo
    ok_hi = value <= hi if math.isinf(hi) or hi != 0.0 else value < hi
    if not (ok_lo and ok_hi):
        lo_s = ('>=' if lo_incl else '>') + f' {lo:g}' if not math.isinf(lo) else ''
        hi_s = ('< 0' if hi == 0.0 else f'<= {hi:g}') if not math.isinf(hi) else ''
        allowed = ' and '.join(s for s in (lo_s, hi_s) if s)
        raise RigConfigError(f'{where}: got {value:g} {unit}; allowed: {allowed} {unit}')


def rig_from_dict(data: Any, source: str = '<dict>') -> Rig:
    """Validate a parsed rig mapping and return a :class:`Rig`.

    Raises
    ------
    RigConfigError
        Naming the field, the offending value and what is allowed.
    """
    if not isinstance(data, Mapping):
        raise RigConfigError(f'{source}: the rig file must be a mapping of sections, '
                             f'got {type(data).__name__}')
    unknown = set(data) - set(_SCHEMA) - {'name', 'io'}
    if unknown:
        raise RigConfigError(f'{source}: unknown section(s) {sorted(unknown)}; '
                             f'allowed: name, io, {", ".join(_SCHEMA)}')
    sections: dict[str, Any] = {}
    for sec, spec in _SCHEMA.items():
        raw_sec = data.get(sec)
        if not isinstance(raw_sec, Mapping):
            raise RigConfigError(f'{source}: section {sec!r} is missing or not a mapping; '
                                 f'it needs the fields {", ".join(spec)}')
        extra = set(raw_sec) - set(spec) - ({'map_file'} if sec == 'permanent_magnets' else set())
        if extra:
            raise RigConfigError(f'{source}: {sec}: unknown field(s) {sorted(extra)}; '
                                 f'allowed: {", ".join(spec)}')
        values = {}
        for key, fspec in spec.items():
            where = f'{source}: {sec}.{key}'
            if key not in raw_sec:
                raise RigConfigError(f'{where} is missing; give a value in {fspec[0]}')
            value = _to_si(where, raw_sec[key], fspec[0], fspec[4])
            _check_range(where, value, fspec)
            values[key] = value
        sections[sec] = _SECTION_CLASSES[sec](**values)
    pm_map = None
    map_file = data['permanent_magnets'].get('map_file') if isinstance(
        data.get('permanent_magnets'), Mapping) else None
    if map_file:
        base = Path(source).parent if source not in ('<dict>',) else Path.cwd()
        pm_map = load_pm_map(base / str(map_file), f'{source}: permanent_magnets.map_file')
    rig = Rig(name=str(data.get('name', 'unnamed')), pm_map=pm_map,
              io=parse_io(data.get('io'), source, RigConfigError), **sections)
    _check_cross(rig, source)
    return rig


def _check_cross(rig: Rig, source: str) -> None:
    """Constraints between fields."""
    p, em, st = rig.platform, rig.electromagnets, rig.stops
    if p.a1 >= p.a2:
        raise RigConfigError(f'{source}: platform.a1 = {p.a1:g} m must be smaller than '
                             f'platform.a2 = {p.a2:g} m (magnet lines run from a1 to a2)')
    if st.lateral >= em.gap:
        raise RigConfigError(f'{source}: stops.lateral = {st.lateral:g} m must be smaller than '
                             f'electromagnets.gap = {em.gap:g} m, or the coils touch the rails')
    if rig.dv_limit <= 0:
        raise RigConfigError(
            f'{source}: amplifier.supply_voltage = {rig.amplifier.supply_voltage:g} V cannot '
            f'hold the bias voltage R*i0 = {em.resistance * em.bias_current:g} V; raise it')
    if p.J_x * p.J_z <= p.J_xz ** 2:
        raise RigConfigError(f'{source}: platform.J_xz = {p.J_xz:g} kg*m^2 makes the inertia '
                             f'matrix singular; need J_xz^2 < J_x*J_z')
    roll = 4 * rig.permanent_magnets.K_z * p.b ** 2 - p.mass * GRAVITY * p.h
    if roll <= 0:
        raise RigConfigError(f'{source}: roll stiffness 4*K_z*b^2 - m*g*h = {roll:g} N*m/rad '
                             f'is not positive; the platform would capsize (lower h or raise b)')


def field_unit(name: str) -> str:
    """The SI unit of the rig field ``name`` (``section.key``, e.g. ``platform.mass``).

    Raises
    ------
    RigConfigError
        For a name that is not a field of the schema (listing the sections' fields).
    """
    sec, _, key = name.partition('.')
    if sec not in _SCHEMA or key not in _SCHEMA[sec]:
        known = sec if sec in _SCHEMA else None
        hint = (f'{sec} has {", ".join(_SCHEMA[sec])}' if known else
                f'sections: {", ".join(_SCHEMA)}')
        raise RigConfigError(f'rig field {name!r} does not exist; write section.key ({hint})')
    return _SCHEMA[sec][key][0]


def perturbed(rig: Rig, values: Mapping[str, float], name: str | None = None) -> Rig:
    """``rig`` with some fields replaced: ``values`` maps ``section.key`` to a value in SI
    units, checked as a rig file's would be (ranges and the constraints between fields).
    The PM map and the I/O wiring are kept."""
    where = name or f'{rig.name} (perturbed)'
    changes: dict[str, dict[str, float]] = {}
    for field_name, value in values.items():
        field_unit(field_name)
        sec, _, key = field_name.partition('.')
        spec = _SCHEMA[sec][key]
        v = _to_si(f'{where}: {field_name}', float(value), spec[0], False)
        if spec[4]:
            v = int(round(v))
        _check_range(f'{where}: {field_name}', v, spec)
        changes.setdefault(sec, {})[key] = v
    out = replace(rig, name=name or rig.name,
                  **{sec: replace(getattr(rig, sec), **kv) for sec, kv in changes.items()})
    _check_cross(out, where)
    return out


def load_rig(path: str | Path | None = None) -> Rig:
    """Load and validate a rig YAML file (default: the shipped ``config/rig.yaml``)."""
    from .files import read_yaml
    path = Path(path) if path is not None else default_rig_path()
    data, _ = read_yaml(path, RigConfigError, 'rig file')
    return rig_from_dict(data, str(path))
