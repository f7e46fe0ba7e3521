"""`maglev run` (also `ros2 run maglev_tools rig`): the whole graph as separate processes.

The supervisor: with the run folder prepared (plan.py) and each process's environment
(env.py), it starts every node of graph.describe() where `ros2 run` would find it, waits
for the plant to finish (or Ctrl-C), stops the rest in order (recorder last, so it drains),
and prints the summary (ending.py, shared with the launch file).
"""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml

from maglev_msgs_py.node.progress import read_progress
from maglev_tools.run import hang
from maglev_tools.run.ending import FAIL_GRACE, STOP_TIMEOUT, ProgressWatch, finish_run
from maglev_tools.run.env import can_realtime, child_env, emulator_preexec, realtime_env
from maglev_tools.run.graph import (
    DRIVER_READY,
    EMULATOR,
    LIFECYCLE,
    PROGRESS_FILE,
    START_GATE,
    VIEW_ADDRESS,
    RunOptions,
    failed_nodes,
    gate_env,
    stop_order,
)
from maglev_tools.run.plan import (
    RunError,
    RunPlan,
    driver_bound,
    emulator_command,
    find_executable,
    guarded_prepare,
    lifecycle_command,
)


class Graph:
    """The running processes of a plan."""

    def __init__(self, plan: RunPlan, network: bool = False, priority: bool = True) -> None:
        self.plan = plan
        self.env = child_env(network)
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}
        self.hung: dict[str, str] = {}     # node -> where it hung when it did not stop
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
                            preexec_fn=emulator_preexec() if self.priority else None)

    def start(self) -> None:
        """Start every process at once, each held at its start gate before it joins the
        domain (graph.gate_env) until :meth:`open_gate`: their imports overlap the graph
        check. The plant side then sends its first sample once the recorder has matched
        every publisher, its own too (so the bag misses nothing from the first sample on)."""
        for spec in self.plan.nodes:
            exe = find_executable(spec.package, spec.executable)
            log = self.plan.run_dir / 'logs' / f'{spec.name}.log'
            self.logs[spec.name] = log
            rename = [] if spec.members else ['-r', f'__node:={spec.name}']  # composed: own names
            cmd = [str(exe), *spec.arguments, '--ros-args', *rename,
                   '-r', f'__ns:={self.plan.namespace}', '--params-file', str(spec.params_file)]
            env = {**self.env, **realtime_env(spec.node_names, self.priority, self.plan.mode),
                   **gate_env(self.plan.run_dir, spec, self.plan.nodes)}
            with open(log, 'wb') as fh:
                self.procs[spec.name] = subprocess.Popen(
                    cmd, stdout=fh, stderr=subprocess.STDOUT, env=env,
                    start_new_session=True)   # Ctrl-C reaches us only; we stop them in order

    def open_gate(self) -> None:
        """The graph check passed: the processes held at the start gate join the domain."""
        (self.plan.run_dir / START_GATE).touch()

    def failed(self) -> list[str]:
        """The processes that failed, watchers aside (their exit ends nothing)."""
        return failed_nodes({n: p.poll() for n, p in self.procs.items()})

    def write_pids(self) -> None:
        """run_dir/pids.yaml: which process is which node (for users and fault tests)."""
        (self.plan.run_dir / 'pids.yaml').write_text(yaml.safe_dump(
            {n: p.pid for n, p in self.procs.items()}, sort_keys=False))

    def stuck(self) -> list[str]:
        """Nodes still running but stopped (SIGSTOP, a debugger): they answer nothing."""
        return [n for n, p in self.procs.items()
                if p.poll() is None and hang.state(p.pid) in ('T', 't')]

    def stop(self, timeout: float = STOP_TIMEOUT) -> dict[str, int | None]:
        """SIGINT each group of graph.stop_order in turn; SIGKILL what hangs (named, with
        where it hung, in :attr:`hung`). Returns the exit codes."""
        codes, hung = stop_processes(self.procs, self.logs, timeout)
        self.hung.update(hung)
        return codes

    def progress(self) -> int:
        """The newest sample the plant side reported (its progress file)."""
        return read_progress(self.plan.run_dir / PROGRESS_FILE)


class ViewAnnouncer:
    """Prints the live viewer's address once it listens (its address file)."""

    def __init__(self, run_dir: Path) -> None:
        self.file, self.done = run_dir / VIEW_ADDRESS, False

    def __call__(self) -> None:
        if not self.done and self.file.exists():
            url = self.file.read_text().strip()
            if url:
                self.done = True
                print(f'live view: {url} (Foxglove: Open connection, Foxglove WebSocket)')


def stop_processes(procs: dict[str, subprocess.Popen], logs: dict[str, Path],
                   timeout: float = STOP_TIMEOUT) -> tuple[dict[str, int | None], dict[str, str]]:
    """SIGINT each group of ``procs`` in graph.stop_order, wait up to ``timeout`` [s] for
    each, and SIGKILL one that does not stop, after its stack went to its log (run.hang).
    Returns the exit codes (a SIGINT we sent counts as 0) and, for each killed node, where
    it hung."""
    asked: set[str] = set()
    hung: dict[str, str] = {}
    for group in stop_order(procs):
        for n in group:
            if n in procs and procs[n].poll() is None:
                asked.add(n)
                procs[n].send_signal(signal.SIGCONT)   # a stopped one must run to stop
                procs[n].send_signal(signal.SIGINT)
        for n in group:
            if n not in procs:
                continue
            try:
                procs[n].wait(timeout)
            except subprocess.TimeoutExpired:
                hung[n] = hang.why_killed(procs[n].pid, logs.get(n), timeout)
                procs[n].kill()
                procs[n].wait()
    # a node still importing when our SIGINT came dies of it (Python's default
    # handler): that is the stop we asked for, not a failure
    codes = {n: (0 if p.returncode == -signal.SIGINT and n in asked and n not in hung
                 else p.returncode) for n, p in procs.items()}
    return codes, hung


def run(o: RunOptions, network: bool = False, quiet: bool = False,
        priority: bool = True, check: subprocess.Popen | None = None) -> int:
    """One run of ``o``: the graph check (``check``, if the caller started it already:
    run.command), the run folder, the processes, the run, the summary; the exit code."""
    early: list[Graph] = []

    def start_early(plan: RunPlan) -> None:      # while the graph check runs: at the gates
        early.append(Graph(plan, network, priority))
        early[0].start()

    try:
        plan, lock = guarded_prepare(o, child_env(network), root=Path.cwd(),  # noqa: F841
                                     while_checking=start_early, check=check)  # lock: held
    except BaseException:
        for g in early:          # another graph, or Ctrl-C: they never joined; all exit 0
            g.stop()
        raise
    graph = early[0]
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
        graph.open_gate()
        if plan.transitions:
            graph.bring_up_driver(o.emulator)
        graph.write_pids()
        watch = ProgressWatch()
        view = ViewAnnouncer(plan.run_dir) if o.view else None
        while True:
            if view is not None:
                view()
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
            if graph.procs[plant].poll() is not None:   # it ended well: the run is over
                break
            if bar is not None:
                bar.n = min(plan.duration, graph.progress() / plan.rate)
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
    why = {**graph.hung, **({plant: silent} if silent else {})}
    return finish_run(plan, codes, graph.logs, why)
