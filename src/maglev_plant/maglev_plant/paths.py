"""Where the shipped data files (rig, poles, scenarios, sweep specs, launch) live.

Installed packages look in ``<prefix>/share/<package>/`` through the ament index (what ROS
users expect); a source checkout falls back to the package folder next to the module.
"""
from __future__ import annotations

from pathlib import Path


def share_path(package: str, *parts: str) -> Path:
    """Path of a data file of ``package``, e.g.
    ``share_path('maglev_plant', 'config', 'rig.yaml')``."""
    try:
        from ament_index_python.packages import get_package_share_directory
        candidate = Path(get_package_share_directory(package)).joinpath(*parts)
        if candidate.exists():
            return candidate
    except Exception:  # no ament index (plain Python use): fall back to the source tree
        pass
    import importlib.util
    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        raise FileNotFoundError(f'package {package!r} is not importable')
    return Path(spec.origin).resolve().parent.parent.joinpath(*parts)


def shipped_yaml(name_or_path: str | Path, package: str, folder: str, what: str,
                 error: type[Exception]) -> Path:
    """A YAML file a package ships by its name (``step100`` in ``scenarios/``) or a path to
    one; ``error`` names the shipped ones when it is neither."""
    p = Path(name_or_path)
    if p.suffix in ('.yaml', '.yml') or p.exists():
        return p
    where = share_path(package, folder)
    shipped = where / f'{name_or_path}.yaml'
    if shipped.exists():
        return shipped
    names = ', '.join(sorted(f.stem for f in where.glob('*.yaml')))
    raise error(f'no {what} {str(name_or_path)!r}: give a YAML path or one of {names}')
