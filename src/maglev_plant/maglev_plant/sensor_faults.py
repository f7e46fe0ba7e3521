"""Position-sensor faults at the converter (no ROS), shared by the simulator and the board
emulator: a stuck, saturated or noisy-burst channel and missing samples.

A fault is written ``KIND:CHANNEL:START:DURATION[:MAGNITUDE]``, for example
``stuck:y_a:2.0:0`` (y_a frozen from t = 2 s to the end), ``saturated:y_b:1.5:0.2``,
``noise:y_a:3.0:0.05:0.002`` (50 ms of extra Gaussian noise, 2 mm rms) or
``missing:all:2.0:0.03`` (30 ms of samples never delivered). DURATION 0 means until the
end of the run; times are seconds of sample time.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KINDS = ('stuck', 'saturated', 'noise', 'missing')
CHANNELS = {'y_a': 0, 'y_b': 1}


class FaultSpecError(ValueError):
    """A sensor-fault specification cannot be parsed."""


@dataclass(frozen=True)
class SensorFault:
    kind: str
    channel: str          # y_a, y_b (missing: all)
    start: float          # s
    duration: float       # s, 0: until the end
    magnitude: float = 0.0   # noise: rms [m]

    def active(self, t: float) -> bool:
        return t >= self.start and (self.duration <= 0 or t < self.start + self.duration)


def parse_fault(text: str) -> SensorFault:
    """Parse ``KIND:CHANNEL:START:DURATION[:MAGNITUDE]``; errors name the part and the fix."""
    parts = text.strip().split(':')
    if len(parts) not in (4, 5):
        raise FaultSpecError(f'sensor fault {text!r}: write KIND:CHANNEL:START:DURATION'
                             f'[:MAGNITUDE], e.g. stuck:y_a:2.0:0')
    kind, channel = parts[0], parts[1]
    if kind not in KINDS:
        raise FaultSpecError(f'sensor fault {text!r}: kind {kind!r} is not one of {KINDS}')
    allowed = ('all',) if kind == 'missing' else tuple(CHANNELS)
    if channel not in allowed:
        raise FaultSpecError(f'sensor fault {text!r}: channel {channel!r}; for {kind} use one '
                             f'of {allowed}')
    try:
        nums = [float(p) for p in parts[2:]]
    except ValueError:
        raise FaultSpecError(f'sensor fault {text!r}: START, DURATION and MAGNITUDE are '
                             f'numbers (seconds, seconds, metres)') from None
    if not all(np.isfinite(nums)) or nums[0] < 0 or nums[1] < 0:
        raise FaultSpecError(f'sensor fault {text!r}: START and DURATION must be >= 0')
    magnitude = nums[2] if len(nums) == 3 else 0.0
    if kind == 'noise' and magnitude <= 0:
        raise FaultSpecError(f'sensor fault {text!r}: noise needs a MAGNITUDE > 0 (rms, m)')
    return SensorFault(kind, channel, nums[0], nums[1], magnitude)


class SensorFaults:
    """Applies a list of faults to the raw counts of each sample.

    Parameters
    ----------
    faults : list of SensorFault
    position_counts_per_m : float
        Converter counts per metre of the position channels (K_s / LSB).
    cmax : int
        Largest count of the converter (the rail a saturated channel reads).
    seed : int
        Seed of the burst noise (independent of the sensor noise).
    """

    def __init__(self, faults: list[SensorFault], position_counts_per_m: float, cmax: int,
                 seed: int = 0) -> None:
        self.faults = list(faults)
        self.scale = position_counts_per_m
        self.cmax = cmax
        self.rng = np.random.default_rng(seed + 7919)
        self._stuck: dict[int, int] = {}

    @classmethod
    def from_specs(cls, specs, sensors, seed: int = 0) -> SensorFaults:
        """From specification strings and a :class:`~maglev_plant.model.Sensors`."""
        faults = [parse_fault(s) for s in specs if s]
        return cls(faults, sensors.gains[0] / sensors.lsb, sensors.cmax, seed)

    def apply(self, t: float, counts: np.ndarray) -> np.ndarray | None:
        """Counts as the faulty sensors deliver them at sample time ``t`` [s]; None when the
        sample is missing."""
        out = np.array(counts, dtype=np.int64)
        for f in self.faults:
            ch = CHANNELS.get(f.channel, -1)
            if not f.active(t):
                if f.kind == 'stuck':
                    self._stuck.pop(ch, None)
                continue
            if f.kind == 'missing':
                return None
            if f.kind == 'stuck':
                out[ch] = self._stuck.setdefault(ch, int(out[ch]))
            elif f.kind == 'saturated':
                out[ch] = self.cmax
            elif f.kind == 'noise':
                extra = f.magnitude * self.scale * self.rng.standard_normal()
                out[ch] = int(np.clip(out[ch] + round(extra), -self.cmax - 1, self.cmax))
        return out
