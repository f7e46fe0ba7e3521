"""Readable design report: requested vs achieved poles, separation, margins, offsets."""
from __future__ import annotations

import numpy as np

from maglev_plant.rig import Rig

from .design import Design


def _s(z: complex, T: float) -> complex:
    return complex(np.log(complex(z)) / T)


def _c(p: complex) -> str:
    p = complex(p)
    return f'{p.real:9.2f}' if abs(p.imag) < 1e-9 else f'{p.real:9.2f}{p.imag:+9.2f}j'


def format_report(d: Design) -> str:
    """The table that `maglev design` prints."""
    r, T = d.report, d.period
    lines = [f'Zero-power design for rig {d.rig.name!r} at {r["rate_hz"]:g} Hz '
             f'(T = {T * 1e3:g} ms, one-sample computation delay modelled)', '']
    ol = sorted(r['open_loop_poles'], key=lambda p: -p.real)
    lines.append('open-loop poles of the physical model [rad/s]: '
                 + ', '.join(_c(p).strip() for p in ol))
    for name, req, ach, err in (
            ('controller (8 + 2 delay)', r['controller_requested_z'], r['controller_achieved_z'],
             r['controller_error']),
            ('observer (4)', r['observer_requested_z'], r['observer_achieved_z'],
             r['observer_error'])):
        lines += ['', f'{name}: requested vs achieved, s = ln(z)/T [rad/s]  '
                      f'(max |Δz| = {err:.1e})']
        req_s = sorted(req, key=lambda z: (-abs(z), np.angle(z)))
        ach_left = list(ach)
        for z in req_s:
            k = int(np.argmin([abs(z - a) for a in ach_left]))
            a = ach_left.pop(k)
            lines.append(f'  {_c(_s(z, T))}   {_c(_s(a, T))}   |z| = {abs(a):.5f}')
    lines += ['', f'separation: closed loop with observer vs union of designed poles: '
                  f'max |Δz| = {r["separation_error"]:.1e}',
              f'closed-loop spectral radius: {r["closed_loop_spectral_radius"]:.5f} (< 1: stable)',
              '', 'loop margins (one axis broken at the plant input, the other closed):',
              '  axis  gain margin [lower, upper]   phase margin   crossover    delay margin']
    for m in r['margins']:
        if not m.get('stable'):
            lines.append(f'  {m["channel"]}     closed loop unstable')
            continue
        lines.append(f'  {m["channel"]}     [{m["gain_margin_lower"]:.3f}, '
                     f'{m["gain_margin_upper"]:.3f}]  ({20 * np.log10(m["gain_margin_lower"]):.1f},'
                     f' +{20 * np.log10(m["gain_margin_upper"]):.1f} dB)'
                     f'   {m.get("phase_margin_deg", float("nan")):6.1f} deg'
                     f'   {m.get("crossover_rad_s", float("nan")):7.1f} rad/s'
                     f'   {m.get("delay_margin_s", float("nan")) * 1e3:6.2f} ms')
    lines += ['', 'predicted zero-power offset: '
                  f'{r["offset_per_newton_m"] * 1e6:.4f} um per N of centred lateral load '
                  f'({r["offset_per_newton_m"] * 100e3:.3f} mm at 100 N), '
                  f'{r["yaw_per_newton_metre_rad"] * 1e6:.3f} urad per N*m of yaw moment']
    lines += ['', 'zero-power rest, linear model vs the nonlinear plant (coils\' 1/g² pull, '
                  'magnets\' heave coupling, roll):'] + offset_rows(d.rig)
    return '\n'.join(lines)


def design_loads(rig: Rig) -> list[tuple[float, float]]:
    """The loads the report predicts for [N, N·m]: the paper's 100 N, the rig's largest
    lateral load, half and all of its largest yaw moment (each once, within its limits)."""
    lim = rig.limits
    loads = [(min(100.0, lim.max_force), 0.0), (lim.max_force, 0.0),
             (0.0, 0.5 * lim.max_torque), (0.0, lim.max_torque)]
    return [w for w in dict.fromkeys(loads) if any(w)]


def offset_rows(rig: Rig) -> list[str]:
    """One line per :func:`design_loads` load: the linear and the nonlinear zero-power
    rest (:mod:`maglev_plant.statics`) and how far apart they are."""
    from maglev_plant.linear import to_platform, zero_power_offset
    from maglev_plant.model import PlantModel
    from maglev_plant.statics import NoEquilibrium, zero_power_rest
    model = PlantModel(rig, compiled=False)
    rows = []
    for f, m in design_loads(rig):
        ly, lpsi = to_platform(rig, *zero_power_offset(rig, f, m))
        what = (f'  F_y = {f:6.1f} N:    y', ly * 1e3, 'mm') if f else \
            (f'  M_z = {m:6.1f} N*m:  psi', lpsi * 1e6, 'urad')
        try:
            rest = zero_power_rest(rig, f, m, model=model)
        except NoEquilibrium as exc:
            rows.append(f'{what[0]} linear {what[1]:+.4f} {what[2]}, nonlinear: {exc}')
            continue
        nl = rest.y * 1e3 if f else rest.psi * 1e6
        rows.append(f'{what[0]} linear {what[1]:+.4f} {what[2]}, nonlinear {nl:+.4f} '
                    f'{what[2]} (the linear {100 * (what[1] / nl - 1):+.2f} % off)')
    return rows
