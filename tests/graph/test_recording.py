"""Every run recorded; counts, readers, metadata, SIGINT, failing nodes."""
import json
import signal
import subprocess
import sys
from pathlib import Path

import yaml
from mcap.reader import make_reader
from rigprocs import fresh_env, maglev, wait_for
from rosbags.highlevel import AnyReader

from maglev_tools.bag.read import STORE

RIG_TOPICS = ['/maglev/measurement', '/maglev/state', '/maglev/innovation', '/maglev/command',
              '/maglev/load', '/maglev/truth', '/clock']


def _meta(bag: Path) -> dict:
    return yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def test_recorded_counts_equal_published(lockstep_run):
    bag = lockstep_run[0] / 'bag'
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in _meta(bag)['topics_with_message_count']}
    with AnyReader([bag], default_typestore=STORE) as r:
        final = [STORE.deserialize_cdr(raw, conn.msgtype)
                 for conn, _, raw in r.messages(connections=[
                     x for x in r.connections if x.topic == '/diagnostics'])]
    sim = [s for arr in final for s in arr.status
           if s.name == 'maglev/plant_sim' and any(kv.key == 'final' and kv.value == 'True'
                                                  for kv in s.values)]
    published = int({kv.key: kv.value for kv in sim[-1].values}['samples_published'])
    assert published == 5000
    for topic in RIG_TOPICS:   # one message per sample on every topic, none lost
        assert counts[topic] == published, topic
    rec = json.loads(_meta(bag)['custom_data']['recorder_lost'])    # sequence numbers
    assert rec['lost']['/maglev/measurement'] == 0
    assert rec['before_first']['/maglev/measurement'] == 0


def test_bag_opens_with_rosbags_and_mcap(lockstep_run):
    bag = lockstep_run[0] / 'bag'
    with AnyReader([bag], default_typestore=STORE) as r:
        topics = {x.topic for x in r.connections}
        assert set(RIG_TOPICS) <= topics
        n = sum(1 for _ in r.messages())
    with open(bag / 'bag.mcap', 'rb') as fh:
        summary = make_reader(fh).get_summary()
    assert summary.statistics.message_count == n
    assert {ch.topic for ch in summary.channels.values()} == topics
    assert _meta(bag)['storage_identifier'] == 'mcap'


def test_metadata_explains_the_run(lockstep_run, rig):
    data = _meta(lockstep_run[0] / 'bag')['custom_data']
    assert yaml.safe_load(data['rig'])['platform']['mass'] == rig.platform.mass
    assert data['rig_digest'] == rig.digest()
    assert yaml.safe_load(data['scenario'])['name'] == 'step100'
    assert yaml.safe_load(data['gains'])['format'] == 'maglev-gains/1'
    assert data['mode'] == 'lockstep' and data['seed'] == '1' and data['rate_hz'] == '1000.0'
    assert data['version'].startswith('0.1.0')


def test_run_prints_summary_and_bag_path(lockstep_run):
    _, res = lockstep_run
    assert 'bag: ' in res.stdout and 'levitated ......... yes' in res.stdout


def test_sigint_mid_run_leaves_a_complete_bag(tmp_path):
    out = tmp_path / 'run'
    env = fresh_env()
    proc = subprocess.Popen([sys.executable, '-m', 'maglev_tools.cli', 'run', '--duration',
                             '60', '--out', str(out), '--quiet'], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = out / 'logs' / 'plant_sim.log'
    wait_for(lambda: log.exists() and 'progress 1000' in log.read_text(), 120,
             what='one simulated second')
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    # the bag is intact, but the run stopped before its 60 s: INCOMPLETE, exit 3
    assert proc.returncode == 3, stderr
    assert 'record ............ INCOMPLETE: the record ends' in stdout, stdout
    meta = _meta(out / 'bag')
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert counts['/maglev/measurement'] >= 1000
    # whatever was published before the stop is there: commands answer all but the last
    assert counts['/maglev/measurement'] - counts['/maglev/command'] in (0, 1)
    with AnyReader([out / 'bag'], default_typestore=STORE) as r:
        assert sum(1 for _ in r.messages()) == meta['message_count']
    assert 'interrupted' in stderr


def test_a_node_that_fails_to_start_stops_the_run(tmp_path):
    res = maglev('run', '--duration', '5', '--out', str(tmp_path / 'run'), '--quiet',
                 '--param', 'controller.gains_file=/nonexistent/gains.yaml', env=fresh_env(),
                 timeout=120)
    assert res.returncode != 0
    assert 'node controller failed' in res.stderr
    assert 'cannot read the gains file' in res.stderr
    assert (tmp_path / 'run' / 'bag' / 'metadata.yaml').exists()   # the recorder closed it


def test_invalid_run_options_start_nothing(tmp_path):
    res = maglev('run', '--scenario', 'nope', '--out', str(tmp_path / 'r'), env=fresh_env())
    assert res.returncode == 2 and "no scenario 'nope'" in res.stderr
    assert not (tmp_path / 'r').exists()
