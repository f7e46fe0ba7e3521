"""Counting entries into a condition (no ROS): a touchdown on the stops, a run into an end
stop of the track. Entering is one, however long the condition then holds."""
from __future__ import annotations


class Entries:
    """How many times a condition became true (``count``), and whether it holds now
    (``inside``); false at the start."""

    def __init__(self) -> None:
        self.count, self.inside = 0, False

    def update(self, inside: bool) -> None:
        """The condition's value now."""
        inside = bool(inside)
        self.count += int(inside and not self.inside)
        self.inside = inside
