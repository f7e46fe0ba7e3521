"""Designed gains kept by everything that determines them (no rclpy).

A run designs its gains from the rig and the pole set (:func:`maglev_controller.design.design`,
~0.7 s of pole placement plus ~0.5 s of scipy imports here). The result depends only on
the rig file's contents, the pole set, the design code and scipy's version, so
:func:`write_designed_gains` keeps each design under a key of those and copies it on the
next run that asks for the same. A cached file is checked against the rig (its digest
and name) and the poles before it is used; anything unreadable is designed again.

The folder is ``$MAGLEV_GAIN_CACHE`` if set (``off``: no cache), else
``$XDG_CACHE_HOME/maglev/gains`` (default ``~/.cache/maglev/gains``). A folder that
cannot be written only means no cache.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from importlib import metadata
from importlib.util import find_spec
from pathlib import Path

from maglev_plant.rig import Rig

from .design import PoleSet

ENV = 'MAGLEV_GAIN_CACHE'
OFF = ('off', 'none', '0')


def cache_dir(env: dict[str, str] | None = None) -> Path | None:
    """The cache folder, or None when switched off (``MAGLEV_GAIN_CACHE=off``)."""
    env = os.environ if env is None else env
    text = env.get(ENV)
    if text is not None:
        return None if text.strip().lower() in OFF + ('',) else Path(text).expanduser()
    base = env.get('XDG_CACHE_HOME') or str(Path.home() / '.cache')
    return Path(base) / 'maglev' / 'gains'


def _code() -> bytes:
    """What the design's result depends on besides its inputs: the source of the design
    and of the linear model, and scipy's version."""
    parts = []
    for module in ('maglev_controller.design', 'maglev_plant.linear'):
        parts.append(Path(find_spec(module).origin).read_bytes())
    parts.append(metadata.version('scipy').encode())
    return b'\0'.join(parts)


def key(rig: Rig, poles: PoleSet) -> str:
    """SHA-256 of the rig file's contents, the exact poles and :func:`_code`."""
    blob = json.dumps({'rig': rig.to_file_dict(),
                       'pm_map': rig.pm_map.to_dict() if rig.pm_map is not None else None,
                       'poles': {k: [repr(complex(p)) for p in getattr(poles, k)]
                                 for k in ('controller', 'delay', 'observer')}},
                      sort_keys=True, default=repr).encode()
    return hashlib.sha256(blob + b'\0' + _code()).hexdigest()


def _usable(text: str, rig: Rig, poles: PoleSet, origin: str) -> bool:
    import yaml

    from .gains import GainsError, gains_from_dict
    try:
        data = yaml.safe_load(text)
        gains_from_dict(data, origin, rig)          # the rig's digest, shapes, rate
    except (GainsError, yaml.YAMLError, TypeError, AttributeError, KeyError, ValueError):
        return False
    return data.get('rig_name') == rig.name and data.get('poles_rad_s') == poles.to_dict()


def write_designed_gains(rig: Rig, poles: PoleSet, path: str | Path,
                         folder: Path | None | str = 'default') -> bool:
    """Write the gains of ``design(rig, poles)`` to ``path``; from the cache ``folder``
    (default :func:`cache_dir`) when this design was made before. True on a cache hit.

    Raises
    ------
    DesignError
        As :func:`~maglev_controller.design.design` (nothing is cached then).
    """
    folder = cache_dir() if folder == 'default' else (Path(folder) if folder else None)
    entry = folder / f'{key(rig, poles)}.yaml' if folder is not None else None
    if entry is not None:
        try:
            text = entry.read_text()
        except OSError:
            text = ''
        if text and _usable(text, rig, poles, str(entry)):
            Path(path).write_text(text)
            return True
    from .design import design
    from .gains import write_gains
    write_gains(design(rig, poles), path)
    if entry is not None:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=folder, suffix='.tmp')
            with os.fdopen(fd, 'w') as fh:
                fh.write(Path(path).read_text())
            os.replace(tmp, entry)          # whole or not at all, for a run beside us
        except OSError:
            pass
    return False
