"""The CLI build's progress on stderr, fed by the engine's `progress(fraction, cells)` callback.

On a terminal: one live line, redrawn at most every `interval` seconds. Elsewhere (CI logs,
a `docker build`): one line per `step` of the fraction crossed, so a log stays a few lines long.
The fraction shown never goes back and stays below 100% until `finish`: the callback follows
the trees, and the regions are still being assembled (and the model saved) after it says 1.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["BuildProgress"]


class BuildProgress:
    def __init__(
        self,
        stream: TextIO | None = None,
        live: bool | None = None,
        step: float = 0.1,
        interval: float = 0.1,
        width: int = 30,
    ) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.live = bool(self.stream.isatty()) if live is None else live
        self.step, self.interval, self.width = step, interval, width
        self.fraction, self.cells = 0.0, 0
        self._start = time.monotonic()
        self._drawn_at = -float("inf")
        self._printed = -1  # last step index printed (not live)
        self._started = False

    def __call__(self, fraction: float, cells: int) -> None:
        """The engine's callback: record the furthest fraction reached, redraw if due."""
        self._started = True
        self.fraction = max(self.fraction, min(float(fraction), 1.0))
        self.cells = max(self.cells, int(cells))
        shown = min(self.fraction, 0.99)
        if self.live:
            now = time.monotonic()
            if now - self._drawn_at >= self.interval:
                self._drawn_at = now
                self._draw(shown, "\r", "")
        else:
            k = int(shown / self.step + 1e-9)
            if k > self._printed:
                self._printed = k
                self._draw(shown, "", "\n")

    def finish(self) -> None:
        """The build is done: show 100% (if a build was shown at all) and end the line."""
        if not self._started:
            return
        self.fraction = 1.0
        self._draw(1.0, "\r" if self.live else "", "\n")

    def _draw(self, fraction: float, head: str, tail: str) -> None:
        elapsed = time.monotonic() - self._start
        figures = f"{100 * fraction:3.0f}%  {self.cells:,} cells evaluated, {elapsed:.1f} s"
        if self.live:
            bar = "#" * round(fraction * self.width)
            line = f"build [{bar:<{self.width}}] {figures}".ljust(79)
        else:
            line = f"build {figures}"
        self.stream.write(head + line + tail)
        self.stream.flush()
