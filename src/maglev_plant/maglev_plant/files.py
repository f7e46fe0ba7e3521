"""Reading the project's YAML files with domain errors, and writing a rig file (no ROS)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


def read_yaml(path: str | Path, error: type[ValueError], what: str) -> tuple[Any, str]:
    """Parsed content and text of ``path``; ``error`` names the file and the problem."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise error(f'{path}: cannot read the {what} ({exc.strerror})') from None
    try:
        return yaml.safe_load(text), text
    except yaml.YAMLError as exc:
        raise error(f'{path}: not valid YAML: {exc}') from None


def write_rig_file(rig, path: str | Path, header: str = '',
                   overrides: dict[str, dict[str, Any]] | None = None) -> Path:
    """``rig`` as a rig file at ``path`` that stands alone: a tabulated PM map goes beside
    it as ``pm_map.yaml`` (the file names it); ``header`` (comment lines) on top;
    ``overrides`` replace fields (section -> key -> SI value)."""
    path = Path(path)
    d = rig.to_file_dict()
    if rig.pm_map is not None:
        (path.parent / 'pm_map.yaml').write_text(yaml.safe_dump(rig.pm_map.to_dict()))
    for sec, kv in (overrides or {}).items():
        d[sec].update(kv)
    path.write_text(header + yaml.safe_dump(d, sort_keys=False))
    return path
