"""The gains cache: a design made once is reused only for the same rig, poles and code."""
import dataclasses

import pytest
import yaml
from numpy.testing import assert_allclose

from maglev_controller import design as design_module
from maglev_controller.gaincache import cache_dir, key, write_designed_gains
from maglev_controller.gains import load_gains


def test_a_second_run_of_the_same_design_is_a_copy(tmp_path, rig, poles, default_design,
                                                   monkeypatch):
    cache = tmp_path / 'cache'
    first, second = tmp_path / 'a.yaml', tmp_path / 'b.yaml'
    assert write_designed_gains(rig, poles, first, cache) is False
    assert len(list(cache.glob('*.yaml'))) == 1
    monkeypatch.setattr(design_module, 'design',
                        lambda *a, **k: pytest.fail('designed again'))
    assert write_designed_gains(rig, poles, second, cache) is True
    assert second.read_text() == first.read_text()
    assert_allclose(load_gains(second, rig).K, default_design.K, rtol=1e-12)


def test_another_rig_or_pole_set_has_another_key(rig, poles):
    heavier = dataclasses.replace(rig, platform=dataclasses.replace(
        rig.platform, mass=rig.platform.mass * 1.1))
    faster = dataclasses.replace(poles, observer=tuple(2 * p for p in poles.observer))
    renamed = dataclasses.replace(rig, name='another-rig')
    keys = {key(rig, poles), key(heavier, poles), key(rig, faster), key(renamed, poles)}
    assert len(keys) == 4
    assert key(rig, poles) == key(rig, poles)


def test_a_damaged_or_foreign_entry_is_designed_again(tmp_path, rig, poles):
    cache = tmp_path / 'cache'
    write_designed_gains(rig, poles, tmp_path / 'a.yaml', cache)
    entry = next(cache.glob('*.yaml'))
    good = entry.read_text()
    for bad in ('K: [1, 2', yaml.safe_dump({**yaml.safe_load(good), 'rig_digest': '0' * 64})):
        entry.write_text(bad)
        assert write_designed_gains(rig, poles, tmp_path / 'b.yaml', cache) is False
        assert (tmp_path / 'b.yaml').read_text() == good
        assert entry.read_text() == good          # replaced by the fresh design


def test_an_unwritable_cache_only_means_no_cache(tmp_path, rig, poles):
    blocker = tmp_path / 'file'
    blocker.write_text('not a folder')
    out = tmp_path / 'g.yaml'
    assert write_designed_gains(rig, poles, out, blocker / 'gains') is False
    assert load_gains(out, rig).rate_hz == pytest.approx(rig.loop.rate)


@pytest.mark.parametrize('env, expected', [
    ({'MAGLEV_GAIN_CACHE': 'off'}, None),
    ({'MAGLEV_GAIN_CACHE': ''}, None),
    ({'MAGLEV_GAIN_CACHE': '/somewhere/g'}, '/somewhere/g'),
    ({'XDG_CACHE_HOME': '/xdg'}, '/xdg/maglev/gains'),
])
def test_the_cache_folder_comes_from_the_environment(env, expected):
    got = cache_dir(env)
    assert (None if got is None else str(got)) == expected


def test_switched_off_nothing_is_kept(tmp_path, rig, poles, monkeypatch):
    monkeypatch.setenv('MAGLEV_GAIN_CACHE', 'off')
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path / 'xdg'))
    assert write_designed_gains(rig, poles, tmp_path / 'g.yaml') is False
    assert not (tmp_path / 'xdg').exists()
