"""Live tuning (issue 16): the parameters that may change while the rig runs do, through
the standard parameter service (what `ros2 param set` calls); the rest are refused with
the reason in their descriptor; every change is on /parameter_events and in the bag."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml
from rigprocs import fresh_env, maglev, wait_for

from maglev_tools.bag.read import read_bag


class Params:
    """A parameter client of our own (rclpy, its own context) in the test's domain."""

    def __init__(self, env: dict[str, str]) -> None:
        import rclpy
        from rclpy.context import Context
        self.rclpy = rclpy
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=int(env['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('live_params_test', context=self.ctx,
                                      start_parameter_services=False)

    def set(self, node: str, name: str, value):
        """(successful, reason) of setting ``name`` on ``node`` (e.g. /maglev/injector)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter
        cli = self.node.create_client(SetParameters, f'{node}/set_parameters')
        assert cli.wait_for_service(timeout_sec=60), node
        req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        future = cli.call_async(req)
        ex = SingleThreadedExecutor(context=self.ctx)
        ex.add_node(self.node)
        ex.spin_until_future_complete(future, timeout_sec=60)
        ex.remove_node(self.node)
        self.node.destroy_client(cli)
        res = future.result().results[0]
        return res.successful, res.reason

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)


def _design(tmp_path, name: str, *args: str) -> str:
    out = tmp_path / name
    res = maglev('design', '--out', str(out), *args, env=fresh_env(), timeout=300)
    assert res.returncode == 0, res.stderr
    return str(out)


def test_live_parameters_change_the_running_graph_and_are_in_the_bag(tmp_path):
    env = fresh_env()
    poles = yaml.safe_load(open(_poles_path()))
    poles['controller'] = ['-40+30j', '-40-30j', '-40+30j', '-40-30j', -250, -250, -6, -6]
    (tmp_path / 'poles2.yaml').write_text(yaml.safe_dump(poles))
    gains2 = _design(tmp_path, 'gains2.yaml', '--poles', str(tmp_path / 'poles2.yaml'))
    gains500 = _design(tmp_path, 'gains500.yaml', '--rate', '500')
    out = tmp_path / 'run'
    proc = subprocess.Popen([sys.executable, '-m', 'maglev_tools.cli', 'run', '--duration',
                             '8', '--out', str(out), '--quiet'], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = out / 'logs' / 'plant_sim.log'
    params = None
    try:
        wait_for(lambda: log.exists() and 'progress 1000' in log.read_text(), 240,
                 what='one simulated second')
        params = Params(env)
        assert params.set('/maglev/injector', 'paused', True) == (True, '')
        assert params.set('/maglev/injector', 'scenario', 'no_such_scenario')[0] is False
        assert params.set('/maglev/controller', 'gains_file', gains2) == (True, '')
        ok, why = params.set('/maglev/controller', 'gains_file', gains500)
        assert not ok and '500 Hz' in why, why                   # another rate: refused
        ok, why = params.set('/maglev/controller', 'horizon_samples', 10)
        assert not ok and 'read-only' in why.lower(), why       # read-only: refused
        ok, why = params.set('/maglev/observer', 'innovation_gate', 5e-4)
        assert ok, why
    finally:
        if params is not None:
            params.close()
        stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stdout + stderr
    assert 'levitated ......... yes' in stdout and 'zero power ........ yes' in stdout, stdout
    bag = read_bag(out / 'bag', decode='generic')
    events = _parameter_events(out / 'bag')
    changed = {(n, p) for n, p in events}
    assert {('/maglev/injector', 'paused'), ('/maglev/controller', 'gains_file'),
            ('/maglev/observer', 'innovation_gate')} <= changed, changed
    assert ('/maglev/controller', 'horizon_samples') not in changed
    # paused at 100 N (after the step at 0.5 s): the load holds from then to the end
    load = bag.columns['load']
    held = load.values[load.stamp_ns > load.stamp_ns[-1] - 4_000_000_000]
    assert np.ptp(held[:, 0]) == 0.0 and held[0, 0] == pytest.approx(100.0)


def _poles_path():
    from maglev_plant.paths import share_path
    return share_path('maglev_controller', 'config', 'poles.yaml')


def _parameter_events(bag) -> list[tuple[str, str]]:
    """(node, parameter) of every changed parameter on /parameter_events in the bag."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    out = []
    with AnyReader([bag], default_typestore=store) as r:
        conns = [c for c in r.connections if c.topic == '/parameter_events']
        for conn, _, raw in r.messages(connections=conns):
            ev = store.deserialize_cdr(raw, conn.msgtype)
            out += [(ev.node, p.name) for p in ev.changed_parameters]
    return out
