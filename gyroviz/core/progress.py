"""Progress of long work on stderr: a bar on a terminal, a plain line every few seconds elsewhere.

On a terminal the bar appears once the work passes `delay` (1 s) and redraws in place. In a log
file or a pipe, where carriage returns make a mess, one line is written every `interval`
(5 s) instead, so a long command is never silent and a short one prints nothing.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Progress of `total` units of work labelled `label`.

    Parameters
    ----------
    label : str
        What is being done, e.g. "simulate cubic".
    total : float
        Units of work in all (same units as `update`'s `done`).
    enabled : bool or None
        False: silent. True or None: shown (a bar on a terminal, lines elsewhere).
    delay : float
        Seconds before the terminal bar first shows.
    interval : float
        Seconds between two lines when stderr is not a terminal (the first comes after one interval).
    stream : file, optional
        Where to write (default: sys.stderr at the time of writing).
    """

    def __init__(self, label: str, total: float, *, enabled: bool | None = None, delay: float = 1.0,
                 interval: float = 5.0, stream: TextIO | None = None):
        self.label = label
        self.total = max(total, 1e-300)
        self.enabled = enabled is not False
        self.delay = delay
        self.interval = interval
        self._stream = stream
        self.start = time.perf_counter()
        self.shown = False
        self._last_line = self.start

    @property
    def stream(self) -> TextIO:
        return self._stream if self._stream is not None else sys.stderr

    def _tty(self) -> bool:
        try:
            return self.stream.isatty()
        except (AttributeError, ValueError):
            return False

    def update(self, done: float) -> None:
        """Report `done` units finished."""
        if not self.enabled:
            return
        now = time.perf_counter()
        elapsed = now - self.start
        frac = min(max(done / self.total, 0.0), 1.0)
        eta = elapsed * (1.0 - frac) / frac if frac > 0 else float("nan")
        if self._tty():
            if elapsed < self.delay:
                return
            bar = "#" * int(30 * frac)
            self.stream.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}%  {elapsed:5.1f}s  eta {eta:5.1f}s")
        else:
            if now - self._last_line < self.interval:
                return
            self._last_line = now
            self.stream.write(f"{self.label}: {100 * frac:.0f}% after {elapsed:.0f} s, about {eta:.0f} s to go\n")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        """End the bar (or write the closing line, if any line was written)."""
        if not self.shown:
            return
        if self._tty():
            self.stream.write("\n")
        else:
            self.stream.write(f"{self.label}: done in {time.perf_counter() - self.start:.0f} s\n")
        self.stream.flush()
