"""Reading rig bags without ROS: metadata, run context and topics as numpy columns.

The one reader of the project. It parses metadata.yaml once per open, takes the
messages from a source (:mod:`.sources`: the recorder's MCAP file read directly, any other
bag through rosbags) and decodes each rig topic with one decoder (:mod:`.topics`, the
nodes' own wire templates). Imports only rosbags and numpy (no rclpy, no ROS message
packages), so bags are analysed on any laptop. ``decode='fast'`` (the default): the direct
source where it can and the templates; ``decode='generic'``: rosbags' reader and its
deserialiser for every message, the reference the fast path is tested against.
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from maglev_msgs_py import contract as c
from maglev_tools.bag.columns import STORE, BagError, Columns  # the reader's types, defined there
from maglev_tools.bag.sources import Source, open_source
from maglev_tools.bag.topics import TopicDecoder, concat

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
    info = _metadata(path)
    try:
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
    """The ``rosbag2_bagfile_information`` of the bag folder ``path``."""
    try:
        doc = yaml.safe_load((path / 'metadata.yaml').read_text()) or {}
        info = doc.get('rosbag2_bagfile_information', {}) or {}
    except (OSError, yaml.YAMLError, AttributeError) as exc:
        raise BagError(f'{path / "metadata.yaml"}: not a rosbag2 metadata file (unreadable: '
                       f'{type(exc).__name__}: {exc})') from None
    if not isinstance(info, dict):
        raise BagError(f'{path / "metadata.yaml"}: not a rosbag2 metadata file')
    return info


@dataclass
class _Opened:
    """A bag opened once: what it holds and where its messages come from."""

    data: BagData
    keys: dict[str, str]          # topic in the bag -> contract key (rig topics only)
    msgtypes: dict[str, str]      # topic -> message type
    source: Source


def _open(path: Path, decode: str, out: BagData | None, source: str) -> _Opened:
    if decode not in ('fast', 'generic'):
        raise ValueError(f"decode {decode!r}: expected 'fast' or 'generic'")
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if not (path / 'metadata.yaml').exists():
        raise BagError(f'{path}: no metadata.yaml (the recorder did not finish); run '
                       f'`maglev bag reindex {path}` first')
    info = _metadata(path)
    data = out if out is not None else BagData(path, bag_context(path, info), {})
    keys, msgtypes = {}, {}
    try:
        for t in info.get('topics_with_message_count') or []:
            name, msgtype = t['topic_metadata']['name'], t['topic_metadata']['type']
            if out is None:
                data.counts[name] = int(t['message_count'])
            key = _topic_key(name)
            if key is None:
                if out is None:
                    data.warnings.append(f'topic {name} ({msgtype}) is not part of the rig '
                                         f'contract: ignored')
                continue
            keys[name], msgtypes[name] = key, msgtype
    except (KeyError, TypeError, ValueError) as exc:
        raise BagError(f'{path / "metadata.yaml"}: not a rosbag2 metadata file '
                       f'({type(exc).__name__}: {exc})') from None
    files = [str(f) for f in info.get('relative_file_paths') or []]
    return _Opened(data, keys, msgtypes,
                   open_source(path, files, 'rosbags' if decode == 'generic' else source))


def iter_columns(path: str | Path, progress: bool = False, out: BagData | None = None,
                 decode: str = 'fast', source: str = 'auto'
                 ) -> tuple[BagData, Iterator[dict[str, Columns]]]:
    """(BagData, iterator of {contract key: Columns}), one dict per batch (an MCAP chunk on
    the direct source: memory stays flat). Diagnostics go to the BagData as they are read,
    the warnings about skipped messages once the iterator is done. With ``out``, those go
    there instead (a second pass over the same bag: nothing counted twice). ``source``:
    ``'rosbags'`` reads even a bag in the recorder's layout through rosbags."""
    opened = _open(bag_folder(path), decode, out, source)
    return opened.data, _batches(opened, decode == 'fast', progress)


def iter_messages(path: str | Path) -> tuple[BagData, Iterator[tuple[str, str, int, bytes]]]:
    """(BagData, iterator of (contract key, topic, receive time [ns], raw CDR)) for every
    rig-topic message, batch by batch (each topic in receive order): for tools that pass
    the messages on as recorded (the viewer's replay, maglev_tools.view.replay)."""
    opened = _open(bag_folder(path), 'fast', None, 'auto')

    def messages() -> Iterator[tuple[str, str, int, bytes]]:
        for batch in opened.source.batches(set(opened.keys)):
            for topic, cm in batch.items():
                key = opened.keys[topic]
                for i in range(len(cm.log_ns)):
                    yield key, topic, int(cm.log_ns[i]), cm.raw(i)
    return opened.data, messages()


def _batches(opened: _Opened, vectorised: bool, progress: bool
             ) -> Iterator[dict[str, Columns]]:
    data = opened.data
    decoders = {topic: TopicDecoder(key, opened.msgtypes[topic], vectorised)
                for topic, key in opened.keys.items()}
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=sum(data.counts.get(t, 0) for t in decoders), unit='msg',
                   desc='reading bag', leave=False)
    try:
        for batch in opened.source.batches(set(decoders)):
            cols = {}
            for topic, cm in batch.items():
                col = decoders[topic].batch(cm, data.diagnostics)
                if col is not None:
                    cols[decoders[topic].key] = col
                if bar is not None:
                    bar.update(len(cm.log_ns))
            yield cols
        for d in decoders.values():
            data.warnings += d.warnings()
    finally:
        if bar is not None:
            bar.close()


def read_bag(path: str | Path, decode: str = 'fast', progress: bool = False,
             source: str = 'auto') -> BagData:
    """The rig topics of a bag as columns, in one streaming pass (``decode``, ``source``:
    see :func:`iter_columns`). Every rig topic in the bag gets Columns, empty if it has no
    messages; the diagnostics are in :attr:`BagData.diagnostics`."""
    opened = _open(bag_folder(path), decode, None, source)
    data, keys = opened.data, set(opened.keys.values())
    parts: dict[str, list[Columns]] = {k: [] for k in keys if k != c.DIAGNOSTICS.name}
    for cols in _batches(opened, decode == 'fast', progress):
        for k, col in cols.items():
            parts[k].append(col)
    for k, p in parts.items():
        data.columns[k] = concat(k, p)
    if c.DIAGNOSTICS.name in keys:
        data.columns[c.DIAGNOSTICS.name] = None   # read into data.diagnostics
    return data

