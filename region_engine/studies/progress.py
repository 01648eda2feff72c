"""A one-line text progress bar (designs done, rate, time left) for a terminal's stderr."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    def __init__(self, total: int, done: int = 0, stream: TextIO | None = None, width: int = 30) -> None:
        self.total, self.done, self.errors, self.width = total, done, 0, width
        self.stream = stream or sys.stderr
        self._start, self._first = time.monotonic(), done
        self._draw()

    def step(self, error: bool = False) -> None:
        self.done += 1
        self.errors += error
        self._draw()

    def _draw(self) -> None:
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * round(frac * self.width)
        elapsed = time.monotonic() - self._start
        rate = (self.done - self._first) / elapsed if elapsed > 0 else 0.0
        left = f", {(self.total - self.done) / rate:.0f} s left" if rate > 0 and self.done < self.total else ""
        err = f", {self.errors} error rows" if self.errors else ""
        line = f"\r[{bar:<{self.width}}] {self.done}/{self.total} designs, {rate:.2f}/s{left}{err}"
        self.stream.write(line.ljust(79))
        self.stream.flush()

    def close(self) -> None:
        self.stream.write("\n")
        self.stream.flush()
