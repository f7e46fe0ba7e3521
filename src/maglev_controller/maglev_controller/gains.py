"""Gains file: what the design writes and the observer/controller nodes load."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from maglev_plant.rig import Rig

if TYPE_CHECKING:
    from .design import Design

FORMAT = 'maglev-gains/1'


class GainsError(ValueError):
    """A gains file is malformed or belongs to another rig or rate."""


@dataclass(frozen=True)
class Gains:
    """Controller and observer matrices for one rig at one loop rate."""

    rate_hz: float
    dv_limit: float         # V, saturation of each differential command
    K: np.ndarray           # (2, 10): u = −K·[z(8); d(2)]
    Phi: np.ndarray         # (4, 4) observer's mechanical model [ẏ, y]
    G0: np.ndarray          # (4, 2) weight of the measured Δi[k-1]
    G1: np.ndarray          # (4, 2) weight of the measured Δi[k]
    C: np.ndarray           # (2, 4) positions
    L: np.ndarray           # (4, 2) current-form observer gain
    rig_digest: str
    rig_name: str

    @property
    def period(self) -> float:
        return 1.0 / self.rate_hz


def _matrix(data: Any, key: str, shape: tuple[int, int], source: str) -> np.ndarray:
    try:
        arr = np.asarray(data[key], dtype=float)
    except (KeyError, TypeError, ValueError):
        raise GainsError(f'{source}: {key} is missing or not a numeric matrix') from None
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise GainsError(f'{source}: {key} must be a finite {shape[0]}x{shape[1]} matrix, '
                         f'got shape {arr.shape}')
    return arr


def gains_from_dict(data: Any, source: str = '<dict>', rig: Rig | None = None) -> Gains:
    """Validate a gains mapping; with ``rig`` also check it was designed for that rig."""
    if not isinstance(data, dict) or data.get('format') != FORMAT:
        raise GainsError(f'{source}: not a gains file (expected format: {FORMAT}); '
                         f'write one with `maglev design --out FILE`')
    obs = data.get('observer')
    if not isinstance(obs, dict):
        raise GainsError(f'{source}: observer section is missing')
    try:
        rate, lim = float(data['rate_hz']), float(data['dv_limit'])
    except (KeyError, TypeError, ValueError):
        raise GainsError(f'{source}: rate_hz and dv_limit must be numbers') from None
    g = Gains(rate_hz=rate, dv_limit=lim, K=_matrix(data, 'K', (2, 10), source),
              Phi=_matrix(obs, 'Phi', (4, 4), source), G0=_matrix(obs, 'G0', (4, 2), source),
              G1=_matrix(obs, 'G1', (4, 2), source), C=_matrix(obs, 'C', (2, 4), source),
              L=_matrix(obs, 'L', (4, 2), source),
              rig_digest=str(data.get('rig_digest', '')), rig_name=str(data.get('rig_name', '')))
    if rig is not None:
        check_rig(g, rig, source)
    return g


def check_rig(g: Gains, rig: Rig, source: str = 'gains') -> None:
    """Refuse gains designed for another rig (hash of the physical parameters) or rate."""
    if not np.isclose(g.rate_hz, rig.loop.rate):
        raise GainsError(f'{source}: designed at {g.rate_hz:g} Hz but the rig loop rate is '
                         f'{rig.loop.rate:g} Hz; design again with --rate {rig.loop.rate:g}')
    if g.rig_digest != rig.digest():
        raise GainsError(f'{source}: designed for rig {g.rig_name!r} (digest '
                         f'{g.rig_digest[:12]}), not for {rig.name!r} ({rig.digest()[:12]}); '
                         f'run `maglev design --rig <your rig> --out FILE` again')


def load_gains(path: str | Path, rig: Rig | None = None) -> Gains:
    from maglev_plant.files import read_yaml
    data, _ = read_yaml(path, GainsError, 'gains file')
    return gains_from_dict(data, str(path), rig)


def gains_of(design) -> Gains:
    """Gains straight from a :class:`~maglev_controller.design.Design` (no file)."""
    return gains_from_dict(gains_to_dict(design), '<design>', design.rig)


def gains_to_dict(d: Design) -> dict[str, Any]:
    """Everything the observer and controller nodes need, plus provenance."""
    dm = d.model
    return {
        'format': FORMAT,
        'rig_name': d.rig.name,
        'rig_digest': d.rig.digest(),
        'rate_hz': 1.0 / dm.period,
        'dv_limit': d.rig.dv_limit,
        'poles_rad_s': d.poles.to_dict(),
        'state_order': ['di_a', 'di_b', 'vy_a', 'vy_b', 'q_a', 'q_b', 'y_a', 'y_b',
                        'd_a', 'd_b'],
        'K': d.K.tolist(),
        'observer': {'Phi': dm.Phi_m.tolist(), 'G0': dm.G0_m.tolist(),
                     'G1': dm.G1_m.tolist(), 'C': dm.C_m.tolist(), 'L': d.L.tolist(),
                     'state_order': ['vy_a', 'vy_b', 'y_a', 'y_b'],
                     'input_order': ['di_a', 'di_b'], 'output_order': ['y_a', 'y_b']},
        'predicted_offset_per_newton_m': d.report.get('offset_per_newton_m'),
    }


def write_gains(d: Design, path: str | Path) -> None:
    """The gains file of design ``d`` at ``path`` (what :func:`load_gains` reads)."""
    Path(path).write_text(yaml.safe_dump(gains_to_dict(d), sort_keys=False))
