"""Issue 18's cycle through the graph: identify a simulated rig whose values differ from
the rig file's, design from what was identified, and measure the new loop on that rig."""
import json
import os

import numpy as np
import pytest
import yaml
from rigprocs import fresh_env, maglev

from maglev_controller.design import design, load_poles
from maglev_controller.verify import loop_margins
from maglev_plant.paths import share_path
from maglev_plant.rig import load_rig
from maglev_plant.statics import zero_power_rest
from maglev_tools.identify.model import NAMES, rig_with, values_of

# up to ±20 %, several at once (mass, J_z, K_y, C_y, Γ, gap, R, the position sensors' gain)
CHANGE = np.array([1.15, 0.85, 1.2, 0.8, 1.1, 0.9, 1.2, 1.08])


def _scenario(folder, seconds: float, segments: bool = True) -> str:
    doc = yaml.safe_load(open(share_path('maglev_plant', 'scenarios', 'identify.yaml')))
    doc = {**doc, 'duration': seconds, 'segments': doc['segments'] if segments else []}
    path = folder / f'scenario{seconds:g}{"" if segments else "-unloaded"}.yaml'
    path.write_text(yaml.safe_dump(doc))
    return str(path)


@pytest.fixture(scope='module')
def cycle(tmp_path_factory):
    """The rig file says the default; the simulated plant is ``true`` (plant_sim.rig_file),
    its position sensors 8 % more sensitive than the rig file says, and their counts are
    converted with the rig file's gain (plant_sim.calibration_file), as the hardware
    driver would. A 30 s identification run (the scenario's sines and a probe on both
    axes), then `maglev identify`: (true rig, identified rig file, the report, the
    folder)."""
    folder = tmp_path_factory.mktemp('identify')
    rig = load_rig()
    true = rig_with(rig, values_of(rig) * CHANGE, 'true')
    true_file, rig_file = folder / 'true.yaml', folder / 'rig.yaml'
    true_file.write_text(yaml.safe_dump(true.to_file_dict()))
    rig_file.write_text(yaml.safe_dump(rig.to_file_dict()))
    run = folder / 'id'
    res = maglev('run', '--scenario', _scenario(folder, 30), '--out', str(run), '--quiet',
                 '--param', 'controller.probe_axes=ab', '--param',
                 f'plant_sim.rig_file={true_file}', '--param',
                 f'plant_sim.calibration_file={rig_file}', env=fresh_env(), timeout=900)
    assert res.returncode == 0, res.stdout + res.stderr
    identified = folder / 'identified.yaml'
    res = maglev('identify', str(run), '--out', str(identified), '--report',
                 str(folder / 'report'), env=fresh_env())
    assert res.returncode == 0, res.stderr
    assert 'not identified (kept from the input rig)' in res.stdout
    report = json.loads((folder / 'report' / 'identification.json').read_text())
    return true, identified, report, folder


def test_each_identifiable_value_is_recovered(cycle):
    """Within 1 % each (issue 18 asks 3 %), but the magnets' damping C_y: the loop's own
    damping dominates the lateral modes, so it is known to ~±15 % (its 95 % interval),
    and the test asks it inside 1.5 times that. The rig file is complete and loads."""
    true, identified, report, _ = cycle
    for name, want in zip(NAMES, values_of(true)):
        got = report['parameters'][name]
        err = got['value'] / want - 1.0
        if name == 'C_y':
            assert abs(got['value'] - want) < 1.5 * got['ci95'], (name, got)
        else:
            assert abs(err) < 0.01, (name, err, got)
    rig = load_rig(identified)
    assert_close = np.testing.assert_allclose
    assert_close(values_of(rig), [report['parameters'][n]['value'] for n in NAMES], rtol=1e-5)
    text = identified.read_text()
    assert text.startswith('# Identified by `maglev identify`')
    assert report['bags'][0]['sha256'] in text


def test_the_identified_rig_predicts_the_true_zero_power_offset(cycle):
    """The zero-power rest under 100 N of the identified rig against the true rig's:
    within 2 % (issue 18); the rig file's own prediction is ~20 % off."""
    true, identified, _, _ = cycle
    want = zero_power_rest(true, 100.0).y
    assert abs(zero_power_rest(load_rig(identified), 100.0).y / want - 1.0) < 0.02
    assert abs(zero_power_rest(load_rig(), 100.0).y / want - 1.0) > 0.1


def test_a_design_from_the_identified_rig_has_its_margins_on_the_true_rig(cycle):
    """The loop designed for the identified rig, run on the true plant with a probe (its
    counts converted with the identified rig file's position gain, now the true one):
    its measured margins are that design's within 1 dB and 5 deg (issue 18)."""
    true, identified, _, folder = cycle
    out = folder / 'probe'
    res = maglev('run', '--rig', str(identified), '--scenario',
                 _scenario(folder, 28, segments=False), '--out', str(out), '--quiet',
                 '--param', 'controller.probe_axes=a', '--param',
                 f'plant_sim.rig_file={folder / "true.yaml"}', '--param',
                 f'plant_sim.calibration_file={identified}', env=fresh_env(), timeout=900)
    assert res.returncode == 0, res.stdout + res.stderr
    got = maglev('response', str(out), '--json', env=fresh_env())
    assert got.returncode == 0, got.stderr
    a = json.loads(got.stdout)['axes']['a']
    want = loop_margins(design(load_rig(identified), load_poles()), 0)
    assert a['designed']['phase_margin_deg'] == pytest.approx(want['phase_margin_deg'])
    assert abs(a['measured']['phase_margin_deg'] - want['phase_margin_deg']) < 5.0
    for key in ('gain_margin_lower', 'gain_margin_upper'):
        assert abs(20 * np.log10(a['measured'][key] / want[key])) < 1.0, key


def test_a_bag_without_the_excitation_is_refused_with_the_fix(lockstep_run, tmp_path):
    res = maglev('identify', str(lockstep_run[0]), env=fresh_env())
    assert res.returncode == 2
    assert 'no probe messages' in res.stderr and 'identification needs the probe' in res.stderr
    res = maglev('identify', str(lockstep_run[0]), '--out', str(tmp_path / 'no' / 'rig.yaml'),
                 env=fresh_env())
    assert res.returncode == 2 and 'Traceback' not in res.stderr


@pytest.mark.realtime     # on this session's slow host: a 98 ms stall, one touchdown
@pytest.mark.skipif(os.environ.get('CI') == 'true', reason='the hardware path is realtime '
                    'only and CPU-bound on the 2-core CI machine (as test_hardware.py)')
def test_a_hardware_driver_bag_identifies_as_a_simulator_bag(tmp_path):
    """The identification scenario through the hardware driver and the board emulator
    (realtime, UDP on 127.0.0.1, 250 Hz: see test_probe.py), the board playing the load
    itself: the emulated plant is the rig file's, and it comes back within issue 18's 3 %
    (C_y within 1.5 times its interval) from the driver's bag, no /truth. The stalls of a
    slow host leave 6-16 of the 27 periods clean; with 6, K_y came out 2.4 % off (its bias
    of ~1 % and the noise of few periods), the rest within 0.3 %."""
    d = load_rig().to_file_dict()
    d['loop']['rate'] = 250.0
    rig_file = str(tmp_path / 'rig250.yaml')
    (tmp_path / 'rig250.yaml').write_text(yaml.safe_dump(d))
    out = tmp_path / 'hw'
    res = maglev('run', '--plant', 'hardware', '--mode', 'realtime', '--emulator', '--rig',
                 rig_file, '--scenario', 'identify', '--out', str(out), '--quiet', '--param',
                 'controller.probe_axes=ab', env=fresh_env(), timeout=600)
    assert 'levitated ......... yes' in res.stdout, res.stdout + res.stderr
    got = maglev('identify', str(out), '--report', str(tmp_path / 'report'), env=fresh_env())
    assert got.returncode == 0, got.stderr
    report = json.loads((tmp_path / 'report' / 'identification.json').read_text())
    for name, want in zip(NAMES, values_of(load_rig(rig_file))):
        p = report['parameters'][name]
        if name == 'C_y':
            assert abs(p['value'] - want) < 1.5 * p['ci95'], (name, p)
        else:
            assert abs(p['value'] / want - 1.0) < 0.03, (name, p)
