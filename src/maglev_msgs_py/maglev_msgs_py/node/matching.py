"""Both sides of every link of a run matched, confirmed by the nodes themselves (no ROS here).

DDS matches a writer and a reader in each of their two processes separately. The plant's
reader may have matched the controller's writer while that writer has not matched the
reader yet: a sample written meanwhile never reaches it (volatile QoS), and a reader that
matches a writer late is told the samples before are gone. Measured with every process
joining at once and no wait: 3 of 12 records missed the first 1-57 samples of some topics,
and 4 of 12 runs lost a first command (the plant re-sent sample 0 after 2 s). Only each
process knows its own side, so in a bring-up (`maglev run`, the launch file) every node
of the run reports its endpoints on the rig's topics and /clock, each with how many peers
it has matched (:class:`Endpoint`; one JSON file per node in the folder :data:`ENV_DIR`
names). The plant side sends its first sample once every node named in :data:`ENV_NODES`
has reported and :func:`unmatched` finds nothing: each writer has matched every reader the
reports hold on its topic, and each reader every writer. It then creates :data:`STARTED`,
and the reports stop.
"""
from __future__ import annotations

import json
import os
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

ENV_DIR = 'MAGLEV_MATCH_DIR'      # the folder of the reports (a run folder's matched/)
ENV_NODES = 'MAGLEV_MATCH_NODES'  # the nodes whose reports the plant side waits for, a,b,c
STARTED = 'started'               # the plant side sent its first sample: reports stop


@dataclass(frozen=True)
class Endpoint:
    """One writer or reader of a node: its topic (absolute name), its kind ('writer' or
    'reader') and how many peers it has matched."""

    topic: str
    kind: str
    matched: int


def write_report(folder: str | Path, node: str, endpoints: Sequence[Endpoint]) -> None:
    """Replace ``node``'s report in ``folder`` (atomically: a reader never sees half)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f'.{node}.json.tmp'
    tmp.write_text(json.dumps([asdict(e) for e in endpoints]))
    os.replace(tmp, folder / f'{node}.json')


def read_reports(folder: str | Path, nodes: Sequence[str]) -> dict[str, list[Endpoint]]:
    """The reports of those of ``nodes`` that have written one."""
    out = {}
    for node in nodes:
        try:
            out[node] = [Endpoint(**e) for e in json.loads(
                (Path(folder) / f'{node}.json').read_text())]
        except FileNotFoundError:
            continue
    return out


def unmatched(reports: Mapping[str, Sequence[Endpoint]]) -> list[str]:
    """The endpoints that have matched fewer peers than the reports hold on their topic
    (a writer: the readers; a reader: the writers), each as 'node: kind of topic: n of m'."""
    count = Counter((e.topic, e.kind) for eps in reports.values() for e in eps)
    out = []
    for node, eps in reports.items():
        for e in eps:
            want = count[(e.topic, 'reader' if e.kind == 'writer' else 'writer')]
            if e.matched < want:
                out.append(f'{node}: {e.kind} of {e.topic}: matched {e.matched} of {want}')
    return out


@dataclass(frozen=True)
class RunPeers:
    """The bring-up's reports, as the plant side sees them (:meth:`from_env`)."""

    folder: Path
    nodes: tuple[str, ...]

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> RunPeers | None:
        """The reports named in ``environ`` (default: ours); None without a bring-up."""
        env = os.environ if environ is None else environ
        folder, nodes = env.get(ENV_DIR), env.get(ENV_NODES)
        if not folder or not nodes:
            return None
        return cls(Path(folder), tuple(n for n in nodes.split(',') if n))

    def pending(self) -> list[str]:
        """What the first sample still waits for: the nodes without a report, then the
        endpoints not matched yet (empty: every link is matched on both sides)."""
        reports = read_reports(self.folder, self.nodes)
        return [f'{n}: no report yet' for n in self.nodes if n not in reports] + \
            unmatched(reports)

    def start(self) -> None:
        """The first sample goes out: the nodes stop reporting."""
        (self.folder / STARTED).touch()


def started(folder: str | Path) -> bool:
    """True once the plant side of the run in ``folder`` has sent its first sample."""
    return (Path(folder) / STARTED).exists()
