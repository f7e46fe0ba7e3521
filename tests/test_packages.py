"""Every package.xml declares what its package imports (so that `rosdep install
--from-paths src` sets up a full ROS machine): each third-party or ROS module imported
anywhere in the package's code maps to a rosdep key among its exec_depend."""
from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / 'src'
PACKAGES = ('maglev_msgs_py', 'maglev_plant', 'maglev_controller', 'maglev_tools')
# Python modules -> rosdep keys. The system keys are rosdistro's (python.yaml); the
# packages it has no key for take pip keys, by rosdistro's naming (python3-NAME-pip).
PYTHON_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
               'matplotlib': 'python3-matplotlib', 'tqdm': 'python3-tqdm',
               'rosbags': 'python3-rosbags-pip', 'mcap': 'python3-mcap-pip',
               'numba': 'python3-numba-pip'}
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
    known = set(PYTHON_KEYS.values()) | ROS_PACKAGES | {'python3-pytest'}
    for kind in ('exec_depend', 'depend', 'test_depend', 'build_depend'):
        assert _depends(package, kind) <= known, (kind, _depends(package, kind) - known)
