"""The stall detector (maglev_msgs_py.node.stall): a late tick leaves a JSON record of every
thread's stack; the analysis of a run folder summarises where the spin thread was."""
import json
import threading
import time

import pytest

from maglev_msgs_py.node.stall import StallDetector, read_stalls, summarize


def _wait_for(cond, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, 'timed out'
        time.sleep(0.01)


def test_a_late_tick_is_recorded_once_with_every_threads_stack(tmp_path):
    path = tmp_path / 'stalls.jsonl'
    due = {'ns': time.perf_counter_ns() - 50_000_000}        # a tick 50 ms overdue
    blocker = threading.Event()
    threading.Thread(target=blocker.wait, name='worker', daemon=True).start()
    det = StallDetector(lambda: due['ns'], path, threshold_ms=3.0).start()
    try:
        _wait_for(lambda: path.exists() and read_stalls(path))
        time.sleep(0.05)                                       # same deadline: no repeat
        assert len(read_stalls(path)) == 1
        due['ns'] = time.perf_counter_ns() + 10**9            # a future tick: not a stall
        time.sleep(0.05)
        assert len(read_stalls(path)) == 1
    finally:
        det.stop()
        blocker.set()
    rec = read_stalls(path)[0]
    assert rec['late_ms'] >= 50 and rec['stall'] == 1
    assert 'main' in rec['threads'] and 'worker' in rec['threads']
    assert any('wait' in line for line in rec['threads']['worker'])
    assert rec['spin_thread_in']                       # the main thread's innermost frame


@pytest.mark.parametrize('codes, in_wait, elsewhere', [
    ([], 0, {}),
    (['ws.wait(wait_ns)', 'ws.wait(wait_ns)'], 2, {}),
    (['ws.wait(wait_ns)', 'self.pub.publish(msg)', 'self.pub.publish(msg)'], 1,
     {'_publish_sample (sim_node.py:1)': 2}),
])
def test_the_summary_tells_the_machine_from_our_code(codes, in_wait, elsewhere):
    stalls = [{'late_ms': 3.0 + i, 'spin_thread_code': code,
               'spin_thread_in': ('_lean_loop (runtime.py:9)' if 'wait' in code
                                  else '_publish_sample (sim_node.py:1)')}
              for i, code in enumerate(codes)]
    got = summarize(stalls)
    assert got == {'count': len(codes), 'worst_ms': 3.0 + len(codes) - 1 if codes else 0.0,
                   'in_wait': in_wait, 'elsewhere': elsewhere}


def test_the_analysis_of_a_run_folder_reports_its_stalls(tmp_path, lockstep_run):
    import shutil

    from maglev_tools.analysis.metrics import format_summary
    from maglev_tools.analysis.pipeline import analyze_bag
    run = tmp_path / 'run'
    shutil.copytree(lockstep_run[0] / 'bag', run / 'bag')
    assert 'stalls' not in analyze_bag(run / 'bag').metrics      # none recorded: no line
    recs = [{'stall': 1, 'late_ms': 12.5, 'spin_thread_in': '_lean_loop (runtime.py:9)',
             'spin_thread_code': 'ws.wait(wait_ns)', 'threads': {}},
            {'stall': 2, 'late_ms': 4.0, 'spin_thread_in': 'decode (convert.py:3)',
             'spin_thread_code': 'x = y', 'threads': {}}]
    (run / 'stalls.jsonl').write_text(''.join(json.dumps(r) + '\n' for r in recs))
    m = analyze_bag(run / 'bag').metrics
    assert m['stalls'] == {'count': 2, 'worst_ms': 12.5, 'in_wait': 1,
                           'elsewhere': {'decode (convert.py:3)': 1}}
    text = format_summary(m)
    assert "stalls of the plant's tick (over the threshold): 2, worst 12.5 ms" in text
    assert '1 in decode (convert.py:3)' in text
