"""Where a bag's messages come from: two sources behind one protocol (no ROS here).

Both give batches of raw messages per topic (:class:`~.mcapfile.ChannelMessages`), which
:class:`~.topics.TopicDecoder` turns into columns, whichever source they came from:

- :class:`DirectSource`: the recorder's own layout (one MCAP file, uncompressed indexed
  chunks), read chunk by chunk by :mod:`.mcapfile`; one batch per chunk (~1 MiB), so
  memory stays flat however long the run; it knows the send times.
- :class:`RosbagsSource`: any other rosbag2 bag (sqlite3, compressed or split MCAP, ...)
  through rosbags' reader, in batches of :data:`BATCH` messages.

:func:`open_source` picks the direct one where it can.
"""
from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Protocol

from maglev_tools.bag.columns import STORE, BagError
from maglev_tools.bag.mcapfile import ChannelMessages, open_chunks

BATCH = 20000   # messages per batch from rosbags (bounds the raw bytes held)


class Source(Protocol):
    """A bag's messages as batches: ``{topic: ChannelMessages}`` in receive order."""

    name: str        # 'direct' or 'rosbags' (what read it, for reports and tests)

    def batches(self, topics: set[str]) -> Iterator[dict[str, ChannelMessages]]:
        """The messages of ``topics`` (full topic names), batch by batch."""
        ...


class DirectSource:
    """The recorder's MCAP file, chunk by chunk (:func:`.mcapfile.open_chunks`)."""

    name = 'direct'

    def __init__(self, file: Path) -> None:
        opened = open_chunks(file)
        if opened is None:
            raise ValueError(f'{file}: not in the recorder\'s layout')
        self.file = file
        self.channels, self._chunks = opened

    def batches(self, topics: set[str]) -> Iterator[dict[str, ChannelMessages]]:
        chunks, self._chunks = self._chunks, None
        if chunks is None:                # a second pass: open the file again
            chunks = open_chunks(self.file)[1]
        for chunk in chunks:
            yield {self.channels[cid]: cm for cid, cm in chunk.items()
                   if self.channels.get(cid) in topics}


class RosbagsSource:
    """Any rosbag2 bag through rosbags' reader, :data:`BATCH` messages at a time."""

    name = 'rosbags'

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def batches(self, topics: set[str]) -> Iterator[dict[str, ChannelMessages]]:
        from rosbags.highlevel import AnyReader
        try:
            reader = AnyReader([self.folder], default_typestore=STORE)
            reader.open()
        except Exception as exc:  # rosbags raises its own error types
            raise BagError(f'{self.folder}: cannot open the bag: {exc}') from None
        try:
            conns = [x for x in reader.connections if x.topic in topics]
            pending: dict[str, tuple[list[int], list[bytes]]] = {}
            n = 0
            for conn, t_ns, raw in reader.messages(connections=conns):
                times, raws = pending.setdefault(conn.topic, ([], []))
                times.append(t_ns)
                raws.append(bytes(raw))
                n += 1
                if n >= BATCH:
                    yield _batch(pending)
                    pending, n = {}, 0
            if pending:
                yield _batch(pending)
        finally:
            reader.close()


def _batch(pending: dict[str, tuple[list[int], list[bytes]]]) -> dict[str, ChannelMessages]:
    return {topic: ChannelMessages.of(times, raws) for topic, (times, raws) in pending.items()}


def open_source(folder: Path, files: list[str], prefer: str = 'auto') -> Source:
    """The source of the bag in ``folder`` (``files``: its metadata's file list):
    ``prefer='auto'`` the direct one if the bag is in the recorder's layout, else rosbags;
    ``'rosbags'`` always rosbags (the reference the direct one is tested against)."""
    if prefer not in ('auto', 'rosbags'):
        raise ValueError(f"source {prefer!r}: expected 'auto' or 'rosbags'")
    if prefer == 'auto' and len(files) == 1 and str(files[0]).endswith('.mcap'):
        try:
            return DirectSource(folder / files[0])
        except (ValueError, OSError):
            pass
    return RosbagsSource(folder)
