"""Executables where `ros2 run` looks, parameters, clean shutdown, realtime."""
import signal
import time

import pytest
import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rigprocs import fresh_env, maglev, ran_through, start, stop, wait_for

from maglev_tools.analysis.pipeline import analyze_bag
from maglev_tools.run.plan import find_executable

NODES = [('maglev_plant', 'plant_sim'), ('maglev_controller', 'observer'),
         ('maglev_controller', 'controller'), ('maglev_tools', 'injector'),
         ('maglev_tools', 'recorder'), ('maglev_tools', 'rig')]


@pytest.mark.parametrize('package, executable', NODES)
def test_executable_is_where_ros2_run_looks(package, executable):
    from ament_index_python.packages import get_package_prefix, get_resource
    get_resource('packages', package)                  # registered in the ament index
    path = find_executable(package, executable)
    assert path == (__import__('pathlib').Path(get_package_prefix(package)) / 'lib' / package
                    / executable)


@pytest.mark.parametrize('package, executable, extra', [
    ('maglev_plant', 'plant_sim', []), ('maglev_controller', 'observer', []),
    ('maglev_controller', 'controller', []), ('maglev_tools', 'injector', []),
    ('maglev_tools', 'recorder', ['-p', 'output:={tmp}/bag'])])
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_node_ends_cleanly_on_signal(tmp_path, package, executable, extra, sig):
    log = tmp_path / 'node.log'
    cmd = [str(find_executable(package, executable)), '--ros-args',
           *[e.replace('{tmp}', str(tmp_path)) for e in extra]]
    proc = start(cmd, fresh_env(), log)
    wait_for(lambda: 'INFO' in log.read_text() or proc.poll() is not None, 60, what='start-up')
    assert proc.poll() is None, log.read_text()
    assert stop(proc, sig) == 0, log.read_text()


@pytest.mark.parametrize('args, fragment', [
    (['-p', 'mode:=warp'], "mode = 'warp'; allowed: lockstep, realtime"),
    (['-p', 'rate:=-5.0'], 'rate'),
    (['-p', 'rig_file:=/nonexistent.yaml'], 'cannot read the rig file'),
    (['-p', 'watchdog_periods:=0'], 'watchdog_periods'),
])
def test_invalid_parameters_are_rejected_at_start(tmp_path, args, fragment):
    log = tmp_path / 'sim.log'
    proc = start([str(find_executable('maglev_plant', 'plant_sim')), '--ros-args', *args],
                 fresh_env(), log)
    assert proc.wait(60) != 0
    assert fragment in log.read_text()


def test_set_parameters_is_refused_with_a_reason(tmp_path):
    env = fresh_env()
    log = tmp_path / 'ctl.log'
    proc = start([str(find_executable('maglev_controller', 'controller')), '--ros-args'],
                 env, log)
    import os
    old = os.environ.get('ROS_DOMAIN_ID')
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    rclpy.init()
    try:
        node = rclpy.create_node('param_probe')
        cli = node.create_client(SetParameters, '/maglev/controller/set_parameters')
        assert cli.wait_for_service(timeout_sec=30)
        def set_string(name: str, value: str):
            req = SetParameters.Request(parameters=[Parameter(
                name=name, value=ParameterValue(type=ParameterType.PARAMETER_STRING,
                                                string_value=value))])
            fut = cli.call_async(req)
            rclpy.spin_until_future_complete(node, fut, timeout_sec=30)
            return fut.result().results[0]
        result = set_string('rig_file', '/tmp/other.yaml')        # read-only
        assert not result.successful and 'read-only' in result.reason, result.reason
        result = set_string('gains_file', str(tmp_path / 'none.yaml'))   # live, bad value
        assert not result.successful
        assert 'gains_file:' in result.reason and 'cannot read' in result.reason, result.reason
        node.destroy_node()
    finally:
        rclpy.shutdown()
        if old is not None:
            os.environ['ROS_DOMAIN_ID'] = old
        assert stop(proc) == 0


@pytest.mark.realtime
def test_realtime_short_run_levitates_and_reports_late_commands(tmp_path):
    out = tmp_path / 'rt'
    res = maglev('run', '--mode', 'realtime', '--duration', '3', '--out', str(out), '--quiet',
                 env=fresh_env())
    assert ran_through(res.returncode, res.stdout), res.stdout + res.stderr
    r = analyze_bag(out / 'bag')
    assert r.metrics['verdict']['levitated']
    final = [d for d in r.data.diagnostics if d['name'] == 'maglev/plant_sim'
             and d['values'].get('final') == 'True'][-1]['values']
    on_time, late = int(final['commands_on_time']), int(final['commands_late'])
    warmup = 200                             # paced by the graph, not counted
    assert on_time + late >= 3000 - warmup - 2   # every wall-clock tick counted
    assert final['watchdog'] == 'ok'
    print(f'realtime 3 s: on time {on_time}, late {late}, missing {final["commands_missing"]}')


def test_a_failing_realtime_tick_ends_the_plant_with_an_error(monkeypatch):
    """An exception in the wall-clock tick is not silent: ERROR diagnostics and
    exit code 6 (NodeExit.TICK_FAILED) instead of a node that stops ticking unseen."""
    from maglev_msgs_py.exitcodes import REASONS, NodeExit
    from maglev_msgs_py.node.runtime import StopNode
    from maglev_plant.sim_node import PlantSimNode
    monkeypatch.setenv('ROS_DOMAIN_ID', fresh_env()['ROS_DOMAIN_ID'])
    rclpy.init(args=['--ros-args', '-p', 'mode:=realtime', '-p', 'duration:=1.0'])
    try:
        node = PlantSimNode()
        sent = []
        monkeypatch.setattr(node.diag, 'publish', lambda level, msg, **v: sent.append((level, msg)))

        def broken(*args):
            raise RuntimeError('model blew up')
        monkeypatch.setattr(node.sim, 'advance', broken)
        node.started = True
        node.pacer.next_due = time.perf_counter_ns()   # due now
        node._realtime_tick()                      # what the spin loop calls
        assert node.finished and node.tick_error == 'RuntimeError: model blew up'
        with pytest.raises(StopNode) as stop_:
            node._finish()
        assert stop_.value.code == NodeExit.TICK_FAILED and 'tick failed' in REASONS[6]
        assert sent[-1][1] == 'realtime tick failed: RuntimeError: model blew up'
        from diagnostic_msgs.msg import DiagnosticStatus
        assert sent[-1][0] == DiagnosticStatus.ERROR
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
