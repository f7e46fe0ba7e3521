"""Shared fixtures. Every test process runs with localhost-only discovery and its own
ROS_DOMAIN_ID (chosen per test run; graph tests pick a fresh one per test)."""
from __future__ import annotations

import os
import random
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / 'data'
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(random.Random(os.getpid()).randint(1, 100)))
for pkg in ('maglev_plant', 'maglev_controller', 'maglev_msgs_py', 'maglev_tools'):
    p = str(ROOT / 'src' / pkg)
    if p not in sys.path:
        sys.path.insert(0, p)


@pytest.fixture(scope='session')
def rig():
    from maglev_plant.rig import load_rig
    return load_rig()


@pytest.fixture(scope='session')
def heavy_rig():
    from maglev_plant.rig import load_rig
    return load_rig(DATA / 'heavy_rig.yaml')


@pytest.fixture(scope='session')
def poles():
    from maglev_controller.design import load_poles
    return load_poles()


@pytest.fixture(scope='session')
def default_design(rig, poles):
    from maglev_controller.design import design
    return design(rig, poles)


@pytest.fixture(scope='session')
def default_gains(default_design):
    from maglev_controller.gains import gains_of
    return gains_of(default_design)


@pytest.fixture
def rig_dict(rig):
    return rig.to_dict()
