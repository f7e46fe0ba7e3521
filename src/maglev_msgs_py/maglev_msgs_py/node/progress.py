"""The plant side's progress, for the bring-up (a small file; no ROS, no log parsing).

The plant simulator and the hardware driver write the number of the newest sample they
published to ``progress_file`` once a second of samples; `maglev run` reads it for its
progress bar and to notice a plant side that stopped producing while its process lives.
"""
from __future__ import annotations

import os
from pathlib import Path


def write_progress(path: str | Path, sample: int) -> None:
    """Replace ``path``'s content with ``sample`` (atomic: a reader never sees half)."""
    tmp = f'{path}.tmp'
    with open(tmp, 'w') as fh:
        fh.write(f'{int(sample)}\n')
    os.replace(tmp, path)


def read_progress(path: str | Path) -> int:
    """The sample last written to ``path``; 0 if there is none yet."""
    try:
        return int(Path(path).read_text().strip() or 0)
    except (OSError, ValueError):
        return 0
