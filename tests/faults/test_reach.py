"""Reach: what the bring-up gives its children, and the injector's load limits."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import yaml
from rigprocs import fresh_env, start, wait_for

from maglev_plant.scenario import LoadLimiter
from maglev_tools.analysis.completeness import EXIT_INCOMPLETE
from maglev_tools.run.env import RT_PRIORITY, can_realtime, child_env
from maglev_tools.run.plan import find_executable


def _environ(pid: int) -> dict[str, str]:
    raw = open(f'/proc/{pid}/environ', 'rb').read().split(b'\0')
    return dict(x.decode(errors='replace').split('=', 1) for x in raw if b'=' in x)


def _scheduling(pid: int) -> tuple[int, int]:
    """Policy and priority of the process's main thread (its spin thread)."""
    return os.sched_getscheduler(pid), os.sched_getparam(pid).sched_priority


def _other_threads(pid: int) -> dict[str, tuple[int, int]]:
    """Policy and priority of the threads rtsched leaves at normal priority."""
    from maglev_msgs_py.node.rtsched import threads
    return {name: _scheduling(tid) for tid, name in threads(pid).items()
            if name.startswith(('dds.asyn', 'dds.udp', 'dds.shm.wdog'))}


def test_children_run_localhost_only_in_the_run_domain(tmp_path):
    """Even when the user's shell says SUBNET, every node of a run gets LOCALHOST (no
    --network), and the domain id of the shell. Where permitted, the loop's processes run
    their spin threads at SCHED_FIFO RT_PRIORITY, the recorder too in lockstep (below them
    in realtime: env.fifo_priority), and leave DDS's discovery threads at normal priority."""
    env = fresh_env()
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'    # the bring-up itself opens no DDS
    out = tmp_path / 'run'
    proc = subprocess.Popen([sys.executable, '-m', 'maglev_tools.cli', 'run', '--duration', '30',
                             '--out', str(out), '--quiet'], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        pids = wait_for(lambda: (out / 'pids.yaml').exists()
                        and yaml.safe_load((out / 'pids.yaml').read_text()), 120,
                        what='the nodes')
        seen = {name: _environ(pid) for name, pid in pids.items()}
        want = ({'recorder': (os.SCHED_FIFO, RT_PRIORITY),      # lockstep: the loop's
                 **{n: (os.SCHED_FIFO, RT_PRIORITY) for n in
                    ('observer', 'controller', 'injector', 'plant_sim')}}
                if can_realtime() else {})
        # each node enters real time once it is built (rtsched): wait for all of them
        sched = wait_for(lambda: (s := {n: _scheduling(p) for n, p in pids.items()}) == want
                         and s, 120, what='the loop at its priority') if want else \
            {n: _scheduling(p) for n, p in pids.items()}
        others = {n: _other_threads(p) for n, p in pids.items()}
    finally:
        proc.send_signal(2)
        _, stderr = proc.communicate(timeout=60)
    assert set(seen) == {'recorder', 'observer', 'controller', 'injector', 'plant_sim'}
    for name, e in seen.items():
        assert e['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST', name
        assert e['ROS_DOMAIN_ID'] == env['ROS_DOMAIN_ID'], name
    if can_realtime():
        assert sched == want
        for name, threads in others.items():   # discovery, DDS's sender: normal priority
            assert threads and set(threads.values()) == {(os.SCHED_OTHER, 0)}, (name, threads)
    else:
        assert {s[0] for s in sched.values()} == {os.SCHED_OTHER}
    # stopped by us before the scenario's end: the record ends early, so the run says
    # INCOMPLETE (exit 3), not a failed node (exit 1)
    assert proc.returncode == EXIT_INCOMPLETE, stderr


def test_network_is_an_explicit_opt_in(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')   # as env.sh sets it
    assert child_env()['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert child_env(network=True)['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SYSTEM_DEFAULT')  # the user's choice
    assert child_env(network=True)['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'
    assert child_env()['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'


def test_a_node_started_by_hand_defaults_to_localhost(tmp_path):
    """`ros2 run` without env.sh: the nodes' main() sets LOCALHOST unless the user set it."""
    import os

    from maglev_msgs_py.node.runtime import localhost_default
    saved = os.environ.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
    try:
        localhost_default()
        assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    finally:
        if saved is not None:
            os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = saved


@pytest.mark.parametrize('request_n', [1e9, -1e9, float('nan'), float('inf')])
def test_injector_limits_hold_whatever_is_requested(rig, request_n):
    lim = LoadLimiter(rig, rig.period)
    out = np.array([lim([request_n, request_n]) for _ in range(5000)])
    assert np.all(np.abs(out[:, 0]) <= rig.limits.max_force)
    assert np.all(np.abs(out[:, 1]) <= rig.limits.max_torque)
    steps = np.abs(np.diff(np.vstack([[0, 0], out]), axis=0))
    assert np.all(steps[:, 0] <= rig.limits.max_force_rate * rig.period + 1e-9)
    assert np.all(steps[:, 1] <= rig.limits.max_torque_rate * rig.period + 1e-9)


def test_injector_node_refuses_a_scenario_above_the_limit(tmp_path):
    sc = tmp_path / 'big.yaml'
    sc.write_text(yaml.safe_dump({'name': 'big', 'duration': 1.0, 'segments': [
        {'shape': 'step', 'start': 0.1, 'force_y': 1e4}]}))
    log = tmp_path / 'injector.log'
    proc = start([str(find_executable('maglev_tools', 'injector')), '--ros-args', '-p',
                  f'scenario:={sc}'], fresh_env(), log)
    assert proc.wait(60) == 2
    assert 'max_force' in log.read_text()


def test_a_crashing_node_leaves_its_python_stack(monkeypatch):
    """Nodes run with faulthandler on: a SIGSEGV prints the Python stack into the node's log
    (which `maglev run` shows), unless the user set PYTHONFAULTHANDLER themselves."""
    monkeypatch.delenv('PYTHONFAULTHANDLER', raising=False)
    assert child_env()['PYTHONFAULTHANDLER'] == '1'
    monkeypatch.setenv('PYTHONFAULTHANDLER', '')
    assert child_env()['PYTHONFAULTHANDLER'] == ''
