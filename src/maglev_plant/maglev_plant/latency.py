"""Sensor-to-command latency measured where the command is applied (no ROS).

From the moment the plant (or the hardware driver) publishes the measurement of sample k
to the moment the command answering sample k arrives, on the plant's monotonic clock
[ns]. Kept as a histogram (10 µs bins up to 100 ms, one overflow bin) so a long run costs
no memory; the maximum is exact. The per-sample bookkeeping is plain Python lists (numpy's
scalar indexing costs several us per call at 1 kHz), and so are the quantiles.
"""
from __future__ import annotations

import numpy as np

BIN_NS = 10_000
N_BINS = 10_000            # 100 ms; later answers go to the overflow bin


class LoopLatency:
    def __init__(self, keep: int = 4096) -> None:
        self._k = [-1] * keep              # sample whose send time is kept
        self._t = [0] * keep
        self._hist = [0] * (N_BINS + 1)
        self.max_ns = 0
        self.n = 0

    def sent(self, k: int, t_ns: int) -> None:
        """The measurement of sample ``k`` was published at ``t_ns``."""
        j = k % len(self._k)
        self._k[j], self._t[j] = k, t_ns

    def answered(self, k: int, t_ns: int) -> int | None:
        """The command answering sample ``k`` arrived at ``t_ns``; its latency [ns], or None
        for a sample not (or no longer) kept, or answered before."""
        j = k % len(self._k)
        if self._k[j] != k:
            return None
        self._k[j] = -1
        lat = max(0, int(t_ns - self._t[j]))
        self._hist[min(lat // BIN_NS, N_BINS)] += 1
        self.max_ns = max(self.max_ns, lat)
        self.n += 1
        return lat

    @property
    def hist(self) -> np.ndarray:
        """Answers per 10 µs bin (the last bin: 100 ms and later)."""
        return np.array(self._hist, dtype=np.int64)

    def quantiles(self, qs: tuple[float, ...]) -> list[float]:
        """Upper edges of the bins holding quantiles ``qs`` [s] (NaN before any answer).

        A scan of the bins up to the highest quantile's, in plain Python: the loop's
        quantiles lie in the first ~100 bins, so this costs a few µs where converting the
        10 001 bins to numpy cost ~0.6 ms on the plant's loop thread once a second."""
        if not self.n:
            return [float('nan')] * len(qs)
        want = sorted((q * self.n, i) for i, q in enumerate(qs))
        out = [float('nan')] * len(qs)
        total, j = 0, 0
        for b, count in enumerate(self._hist):
            total += count
            while j < len(want) and total >= want[j][0]:
                out[want[j][1]] = min((b + 1) * BIN_NS, self.max_ns) * 1e-9
                j += 1
            if j == len(want):
                break
        return out

    def quantile(self, q: float) -> float:
        """Upper edge of the bin holding quantile ``q`` [s] (NaN before any answer)."""
        return self.quantiles((q,))[0]

    def summary(self) -> dict[str, float]:
        """p50, p99, max [s] and the number of answers."""
        p50, p99 = self.quantiles((0.5, 0.99))
        return {'p50': p50, 'p99': p99, 'max': self.max_ns * 1e-9, 'n': self.n}

    def diag_values(self) -> dict[str, str | int]:
        """The ``/diagnostics`` values: latency_p50_us, latency_p99_us, latency_max_us,
        latency_samples (read back by the analysis)."""
        s = self.summary()
        return {**{f'latency_{q}_us': f'{s[q] * 1e6:.0f}' for q in ('p50', 'p99', 'max')},
                'latency_samples': s['n']}
