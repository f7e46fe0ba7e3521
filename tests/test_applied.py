"""The plant's per-tick record of what it applied: the hold's ``source``, the file, and
what the analysis makes of it for a stall."""
from __future__ import annotations

import numpy as np
import pytest

from maglev_plant.appliedlog import AppliedLog, AppliedRecord, read_applied
from maglev_plant.watchdog import HELD, HORIZON, NOT_REPORTED, ON_TIME, ZERO, CommandHold
from maglev_tools.analysis.loopstalls import add_applied

NS = 1_000_000


def test_the_hold_says_what_each_tick_applied():
    h = CommandHold(NS, max_age=5)
    got = []
    h.applied(0)
    got.append(h.source)                                   # tick 0: nothing yet
    h.offer(0, [1.0, 1.0])
    h.offer_horizon(0, [1, 2], [[2.0, 2.0], [3.0, 3.0]])
    h.applied(1)
    got.append(h.source)                                   # answers sample 0: on time
    for k in (2, 3):
        h.applied(k)
        got.append(h.source)                               # samples 1, 2: the horizon
    h.applied(4)
    got.append(h.source)                                   # past the horizon: held
    h.applied(6)
    got.append(h.source)                                   # 5 old: the watchdog, zero
    assert got == [ZERO, ON_TIME, HORIZON, HORIZON, HELD, ZERO]
    assert h.tripped


def test_the_log_appends_blocks_and_reads_back(tmp_path):
    path = tmp_path / 'applied.bin'
    log = AppliedLog(path, flush_every=4)
    codes = [ON_TIME] * 5 + [HORIZON] * 3 + [HELD]
    for c in codes:
        log.add(c)
    assert read_applied(path).codes.tolist() == codes[:8]   # two blocks on disk, one pending
    log.flush()
    rec = read_applied(path)
    assert rec.first == 0 and rec.codes.tolist() == codes
    assert rec.counts(4, 7) == {'on_time': 1, 'horizon': 3, 'held': 0, 'zero': 0,
                                'not_reported': 0}
    assert rec.counts(8, 100)['held'] == 1                   # past the end: not counted


def test_ticks_from_far_away_and_gaps_not_reported(tmp_path):
    """The driver's record: ticks numbered as the board's samples (here from 4e9 on),
    frames lost in between, a late frame for a tick already written."""
    path = tmp_path / 'applied.bin'
    log = AppliedLog(path, flush_every=2)
    k0 = 4_000_000_000
    for k, code in ((k0, ZERO), (k0 + 1, ON_TIME), (k0 + 4, HORIZON), (k0 + 2, HELD)):
        log.put(k, code)
    log.flush()
    assert path.stat().st_size == 16 + 5                     # a header, five ticks
    rec = read_applied(path)
    assert rec.first == k0
    assert rec.codes.tolist() == [ZERO, ON_TIME, NOT_REPORTED, NOT_REPORTED, HORIZON]
    assert rec.counts(k0 + 1, k0 + 3) == {'on_time': 1, 'horizon': 0, 'held': 0, 'zero': 0,
                                          'not_reported': 2}
    assert rec.counts(0, 10)['on_time'] == 0                 # before the record


def test_a_record_of_an_earlier_version_has_no_header(tmp_path):
    path = tmp_path / 'applied.bin'
    path.write_bytes(bytes([ON_TIME, ON_TIME, HORIZON]))
    rec = read_applied(path)
    assert rec.first == 0 and rec.totals()['horizon'] == 1


def test_a_code_outside_the_kinds_is_refused(tmp_path):
    path = tmp_path / 'applied.bin'
    path.write_bytes(bytes([0, 1, 9]))
    with pytest.raises(ValueError, match='code 9'):
        read_applied(path)


def test_each_stall_gets_what_the_ticks_after_its_samples_applied():
    codes = np.array([ON_TIME] * 100 + [HORIZON] * 20 + [ON_TIME] * 10, np.uint8)
    metrics = {'timing': {}, 'loop_stalls': {'episodes': [
        {'process': 'controller', 'first_sample': 99, 'last_sample': 118, 'longest_ms': 20.0}]}}
    add_applied(metrics, AppliedRecord(0, codes))
    assert metrics['timing']['applied'] == {'on_time': 110, 'horizon': 20, 'held': 0, 'zero': 0,
                                            'not_reported': 0}
    # samples 99-118 are answered by the commands due at ticks 100-119
    assert metrics['loop_stalls']['episodes'][0]['applied'] == {
        'on_time': 0, 'horizon': 20, 'held': 0, 'zero': 0, 'not_reported': 0}
