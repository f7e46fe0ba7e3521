"""The bench's latency probe and background load (no ROS)."""
from __future__ import annotations

import shutil
import time

import pytest

from maglev_tools.bench.probe import BackgroundLoad, LatencyProbe, parse_histogram

HIST = """# Histogram
000010 000900
000500 000080
001200 000015
030000 000004
# Total: 000001000
# Min Latencies: 00010
# Avg Latencies: 00050
# Max Latencies: 30000
# Histogram Overflows: 00001
"""


def test_parse_histogram():
    f = parse_histogram(HIST, 1000)
    assert f['probe_wakeups'] == 1000
    assert f['probe_within_period_fraction'] == pytest.approx(0.98)
    assert f['probe_max_ms'] == pytest.approx(30.0)


def test_the_probe_says_why_when_it_cannot_run(monkeypatch):
    monkeypatch.setattr(shutil, 'which', lambda name: None)
    with LatencyProbe() as p:
        pass
    assert 'rt-tests' in p.figures()['probe_skipped']


@pytest.mark.skipif(shutil.which('cyclictest') is None, reason='cyclictest (rt-tests) absent')
def test_the_probe_measures_while_the_block_runs():
    with LatencyProbe() as p:
        time.sleep(0.5)
    f = p.figures()
    assert 'probe_skipped' not in f, f
    assert f['probe_wakeups'] > 100 and f['probe_max_ms'] > 0


def test_the_background_load_stops_by_itself():
    t = time.monotonic()
    with BackgroundLoad(0.5, busy=1, disk_mb=1) as load:
        codes = load.wait(timeout=30)
    assert codes == [0, 0]
    assert time.monotonic() - t < 30
