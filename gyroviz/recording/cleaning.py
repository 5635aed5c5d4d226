"""`plan_clean` and `remove`: free disk space in a folder of recordings, as the user asks.

Nothing is chosen unless asked for (older than an age, all but the newest N, incomplete
files only, viewer files only), criteria combine (a file must meet all of them), and a
file still being written is never chosen (it holds its writer's lock, and is checked again
just before it is removed).
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import re

from gyroviz.errors import ParameterError
from gyroviz.recording.listing import RecordingInfo, list_recordings, stem
from gyroviz.filelock import writer_of

_AGE = re.compile(r"(\d+(?:\.\d*)?)([smhdw]?)")
_UNIT = {"s": 1, "m": 60, "h": 3600, "d": 86400, "w": 7 * 86400, "": 86400}


def parse_age(text: str) -> float:
    """``30d``, ``12h``, ``45m``, ``90s``, ``2w`` (a bare number is days) -> seconds."""
    m = _AGE.fullmatch(text.strip()) if isinstance(text, str) else None
    if m is None or not math.isfinite(float(m.group(1))):
        raise ParameterError(f"--older-than {text!r} is not allowed: a number with s, m, h, d or w "
                             "(e.g. 30d, 12h; a bare number is days)")
    return float(m.group(1)) * _UNIT[m.group(2)]


def plan_clean(folder: str | os.PathLike = "recordings", *, older_than: float | None = None,
               keep_last: int | None = None, incomplete: bool = False, rrd: bool = False,
               now: _dt.datetime | None = None) -> list[RecordingInfo]:
    """The files of `folder` that meet every criterion given, never a live one.

    Parameters
    ----------
    older_than : float, optional
        Seconds: files made longer ago than this.
    keep_last : int, optional
        Keep the newest `keep_last` recordings (a recording is its NAME.mcap with its
        NAME.rrd and .part files); the older ones are chosen.
    incomplete : bool
        Only files that are not whole: ``.part`` files of both kinds, and recordings that
        are failed, interrupted, recovered, killed or damaged.
    rrd : bool
        Only the viewer's ``.rrd`` files (``gyroviz view NAME.mcap`` rebuilds them).
    """
    if older_than is None and keep_last is None and not incomplete and not rrd:
        raise ParameterError("say what to remove: --older-than AGE, --keep-last N, --incomplete and/or --rrd")
    if keep_last is not None and (isinstance(keep_last, bool) or not isinstance(keep_last, int) or keep_last < 0):
        raise ParameterError(f"--keep-last {keep_last!r} is not allowed: an integer >= 0")
    infos = [i for i in list_recordings(folder) if not i.live]
    chosen = set(range(len(infos)))
    if older_than is not None:
        if not (math.isfinite(older_than) and older_than >= 0):
            raise ParameterError(f"--older-than {older_than!r} is not allowed: a finite age >= 0")
        now = now or _dt.datetime.now().astimezone()
        limit = now.timestamp() - older_than
        chosen &= {k for k, i in enumerate(infos) if i.created is not None and i.created.timestamp() < limit}
    if keep_last is not None:
        newest: dict[str, float] = {}
        for i in infos:
            when = i.created.timestamp() if i.created else -math.inf
            newest[stem(i.path)] = max(newest.get(stem(i.path), -math.inf), when)
        keep = set(sorted(newest, key=lambda s: (newest[s], s), reverse=True)[:keep_last])
        chosen &= {k for k, i in enumerate(infos) if stem(i.path) not in keep}
    if incomplete:
        chosen &= {k for k, i in enumerate(infos) if not i.complete}
    if rrd:
        chosen &= {k for k, i in enumerate(infos) if i.kind == "rrd"}
    return [infos[k] for k in sorted(chosen)]


def remove(items: list[RecordingInfo]) -> list[tuple[RecordingInfo, str]]:
    """Remove the files of `items`; (item, "" or why it was left) for each."""
    done = []
    for i in items:
        pid = writer_of(i.path)
        if pid is not False:  # it became live since it was listed
            done.append((i, f"left: now being written by PID {pid}" if pid else "left: now being written"))
            continue
        try:
            os.unlink(i.path)
            done.append((i, ""))
        except FileNotFoundError:
            done.append((i, "already gone"))
        except OSError as exc:
            done.append((i, f"left: {exc.strerror or exc}"))
    return done

