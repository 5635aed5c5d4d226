"""`list_recordings`: what is in a folder of recordings, complete or not."""

from __future__ import annotations

import datetime as _dt
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from mcap.reader import make_reader

from gyroviz.errors import RecordingError
from gyroviz.recording import layout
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

    Complete files are read through their summary and metadata index (fast); others are
    scanned. A file that cannot be read is listed with status "damaged" and the reason.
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
        meta, status = _indexed(path) if path.name.endswith(".mcap") else (None, None)
        samples = None
        if meta is None:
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
    if samples is None:
        samples = int(status.get("samples", 0)) if status.get("samples", "").isdigit() else 0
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


def _indexed(path: Path):
    """(metadata, status) through the summary's metadata index; (None, None) if that fails."""
    try:
        with open(path, "rb") as f:
            found = {}
            for m in make_reader(f).iter_metadata():
                if m.name in (layout.META_RUN, layout.META_STATUS):
                    meta = dict(m.metadata)
                    if meta.get("crc32") != str(layout.seal(meta)):
                        return None, None
                    meta.pop("crc32", None)
                    found[m.name] = meta
    except Exception:  # noqa: BLE001 - any trouble: fall back to the checked linear scan
        return None, None
    if layout.META_RUN not in found:
        return None, None
    return found[layout.META_RUN], found.get(layout.META_STATUS, {})
