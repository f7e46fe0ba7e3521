"""Each node's CPU report on /diagnostics and what the analysis makes of them (no ROS)."""
from __future__ import annotations

import pytest
from numpy.testing import assert_allclose

from maglev_msgs_py.node.cpu import CpuUse, realtime_share_limit
from maglev_tools.analysis.cpu import AT_LIMIT, cpu_use, format_cpu


@pytest.mark.parametrize('runtime, period, expected', [
    ('950000', '1000000', 0.95), ('-1', '1000000', 1.0), ('1000000', '1000000', 1.0),
    ('garbage', '1000000', None)])
def test_the_kernels_realtime_budget_is_read(tmp_path, runtime, period, expected):
    rt, per = tmp_path / 'rt', tmp_path / 'per'
    rt.write_text(runtime + '\n')
    per.write_text(period + '\n')
    assert realtime_share_limit(rt, per) == expected
    assert realtime_share_limit(tmp_path / 'absent', per) is None


def test_the_cpu_share_is_the_cpu_time_over_the_wall_time_since_the_last_report():
    clock, cpu = [100.0], [5.0]
    use = CpuUse(clock=lambda: clock[0], cpu=lambda: cpu[0])
    clock[0], cpu[0] = 102.0, 6.5          # 1.5 s of CPU in 2 s
    r = use.report()
    assert_allclose(float(r['cpu_percent']), 75.0)
    assert r['realtime'] in ('yes', 'no') and int(r['cpus']) >= 1
    clock[0], cpu[0] = 103.0, 7.5          # the next report: only the new second
    assert_allclose(float(use.report()['cpu_percent']), 100.0)


def test_a_real_process_reports_what_it_burnt():
    use = CpuUse()
    x = 0
    for i in range(2_000_000):             # CPU-bound: close to one CPU
        x += i
    assert 20.0 < float(use.report()['cpu_percent']) <= 100.0 * int(use.report()['cpus'])


def _reports(name, percents, realtime='yes', cpus='2', limit='0.95'):
    return [{'name': f'maglev/{name}', 'level': 0, 'message': 'running',
             'values': {'cpu_percent': str(p), 'realtime': realtime, 'cpus': cpus,
                        'rt_share_limit': limit}} for p in percents]


def test_per_node_figures_leave_out_the_start_up_and_the_exit():
    diags = _reports('plant_sim', [300.0, 70, 72, 74, 5.0]) + _reports('observer', [90, 30, 40])
    got = cpu_use(diags, realtime_run=True)
    assert got['nodes']['plant_sim'] == {'median_percent': 72, 'max_percent': 74, 'reports': 3,
                                         'realtime': True}
    assert got['nodes']['observer']['median_percent'] == 30
    assert_allclose(got['realtime_percent'], 102)
    assert_allclose(got['realtime_budget_percent'], 190)
    assert got['at_limit'] is False


def test_a_loop_at_the_kernels_realtime_budget_is_said_to_be_at_the_limit():
    diags = (_reports('plant_sim', [0, 85, 85, 0]) + _reports('observer', [0, 45, 45, 0])
             + _reports('controller', [0, 45, 45, 0])
             + _reports('injector', [0, 50, 50, 0], realtime='no'))
    got = cpu_use(diags, realtime_run=True)
    assert got['realtime_percent'] == 175 >= AT_LIMIT * 190         # 175 of 190: at the limit
    assert got['at_limit'] is True and got['total_percent'] == 225
    line = format_cpu(got)
    assert 'AT THE LIMIT' in line and '175 % of the 190 %' in line and '--rate' in line
    assert line.index('plant_sim') < line.index('injector') < line.index('observer')
    lockstep = cpu_use(diags, realtime_run=False)       # busy by design: no verdict
    assert lockstep['at_limit'] is None and 'LIMIT' not in format_cpu(lockstep)


def test_bags_without_cpu_reports_or_with_unusable_ones():
    assert cpu_use([{'name': 'maglev/recorder', 'values': {'lost': '0'}}], True) is None
    assert cpu_use(_reports('plant_sim', ['nan', 'x', '-3']), True) is None
    one = cpu_use(_reports('plant_sim', [50.0]), True)        # a single report: used as is
    assert one['nodes']['plant_sim']['median_percent'] == 50.0
    no_limit = cpu_use(_reports('plant_sim', [50.0], limit='x'), True)
    assert 'realtime_budget_percent' not in no_limit and 'kernel' not in format_cpu(no_limit)
