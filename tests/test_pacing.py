"""The plant side's pacing rules (maglev_plant.pacing), without ROS: what a tick waits
for in lockstep and in the warm-up, the hand-over to the wall clock, simulator overruns,
command drops and the end of the run."""
from __future__ import annotations

import pytest
from numpy.testing import assert_allclose

from maglev_plant.pacing import PlantPacer
from maglev_plant.watchdog import CommandHold

NS = 1_000_000      # 1 ms period


def _pacer(mode='lockstep', **kw) -> PlantPacer:
    return PlantPacer(NS, mode, CommandHold(NS, max_age=100), **kw)


def test_a_lockstep_tick_waits_for_the_answer_to_its_sample():
    p = _pacer()
    assert not p.may_advance(0)
    p.command(0, [1.0, 2.0])
    assert p.may_advance(0)
    assert_allclose(p.applied(0), [0.0, 0.0])          # tick 0: nothing answered before it
    assert p.after_paced_tick(1, 0) == 'publish'
    assert not p.may_advance(1)
    p.command(1 * NS, [3.0, 4.0])
    assert p.may_advance(1)
    assert_allclose(p.applied(1), [1.0, 2.0])          # tick 1 applies the answer to 0


def test_an_undelivered_sample_is_not_waited_for():
    p = _pacer()
    assert not p.may_advance(0) and p.may_advance(0, undelivered=True)


def test_with_wait_for_load_a_tick_also_waits_for_its_load():
    p = _pacer(wait_for_load=True)
    p.command(0, [0.0, 0.0])
    assert not p.may_advance(0, has_load=False) and p.may_advance(0, has_load=True)
    assert _pacer().may_advance(-1, has_load=False)    # without it, the load is not waited for


def _answers_0_to_4_then_dropped(with_horizons: bool) -> PlantPacer:
    p = _pacer(drops=[(5, 8)])
    for k in range(5):
        p.command(k * NS, [k, k])
        if with_horizons:
            p.horizon(k * NS, [1, 2, 3, 4], [[9.0, 9.0]] * 4)
    p.command(5 * NS, [5.0, 5.0])                      # dropped: tick 6 runs on a horizon
    p.command(6 * NS, [6.0, 6.0])
    return p


def test_a_tick_that_will_run_on_the_horizon_waits_for_that_horizon():
    p = _answers_0_to_4_then_dropped(with_horizons=True)
    assert p.answered_k == 6 and p.hold.newest_k == 4
    assert p.may_advance(5) and p.may_advance(6)       # horizon 4 is here already
    p = _answers_0_to_4_then_dropped(with_horizons=False)
    assert p.may_advance(5)                            # tick 5 applies the answer to 4
    assert not p.may_advance(6)                        # waits for the newest command's horizon
    p.horizon(4 * NS, [1, 2], [[7.0, 7.0]] * 2)
    assert p.may_advance(6)
    assert _pacer(wait_for_horizon=False).may_advance(-1)


def test_dropped_answers_are_counted_answered_but_never_applied():
    p = _pacer(drops=[(2, 4)])
    for k in range(6):
        accepted = p.command(k * NS, [float(k), 0.0])
        assert accepted == (k not in (2, 3))
    assert p.dropped(2) and p.dropped(3) and not p.dropped(4)
    assert [p.applied(k)[0] for k in range(1, 7)] == [0.0, 1.0, 1.0, 1.0, 4.0, 5.0]


def test_realtime_hands_over_to_the_wall_clock_after_the_warm_up():
    p = _pacer('realtime', warmup=3)
    assert p.paced(0) and p.paced(2)
    p.hold.on_time = 3                                 # the warm-up's counts
    assert p.after_paced_tick(2, 10 * NS) == 'publish'
    assert p.after_paced_tick(3, 10 * NS) == 'wall_clock'
    assert not p.paced(3) and p.next_due == 10 * NS and p.hold.on_time == 0
    assert p.due(10 * NS - 1, 3) is None               # not yet
    assert p.due(10 * NS + 2 * NS, 3) == (10 * NS, 0)  # 2 periods late: catches up
    p.ticked(10 * NS, 4)
    assert p.next_due == 11 * NS


@pytest.mark.parametrize('late_periods, overrun', [(5, False), (6, True), (40, True)])
def test_a_simulator_far_behind_the_wall_clock_pauses_and_counts_an_overrun(late_periods,
                                                                          overrun):
    p = _pacer('realtime', warmup=1, overrun_periods=5)
    p.after_paced_tick(1, 0)
    now = late_periods * NS
    due, lag = p.due(now, 1)
    if overrun:
        assert due == now and lag == now               # the tick runs now: a pause
        assert p.overruns.count == 1 and p.overruns.first == [f'1@{late_periods:.1f}ms']
    else:
        assert due == 0 and lag == 0 and p.overruns.count == 0


def test_the_run_ends_after_n_ticks():
    p = _pacer('realtime', warmup=2, n_ticks=5)
    assert p.after_paced_tick(2, 0) == 'wall_clock'
    p.ticked(0, 4)
    assert p.next_due == NS
    p.ticked(NS, 5)
    assert p.next_due is None and p.done(5)
    assert _pacer(n_ticks=3).after_paced_tick(3, 0) == 'finished'
    assert not _pacer().done(10 ** 9)                  # 0: until stopped


def test_an_unknown_mode_is_refused():
    with pytest.raises(ValueError, match='lockstep nor realtime'):
        _pacer('fast')
