"""The graph as a ROS user meets it with the real CLI: `ros2 launch`, `ros2 run`.

ros2cli, launch and launch_ros are not on PyPI; ../shared/tools/ros2cli-kit.sh installs
their Jazzy sources into the venv (README, "The real ROS 2 CLI"). Without `ros2` on PATH
these tests are skipped.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys

import pytest
import yaml
from rigprocs import fresh_env, wait_for

ROS2 = shutil.which('ros2')
LAUNCH_ERR = ('no `ros2` on PATH: the real ROS 2 CLI is not installed here '
              '(../shared/tools/ros2cli-kit.sh installs it into the venv)')
pytestmark = pytest.mark.skipif(ROS2 is None, reason=LAUNCH_ERR)


def _launch(out, *args: str, env=None) -> subprocess.Popen:
    """`ros2 launch maglev_tools rig.launch.py ...` in its own process group, with SIGINT
    at its default action (as from a terminal), output to out.log."""
    log = open(f'{out}.log', 'wb')
    return subprocess.Popen(
        [sys.executable, '-c', 'import os, signal, sys; '
         'signal.signal(signal.SIGINT, signal.SIG_DFL); os.execvp(sys.argv[1], sys.argv[1:])',
         ROS2, 'launch', 'maglev_tools', 'rig.launch.py', f'out:={out}', 'priority:=false',
         *args], env=env or fresh_env(), stdout=log, stderr=subprocess.STDOUT,
        start_new_session=True)


def _counts(bag) -> dict[str, int]:
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return {t['topic_metadata']['name']: t['message_count']
            for t in meta['topics_with_message_count']}


def test_show_args_describes_every_argument():
    res = subprocess.run([ROS2, 'launch', 'maglev_tools', 'rig.launch.py', '--show-args'],
                         env=fresh_env(), capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert 'no description given' not in res.stdout
    for name in ('plant', 'mode', 'scenario', 'duration', 'namespace', 'param', 'compose',
                 'enable', 'emulator', 'network', 'priority'):
        assert f"'{name}':" in res.stdout, res.stdout


def test_launch_runs_start_to_end_like_maglev_run(tmp_path):
    """The plant's exit ends the launch: the rest stop in order, the summary is printed,
    exit 0, and the bag holds every sample from the first one."""
    out = tmp_path / 'run'
    proc = _launch(out, 'duration:=2')
    rc = proc.wait(timeout=300)
    text = (tmp_path / 'run.log').read_text()
    assert rc == 0, text
    assert 'record ............ complete' in text, text
    assert 'process has died' not in text and 'Traceback' not in text, text
    for name in ('recorder', 'observer', 'controller', 'injector', 'plant_sim'):
        assert f'[{name}-' in text                       # processes carry their node names
        assert (out / 'logs' / f'{name}.log').stat().st_size > 0
    counts = _counts(out / 'bag')
    assert counts['/maglev/measurement'] == counts['/maglev/command'] == 2000


@pytest.mark.parametrize('signals', [1, 2])
def test_ctrl_c_once_or_twice_every_node_exits_0_and_the_bag_is_intact(tmp_path, signals):
    out = tmp_path / 'run'
    proc = _launch(out, 'duration:=60')
    log = tmp_path / 'run.log'
    wait_for(lambda: 'progress 1000/' in log.read_text(), 240, what='one simulated second')
    for _ in range(signals):                    # the terminal's Ctrl-C: the whole group
        os.killpg(proc.pid, signal.SIGINT)
        if signals > 1:
            wait_for(lambda: 'ctrl-c (SIGINT)' in log.read_text(), 30, what='launch saw it')
    rc = proc.wait(timeout=120)
    text = log.read_text()
    assert rc == 1, text              # stopped before its 60 s: INCOMPLETE (maglev run: 3)
    assert 'ended with exit code 3' in text
    assert text.count('process has finished cleanly') == 5, text
    assert 'process has died' not in text and 'KeyboardInterrupt' not in text, text
    assert 'recorder (publisher sequence numbers): nothing lost' in text, text
    counts = _counts(out / 'bag')
    assert counts['/maglev/measurement'] >= 1000
    assert counts['/maglev/measurement'] - counts['/maglev/command'] in (0, 1)


def test_ros2_run_help_prints_the_parameters(tmp_path):
    res = subprocess.run([ROS2, 'run', 'maglev_plant', 'plant_sim', '--help'], cwd=tmp_path,
                         env=fresh_env(), capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert 'watchdog_periods (integer) = 100' in res.stdout


def _ros2(*args: str, env) -> subprocess.CompletedProcess:
    """A ros2 verb without the daemon (no process left behind), given time to discover."""
    return subprocess.run([ROS2, *args, '--no-daemon', '--spin-time', '5'], env=env,
                          capture_output=True, text=True, timeout=120)


def test_ros2_lifecycle_drives_the_hardware_driver(tmp_path):
    from rigprocs import start_driver, stop
    env = fresh_env()
    proc, board, _ = start_driver(tmp_path / 'driver.log', env)   # configured: inactive
    try:
        got = _ros2('lifecycle', 'get', '/maglev/hardware_driver', env=env)
        assert got.stdout.startswith('inactive'), got.stdout + got.stderr
        assert 'Transitioning successful' in _ros2(
            'lifecycle', 'set', '/maglev/hardware_driver', 'activate', env=env).stdout
        assert _ros2('lifecycle', 'get', '/maglev/hardware_driver',
                     env=env).stdout.startswith('active')
        assert 'amplifiers ENABLED' in (tmp_path / 'driver.log').read_text()
        assert 'Transitioning successful' in _ros2(
            'lifecycle', 'set', '/maglev/hardware_driver', 'deactivate', env=env).stdout
        bad = _ros2('lifecycle', 'set', '/maglev/hardware_driver', 'configure', env=env)
        assert 'Transitioning successful' not in bad.stdout          # not from inactive
        assert proc.poll() is None                                   # and it keeps running
    finally:
        board.close()
        assert stop(proc) == 0


def test_ros2_param_set_a_live_and_a_read_only_parameter(tmp_path):
    from rigprocs import start, stop

    from maglev_tools.run.plan import find_executable
    env = fresh_env()
    log = tmp_path / 'injector.log'
    proc = start([str(find_executable('maglev_tools', 'injector'))], env, log)
    try:
        wait_for(lambda: 'injector: scenario' in log.read_text(), 60, what='injector start')
        ok = _ros2('param', 'set', '/maglev/injector', 'paused', 'true', env=env)
        assert 'Set parameter successful' in ok.stdout, ok.stdout + ok.stderr
        assert _ros2('param', 'get', '/maglev/injector', 'paused',
                     env=env).stdout.strip() == 'Boolean value is: True'
        no = _ros2('param', 'set', '/maglev/injector', 'rig_file', 'x.yaml', env=env)
        assert 'Setting parameter failed' in no.stdout + no.stderr, no.stdout + no.stderr
        desc = _ros2('param', 'describe', '/maglev/injector', 'rig_file', env=env).stdout
        assert 'read-only while running: set at start' in desc and 'Read only: true' in desc
        dump = _ros2('param', 'dump', '/maglev/injector', env=env).stdout
        assert 'paused: true' in dump
    finally:
        assert stop(proc) == 0


def test_launch_brings_up_the_managed_driver_with_the_emulator(tmp_path):
    """The hardware path through launch: the driver starts unconfigured, the lifecycle
    process configures (handshake with the emulator) and activates it, and every process
    ends cleanly. (How well the CPU-bound hardware path keeps time is not judged here.)"""
    out = tmp_path / 'run'
    proc = _launch(out, 'plant:=hardware', 'mode:=realtime', 'emulator:=true', 'duration:=3')
    rc = proc.wait(timeout=300)
    text = (tmp_path / 'run.log').read_text()
    assert rc in (0, 1), text
    assert '/maglev/hardware_driver: configure, activate done' in text, text
    assert text.index('configured: the board at') < text.index('amplifiers ENABLED')
    assert text.count('process has finished cleanly') == 7, text     # 5 nodes, lifecycle, board
    assert 'process has died' not in text and 'Traceback' not in text, text
    assert (out / 'bag' / 'metadata.yaml').exists()
