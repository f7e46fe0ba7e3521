"""`maglev bag view BAG [--out FILE] [--rate HZ]`: a recorded bag as the live viewer would
have served it, written to one MCAP file for Foxglove (no ROS).

Every message of the bag goes through the viewer's own model (:class:`.model.ViewModel`)
with its receive time, so the file holds the rig topics (decimated as live) and the
viewer's channels (the zero-power rest, the limits, the timing, the context) on the same
time base, and the shipped layout shows every panel. The rig and the command limit are
the run's own, from the bag's context.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from maglev_msgs_py import contract as c

_CONTEXT_KEYS = ('rig_name', 'rig_digest', 'scenario_name', 'mode', 'plant', 'rate_hz',
                 'duration_s', 'seed', 'version', 'started')


@dataclass
class Replayed:
    """What a replay wrote: the file, messages read, records written by channel."""

    path: Path
    messages: int = 0
    records: dict[str, int] = field(default_factory=dict)

    def summary(self) -> str:
        rows = '\n'.join(f'  {ch}: {n}' for ch, n in sorted(self.records.items()))
        return (f'wrote {self.path}: {sum(self.records.values())} records from '
                f'{self.messages} messages\n{rows}')


def namespace_of(topics: list[str]) -> str:
    """The namespace of a bag's rig topics ('/maglev/measurement' -> '/maglev')."""
    for name in topics:
        if name.endswith('/' + c.MEASUREMENT.name):
            return name[:-len(c.MEASUREMENT.name) - 1] or '/'
    return c.DEFAULT_NAMESPACE


def replay(bag: str | Path, out: str | Path | None = None, rate_hz: float = 50.0,
           overwrite: bool = False, progress: bool = False) -> Replayed:
    """Write the viewer's view of ``bag`` to ``out`` (default: ``view.mcap`` beside the
    bag folder)."""
    from maglev_tools.analysis.pipeline import rig_of  # the run's rig, as the analysis
    from maglev_tools.bag.read import BagError, bag_folder, iter_messages
    from maglev_tools.view.channels import pass_through
    from maglev_tools.view.model import ViewModel
    from maglev_tools.view.sink import ViewChannels  # foxglove: only when it is used
    folder = bag_folder(bag)
    data, messages = iter_messages(folder)
    out = Path(out) if out else folder.parent / 'view.mcap'
    if out.exists() and not overwrite:
        raise BagError(f'{out} exists: give another --out or --overwrite')
    dv_limit = None
    if data.context.get('gains'):
        dv_limit = float(yaml.safe_load(data.context['gains']).get('dv_limit'))
    context = {k: data.context[k] for k in _CONTEXT_KEYS if k in data.context}
    namespace = namespace_of(list(data.counts))
    passed = pass_through(data.context.get('plant'))      # no truth from the hardware
    model = ViewModel(rig_of(data), rate_hz, namespace, dv_limit, context, passed)
    channels = ViewChannels(namespace, passed)
    done = Replayed(out)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=sum(data.counts.values()), unit='msg', desc='bag to view',
                   leave=False)
    writer = channels.record(out, overwrite=overwrite)
    last_context = None
    try:
        for key, _topic, log_ns, raw in messages:
            done.messages += 1
            records = model.take(key, raw, log_ns)
            if key == c.DIAGNOSTICS.name and (last_context is None
                                              or log_ns - last_context >= 10**9):
                records.append(model.context(log_ns))       # once a second, as live
                last_context = log_ns
            channels.log(records)
            for r in records:
                done.records[r.channel] = done.records.get(r.channel, 0) + 1
            if bar is not None:
                bar.update(1)
    finally:
        writer.close()
        if bar is not None:
            bar.close()
    return done


def add_parser(bsub) -> None:
    """`maglev bag view` (under `maglev bag`)."""
    v = bsub.add_parser('view', help='write a bag as the live viewer serves it (one MCAP '
                        'for Foxglove, with the zero-power rest, limits and timing)')
    v.add_argument('bag', help='a bag folder, a run folder, or the bag\'s .mcap file')
    v.add_argument('--out', help='the MCAP file to write (default: view.mcap beside the bag)')
    v.add_argument('--rate', type=float, default=50.0,
                   help='rate of the per-sample topics [Hz of sample time] (default 50)')
    v.add_argument('--overwrite', action='store_true', help='replace an existing file')

    def run(a) -> int:
        try:
            print(replay(a.bag, a.out, a.rate, a.overwrite, progress=True).summary())
        except ValueError as exc:          # a BagError too
            print(f'error: {exc}')
            return 2
        return 0
    v.set_defaults(func=run)
