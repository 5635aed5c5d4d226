"""`recover`: a valid recording from the ``NAME.mcap.part`` a killed or failed run left.

The ``.part`` is read linearly, CRCs checked, up to the first incomplete record (a writer
killed mid-chunk leaves one). Every complete sample block from sample 0 on is copied
byte for byte into a new ``NAME.mcap`` with the original metadata, configuration and
meshes; the decimated views are rebuilt from the samples, and the closing status says
``recovered``, so the recording loads as incomplete.
"""

from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path

from gyroviz.errors import RecordingError
from gyroviz.recording import layout
from gyroviz.recording.reader import _open, params_from_metadata, scan
from gyroviz.recording.writer import PART, SUFFIX, create_exclusive, open_writer, publish


def recovered_path(part: Path) -> Path:
    """``NAME.mcap.part`` -> ``NAME.mcap``; any other name -> ``NAME-recovered.mcap``."""
    name = part.name
    if name.endswith(PART):
        return part.with_name(name[: -len(PART)] + SUFFIX)
    return part.with_name(name.split(".mcap")[0] + "-recovered" + SUFFIX)


def recover(path: str | os.PathLike, out: str | os.PathLike | None = None, *, keep: bool = False) -> Path:
    """Rebuild a readable recording from an unfinished one.

    Parameters
    ----------
    path : path
        The ``NAME.mcap.part`` of a killed, failed or interrupted run.
    out : path, optional
        The recording to write; default ``NAME.mcap`` next to it. Never overwritten.
    keep : bool
        Keep the ``.part`` (default: removed once the recovered file is safely on disk).

    Returns
    -------
    Path
        The recovered recording, which `load` reads with ``complete == False``.

    Raises
    ------
    RecordingError
        The file is not a gyroviz recording, is damaged before its end, is already
        complete, or the output exists.
    """
    path = Path(path)
    final = Path(out) if out is not None else recovered_path(path)
    with _open(path) as f:
        c = scan(f, path, tolerate_truncation=True)
    if not c.metadata:
        raise RecordingError(f"{path}: holds no gyroviz metadata (it broke off before it); nothing to recover")
    if c.status.get("status") in ("complete", "recovered"):
        raise RecordingError(f"{path}: is a {c.status['status']} recording; there is nothing to recover")
    if final.exists():
        raise RecordingError(f"recording {str(final)!r} already exists; recordings are never overwritten "
                             "(give another output with --out)")
    params = params_from_metadata(c.metadata, path)
    tau, y = c.samples(path, strict=False)  # the blocks contiguous from sample 0
    n = len(tau)
    how = (f"truncated at byte {c.truncated_at}" if c.truncated_at is not None
           else f"closed with status {c.status.get('status', '?')!r}: {c.status.get('message', '')}")
    tmp = final.with_name(final.name + ".recovering")
    try:
        fd = create_exclusive(tmp)
    except OSError as exc:
        raise RecordingError(f"cannot create {str(tmp)!r}: {exc.strerror or exc}") from None
    try:
        file, w = open_writer(fd, tmp)
        w.add_metadata(layout.META_RUN, layout.sealed(c.metadata))
        if c.config_bytes is not None:
            w.add_attachment(0, 0, layout.CONFIG_ATTACHMENT, "application/json", c.config_bytes)
        ch = layout.register(w, float(c.metadata.get("exaggerate", "1.0")))
        if c.scene is not None:
            w.add_message(ch.scene, c.scene.log_time, c.scene.data, c.scene.publish_time)
        for start, _, message in c.blocks:
            if start >= n:
                break
            w.add_message(ch.samples, message.log_time, message.data, message.publish_time, message.sequence)
        status = {"status": "recovered", "message": f"recovered from {path.name} ({how})",
                  "samples": str(n), "tau_last": repr(float(tau[n - 1])) if n else "nan",
                  "original_status": c.status.get("status", "killed"),
                  "finished": _dt.datetime.now().astimezone().isoformat()}
        if n:
            spp = int(c.metadata.get("solver.samples_per_period") or round(params.drive_period / (tau[1] - tau[0])))
            stride = layout.strobe_stride(n, spp)
            status["stride"] = str(stride)
            layout.write_views(w, ch, tau, y, n, params, stride, float(c.metadata.get("exaggerate", "1.0")))
        w.add_metadata(layout.META_STATUS, layout.sealed(status))
        w.finish()
        file.flush()
        os.fsync(file.fileno())
        file.close()
        publish(tmp, final)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    if not keep:
        path.unlink()
    return final
