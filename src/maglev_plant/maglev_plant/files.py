"""Reading the project's YAML files with domain errors (no ROS)."""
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
