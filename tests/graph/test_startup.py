"""The start-up order of `maglev run`: every process is started while the graph check
runs and joins the domain only through its start gate (maglev_msgs_py.node.gate): the
plant side once the recorder has matched every other publisher, the others once the
check passed. The record is complete from the first sample on."""
from __future__ import annotations

import re

from rigprocs import fresh_env, maglev


def _first_log_s(log) -> float:
    """The first log time of a node [s, wall clock]: it logs only once it has joined."""
    return float(re.search(r'\[(\d+\.\d+)\]', log.read_text()).group(1))


def test_nodes_join_through_their_gates_and_the_record_is_complete(tmp_path):
    out = tmp_path / 'run'
    res = maglev('run', '--duration', '2', '--out', str(out), '--quiet', env=fresh_env(),
                 timeout=240)
    assert res.returncode == 0, res.stdout + res.stderr
    assert 'record ............ complete' in res.stdout
    opened = (out / 'start.gate').stat().st_mtime
    ready = (out / 'recorder.ready').stat().st_mtime
    for name in ('recorder', 'observer', 'controller', 'injector'):
        assert _first_log_s(out / 'logs' / f'{name}.log') >= opened - 0.01, name
    assert _first_log_s(out / 'logs' / 'plant_sim.log') >= ready - 0.01
