"""`maglev_tools injector`: plays a load scenario, one limited load per /clock tick."""
from __future__ import annotations

from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from maglev_msgs_py import contract as c
from maglev_msgs_py.convert import clock_from_wire, load_to_wire
from maglev_msgs_py.node.diagnostics import OK, WARN, Diagnostics
from maglev_msgs_py.node.params import Tunable, declare, tunable
from maglev_msgs_py.node.runtime import accept, publisher, run, subscribe
from maglev_msgs_py.types import Load
from maglev_plant.rig import load_rig
from maglev_plant.scenario import ScenarioPlayer, load_scenario


class InjectorNode(Node):
    def __init__(self) -> None:
        super().__init__('injector', namespace=c.DEFAULT_NAMESPACE)
        rig = load_rig(declare(self, 'rig_file', '', 'rig parameter file (empty: default)')
                       or None)
        self.rig = rig
        name = declare(self, 'scenario', 'step100', 'scenario name or YAML file; live: a new '
                       'one plays from its start at the next sample (within the rig\'s load '
                       'limits, reached at the limited rate)', read_only=False)
        paused = declare(self, 'paused', False, 'live: true makes the scenario\'s time stand '
                         'still (the load holds where it is), false lets it go on',
                         read_only=False)
        self.sc = load_scenario(name, rig)              # refused above the rig's load limits
        self.player = ScenarioPlayer(self.sc, rig)
        if paused:
            self.player.pause()
        self._next_sc = None
        tunable(self, {'scenario': Tunable(self._check_scenario, self._replace),
                       'paused': Tunable(lambda v: None if isinstance(v, bool) else
                                         'write true or false',
                                         lambda v: self.player.pause() if v else
                                         self.player.resume())})
        self.period_ns = int(round(rig.period * 1e9))
        self.pub = publisher(self, WrenchStamped, c.LOAD)
        subscribe(self, Clock, c.CLOCK, self._on_clock, raw=True)
        self.diag = Diagnostics(self)
        self.last_k = -1
        self.last_msg: bytes | None = None
        self.count = 0
        self.get_logger().info(f'injector: scenario {self.sc.name!r}, {self.sc.duration:g} s')

    def _check_scenario(self, name) -> str | None:
        """Load the new scenario (kept for :meth:`_replace`), or say why it cannot be."""
        try:
            self._next_sc = load_scenario(str(name), self.rig)
        except ValueError as exc:
            return str(exc)
        return None

    def _replace(self, name) -> None:
        self.sc = self._next_sc
        self.player.replace(self.sc)

    def _on_clock(self, raw: bytes) -> None:
        t = accept(self, clock_from_wire, raw, '/clock')
        if t is None:
            return
        k = int(round(t / self.period_ns))
        if k <= self.last_k:
            if k == self.last_k and self.last_msg is not None:   # resent sample
                self.pub.publish(self.last_msg)
            return
        w = self.player.load(k)
        self.last_k = k
        self.last_msg = load_to_wire(Load(k * self.period_ns, float(w[0]), float(w[1])))
        self.pub.publish(self.last_msg)
        self.count += 1
        if self.count % 1000 == 0:
            clamped = self.player.limiter.clamped
            self.diag.publish(WARN if clamped else OK,
                              'paused' if self.player.paused else 'playing', scenario=self.sc.name,
                              loads=self.count, force_y=f'{w[0]:.3f}', torque_z=f'{w[1]:.3f}',
                              limited_samples=clamped)


def main(args=None) -> int:
    return run(InjectorNode, args)
