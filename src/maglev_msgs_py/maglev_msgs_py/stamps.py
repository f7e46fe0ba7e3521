"""Stamp windows of a per-sample stream (no ROS).

A stream's stamps go up one period at a time, with gaps where samples never came. One
message stamped far ahead (a publisher's bug, or anyone on the domain when endpoint
pinning is off) would make an observer predict through years of samples, or a node treat
every later message as old. :class:`AheadLimit` refuses such a stamp, unless ``resync``
messages in a row, each one period after the other, show the source really moved on (a
board that was off the link for longer than the limit).
"""
from __future__ import annotations


class AheadLimit:
    """Refuse stamps more than ``limit_ns`` ahead of the last one taken.

    Parameters
    ----------
    period_ns : int
        Sample period [ns].
    limit_ns : int
        The largest jump ahead taken at once [ns].
    resync : int
        Messages in a row, one period apart, beyond the limit that are taken after all.
    """

    def __init__(self, period_ns: int, limit_ns: int, resync: int = 3) -> None:
        self.period_ns, self.limit_ns, self.resync = int(period_ns), int(limit_ns), int(resync)
        self.refused = 0
        self._run: list[int] = []

    def ok(self, last_ns: int | None, stamp_ns: int) -> bool:
        """True if ``stamp_ns`` may be used after ``last_ns`` (None: nothing taken yet)."""
        if stamp_ns < 0:
            self.refused += 1
            return False
        if last_ns is None or last_ns < 0 or stamp_ns - last_ns <= self.limit_ns:
            self._run.clear()
            return True
        if self._run and abs(stamp_ns - self._run[-1] - self.period_ns) > self.period_ns // 2:
            self._run.clear()
        self._run.append(stamp_ns)
        if len(self._run) >= self.resync:
            self._run.clear()
            return True
        self.refused += 1
        return False
