"""A minimal progress bar on stderr: shown only on a terminal, and only once work passes 1 s."""

from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, label: str, total: float, *, enabled: bool | None = None, delay: float = 1.0):
        self.label = label
        self.total = max(total, 1e-300)
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.delay = delay
        self.start = time.perf_counter()
        self.shown = False

    def update(self, done: float) -> None:
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        if elapsed < self.delay:
            return
        frac = min(max(done / self.total, 0.0), 1.0)
        eta = elapsed * (1.0 - frac) / frac if frac > 0 else float("nan")
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}%  {elapsed:5.1f}s  eta {eta:5.1f}s")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()
