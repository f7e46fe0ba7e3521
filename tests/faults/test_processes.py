"""Processes: the nodes die with the bring-up that started them, and a run refuses a graph
that already has nodes on its topics (whatever the caller's environment says)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest
import yaml
from rigprocs import fresh_env, maglev, start, stop, wait_for

from maglev_tools.run.plan import find_executable


def _alive(pid: int) -> bool:
    try:
        state = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != 'Z'


@pytest.mark.timeout(300)
def test_sigkill_of_maglev_run_takes_every_node_with_it(tmp_path):
    env = fresh_env()
    out = tmp_path / 'run'
    run = subprocess.Popen([sys.executable, '-m', 'maglev_tools.cli', 'run', '--duration', '60',
                            '--out', str(out), '--quiet'], env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
    try:
        log = out / 'logs' / 'plant_sim.log'
        wait_for(lambda: (out / 'pids.yaml').exists() and log.exists()
                 and 'progress 1000' in log.read_text(), 120, what='one simulated second')
        pids = yaml.safe_load((out / 'pids.yaml').read_text())
        run.kill()                                   # no chance to stop anything itself
        run.wait()
        wait_for(lambda: not any(_alive(p) for p in pids.values()), 30,
                 what='every node gone after the bring-up was killed')
    finally:
        if run.poll() is None:
            run.kill()
        for p in yaml.safe_load((out / 'pids.yaml').read_text()).values() \
                if (out / 'pids.yaml').exists() else ():
            if _alive(p):
                os.kill(p, signal.SIGKILL)
    # nothing left to answer the next run on this domain: it runs and its record is complete
    res = maglev('run', '--duration', '1', '--out', str(tmp_path / 'next'), '--quiet', env=env,
                 timeout=240)
    assert res.returncode == 0, res.stdout + res.stderr
    assert 'record ............ complete' in res.stdout


@pytest.mark.timeout(300)
@pytest.mark.parametrize('change', [
    {},                                   # the same environment
    {'TMPDIR': '/var/tmp'},               # environment changes that once got round the guard
    {'ROS_DOMAIN_ID': None},              # (set below: the same domain, written in hex)
])
def test_a_run_refuses_a_graph_that_already_has_nodes_on_its_topics(tmp_path, change):
    env = fresh_env()
    log = tmp_path / 'observer.log'
    squatter = start([str(find_executable('maglev_controller', 'observer')), '--ros-args',
                      '-r', '__ns:=/maglev'], env, log)
    try:
        wait_for(lambda: 'observer: gains' in log.read_text(), 60, what='observer start')
        run_env = {**env, **{k: v for k, v in change.items() if v is not None}}
        if 'ROS_DOMAIN_ID' in change:
            run_env['ROS_DOMAIN_ID'] = hex(int(env['ROS_DOMAIN_ID']))   # rcl: strtoul(base 0)
        out = tmp_path / 'run'
        res = maglev('run', '--duration', '1', '--out', str(out), '--quiet', env=run_env,
                     timeout=120)
    finally:
        stop(squatter)
    if res.returncode == 1:          # the check did not see it in time (a busy machine):
        _refused_by_the_plant(res, out)   # the plant's own check stopped the run instead
        return
    assert res.returncode == 2, res.stdout + res.stderr
    assert 'already has nodes on this run\'s topics' in res.stderr, res.stderr
    assert '/maglev/observer: publishes /maglev/state' in res.stderr
    assert not (out / 'pids.yaml').exists()            # nothing was started


def _refused_by_the_plant(res, out) -> None:
    assert "node plant_sim failed (exit code 7: another graph is on this run's topics" \
        in res.stderr, res.stdout + res.stderr
    plant_log = (out / 'logs' / 'plant_sim.log').read_text()
    assert '/maglev/state: 2 publishers' in plant_log, plant_log
    from maglev_tools.bag.read import read_bag
    assert read_bag(out / 'bag').counts.get('/maglev/measurement', 0) == 0


@pytest.mark.timeout(300)
def test_the_plant_refuses_to_start_the_clock_beside_another_graph(tmp_path):
    """The second layer, for a graph the bring-up's check did not see in time (a busy
    machine; here the check does not look): the plant finds two observers in /maglev once
    its own peers matched, and stops before its first sample (exit code 7). Its look has
    the discovery time a plant started by hand gets (start_grace 1 s; a bring-up gives 0,
    since its check has looked for 1.5 s before any node joined; with 0 the plant did not
    see the observer started by hand in time, once in one try)."""
    env = {**fresh_env(), 'MAGLEV_GRAPH_CHECK_S': '-1'}
    log = tmp_path / 'observer.log'
    squatter = start([str(find_executable('maglev_controller', 'observer')), '--ros-args',
                      '-r', '__ns:=/maglev'], env, log)
    try:
        wait_for(lambda: 'observer: gains' in log.read_text(), 60, what='observer start')
        out = tmp_path / 'run'
        res = maglev('run', '--duration', '1', '--out', str(out), '--quiet',
                     '--param', 'plant_sim.start_grace=1.0', env=env, timeout=180)
    finally:
        stop(squatter)
    assert res.returncode == 1, res.stdout + res.stderr
    _refused_by_the_plant(res, out)


@pytest.mark.timeout(300)
def test_a_driver_that_stops_producing_is_named_and_the_run_ended(tmp_path):
    """The board goes silent (stopped) while the driver lives: the driver publishes
    nothing more, and `maglev run` ends the run naming it instead of waiting for ever."""
    out = tmp_path / 'hw'
    run = subprocess.Popen([sys.executable, '-m', 'maglev_tools.cli', 'run', '--plant',
                            'hardware', '--mode', 'realtime', '--emulator', '--duration', '120',
                            '--out', str(out), '--quiet'], env=fresh_env(),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        progress = out / 'progress'
        wait_for(lambda: (out / 'pids.yaml').exists() and progress.exists()
                 and int(progress.read_text() or 0) >= 2000, 120, what='2 s of samples')
        board = yaml.safe_load((out / 'pids.yaml').read_text())['board_emulator']
        os.kill(board, signal.SIGSTOP)
        stdout, stderr = run.communicate(timeout=120)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    assert run.returncode == 1, stderr
    assert 'node hardware_driver published no sample for' in stderr, stderr
    assert 'while its process lives: ending the run' in stderr
