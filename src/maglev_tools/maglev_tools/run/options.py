"""The options of a run, described once: `maglev run`'s flags and the launch arguments.

Each option has one name, one default, one description. `maglev run` (supervisor.py) builds
its argparse flags from :data:`ARGUMENTS`; `ros2 launch maglev_tools rig.launch.py`
declares one launch argument per option with the same description and reads the values
back with :func:`from_launch` (launch arguments are text).
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import yaml

from maglev_msgs_py.contract import DEFAULT_NAMESPACE
from maglev_tools.run.graph import COMPOSE_DEFAULT, MODES, PLANTS, RunOptions


class RunArgumentError(ValueError):
    """A run option that cannot be read (names the option, the value and the fix)."""


@dataclass(frozen=True)
class Argument:
    """One run option. ``kind``: text, number (float), integer, switch (off by default),
    or setting (on by default; `maglev run` has a --no-... flag, launch takes true/false)."""

    name: str
    help: str
    default: str = ''
    kind: str = 'text'
    choices: tuple[str, ...] = ()
    flag: str = ''            # the `maglev run` flag if not --<name>
    metavar: str = ''

    @property
    def launch_default(self) -> str:
        return {'switch': 'false', 'setting': 'true'}.get(self.kind, self.default)


VIEW_DEFAULT = '127.0.0.1:8765'   # the viewer's address: this machine, Foxglove's port

ARGUMENTS: tuple[Argument, ...] = (
    Argument('plant', 'the plant side: sim (the simulator) or hardware (the I/O board driver)',
             'sim', choices=tuple(PLANTS)),
    Argument('mode', 'lockstep (the plant waits for every answer; deterministic) or realtime '
             '(the wall clock; the only mode of the hardware)', 'lockstep', choices=MODES),
    Argument('rig', 'rig parameter file (default: the shipped rig.yaml)'),
    Argument('scenario', 'scenario name or YAML file', 'step100'),
    Argument('rate', 'loop rate [Hz] (default: the rig\'s loop rate)', kind='number'),
    Argument('duration', 'run length [s] (default: the scenario\'s duration)', kind='number'),
    Argument('out', 'run folder (default: runs/<time>-<scenario>)'),
    Argument('seed', 'random seed of the simulator\'s noise', '0', kind='integer'),
    Argument('gains', 'gains file (default: design the controller now)'),
    Argument('poles', 'pole set file for the design (default: the shipped poles.yaml)'),
    Argument('namespace', 'ROS namespace of every node and topic', DEFAULT_NAMESPACE),
    Argument('param', 'override a node parameter, NODE.NAME=VALUE (maglev run: repeat the '
             'flag; launch: several separated by spaces)', metavar='NODE.NAME=VALUE'),
    Argument('compose', 'run these nodes in one process (`maglev_tools container`), '
             'comma-separated; "plant" stands for the run\'s plant (maglev run: --compose '
             f'alone means {",".join(COMPOSE_DEFAULT)})', metavar='NODES'),
    Argument('view', 'serve the rig live to Foxglove (WebSocket) at HOST:PORT (maglev run: '
             f'--view alone means {VIEW_DEFAULT}; README: what another host than 127.0.0.1 '
             'exposes)', metavar='HOST:PORT'),
    Argument('enable', 'hardware: drive the amplifiers once the loop runs (an explicit step)',
             kind='switch'),
    Argument('emulator', 'hardware: also start the board emulator on 127.0.0.1 (implies '
             'enable)', kind='switch'),
    Argument('network', 'allow DDS discovery beyond this machine (README: the risk)',
             kind='switch'),
    Argument('horizon_feedback', 'the plant side closes the run\'s own gains around the '
             'command horizon while it runs on it (docs/design.md, "Plant-side feedback")',
             kind='setting', flag='--no-horizon-feedback'),
    Argument('priority', 'real-time scheduling (the loop at SCHED_FIFO 50, the recorder at '
             '10 in realtime and at 50 in lockstep, where permitted)', kind='setting',
             flag='--no-realtime-priority'),
)


# `maglev run` flags whose value may be left out: what the flag alone means
OPTIONAL_VALUE = {'compose': ','.join(COMPOSE_DEFAULT), 'view': VIEW_DEFAULT}


@dataclass
class RunChoice:
    """What a user chose: the graph's options plus how the processes run."""

    options: RunOptions
    network: bool = False
    priority: bool = True


def overrides(items: list[str]) -> dict[str, dict]:
    """``['controller.saturation_alarm=0.5']`` -> ``{'controller': {'saturation_alarm': 0.5}}``."""
    out: dict[str, dict] = {}
    for item in items:
        m = re.fullmatch(r'(\w+)\.(\w+)=(.*)', item)
        if not m:
            raise RunArgumentError(f'param {item!r}: write NODE.NAME=VALUE, e.g. '
                                   f'controller.gains_file=g.yaml')
        out.setdefault(m[1], {})[m[2]] = yaml.safe_load(m[3])
    return out


def choose(values: dict) -> RunChoice:
    """A :class:`RunChoice` from typed values by option name (argparse's namespace as a
    dict, or :func:`from_launch`)."""
    o = RunOptions(plant=values['plant'], mode=values['mode'], rig=values['rig'],
                   scenario=values['scenario'], rate=values['rate'],
                   duration=values['duration'], out=values['out'], seed=values['seed'],
                   gains=values['gains'], poles=values['poles'],
                   namespace=values['namespace'], overrides=overrides(values['param']),
                   enable=values['enable'], emulator=values['emulator'],
                   compose=tuple(n for n in values['compose'].split(',') if n),
                   view=values['view'], horizon_feedback=values['horizon_feedback'])
    return RunChoice(o, values['network'], values['priority'])


def from_launch(text: dict[str, str]) -> RunChoice:
    """The launch arguments (text) as a :class:`RunChoice`."""
    values: dict = {}
    for a in ARGUMENTS:
        raw = text.get(a.name, a.launch_default).strip()
        if a.kind in ('switch', 'setting'):
            if raw.lower() not in ('true', 'false', '1', '0', 'yes', 'no'):
                raise RunArgumentError(f'{a.name}:={raw!r}: write true or false')
            values[a.name] = raw.lower() in ('true', '1', 'yes')
        elif a.kind in ('number', 'integer'):
            try:
                values[a.name] = (None if not raw else
                                  float(raw) if a.kind == 'number' else int(raw))
            except ValueError:
                raise RunArgumentError(f'{a.name}:={raw!r}: write a'
                                       f'{" number" if a.kind == "number" else "n integer"}'
                                       f'{" or leave it out" if not a.default else ""}') from None
        elif a.choices and raw not in a.choices:
            raise RunArgumentError(f'{a.name}:={raw!r}; allowed: {", ".join(a.choices)}')
        else:
            values[a.name] = raw
    values['param'] = values['param'].split()
    return choose(values)


def add_arguments(p) -> None:
    """`maglev run`'s flags, one per :data:`ARGUMENTS` entry."""
    for a in ARGUMENTS:
        flag = a.flag or f'--{a.name}'
        if a.kind == 'switch':
            p.add_argument(flag, action='store_true', help=a.help)
        elif a.kind == 'setting':
            p.add_argument(flag, dest=a.name, action='store_false', help=f'turn off {a.help}')
        elif a.name == 'param':
            p.add_argument(flag, action='append', default=[], metavar=a.metavar, help=a.help)
        elif a.name in OPTIONAL_VALUE:
            p.add_argument(flag, nargs='?', const=OPTIONAL_VALUE[a.name], default='',
                           metavar=a.metavar, help=a.help)
        else:
            kind = {'number': float, 'integer': int}.get(a.kind, str)
            default = kind(a.default) if a.default else (None if a.kind == 'number' else '')
            p.add_argument(flag, type=kind, default=default, help=a.help,
                           **({'choices': a.choices} if a.choices else {}),
                           **({'metavar': a.metavar} if a.metavar else {}))
