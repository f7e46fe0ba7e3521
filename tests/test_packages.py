"""Every package.xml declares what its package imports (so that `rosdep install
--from-paths src` sets up a full ROS machine): each third-party or ROS module imported
anywhere in the package's code maps to a rosdep key among its exec_depend."""
from __future__ import annotations

import ast
import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / 'src'
PACKAGES = ('maglev_msgs_py', 'maglev_plant', 'maglev_controller', 'maglev_tools')
# Python modules -> rosdep keys
PYTHON_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
               'matplotlib': 'python3-matplotlib', 'tqdm': 'python3-tqdm',
               'rosbags': 'python3-rosbags-pip', 'mcap': 'python3-mcap-pip',
               'numba': 'python3-numba', 'pyarrow': 'python3-pyarrow-pip',
               'distributed': 'python3-distributed-pip', 'foxglove': 'python3-foxglove-sdk-pip',
               'websockets': 'python3-websockets-pip'}
# the keys found in ros/rosdistro 8468e88 (2026-08-22): rosdep/python.yaml for the Python
# ones, jazzy/distribution.yaml (released packages) for the ROS ones. With ROSDISTRO=DIR
# (a checkout of ros/rosdistro) the test looks them up there again.
ROSDISTRO_PYTHON = {'python3-numpy', 'python3-scipy', 'python3-yaml', 'python3-matplotlib',
                    'python3-tqdm', 'python3-rosbags-pip', 'python3-numba', 'python3-pytest'}
OWN_KEYS = ROOT / 'rosdep' / 'maglev.yaml'     # keys rosdistro has not: our rosdep source
ROS_PACKAGES = {'rclpy', 'sensor_msgs', 'geometry_msgs', 'diagnostic_msgs', 'rosgraph_msgs',
                'std_msgs', 'trajectory_msgs', 'builtin_interfaces', 'rcl_interfaces', 'launch',
                'lifecycle_msgs',
                'launch_ros', 'ament_index_python', *PACKAGES}


def _imports(package: str) -> set[str]:
    """Top-level modules imported anywhere in ``package`` (functions included)."""
    found = set()
    for path in (SRC / package).rglob('*.py'):
        if 'test' in path.parts:
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                found |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split('.')[0])
    return {m for m in found if m not in sys.stdlib_module_names and m != package
            and m != '__future__' and m not in ('setuptools',)}


def _depends(package: str, kind: str = 'exec_depend') -> set[str]:
    root = ET.parse(SRC / package / 'package.xml').getroot()
    return {e.text.strip() for e in root.iter(kind)}


@pytest.mark.parametrize('package', PACKAGES)
def test_every_import_is_an_exec_depend(package):
    missing = set()
    for module in _imports(package):
        key = PYTHON_KEYS.get(module) or (module if module in ROS_PACKAGES else None)
        assert key is not None, f'{package} imports {module}: give it a rosdep key here'
        if key not in _depends(package):
            missing.add(key)
    assert not missing, f'{package}/package.xml lacks <exec_depend> for {sorted(missing)}'


@pytest.mark.parametrize('package', PACKAGES)
def test_every_declared_key_is_known_and_the_format_is_3(package):
    root = ET.parse(SRC / package / 'package.xml').getroot()
    assert root.get('format') == '3' and root.findtext('name') == package
    known = ROSDISTRO_PYTHON | set(yaml.safe_load(OWN_KEYS.read_text())) | ROS_PACKAGES
    for kind in ('exec_depend', 'depend', 'test_depend', 'build_depend'):
        assert _depends(package, kind) <= known, (kind, _depends(package, kind) - known)


def test_every_python_key_is_rosdistros_or_ours():
    """A key rosdep would not know makes `rosdep install` fail: each one is either among
    rosdistro's (as checked) or defined in rosdep/maglev.yaml, never both."""
    ours = yaml.safe_load(OWN_KEYS.read_text())
    assert not set(ours) & ROSDISTRO_PYTHON
    for key, rules in ours.items():
        assert {'debian', 'ubuntu'} <= set(rules), key
    assert set(PYTHON_KEYS.values()) <= ROSDISTRO_PYTHON | set(ours)


@pytest.mark.skipif(not os.environ.get('ROSDISTRO'), reason='set ROSDISTRO to a checkout of '
                    'ros/rosdistro to look the keys up again (none on this machine)')
def test_the_keys_are_in_the_rosdistro_checkout():
    base = Path(os.environ['ROSDISTRO'])
    python = yaml.safe_load((base / 'rosdep' / 'python.yaml').read_text())
    assert ROSDISTRO_PYTHON <= set(python), ROSDISTRO_PYTHON - set(python)
    assert not set(yaml.safe_load(OWN_KEYS.read_text())) & set(python)
    dist = yaml.safe_load((base / 'jazzy' / 'distribution.yaml').read_text())
    released = set()
    for name, repo in dist['repositories'].items():
        if repo.get('release'):
            released |= set(repo['release'].get('packages') or [name])
    assert ROS_PACKAGES - set(PACKAGES) <= released, ROS_PACKAGES - set(PACKAGES) - released
