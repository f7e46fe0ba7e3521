"""Stop one node of a running `maglev run` for a while (SIGSTOP, then SIGCONT): a real
stall of one loop process, for the fault tests and `make bench`'s ``stalls`` row. No ROS."""
from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import yaml

from maglev_msgs_py.node.progress import read_progress

from .graph import PROGRESS_FILE

AFTER_SAMPLE = 3000         # stop once the plant side has published this sample (settled)


class PauseError(RuntimeError):
    """The run never reached the sample at which its process was to be stopped."""


def pause_node(run_dir: Path, node: str, seconds: float, after_sample: int = AFTER_SAMPLE,
               timeout: float = 180.0, alive=lambda: True) -> None:
    """Stop ``node`` of the run in ``run_dir`` (its pid from ``pids.yaml``) for ``seconds``
    once the plant side's progress file shows ``after_sample``, then let it go on.
    ``alive()`` false (the run ended) gives up early."""
    pids, progress = run_dir / 'pids.yaml', run_dir / PROGRESS_FILE
    deadline = time.monotonic() + timeout
    while not (pids.exists() and read_progress(progress) >= after_sample):
        if time.monotonic() > deadline or not alive():
            raise PauseError(f'{run_dir}: sample {after_sample} not reached in {timeout:g} s '
                             f'(progress {read_progress(progress)})')
        time.sleep(0.01)
    pid = yaml.safe_load(pids.read_text())[node]
    os.kill(pid, signal.SIGSTOP)
    try:
        time.sleep(seconds)                 # the length of the stall, not a wait for anything
    finally:
        os.kill(pid, signal.SIGCONT)
