"""`send_rows`: bulk data to Rerun as chunks of at most `ROWS` rows.

Rerun encodes and writes each chunk whole. One chunk of half a million poses makes it
allocate buffers several times the chunk's size, fresh from the system, page by page:
the default run's poses sent in chunks of 16384 rows flush in a third of the time, with
a fifth of the page faults and 40 % of the memory of one chunk per body. Each chunk is
converted from its own slices of the numpy arrays, so no full-length Arrow copy is held.
"""

from __future__ import annotations

from collections.abc import Callable

ROWS = 16384  # rows per chunk: 0.4-0.5 MB of poses or plotted points, near Rerun's own batch size


def send_rows(rr, path: str, n: int, columns: Callable[[slice], tuple], recording=None, rows: int = ROWS) -> None:
    """Send `n` rows to `path`: ``columns(sl)`` gives the ``(indexes, columns)`` of
    `rr.send_columns` for the rows `sl` (a slice), called once per chunk."""
    for start in range(0, n, rows):
        indexes, data = columns(slice(start, min(start + rows, n)))
        rr.send_columns(path, indexes=indexes, columns=data, recording=recording)
