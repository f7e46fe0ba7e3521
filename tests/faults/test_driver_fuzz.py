"""The running hardware driver against a fuzzed datagram stream: random bytes and
lengths, valid frames with a bad CRC or another version, replays, a second sender. It must
never crash and must count every rejection by kind."""
from __future__ import annotations

import ast
import random
import re
import socket
import struct
from collections import Counter

import pytest
from rigprocs import fresh_env, start_driver, stop, udp_socket_state, wait_for

from maglev_plant.protocol import (
    MeasurementFrame,
    ProtocolError,
    decode_measurement,
    encode_measurement,
)


def _frame(seq: int) -> bytes:
    return encode_measurement(MeasurementFrame(seq, seq * 10**6, (seq % 7,) * 6))


def _fuzz(rng: random.Random, n: int):
    """(datagram, expected rejection kind or None) in a reproducible order."""
    out = []
    for seq in range(1, n + 1):
        good = _frame(seq)
        out.append((good, None))
        r = rng.random()
        if r < 0.2:                                        # random bytes, random length
            junk = rng.randbytes(rng.choice([0, 1, 5, len(good) - 1, len(good), len(good) + 1,
                                             rng.randrange(2000)]))
            out.append((junk, 'junk'))
        elif r < 0.4:                                      # one bit flipped: bad CRC
            i = rng.randrange(4, len(good) - 4)
            out.append((good[:i] + bytes([good[i] ^ (1 << rng.randrange(8))]) + good[i + 1:],
                        'junk'))
        elif r < 0.5:                                      # another version, CRC fixed up
            body = good[:2] + bytes([good[2] + 1]) + good[3:-4]
            out.append((body + struct.pack('<I', __import__('zlib').crc32(body)), 'version'))
        elif r < 0.7:                                      # a replay of an older frame
            out.append((_frame(rng.randrange(1, seq + 1)), 'replay'))
        if seq == 300:                                     # one forged, extreme number
            out.append((_frame(2 ** 32 - 5), 'forged'))
    return out


def _drained(port: int) -> bool:
    st = udp_socket_state(port)
    return st is None or st[0] == 0


@pytest.fixture
def drivers():
    """Starts drivers with :func:`start_driver`; kills any left running at the end (a
    failed assertion must not leave a driver behind for the rest of the suite)."""
    procs = []

    def make(*args, **kwargs):
        got = start_driver(*args, **kwargs)
        procs.append(got[0])
        boards.append(got[1])
        return got
    boards = []
    yield make
    for b in boards:
        b.close()
    for p in procs:
        if p.poll() is None:
            p.kill()
            p.wait()


def test_driver_survives_a_fuzzed_stream_and_counts_every_rejection(tmp_path, drivers):
    log = tmp_path / 'driver.log'
    proc, board, local_port = drivers(log)
    rng = random.Random(8)
    stream = _fuzz(rng, 600)
    expect, replays = Counter(), 0
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    other.bind(('127.0.0.1', 0))
    dest = ('127.0.0.1', local_port)
    for i, (data, kind) in enumerate(stream):
        if kind in ('junk', 'version'):
            try:
                decode_measurement(data)
            except ProtocolError as exc:
                expect[exc.kind] += 1
            else:
                raise AssertionError('a fuzzed datagram decoded as a valid frame')
        replays += kind in ('replay', 'forged')
        board.sendto(data, dest)
        if i % 7 == 0:
            other.sendto(_frame(10**6 + i), dest)       # a second sender, valid frames
            expect['foreign_sender'] += 1
        if i % 20 == 19:          # let the driver empty its receive buffer: a full one drops
            wait_for(lambda: _drained(local_port), 10, interval=0.001, what='driver reads')
    for seq in (1998, 1999, 2000):   # marker: 3 in a row move the sequence; the driver logs it
        board.sendto(_frame(seq), dest)
    wait_for(lambda: 'progress 2000' in log.read_text(), 30, what='the marker frame')
    line = [x for x in log.read_text().splitlines() if 'progress 2000' in x][0]
    m = re.search(r'lost (\d+), duplicate (\d+), out_of_order (\d+), jumps (\d+), resyncs '
                  r'(\d+), rejected (\{.*?\})', line)
    lost, dup, ooo, jumps, resyncs = (int(m[i]) for i in range(1, 6))
    rejected = ast.literal_eval(m[6])
    state = udp_socket_state(local_port)
    assert state is None or state[1] == 0              # the kernel dropped nothing
    assert rejected == dict(expect)                    # every rejection, by kind
    # replays and the forged frame refused by the sequence check; after the forged one
    # (2**32 - 5) every real frame was taken again
    assert dup + ooo + jumps == replays and jumps >= 1
    assert resyncs == 1                                # the marker
    assert lost == 2000 - 600 - 1                      # the jump to the marker
    assert proc.poll() is None                         # alive
    assert stop(proc) == 0
    board.close()
    other.close()


@pytest.mark.parametrize('pinned', [False, True])
def test_driver_rejects_bad_commands_and_sends_the_board_nothing_for_them(tmp_path, pinned,
                                                                          drivers):
    """NaN/Inf/wrong-length commands on /maglev/command from a node that is not the
    controller: refused as foreign (pinning on, the default) or by the field checks (off);
    either way counted, and no frame to the board."""
    import subprocess
    import sys
    from pathlib import Path

    from faults.rogue import N_PER_TOPIC
    log, env = tmp_path / 'driver.log', fresh_env()
    proc, board, local_port = drivers(log, env, f'pin_publishers:={str(pinned).lower()}',
                                      first_seq=999)
    board.settimeout(0.5)
    rogue = subprocess.run([sys.executable, str(Path(__file__).parent / 'rogue.py'), 'command',
                            '1'], env=env, capture_output=True, text=True, timeout=60)
    assert rogue.returncode == 0, rogue.stdout + rogue.stderr
    board.sendto(_frame(1000), ('127.0.0.1', local_port))
    wait_for(lambda: 'progress 1000' in log.read_text(), 30, what='the marker frame')
    line = [x for x in log.read_text().splitlines() if 'progress 1000' in x][0]
    assert f'rejected messages {0 if pinned else N_PER_TOPIC}' in line, line
    if pinned:         # the name once discovery knows it (else: "not yet named")
        assert 'rejected messages from publishers that do not own the topic' in log.read_text()
    try:
        data = board.recv(4096)
    except TimeoutError:
        data = None
    assert data is None                        # nothing was sent for the bad commands
    assert proc.poll() is None and stop(proc) == 0
    board.close()
