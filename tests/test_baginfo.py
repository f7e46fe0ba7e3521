"""`maglev bag info`: what `ros2 bag info` prints, from metadata.yaml, and the run context."""
from __future__ import annotations

import subprocess
import sys

import pytest

from maglev_msgs_py import contract as c
from maglev_tools.bag.cli import format_info
from maglev_tools.bag.read import BagError, bag_info
from maglev_tools.bag.write import BagWriter

CONTEXT = {'rig_name': 'test-rig', 'rig_digest': 'ab' * 32, 'scenario_name': 'step100',
           'mode': 'lockstep', 'plant': 'sim', 'rate_hz': '1000.0', 'duration_s': '2.0',
           'seed': '0'}


def _bag(tmp_path, n=3):
    import numpy as np
    from rosbags.typesys import Stores, get_typestore
    from rosbags.typesys.stores.ros2_jazzy import builtin_interfaces__msg__Time as Time
    from rosbags.typesys.stores.ros2_jazzy import sensor_msgs__msg__JointState as JS
    from rosbags.typesys.stores.ros2_jazzy import std_msgs__msg__Header as Header
    store = get_typestore(Stores.ROS2_JAZZY)
    bag = tmp_path / 'run' / 'bag'
    topics = [('/maglev/command', 'sensor_msgs/msg/JointState', c.CONTROL_QOS)]
    with BagWriter(bag, topics, CONTEXT, flush_interval=1e9) as w:
        for k in range(n):
            raw = store.serialize_cdr(JS(Header(Time(sec=0, nanosec=k * 1_000_000),
                                                'maglev_rig'), list(c.COMMAND_CHANNELS),
                                         np.zeros(2), np.zeros(0), np.zeros(0)),
                                      'sensor_msgs/msg/JointState')
            w.write('/maglev/command', 1_000_000_000 + k * 1_000_000, raw, seq=k + 1)
        w.write_foreign('/maglev/command', '/maglev/rogue', 1_000_500_000, raw)
    return bag


def test_info_reads_the_metadata_and_the_run_context(tmp_path):
    bag = _bag(tmp_path)
    info = bag_info(bag.parent)                    # the run folder works too
    assert info.path == bag and info.storage == 'mcap' and info.messages == 4
    assert {t.name: t.count for t in info.topics} == {'/maglev/command': 3,
                                                     '/maglev/command/foreign': 1}
    assert info.duration_ns == 2_000_000 and info.start_ns == 1_000_000_000
    text = format_info(info)
    assert 'Topic information: Topic: /maglev/command | Type: sensor_msgs/msg/JointState | ' \
           'Count: 3 | Serialization Format: cdr' in text
    assert 'Duration:          0.002000000s' in text
    assert ('Run context:       rig_name test-rig, rig_digest abababababababab, scenario_name '
            'step100, mode lockstep') in text
    assert 'Recorder:          lost nothing' in text
    assert 'foreign (kept apart on TOPIC/foreign): 1 /maglev/command from /maglev/rogue' in text


def _folder(tmp_path, metadata: str | None):
    path = tmp_path / 'bag'
    path.mkdir()
    if metadata is not None:
        (path / 'metadata.yaml').write_text(metadata)
    return path


@pytest.mark.parametrize('make, message', [
    (lambda t: t / 'nothing', 'no such bag'),
    (lambda t: _folder(t, None), 'no metadata.yaml'),
    (lambda t: _folder(t, 'x: ['), 'not a rosbag2 metadata file'),
    (lambda t: _folder(t, 'rosbag2_bagfile_information: {}'), 'not a rosbag2 metadata file'),
])
def test_bags_it_cannot_read_give_a_clear_error(tmp_path, make, message):
    path = make(tmp_path)
    with pytest.raises(BagError, match=message):
        bag_info(path)
    res = subprocess.run([sys.executable, '-m', 'maglev_tools.cli', 'bag', 'info', str(path)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and message in res.stdout, res.stdout + res.stderr
