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


class PipelineProgress:
    """Callable progress sink for :func:`rigidfold.pipeline.run_pipeline`: one status line
    on a terminal (``pipeline [2/5] develop …``, with the solver's iteration during
    ``design``), and a line per finished stage; quiet in pipes and CI unless ``log`` is
    set, in which case only the per-stage lines are written."""

    def __init__(self, total: int, stream: TextIO | None = None, *, enabled: bool = True,
                 interval: float = 0.1) -> None:
        self.stream = stream if stream is not None else sys.stderr
        isatty = getattr(self.stream, "isatty", lambda: False)()
        self.enabled = enabled and isatty and not os.environ.get("CI")
        self.total = total
        self.interval = interval
        self._index = 0
        self._last = 0.0
        self._t0 = time.monotonic()

    def _draw(self, text: str) -> None:
        self.stream.write("\r" + text[:118].ljust(118))
        self.stream.flush()

    def __call__(self, record: dict[str, Any]) -> None:
        if not self.enabled:
            return
        stage = record.get("stage", "")
        event = record.get("event")
        if event == "start":
            self._index += 1 if stage != "report" else 0
            self._t0 = time.monotonic()
            self._draw(f"pipeline [{self._index}/{self.total}] {stage} …")
        elif event == "done":
            self._draw(f"pipeline [{self._index}/{self.total}] {stage}: "
                       f"{record.get('status', '')} ({record.get('seconds', 0.0):.1f} s) — "
                       f"{record.get('message', '')}")
            self.stream.write("\n")
            self.stream.flush()
        else:
            now = time.monotonic()
            if now - self._last < self.interval:
                return
            self._last = now
            worst = max(record.get("residual", {}).values(), default=0.0)
            self._draw(f"pipeline [{self._index}/{self.total}] {stage}: iteration "
                       f"{record.get('iteration', 0):4d} [{record.get('phase', '')}] "
                       f"max|g| {worst:9.3e}  {now - self._t0:5.1f} s")

    def __enter__(self) -> "PipelineProgress":
        return self

    def __exit__(self, *exc: object) -> None:
        pass
