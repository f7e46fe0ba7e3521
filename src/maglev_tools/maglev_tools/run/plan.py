"""The run folder of `maglev run` and of the launch file (no rclpy): everything validated
and written before a process starts (rig, scenario, gains, parameter files, context),
behind the graph check and this run's lock; and the commands of the processes that are
not nodes (the lifecycle helper, the board emulator)."""
from __future__ import annotations

import datetime as dt
import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import yaml

from maglev_tools.run.graph import (
    DRIVER_READY,
    MATCHED_DIR,
    NodeSpec,
    RunOptions,
    describe,
    driver_transitions,
)
from maglev_tools.run.occupied import claim_graph, occupancy, refuse_occupied, start_occupancy_check

MIN_FREE_BYTES = 200 * 2 ** 20


class RunError(ValueError):
    """A run cannot be prepared or started."""


def find_executable(package: str, executable: str) -> Path:
    """Where `ros2 run` looks: <prefix of package in the ament index>/lib/<package>/<exe>."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        prefix = get_package_prefix(package)
    except (PackageNotFoundError, OSError, KeyError):
        raise RunError(f'package {package!r} is not in the ament index (AMENT_PREFIX_PATH); '
                       f'build the workspace and `source env.sh`') from None
    path = Path(prefix) / 'lib' / package / executable
    if not os.access(path, os.X_OK):
        raise RunError(f'{package} has no executable {executable!r} at {path}')
    return path


@dataclass
class RunPlan:
    run_dir: Path
    namespace: str
    nodes: list[NodeSpec]
    duration: float
    transitions: tuple[str, ...] = ()     # of the hardware driver, once it matched the graph
    rate: float = 1000.0                  # Hz, the run's loop rate (its rig file's)
    mode: str = 'lockstep'                # graph.MODES


def _check_writable(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / '.write-test'
        probe.write_bytes(b'x')
        probe.unlink()
    except OSError as exc:
        raise RunError(f'cannot write to {folder}: {exc.strerror}; choose another --out') from None
    free = shutil.disk_usage(folder).free
    if free < MIN_FREE_BYTES:
        raise RunError(f'only {free / 2**20:.0f} MiB free in {folder}; a run needs at least '
                       f'{MIN_FREE_BYTES / 2**20:.0f} MiB')


def prepare_run(o: RunOptions, root: Path | None = None) -> RunPlan:
    """Validate everything and write the run folder; nothing is started here."""
    from maglev_controller.design import load_poles
    from maglev_controller.gaincache import write_designed_gains
    from maglev_controller.gains import load_gains
    from maglev_plant.files import write_rig_file
    from maglev_plant.rig import load_rig
    from maglev_plant.scenario import load_scenario, resolve_scenario_path
    rig = load_rig(o.rig or None)
    sc_path = resolve_scenario_path(o.scenario)
    sc = load_scenario(sc_path, rig)   # limits checked again below with the run's rig
    if sc.track is not None and o.plant == 'hardware':
        raise RunError(f'scenario {sc.name!r} runs on a track ({sc.track.name}): the rig\'s '
                       'drive is not driven by this software; run it with the simulator '
                       '(--plant sim) or `maglev sim`')
    if o.out:
        run_dir = Path(o.out)
    else:
        stamp = dt.datetime.now().strftime('%Y%m%d-%H%M%S')
        run_dir = (root or Path.cwd()) / 'runs' / f'{stamp}-{sc.name}'
    _check_writable(run_dir)
    if (run_dir / 'bag').exists():
        raise RunError(f'{run_dir / "bag"} exists already; choose another --out')
    (run_dir / DRIVER_READY).unlink(missing_ok=True)    # of an earlier start in this folder
    shutil.rmtree(run_dir / MATCHED_DIR, ignore_errors=True)
    (run_dir / 'params').mkdir(exist_ok=True)
    (run_dir / 'logs').mkdir(exist_ok=True)
    rig_file = write_rig_file(                # the run's own, self-contained rig file
        rig, run_dir / 'rig.yaml',
        overrides={'loop': {'rate': float(o.rate)}} if o.rate is not None else None)
    rig = load_rig(rig_file)
    load_scenario(sc_path, rig)
    scenario_file = run_dir / 'scenario.yaml'
    shutil.copyfile(sc_path, scenario_file)
    raw = yaml.safe_load(Path(sc_path).read_text()) if sc.track is not None else None
    if raw and str(raw.get('track', '')).endswith(('.yaml', '.yml')):
        # a track file beside the scenario: into the run folder, and the copy names it
        shutil.copyfile(Path(sc_path).parent / raw['track'], run_dir / 'track.yaml')
        raw['track'] = 'track.yaml'
        scenario_file.write_text(yaml.safe_dump(raw, sort_keys=False))
    gains_file = run_dir / 'gains.yaml'
    if o.gains:
        load_gains(o.gains, rig)                       # refused for another rig
        shutil.copyfile(o.gains, gains_file)
    else:
        write_designed_gains(rig, load_poles(o.poles or None), gains_file)  # cached by rig, poles
    duration = o.duration if o.duration is not None else sc.duration
    late = [f'segments[{i}] (starts at {g.start:g} s)' for i, g in enumerate(sc.segments)
            if g.start >= duration]
    if late:      # a short run on purpose is allowed, but not silently
        print(f'warning: --duration {duration:g} s ends before {", ".join(late)} of scenario '
              f'{sc.name!r}: never applied in this run (the scenario lasts {sc.duration:g} s)',
              file=sys.stderr)
    context = {'rig': rig_file.read_text(), 'rig_name': rig.name, 'rig_digest': rig.digest(),
               'scenario': scenario_file.read_text(), 'scenario_name': sc.name,
               'gains': gains_file.read_text(), 'plant': o.plant, 'mode': o.mode,
               'rate_hz': str(rig.loop.rate), 'seed': str(o.seed), 'duration_s': str(duration),
               'version': _version(), 'started': dt.datetime.now().isoformat(timespec='seconds')}
    (run_dir / 'context.yaml').write_text(yaml.safe_dump(context, sort_keys=False))
    nodes = describe(o, run_dir, rig_file, gains_file, scenario_file, duration)
    for spec in nodes:
        spec.params_file = run_dir / 'params' / f'{spec.name}.yaml'
        spec.params_file.write_text(yaml.safe_dump(spec.params_document(), sort_keys=False))
    return RunPlan(run_dir, o.namespace, nodes, duration, driver_transitions(o),
                   rate=rig.loop.rate, mode=o.mode)


def _version() -> str:
    here = Path(__file__).resolve()
    try:
        out = subprocess.run(['git', 'describe', '--always', '--dirty', '--tags'], cwd=here.parent,
                             capture_output=True, text=True, timeout=5)
        commit = out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ''
    return f'0.1.0+{commit}' if commit else '0.1.0'


EMULATOR_SUMMARY = 'board_emulator.json'   # the emulator's final counts, in the run folder


def emulator_command(plan: RunPlan) -> list[str]:
    """The board emulator of a --emulator run, on the addresses the driver was given."""
    exe = find_executable('maglev_plant', 'board_emulator')
    driver = driver_parameters(plan)
    return [str(exe), '--rig', str(plan.run_dir / 'rig.yaml'), '--scenario',
            str(plan.run_dir / 'scenario.yaml'), '--duration', str(plan.duration + 5.0),
            '--bind', driver.get('board_address', '127.0.0.1:47800'),
            '--computer', driver.get('local_address', '127.0.0.1:47801'),
            '--summary', str(plan.run_dir / EMULATOR_SUMMARY)]


def driver_parameters(plan: RunPlan) -> dict:
    """The hardware driver's parameters in ``plan`` (it runs last, maybe composed)."""
    last = plan.nodes[-1]
    return last.members.get('hardware_driver', last.parameters)


def driver_bound(plan: RunPlan) -> bool:
    """True once the driver's UDP socket is bound (configure is waiting for the board's
    first frame): from /proc/net/udp, read-only, IPv4 as the driver is."""
    import socket
    import struct
    host, _, port = driver_parameters(plan).get('local_address', '127.0.0.1:47801') \
        .rpartition(':')
    want = f'{struct.unpack("<I", socket.inet_aton(socket.gethostbyname(host)))[0]:08X}:' \
           f'{int(port):04X}'
    try:
        lines = Path('/proc/net/udp').read_text().splitlines()[1:]
    except OSError:
        return True              # cannot tell: do not hold the run up
    return any(line.split()[1] == want for line in lines)


def lifecycle_command(plan: RunPlan) -> list[str]:
    """The command that takes the hardware driver through ``plan.transitions``."""
    return [sys.executable, '-m', 'maglev_tools.run.lifecycle',
            f'{plan.namespace.rstrip("/")}/hardware_driver', *plan.transitions]


def guarded_prepare(o: RunOptions, env: dict[str, str], root: Path | None = None,
                    while_checking: Callable[[RunPlan], None] | None = None,
                    check: subprocess.Popen | None = None):
    """The run folder, prepared while the graph check looks for another graph on this
    domain and namespace (``check``, if the caller started it already); then this run's
    lock. ``while_checking(plan)`` runs once the folder is ready, before the check's answer
    (`maglev run` starts its processes there, each held at its start gate). Returns (plan,
    lock): hold the lock for as long as the run lives. Raises :class:`OccupiedError`
    (another run) or RunError."""
    if check is None:
        check = start_occupancy_check(env, o.namespace)
    try:
        plan = prepare_run(o, root=root)
        if while_checking is not None:
            while_checking(plan)
    except BaseException:
        check.kill()
        check.wait()
        raise
    domain, found = occupancy(check)
    lock = claim_graph(domain, o.namespace)
    refuse_occupied(domain, found, o.namespace)
    return plan, lock
