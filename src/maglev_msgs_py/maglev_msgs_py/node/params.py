"""Node parameters (rclpy): typed declarations with ranges, read-only with a reason or live
with a handler, and the ``--help`` text built from the descriptors."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

FIXED = 'set at start: the node is built from it'   # why most parameters are read-only


def declare(node: Node, name: str, default: Any, description: str, *,
            lo: float | None = None, hi: float | None = None, choices: tuple[str, ...] = (),
            read_only: bool = True, why: str = FIXED) -> Any:
    """Declare a typed parameter with a range/choice constraint and return its value.

    Out-of-range values are refused by rclpy at start (``--ros-args -p``/params file) and on
    ``set_parameters``; ``choices`` are checked here (start-up). A read-only parameter's
    descriptor says why (``why``); a live one (``read_only=False``) needs a
    :func:`tunable` handler.
    """
    if read_only:
        description = f'{description} [read-only while running: {why}]'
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
    given = node._parameter_overrides.get(name)   # rclpy keeps the file/-p values here
    if (isinstance(default, float) and given is not None
            and given.type_ == Parameter.Type.INTEGER):   # `x:=0` for a float: mean 0.0
        node._parameter_overrides[name] = Parameter(name, Parameter.Type.DOUBLE,
                                                    float(given.value))
    value = node.declare_parameter(name, default, desc).value
    if choices and value not in choices:
        raise ValueError(f'parameter {name} = {value!r}; allowed: {", ".join(choices)}')
    return value


@dataclass(frozen=True)
class Tunable:
    """A parameter that may change while the node runs: ``check(value)`` returns a reason
    to refuse (None: fine), ``apply(value)`` makes the change (in the spin thread)."""

    check: Callable[[Any], str | None]
    apply: Callable[[Any], None]


def tunable(node: Node, handlers: dict[str, Tunable]) -> None:
    """Accept ``set_parameters`` of the live parameters in ``handlers``: every value of a
    request is checked first, and applied only if all are fine (else the reason is
    returned, e.g. to `ros2 param set`). Each change is logged and, as every parameter
    change, published on /parameter_events (which the recorder keeps in the bag)."""
    def cb(params) -> SetParametersResult:
        for p in params:
            if p.name in handlers:
                reason = handlers[p.name].check(p.value)
                if reason:
                    return SetParametersResult(successful=False, reason=f'{p.name}: {reason}')
        for p in params:
            if p.name in handlers:
                handlers[p.name].apply(p.value)
                node.get_logger().info(f'parameter {p.name} = {p.value!r} (live)')
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(cb)


def wants_help(argv: list[str]) -> bool:
    """``-h`` or ``--help`` among the arguments before ``--ros-args``."""
    user = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    return any(a in ('-h', '--help') for a in user)


def parameter_help(node: Node) -> str:
    """Every parameter of ``node``: type, default (or the value given), range or choices,
    whether it can change while running, and its description."""
    names = sorted(node.list_parameters([], 0).names)
    lines = [f'{node.get_name()}: parameters (set with --ros-args -p NAME:=VALUE or '
             f'--params-file FILE)']
    for name, value, desc in zip(names, node.get_parameters(names),
                                 node.describe_parameters(names)):
        if name == 'use_sim_time':
            continue
        rng = ''
        if desc.integer_range:
            rng = f', {desc.integer_range[0].from_value}..{desc.integer_range[0].to_value}'
        elif desc.floating_point_range:
            r = desc.floating_point_range[0]
            rng = f', {r.from_value:g}..{r.to_value:g}'
        if desc.additional_constraints:
            rng += f', {desc.additional_constraints}'
        kind = value.type_.name.lower()
        lines.append(f'  {name} ({kind}) = {value.value!r}{rng}'
                     f'{", live: can change while running" if not desc.read_only else ""}')
        if desc.description:
            lines.append(f'      {desc.description}')
    return '\n'.join(lines)
