"""`list_recordings`: what is in a folder of recordings, complete or not."""

from __future__ import annotations

import datetime as _dt
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from gyroviz.errors import RecordingError
from gyroviz.recording.reader import read_info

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
        ``.part``), or "damaged".
    message : str
        Why it is not complete, if it is not.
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

    @property
    def complete(self) -> bool:
        return self.status == "complete"

    def to_dict(self) -> dict:
        return {"path": str(self.path), "name": self.name, "preset": self.preset, "model": self.model,
                "created": self.created.isoformat() if self.created else None, "params": self.params,
                "samples": self.samples, "tau_end": self.tau_end, "duration_s": self.duration_s,
                "status": self.status, "complete": self.complete, "message": self.message}


def list_recordings(folder: str | os.PathLike = "recordings") -> list[RecordingInfo]:
    """Every ``*.mcap`` and ``*.mcap.part`` in `folder`, oldest first.

    Every file is read through, CRCs checked (a damaged file is never listed as complete);
    one that cannot be read is listed with status "damaged" and the reason.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise RecordingError(f"{folder}: is not a folder of recordings")
    files = sorted(p for p in folder.iterdir()
                   if p.is_file() and (p.name.endswith(".mcap") or p.name.endswith(".mcap.part")))
    infos = [info(p) for p in files]
    return sorted(infos, key=lambda i: (i.created.timestamp() if i.created else math.inf, i.name))


def info(path: Path) -> RecordingInfo:
    """The `RecordingInfo` of one file."""
    try:
        content = read_info(path)
        meta, status = content.metadata, content.status
        samples = sum(len(b[1].get(2, ())) for b in content.blocks)
        if not meta:
            raise RecordingError(f"{path}: holds no gyroviz metadata")
        if content.truncated_at is not None:
            status = {"status": "killed", "message": f"truncated at byte {content.truncated_at}: "
                                                     f"'gyroviz recover {path}'"}
    except RecordingError as exc:
        return RecordingInfo(path, path.name.split(".mcap")[0], status="damaged", message=str(exc))
    params = {}
    for k in KEY_PARAMS:
        try:
            params[k] = float(meta[f"params.{k}"])
        except (KeyError, ValueError):
            params[k] = math.nan
    try:
        tau_end = float(status.get("tau_last", "nan")) if samples else math.nan
        omega1 = float(meta.get("params.omega1", "nan"))
    except ValueError:
        tau_end = omega1 = math.nan
    if not math.isfinite(tau_end) and samples and "solver.samples_per_period" in meta:
        # a killed file has no status record: the grid gives the last tau
        spp = int(meta["solver.samples_per_period"])
        tau_end = (samples - 1) * 2 * math.pi / (1 + params["sigma"]) / spp
    try:
        created = _dt.datetime.fromisoformat(meta["created"])
    except (KeyError, ValueError):
        created = None
    state = status.get("status", "killed")
    return RecordingInfo(path, meta.get("name", path.name.split(".mcap")[0]), meta.get("preset", ""),
                         meta.get("model", ""), created, params, samples, tau_end, tau_end / omega1,
                         state, "" if state == "complete" else status.get("message", ""))
