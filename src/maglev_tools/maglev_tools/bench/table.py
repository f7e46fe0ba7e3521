"""The table `make bench` prints: one row per benchmark with the figure, the target and a
plain verdict (met / missed / report), from the results dictionary it writes as JSON."""
from __future__ import annotations

from typing import Any

Row = tuple[str, str, str, str]    # benchmark, measured, target, verdict


def _verdict(ok: bool) -> str:
    return 'met' if ok else 'MISSED'


def _realtime(name: str, r: dict) -> Row:
    """Our figures, the probe's beside them, and the row's targets (``r['targets']``)."""
    tg = r.get('targets') or {'on_time_fraction': 0.99, 'latency_p99_ms': 1.0,
                              'recorder_lost': 0}
    if 'on_time_fraction' not in r:
        return name, f'error: {r.get("error", "?")[:80]}', _targets(tg), 'MISSED'
    on = r['on_time_fraction']
    p99 = r.get('median_latency_p99_ms', r.get('latency_p99_ms'))
    p99_plant = r.get('median_plant_latency_p99_ms', r.get('plant_latency_p99_ms'))
    lost = r.get('recorder_lost')
    runs = r.get('runs', [r])
    lev = sum(1 for x in runs if x.get('levitated'))
    touch = sum(x.get('touchdowns') or 0 for x in runs)
    age = [(x.get('plant_latency_max_ms'), x.get('probe_max_ms')) for x in runs]
    checks = {'on time': on >= tg['on_time_fraction'],
              '0 lost': lost == 0 if 'recorder_lost' in tg else True}
    if 'latency_p99_ms' in tg:
        checks['p99 (recorder)'] = p99 is not None and p99 <= tg['latency_p99_ms']
    if 'plant_latency_p99_ms' in tg:
        checks['p99 (plant)'] = p99_plant is not None and p99_plant <= tg['plant_latency_p99_ms']
    if 'touchdowns' in tg:
        checks['no touchdown'] = lev == len(runs) and touch == 0
    probe = [x.get('probe_within_period_fraction') for x in runs
             if x.get('probe_within_period_fraction') is not None]
    if 'max_age_over_probe_ms' in tg:
        checks['max age <= probe + 2 ms'] = bool(probe) and all(
            a is not None and p is not None and a <= p + tg['max_age_over_probe_ms']
            for a, p in age)
    missed = [k for k, ok in checks.items() if not ok]
    measured = (f'{100 * on:.2f} % on time, p99 {_ms(p99)} (recorder) / {_ms(p99_plant)} '
                f'(plant), lost {lost}, levitated {lev} of {len(runs)}, touchdowns {touch}')
    if probe:
        measured += (f'; probe: {100 * min(probe):.2f} % of wake-ups within a period, max '
                     f'{max(p for _, p in age if p is not None):.1f} ms')
        ours = [a for a, _ in age if a is not None]     # none where every run failed
        if ours:
            worst = max((a or 0) / p for a, p in age if p)
            measured += f'; our max age {max(ours):.1f} ms ({worst:.1f}x the probe\'s)'
        else:
            measured += '; our max age: no run ended with one'
    elif runs and runs[0].get('probe_skipped'):
        measured += f'; probe skipped: {runs[0]["probe_skipped"][:60]}'
    errors = [x['error'] for x in runs if x.get('error')]
    if errors:
        measured += f'; {len(errors)} of {len(runs)} run(s) failed: {errors[0].strip()[-80:]}'
    cpu = [(x['cpu_realtime_percent'], x.get('cpu_budget_percent')) for x in runs
           if x.get('cpu_realtime_percent') is not None]
    if cpu:                  # the loop's CPU against the kernel's realtime budget
        top = max(cpu)
        measured += f'; CPU of the realtime processes up to {top[0]:.0f} %' + (
            f' of {top[1]:.0f} %' if top[1] else '')
        at = sum(1 for x in runs if x.get('cpu_at_limit'))
        if at:
            measured += f' (at the kernel\'s realtime budget in {at} of {len(runs)})'
    return (name, measured, _targets(tg),
            'met' if not missed else 'MISSED: ' + ', '.join(missed))


def _ms(v) -> str:
    return f'{v:.2f} ms' if v is not None else '?'


def _targets(tg: dict) -> str:
    parts = [f'>= {100 * tg["on_time_fraction"]:g} %']
    if 'plant_latency_p99_ms' in tg:
        parts.append(f'p99 (plant) <= {tg["plant_latency_p99_ms"]:g} ms')
    if 'latency_p99_ms' in tg:
        parts.append(f'p99 <= {tg["latency_p99_ms"]:g} ms')
    if 'touchdowns' in tg:
        parts.append('0 touchdowns')
    if 'recorder_lost' in tg:
        parts.append('0 lost')
    if 'max_age_over_probe_ms' in tg:
        parts.append(f'max age <= probe max + {tg["max_age_over_probe_ms"]:g} ms')
    return ', '.join(parts)


def _python_speed(row: dict) -> str:
    """The machine's plain-Python speed during a row (bench.timing.python_loop_ns)."""
    if 'python_loop_ns' not in row:
        return ''
    return (f'; plain Python {row["python_loop_ns"]:.0f} ns per loop iteration before, '
            f'{row["python_loop_ns_after"]:.0f} after')


def rows(res: dict[str, Any]) -> list[Row]:
    """Table rows for the benchmarks present in ``res``."""
    out: list[Row] = []
    if 'model' in res:
        m = res['model']
        out.append(('model step', f'plant {m["model_step_us"]:.1f} us, observer + controller '
                    f'{m["observer_controller_us"]:.1f} us', 'report', 'report'))
    if 'track' in res:
        t = res['track']
        v = t['track_step_us']
        out.append(('plant step on a track',
                    f'{v:.0f} us compiled ({t["track_step_python_us"]:.0f} us Python); '
                    f'offline loop {t["track_offline_sim_s_per_wall_s"]:.1f} sim s / wall s',
                    f'<= {t["target_us"]:g} us', _verdict(v <= t['target_us'])))
    if 'offline' in res:
        o = res['offline']
        v = o['offline_sim_s_per_wall_s']
        out.append(('offline simulation', f'{v:.0f} sim s / wall s', f'>= {o["target"]:g} '
                    f'(aim {o["aim"]:g})', _verdict(v >= o['target'])))
    if 'lockstep' in res:
        ls = res['lockstep']
        if 'lockstep_sim_s_per_wall_s' in ls:
            v = ls['lockstep_sim_s_per_wall_s']
            out.append(('lockstep speed (separate processes)', f'{v:.2f} sim s / wall s',
                        f'>= {ls["target"]:g} (aim {ls["aim"]:g})', _verdict(v >= ls['target'])))
            for k in ls.get('composed', {}):
                out.append((f'lockstep, {k} composed', f'{ls[f"composed_{k}_sim_s_per_wall_s"]:.2f}'
                            ' sim s / wall s', '(lever)', 'report'))
        else:
            out.append(('lockstep speed', f'error: {ls.get("error", "?")[:80]}', '>= 1.5',
                        'MISSED'))
    if 'startup' in res:
        st = res['startup']
        if 'command_to_first_sample_s' in st:
            v = st['command_to_first_sample_s']
            out.append((f'start-up ({st["duration_s"]:g} s lockstep run)',
                        f'command to first sample {v:.1f} s, last sample to exit '
                        f'{st["last_sample_to_exit_s"]:.1f} s (wall {st["wall_s"]:.1f} s)'
                        + _python_speed(st),
                        f'first sample <= {st["target_first_s"]:g} s',
                        _verdict(v <= st['target_first_s'])))
        else:
            out.append(('start-up', f'error: {st.get("error", "?")[:80]}', '<= 3 s', 'MISSED'))
    if 'identify' in res:
        idn = res['identify']
        if 'identify_wall_s' in idn:
            v = idn['identify_wall_s']
            out.append((f'maglev identify, {idn["bag_duration_s"]:g} s bag', f'{v:.1f} s',
                        f'< {idn["target_s"]:g} s', _verdict(v < idn['target_s'])))
        else:
            out.append(('maglev identify', f'error: {idn.get("error", "?")[:80]}', '< 10 s',
                        'MISSED'))
    for key in [k for k in res if k.startswith('realtime')]:
        name = 'realtime 1 kHz' + key[len('realtime'):].replace('_composed_', ', composed ') \
            .replace('_loaded', ', loaded').replace('_hardware', ', hardware driver + emulator')
        out.append(_realtime(name, res[key]))
    if 'stalls' in res:
        from maglev_tools.bench.stalls import rows as stall_rows
        out += (stall_rows(res['stalls']) if 'cases' in res['stalls'] else
                [('SIGSTOP of a loop process', f'error: {res["stalls"].get("error", "?")[:80]}',
                  'no touchdown, no trip', 'MISSED')])
    if 'viewer' in res:
        from maglev_tools.bench.view import rows as viewer_rows
        out += viewer_rows(res['viewer'])
    for key in [k for k in res if k.startswith('rate_limit')]:
        r = res[key]
        best = r.get('highest_rate_99_on_time_hz')
        name = 'rate limit' + (f' ({r["compose"]})' if r.get('compose') else '')
        out.append((name, f'{best:g} Hz' if best else 'none of the rates', 'report',
                    'report'))
    if 'sweep' in res:
        sw = res['sweep']
        if 'cases_per_s_1_worker' in sw:
            out.append((f'maglev sweep, {sw["cases"]} cases of {sw["duration_s"]:g} s',
                        f'{sw["cases_per_s_1_worker"]:.2f} cases/s (1 worker), '
                        f'{sw["cases_per_s_2_workers"]:.2f} (2 workers: '
                        f'{sw["scaling"]:.2f}x)', 'report (scaling)', 'report'))
            flat = sw['peak_rss_mib_4x_cases'] <= 1.1 * sw['peak_rss_mib']
            out.append(('maglev sweep memory', f'peak {sw["peak_rss_mib"]:.0f} MiB for '
                        f'{sw["cases"]} cases, {sw["peak_rss_mib_4x_cases"]:.0f} MiB for '
                        f'{sw["cases_4x"]}', 'flat in the cases (within 10 %)',
                        _verdict(flat)))
        else:
            out.append(('maglev sweep', f'error: {sw.get("error", "?")[:80]}', 'report',
                        'MISSED'))
    if 'decoding' in res:
        d = res['decoding']
        out.append(('bag decoding', f'{d["speedup"]:.1f}x faster than rosbags '
                    f'({d["fast_s"]:.2f} s vs {d["generic_s"]:.1f} s)',
                    f'>= {d["target_speedup"]:g}x', _verdict(d['speedup'] >= d['target_speedup'])))
    if 'analysis' in res:
        a = res['analysis']
        t, m = a['time_ratio_10_to_1'], a['memory_ratio_10_to_1']
        out.append(('analysis scaling', f'10 min / 1 min: time x{t:.1f}, memory x{m:.2f}',
                    'time ~linear, memory flat', _verdict(t <= 20 and m <= 1.5)))
    return out


def format_table(table: list[Row]) -> str:
    """A Markdown table (readable as plain text too)."""
    head: Row = ('benchmark', 'measured', 'target', 'verdict')
    widths = [max(len(r[i]) for r in [head, *table]) for i in range(4)]
    line = lambda r: '| ' + ' | '.join(c.ljust(w) for c, w in zip(r, widths)) + ' |'  # noqa: E731
    return '\n'.join([line(head), '|' + '|'.join('-' * (w + 2) for w in widths) + '|',
                      *map(line, table)])
