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


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that is free right now."""
    import socket
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(('127.0.0.1', 0))
    port = s.getsockname()[1]
    s.close()
    return port


def start_driver(log: Path, env: dict[str, str] | None = None, *params: str):
    """A running hardware_driver on free ports: (process, board port, driver port);
    ``params``: more ``NAME:=VALUE`` parameters."""
    from maglev_tools.bringup import find_executable
    board_port, local_port = free_udp_port(), free_udp_port()
    proc = start([str(find_executable('maglev_plant', 'hardware_driver')), '--ros-args',
                  '-p', f'local_address:=127.0.0.1:{local_port}',
                  '-p', f'board_address:=127.0.0.1:{board_port}',
                  *[a for p in params for a in ('-p', p)]], env or fresh_env(), log)
    wait_for(lambda: 'hardware_driver:' in log.read_text(), 60, what='driver start')
    return proc, board_port, local_port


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
