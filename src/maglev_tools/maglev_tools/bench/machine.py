"""Where and how a bench run was made, for its results file (no ROS): the machine and the
command that reproduces it."""
from __future__ import annotations

import datetime as dt
import os
import platform
import shlex


def machine() -> dict:
    """Cores, CPU model, Python version and the date of this run."""
    cpu = ''
    try:
        cpu = next(line.split(':', 1)[1].strip() for line in open('/proc/cpuinfo')
                   if line.startswith('model name'))
    except (OSError, StopIteration):
        pass
    return {'cores': os.cpu_count(), 'cpu': cpu, 'python': platform.python_version(),
            'date': dt.date.today().isoformat()}


def bench_command(argv: list[str]) -> str:
    """The command that reproduces a bench run with ``argv`` (for the results file)."""
    return 'make bench' + (f' ARGS={shlex.quote(shlex.join(argv))}' if argv else '')
