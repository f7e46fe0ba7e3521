"""Helpers for tests that start real node processes (localhost discovery, own domain)."""
from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# 110..232, clear of the default 42, from a per-session start, wrapping around: Fast DDS
# cannot compute its ports above domain 232 (a suite with more graphs than that ran into it)
_FIRST_DOMAIN, _LAST_DOMAIN = 110, 232
_domains = (_FIRST_DOMAIN + (i % (_LAST_DOMAIN - _FIRST_DOMAIN + 1))
            for i in itertools.count((os.getpid() % 40) * 2))


def fresh_env() -> dict[str, str]:
    """Environment for one test's graph: its own ROS_DOMAIN_ID, discovery on localhost."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(next(_domains))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    return env


def maglev(*args: str, env: dict[str, str], timeout: float = 300.0,
           cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run the `maglev` command to completion."""
    return subprocess.run([sys.executable, '-m', 'maglev_tools.cli', *args], env=env,
                          cwd=cwd, capture_output=True, text=True, timeout=timeout)


def start(cmd: list[str], env: dict[str, str], log: Path) -> subprocess.Popen:
    fh = open(log, 'wb')
    return subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)


def start_script(log: Path, code: str, env: dict[str, str] | None = None,
                 timeout: float = 60.0) -> subprocess.Popen:
    """``python -c code`` in a session of its own, output to ``log``, once it has printed
    'ready' (its handlers are installed by then)."""
    with open(log, 'wb') as fh:
        proc = subprocess.Popen([sys.executable, '-c', code], stdout=fh,
                                stderr=subprocess.STDOUT, env=env, start_new_session=True)
    wait_for(lambda: 'ready' in log.read_text() or proc.poll() is not None, timeout,
             interval=0.02, what=f'{log.name}: ready')
    assert proc.poll() is None, log.read_text()
    return proc


def wait_for(predicate, timeout: float, interval: float = 0.1, what: str = 'condition'):
    """Poll ``predicate`` until it returns a truthy value (no fixed sleeps)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    raise TimeoutError(f'{what} not reached within {timeout} s')


def stop(proc: subprocess.Popen, sig=signal.SIGINT, timeout: float = 20.0) -> int:
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise


# UDP ports for the board's side: below the ports Fast DDS computes for the domains the
# project uses (7400 + 250·domain + offsets: domain 42 and up from 17900). An ephemeral port
# (the kernel's choice, 32768 and up) can be one that a participant of a test's domain
# announces itself to: a board socket there once received a 500-byte discovery datagram.
def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that is free right now, clear of the DDS ports
    (:func:`maglev_msgs_py.discovery.free_udp_port`)."""
    from maglev_msgs_py.discovery import free_udp_port as free
    return free()


def udp_socket_state(port: int) -> tuple[int, int] | None:
    """(bytes queued, datagrams dropped) of the UDP socket bound to 127.0.0.1:port, from
    /proc/net/udp; None if there is none."""
    want = f'0100007F:{port:04X}'
    for line in open('/proc/net/udp').read().splitlines()[1:]:
        f = line.split()
        if f[1] == want:
            return int(f[4].split(':')[1], 16), int(f[-1])
    return None


def start_driver(log: Path, env: dict[str, str] | None = None, *params: str,
                 first_seq: int = 0, activate: bool = False):
    """A running, configured hardware_driver on free ports: (process, the board's socket,
    driver port). Configured as `maglev run` does it (maglev_tools.run.lifecycle), with the
    board's side of the handshake played here: one valid frame numbered ``first_seq`` once
    the driver's socket is bound, which is then its first sample. The board's socket stays
    bound from before the driver starts until the caller closes it (bound again later, its
    port was once taken in between: EADDRINUSE). ``params``: more ``NAME:=VALUE``
    parameters; ``activate``: also enable the amplifiers."""
    import socket

    from maglev_plant.protocol import MeasurementFrame, encode_measurement
    from maglev_tools.run.plan import find_executable
    env = env or fresh_env()
    board = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    board.bind(('127.0.0.1', free_udp_port()))
    board_port, local_port = board.getsockname()[1], free_udp_port()
    proc = start([str(find_executable('maglev_plant', 'hardware_driver')), '--ros-args',
                  '-p', f'local_address:=127.0.0.1:{local_port}',
                  '-p', f'board_address:=127.0.0.1:{board_port}',
                  *[a for p in params for a in ('-p', p)]], env, log)
    wait_for(lambda: 'hardware_driver:' in log.read_text(), 60, what='driver start')
    helper = subprocess.Popen([sys.executable, '-m', 'maglev_tools.run.lifecycle',
                               '/maglev/hardware_driver', 'configure',
                               *(['activate'] if activate else [])], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wait_for(lambda: udp_socket_state(local_port) is not None or helper.poll() is not None,
             60, interval=0.01, what='the driver binding its socket (configure)')
    board.sendto(encode_measurement(MeasurementFrame(first_seq, first_seq * 10**6, (0,) * 6)),
                 ('127.0.0.1', local_port))
    out, _ = helper.communicate(timeout=60)
    assert helper.returncode == 0, out
    return proc, board, local_port


def ran_through(rc: int, stdout: str) -> bool:
    """A realtime `maglev run` in which no node failed: exit 0, or exit 3 (INCOMPLETE) for a
    record whose only fault is the simulator's own overruns (the machine stalled it; the
    bag is otherwise complete)."""
    if rc == 0:
        return True
    record = [line for line in stdout.splitlines() if 'record ....' in line]
    return (rc == 3 and len(record) == 1
            and record[0].split('INCOMPLETE: ', 1)[-1].startswith('the simulator paused')
            and ';' not in record[0])
