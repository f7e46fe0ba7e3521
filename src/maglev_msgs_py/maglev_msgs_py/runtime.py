"""Node-edge helpers shared by every rig node: the Jazzy ``main()`` pattern, typed
parameter declaration with ranges, and a diagnostics publisher."""
from __future__ import annotations

import os
import sys
import time
from typing import Any, Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from . import contract
from .qos import profile

OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)


def localhost_default() -> None:
    """Discovery stays on this machine unless the user chose otherwise (README)."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def declare(node: Node, name: str, default: Any, description: str, *,
            lo: float | None = None, hi: float | None = None, choices: tuple[str, ...] = (),
            read_only: bool = True) -> Any:
    """Declare a typed parameter with a range/choice constraint and return its value.

    Out-of-range values are refused by rclpy at start (``--ros-args -p``/params file) and on
    ``set_parameters``; choices are checked by :func:`validate_choices`.
    """
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if choices:
        desc.additional_constraints = f'one of: {", ".join(choices)}'
    if lo is not None or hi is not None:
        if isinstance(default, bool):
            pass
        elif isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                            to_value=float(hi), step=0.0)]
    value = node.declare_parameter(name, default, desc).value
    if choices and value not in choices:
        raise ValueError(f'parameter {name} = {value!r}; allowed: {", ".join(choices)}')
    return value


def reject_changes_of(node: Node, check: Callable[[str, Any], str | None]) -> None:
    """Validate ``set_parameters`` at run time: ``check(name, value)`` returns a reason to
    refuse or None to accept."""
    def cb(params):
        for p in params:
            reason = check(p.name, p.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(cb)


class Diagnostics:
    """Publishes one DiagnosticStatus for this node on /diagnostics."""

    def __init__(self, node: Node, hardware_id: str = 'maglev_rig') -> None:
        self.node = node
        self.name = node.get_fully_qualified_name().lstrip('/')
        self.hardware_id = hardware_id
        self.pub = node.create_publisher(DiagnosticArray, contract.DIAGNOSTICS.name,
                                         profile(contract.DIAGNOSTICS))
        self._t_last = time.monotonic()
        self._n_last = 0

    def rate(self, count: int) -> float:
        """Wall-clock rate [Hz] of ``count`` since the previous call."""
        now = time.monotonic()
        r = (count - self._n_last) / max(now - self._t_last, 1e-9)
        self._t_last, self._n_last = now, count
        return r

    def publish(self, level: bytes, message: str, **values: Any) -> None:
        st = DiagnosticStatus(level=level, name=self.name, message=message,
                              hardware_id=self.hardware_id,
                              values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        arr = DiagnosticArray()
        arr.header.stamp = self.node.get_clock().now().to_msg()
        arr.status = [st]
        self.pub.publish(arr)


def run(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """The Jazzy node ``main()``: init, spin in ``try``, clean shutdown on Ctrl-C/SIGTERM.

    A start-up error (bad parameter, bad file) is logged and gives exit code 2.
    """
    localhost_default()
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except StopNode as stop:
        code = stop.code
    except (ValueError, OSError, rclpy.exceptions.ParameterException) as exc:
        print(f'[FATAL] {exc}', file=sys.stderr, flush=True)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


class StopNode(Exception):
    """Raised from a callback to end the node with an exit code (e.g. a finished run)."""

    def __init__(self, code: int = 0) -> None:
        super().__init__(code)
        self.code = code
