"""The plant side's pacing rules in one place (no ROS): when a tick may run, which command
it applies, when the run is over. Used by the plant node (``sim_node``) and by the offline
simulation with command drops (``maglev_tools.analysis.offline``); times are arguments.

* **lockstep**: tick k runs once the answer to sample k-1 arrived (or sample k-1 was never
  delivered: a sensor fault), with ``wait_for_load`` once the load for k arrived, and, if
  tick k will run on the command horizon, once the horizon of the newest command arrived.
* **realtime**: the first ``warmup`` ticks are paced as in lockstep; then the wall clock
  drives, one tick per period. A simulator that falls more than ``overrun_periods`` behind
  the wall clock pauses (a simulator overrun: counted and reported, simulated time does not
  advance for the stall, so no command is late because of it) instead of catching up.
* **commands**: the answers to samples in a ``drops`` window are treated as missing (a
  stall of the computer side); the rest go to the :class:`~.watchdog.CommandHold`, which
  applies the answer to k-1 during tick k, else the horizon, else holds, and trips.
* **finish**: after ``n_ticks`` ticks (0: never).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .watchdog import CommandHold


@dataclass
class Overruns:
    """Simulator overruns: how many, the longest [ns], and 'tick@ms' of the first 20."""

    count: int = 0
    longest_ns: int = 0
    first: list[str] = field(default_factory=list)

    def add(self, k: int, lag_ns: int) -> None:
        self.count += 1
        self.longest_ns = max(self.longest_ns, lag_ns)
        if len(self.first) < 20:
            self.first.append(f'{k}@{lag_ns / 1e6:.1f}ms')


class PlantPacer:
    """Pacing of one plant-side run.

    Parameters
    ----------
    period_ns : int
        Sample period [ns].
    mode : str
        'lockstep' or 'realtime'.
    hold : CommandHold
        The command hold, horizon and watchdog.
    n_ticks : int
        Ticks of the run (0: until stopped).
    warmup : int
        realtime: ticks paced by the graph before the wall clock takes over.
    overrun_periods : int
        realtime: behind the wall clock by more than this many periods, pause.
    drops : list of (int, int)
        Sample windows ``[k0, k1)`` whose answers are treated as missing.
    wait_for_load, wait_for_horizon : bool
        lockstep: the extra inputs a tick waits for (see the module doc).
    """

    def __init__(self, period_ns: int, mode: str, hold: CommandHold, n_ticks: int = 0,
                 warmup: int = 200, overrun_periods: int = 5,
                 drops: list[tuple[int, int]] | None = None, wait_for_load: bool = False,
                 wait_for_horizon: bool = True) -> None:
        if mode not in ('lockstep', 'realtime'):
            raise ValueError(f'mode: {mode!r} is neither lockstep nor realtime')
        self.period_ns, self.mode, self.hold = period_ns, mode, hold
        self.n_ticks, self.warmup, self.overrun_periods = n_ticks, warmup, overrun_periods
        self.drops = list(drops or [])
        self.wait_for_load, self.wait_for_horizon = wait_for_load, wait_for_horizon
        self.answered_k = -1          # newest sample answered (dropped answers too)
        self.horizon_k = -1           # newest sample whose horizon arrived
        self.wall_clock = False       # realtime, past the warm-up
        self.next_due: int | None = None   # deadline of the next realtime tick [ns]
        self.overruns = Overruns()

    # ------------------------------------------------------------------ inputs
    def dropped(self, k: int) -> bool:
        """True if the answer to sample k is treated as missing."""
        return any(a <= k < b for a, b in self.drops)

    def command(self, stamp_ns: int, dv, now_k: int | None = None) -> bool:
        """A command answering the sample at ``stamp_ns`` arrived (``now_k``: the current
        tick on the wall clock, for the stale check; None while paced). False if it is
        dropped or refused (stale)."""
        k = int(round(stamp_ns / self.period_ns))
        self.answered_k = max(self.answered_k, k)
        if self.dropped(k):
            return False
        return self.hold.offer(stamp_ns, dv, now_k)

    def horizon(self, stamp_ns: int, offsets, dv, expected=None) -> bool:
        """The command horizon predicted at the sample ``stamp_ns`` arrived (``expected``:
        the measurements it expects, :meth:`CommandHold.offer_horizon`)."""
        k = int(round(stamp_ns / self.period_ns))
        self.horizon_k = max(self.horizon_k, k)
        if self.dropped(k):
            return False
        return self.hold.offer_horizon(stamp_ns, offsets, dv, expected)

    # ------------------------------------------------------------------ paced ticks
    def paced(self, k: int) -> bool:
        """True while tick k waits for the graph's answers (not the wall clock)."""
        return self.mode == 'lockstep' or (k < self.warmup and not self.wall_clock)

    def may_advance(self, k: int, undelivered: bool = False, has_load: bool = True) -> bool:
        """Paced: may tick k run now? It waits for the answer to sample k (the command tick
        k+1 applies: waiting for it makes the run deterministic) unless ``undelivered``
        (sample k's measurement never went out, so nothing will answer it), and for the
        load of k (``has_load``) with ``wait_for_load``."""
        if not (self.answered_k >= k or undelivered):
            return False
        if self._horizon_pending(k):
            return False
        return has_load or not self.wait_for_load

    def _horizon_pending(self, k: int) -> bool:
        """Tick k will run on the horizon (the answer to k-1 is missing) and the horizon of
        the newest delivered command has not arrived yet. Waiting only then keeps lockstep
        deterministic without a second message on every tick's critical path."""
        newest = self.hold.newest_k
        if not self.wait_for_horizon or newest is None or newest >= k - 1:
            return False
        return self.horizon_k < newest

    def after_paced_tick(self, k_new: int, now_ns: int) -> str:
        """After a paced tick (the plant is now at ``k_new``): 'finished', 'wall_clock'
        (the warm-up is over: the wall clock drives from ``now_ns``) or 'publish' (send
        sample ``k_new`` and wait for its answer)."""
        if self.done(k_new):
            return 'finished'
        if self.mode == 'realtime' and k_new >= self.warmup:
            self.wall_clock = True
            self.hold.on_time = self.hold.late = 0   # the warm-up's counts are not a result
            self.next_due = now_ns
            return 'wall_clock'
        return 'publish'

    # ------------------------------------------------------------------ wall-clock ticks
    def due(self, now_ns: int, k: int) -> tuple[int, int] | None:
        """realtime: ``(deadline, overrun)`` of tick k if it is due at ``now_ns``, else
        None. A tick more than ``overrun_periods`` late is a simulator overrun: ``overrun``
        is how far behind [ns] (else 0), it is counted in :attr:`overruns`, and the tick's
        deadline becomes ``now_ns`` (the simulator pauses instead of catching up)."""
        due = self.next_due
        if due is None or now_ns < due:
            return None
        lag = now_ns - due
        if lag > self.overrun_periods * self.period_ns:
            self.overruns.add(k, lag)
            return now_ns, lag
        return due, 0

    def ticked(self, due: int, k_new: int) -> None:
        """A wall-clock tick with deadline ``due`` ran; the plant is now at ``k_new``."""
        self.next_due = None if self.done(k_new) else due + self.period_ns

    def stop(self) -> None:
        self.next_due = None

    def done(self, k: int) -> bool:
        return bool(self.n_ticks) and k >= self.n_ticks

    def applied(self, k: int, measured=None) -> np.ndarray:
        """Voltages of tick k (the hold's rules; ``measured``: sample k's
        ``[Δi_a, Δi_b, y_a, y_b]`` for the horizon feedback)."""
        return self.hold.applied(k, measured)
