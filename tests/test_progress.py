"""The plant side's progress file (maglev_msgs_py.node.progress; no ROS)."""
from pathlib import Path

import pytest

from maglev_msgs_py.node.progress import WIDTH, ProgressWriter, read_progress


def test_the_line_is_overwritten_in_place(tmp_path):
    path = tmp_path / 'progress'
    assert read_progress(path) == 0                        # no plant yet
    w = ProgressWriter(path)
    assert read_progress(path) == 0
    for k in (1000, 123_456_789, 2000):                    # a shorter number leaves no digits
        w.write(k)
        assert read_progress(path) == k
        assert path.stat().st_size == WIDTH + 1            # one fixed-width line, never longer
    w.close()
    w.write(3000)                                          # after close: nothing
    assert read_progress(path) == 2000


@pytest.mark.parametrize('reads, expected', [
    (['  12999\n', '  13000\n', '  13000\n'], 13000),     # the first read overlapped a write
    (['  13999\n', '  13000\n', '  13000\n'], 13000),     # a mix of two numbers is not taken
    (['1\n', '2\n', '3\n', '4\n', '5\n'], 0),             # nothing agreed: 0, not a guess
    (['garbage\n', 'garbage\n'], 0),
])
def test_a_reader_takes_only_two_reads_that_agree(monkeypatch, tmp_path, reads, expected):
    texts = iter(reads)
    monkeypatch.setattr(Path, 'read_text', lambda self: next(texts))
    assert read_progress(tmp_path / 'progress') == expected
