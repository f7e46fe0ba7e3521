"""Reading rig bags without ROS: metadata, run context and topics as numpy columns.

Imports only rosbags and numpy (no rclpy, no ROS message packages), so bags are analysed
on any laptop. ``read_columns`` streams the bag once; ``decode='generic'`` deserialises
message by message with rosbags, ``decode='fast'`` uses the fixed-layout kernels of
fastcdr.py (tested field by field against the generic path).
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from rosbags.highlevel import AnyReader

from maglev_msgs_py import contract as c
from maglev_tools.bag.columns import STORE, BagError, Columns  # the reader's types, defined there

__all__ = ['STORE', 'BagError', 'Columns', 'BagData', 'BagInfo', 'TopicInfo', 'bag_context',
           'bag_folder', 'bag_info', 'iter_columns', 'read_bag']


@dataclass
class BagData:
    path: Path
    context: dict[str, str]
    counts: dict[str, int]
    columns: dict[str, Columns] = field(default_factory=dict)   # key: contract topic name
    diagnostics: list[dict[str, Any]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def bag_context(path: Path, info: dict | None = None) -> dict[str, str]:
    """Run context from metadata.yaml custom_data (``info``: that file's
    ``rosbag2_bagfile_information``, if read already), or run_context.yaml if the recorder
    died."""
    meta = path / 'metadata.yaml'
    if info is None and meta.exists():
        info = yaml.safe_load(meta.read_text()).get('rosbag2_bagfile_information', {})
    data = (info or {}).get('custom_data') or {}
    if data:
        return {str(k): str(v) for k, v in data.items()}
    side = path / 'run_context.yaml'
    if side.exists():
        return {str(k): str(v) for k, v in (yaml.safe_load(side.read_text()) or {}).items()}
    return {}


@dataclass
class TopicInfo:
    name: str
    msgtype: str
    count: int
    serialization: str


@dataclass
class BagInfo:
    """A bag's metadata.yaml, as `ros2 bag info` shows it (read without the messages)."""

    path: Path
    files: list[str]
    size_bytes: int
    storage: str
    ros_distro: str
    start_ns: int
    duration_ns: int
    messages: int
    topics: list[TopicInfo]
    context: dict[str, str]


def bag_info(path: str | Path) -> BagInfo:
    """The metadata of the bag at ``path`` (a bag folder, a run folder or its .mcap file)."""
    path = bag_folder(path)
    meta = path / 'metadata.yaml'
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if not meta.exists():
        raise BagError(f'{path}: no metadata.yaml (the recorder did not finish); run '
                       f'`maglev bag reindex {path}` first')
    try:
        info = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
        files = [str(f) for f in info.get('relative_file_paths') or []]
        topics = [TopicInfo(t['topic_metadata']['name'], t['topic_metadata']['type'],
                            int(t['message_count']),
                            t['topic_metadata'].get('serialization_format', ''))
                  for t in info.get('topics_with_message_count') or []]
        return BagInfo(path, files, sum((path / f).stat().st_size for f in files
                                        if (path / f).exists()),
                       str(info.get('storage_identifier', '')), str(info.get('ros_distro', '')),
                       int(info['starting_time']['nanoseconds_since_epoch']),
                       int(info['duration']['nanoseconds']), int(info['message_count']),
                       topics, bag_context(path, info))
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise BagError(f'{meta}: not a rosbag2 metadata file ({type(exc).__name__}: {exc})'
                       ) from None


def _topic_key(name: str) -> str | None:
    for t in c.ALL_TOPICS:
        if name == t.name or (not t.name.startswith('/') and name.endswith('/' + t.name)):
            return t.name
    return None


def bag_folder(path: str | Path) -> Path:
    """The bag folder meant by ``path``: the folder itself, the ``bag`` folder inside a run
    folder (what `maglev run` prints), or the folder of a bag's ``.mcap`` file."""
    path = Path(path)
    if path.is_file() and path.suffix == '.mcap' and (path.parent / 'metadata.yaml').exists():
        return path.parent
    if path.is_dir() and not (path / 'metadata.yaml').exists() and (path / 'bag').is_dir():
        return path / 'bag'
    return path


def _metadata(path: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` of the bag folder ``path`` (parsed once per
    open: the context, the layout check and the reader all take it from here)."""
    try:
        doc = yaml.safe_load((path / 'metadata.yaml').read_text()) or {}
        return doc.get('rosbag2_bagfile_information', {}) or {}
    except (OSError, yaml.YAMLError, AttributeError) as exc:
        raise BagError(f'{path / "metadata.yaml"}: unreadable ({exc})') from None


def _open(path: Path):
    """(rosbags reader, BagData with context and counts, rig connections, metadata)."""
    path = bag_folder(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if not (path / 'metadata.yaml').exists():
        raise BagError(f'{path}: no metadata.yaml (the recorder did not finish); run '
                       f'`maglev bag reindex {path}` first')
    try:
        reader = AnyReader([path], default_typestore=STORE)
        reader.open()
    except Exception as exc:  # rosbags raises its own error types
        raise BagError(f'{path}: cannot open the bag: {exc}') from None
    info = _metadata(path)
    out = BagData(path, bag_context(path, info), {})
    conns = []
    for conn in reader.connections:
        key = _topic_key(conn.topic)
        out.counts[conn.topic] = conn.msgcount
        if key is None:
            out.warnings.append(f'topic {conn.topic} ({conn.msgtype}) is not part of the '
                                f'rig contract: ignored')
            continue
        conns.append(conn)
    return reader, out, conns, info


def iter_columns(path: str | Path, progress: bool = False, out: BagData | None = None):
    """(BagData, iterator of {contract key: Columns}): one dict per MCAP chunk on the
    direct path (memory stays flat), else one dict for the whole bag. Diagnostics and
    warnings go to the BagData as they are read."""
    path = bag_folder(path)
    reader, bag, conns, info = _open(path)
    reader.close()
    if out is not None:
        bag = out
    chunks = _chunk_columns(path, info, conns, bag, progress)
    if chunks is None:
        full = read_bag(path, decode='fast', progress=progress)
        bag.diagnostics[:] = full.diagnostics
        bag.warnings[:] = full.warnings
        return bag, iter([full.columns])
    return bag, chunks


def _chunk_columns(path: Path, info: dict[str, Any], conns, out: BagData, progress: bool):
    """Per-chunk columns of the bag's MCAP file in the recorder's layout, else None."""
    opened = _direct(path, info)
    if opened is None:
        return None
    chans, chunks = opened
    from maglev_tools.bag.direct import iter_chunk_columns
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=sum(x.msgcount for x in conns), unit='msg', desc='reading bag',
                   leave=False)

    def gen():
        try:
            yield from iter_chunk_columns(chunks, chans, {x.topic: x for x in conns},
                                          {x.topic: _topic_key(x.topic) for x in conns}, out,
                                          bar)
        finally:
            if bar is not None:
                bar.close()
    return gen()


def _direct(path: Path, info: dict[str, Any]):
    """open_chunks() of the bag's single MCAP file in the recorder's layout, else None."""
    from maglev_tools.bag.mcapfast import open_chunks
    files = info.get('relative_file_paths') or []
    if len(files) != 1 or not str(files[0]).endswith('.mcap'):
        return None
    return open_chunks(path / files[0])


def read_bag(path: str | Path, decode: str = 'generic', progress: bool = False) -> BagData:
    """Read the rig topics of a bag into columns (one streaming pass)."""
    path = bag_folder(path)
    reader, out, conns, info = _open(path)
    try:
        by_topic: dict[str, list] = {_topic_key(x.topic): [] for x in conns}
        if decode == 'fast' and _read_fast(path, info, conns, out, progress):
            return out
        from maglev_tools.bag.decode import assemble, decoder_for
        decoders = {conn.id: decoder_for(conn, _topic_key(conn.topic), decode) for conn in conns}
        it: Iterable = reader.messages(connections=conns)
        if progress:
            from tqdm import tqdm
            it = tqdm(it, total=sum(x.msgcount for x in conns), unit='msg', desc='reading bag',
                      leave=False)
        from maglev_tools.bag.decode import _JOINT, FastRows
        if decode == 'fast':   # decoded in batches while streaming
            for key in by_topic:
                if key in _JOINT:
                    by_topic[key] = FastRows(key)
        keys = {conn.id: _topic_key(conn.topic) for conn in conns}
        for conn, t_ns, raw in it:
            by_topic[keys[conn.id]].append(decoders[conn.id](raw, t_ns))
        for key, rows in by_topic.items():
            out.columns[key] = assemble(key, rows, out)
    finally:
        reader.close()
    return out


def _read_fast(path: Path, info: dict[str, Any], conns, out: BagData, progress: bool) -> bool:
    """The direct chunk reader (:mod:`.direct`); False if the bag is not in the recorder's
    layout (the caller then streams it through rosbags)."""
    from maglev_tools.bag.direct import read_direct
    chunks = _chunk_columns(path, info, conns, out, progress)
    if chunks is None:
        return False
    read_direct(chunks, [_topic_key(x.topic) for x in conns], out)
    return True
