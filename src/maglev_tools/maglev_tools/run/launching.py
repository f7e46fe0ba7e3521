"""`ros2 launch maglev_tools rig.launch.py`: the bring-up of `maglev run`, as launch actions.

Needs launch and launch_ros (a full ROS install). Everything a run is made of comes from
the modules `maglev run` uses: the options (runargs), the run folder, the graph check and
the lock (runplan.guarded_prepare), the nodes and their environment with their start
gates (launch_plan; the plant side's first sample waits for every node's report of its
matched peers, maglev_msgs_py.node.matching), the stop order and the summary
(ending.finish_run).
What is launch's own here:

* the plant side's exit ends the run: the other nodes get SIGINT, then the recorder once
  they are gone, then a board emulator; whatever has not stopped STOP_TIMEOUT s after its
  SIGINT is killed. A node that fails ends the run FAIL_GRACE s later (the plant's
  watchdog trips meanwhile, as in `maglev run`);
* Ctrl-C reaches every process at once (the terminal's process group): each node takes
  it as its stop request, the recorder takes what is still arriving until the rig's
  publishers are gone (nodes.recorder.Drained), and the summary follows;
* SIGTERM to `ros2 launch` ends the launch at once (launch's own rule; it says so): every
  node then gets SIGTERM as its parent dies (maglev_msgs_py.node.parent) and stops as on
  Ctrl-C, and the recorder closes the bag; no summary is printed (`maglev analyze`);
* launch can only exit 0 or 1: a run that failed or whose record is incomplete raises
  :class:`RunFailed` after the summary, and launch exits 1 with its message.
"""
from __future__ import annotations

import asyncio
import os
import signal
from pathlib import Path

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    ExecuteProcess,
    OpaqueFunction,
    RegisterEventHandler,
)
from launch.event import Event
from launch.event_handler import EventHandler
from launch.event_handlers import OnProcessExit, OnProcessIO, OnProcessStart, OnShutdown
from launch.events import Shutdown, matches_action
from launch.events.process import SignalProcess
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from maglev_msgs_py.node.progress import read_progress
from maglev_tools.run import hang
from maglev_tools.run.ending import FAIL_GRACE, STOP_TIMEOUT, ProgressWatch, finish_run
from maglev_tools.run.env import emulator_prefix, node_env
from maglev_tools.run.graph import (
    DRIVER_READY,
    EMULATOR,
    LIFECYCLE,
    PROGRESS_FILE,
    START_GATE,
    failed_nodes,
    stop_order,
)
from maglev_tools.run.launch_plan import node_actions
from maglev_tools.run.options import ARGUMENTS, from_launch
from maglev_tools.run.plan import driver_bound, emulator_command, guarded_prepare, lifecycle_command


class RunFailed(RuntimeError):
    """The launched run failed or its record is incomplete (launch then exits 1)."""


class Due(Event):
    """A process whose start waited for the run (``what``: plant, lifecycle, board_emulator)."""

    name = 'maglev_tools.Due'

    def __init__(self, what: str) -> None:
        super().__init__()
        self.what = what


def _on_due(what: str, action) -> RegisterEventHandler:
    return RegisterEventHandler(EventHandler(
        matcher=lambda e: isinstance(e, Due) and e.what == what, entities=[action],
        handle_once=True))


class LaunchedRun:
    """One launched run: which action is which node, their exit codes, the stop order."""

    def __init__(self, plan, lock, emulator: bool) -> None:
        self.plan, self.lock = plan, lock          # the lock is held while we live
        self.plant = plan.nodes[-1].name
        self.names: dict[int, str] = {}            # id(action) -> process name
        self.actions: dict[str, ExecuteProcess] = {}
        self.codes: dict[str, int | None] = {}
        self.started: set[str] = set()
        self.asked: set[str] = set()
        self.stopping = False
        self.finished = False
        self.silent: dict[str, str] = {}     # node -> why (went silent, hung)
        self.emulator = emulator
        self.watcher: asyncio.Task | None = None
        self.logs = {n: plan.run_dir / 'logs' / f'{n}.log' for n in
                     [s.name for s in plan.nodes] + [EMULATOR] * emulator
                     + [LIFECYCLE] * bool(plan.transitions)}

    def add(self, name: str, action: ExecuteProcess) -> ExecuteProcess:
        self.names[id(action)] = name
        self.actions[name] = action
        return action

    def running(self, name: str) -> bool:
        """Started and not exited (the plant side and an emulator start late, or never)."""
        return name in self.started and name not in self.codes

    def on_start(self, event, context) -> None:
        name = self.names.get(id(event.action))
        if name:
            self.started.add(name)
            if self.stopping:             # started as the run was ending: stop it too
                self.stop_next(context)

    # ------------------------------------------------------------------ events
    def on_output(self, event) -> None:
        """Every line a process writes also goes to run_dir/logs/<name>.log (as in
        `maglev run`: the summary quotes the end of a failed node's log)."""
        name = self.names.get(id(event.action))
        if name:
            with open(self.logs[name], 'ab') as fh:
                fh.write(event.text)

    def on_exit(self, event, context):
        name = self.names.get(id(event.action))
        if name is None:
            return None
        self.codes[name] = event.returncode
        if self.stopping or name == self.plant:     # the plant's exit ends the run
            return self.stop_next(context)
        if failed_nodes({name: event.returncode}):   # a watcher's exit ends nothing
            # the plant's watchdog trips meanwhile, and its safe state is on record
            context.asyncio_loop.call_later(FAIL_GRACE, self.stop_next, context)
        return None

    def on_shutdown(self, event, context) -> None:
        """A shutdown we did not ask for: Ctrl-C, whose SIGINT reached every process from
        the terminal, and launch sends its own. Every process is stopping; only the kill
        after STOP_TIMEOUT is ours, and the summary once all have exited."""
        if self.finished:
            return None
        self.stopping = True
        for n in self.actions:
            if self.running(n) and n not in self.asked:
                self.asked.add(n)
                context.asyncio_loop.call_later(STOP_TIMEOUT, self._kill, context, n)
        return None

    # ------------------------------------------------------------------ stop order
    def stop_next(self, context):
        """SIGINT the next group that still runs (the nodes, then the recorder, then a
        board emulator), once the groups before it have exited; with none left, the end
        (:meth:`finish`)."""
        self.stopping = True
        for group in stop_order(self.actions):
            live = [n for n in group if self.running(n)]
            if not live:
                continue
            for n in live:
                if n not in self.asked:
                    self.asked.add(n)
                    self._signal(context, n, signal.SIGCONT)   # a stopped one must run to stop
                    self._signal(context, n, signal.SIGINT)
                    context.asyncio_loop.call_later(STOP_TIMEOUT, self._kill, context, n)
            return None
        return self.finish(context)

    def _signal(self, context, name: str, sig) -> None:
        context.emit_event_sync(SignalProcess(signal_number=sig,
                                              process_matcher=matches_action(self.actions[name])))

    def _kill(self, context, name: str) -> None:
        if self.running(name):
            pid = (self.actions[name].process_details or {}).get('pid')
            if pid:
                self.silent[name] = hang.why_killed(pid, self.logs.get(name), STOP_TIMEOUT)
            self._signal(context, name, 'SIGKILL')

    def finish(self, context):
        """Every process has exited: the summary (as `maglev run` prints it), then the end
        of the launch; a failed or incomplete run raises RunFailed (launch exits 1)."""
        if self.finished:
            return None
        self.finished = True
        # a node still importing when its SIGINT came, or one we killed: as in Graph.stop
        codes = {n: (0 if c == -signal.SIGINT and n in self.asked else c)
                 for n, c in self.codes.items()}
        code = finish_run(self.plan, codes, self.logs, self.silent)
        if code:
            raise RunFailed(f'the run in {self.plan.run_dir} ended with exit code {code} '
                            f'(`maglev run` would exit {code}; see the summary above)')
        return [EmitEvent(event=Shutdown(reason='the run ended'))]

    # ------------------------------------------------------------------ watches
    async def watch(self, context) -> None:
        """Start the driver's transitions and the board emulator once the driver matched
        the graph (--emulator), and end a run whose plant side stopped producing samples
        while its process lives."""
        progress = ProgressWatch()
        run_dir = self.plan.run_dir
        # what starts when: the driver's transitions once it matched the graph; the
        # emulator once configure has bound the socket (the driver writes its ready file
        # only once every node reported its side matched)
        due = {what: when for what, when, wanted in (
            (LIFECYCLE, lambda: (run_dir / DRIVER_READY).exists(), bool(self.plan.transitions)),
            (EMULATOR, lambda: LIFECYCLE in self.started and driver_bound(self.plan),
             self.emulator)) if wanted}
        loop = asyncio.get_running_loop()
        while not self.stopping:
            for what, when in list(due.items()):
                if when():
                    del due[what]
                    await context.emit_event(Due(what))
            why = progress.silent(read_progress(self.plan.run_dir / PROGRESS_FILE),
                                  loop.time())
            if why and self.running(self.plant):
                print(f'node {self.plant} {why} while its process lives: ending the run',
                      flush=True)
                self.silent[self.plant] = why
                self.stop_next(context)
            await asyncio.sleep(0.1)


def _start(context, *args, **kwargs):
    choice = from_launch({a.name: LaunchConfiguration(a.name).perform(context)
                          for a in ARGUMENTS})
    o = choice.options
    env = {**os.environ, **node_env(choice.network)}
    plan, lock = guarded_prepare(o, env, root=Path.cwd())
    print(f'run folder: {plan.run_dir}', flush=True)
    run = LaunchedRun(plan, lock, o.emulator)
    entities = [
        RegisterEventHandler(OnProcessIO(on_stdout=run.on_output, on_stderr=run.on_output)),
        RegisterEventHandler(OnProcessStart(on_start=run.on_start)),
        RegisterEventHandler(OnProcessExit(on_exit=run.on_exit)),
        RegisterEventHandler(OnShutdown(on_shutdown=run.on_shutdown)),
    ]
    (plan.run_dir / START_GATE).touch()     # the graph check passed (launch starts after it)
    for spec, kwargs in zip(plan.nodes, node_actions(plan, choice.network, choice.priority)):
        entities.append(run.add(spec.name, Node(**kwargs)))    # each held at its start gate
    if o.emulator:
        emulator = run.add(EMULATOR, ExecuteProcess(
            cmd=emulator_command(plan), name=EMULATOR, output='screen',
            additional_env=node_env(choice.network), sigterm_timeout=str(STOP_TIMEOUT),
            prefix=emulator_prefix() if choice.priority else None))
        entities.append(_on_due(EMULATOR, emulator))
    if plan.transitions:      # the driver's configure (handshake) and, if asked, activate
        entities.append(_on_due(LIFECYCLE, run.add(LIFECYCLE, ExecuteProcess(
            cmd=lifecycle_command(plan), name=LIFECYCLE, output='screen',
            additional_env=node_env(choice.network)))))
    # a task of our own, not an OpaqueCoroutine: launch cancels those at shutdown, and a
    # cancelled one ends the launch at once ("run task was canceled"), nodes still running
    run.watcher = context.asyncio_loop.create_task(run.watch(context))
    return entities


def generate_launch_description() -> LaunchDescription:
    """One launch argument per run option (maglev_tools.run.options), then the run."""
    return LaunchDescription(
        [DeclareLaunchArgument(a.name, default_value=a.launch_default, description=a.help,
                               **({'choices': list(a.choices)} if a.choices else {}))
         for a in ARGUMENTS]
        + [OpaqueFunction(function=_start)])
