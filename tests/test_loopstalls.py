"""Stalls of each loop process from the bag's send and receive times
(maglev_tools.analysis.loopstalls), on synthetic timelines whose stalls are known."""
from __future__ import annotations

import numpy as np
import pytest

from maglev_tools.analysis.loopstalls import WARMUP_SAMPLES, LoopStalls, format_line
from maglev_tools.analysis.metrics import Series
from maglev_tools.analysis.stream import Block, Sent

MS = 1_000_000
N = 3000
T0 = 1_800_000_000_000_000_000       # system clock [ns]


def _timeline():
    """Per sample: measurement sent 0.1 ms after its slot, the estimate 0.3 ms after it,
    the command 0.2 ms after that; the recorder receives each 0.05 ms after it is sent."""
    k = np.arange(N)
    meas = T0 + k * MS + MS // 10
    return k, {'meas': meas.astype(float), 'state': meas + 0.3 * MS, 'cmd': meas + 0.5 * MS}


def _blocks(k, tl, size, send=True, rx_extra=None):
    """The timeline cut into blocks of ``size`` samples (-1 where a time is NaN)."""
    def ns(x):
        return np.where(np.isnan(x), -1, np.round(x)).astype(np.int64)
    rx = {n: v + 0.05 * MS + (rx_extra if rx_extra is not None else 0) for n, v in tl.items()}
    for a in range(0, N, size):
        sl = slice(a, min(N, a + size))
        n = sl.stop - sl.start
        s = Series(k[sl] * 1e-3, *(np.zeros(n),) * 4, np.zeros((n, 2)), np.zeros((n, 2)))
        sent = Sent(ns(tl['meas'][sl]), ns(tl['state'][sl]), ns(tl['cmd'][sl])) if send else None
        yield Block(s, k[sl] * MS, ns(rx['meas'][sl]), ns(rx['cmd'][sl]), np.zeros(0),
                    np.zeros((0, 8)), np.zeros(0), ns(rx['state'][sl]), sent)


def _result(k, tl, size=N, **kw):
    ls = LoopStalls(MS)
    for blk in _blocks(k, tl, size, **kw):
        ls.feed_block(blk)
    return ls.result()


@pytest.mark.parametrize('size', [N, 700, 64])      # an episode may span blocks
def test_a_stopped_observer_is_one_episode_of_the_observer(size):
    k, tl = _timeline()
    # stopped 40 ms from sample 1000: it answers 1000 late, skips 1001-1039 (stale), and
    # goes on with 1040
    tl['state'][1000] = tl['meas'][1000] + 40 * MS
    tl['state'][1001:1040] = np.nan
    tl['cmd'][1001:1040] = np.nan
    tl['cmd'][1000] = tl['state'][1000] + 0.2 * MS
    r = _result(k, tl, size)
    assert r['times'] == 'send'
    by = r['by_process']
    assert by['observer']['count'] == 1
    assert by['observer']['worst_ms'] == pytest.approx(40.0, abs=0.01)
    assert by['observer']['worst_at_s'] == pytest.approx(1.0)
    assert by['controller']['count'] == 0 and by['plant']['count'] == 0
    assert by['recorder']['count'] == 0
    (ep,) = r['episodes']     # the skipped samples wait for the answer to 1040
    assert ep == {'process': 'observer', 'at_s': 1.0, 'longest_ms': pytest.approx(40.0, abs=0.01),
                  'samples': 38, 'skipped': 37,   # 1000-1037: over 3 ms until then
                  'first_sample': 1000, 'last_sample': 1037}


def test_an_observer_stopped_while_idle_shows_as_the_samples_it_skipped():
    # stopped between samples: nothing in hand, so no answer is late, but on waking it
    # answers only the newest of its backlog (sample 1050)
    k, tl = _timeline()
    tl['state'][1001:1050] = np.nan
    tl['state'][1050] = tl['meas'][1050] + 0.3 * MS
    tl['cmd'][1001:1050] = np.nan
    (ep,) = _result(k, tl, 1024)['episodes']
    assert ep['process'] == 'observer' and ep['at_s'] == pytest.approx(1.001)
    assert ep['longest_ms'] == pytest.approx(49.3) and ep['skipped'] == ep['samples'] == 47


def test_a_late_controller_over_several_samples_is_one_episode():
    k, tl = _timeline()
    lag = np.array([12.0, 11.0, 10.0, 9.0, 8.0, 7.0, 6.0, 5.0, 4.0, 3.5]) * MS   # catching up
    tl['cmd'][2000:2010] = tl['state'][2000:2010] + lag
    tl['cmd'][2003:2005] = np.nan                     # two it skipped in the backlog
    r = _result(k, tl, 500)
    (ep,) = r['episodes']
    assert ep['process'] == 'controller' and ep['longest_ms'] == pytest.approx(12.0)
    assert ep['samples'] == 10 and ep['skipped'] == 2


def test_a_late_plant_tick_is_the_plant_side_and_a_pause_is_not_a_lateness():
    k, tl = _timeline()
    late = np.zeros(N)
    late[1500:1506] = np.array([8.0, 7.0, 6.0, 5.0, 4.0, 3.5]) * MS   # late, caught up
    late[2500:] += 30 * MS            # a simulator pause: every later slot 30 ms later
    for name in tl:
        tl[name] = tl[name] + late
    r = _result(k, tl, 333)
    by = r['by_process']
    assert by['plant']['count'] == 1
    assert by['plant']['worst_ms'] == pytest.approx(8.0, abs=0.01)
    assert by['plant']['worst_at_s'] == pytest.approx(1.5)
    assert by['observer']['count'] == by['controller']['count'] == 0


def test_a_slow_recorder_is_not_a_stall_of_the_loop():
    k, tl = _timeline()
    extra = np.zeros(N)
    extra[800:830] = 20 * MS          # the recorder received 30 samples 20 ms late
    r = _result(k, tl, 500, rx_extra=extra)
    by = r['by_process']
    assert by['recorder']['count'] == 1 and by['recorder']['worst_ms'] == pytest.approx(20.05)
    assert all(by[p]['count'] == 0 for p in ('plant', 'observer', 'controller'))


def test_without_send_times_the_receive_times_are_used():
    k, tl = _timeline()
    extra = np.zeros(N)
    extra[800:830] = 20 * MS
    r = _result(k, tl, 500, send=False, rx_extra=extra)
    assert r['times'] == 'receive' and 'recorder' not in r['by_process']
    assert r['by_process']['plant']['count'] == 1     # the recorder's lag shows as the plant's
    assert 'receive times' in format_line(r)


def test_the_warm_up_is_left_out():
    k, tl = _timeline()
    tl['state'][WARMUP_SAMPLES - 50] += 30 * MS       # paced by the graph: not a stall
    tl['state'][WARMUP_SAMPLES + 50] += 30 * MS
    r = _result(k, tl)
    assert r['by_process']['observer']['count'] == 1
    assert r['episodes'][0]['at_s'] == pytest.approx((WARMUP_SAMPLES + 50) * 1e-3)


def test_the_summary_line_names_each_process():
    k, tl = _timeline()
    tl['state'][1000] += 40 * MS
    line = format_line(_result(k, tl))
    assert 'send times, over 3 ms' in line
    assert 'observer 1 (worst 40.3 ms at 1.000 s)' in line
    assert 'plant side 0' in line and 'delivery to the recorder 0' in line
