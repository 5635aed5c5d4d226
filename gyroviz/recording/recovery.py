"""`recover`: a valid recording from the ``NAME.mcap.part`` a killed or failed run left, or
from the part of a damaged recording before its damage.

The file is read linearly, CRCs checked, up to the first incomplete record (a writer
killed mid-chunk leaves one) or the first damaged one. Every complete sample block from
sample 0 on is copied byte for byte into a new ``NAME.mcap`` with the original metadata,
configuration and meshes; the decimated views are rebuilt from the samples, and the
closing status says ``recovered``, so the recording loads as incomplete. The ``.part`` is
removed only when the new file, read back, holds all of it that could be read (see
`recover`); a damaged file is always kept, since records past the damage may still be good.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from pathlib import Path

import numpy as np

from gyroviz.errors import RecordingError
from gyroviz.recording import channels
from gyroviz.recording.mcapfile import create_exclusive
from gyroviz.recording.reader import _open, load, params_from_metadata, rate_from_metadata, samples_per_period, scan
from gyroviz.recording.writer import PART, SUFFIX, open_writer, publish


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
        The ``NAME.mcap.part`` of a killed, failed or interrupted run, or a damaged
        recording (a chunk whose CRC fails, say): its samples before the damage are saved.
    out : path, optional
        The recording to write; default ``NAME.mcap`` next to it (``NAME-recovered.mcap``
        for a file not named ``.mcap.part``). Never overwritten.
    keep : bool
        Keep the ``.part``. By default it is removed only once the recovered file has been
        read back, CRCs checked, and found to hold every sample block, the metadata and the
        configuration of the ``.part`` bit for bit (all the ``.part`` loses is its last,
        unfinished chunk, which cannot be checked). Otherwise, and always for a damaged
        file, it is kept.

    Returns
    -------
    Path
        The recovered recording, which `load` reads with ``complete == False``.

    Raises
    ------
    RecordingError
        The file is not a gyroviz recording, holds no metadata before its damage, is a
        complete recording without damage, or the output exists.
    """
    path = Path(path)
    final = Path(out) if out is not None else recovered_path(path)
    with _open(path) as f:
        c = scan(f, path, tolerate_truncation=True, salvage=True)
    if not c.metadata:
        raise RecordingError(f"{path}: holds no gyroviz metadata (it broke off before it); nothing to recover")
    tau, y = c.samples(path, strict=False)  # the blocks contiguous from sample 0
    n = len(tau)
    gap = sum(1 for start, _, _ in c.blocks if start < n) < len(c.blocks)
    if gap and not c.damage:
        c.damage = f"damaged: sample blocks from {n} on are missing or out of order"
    # a complete run cut inside its closing records (the status comes before the summary) is recovered
    if c.status.get("status") in ("complete", "recovered") and not c.damage and c.truncated_at is None:
        raise RecordingError(f"{path}: is a {c.status['status']} recording; there is nothing to recover")
    if n == 0:
        raise RecordingError(f"{path}: holds no complete sample block" + (f" before the damage ({c.damage})"
                             if c.damage else "") + "; nothing to recover")
    if final.exists():
        raise RecordingError(f"recording {str(final)!r} already exists; recordings are never overwritten "
                             "(give another output with --out)")
    params = params_from_metadata(c.metadata, path)
    samples_per_period(c.metadata, path)  # refused before anything is written
    profile = rate_from_metadata(c.metadata, path)
    how = ((c.damage or f"truncated at byte {c.truncated_at}") if c.truncated_at is not None
           else f"closed with status {c.status.get('status', '?')!r}: {c.status.get('message', '')}")
    tmp = final.with_name(final.name + ".recovering")
    try:
        fd = create_exclusive(tmp)
    except OSError as exc:
        raise RecordingError(f"cannot create {str(tmp)!r}: {exc.strerror or exc}") from None
    exaggerate = float(c.metadata.get("exaggerate", "1.0"))
    w = None
    try:
        w = open_writer(fd)
        # the channels this file has (the schemas of this installation)
        w.add_metadata(channels.META_RUN, channels.sealed({**c.metadata,
                                                           "channels": channels.promise(profile is not None)}))
        if c.config_bytes is not None:
            w.add_attachment(channels.CONFIG_ATTACHMENT, "application/json", c.config_bytes)
        ch = channels.register(w, exaggerate, c.metadata.get("rate.profile") if profile is not None else None)
        if c.scene is not None:
            w.add_chunk([(ch.scene, c.scene.log_time, 0, [c.scene.data])])
        psi = None
        if profile is None:
            blocks = [(ch.samples, m.log_time, m.sequence, [m.data]) for start, _, m in c.blocks if start < n]
            for i in range(0, len(blocks), channels.CHUNK_BLOCKS):
                w.add_chunk(blocks[i:i + channels.CHUNK_BLOCKS])
        else:  # the rate columns are the profile's: computed again, as the recorder did, beside the samples
            rate = profile.psi_columns(tau)[:3]
            psi = rate[2]
            channels.write_samples(w, ch, 0, n, tau, y, params.omega1, rate)
        status = {"status": "recovered", "message": f"recovered from {path.name} ({how})",
                  "samples": str(n), "tau_last": repr(float(tau[n - 1])),
                  "original_status": c.status.get("status", "damaged" if c.damage else "killed"),
                  "finished": _dt.datetime.now().astimezone().isoformat()}
        stride = channels.views_stride(tau, samples_per_period(c.metadata, path), params.drive_period)
        status["stride"] = str(stride)
        channels.write_views(w, ch, tau, y, 0, n, params, stride, exaggerate, psi)
        status["messages"] = json.dumps(w.counts_by_topic(), sort_keys=True)
        w.add_metadata(channels.META_STATUS, channels.sealed(status))
        w.finish()
        w.close()
        publish(tmp, final)
    except BaseException as exc:
        if w is not None:
            try:
                w.close()
            except OSError:
                pass
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError) and not isinstance(exc, RecordingError):  # a full disk, say
            raise RecordingError(f"cannot write {str(tmp)!r}: {exc.strerror or exc}; nothing was changed, "
                                 f"{path} is kept") from None
        raise
    # A damaged file may hold good data past the damage: only a cut-off .part goes.
    if not keep and path.name.endswith(PART) and not c.damage and _holds(final, c, tau, y):
        path.unlink()
    return final


def _holds(final: Path, c, tau, y) -> bool:
    """Whether `final`, read back with every CRC checked, holds the samples, metadata and
    configuration read from the .part, bit for bit: then the .part has nothing more to give."""
    back = load(final)
    return (np.array_equal(back.run.tau.view(np.uint64), tau.view(np.uint64))
            and np.array_equal(np.stack([back.run.phi, back.run.dphi, back.run.theta, back.run.dtheta]).view(np.uint64),
                               y.view(np.uint64))
            and _without(back.metadata) == _without(c.metadata) and back.config == (c.config or {}))


def _without(meta: dict) -> dict:
    return {k: v for k, v in meta.items() if k != "channels"}
