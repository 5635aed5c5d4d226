"""`list_recordings`: what is in a folder of recordings, complete or not, and what it takes on disk."""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from gyroviz.errors import RecordingError
from gyroviz.filelock import LiveRecordingError, describe, writer_of
from gyroviz.recording.reader import params_from_metadata, read_info, samples_per_period

# what `list` and `clean` look at: MCAP recordings and the viewer's .rrd files, finished or not
SUFFIXES = (".mcap", ".mcap.part", ".rrd", ".rrd.part")

KEY_PARAMS = ("sigma", "f0", "c1", "c2", "omega_z")


@dataclass(frozen=True)
class RecordingInfo:
    """One line of ``gyroviz list``.

    Attributes
    ----------
    path : Path
    name, preset, model : str
    created : datetime or None
    params : dict
        Parameter values (floats) from the metadata.
    samples : int
        Samples recorded (of a truncated file: in its complete chunks).
    tau_end, duration_s : float
        Last recorded tau, and t = tau / omega1 in seconds.
    status : str
        "complete", "failed", "interrupted", "unfinished", "recovered", "killed" (a truncated
        ``.part``), "damaged", or "live" (still being written: ``pid``). A viewer file: "viewer"
        (a finished ``.rrd``) or "unfinished" (an ``.rrd.part``).
    message : str
        Why it is not complete, if it is not.
    kind : str
        "mcap" or "rrd".
    size : int
        Bytes on disk.
    pid : int or None
        The writer of a live file, if known.
    rate : str
        The kind of the run's input-rate profile ("step", "sine", ...), "" for a constant rate
        (``params["omega_z"]``).
    """

    path: Path
    name: str
    preset: str = ""
    model: str = ""
    created: _dt.datetime | None = None
    params: dict = field(default_factory=dict)
    samples: int = 0
    tau_end: float = math.nan
    duration_s: float = math.nan
    status: str = "damaged"
    message: str = ""
    kind: str = "mcap"
    size: int = 0
    pid: int | None = None
    rate: str = ""

    @property
    def complete(self) -> bool:
        return self.status in ("complete", "viewer")

    @property
    def live(self) -> bool:
        return self.status == "live"

    @property
    def part(self) -> bool:
        return self.path.name.endswith(".part")

    def to_dict(self) -> dict:
        return {"path": str(self.path), "name": self.name, "preset": self.preset, "model": self.model,
                "created": self.created.isoformat() if self.created else None, "params": self.params,
                "samples": self.samples, "tau_end": self.tau_end, "duration_s": self.duration_s,
                "status": self.status, "complete": self.complete, "message": self.message,
                "kind": self.kind, "size": self.size, "pid": self.pid, "rate": self.rate}


def list_recordings(folder: str | os.PathLike = "recordings") -> list[RecordingInfo]:
    """Every ``*.mcap``, ``*.rrd`` and their ``.part`` files in `folder`, oldest first.

    Every MCAP file is read through, CRCs checked (a damaged file is never listed as
    complete); one that cannot be read is one row with status "damaged" and the reason. A
    file still being written is not read: status "live" and the writer's PID.
    """
    folder = Path(folder)
    try:
        entries = list(folder.iterdir())
    except NotADirectoryError:
        raise RecordingError(f"{folder}: is not a folder of recordings") from None
    except FileNotFoundError:
        raise RecordingError(f"{folder}: does not exist") from None
    except OSError as exc:
        raise RecordingError(f"{folder}: cannot be listed: {exc.strerror or exc}") from None
    files = sorted(p for p in entries if p.name.endswith(SUFFIXES) and p.is_file())
    infos = [info(p) for p in files]
    return sorted(infos, key=lambda i: (i.created.timestamp() if i.created else math.inf, i.name))


def _mtime(path: Path) -> _dt.datetime | None:
    try:
        return _dt.datetime.fromtimestamp(path.stat().st_mtime).astimezone()
    except OSError:
        return None


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0


def stem(path: Path) -> str:
    """NAME of NAME.mcap, NAME.mcap.part, NAME.rrd, NAME.rrd.part."""
    name = path.name.removesuffix(".part")
    for suffix in (".mcap", ".rrd"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name


def info(path: Path) -> RecordingInfo:
    """The `RecordingInfo` of one file; never raises for a bad file (it is one bad row)."""
    size = _size(path)
    if path.name.endswith((".rrd", ".rrd.part")):
        pid = writer_of(path)
        if pid is not False:
            return RecordingInfo(path, stem(path), created=_mtime(path), status="live", kind="rrd", size=size,
                                 pid=pid or None, message=f"still being written by {describe(pid or None)}")
        part = path.name.endswith(".part")
        return RecordingInfo(path, stem(path), created=_mtime(path), status="unfinished" if part else "viewer",
                             kind="rrd", size=size,
                             message="a viewer file that was not finished (its run was stopped)" if part else "")
    try:
        row = _info(path)
    except LiveRecordingError as exc:
        return RecordingInfo(path, stem(path), created=_mtime(path), status="live", size=size, pid=exc.pid,
                             message=f"still being written by {describe(exc.pid)}")
    except RecordingError as exc:
        return RecordingInfo(path, stem(path), created=_mtime(path), status="damaged", message=str(exc), size=size)
    except Exception as exc:
        return RecordingInfo(path, stem(path), created=_mtime(path), status="damaged", size=size,
                             message=f"{path}: cannot be read: {type(exc).__name__}: {exc}")
    return dataclasses.replace(row, size=size)


def _info(path: Path) -> RecordingInfo:
    try:
        content = read_info(path)
        meta, status = content.metadata, content.status
        samples = sum(len(b[1].get(2, ())) for b in content.blocks)
        if not meta:
            raise RecordingError(f"{path}: holds no gyroviz metadata")
        if content.truncated_at is not None:
            status = {"status": "killed", "message": f"truncated at byte {content.truncated_at}: "
                                                     f"'gyroviz recover {path}'"}
        p = params_from_metadata(meta, path)  # a lookalike with values gyroviz refuses is one bad row
        spp = samples_per_period(meta, path)
    except LiveRecordingError:
        raise
    except RecordingError as exc:
        return RecordingInfo(path, stem(path), status="damaged", message=str(exc))
    params = {}
    for k in KEY_PARAMS:
        try:
            params[k] = float(meta[f"params.{k}"])
        except (KeyError, ValueError):
            params[k] = math.nan
    try:
        tau_end = float(status.get("tau_last", "nan")) if samples else math.nan
    except ValueError:
        tau_end = math.nan
    omega1 = p.omega1
    if not math.isfinite(tau_end) and samples and spp is not None:
        # a killed file has no status record: the grid gives the last tau
        tau_end = (samples - 1) * p.drive_period / spp
    try:
        created = _dt.datetime.fromisoformat(meta["created"])
    except (KeyError, ValueError):
        created = None
    state = status.get("status", "killed")
    return RecordingInfo(path, meta.get("name", stem(path)), meta.get("preset", ""),
                         meta.get("model", ""), created, params, samples, tau_end, tau_end / omega1,
                         state, "" if state == "complete" else status.get("message", ""),
                         rate=_rate_kind(meta.get("rate.profile")))


def _rate_kind(text: str | None) -> str:
    """The profile kind of a recorded ``rate.profile`` (JSON), "" for none; "profile" when it
    cannot be read here (loading the recording says why)."""
    if not text:
        return ""
    try:
        kind = json.loads(text).get("kind")
    except (ValueError, AttributeError):
        return "profile"
    return kind if isinstance(kind, str) and kind else "profile"
