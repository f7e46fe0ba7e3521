"""The hardware driver is a managed node (issue 16): nothing opens, and nothing drives the
amplifiers, unless its transitions are asked for (maglev_tools.run.lifecycle, as
`ros2 lifecycle set` does)."""
from __future__ import annotations

import socket
import subprocess
import sys

from rigprocs import free_udp_port, fresh_env, start, stop, udp_socket_state, wait_for

from maglev_plant.protocol import MeasurementFrame, decode_command, encode_measurement
from maglev_tools.run.plan import find_executable

NODE = '/maglev/hardware_driver'


def _lifecycle(env, *transitions: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'maglev_tools.run.lifecycle', NODE, *transitions],
                          env=env, capture_output=True, text=True, timeout=120)


def _driver(tmp_path, env, *params: str):
    board_port, local_port = free_udp_port(), free_udp_port()
    log = tmp_path / 'driver.log'
    proc = start([str(find_executable('maglev_plant', 'hardware_driver')), '--ros-args',
                  '-p', f'local_address:=127.0.0.1:{local_port}',
                  '-p', f'board_address:=127.0.0.1:{board_port}',
                  *[a for p in params for a in ('-p', p)]], env, log)
    wait_for(lambda: 'hardware_driver:' in log.read_text(), 60, what='driver start')
    return proc, log, board_port, local_port


def test_configure_fails_without_the_board_and_says_why(tmp_path):
    env = fresh_env()
    proc, log, board_port, local_port = _driver(tmp_path, env, 'handshake_timeout:=0.5')
    try:
        assert udp_socket_state(local_port) is None        # unconfigured: no socket
        res = _lifecycle(env, 'configure')
        assert res.returncode == 1
        assert f'{NODE}: configure refused; it is unconfigured' in res.stderr, res.stderr
        wait_for(lambda: 'configure failed: no valid measurement frame' in log.read_text(), 10)
        assert udp_socket_state(local_port) is None        # closed again
    finally:
        assert stop(proc) == 0


def test_the_transitions_open_enable_disable_and_close(tmp_path):
    env = fresh_env()
    proc, log, board_port, local_port = _driver(tmp_path, env, 'warmup_samples:=0')
    board = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    board.bind(('127.0.0.1', board_port))
    board.settimeout(10.0)
    try:
        helper = subprocess.Popen([sys.executable, '-m', 'maglev_tools.run.lifecycle', NODE,
                                   'configure'], env=env, stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True)
        wait_for(lambda: udp_socket_state(local_port) is not None, 60, interval=0.01,
                 what='configure binding the socket')
        board.sendto(encode_measurement(MeasurementFrame(0, 0, (0,) * 6)),
                     ('127.0.0.1', local_port))            # the board's side of the handshake
        out, _ = helper.communicate(timeout=60)
        assert helper.returncode == 0, out
        assert 'configured: the board at' in log.read_text()
        assert 'ENABLED' not in log.read_text()             # inactive: amplifiers off
        res = _lifecycle(env, 'activate')
        assert res.returncode == 0, res.stderr
        wait_for(lambda: 'active: amplifiers ENABLED' in log.read_text(), 10)
        res = _lifecycle(env, 'deactivate')                 # the safe frame goes out at once
        assert res.returncode == 0, res.stderr
        frame = decode_command(board.recv(4096))
        assert not frame.enable and (frame.dv_a, frame.dv_b) == (0.0, 0.0)
        res = _lifecycle(env, 'cleanup')
        assert res.returncode == 0, res.stderr
        assert udp_socket_state(local_port) is None
        res = _lifecycle(env, 'activate')                   # not from unconfigured
        assert res.returncode == 1 and 'activate refused' in res.stderr
    finally:
        board.close()
        assert stop(proc) == 0
