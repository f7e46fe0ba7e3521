"""Control-path faults in realtime: the controller killed, the observer hung. The plant's
watchdog must trip within its configured periods and drive zero voltage; `maglev run`
names the node and stops the rest; the bag is finalized."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest
import yaml
from rigprocs import fresh_env, wait_for

from maglev_msgs_py import contract as c
from maglev_tools.bag.read import read_bag

PERIODS = 200     # longer than the stalls of a busy machine (tens of ms)
HORIZON = 100     # shorter than the watchdog: it decides when the trip comes

pytestmark = pytest.mark.realtime     # tests/conftest.py: skipped on a slow host


def _realtime_run(out) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, '-m', 'maglev_tools.cli', 'run', '--mode', 'realtime', '--duration',
         '20', '--out', str(out), '--quiet', '--param',
         f'plant_sim.watchdog_periods={PERIODS}', '--param',
         f'controller.horizon_samples={HORIZON}'], env=fresh_env(),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _fault_mid_run(out, node: str, sig) -> tuple[int, str, str]:
    proc = _realtime_run(out)
    try:
        log = out / 'logs' / 'plant_sim.log'
        wait_for(lambda: (out / 'pids.yaml').exists() and log.exists()
                 and 'progress 1000' in log.read_text(), 120, what='one second of realtime')
        os.kill(yaml.safe_load((out / 'pids.yaml').read_text())[node], sig)
        stdout, stderr = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, stdout, stderr


def _trip(bag) -> tuple[int, dict]:
    plant = [d for d in bag.diagnostics if d['name'] == 'maglev/plant_sim']
    tripped = [d for d in plant if d['level'] == 2 and 'watchdog tripped' in d['message']]
    assert tripped, [d['message'] for d in plant]
    tick = int(re.search(r'tripped at tick (\d+)', tripped[0]['values']['watchdog'])[1])
    return tick, tripped[0]


def _check_safe_state(out) -> None:
    """The run's bag: the watchdog tripped on time, recorded past it, finalized."""
    bag = read_bag(out / 'bag', decode='fast')
    tick, trip = _trip(bag)
    newest = int(trip['values']['newest_command_sample'])   # what the plant had
    # hold: the command answering sample k-1 applies during tick k; the watchdog trips
    # once the newest is PERIODS old: at tick newest + 1 + PERIODS exactly
    assert tick == newest + 1 + PERIODS
    cmd = bag.columns[c.COMMAND.name]
    assert newest in cmd.stamp_ns // 1_000_000                # the recorder saw it too
    meas = np.sort(bag.columns[c.MEASUREMENT.name].stamp_ns) // 1_000_000
    assert meas.max() > tick                   # recorded past the trip: the bag is finalized
    assert (bag.path / 'metadata.yaml').exists()


@pytest.mark.timeout(300)
def test_controller_killed_trips_the_watchdog(tmp_path):
    out = tmp_path / 'run'
    rc, stdout, stderr = _fault_mid_run(out, 'controller', signal.SIGKILL)
    assert rc == 1
    assert 'node controller failed (killed by SIGKILL)' in stderr
    _check_safe_state(out)
    assert 'ERROR maglev/plant_sim: watchdog tripped: zero voltage' in stdout


@pytest.mark.timeout(300)
def test_observer_hung_trips_the_watchdog_and_is_named(tmp_path):
    out = tmp_path / 'run'
    rc, stdout, stderr = _fault_mid_run(out, 'observer', signal.SIGSTOP)
    assert rc == 1
    assert 'node plant_sim failed (exit code 4: watchdog tripped' in stderr
    assert 'node observer was not running (stopped, state T)' in stderr
    _check_safe_state(out)
    codes = {n: p for n, p in yaml.safe_load((out / 'pids.yaml').read_text()).items()}
    for pid in codes.values():                 # nothing left behind, not even the stopped one
        assert not os.path.exists(f'/proc/{pid}') or \
            open(f'/proc/{pid}/stat').read().split()[2] == 'Z'
