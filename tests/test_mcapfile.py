"""The project's MCAP reader (maglev_tools.bag.mcapfile) against Foxglove's (mcap): the
same schemas, channels and messages, a torn tail stops it cleanly, a compressed chunk is
named."""
from __future__ import annotations

import io
import struct

import numpy as np
import pytest
from mcap.reader import make_reader

from maglev_msgs_py import contract as c
from maglev_msgs_py import convert as cv
from maglev_msgs_py.types import Command, Load
from maglev_tools.bag.mcapfile import Channel, Message, Schema, TornRecord, open_chunks, records
from maglev_tools.bag.write import BagWriter

TOPICS = [('/maglev/command', 'sensor_msgs/msg/JointState', c.CONTROL_QOS),
          ('/maglev/load', 'geometry_msgs/msg/WrenchStamped', c.CONTROL_QOS)]


@pytest.fixture(scope='module')
def bag_file(tmp_path_factory):
    bag = tmp_path_factory.mktemp('mcap') / 'bag'
    with BagWriter(bag, TOPICS, {'rig_name': 'test'}, flush_interval=1e9) as w:
        for k in range(15_000):                       # ~1.7 MiB: two chunks and more
            stamp = 10**9 + k * 10**6
            w.write('/maglev/command', stamp + 500,
                    cv.command_to_wire(Command(stamp, np.array([k * 0.5, -1.0]))), stamp + 100)
            if k % 10 == 0:
                w.write('/maglev/load', stamp + 700, cv.load_to_wire(Load(stamp, 1.0, 2.0)))
    return next(bag.glob('*.mcap'))


def _ours(data: bytes):
    return list(records(io.BytesIO(data)))


def test_records_are_what_foxglove_reads(bag_file):
    data = bag_file.read_bytes()
    ours = _ours(data)
    with open(bag_file, 'rb') as fh:
        summary = make_reader(fh).get_summary()
    with open(bag_file, 'rb') as fh:
        theirs = [m for _, _, m in make_reader(fh).iter_messages()]
    msgs = [r for r in ours if isinstance(r, Message)]
    assert [(m.channel_id, m.sequence, m.log_time, m.publish_time, m.data) for m in msgs] == \
        [(m.channel_id, m.sequence, m.log_time, m.publish_time, m.data) for m in theirs]
    chans = {r.id: r for r in ours if isinstance(r, Channel)}
    assert {i: (ch.topic, ch.schema_id, ch.message_encoding, ch.metadata)
            for i, ch in chans.items()} == \
        {i: (ch.topic, ch.schema_id, ch.message_encoding, dict(ch.metadata))
         for i, ch in summary.channels.items()}
    schemas = {r.id: (r.name, r.encoding, r.data) for r in ours if isinstance(r, Schema)}
    assert schemas == {i: (s.name, s.encoding, s.data) for i, s in summary.schemas.items()}
    assert sum(1 for _ in open_chunks(bag_file)[1]) >= 2


@pytest.mark.parametrize('cut', [0.3, 0.61, 0.97])
def test_a_torn_file_gives_every_complete_chunk_then_a_torn_record(bag_file, cut):
    """Cut inside the 1 MiB chunk 2 (none of its messages), inside chunk 3 (chunk 2's),
    after every chunk (all of them): the complete chunks, as Foxglove's index lists them."""
    data = bag_file.read_bytes()
    whole = [r for r in _ours(data) if isinstance(r, Message)]
    size = int(len(data) * cut)
    with open(bag_file, 'rb') as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    ends = [ci.message_end_time for ci in chunks
            if ci.chunk_start_offset + ci.chunk_length <= size]
    expect = sum(1 for m in whole if ends and m.log_time <= max(ends))
    fh = io.BytesIO(data[:size])
    got = []
    with pytest.raises(TornRecord):
        for r in records(fh):
            if isinstance(r, Message):
                got.append(r)
    assert got == whole[:expect]
    assert (cut < 0.5) == (expect == 0) and (cut > 0.9) == (expect == len(whole))


def test_a_compressed_chunk_is_named(bag_file):
    data = bytearray(bag_file.read_bytes())
    off = 8
    while data[off] != 0x06:                          # the first chunk record
        off += 9 + struct.unpack_from('<Q', data, off + 1)[0]
    body = off + 9
    assert struct.unpack_from('<I', data, body + 28)[0] == 0     # uncompressed, as written
    patched = data[:body + 28] + struct.pack('<I', 4) + b'zstd' + data[body + 32:]
    with pytest.raises(TornRecord, match="compressed with 'zstd'"):
        _ours(bytes(patched))


def test_not_an_mcap_file():
    with pytest.raises(TornRecord, match='not an MCAP file'):
        _ours(b'hello world, not a bag')
