"""Fixtures for the node-graph tests: shared lockstep runs through `maglev run`."""
import pytest
from rigprocs import fresh_env, maglev


def _lockstep(tmp_path_factory, name: str):
    """The paper's test: 100 N lateral step at the centre, lockstep, seed 1, 5 s."""
    out = tmp_path_factory.mktemp(name) / 'run'
    res = maglev('run', '--scenario', 'step100', '--duration', '5', '--seed', '1', '--out',
                 str(out), '--quiet', env=fresh_env())
    assert res.returncode == 0, res.stdout + res.stderr
    return out, res


@pytest.fixture(scope='session')
def lockstep_run(tmp_path_factory):
    return _lockstep(tmp_path_factory, 'lockstep')


@pytest.fixture(scope='session')
def lockstep_rerun(tmp_path_factory):
    """A second, independent run with the same rig, scenario and seed."""
    return _lockstep(tmp_path_factory, 'lockstep2')
