"""A one-line progress display for long runs: on a terminal only, quiet in pipes and CI."""

from __future__ import annotations

import os
import sys
import time
from typing import Any, TextIO


class TerminalProgress:
    """Callable progress sink for solver records (``iteration``, ``residual``, ``fitness``).

    It redraws one status line on ``stream`` at most every ``interval`` seconds, and
    only when ``stream`` is a terminal and ``CI`` is not set; otherwise it does nothing.
    Use as a context manager so that the line is ended cleanly.
    """

    def __init__(self, label: str, stream: TextIO | None = None, *, enabled: bool = True,
                 interval: float = 0.1) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.label = label
        isatty = getattr(self.stream, "isatty", lambda: False)()
        self.enabled = enabled and isatty and not os.environ.get("CI")
        self.interval = interval
        self._last = 0.0
        self._drawn = False

    def __call__(self, record: dict[str, Any]) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last < self.interval:
            return
        self._last = now
        worst = max(record.get("residual", {}).values(), default=0.0)
        line = (f"{self.label}: iteration {record.get('iteration', 0):4d}  "
                f"[{record.get('phase', '')}]  max|g| {worst:9.3e}  "
                f"fitness {record.get('fitness', float('nan')):9.4g}")
        self.stream.write("\r" + line[:118].ljust(118))
        self.stream.flush()
        self._drawn = True

    def __enter__(self) -> "TerminalProgress":
        return self

    def __exit__(self, *exc: object) -> None:
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
