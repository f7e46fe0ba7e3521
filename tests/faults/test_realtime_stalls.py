"""Stalls of one loop process in realtime, caused for real: SIGSTOP for a while (150 ms,
issue 14's target), then SIGCONT. The simulator pauses through its own stall (a simulator
overrun, reported); the plant side rides through a stopped observer or controller on the
command horizon and its feedback; the
observer uses the backlog and publishes only the newest estimate, so the controller answers
the newest sample; a stop longer than the horizon
still ends in the safe state. The same for the hardware driver with the board emulator."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from rigprocs import fresh_env

from maglev_msgs_py import contract as c
from maglev_plant.appliedlog import APPLIED_FILE, read_applied
from maglev_plant.watchdog import APPLIED_KINDS
from maglev_tools.analysis.completeness import EXIT_INCOMPLETE
from maglev_tools.analysis.pipeline import analyze_bag
from maglev_tools.bag.read import read_bag
from maglev_tools.run.pause import pause_node

pytestmark = pytest.mark.realtime     # tests/conftest.py: skipped on a slow host
STOP_S = 0.15      # issue 14's target: a stop of any single loop process <= 150 ms


def _run(out, *extra: str, duration: str = '7') -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, '-m', 'maglev_tools.cli', 'run', '--mode', 'realtime', '--duration',
         duration, '--out', str(out), '--quiet', *extra], env=fresh_env(),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _stop_for(out, node: str, seconds: float) -> None:
    """SIGSTOP ``node`` for ``seconds`` once the plant side is 3 s in (settled under the
    100 N load of step100), then SIGCONT (the bench's ``stalls`` row does the same)."""
    pause_node(out, node, seconds, after_sample=3000)


def _finish(proc: subprocess.Popen) -> tuple[int, str, str]:
    try:
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, stdout, stderr


def _final(bag, node: str) -> dict:
    return [d for d in read_bag(bag, decode='fast').diagnostics
            if d['name'] == f'maglev/{node}'][-1]['values']


def _longest_unanswered(bag) -> tuple[int, int]:
    """The longest run of consecutive samples with no command in the bag: (first, last)
    sample. Those are the samples the stopped node never answered, in simulated ticks (a
    simulator that paused during the stop has fewer of them than the stop's wall time)."""
    cmd = np.unique(read_bag(bag, decode='fast').columns[c.COMMAND.name].stamp_ns
                    // 1_000_000)
    i = int(np.argmax(np.diff(cmd)))
    return int(cmd[i]) + 1, int(cmd[i + 1]) - 1


@pytest.mark.timeout(300)
@pytest.mark.parametrize('node', ['observer', 'controller'])
def test_a_150_ms_stop_of_the_observer_or_controller_is_ridden_through(tmp_path, node):
    out = tmp_path / 'run'
    proc = _run(out)
    try:
        _stop_for(out, node, STOP_S)
    finally:
        rc, stdout, stderr = _finish(proc)
    # no node failed (exit 3 only says the record is incomplete: on a busy machine the
    # simulator pauses or the recorder loses samples; the plant's own counts judge the loop)
    assert rc in (0, EXIT_INCOMPLETE), stdout + stderr
    v = _final(out / 'bag', 'plant_sim')
    # printed in full when it fails (once in CI, beside other work: 7 touchdowns at a
    # simulated 597 Hz; the cause was cut off): the plant's counts and the run's summary
    assert v['watchdog'] == 'ok' and v['touchdowns'] == '0', '\n'.join(
        [f'{k}: {val}' for k, val in v.items()] + [stdout[-3000:]])
    assert 'levitated ......... yes' in stdout or 'levitated ......... INCOMPLETE (yes' in stdout
    # the stop ran on the horizon: every sample nobody answered was applied from it
    first, last = _longest_unanswered(out / 'bag')
    unanswered = last - first + 1
    assert int(v['horizon_longest_run']) >= unanswered - 2
    # tick by tick (the plant's record): the commands due for them came from the horizon
    did = read_applied(out / APPLIED_FILE).counts(first + 1, last + 1)
    assert did['horizon'] >= unanswered - 2 and did['zero'] == 0, (first, last, did)
    # the observer came back to a backlog of that many measurements and used the newest
    skipped = int(_final(out / 'bag', node)['skipped_stale'])
    assert skipped >= (min(unanswered, c.LOOP_BACKLOG) - 5 if node == 'observer' else 0)
    # the analysis finds the stop in the bag's send times and puts it on the stopped node
    stalls = analyze_bag(out / 'bag').metrics['loop_stalls']
    assert stalls['times'] == 'send'
    # a loop episode of the stopped node from 3 s on (the stop). On a busy machine part
    # of the stop can hide in samples another process skipped, so its length there is at
    # least 50 ms, not the full 150; and the machine may stall another process as long
    # meanwhile (seen: the controller 51.8 ms beside an observer stop, two busy processes)
    during = [e for e in stalls['episodes'] if 3.0 <= e['at_s'] <= 6.5 and e['process'] == node]
    assert during and max(e['longest_ms'] for e in during) >= 50, stalls


@pytest.mark.timeout(300)
def test_a_150_ms_stop_of_the_plant_is_a_simulator_overrun_not_a_trip(tmp_path):
    out = tmp_path / 'run'
    proc = _run(out)
    try:
        _stop_for(out, 'plant_sim', 0.15)
    finally:
        rc, stdout, stderr = _finish(proc)
    assert rc == EXIT_INCOMPLETE, stderr                 # no node failed; the result is void
    v = _final(out / 'bag', 'plant_sim')
    assert v['watchdog'] == 'ok' and v['touchdowns'] == '0', v
    assert int(v['simulator_overruns']) >= 1
    assert float(v['simulator_overrun_longest_ms']) >= 140
    assert 'record ............ INCOMPLETE: the simulator paused' in stdout
    assert 'levitated ......... INCOMPLETE (yes in what was recorded)' in stdout


@pytest.mark.timeout(300)
def test_a_stop_longer_than_the_horizon_ends_in_the_safe_state(tmp_path):
    out = tmp_path / 'run'
    proc = _run(out)
    try:
        _stop_for(out, 'controller', 0.5)
    finally:
        rc, stdout, stderr = _finish(proc)
    assert rc != 0
    v = _final(out / 'bag', 'plant_sim')
    assert v['watchdog'].startswith('tripped at tick')
    trip = int(v['watchdog'].split()[-1])
    newest = int(v['newest_command_sample'])
    from maglev_controller.horizon import DEFAULT_SAMPLES
    assert trip - newest <= DEFAULT_SAMPLES + 3              # once the horizon is used up


@pytest.mark.timeout(300)
@pytest.mark.parametrize('node', ['hardware_driver', 'observer', 'controller'])
def test_a_150_ms_stop_on_the_hardware_path_is_ridden_through_by_the_board(tmp_path, node):
    """The board (emulator) rides through a 150 ms stop of the driver, the observer or the
    controller on the command horizon with its feedback: levitated, and no safe state
    before the run's end (what the board applied, tick by tick, as it reported it)."""
    out = tmp_path / 'hw'
    proc = _run(out, '--plant', 'hardware', '--emulator', duration='8')
    try:
        _stop_for(out, node, STOP_S)
    finally:
        rc, stdout, stderr = _finish(proc)
    assert rc in (0, EXIT_INCOMPLETE), stdout + stderr     # 3: the record (a busy machine)
    assert 'levitated ......... yes' in stdout or 'levitated ......... INCOMPLETE (yes' in stdout
    rec = read_applied(out / APPLIED_FILE)
    on_time = np.flatnonzero(rec.codes == APPLIED_KINDS.index('on_time'))
    after = rec.codes[on_time[0]:7900]                   # from the first answer to the end
    assert (after == APPLIED_KINDS.index('horizon')).sum() >= 120, rec.totals()
    assert not (after == APPLIED_KINDS.index('zero')).any(), rec.totals()   # no safe state
    if node != 'controller':                             # the backlog, newest answered
        assert int(_final(out / 'bag', 'observer')['skipped_stale']) >= 50
