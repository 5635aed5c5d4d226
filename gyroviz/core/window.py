"""Output arrays of a whole run whose consumed part goes back to the operating system.

The compiled integrator writes sample k into column k of its output, so a streamed run
still needs arrays as long as the run. They are private anonymous mappings: a page costs
memory only once written, and `release` hands the pages below a mark back (``madvise
MADV_DONTNEED``), so what a streamed run holds is the window between the last released
mark and the integrator's front, whatever the run's length. Reading a released sample
gives 0.0: only samples at or above the mark may be read.
"""

from __future__ import annotations

import mmap
import sys

import numpy as np

_ITEM = 8  # float64
# Linux's MAP_NORESERVE: the mapping is not counted against the commit limit, so a run longer
# than the memory can be mapped (only the window is ever touched)
_NORESERVE = getattr(mmap, "MAP_NORESERVE", 0x4000 if sys.platform.startswith("linux") else 0)


class Window:
    """``tau`` (n) and ``y`` (4, n) float64 arrays that are filled in order and released behind.

    Parameters
    ----------
    n : int
        Samples of the run.
    dtau : float
        Grid spacing: ``fill_tau(start, stop)`` writes ``arange(start, stop) * dtau``, the
        values of ``arange(n) * dtau`` bit for bit.
    """

    def __init__(self, n: int, dtau: float) -> None:
        self.n, self.dtau = n, dtau
        flags = mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS | _NORESERVE
        # the compiled code wants a C-contiguous (4, n) array: its rows are one mapping
        self._maps = [mmap.mmap(-1, max(rows * n * _ITEM, 1), flags=flags) for rows in (1, 4)]
        self.tau = np.frombuffer(self._maps[0], dtype=np.float64, count=n)
        self.y = np.frombuffer(self._maps[1], dtype=np.float64, count=4 * n).reshape(4, n)
        self.released = 0

    def fill_tau(self, start: int, stop: int) -> None:
        """Write the time grid of samples ``[start, stop)``."""
        self.tau[start:stop] = np.arange(start, stop) * self.dtau

    def release(self, mark: int) -> None:
        """Give back the whole pages of samples below `mark` (of tau and of every row of y)."""
        mark = min(int(mark), self.n)
        if mark <= self.released:
            return
        page = mmap.PAGESIZE
        for m, rows in ((self._maps[0], 1), (self._maps[1], 4)):
            for r in range(rows):
                base = r * self.n * _ITEM
                # whole pages of this row's samples [released, mark): the page it starts in
                # also holds the end of the previous row, which is still to be written
                lo = max((base + self.released * _ITEM) // page * page, -(-base // page) * page)
                hi = (base + mark * _ITEM) // page * page
                if hi > lo:
                    m.madvise(mmap.MADV_DONTNEED, lo, hi - lo)
        self.released = mark
