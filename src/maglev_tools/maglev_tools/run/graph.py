"""The rig graph, described once: which nodes, their parameters and names.

`maglev run` (supervisor.py) and `ros2 launch maglev_tools rig.launch.py` both turn this
description into processes; neither holds a node list of its own.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from maglev_msgs_py.contract import DEFAULT_NAMESPACE, PLANT_NODE, check_namespace
from maglev_msgs_py.node import gate, matching
from maglev_msgs_py.node.stall import STALLS_FILE

# a run's `plant` -> (package, executable); each executable is named as its node
PLANTS = {plant: ('maglev_plant', node) for plant, node in PLANT_NODE.items()}
MODES = ('lockstep', 'realtime')
PROGRESS_FILE = 'progress'      # the plant side's newest sample (maglev_msgs_py.node.progress)
# the folder of the nodes' reports of their matched peers: the plant side sends its first
# sample once every link is matched on both sides (maglev_msgs_py.node.matching)
MATCHED_DIR = 'matched'
DRIVER_READY = 'driver.ready'   # the driver matched the graph: the board emulator may start
# the bring-up writes this file once the graph check passed: the processes it started
# while the check ran join the domain (maglev_msgs_py.node.gate)
START_GATE = 'start.gate'
VIEW_ADDRESS = 'viewer.address'   # the viewer's ws:// address, once it listens


@dataclass
class RunOptions:
    """What a user chooses for one run (the `maglev run` flags / launch arguments)."""

    plant: str = 'sim'
    mode: str = 'lockstep'
    rig: str = ''
    scenario: str = 'step100'
    rate: float | None = None       # Hz; None: the rig's loop rate
    duration: float | None = None   # s; None: the scenario's duration
    out: str = ''              # run folder; '': runs/<timestamp>-<scenario>
    seed: int = 0
    gains: str = ''            # gains file; '': design at preparation
    poles: str = ''
    namespace: str = DEFAULT_NAMESPACE
    watchdog_periods: int = 100
    flush_interval: float = 0.5
    enable: bool = False       # hardware: drive the amplifiers (explicit)
    emulator: bool = False     # hardware: also start the board emulator on 127.0.0.1
    compose: tuple[str, ...] = ()   # nodes to run in one process (`maglev_tools container`)
    view: str = ''             # HOST:PORT of the live viewer (maglev_tools viewer); '': none
    horizon_feedback: bool = True   # the plant side's feedback around the command horizon
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)  # node -> {param: v}

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise ValueError(f'plant = {self.plant!r}; allowed: {", ".join(PLANTS)}')
        if self.mode not in MODES:
            raise ValueError(f'mode = {self.mode!r}; allowed: {", ".join(MODES)}')
        for name, value in (('rate', self.rate), ('duration', self.duration)):
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f'{name} = {value!r} must be a positive number '
                                 f'({"Hz" if name == "rate" else "s"}); leave it out for the '
                                 f'{"rig loop rate" if name == "rate" else "scenario duration"}')
        check_namespace(self.namespace)
        if self.view:
            from maglev_tools.view.address import parse_address
            parse_address(self.view)        # ViewAddressError (a ValueError) names the fix
        if self.plant == 'hardware' and self.mode != 'realtime':
            raise ValueError('the hardware samples on its own clock: use --mode realtime '
                             'with --plant hardware')


@dataclass
class NodeSpec:
    package: str
    executable: str
    name: str
    parameters: dict[str, Any]
    params_file: Path | None = None
    members: dict[str, dict[str, Any]] = field(default_factory=dict)  # composed: node -> params
    arguments: list[str] = field(default_factory=list)   # before --ros-args

    def params_document(self) -> dict:
        """The ROS 2 parameters file of this process: one section per node it runs."""
        if self.members:
            return {f'/**/{n}': {'ros__parameters': p} for n, p in self.members.items()}
        return {'/**': {'ros__parameters': self.parameters}}

    @property
    def node_names(self) -> tuple[str, ...]:
        return tuple(self.members) or (self.name,)


# watchers: nodes that only look on (the live viewer). Their exit, whatever its code, never
# ends a run or fails it: the summary notes it and the loop and the bag go on
WATCHERS = ('viewer',)


def failed_nodes(codes: dict[str, int | None]) -> list[str]:
    """The nodes whose exit ``codes`` (None: still running) fail the run: a watcher's never
    does (:func:`maglev_msgs_py.exitcodes.failed` for the others)."""
    from maglev_msgs_py.exitcodes import failed
    return [n for n, c in codes.items() if failed(c) and n not in WATCHERS]


LIFECYCLE = 'lifecycle'    # the process that drives the hardware driver's transitions
EMULATOR = 'board_emulator'   # the board's stand-in (not a ROS node), --emulator


def stop_order(processes) -> list[list[str]]:
    """The groups a run's ``processes`` (names) are stopped in: the nodes, then the
    recorder (it takes what they still send), then a board emulator (by then the computer
    has been silent longer than the board's hold: it went to its safe state by itself)."""
    names = list(processes)
    return [[n for n in names if n not in ('recorder', EMULATOR)],
            [n for n in names if n == 'recorder'], [n for n in names if n == EMULATOR]]


def driver_transitions(o: RunOptions) -> tuple[str, ...]:
    """The lifecycle transitions that bring the hardware driver up once it has matched the
    graph (maglev_tools.run.lifecycle): configure (socket, board handshake), then activate
    (amplifiers) only if asked for (--enable, or --emulator); none for the simulator."""
    if o.plant != 'hardware':
        return ()
    return ('configure', 'activate') if (o.enable or o.emulator) else ('configure',)


def gate_env(run_dir: Path, spec: NodeSpec, nodes: list[NodeSpec]) -> dict[str, str]:
    """The start gate of ``spec``'s process (maglev_msgs_py.node.gate): the run folder's
    :data:`START_GATE`, which the bring-up creates once its graph check passed; every
    process starts at once and waits there. And, but for a watcher's, where its nodes
    report their matched peers and whose reports the plant side waits for before its first
    sample (maglev_msgs_py.node.matching): every node of the run but the watchers."""
    env = {gate.ENV: str(run_dir / START_GATE)}
    if spec.name in WATCHERS:
        return env
    names = [n for s in nodes if s.name not in WATCHERS for n in s.node_names]
    return {**env, matching.ENV_DIR: str(run_dir / MATCHED_DIR),
            matching.ENV_NODES: ','.join(names)}


def describe(o: RunOptions, run_dir: Path, rig_file: Path, gains_file: Path,
             scenario_file: Path, duration: float) -> list[NodeSpec]:
    """The nodes of one run, in start order (the plant last: it starts the clock)."""
    from maglev_plant.appliedlog import APPLIED_FILE  # (numpy: not before the graph check)
    sim_time = {'use_sim_time': True}
    common = {'rig_file': str(rig_file)}
    pkg, exe = PLANTS[o.plant]
    # the plant side's copy of the law's gains, for its feedback on the horizon (all 0: off)
    feedback = {'horizon_feedback_gain': feedback_gain(gains_file) if o.horizon_feedback
                else [0.0] * 12}
    nodes = [
        NodeSpec('maglev_tools', 'recorder', 'recorder', {
            'output': str(run_dir / 'bag'), 'context_file': str(run_dir / 'context.yaml'),
            'flush_interval': o.flush_interval}),
        NodeSpec('maglev_controller', 'observer', 'observer',
                 {**common, 'gains_file': str(gains_file), **sim_time}),
        NodeSpec('maglev_controller', 'controller', 'controller',
                 {**common, 'gains_file': str(gains_file), **sim_time}),
        NodeSpec('maglev_tools', 'injector', 'injector',
                 {**common, 'scenario': str(scenario_file), **sim_time}),
        NodeSpec(pkg, exe, exe, {
            **common, 'mode': o.mode, 'seed': int(o.seed), 'duration': float(duration),
            'scenario': str(scenario_file),          # its track and motion, if it has any
            'watchdog_periods': o.watchdog_periods, 'stop_after_trip': 0.5, **feedback,
            'clock_divider': 1 if o.mode == 'lockstep' else 10,   # realtime: 100 Hz at 1 kHz
            'wait_for_load': o.mode == 'lockstep', 'wait_recorder': True,
            # no grace: every node reports its side matched (gate_env), and the graph
            # check looked for another graph before any node joined
            'start_grace': 0.0,
            'progress_file': str(run_dir / PROGRESS_FILE),
            'applied_file': str(run_dir / APPLIED_FILE),
            **({'stall_file': str(run_dir / STALLS_FILE)} if o.mode == 'realtime' else {})})
        if o.plant == 'sim' else
        NodeSpec(pkg, exe, exe, {
            **common, 'duration': float(duration),
            **(emulator_addresses() if o.emulator else {}),
            'ready_file': str(run_dir / DRIVER_READY), 'wait_recorder': True, **feedback,
            'progress_file': str(run_dir / PROGRESS_FILE),
            'applied_file': str(run_dir / APPLIED_FILE)}),
    ]
    if o.view:          # a watcher, before the plant (which starts the clock, last)
        from maglev_tools.view.address import parse_address
        host, port = parse_address(o.view)
        nodes.insert(-1, NodeSpec('maglev_tools', 'viewer', 'viewer', {
            **common, 'gains_file': str(gains_file),
            'context_file': str(run_dir / 'context.yaml'), 'host': host, 'port': port,
            'address_file': str(run_dir / VIEW_ADDRESS), **sim_time}))
    names = [spec.name for spec in nodes]
    unknown = set(o.overrides) - set(names)
    if unknown:
        raise ValueError(f'--param for {", ".join(sorted(unknown))}: no such node in this run; '
                         f'nodes: {", ".join(names)}')
    for spec in nodes:
        spec.parameters.update(o.overrides.get(spec.name, {}))
    if o.compose:
        nodes = compose(nodes, o.compose)
    return nodes


def feedback_gain(gains_file: Path) -> list[float]:
    """The ``horizon_feedback_gain`` parameter of the plant side for this gains file:
    :func:`maglev_plant.horizon_feedback.plant_side_gain` of its ``K``, row-major."""
    from maglev_controller.gains import load_gains
    from maglev_plant.horizon_feedback import plant_side_gain
    return [float(v) for v in plant_side_gain(load_gains(gains_file).K).ravel()]


COMPOSE_DEFAULT = ('observer', 'controller')
# nodes `maglev_tools container` can run together: name -> module:class
COMPOSABLE = {
    'plant_sim': 'maglev_plant.sim_node:PlantSimNode',
    'hardware_driver': 'maglev_plant.hardware_node:HardwareDriverNode',
    'observer': 'maglev_controller.observer_node:ObserverNode',
    'controller': 'maglev_controller.controller_node:ControllerNode',
    'injector': 'maglev_tools.nodes.injector:InjectorNode',
}


def compose(nodes: list[NodeSpec], names: tuple[str, ...]) -> list[NodeSpec]:
    """Replace the processes of the nodes ``names`` ('plant' stands for the run's plant) by
    one `maglev_tools container` process, at the place of the last of them in the start
    order (so a composed plant still starts last)."""
    plant = nodes[-1].name
    members = tuple(dict.fromkeys(plant if n == 'plant' else n for n in names))
    bad = [n for n in members if n not in COMPOSABLE or n not in {s.name for s in nodes}]
    if bad or len(members) < 2:
        raise ValueError(f'--compose {",".join(names)}: give two or more of '
                         f'{", ".join(s.name for s in nodes if s.name in COMPOSABLE)} '
                         f'(or plant){"; not composable here: " + ", ".join(bad) if bad else ""}')
    parts = {s.name: s for s in nodes}
    order = [s.name for s in nodes if s.name in members]     # start order
    last = order[-1]
    out = []
    for spec in nodes:
        if spec.name == last:
            out.append(NodeSpec('maglev_tools', 'container', '+'.join(order), {},
                                members={n: parts[n].parameters for n in order},
                                arguments=order))
        elif spec.name not in members:
            out.append(spec)
    return out


def emulator_addresses() -> dict[str, str]:
    """The driver's two UDP addresses for a run with the board emulator: free ports on
    127.0.0.1 chosen now, clear of every domain's Fast DDS ports (the emulator gets the
    same). Fixed ports (the driver's defaults 47800/47801) collide with the ports Fast DDS
    computes for domain ids near 161; a real board keeps its configured addresses."""
    from maglev_msgs_py.discovery import free_udp_port
    ports = [free_udp_port()]
    ports.append(free_udp_port(avoid=ports))
    return {'local_address': f'127.0.0.1:{ports[0]}', 'board_address': f'127.0.0.1:{ports[1]}'}
