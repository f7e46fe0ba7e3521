"""Figure-4 style plots of a run (matplotlib, Agg; no ROS)."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from maglev_tools.analysis.pipeline import Analysis
    from maglev_tools.analysis.response import LoopResponse


class OutputError(ValueError):
    """An output file or folder (plot, CSV) that cannot be written."""


def figure4(res: Analysis, path: str | Path) -> Path:
    """Command, position and current of each axis under the load, with the load and the
    predicted zero-power offset drawn; estimate-vs-truth and timing panels if available."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from maglev_plant.statics import RestPredictor
    s, rig, extra = res.series, res.rig, res.plot_extras
    has_truth = len(extra.get('est_t', ())) > 0
    rows = 4 if has_truth else 3
    fig, ax = plt.subplots(rows, 2, figsize=(12, 2.6 * rows + 0.8), sharex='col',
                           squeeze=False)
    loads, inv = np.unique(s.load, axis=0, return_inverse=True)   # few distinct loads
    predict = RestPredictor(rig)
    rests = [(predict(f, m), predict.linear(f, m)) for f, m in loads]
    pred = np.array([[(r.y_a, r.y_b), (lin.y_a, lin.y_b)] for r, lin in rests]).reshape(
        -1, 2, 2)[inv.ravel()] if len(s.load) else np.zeros((0, 2, 2))
    i0 = rig.electromagnets.bias_current
    for j, (name, y, di) in enumerate((('a', s.y_a, s.di_a), ('b', s.y_b, s.di_b))):
        ax[0, j].plot(s.t, s.u[:, j], lw=0.8, color='C0')
        ax[0, j].set_ylabel(f'Δv_{name} [V]')
        ax[0, j].set_title(f'axis {name}: command, position, current')
        ax[1, j].plot(s.t, y * 1e3, lw=0.8, color='C1', label=f'y_{name} measured')
        ax[1, j].plot(s.t, pred[:, 0, j] * 1e3, 'k--', lw=1.0,
                      label='zero-power rest (nonlinear plant)')
        ax[1, j].plot(s.t, pred[:, 1, j] * 1e3, ':', color='0.5', lw=1.0,
                      label='linear model')
        ax[1, j].set_ylabel(f'y_{name} [mm]')
        tw = ax[1, j].twinx()
        tw.fill_between(s.t, s.load[:, 0], step='post', alpha=0.07, color='C3', zorder=0)
        tw.set_ylabel('F_y load [N]', color='C3')
        ax[1, j].legend(loc='lower left', fontsize=8)
        ax[2, j].plot(s.t, di, lw=0.6, color='C2')
        ax[2, j].axhspan(-0.01 * i0, 0.01 * i0, color='C2', alpha=0.15, label='±1 % of i0')
        ax[2, j].set_ylabel(f'Δi_{name} [A]')
        ax[2, j].legend(loc='upper right', fontsize=8)
    if has_truth:   # observer error (left) and loop timing (right)
        t_est, err = extra['est_t'], extra['est_err']
        ax[3, 0].plot(t_est, err[:, 0] * 1e6, lw=0.6, color='C4')
        ax[3, 0].set_ylabel('y_a est − true [µm]', color='C4')
        tw = ax[3, 0].twinx()
        tw.plot(t_est, err[:, 1] * 1e3, lw=0.6, color='C5', alpha=0.7)
        tw.set_ylabel('vy_a est − true [mm/s]', color='C5')
        ax[3, 0].set_title('observer error (position, velocity)')
        if res.context.get('mode') == 'lockstep':
            # the plant waits for each command, and the recorder, behind, takes each
            # topic's backlog in turn: its receive times are no loop timing (±1 s apart)
            ax[3, 1].set_title('loop timing: none in lockstep (the plant waits for each '
                               'command)', fontsize=9)
            ax[3, 1].set_axis_off()
        elif len(extra['lat_t']):
            ax[3, 1].plot(extra['lat_t'], extra['lat_s'] * 1e3, '.', ms=1.5, color='C7')
            ax[3, 1].axhline(rig.period * 1e3, color='C3', lw=0.8, ls='--', label='one period')
            ax[3, 1].set_ylabel('sensor→command [ms]')
            ax[3, 1].set_title('loop timing (receive times at the recorder)')
            ax[3, 1].legend(loc='upper right', fontsize=8)
    for a in ax[-1]:
        a.set_xlabel('time [s]')
    ctx = res.context
    fig.suptitle(f'{ctx.get("scenario_name", "run")} on {ctx.get("rig_name", "rig")} '
                 f'({ctx.get("mode", "?")}): the position settles against the load, '
                 f'the current returns to zero')
    return save_figure(fig, path, '--plot')


def bode(axes: dict[str, tuple[LoopResponse, np.ndarray | None]], path: str | Path,
         option: str = '--response-plot') -> Path:
    """The measured loop of each probed axis (a column each): |L| and its phase, the input
    sensitivity |S| and its complement |T|, and the coherence over frequency, with the
    design's prediction (dashed) where there is one (``axes``: axis -> (measured loop,
    the design's L at its frequencies or None))."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(4, len(axes), figsize=(6.5 * len(axes), 10), sharex='col',
                           squeeze=False, gridspec_kw={'height_ratios': [3, 3, 3, 1]})

    def db(v):
        return 20 * np.log10(np.abs(v))
    for j, (axis, (r, pred)) in enumerate(axes.items()):
        f, col = r.freq_hz, ax[:, j]
        col[0].semilogx(f, db(r.loop), 'o-', ms=3, label='measured')
        col[1].semilogx(f, np.degrees(np.unwrap(np.angle(r.loop))), 'o-', ms=3,
                        label='measured')
        col[2].semilogx(f, db(r.sensitivity), 'o-', ms=3, color='C0', label='|S| measured')
        col[2].semilogx(f, db(r.complementary), 's-', ms=3, color='C1', label='|T| measured')
        if pred is not None:
            col[0].semilogx(f, db(pred), 'k--', label='design')
            col[1].semilogx(f, np.degrees(np.unwrap(np.angle(pred))), 'k--', label='design')
            col[2].semilogx(f, db(1 / (1 + pred)), '--', color='C0', label='|S| design')
            col[2].semilogx(f, db(pred / (1 + pred)), '--', color='C1', label='|T| design')
        col[0].axhline(0.0, color='0.6', lw=0.8)
        for edge in (-180.0, 180.0):                 # where the phase margin is read
            col[1].axhline(edge, color='0.6', lw=0.8)
        col[0].set_ylabel('|L| [dB]')
        col[1].set_ylabel('phase of L [deg]')
        col[2].set_ylabel('|S|, |T| [dB]')
        col[3].semilogx(f, r.coherence, '.-', color='C2')
        col[3].set_ylim(0, 1.05)
        col[3].set_ylabel('coherence')
        col[3].set_xlabel('frequency [Hz]')
        col[0].set_title(f'loop at the plant input of axis {axis} (the other closed)')
        for a in col[:3]:
            a.legend(fontsize=8)
            a.grid(True, which='both', alpha=0.3)
    return save_figure(fig, path, option)


def save_figure(fig, path: str | Path, option: str) -> Path:
    """Write ``fig`` to ``path`` (PNG at 110 dpi) and close it; OutputError naming
    ``option`` if it cannot be written."""
    import matplotlib.pyplot as plt
    fig.tight_layout()
    path = Path(path)
    try:
        fig.savefig(path, dpi=110)
    except OSError as exc:
        raise OutputError(f'cannot write the plot to {path}: {exc.strerror or exc}; choose '
                          f'another {option} path') from None
    finally:
        plt.close(fig)
    return path
