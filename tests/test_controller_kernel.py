"""The compiled per-sample cores against the textbook matrix form (no ROS)."""
import numpy as np
import pytest
from numpy.testing import assert_allclose

from maglev_controller.law import ZeroPowerLaw
from maglev_controller.observer import StateObserver
from maglev_controller.sensor_check import SensorLimits


def _readings(n, seed=0):
    rng = np.random.default_rng(seed)
    di = 0.02 * rng.standard_normal((n, 2))
    y = 2e-5 * rng.standard_normal((n, 2))     # small: inside the innovation gate
    return np.hstack([di, y])


def test_observer_is_the_current_form_recursion(default_gains):
    g = default_gains
    obs = StateObserver(g, SensorLimits(frozen_samples=0))
    meas = _readings(200)
    x, q, last = None, np.zeros(2), None
    for m in meas:
        di, y = m[:2], m[2:]
        if last is None:
            prior = np.array([0.0, 0.0, *y])
        else:
            prior = g.Phi @ x + g.G0 @ last + g.G1 @ di
            q = q + g.period * last
        x = prior + g.L @ (y - g.C @ prior)
        last = di
        z, innov = obs.update(m)
        assert_allclose(innov, y - g.C @ prior, rtol=1e-12, atol=1e-18)
        assert_allclose(z, np.concatenate([di, x[:2], q, x[2:]]), rtol=1e-12, atol=1e-15)
    assert obs.valid.all() and not obs.monitor.fault


def test_law_is_state_feedback_with_the_delayed_command(default_gains):
    g = default_gains
    law = ZeroPowerLaw(g)
    d = np.zeros(2)
    for z in 1e-6 * np.random.default_rng(1).standard_normal((50, 8)):   # unsaturated
        u = law.update(z)
        assert_allclose(u, -(g.K[:, :8] @ z + g.K[:, 8:] @ d), rtol=1e-12, atol=1e-15)
        assert_allclose(law.d, u)
        d = u
    assert not law.saturated and law.saturated_count == 0


def test_a_gains_switch_is_bumpless_and_then_the_new_law_rules(default_gains):
    """The controller's live gains_file: at the switch the new law gives what the old one
    would (no bump), from then on the new gains act (u = -K_new [z - q; d])."""
    import copy
    import dataclasses
    g = default_gains
    K2 = g.K * np.array([[1.3], [0.8]])           # another design's gains, same shape
    g2 = dataclasses.replace(g, K=K2)
    zs = 1e-6 * np.random.default_rng(2).standard_normal((60, 8))
    law = ZeroPowerLaw(g)
    for z in zs[:30]:
        law.update(z)
    old = copy.deepcopy(law)
    law.switch(g2, zs[29])
    assert_allclose(law.update(zs[29]), old.update(zs[29]), rtol=1e-9, atol=1e-15)
    d, q = law.d, law.q_offset
    for z in zs[30:]:                             # the new gains, with the offsets of the switch
        zq = z.copy()
        zq[4:6] -= q
        u = law.update(z)
        assert_allclose(u, -(K2 @ np.concatenate([zq, d])), rtol=1e-9, atol=1e-15)
        d = u
    singular = dataclasses.replace(g, K=np.zeros_like(g.K))
    with pytest.raises(ValueError, match='integral gains .* singular'):
        law.switch(singular, zs[-1])


def test_saturated_law_clips_and_holds_the_integral(default_gains):
    law = ZeroPowerLaw(default_gains, saturation_alarm=3)
    z = np.zeros(8)
    z[6] = 1.0                                  # a metre off: far beyond the limit
    for k in range(5):
        z[4] = 0.1 * k                          # integrator keeps growing
        u = law.update(z)
    assert np.all(np.abs(u) == law.limit) and law.saturated
    assert law.saturated_run == 5 and law.alarms == 1 and law.alarm
    assert_allclose(law.q_offset, [0.4, 0.0])   # increments while saturated absorbed
    law.enter_safe_state()
    assert_allclose(law.update(z), 0.0) and law.safe and not law.saturated


@pytest.mark.parametrize('channel', [0, 1])
def test_window_fault_names_the_channel(default_gains, channel):
    lim = SensorLimits(coast_limit=5)
    obs = StateObserver(default_gains, lim)
    meas = _readings(30)
    meas[10:, 2 + channel] = 1.0                # implausible from sample 10 on
    for m in meas:
        obs.update(m)
    mon = obs.monitor
    assert mon.fault and mon.invalid_total[channel] >= 5
    assert mon.reason == f'position sensor {("y_a", "y_b")[channel]}: 5 of the last 10 ' \
                         'samples invalid'
