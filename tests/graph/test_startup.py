"""The start-up order of `maglev run`: every process is started while the graph check
runs and joins the domain only through its start gate (maglev_msgs_py.node.gate), once
the check passed; the plant side sends its first sample only once every node has reported
its side of every link matched (maglev_msgs_py.node.matching). The record is complete
from the first sample on."""
from __future__ import annotations

import re

from rigprocs import fresh_env, maglev

from maglev_msgs_py.node import matching


def _first_log_s(log) -> float:
    """The first log time of a node [s, wall clock]: it logs only once it has joined."""
    return float(re.search(r'\[(\d+\.\d+)\]', log.read_text()).group(1))


def _logged_s(log, text: str) -> float:
    """When a node logged ``text`` first [s, wall clock]."""
    line = next(x for x in log.read_text().splitlines() if text in x)
    return float(re.search(r'\[(\d+\.\d+)\]', line).group(1))


NODES = ('recorder', 'observer', 'controller', 'injector', 'plant_sim')


def test_nodes_join_through_their_gates_and_start_once_every_link_is_matched(tmp_path):
    out = tmp_path / 'run'
    res = maglev('run', '--duration', '2', '--out', str(out), '--quiet', env=fresh_env(),
                 timeout=240)
    assert res.returncode == 0, res.stdout + res.stderr
    assert 'record ............ complete' in res.stdout
    opened = (out / 'start.gate').stat().st_mtime
    for name in NODES:
        assert _first_log_s(out / 'logs' / f'{name}.log') >= opened - 0.01, name
    # each node's last report, written before the first sample: every link matched
    folder = out / 'matched'
    reports = matching.read_reports(folder, NODES)
    assert set(reports) == set(NODES)
    assert matching.unmatched(reports) == []
    links = {(e.topic, e.kind): e.matched for e in reports['plant_sim']}
    assert links[('/maglev/measurement', 'writer')] == 2          # observer, recorder
    assert links[('/maglev/command', 'reader')] == 1              # the controller
    assert {e.topic for e in reports['recorder']} >= {'/maglev/measurement', '/clock'}
    started = (folder / matching.STARTED).stat().st_mtime
    assert max((folder / f'{n}.json').stat().st_mtime for n in NODES) <= started + 0.01
    assert _logged_s(out / 'logs' / 'plant_sim.log', 'graph connected: starting') >= \
        started - 0.01
