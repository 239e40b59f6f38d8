"""Keep the recent log records of ``onboard.*`` so each recording carries the lines of its impact."""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable

from onboard.recorder import LogLine

#: Lines kept (the oldest are forgotten): bounded memory whatever the log rate.
MAX_LINES = 2000


class LogCapture(logging.Handler):
    """A logging handler holding the last ``max_lines`` records, stamped with ``clock`` (s).

    :meth:`lines_since` returns those from a time on, e.g. from an impact's trigger to its report.
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic, max_lines: int = MAX_LINES,
                 level: int = logging.DEBUG) -> None:  # fmt: skip
        super().__init__(level)
        self._clock = clock
        self._lines: deque[LogLine] = deque(maxlen=max_lines)
        self._guard = threading.Lock()

    def emit(self, record: logging.LogRecord) -> None:
        try:
            text = record.getMessage()
        except (TypeError, ValueError):  # a bad format string must not break logging
            text = str(record.msg)
        line = LogLine(self._clock(), record.levelname, record.name, text)
        with self._guard:
            self._lines.append(line)

    def lines_since(self, t_s: float) -> tuple[LogLine, ...]:
        with self._guard:
            return tuple(ln for ln in self._lines if ln.time_s >= t_s)

    def attach(self, logger_name: str = "onboard") -> None:
        logging.getLogger(logger_name).addHandler(self)

    def detach(self, logger_name: str = "onboard") -> None:
        logging.getLogger(logger_name).removeHandler(self)
