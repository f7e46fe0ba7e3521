"""Stopping one node of a run for a while (maglev_tools.run.pause; no ROS): on a stand-in
process, with a run folder's pids.yaml and progress file."""
import subprocess
import sys
import threading
import time

import pytest
import yaml

from maglev_msgs_py.node.progress import ProgressWriter
from maglev_tools.run.graph import PROGRESS_FILE
from maglev_tools.run.hang import state
from maglev_tools.run.pause import PauseError, pause_node


def _poll(cond, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.005)
    return True


def test_the_node_is_stopped_once_the_sample_is_reached_then_goes_on(tmp_path):
    proc = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])
    try:
        (tmp_path / 'pids.yaml').write_text(yaml.safe_dump({'observer': proc.pid}))
        progress = ProgressWriter(tmp_path / PROGRESS_FILE)
        pausing = threading.Thread(target=pause_node, args=(tmp_path, 'observer', 0.5),
                                   kwargs={'after_sample': 3000})
        pausing.start()
        progress.write(2000)
        assert _poll(lambda: not pausing.is_alive(), 0.2) is False    # not yet: sample 2000
        assert state(proc.pid) != 'T'
        progress.write(3000)
        assert _poll(lambda: state(proc.pid) == 'T')                  # stopped
        pausing.join(10)
        assert not pausing.is_alive() and state(proc.pid) != 'T'       # and going on
    finally:
        proc.kill()
        proc.wait()


def test_a_run_that_ends_first_gives_up(tmp_path):
    with pytest.raises(PauseError, match='sample 3000 not reached'):
        pause_node(tmp_path, 'observer', 0.1, alive=lambda: False)
