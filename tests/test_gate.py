"""The start gate (maglev_msgs_py.node.gate): a process started early waits before it joins
the domain until its bring-up opens the gate; by hand (no gate named) it does not wait."""
from __future__ import annotations

import threading

import pytest

from maglev_msgs_py.node import gate


def test_without_a_gate_a_node_does_not_wait():
    assert gate.wait(lambda: False, environ={}) is True
    assert gate.wait(lambda: True, environ={}) is False        # asked to stop already


def test_the_gate_opens_when_its_file_appears(tmp_path):
    path = tmp_path / 'start.gate'
    opener = threading.Timer(0.2, path.touch)
    opener.start()
    try:
        assert gate.wait(lambda: False, environ={gate.ENV: str(path)}, timeout=30) is True
    finally:
        opener.cancel()
    assert path.exists()


def test_a_stop_at_the_gate_ends_the_wait(tmp_path):
    asked = threading.Event()
    threading.Timer(0.2, asked.set).start()
    assert gate.wait(asked.is_set, environ={gate.ENV: str(tmp_path / 'never')},
                     timeout=30) is False


def test_a_gate_that_never_opens_is_named(tmp_path):
    with pytest.raises(gate.GateTimeout, match=r'never.*did not open within 0.1 s'):
        gate.wait(lambda: False, environ={gate.ENV: str(tmp_path / 'never')}, timeout=0.1)
