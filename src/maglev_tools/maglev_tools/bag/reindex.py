"""`maglev bag reindex BAG`: make a bag whose recorder died readable again (no ROS).

A recorder killed mid-run leaves an MCAP file without its summary and footer, and no
metadata.yaml. Every chunk the recorder flushed (one per ``flush_interval``) is complete
on disk; the tail after the last flush is lost. Reindexing streams the records up to the
first incomplete one into a new, finalized MCAP file (same topics, types, offered QoS and
receive times), writes metadata.yaml with the run context from ``run_context.yaml``, and
keeps the damaged original under ``BAG/damaged/``.
"""
from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from rosbags.rosbag2 import StoragePlugin, Writer

from maglev_tools.bag.columns import STORE, BagError
from maglev_tools.bag.mcapfile import Channel, Message, Schema, TornRecord, records
from maglev_tools.bag.write import CONTEXT_FILE, write_message


@dataclass
class ReindexReport:
    bag: Path
    source: Path
    messages: dict[str, int] = field(default_factory=dict)
    first_ns: int | None = None
    last_ns: int | None = None
    damaged_tail: str = ''
    bytes_read: int = 0
    bytes_total: int = 0

    def summary(self) -> str:
        n = sum(self.messages.values())
        span = ((self.last_ns - self.first_ns) * 1e-9 if self.first_ns is not None else 0.0)
        return (f'{self.bag}: recovered {n} messages over {span:.3f} s of receive time from '
                f'{self.source.name} ({self.bytes_read} of {self.bytes_total} bytes readable'
                + (f'; stopped at: {self.damaged_tail}' if self.damaged_tail else '') + ')')


def needs_reindex(bag: Path) -> bool:
    """True if the bag folder has an MCAP file but no usable metadata.yaml."""
    return not (bag / 'metadata.yaml').exists() and any(bag.glob('*.mcap'))


def _qos(channel: Channel) -> list:
    from rosbags.rosbag2.storage_mcap import get_qos
    try:
        return list(get_qos(channel.metadata.get('offered_qos_profiles', '').encode()))
    except Exception:   # an unreadable profile: the bag stays usable without it
        return []


def reindex(bag: str | Path, force: bool = False, progress: bool = False) -> ReindexReport:
    """Rebuild ``bag`` from the readable part of its MCAP file; see the module docstring."""
    bag = Path(bag)
    if not bag.is_dir():
        raise BagError(f'{bag}: no such bag folder')
    if (bag / 'metadata.yaml').exists() and not force:
        raise BagError(f'{bag}: has a metadata.yaml already (the bag was finalized); '
                       f'pass --force to rebuild it anyway')
    files = sorted(bag.glob('*.mcap'))
    if len(files) != 1:
        raise BagError(f'{bag}: expected one .mcap file, found {len(files)}')
    src = files[0]
    ctx_file = bag / CONTEXT_FILE
    context = yaml.safe_load(ctx_file.read_text()) if ctx_file.exists() else {}
    tmp = bag.with_name(bag.name + '.reindex')
    if tmp.exists():
        shutil.rmtree(tmp)
    rep = ReindexReport(bag, src, bytes_total=src.stat().st_size)
    schemas: dict[int, str] = {}
    conns: dict[int, object] = {}
    topics: dict[int, str] = {}
    writer = Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP)
    for k, v in (context or {}).items():
        writer.set_custom_data(str(k), str(v))
    writer.open()
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=rep.bytes_total, unit='B', unit_scale=True, desc='reindex', leave=False)
    try:
        with open(src, 'rb') as fh:
            try:
                for rec in records(fh):
                    if isinstance(rec, Schema):
                        schemas[rec.id] = rec.name
                    elif isinstance(rec, Channel) and rec.id not in conns:
                        conns[rec.id] = writer.add_connection(
                            rec.topic, schemas.get(rec.schema_id, ''), typestore=STORE,
                            offered_qos_profiles=_qos(rec))
                        topics[rec.id] = rec.topic
                    elif isinstance(rec, Message) and rec.channel_id in conns:
                        write_message(writer, conns[rec.channel_id], rec.log_time, rec.data,
                                      rec.publish_time)
                        t = topics[rec.channel_id]
                        rep.messages[t] = rep.messages.get(t, 0) + 1
                        rep.first_ns = rec.log_time if rep.first_ns is None else rep.first_ns
                        rep.last_ns = rec.log_time
                        if bar is not None and rep.messages[t] % 5000 == 0:
                            bar.n = fh.tell()
                            bar.refresh()
            except (TornRecord, UnicodeDecodeError) as exc:
                rep.damaged_tail = f'{type(exc).__name__} {exc}'.strip()
            rep.bytes_read = fh.tell()
        writer.set_custom_data('reindexed', json.dumps(
            {'from': src.name, 'messages': rep.messages, 'damaged_tail': rep.damaged_tail}))
        writer.close()
    except BaseException:
        if bar is not None:
            bar.close()
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if bar is not None:
        bar.close()
    if ctx_file.exists():
        shutil.copyfile(ctx_file, tmp / CONTEXT_FILE)
    damaged = tmp / 'damaged'
    damaged.mkdir()
    for f in bag.iterdir():              # the original files, kept as they were
        shutil.move(str(f), damaged / f.name)
    bag.rmdir()
    tmp.rename(bag)
    return rep

