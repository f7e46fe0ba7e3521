"""Gains for a node: a gains file checked against the rig, or a design at start-up."""
from __future__ import annotations

from maglev_plant.rig import Rig

from .gains import Gains, gains_of, load_gains


def gains_for(rig: Rig, gains_file: str = '', poles_file: str = '') -> Gains:
    """Load ``gains_file`` (refused if designed for another rig or rate), else design from
    the rig and ``poles_file`` (empty: the shipped poles)."""
    if gains_file:
        return load_gains(gains_file, rig)
    from .design import design, load_poles
    return gains_of(design(rig, load_poles(poles_file or None)))
