"""The plant's own sensor-to-command latency histogram (no ROS)."""
import math

import numpy as np
import pytest

from maglev_plant.latency import BIN_NS, LoopLatency


def test_quantiles_of_known_latencies():
    lat = LoopLatency()
    rng = np.random.default_rng(0)
    values = rng.integers(50_000, 900_000, 5000)          # 50-900 us
    for k, v in enumerate(values):
        lat.sent(k, 1_000_000 * k)
        assert lat.answered(k, 1_000_000 * k + int(v)) == v
    s = lat.summary()
    assert s['n'] == 5000 and s['max'] == pytest.approx(values.max() * 1e-9)
    for q in ('p50', 'p99'):
        exact = np.quantile(values, 0.5 if q == 'p50' else 0.99) * 1e-9
        assert exact <= s[q] + 1e-12 and s[q] - exact <= BIN_NS * 1e-9   # bin upper edge


def test_duplicates_unknown_and_overwritten_samples_are_not_counted():
    lat = LoopLatency(keep=8)
    assert math.isnan(lat.summary()['p50'])
    lat.sent(0, 0)
    assert lat.answered(0, 100) == 100
    assert lat.answered(0, 200) is None                   # a resend answered twice
    assert lat.answered(5, 300) is None                   # never sent
    lat.sent(1, 0)
    lat.sent(9, 0)                                        # same slot as 1 (keep=8)
    assert lat.answered(1, 10) is None and lat.answered(9, 10) == 10
    lat.sent(10, 0)
    lat.answered(10, 5 * 10**9)                           # beyond the histogram: overflow bin
    assert lat.summary()['max'] == 5.0 and lat.n == 3


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_the_bin_scan_agrees_with_the_cumulative_histogram(seed):
    """quantiles() scans the bins in Python (cheap on the loop thread); it finds the bin
    numpy's cumulative sum does, also for answers in the overflow bin."""
    lat = LoopLatency()
    rng = np.random.default_rng(seed)
    values = np.concatenate([rng.integers(0, 2_000_000, 3000),
                             rng.integers(90_000_000, 300_000_000, 40)])
    for k, v in enumerate(values):
        lat.sent(k, 0)
        lat.answered(k, int(v))
    cum = np.cumsum(lat.hist)
    for q in (0.0, 0.5, 0.9, 0.99, 0.995, 1.0):
        i = int(np.searchsorted(cum, q * lat.n))
        assert lat.quantile(q) == min((i + 1) * BIN_NS, lat.max_ns) * 1e-9, q
    assert lat.quantiles((0.99, 0.5)) == [lat.quantile(0.99), lat.quantile(0.5)]
