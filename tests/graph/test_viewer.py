"""The live viewer in a real run: a WebSocket client speaking the Foxglove protocol
subscribes, receives and decodes the rig's channels while the run goes on, and sees the
platform settle where the viewer's zero-power channel predicts. A viewer killed mid-run
and a client that vanishes change nothing of the loop or the bag. A recorded bag replays
into one MCAP with the same channels (`maglev bag view`)."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml
from mcap.reader import make_reader
from numpy.testing import assert_array_equal
from rigprocs import fresh_env, maglev, wait_for

from maglev_msgs_py import contract as c
from maglev_plant.rig import load_rig
from maglev_plant.statics import RestPredictor
from maglev_tools.bag.columns import STORE
from maglev_tools.bag.read import read_bag
from maglev_tools.run.graph import VIEW_ADDRESS
from maglev_tools.view.channels import PASS_THROUGH, TIMING, VIEW_CHANNELS, ZERO_POWER
from maglev_tools.view.client import FoxgloveClient

TOPICS = {p.name() for p in PASS_THROUGH} | {ch.resolved() for ch in VIEW_CHANNELS}


def _start_run(out: Path, duration: float, *more: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, '-m', 'maglev_tools.cli', 'run', '--scenario', 'step100',
         '--duration', str(duration), '--seed', '1', '--view', '127.0.0.1:0', '--out',
         str(out), '--quiet', *more], env=fresh_env(), stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True, start_new_session=True)


def _url(out: Path, run: subprocess.Popen) -> str:
    f = out / VIEW_ADDRESS
    wait_for(lambda: (f.exists() and f.read_text().strip()) or run.poll() is not None, 180,
             what='the viewer listening')
    assert run.poll() is None, run.communicate()[0]
    return f.read_text().strip()


def _finish(run: subprocess.Popen, timeout: float = 300) -> str:
    try:
        text, _ = run.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        run.send_signal(signal.SIGINT)
        text, _ = run.communicate(timeout=60)
        raise AssertionError(f'the run did not end:\n{text}') from None
    assert run.returncode == 0, text
    assert 'record ............ complete' in text, text
    return text


def test_a_foxglove_client_sees_the_run_live_and_the_platform_reach_its_rest(tmp_path):
    out = tmp_path / 'run'
    run = _start_run(out, 8.0)
    with FoxgloveClient(_url(out, run), timeout=30) as client:
        ads = client.by_topic()
        assert set(ads) == TOPICS
        assert ads['/maglev/measurement']['schemaName'] == 'sensor_msgs/msg/JointState'
        assert ads[ZERO_POWER.resolved()]['schemaEncoding'] == 'jsonschema'
        client.subscribe(sorted(ads))
        msgs = client.messages(lambda ms: False, timeout=240)   # until the server closes
    _finish(run)
    by: dict[str, list] = {}
    for m in msgs:
        by.setdefault(m.topic, []).append(m)
    # positions, decimated by sample stamp to the viewer's 50 Hz: one per 20 ms of sample
    # time at most (best effort: on a busy machine the viewer may miss some)
    meas = by['/maglev/measurement']
    stamps = [m.data.header.stamp.sec * 10**9 + m.data.header.stamp.nanosec for m in meas]
    cells = [st // 20_000_000 for st in stamps]
    assert len(meas) >= 20 and all(b > a for a, b in zip(cells, cells[1:]))
    rest = [m.data for m in by[ZERO_POWER.resolved()]]
    assert rest[-1]['force_y'] == 100.0 and rest[-1]['model'] == 'nonlinear'
    want = RestPredictor(load_rig())(100.0, 0.0)
    assert abs(rest[-1]['y_a'] - want.y_a) < 1e-12
    last = meas[-1].data.position
    assert stamps[-1] > 7.0e9                                # the end of the run
    for got, pred in ((last[0], rest[-1]['y_a']), (last[1], rest[-1]['y_b'])):
        assert abs(got - pred) < 0.03 * abs(pred), (got, pred)   # settled at the rest
    first_loaded = [m.data.position[0] for m, st in zip(meas, stamps) if 0.5e9 < st < 0.6e9]
    assert not first_loaded or abs(first_loaded[0]) < 0.5 * abs(want.y_a)   # it moved there
    limits = by['/maglev/view/limits'][-1].data
    gains = yaml.safe_load((out / 'gains.yaml').read_text())
    assert limits['dv_max'] == gains['dv_limit']
    assert all(abs(m.data.position[0]) <= gains['dv_limit'] for m in by['/maglev/command'])
    timing = [m.data for m in by[TIMING.resolved()] if 'plant_sim' in m.data]
    assert timing and 'latency_p99_us' in timing[-1]['plant_sim']
    context = by['/maglev/view/context'][-1].data
    assert context['scenario_name'] == 'step100' and context['mode'] == 'lockstep'
    statuses = {s.name for m in by['/diagnostics'] for s in m.data.status}
    assert 'maglev/viewer' in statuses and 'maglev/plant_sim' in statuses


def test_a_viewer_killed_mid_run_and_a_vanished_client_change_nothing(tmp_path):
    out = tmp_path / 'run'
    run = _start_run(out, 6.0)
    url = _url(out, run)
    gone = FoxgloveClient(url, timeout=30).__enter__()
    gone.subscribe(sorted(gone.by_topic()))
    gone.messages(lambda ms: len(ms) >= 5, timeout=60)
    gone.abort()                                   # drops off without closing
    with FoxgloveClient(url, timeout=30) as client:
        client.subscribe(['/maglev/measurement'])
        got = client.messages(lambda ms: len(ms) >= 5, timeout=60)
        assert len(got) >= 5                     # the viewer serves on
        pids = yaml.safe_load((out / 'pids.yaml').read_text())
        os.kill(pids['viewer'], signal.SIGKILL)
    text = _finish(run)
    assert 'the watcher viewer exited early (killed by SIGKILL)' in text, text
    assert 'commands on time at the plant: 100.00 %' in text, text
    info = maglev('bag', 'info', str(out), env=fresh_env())
    assert 'Recorder:          lost nothing' in info.stdout, info.stdout
    # every one of the 6000 samples is in the bag; a second copy of one only where the plant
    # re-sent it (no answer for 2 s: a stall of the whole busy machine, counted by the plant)
    bag = read_bag(out / 'bag')
    stamps = bag.columns[c.MEASUREMENT.name].stamp_ns
    assert_array_equal(np.unique(stamps), np.arange(6000) * 1_000_000, err_msg=text)
    final = [d['values'] for d in bag.diagnostics
             if d['name'] == 'maglev/plant_sim' and d['values'].get('final') == 'True']
    assert len(stamps) - 6000 == int(final[-1]['resends']), (info.stdout, text)


def test_a_recorded_bag_replays_into_one_mcap_with_the_viewers_channels(lockstep_run,
                                                                        tmp_path):
    run_dir, _ = lockstep_run
    file = tmp_path / 'view.mcap'
    res = maglev('bag', 'view', str(run_dir), '--out', str(file), env=fresh_env())
    assert res.returncode == 0, res.stdout + res.stderr
    reader = make_reader(open(file, 'rb'))
    summary = reader.get_summary()
    counts = {summary.channels[cid].topic: n
              for cid, n in summary.statistics.channel_message_counts.items()}
    assert counts['/maglev/measurement'] == 250                   # 5 s at 50 Hz
    assert counts['/maglev/view/zero_power'] == counts['/maglev/load'] == 250
    assert set(counts) <= TOPICS and {ch.resolved() for ch in VIEW_CHANNELS} <= set(counts)
    rest, meas = None, None
    for schema, channel, message in reader.iter_messages(
            topics=['/maglev/view/zero_power', '/maglev/measurement']):
        if channel.message_encoding == 'json':
            rest = json.loads(message.data)
        else:
            meas = STORE.deserialize_cdr(message.data, schema.name)
    want = RestPredictor(load_rig())(100.0, 0.0)
    assert abs(rest['y_a'] - want.y_a) < 1e-12
    assert abs(meas.position[0] - want.y_a) < 0.03 * abs(want.y_a)
    again = maglev('bag', 'view', str(run_dir), '--out', str(file), env=fresh_env())
    assert again.returncode == 2 and 'exists' in again.stdout
