"""`maglev bag info BAG` and `maglev bag reindex BAG` (no ROS).

``info`` prints what `ros2 bag info` prints (read from metadata.yaml, without opening
the messages), then the run context the recorder stored: rig, scenario, mode, and the
recorder's own count of what it lost or kept apart.
"""
from __future__ import annotations

import json
from datetime import UTC, datetime
from typing import TYPE_CHECKING

# the reader (rosbags) only when a bag command runs: `maglev run` builds this parser too,
# and is sooner ready for it
if TYPE_CHECKING:
    from maglev_tools.bag.read import BagInfo

_CONTEXT = ('rig_name', 'rig_digest', 'scenario_name', 'mode', 'plant', 'rate_hz',
            'duration_s', 'seed')          # the short run-context keys, in this order
_LABEL = 19                                 # as `ros2 bag info`: labels padded to 19


def _size(n: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n:.1f} {unit}' if unit != 'B' else f'{n} B'
        n /= 1024
    return f'{n:.1f} GiB'


def _time(ns: int) -> str:
    t = datetime.fromtimestamp(ns / 1e9, tz=UTC)
    return f'{t:%b %d %Y %H:%M:%S}.{ns % 1_000_000_000:09d} UTC ({ns // 10**9}.{ns % 10**9:09d})'


def _recorder(context: dict[str, str]) -> list[str]:
    """The recorder's own count: lost (sequence numbers), before its first message, foreign."""
    try:
        rec = json.loads(context.get('recorder_lost', ''))
    except ValueError:
        return ['(no count stored: a recorder older than the sequence-number count, or '
                'another recorder)']
    lost = {t: n for t, n in (rec.get('lost') or {}).items() if n}
    early = {t: n for t, n in (rec.get('before_first') or {}).items() if n}
    foreign = {f'{t} from {node}': n for t, by in (rec.get('foreign') or {}).items()
               for node, n in by.items()}
    out = [f'lost {", ".join(f"{n} {t}" for t, n in sorted(lost.items())) or "nothing"}']
    if early:
        out.append('published before its first message: '
                   + ', '.join(f'{n} {t}' for t, n in sorted(early.items())))
    if foreign:
        out.append('foreign (kept apart on TOPIC/foreign): '
                   + ', '.join(f'{n} {k}' for k, n in sorted(foreign.items())))
    return out


def format_info(info: BagInfo) -> str:
    """The text of `maglev bag info`."""
    def row(label: str, value: str) -> str:
        return f'{label + ":":<{_LABEL}}{value}'
    lines = [row('Files', ', '.join(info.files)), row('Bag size', _size(info.size_bytes)),
             row('Storage id', info.storage), row('ROS Distro', info.ros_distro),
             row('Duration', f'{info.duration_ns / 1e9:.9f}s'),
             row('Start', _time(info.start_ns)),
             row('End', _time(info.start_ns + info.duration_ns)),
             row('Messages', str(info.messages))]
    topics = [f'Topic: {t.name} | Type: {t.msgtype} | Count: {t.count} | '
              f'Serialization Format: {t.serialization}' for t in info.topics]
    lines.append(row('Topic information', topics[0] if topics else ''))
    lines += [' ' * _LABEL + t for t in topics[1:]]
    ctx = info.context
    run = [f'{k} {ctx[k][:16] if k == "rig_digest" else ctx[k]}' for k in _CONTEXT if k in ctx]
    lines.append(row('Run context', ', '.join(run) if run else '(none: not a maglev bag)'))
    if ctx:
        rec = _recorder(ctx)
        lines.append(row('Recorder', rec[0]))
        lines += [' ' * _LABEL + r for r in rec[1:]]
    return '\n'.join(lines)


def add_parser(sub) -> None:
    p = sub.add_parser('bag', help='bag tools (info, reindex, view)')
    bsub = p.add_subparsers(dest='bag_command', required=True)
    i = bsub.add_parser('info', help='what `ros2 bag info` prints, and the run context')
    i.add_argument('bag', help='a bag folder, a run folder, or the bag\'s .mcap file')

    def info(a) -> int:
        from maglev_tools.bag.read import BagError, bag_info
        try:
            print(format_info(bag_info(a.bag)))
        except BagError as exc:
            print(f'error: {exc}')
            return 2
        return 0
    i.set_defaults(func=info)

    r = bsub.add_parser('reindex', help='rebuild a bag whose recorder died (metadata, index)')
    r.add_argument('bag')
    r.add_argument('--force', action='store_true', help='even if metadata.yaml exists')

    def run(a) -> int:
        from maglev_tools.bag.read import BagError
        from maglev_tools.bag.reindex import reindex
        try:
            rep = reindex(a.bag, a.force, progress=True)
        except BagError as exc:
            print(f'error: {exc}')
            return 2
        print(rep.summary())
        for t, n in sorted(rep.messages.items()):
            print(f'  {t}: {n}')
        return 0
    r.set_defaults(func=run)

    from maglev_tools.view.replay import add_parser as add_view  # imports foxglove on use
    add_view(bsub)
