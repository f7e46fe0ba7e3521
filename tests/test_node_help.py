"""Nodes behave like ROS executables: ``--help`` prints the node's parameters (type,
default, range, description) and exits 0 without spinning or writing anything."""
from __future__ import annotations

import subprocess

import pytest
from rigprocs import fresh_env

from maglev_tools.run.plan import find_executable


@pytest.mark.parametrize('package, executable, args, expect', [
    ('maglev_plant', 'plant_sim', (), 'watchdog_periods (integer) = 100, 1..'),
    ('maglev_plant', 'hardware_driver', ('--ros-args', '-p', 'local_address:=127.0.0.1:0'),
     'handshake_timeout (double) = 5.0'),
    ('maglev_controller', 'observer', (), 'pin_publishers (bool) = True'),
    ('maglev_controller', 'controller', (), 'horizon_samples (integer) = 300'),
    ('maglev_tools', 'injector', (), 'scenario'),
    ('maglev_tools', 'recorder', (), 'flush_interval (double) = 0.5, 0.01..60'),
    ('maglev_tools', 'viewer', (), 'rate_hz (double) = 50.0, 1..1000'),
    ('maglev_tools', 'container', ('observer', 'controller'), 'controller: parameters'),
])
def test_help_prints_the_parameters_and_exits(tmp_path, package, executable, args, expect):
    res = subprocess.run([str(find_executable(package, executable)), '--help', *args],
                         env=fresh_env(), cwd=tmp_path, capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert 'parameters (set with --ros-args -p NAME:=VALUE' in res.stdout
    assert expect in res.stdout, res.stdout
    assert list(tmp_path.iterdir()) == []               # nothing written


def test_a_reused_recorder_parameter_file_gives_a_clear_error(tmp_path):
    """The README suggests a run's params files for nodes started by hand; the recorder's
    names the run's bag, which exists: a clear error, exit 2, not a traceback."""
    bag = tmp_path / 'bag'
    bag.mkdir()
    params = tmp_path / 'recorder.yaml'
    params.write_text(f'/**:\n  ros__parameters:\n    output: {bag}\n')
    res = subprocess.run([str(find_executable('maglev_tools', 'recorder')), '--ros-args',
                          '--params-file', str(params)], env=fresh_env(), capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    assert f'bag folder {bag} exists already' in res.stdout + res.stderr
    assert 'Traceback' not in res.stdout + res.stderr
