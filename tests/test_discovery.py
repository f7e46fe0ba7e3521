"""The Fast DDS discovery profile every node of a run gets (maglev_msgs_py.discovery)."""
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from maglev_msgs_py import discovery
from maglev_tools.run.env import node_env

NS = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def test_the_profile_changes_only_the_discovery_announcements():
    root = ET.parse(discovery.PROFILE).getroot()
    part = root.find('p:participant', NS)
    assert part.get('is_default_profile') == 'true'
    cfg = part.find('p:rtps/p:builtin/p:discovery_config', NS)
    assert [c.tag.split('}')[1] for c in cfg] == ['initialAnnouncements', 'leaseAnnouncement']
    assert int(cfg.find('p:initialAnnouncements/p:count', NS).text) == 20
    assert int(cfg.find('p:leaseAnnouncement/p:nanosec', NS).text) == 500_000_000
    assert [c.tag.split('}')[1] for c in part.find('p:rtps', NS)] == ['builtin']


@pytest.mark.parametrize('base, expected', [
    ({}, str(discovery.PROFILE)),
    ({'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'}, str(discovery.PROFILE)),
    ({discovery.ENV: '/my/own.xml'}, None),               # the user's profile is kept
    ({'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}, None),
])
def test_a_node_gets_the_profile_unless_it_has_its_own(base, expected):
    assert discovery.profile_env(base).get(discovery.ENV) == expected
    assert node_env(base=base).get(discovery.ENV) == expected


def _participant(profile, tmp_path):
    code = ('import rclpy; rclpy.init(); n = rclpy.create_node("probe"); '
            'n.destroy_node(); rclpy.shutdown()')
    env = {**os.environ, 'ROS_DOMAIN_ID': '109', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           discovery.ENV: str(profile)}
    res = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                         text=True, timeout=60, cwd=tmp_path)
    return res.returncode, res.stdout + res.stderr     # Fast DDS logs to stdout


def test_fast_dds_reads_the_profile_without_complaint(tmp_path):
    broken = tmp_path / 'broken.xml'
    broken.write_text('<profiles><participant')
    _, said = _participant(broken, tmp_path)
    assert 'XMLPARSER' in said               # so a profile Fast DDS refused would show
    rc, said = _participant(discovery.PROFILE, tmp_path)
    assert rc == 0 and 'XMLPARSER' not in said and 'Error' not in said, said


@pytest.mark.parametrize('port, dds', [
    (7400, True),                     # domain 0's discovery multicast
    (7400 + 250 * 110 + 11, True),    # domain 110's first user unicast port
    (7400 + 250 * 232 + 59, True),    # domain 232, the 24th participant
    (7400 + 250 * 110 + 60, False),   # between two domains' ports
    (7399, False), (7400 + 250 * 233, False),
])
def test_the_dds_ports_of_every_domain_are_known(port, dds):
    from maglev_msgs_py.discovery import dds_port
    assert dds_port(port) is dds


def test_a_free_udp_port_is_clear_of_them_and_of_the_ones_to_avoid():
    from maglev_msgs_py.discovery import dds_port, free_udp_port
    ports = [free_udp_port() for _ in range(20)]
    assert not any(dds_port(p) for p in ports)
    assert free_udp_port(avoid=ports) not in ports
