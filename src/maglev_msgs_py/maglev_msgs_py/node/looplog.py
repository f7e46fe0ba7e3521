"""Logging from the loop's own path without rclpy's caller lookup (rcutils directly)."""
from __future__ import annotations

import sys

from rclpy.node import Node


class LoopLog:
    """The node's logger for the loop's own path (a tick, a frame): the same rcutils output,
    without rclpy's caller lookup. rclpy finds a log call's caller with
    ``inspect.getframeinfo``, which reads source lines (``os.stat``, ``realpath``): several
    ms per call on a busy machine, and the stall detector caught the plant's spin thread
    there (``exists``, ``checkcache``, ``_joinrealpath``) in 10 of 28 stalls. Here the caller
    comes from ``sys._getframe``. No throttling: call it where a message is rare or paced
    (progress once per second, one line per overrun)."""

    def __init__(self, node: Node) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation
        from rclpy.logging import LoggingSeverity
        self._log_c = rclpy_implementation.rclpy_logging_rcutils_log
        self.logger = node.get_logger()
        self.name = self.logger.name
        self._sev = LoggingSeverity

    def _log(self, severity, message: str) -> None:
        if self.logger.is_enabled_for(severity):
            f = sys._getframe(2)
            self._log_c(severity, self.name, message, f.f_code.co_name, f.f_code.co_filename,
                        f.f_lineno)

    def info(self, message: str) -> None:
        self._log(self._sev.INFO, message)

    def warn(self, message: str) -> None:
        self._log(self._sev.WARN, message)

    def error(self, message: str) -> None:
        self._log(self._sev.ERROR, message)
