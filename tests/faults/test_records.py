"""Records survive: a recorder killed mid-run, a torn MCAP file, a disk that fills up."""
from __future__ import annotations

import errno
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from rigprocs import fresh_env, maglev, wait_for
from rosbags.highlevel import AnyReader

from maglev_msgs_py import contract as c
from maglev_tools.analysis.pipeline import analyze_bag
from maglev_tools.bag.read import STORE, BagError, read_bag
from maglev_tools.bag.reindex import reindex
from maglev_tools.bag.write import BagWriter


def _start_run(out, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'maglev_tools.cli', 'run', '--duration', '60',
                             '--out', str(out), '--quiet', *extra], env=fresh_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _fault_mid_run(out, samples: int, inject, *extra: str) -> tuple[subprocess.Popen, str, str]:
    """Start a run, call ``inject()`` once the plant passed ``samples``, wait for the end."""
    proc = _start_run(out, *extra)
    try:
        # 300 s: a cold start beside two busy processes and another graph at real-time
        # priority once took more than 120 s to 3000 samples (the fourteenth session)
        wait_for(lambda: _progress(out, samples), 300, what=f'{samples} samples')
        inject()
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc, stdout, stderr


def _progress(out, n: int):
    """The plant side is at sample ``n`` or later (its progress file, written once a
    second of samples; "progress 2500" in the log matched "progress 25000" once)."""
    from maglev_msgs_py.node.progress import read_progress
    return (out / 'pids.yaml').exists() and read_progress(out / 'progress') >= n


def test_sigkill_of_the_recorder_loses_at_most_the_flush_interval(tmp_path):
    out, flush = tmp_path / 'run', 0.2
    killed = {}

    def kill_recorder():
        os.kill(yaml.safe_load((out / 'pids.yaml').read_text())['recorder'], signal.SIGKILL)
        killed['t'] = time.time_ns()
    # killed once the plant passed sample 2500 (at 3000: its progress file moves once a
    # second of samples): the recorder (SCHED_FIFO 10, below the loop) may lag the lockstep
    # plant by up to ~1.5 s (seen: 1565 of 3000 on disk); at least 1000 must be there
    proc, stdout, stderr = _fault_mid_run(out, 2500, kill_recorder, '--param',
                                          f'recorder.flush_interval={flush}')
    t_kill = killed['t']
    assert proc.returncode == 1
    assert 'node recorder failed (killed by SIGKILL)' in stderr
    assert 'recovering what it flushed' in stderr and 'recovered' in stderr
    bag = out / 'bag'
    assert (bag / 'metadata.yaml').exists() and (bag / 'damaged' / 'bag.mcap').exists()
    with AnyReader([bag], default_typestore=STORE) as r:
        last = max(t for _, t, _ in r.messages())
    lost_s = (t_kill - last) * 1e-9
    assert 0 <= lost_s < flush + 0.3, lost_s       # the last flush interval (+ scheduling)
    data = read_bag(bag, decode='fast')
    assert data.context['rig_name'] == 'default-200kg'      # the run context is kept
    for topic in (c.MEASUREMENT, c.STATE, c.COMMAND, c.TRUTH):
        st = np.sort(data.columns[topic.name].stamp_ns)
        assert st[0] == 0 and len(st) >= 1000      # the recorder may lag the plant (above)
        assert np.all(np.diff(st) == 1_000_000), topic.name   # nothing lost in between


def _messages(n: int):
    from rosbags.typesys.stores.ros2_jazzy import builtin_interfaces__msg__Time as Time
    from rosbags.typesys.stores.ros2_jazzy import sensor_msgs__msg__JointState as JS
    from rosbags.typesys.stores.ros2_jazzy import std_msgs__msg__Header as Header
    for k in range(n):
        msg = JS(Header(Time(sec=0, nanosec=k * 1000), 'maglev_rig'), list(c.COMMAND_CHANNELS),
                 np.array([k * 0.5, -k * 0.5]), np.zeros(0), np.zeros(0))
        yield k, STORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState')


def _stopped_mid_run(out, duration: float, node: str, samples: int, stop_s: float
                     ) -> tuple[subprocess.Popen, str, str]:
    """A lockstep run of ``duration`` s whose process ``node`` is stopped (SIGSTOP) for
    ``stop_s`` once the plant passed ``samples``, then continued; waits for the end."""
    proc = subprocess.Popen([sys.executable, '-m', 'maglev_tools.cli', 'run', '--duration',
                             str(duration), '--out', str(out), '--quiet'], env=fresh_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: _progress(out, samples), 120, what=f'{samples} samples')
        pid = yaml.safe_load((out / 'pids.yaml').read_text())[node]
        os.kill(pid, signal.SIGSTOP)
        try:
            time.sleep(stop_s)              # the length of the injected stall, not a wait
        finally:
            os.kill(pid, signal.SIGCONT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc, stdout, stderr


def test_a_recorder_that_stood_still_for_half_a_second_loses_nothing(tmp_path):
    """The recorder stopped (SIGSTOP) for 0.5 s mid-run, below the loop's priority: the
    writers re-send what it missed from their 5 s history, so the bag is still complete.
    With a 1 s history this lost whole blocks of a topic for good (docs/interfaces.md)."""
    out = tmp_path / 'run'
    proc, stdout, stderr = _stopped_mid_run(out, 8, 'recorder', 3000, 0.5)
    assert proc.returncode == 0, stderr
    data = read_bag(out / 'bag', decode='fast')
    for topic in (c.MEASUREMENT, c.STATE, c.INNOVATION, c.COMMAND, c.COMMAND_HORIZON,
                  c.LOAD, c.TRUTH):
        k = np.unique(np.round(data.columns[topic.name].stamp_ns / 1e6).astype(int))
        assert len(k) == 8000 and k[0] == 0 and k[-1] == 7999, (topic.name, len(k))
    clock = data.columns[c.CLOCK.name]
    assert len(np.unique(clock.stamp_ns)) == 8000
    rec = analyze_bag(out / 'bag').metrics['timing']['recorder']   # its own count says so
    assert rec['lost']['measurement'] == 0 and rec['lost']['clock'] == 0, rec
    assert all(v == 0 for v in rec['lost'].values()), rec
    assert 'nothing lost' in stdout


@pytest.mark.parametrize('seqs, lost, before', [
    ([1, 2, 3], 0, 0),
    ([1, 2, 5, 6], 2, 0),          # 3 and 4 never came (a GAP from the writer)
    ([4, 5, 6], 0, 3),             # matched late: 1-3 went out before the first
    ([1, 2, 3, 1, 2], None, 0),    # a second writer: sequence numbers cannot judge it
])
def test_sequence_numbers_tell_what_the_recorder_never_got(seqs, lost, before):
    from maglev_tools.bag.write import SequenceGaps
    g = SequenceGaps()
    for s in seqs:
        g.add('/maglev/command', s)
    assert g.lost['/maglev/command'] == lost and g.before_first['/maglev/command'] == before


@pytest.mark.parametrize('cut', [0.35, 0.6, 0.9])
def test_reindex_recovers_every_flushed_chunk_of_a_torn_file(tmp_path, cut):
    bag = tmp_path / 'bag'
    topics = [('/maglev/command', 'sensor_msgs/msg/JointState', c.CONTROL_QOS)]
    w = BagWriter(bag, topics, {'rig_name': 'test'}, flush_interval=1e9).open()
    flushed = []
    for k, raw in _messages(3000):
        w.write('/maglev/command', 1_000_000 + k, raw)
        if k % 500 == 499:
            w.flush()
            flushed.append((k + 1, (bag / 'bag.mcap').stat().st_size))
    data = (bag / 'bag.mcap').read_bytes()        # no close(): as if killed
    size = int(len(data) * cut)
    (bag / 'bag.mcap').write_bytes(data[:size])
    with pytest.raises(BagError, match='reindex'):
        read_bag(bag)
    rep = reindex(bag)
    expect = max(n for n, end in flushed if end <= size)
    assert rep.messages == {'/maglev/command': expect} and rep.damaged_tail
    cols = read_bag(bag).columns['command']
    assert len(cols.stamp_ns) == expect
    assert np.array_equal(cols.values[:, 0], np.arange(expect) * 0.5)
    assert read_bag(bag).context['rig_name'] == 'test'
    with pytest.raises(BagError, match='finalized'):
        reindex(bag)                               # a second time: nothing to repair


def _mount_tmpfs(where, size: str) -> bool:
    where.mkdir()
    if os.geteuid() != 0 or not shutil.which('mount'):
        return False
    return subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs', str(where)],
                          capture_output=True).returncode == 0


def test_disk_filling_up_during_a_run_stops_it_with_the_bag_closed(tmp_path):
    disk = tmp_path / 'disk'
    if not _mount_tmpfs(disk, '300m'):
        pytest.skip('needs root to mount a small tmpfs')
    try:
        out = disk / 'run'
        def fill_the_disk():                             # another writer fills it
            chunk = b'\0' * 2 ** 20                      # to 16 MiB free, while the bag
            with open(disk / 'filler', 'wb') as fh:      # grows too (ENOSPC: it is full)
                while shutil.disk_usage(disk).free > 16 * 2 ** 20:
                    try:
                        fh.write(chunk)
                        fh.flush()
                    except OSError as exc:
                        if exc.errno != errno.ENOSPC:
                            raise
                        break
        # filled at 3000 plant samples: the recorder lags the plant by up to ~1.5 s on a
        # busy machine, so the bag then holds at least the first 1000
        proc, stdout, stderr = _fault_mid_run(out, 3000, fill_the_disk)
        assert proc.returncode == 1
        assert 'node recorder failed (exit code 5: recording failed' in stderr
        assert 'disk nearly full' in stderr
        data = read_bag(out / 'bag', decode='fast')   # finalized, readable
        assert len(data.columns[c.MEASUREMENT.name].stamp_ns) >= 1000
    finally:
        subprocess.run(['umount', '-l', str(disk)], capture_output=True)


def test_unwritable_output_is_refused_before_anything_starts(tmp_path):
    ro = tmp_path / 'ro'
    ro.mkdir()
    ro.chmod(0o500)
    target = ro / 'run'
    env = fresh_env()
    if os.geteuid() == 0:         # root writes anywhere: use a path under a file instead
        (tmp_path / 'afile').write_text('x')
        target = tmp_path / 'afile' / 'run'
    res = maglev('run', '--out', str(target), '--quiet', env=env, timeout=60)
    assert res.returncode == 2 and 'cannot write to' in res.stderr
    assert 'choose another --out' in res.stderr


def test_send_times_round_trip_through_the_bag_and_reindex(tmp_path):
    """The recorder stores when each message was sent (MCAP publish_time) beside when it
    was received (log_time), across chunk boundaries; readers and reindex keep both."""
    from mcap.reader import make_reader

    from maglev_tools.bag.read import iter_columns
    bag = tmp_path / 'bag'
    topics = [('/maglev/command', 'sensor_msgs/msg/JointState', c.CONTROL_QOS)]
    n = 12_000                                     # ~1.4 MiB: more than one chunk
    rx = 1_000_000_000 + np.arange(n) * 1_000_000
    tx = rx - 1000 - np.arange(n) % 7              # sent 1-1.006 us before
    with BagWriter(bag, topics, {'rig_name': 'test'}, flush_interval=1e9) as w:
        for k, raw in _messages(n):
            w.write('/maglev/command', int(rx[k]), raw, int(tx[k]))

    def from_mcap(path):
        with open(next(path.glob('*.mcap')), 'rb') as fh:
            got = [(m.log_time, m.publish_time) for _, _, m in make_reader(fh).iter_messages()]
        return np.array(got)
    got = from_mcap(bag)
    assert np.array_equal(got[:, 0], rx) and np.array_equal(got[:, 1], tx)
    _, chunks = iter_columns(bag)
    cols = [cc['command'] for cc in chunks if 'command' in cc]
    assert len(cols) > 1                           # several chunks were read
    assert np.array_equal(np.concatenate([x.send_ns for x in cols]), tx)
    assert np.array_equal(np.concatenate([x.receive_ns for x in cols]), rx)
    assert len(read_bag(bag, decode='generic').columns['command'].stamp_ns) == n
    (bag / 'metadata.yaml').unlink()               # as if the recorder had died
    reindex(bag)
    got = from_mcap(bag)
    assert np.array_equal(got[:, 0], rx) and np.array_equal(got[:, 1], tx)


def test_foreign_messages_named_late_are_counted_under_their_node(tmp_path):
    """A foreign publisher that discovery names only after its first messages: the
    recorder renames their count (``rename_foreign``), and the bag's record says so."""
    import json
    bag = tmp_path / 'bag'
    topics = [('/maglev/command', 'sensor_msgs/msg/JointState', c.CONTROL_QOS)]
    with BagWriter(bag, topics, {'rig_name': 'test'}, flush_interval=1e9) as w:
        for k, raw in _messages(5):
            w.write_foreign('/maglev/command', 'unverified' if k < 3 else '/maglev/rogue',
                            1_000_000 + k, raw)
        w.rename_foreign('/maglev/command', 'unverified', '/maglev/rogue', 3)
        w.rename_foreign('/maglev/command', 'unverified', '/maglev/other', 3)   # none left
    lost = json.loads(read_bag(bag).context['recorder_lost'])
    assert lost['foreign'] == {'/maglev/command': {'/maglev/rogue': 5}}


def test_a_stalled_loop_gets_its_sample_again_and_the_bag_counts_each_copy(tmp_path):
    """Lockstep, the observer stopped (SIGSTOP) for 3 s: after 2 s without an answer the
    plant re-sends its sample (it may have been lost); the observer answers it again. The
    bag holds every sample once plus exactly the copies the plant reports as resends, and
    the record is complete."""
    out = tmp_path / 'run'
    proc, stdout, stderr = _stopped_mid_run(out, 5, 'observer', 2000, 3.0)
    assert proc.returncode == 0, stderr
    assert 'record ............ complete' in stdout, stdout
    data = read_bag(out / 'bag', decode='fast')
    final = [d['values'] for d in data.diagnostics
             if d['name'] == 'maglev/plant_sim' and d['values'].get('final') == 'True']
    resends = int(final[-1]['resends'])
    assert resends >= 1
    meas = data.columns[c.MEASUREMENT.name].stamp_ns
    assert np.array_equal(np.unique(meas), np.arange(5000) * 1_000_000)
    assert len(meas) == 5000 + resends                  # each copy the plant sent, no more
    for topic in (c.STATE, c.COMMAND, c.TRUTH):
        k = np.unique(data.columns[topic.name].stamp_ns)
        assert np.array_equal(k, np.arange(5000) * 1_000_000), topic.name
