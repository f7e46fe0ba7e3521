"""`maglev run` (also `ros2 run maglev_tools rig`): the whole graph as separate processes.

Prepares a run folder (rig, scenario, gains, parameter files, context), starts every node
of graph.describe() where `ros2 run` would find it, waits for the plant to finish (or
Ctrl-C), stops the rest in order (recorder last, so it drains), and prints the summary.
"""
from __future__ import annotations

import datetime as dt
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from maglev_msgs_py import discovery, parent, rtsched
from maglev_msgs_py.progress import read_progress

from .completeness import EXIT_INCOMPLETE
from .graph import (DRIVER_READY, EMULATOR, LIFECYCLE, PROGRESS_FILE, RECORDER_READY, NodeSpec,
                    RunOptions, describe, driver_transitions, plant_waits_for_recorder,
                    stop_order)
from .occupied import claim_graph, occupancy, refuse_occupied, start_occupancy_check
from .runargs import add_arguments, choose

MIN_FREE_BYTES = 200 * 2 ** 20
FAIL_GRACE = 2.0   # s the rest keeps running after a node died: the plant's watchdog trips
                   # and its safe state is on record before everything stops
STOP_TIMEOUT = 20.0  # s a node has to stop after SIGINT before it is killed: its drain
                     # (maglev_msgs_py.runtime.STOP_DRAIN_S, 5 s) and its DDS teardown;
                     # with 10 s an injector was killed on a busy machine (tenth session)
EXIT_REASONS = {2: 'start-up error', 3: 'the graph did not come up',
                4: 'watchdog tripped: no command within watchdog_periods',
                5: 'recording failed (disk or I/O)',
                6: "the simulator's realtime tick failed (traceback in its log)",
                7: "another graph is on this run's topics (named in its log)"}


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
    from maglev_plant.rig import load_rig
    from maglev_plant.scenario import load_scenario, resolve_scenario_path
    rig = load_rig(o.rig or None)
    sc_path = resolve_scenario_path(o.scenario)
    sc = load_scenario(sc_path, rig)   # limits checked again below with the run's rig
    if o.out:
        run_dir = Path(o.out)
    else:
        stamp = dt.datetime.now().strftime('%Y%m%d-%H%M%S')
        run_dir = (root or Path.cwd()) / 'runs' / f'{stamp}-{sc.name}'
    _check_writable(run_dir)
    if (run_dir / 'bag').exists():
        raise RunError(f'{run_dir / "bag"} exists already; choose another --out')
    for stale in (RECORDER_READY, DRIVER_READY):   # an earlier start in this folder
        (run_dir / stale).unlink(missing_ok=True)
    (run_dir / 'params').mkdir(exist_ok=True)
    (run_dir / 'logs').mkdir(exist_ok=True)
    rig_file = run_dir / 'rig.yaml'          # the run's own, self-contained rig file
    d = rig.to_file_dict()
    if rig.pm_map is not None:
        (run_dir / 'pm_map.yaml').write_text(yaml.safe_dump(rig.pm_map.to_dict()))
    if o.rate is not None:
        d['loop']['rate'] = float(o.rate)
    rig_file.write_text(yaml.safe_dump(d, sort_keys=False))
    rig = load_rig(rig_file)
    load_scenario(sc_path, rig)
    scenario_file = run_dir / 'scenario.yaml'
    shutil.copyfile(sc_path, scenario_file)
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
    return RunPlan(run_dir, o.namespace, nodes, duration, driver_transitions(o))


def _version() -> str:
    here = Path(__file__).resolve()
    try:
        out = subprocess.run(['git', 'describe', '--always', '--dirty', '--tags'], cwd=here.parent,
                             capture_output=True, text=True, timeout=5)
        commit = out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ''
    return f'0.1.0+{commit}' if commit else '0.1.0'


def node_env(network: bool = False, base: dict[str, str] | None = None) -> dict[str, str]:
    """What every node's environment gets on top of ``base`` (default: ours): localhost-only
    discovery unless ``network``, the domain, the discovery timing (maglev_msgs_py.discovery),
    unbuffered output, and our pid to die with."""
    base = os.environ if base is None else base
    env = {'ROS_DOMAIN_ID': base.get('ROS_DOMAIN_ID', '42'), 'PYTHONUNBUFFERED': '1',
           'PYTHONFAULTHANDLER': base.get('PYTHONFAULTHANDLER', '1'),  # a crash leaves its stack
           parent.ENV: str(os.getpid())}   # each node dies with us (maglev_msgs_py.parent)
    env.update(discovery.profile_env(base))   # discovery in < 1 s, not ~3 s
    if not network:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    elif base.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST') in ('', 'LOCALHOST'):
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'   # env.sh's default would undo it
    return env


def child_env(network: bool = False) -> dict[str, str]:
    """Environment of every node: ours with :func:`node_env`."""
    return {**os.environ, **node_env(network)}


def emulator_command(plan: RunPlan) -> list[str]:
    """The board emulator of a --emulator run, on the addresses the driver was given."""
    exe = find_executable('maglev_plant', 'board_emulator')
    driver = driver_parameters(plan)
    return [str(exe), '--rig', str(plan.run_dir / 'rig.yaml'), '--scenario',
            str(plan.run_dir / 'scenario.yaml'), '--duration', str(plan.duration + 5.0),
            '--bind', driver.get('board_address', '127.0.0.1:47800'),
            '--computer', driver.get('local_address', '127.0.0.1:47801')]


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
    return [sys.executable, '-m', 'maglev_tools.lifecycle',
            f'{plan.namespace.rstrip("/")}/hardware_driver', *plan.transitions]


def guarded_prepare(o: RunOptions, env: dict[str, str], root: Path | None = None):
    """The run folder, prepared while the graph check looks for another graph on this
    domain and namespace; then this run's lock. Returns (plan, lock): hold the lock for
    as long as the run lives. Raises :class:`OccupiedError` (another run) or RunError."""
    check = start_occupancy_check(env, o.namespace)
    try:
        plan = prepare_run(o, root=root)
    except BaseException:
        check.kill()
        check.wait()
        raise
    domain, found = occupancy(check)
    lock = claim_graph(domain, o.namespace)
    refuse_occupied(domain, found, o.namespace)
    return plan, lock


RT_PRIORITY = 50        # SCHED_FIFO priority of the loop's processes
RECORDER_PRIORITY = 10  # below the loop, above everything else
# the processes of the loop. In lockstep the plant waits for the injector's load too, so it
# is on the critical path; at one priority, no loop process preempts another when it wakes
# it with a message (docs/benchmarks.md: lockstep 1.0x -> 1.5x)
LOOP_NODES = frozenset({'plant_sim', 'hardware_driver', 'observer', 'controller', 'injector',
                        'board_emulator'})


def _fifo(priority: int):
    def set_priority() -> None:
        """In the board emulator's child before exec (one thread, no DDS): SCHED_FIFO."""
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except (PermissionError, OSError):
            pass   # reported by the parent (can_realtime) before the run
    return set_priority


def realtime_env(names: tuple[str, ...], priority: bool = True) -> dict[str, str]:
    """Environment of the ROS process that runs the nodes ``names``: MAGLEV_RT_PRIORITY for
    the loop's processes and the recorder. The node then puts only its spin thread and its
    DDS data threads at SCHED_FIFO once it is built (:mod:`maglev_msgs_py.rtsched`), not
    the whole process: a busy-waiting DDS thread at SCHED_FIFO starved this 2-core machine."""
    prio = fifo_priority(names) if priority else None
    return {rtsched.ENV: str(prio)} if prio else {}


def fifo_priority(names: tuple[str, ...]) -> int | None:
    """SCHED_FIFO priority of the process that runs the nodes ``names`` (None: normal)."""
    if set(names) & LOOP_NODES:
        return RT_PRIORITY
    return RECORDER_PRIORITY if 'recorder' in names else None


def can_realtime() -> bool:
    """True if this process may use SCHED_FIFO (see :func:`rtsched.permitted`)."""
    return rtsched.permitted()


class Graph:
    """The running processes of a plan."""

    def __init__(self, plan: RunPlan, network: bool = False, priority: bool = True) -> None:
        self.plan = plan
        self.env = child_env(network)
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}
        self.priority = priority
        if priority and not can_realtime():
            print('warning: no permission for real-time scheduling (SCHED_FIFO): realtime runs '
                  'may miss deadlines, lockstep runs are slower (run as root or grant '
                  'CAP_SYS_NICE; --no-realtime-priority silences this)', file=sys.stderr)
            self.priority = False

    def bring_up_driver(self, emulator: bool, timeout: float = 60.0) -> None:
        """Once the driver has matched the observer and the controller: the board emulator
        (not a ROS node) for --emulator, then the driver's transitions (configure: the
        handshake with the board; activate: the amplifiers, only if asked for). So the
        board's first frames are answered at once, and the amplifiers are enabled before
        the scenario's first load. The emulator starts once configure has bound the
        driver's socket (a real board streams all along; the handshake takes its frame)."""
        ready = self.plan.run_dir / DRIVER_READY
        deadline = time.monotonic() + timeout
        while not ready.exists() and not self.failed() and time.monotonic() < deadline:
            time.sleep(0.05)
        if not ready.exists() and not self.failed():
            raise RunError(f'the hardware driver did not match the observer and the controller '
                           f'within {timeout:g} s, so the board was not brought up; see '
                           f'{self.plan.run_dir / "logs"} (a node still starting, or another '
                           f'graph on this ROS_DOMAIN_ID)')
        if self.failed():
            return                  # the run loop names the driver that failed
        self._start_process(LIFECYCLE, lifecycle_command(self.plan))
        if emulator:   # once configure has bound the socket: no first frame of it is lost
            while not driver_bound(self.plan) and not self.failed() \
                    and time.monotonic() < deadline + timeout:
                time.sleep(0.01)
            self._start_emulator()

    def _start_process(self, name: str, cmd: list[str], **kwargs) -> None:
        log = self.plan.run_dir / 'logs' / f'{name}.log'
        self.logs[name] = log
        with open(log, 'wb') as fh:
            self.procs[name] = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT,
                                                env=self.env, start_new_session=True, **kwargs)

    def _start_emulator(self) -> None:
        self._start_process(EMULATOR, emulator_command(self.plan),
                            preexec_fn=_fifo(RT_PRIORITY) if self.priority else None)

    def start(self, ready_timeout: float = 60.0) -> None:
        """Start the nodes; the plant (last) only once the recorder has matched every
        other publisher (graph.plant_waits_for_recorder), so the bag misses nothing from
        the first sample on."""
        for spec in self.plan.nodes:
            if spec is self.plan.nodes[-1] and plant_waits_for_recorder(self.plan.nodes):
                self._wait_recorder(ready_timeout)
            exe = find_executable(spec.package, spec.executable)
            log = self.plan.run_dir / 'logs' / f'{spec.name}.log'
            self.logs[spec.name] = log
            rename = [] if spec.members else ['-r', f'__node:={spec.name}']  # composed: own names
            cmd = [str(exe), *spec.arguments, '--ros-args', *rename,
                   '-r', f'__ns:={self.plan.namespace}', '--params-file', str(spec.params_file)]
            env = {**self.env, **realtime_env(spec.node_names, self.priority)}
            with open(log, 'wb') as fh:
                self.procs[spec.name] = subprocess.Popen(
                    cmd, stdout=fh, stderr=subprocess.STDOUT, env=env,
                    start_new_session=True)   # Ctrl-C reaches us only; we stop them in order

    def _wait_recorder(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not (self.plan.run_dir / RECORDER_READY).exists():
            if self.failed() or time.monotonic() > deadline:
                return   # the run loop reports the failed node / the plant's start timeout
            time.sleep(0.05)

    def failed(self) -> list[str]:
        return [n for n, p in self.procs.items() if p.poll() not in (None, 0)]

    def write_pids(self) -> None:
        """run_dir/pids.yaml: which process is which node (for users and fault tests)."""
        (self.plan.run_dir / 'pids.yaml').write_text(yaml.safe_dump(
            {n: p.pid for n, p in self.procs.items()}, sort_keys=False))

    def stuck(self) -> list[str]:
        """Nodes still running but stopped (SIGSTOP, a debugger): they answer nothing."""
        out = []
        for n, p in self.procs.items():
            if p.poll() is None:
                try:
                    state = Path(f'/proc/{p.pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
                except (OSError, IndexError):
                    continue
                if state in ('T', 't'):
                    out.append(n)
        return out

    def stop(self, timeout: float = STOP_TIMEOUT) -> dict[str, int | None]:
        """SIGINT each group of graph.stop_order in turn; SIGKILL what hangs."""
        asked: set[str] = set()
        hung: set[str] = set()
        for group in stop_order(self.procs):
            for n in group:
                if n in self.procs and self.procs[n].poll() is None:
                    asked.add(n)
                    self.procs[n].send_signal(signal.SIGCONT)   # a stopped one must run to stop
                    self.procs[n].send_signal(signal.SIGINT)
            for n in group:
                if n not in self.procs:
                    continue
                try:
                    self.procs[n].wait(timeout)
                except subprocess.TimeoutExpired:
                    self.procs[n].kill()
                    self.procs[n].wait()
                    hung.add(n)
        # a node still importing when our SIGINT came dies of it (Python's default
        # handler): that is the stop we asked for, not a failure
        return {n: (0 if p.returncode == -signal.SIGINT and n in asked and n not in hung
                    else p.returncode) for n, p in self.procs.items()}

    def progress(self) -> int:
        """The newest sample the plant side reported (its progress file)."""
        return read_progress(self.plan.run_dir / PROGRESS_FILE)


def run(o: RunOptions, network: bool = False, quiet: bool = False,
        priority: bool = True) -> int:
    plan, lock = guarded_prepare(o, child_env(network), root=Path.cwd())  # noqa: F841 (held)
    graph = Graph(plan, network, priority)
    interrupted = {'flag': False}
    old = signal.signal(signal.SIGINT, lambda *a: interrupted.__setitem__('flag', True))
    old_term = signal.signal(signal.SIGTERM, lambda *a: interrupted.__setitem__('flag', True))
    plant = plan.nodes[-1].name
    print(f'run folder: {plan.run_dir}')
    bar = None
    if not quiet:
        from tqdm import tqdm
        bar = tqdm(total=round(plan.duration, 3), unit='sim s', desc=f'{o.mode} run',
                   mininterval=0.5, disable=None,   # no bar when output is not a terminal
                   bar_format='{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]')
    hung: list[str] = []
    silent = ''
    try:
        graph.start()
        if plan.transitions:
            graph.bring_up_driver(o.emulator)
        graph.write_pids()
        watch = ProgressWatch()
        while True:
            if interrupted['flag']:
                print('\ninterrupted: stopping the graph', file=sys.stderr)
                break
            silent = watch.silent(graph.progress(), time.monotonic())
            if silent:
                print(f'\nnode {plant} {silent} while its process lives: ending the run',
                      file=sys.stderr)
                break
            bad = graph.failed()
            if bad:
                hung = graph.stuck()
                deadline = time.monotonic() + FAIL_GRACE
                while time.monotonic() < deadline and graph.procs[plant].poll() is None:
                    time.sleep(0.05)     # the plant trips its watchdog meanwhile
                break
            if graph.procs[plant].poll() == 0:
                break
            if bar is not None:
                bar.n = min(plan.duration, graph.progress() / _rate(plan))
                bar.refresh()
            time.sleep(0.1)
    finally:
        codes = graph.stop()
        if bar is not None:
            bar.close()
        signal.signal(signal.SIGINT, old)
        signal.signal(signal.SIGTERM, old_term)
    for n in hung:
        print(f'\nnode {n} was not running (stopped, state T) when the run failed: it '
              f'answered nothing', file=sys.stderr)
    return finish_run(plan, codes, graph.logs, {plant: silent} if silent else {})


def finish_run(plan: RunPlan, codes: dict[str, int | None], logs: dict[str, Path],
               silent: dict[str, str] | None = None) -> int:
    """After every process of the run has exited: name the nodes that failed (with the
    end of their logs), recover a bag left without metadata, print the summary and plot.
    Returns the run's exit code: 0 complete, 1 a node failed, EXIT_INCOMPLETE."""
    silent = silent or {}
    failed = [n for n, c in codes.items() if c not in (0, None)] + list(silent)
    for n in dict.fromkeys(failed):
        why = describe_exit(codes[n]) if codes.get(n) else silent[n]
        print(f'\nnode {n} failed ({why}); last lines of {logs.get(n)}:\n'
              f'{tail(logs.get(n))}', file=sys.stderr)
    bag = plan.run_dir / 'bag'
    print(f'\nbag: {bag}')
    _recover(bag)
    complete = False
    if (bag / 'metadata.yaml').exists():
        from .analysis import analyze_bag
        from .metrics import format_summary
        from .plots import figure4
        try:
            res = analyze_bag(bag, decode='fast')
            complete = res['metrics']['record']['complete']
            print(format_summary(res['metrics']))
            print(f'plot: {figure4(res, plan.run_dir / "figure4.png")}')
        except ValueError as exc:
            print(f'analysis: {exc}', file=sys.stderr)
    if failed:
        return 1
    if not complete:
        print('the bag is not a complete record of the run (see "record" above): exit code '
              f'{EXIT_INCOMPLETE}', file=sys.stderr)
        return EXIT_INCOMPLETE
    return 0


def tail(log: Path | None, lines: int = 15) -> str:
    """The last ``lines`` lines of a node's log ('' if there is none)."""
    try:
        return '\n'.join(log.read_text(errors='replace').splitlines()[-lines:])
    except (OSError, AttributeError):
        return ''


class ProgressWatch:
    """Notices a plant side that stopped producing samples while its process lives (a
    driver whose board went silent, a simulator stuck): no new sample for ``quiet_s``
    once it has started, or for ``start_s`` before its first second of samples."""

    def __init__(self, quiet_s: float = 15.0, start_s: float = 120.0) -> None:
        self.quiet_s, self.start_s = quiet_s, start_s
        self.sample, self.since = 0, None

    def silent(self, sample: int, now: float) -> str:
        """'' while it produces, else why it is considered stopped."""
        if self.since is None or sample != self.sample:
            self.sample, self.since = sample, now
            return ''
        limit = self.quiet_s if sample else self.start_s
        if now - self.since <= limit:
            return ''
        return (f'published no sample for {now - self.since:.0f} s (the newest: {sample})'
                if sample else f'published no second of samples within {limit:.0f} s')


def describe_exit(code: int) -> str:
    """'exit code 4: watchdog tripped ...' or 'killed by SIGKILL'."""
    if code < 0:
        try:
            return f'killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'killed by signal {-code}'
    return f'exit code {code}' + (f': {EXIT_REASONS[code]}' if code in EXIT_REASONS else '')


def _recover(bag: Path) -> None:
    """A bag left without metadata (recorder killed): rebuild it from what was flushed."""
    from .reindex import needs_reindex, reindex
    if not needs_reindex(bag):
        return
    print('the recorder did not finalize the bag: recovering what it flushed',
          file=sys.stderr)
    try:
        print(reindex(bag).summary(), file=sys.stderr)
    except (ValueError, OSError) as exc:
        print(f'recovery failed ({exc}); try `maglev bag reindex {bag}` later',
              file=sys.stderr)


def _rate(plan: RunPlan) -> float:
    from maglev_plant.rig import load_rig
    return load_rig(plan.run_dir / 'rig.yaml').loop.rate


def add_parser(sub) -> None:
    p = sub.add_parser('run', help='start the whole graph, record a bag, print a summary')
    add_arguments(p)
    p.add_argument('--quiet', action='store_true', help='no progress bar')

    def _run(a) -> int:
        choice = choose(vars(a))
        return run(choice.options, choice.network, a.quiet, choice.priority)
    p.set_defaults(func=_run)
