"""Rig parameter file: defaults, units, and every validation error with its message."""
import math

import pytest
import yaml

from maglev_plant.rig import RigConfigError, load_rig, rig_from_dict


def test_default_rig_derived_constants(rig):
    # model-notes.md: Γ ≈ 3.93e-4 H·m, L ≈ 78.5 mH, k_i ≈ 47.1 N/A, k_b ≈ 2.83e4 N/m
    assert rig.gamma == pytest.approx(3.927e-4, rel=1e-3)
    assert rig.inductance == pytest.approx(78.54e-3, rel=1e-3)
    assert rig.k_i == pytest.approx(47.12, rel=1e-3)
    assert rig.k_b == pytest.approx(2.827e4, rel=1e-3)
    assert rig.period == pytest.approx(1e-3)


def test_unit_strings_are_converted(rig_dict):
    rig_dict['electromagnets']['gap'] = '5 mm'
    rig_dict['platform']['mass'] = '200000 g'
    r = rig_from_dict(rig_dict)
    assert r.electromagnets.gap == pytest.approx(0.005)
    assert r.platform.mass == pytest.approx(200.0)


def test_digest_changes_with_physics_not_name(rig_dict, rig):
    rig_dict['name'] = 'renamed'
    assert rig_from_dict(rig_dict).digest() == rig.digest()
    rig_dict['platform']['mass'] = 201.0
    assert rig_from_dict(rig_dict).digest() != rig.digest()


@pytest.mark.parametrize('section, key, value, fragment', [
    ('platform', 'mass', -200.0, 'platform.mass: got -200 kg; allowed: > 0 kg'),
    ('platform', 'mass', 'heavy', "platform.mass: got 'heavy'; expected a number in kg"),
    ('platform', 'mass', '200 mm', "unit 'mm' in '200 mm' is not a unit of kg"),
    ('platform', 'mass', True, 'expected a number in kg'),
    ('platform', 'mass', None, 'expected a number in kg'),
    ('platform', 'mass', [1, 2], 'expected a number in kg'),
    ('platform', 'J_z', math.inf, 'the value must be finite'),
    ('platform', 'J_z', math.nan, 'the value must be finite'),
    ('electromagnets', 'gap', 0.0, 'electromagnets.gap: got 0 m; allowed: > 0 m'),
    ('electromagnets', 'gap', -0.001, 'electromagnets.gap: got -0.001 m'),
    ('electromagnets', 'turns', 500.5, 'expected a whole number'),
    ('permanent_magnets', 'K_y', 3.0e4, 'permanent_magnets.K_y: got 30000 N/m; allowed: < 0'),
    ('stops', 'lateral', 0.006, 'stops.lateral = 0.006 m must be smaller than electromagnets.gap'),
    ('platform', 'a1', 0.5, 'platform.a1 = 0.5 m must be smaller than platform.a2'),
    ('amplifier', 'supply_voltage', 5.0, 'cannot hold the bias voltage'),
    ('platform', 'h', 5.0, 'roll stiffness'),
])
def test_invalid_values_are_rejected_with_field_value_and_fix(rig_dict, section, key, value,
                                                               fragment):
    rig_dict[section][key] = value
    with pytest.raises(RigConfigError) as exc:
        rig_from_dict(rig_dict, 'rig.yaml')
    assert fragment in str(exc.value)
    assert 'rig.yaml' in str(exc.value)


def test_missing_field_and_section(rig_dict):
    del rig_dict['sensors']['shunt']
    with pytest.raises(RigConfigError, match=r'sensors.shunt is missing; give a value in ohm'):
        rig_from_dict(rig_dict)
    del rig_dict['sensors']
    with pytest.raises(RigConfigError, match=r"section 'sensors' is missing"):
        rig_from_dict(rig_dict)


def test_unknown_field_and_section(rig_dict):
    rig_dict['platform']['colour'] = 'red'
    with pytest.raises(RigConfigError, match=r"platform: unknown field\(s\) \['colour'\]"):
        rig_from_dict(rig_dict)
    del rig_dict['platform']['colour']
    rig_dict['extras'] = {}
    with pytest.raises(RigConfigError, match=r"unknown section\(s\) \['extras'\]"):
        rig_from_dict(rig_dict)


def test_malformed_and_unreadable_files(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('platform: [unclosed\n')
    with pytest.raises(RigConfigError, match='not valid YAML'):
        load_rig(bad)
    with pytest.raises(RigConfigError, match='cannot read the rig file'):
        load_rig(tmp_path / 'missing.yaml')
    bad.write_text('- just\n- a list\n')
    with pytest.raises(RigConfigError, match='must be a mapping'):
        load_rig(bad)


def test_round_trip_through_yaml(tmp_path, rig):
    p = tmp_path / 'rig.yaml'
    p.write_text(yaml.safe_dump(rig.to_dict()))
    assert load_rig(p) == rig
