"""The CPU the graph's processes used, from their own /diagnostics reports (no ROS).

Every node reports its process's CPU share since its previous report
(:mod:`maglev_msgs_py.node.cpu`: ``cpu_percent`` of one CPU, ``realtime``, ``cpus``,
``rt_share_limit``). Per node this takes the median and the largest report, leaving out
each node's first report (its start-up) and its last (its drain and exit). The processes
whose loop ran in real time share the kernel's realtime budget, ``cpus × rt_share_limit``
(2 × 95 % on a default Linux with two CPUs): a realtime run whose realtime processes
typically use :data:`AT_LIMIT` of that budget or more is at the limit, and the kernel stops
them for the rest of each second once the budget is spent (stalls of tens of ms at a 1 s
cadence, every loop process at once).
"""
from __future__ import annotations

import statistics
from typing import Any

AT_LIMIT = 0.9      # share of the realtime budget from which a run is "at the limit"


def _float(v: Any) -> float | None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if x == x and x >= 0 else None          # NaN and negative values: unusable


def cpu_use(diagnostics: list[dict], realtime_run: bool) -> dict[str, Any] | None:
    """Per node and in total, from ``diagnostics`` (as :class:`BagData` reads them); None
    for a bag whose nodes did not report their CPU (older bags). ``at_limit`` only for a
    ``realtime_run``: in lockstep the loop runs as fast as it can, busy by design."""
    by_node: dict[str, list[dict]] = {}
    for d in diagnostics:
        if 'cpu_percent' in d.get('values', {}):
            by_node.setdefault(d['name'], []).append(d['values'])
    if not by_node:
        return None
    nodes, cpus, limit = {}, None, None
    for name, reports in by_node.items():
        steady = reports[1:-1] or reports
        pct = [x for x in (_float(r['cpu_percent']) for r in steady) if x is not None]
        if not pct:
            continue
        nodes[name.rsplit('/', 1)[-1]] = {
            'median_percent': statistics.median(pct), 'max_percent': max(pct),
            'reports': len(pct), 'realtime': any(r.get('realtime') == 'yes' for r in reports)}
        last = reports[-1]
        cpus = cpus or _int(last.get('cpus'))
        limit = limit if limit is not None else _float(last.get('rt_share_limit'))
    if not nodes:
        return None
    rt = sum(n['median_percent'] for n in nodes.values() if n['realtime'])
    out: dict[str, Any] = {'nodes': nodes, 'total_percent': sum(n['median_percent']
                                                                 for n in nodes.values()),
                           'realtime_percent': rt, 'cpus': cpus, 'rt_share_limit': limit}
    if cpus and limit is not None and any(n['realtime'] for n in nodes.values()):
        budget = 100.0 * cpus * limit
        out['realtime_budget_percent'] = budget
        out['at_limit'] = (rt >= AT_LIMIT * budget) if realtime_run else None
    return out


def _int(v: Any) -> int | None:
    x = _float(v)
    return int(x) if x else None


def format_cpu(cpu: dict[str, Any]) -> str:
    """One summary line; for a realtime run it says whether the loop was at the kernel's
    realtime budget."""
    parts = ', '.join(f'{k} {v["median_percent"]:.0f} %' for k, v in
                      sorted(cpu['nodes'].items(), key=lambda kv: -kv[1]['median_percent']))
    line = f'  CPU (each node\'s own report, median): {parts}'
    budget = cpu.get('realtime_budget_percent')
    if budget is None:
        return line
    line += (f'; the realtime ones {cpu["realtime_percent"]:.0f} % of the '
             f'{budget:.0f} % the kernel grants realtime tasks ({cpu["cpus"]} CPUs x '
             f'{100 * cpu["rt_share_limit"]:.0f} %, kernel.sched_rt_runtime_us)')
    if cpu.get('at_limit'):
        line += (': AT THE LIMIT, so the kernel stops the loop for the rest of a second '
                 'once the budget is spent (stalls of up to tens of ms, once a second); '
                 'a lower --rate, or fewer processes on this machine, gives it room')
    return line
