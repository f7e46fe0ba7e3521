"""Plots of a sweep (matplotlib, Agg): the pass/fail map over two varied fields and the
distributions of the judged figures."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from .spec import SweepSpec

HISTOGRAMS = (('delay_margin_s', 1e3, 'delay margin [ms]'),
              ('phase_margin_deg', 1.0, 'phase margin [deg]'),
              ('zero_power_after_s', 1.0, 'zero power after [s]'),
              ('peak_command_v', 1.0, 'peak command [V]'),
              ('offset_error', 100.0, 'offset error [%]'),
              ('peak_current_a', 1.0, 'peak |Δi| [A]'))


def _values(table: pa.Table, name: str) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in table.column(name).to_pylist()],
                    dtype=float)


def pass_map(spec: SweepSpec, table: pa.Table, path: Path) -> Path:
    """Every case over the two fields of ``spec.plot_map``: passed, failed while stable,
    unstable; the nominal marked."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    xn, yn = spec.plot_map
    x, y = _values(table, xn), _values(table, yn)
    passed = np.array(table.column('passed').to_pylist(), dtype=bool)
    stable = np.array([bool(v) for v in table.column('stable').to_pylist()])
    nominal = np.array(table.column('nominal').to_pylist(), dtype=bool)
    fig, ax = plt.subplots(figsize=(7, 6))
    for mask, style, label in ((passed, dict(c='C2', marker='o'), 'passed'),
                               (~passed & stable, dict(c='C1', marker='s'),
                                'failed (stable)'),
                               (~stable, dict(c='C3', marker='x'), 'unstable')):
        if mask.any():
            ax.scatter(x[mask], y[mask], s=14, label=f'{label} ({int(mask.sum())})', **style)
    if nominal.any():
        ax.scatter(x[nominal], y[nominal], s=120, facecolors='none', edgecolors='k',
                   label='nominal')
    ax.set_xlabel(xn)
    ax.set_ylabel(yn)
    ax.set_title(f'sweep {spec.name!r}: {int(passed.sum())} of {len(passed)} passed')
    ax.legend(loc='best', fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def distributions(table: pa.Table, path: Path) -> Path:
    """Histograms of the judged figures (finite values only)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    for ax, (name, scale, label) in zip(axes.ravel(), HISTOGRAMS):
        v = _values(table, name) * scale
        v = v[np.isfinite(v)]
        if v.size:
            ax.hist(v, bins=min(40, max(5, v.size // 10)), color='C0')
        ax.set_xlabel(label)
        ax.set_ylabel('cases')
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
