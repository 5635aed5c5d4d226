"""Study results as an xarray Dataset in a Zarr store, written batch by batch.

Layout: one coordinate per axis (its values, with `scale`), one variable per quantity over
the grid (line quantities over the axes other than sigma), and `done` (1 where a point's
values are written). Every batch writes its values first and its `done` flags last, and a
Zarr chunk is replaced whole (written aside, then renamed), so a study killed at any moment
leaves no point marked done without its values; started again, it computes only the points
not done. The attributes hold the study (JSON), the base parameters, the solver settings and
the gyroviz version, so ``xarray.open_zarr(PATH)`` needs nothing of gyroviz.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from pathlib import Path

import numpy as np

from gyroviz.core.study import CLASSES, MISSING, BatchResult, StudySpec, variables
from gyroviz.errors import ParameterError

CHUNK_POINTS = 16384  # values per chunk along the first dimension (rows of the grid)


def _require():
    try:
        import xarray  # noqa: F401
        import zarr  # noqa: F401
    except ImportError as exc:
        raise ParameterError(f"a study needs the optional packages of the 'study' extra ({exc.name} is missing): "
                             "pip install 'gyroviz[study]'") from None


class Store:
    """The Zarr store of one study, with the values in memory for writing whole chunks."""

    def __init__(self, path: Path, spec: StudySpec, group, values: dict[str, np.ndarray], done: np.ndarray):
        self.path = path
        self.spec = spec
        self._group = group
        self.values = values
        self.done = done
        shape = spec.shape
        self._row = int(np.prod(shape[1:])) if len(shape) > 1 else 1
        self._rows_per_chunk = max(1, CHUNK_POINTS // self._row)
        self._held = np.zeros(spec.shape, dtype=bool)  # taken in, not yet written
        self._lines_changed = False

    # opening ----------------------------------------------------------------------------------
    @classmethod
    def open(cls, path: str | Path, spec: StudySpec, *, version: str) -> Store:
        """Create the store, or reopen it to resume the same study (anything else is refused)."""
        _require()
        import zarr

        path = Path(path)
        if path.exists():
            try:
                g = zarr.open_group(str(path), mode="r+")
                old = json.loads(g.attrs["study"])
            except Exception:
                raise ParameterError(f"--out {str(path)!r} exists and is not a gyroviz study; "
                                     "give a new path or that of the study to resume") from None
            if old != json.loads(json.dumps(spec.to_dict())):
                raise ParameterError(f"--out {str(path)!r} holds a different study ({_describe(old)}); "
                                     "give a new path, or the same grid, quantities and solver to resume it")
        else:
            cls._create(path, spec, version)
            g = zarr.open_group(str(path), mode="r+")
        var = variables(spec)
        values = {k: np.asarray(g[k][...]) for k in var}
        done = np.asarray(g["done"][...]).astype(bool)
        return cls(path, spec, g, values, done)

    @staticmethod
    def _create(path: Path, spec: StudySpec, version: str) -> None:
        import xarray as xr

        order = spec.order
        dims = [a.name for a in order]
        coords = {a.name: (a.name, a.values, {"scale": a.scale, "long_name": _long_name(a.name)}) for a in order}
        data: dict = {}
        encoding: dict[str, dict] = {}
        rows = max(1, CHUNK_POINTS // (int(np.prod(spec.shape[1:])) if len(dims) > 1 else 1))
        for name, (group, dtype, kind, doc) in variables(spec).items():
            d = dims if kind == "point" else dims[:-1]
            shape = tuple(a.points for a in order if a.name in d)
            attrs = {"description": doc, "group": group}
            if name == "class":
                attrs.update(flag_values=list(range(len(CLASSES))), flag_meanings=" ".join(CLASSES))
            data[name] = (d, np.full(shape, MISSING[dtype], dtype=dtype), attrs)
            # line variables are small (one value per sigma line): one chunk each
            encoding[name] = {"chunks": ((min(rows, shape[0]),) + shape[1:] if kind == "point" else shape)}
            if dtype != "float64":
                encoding[name]["_FillValue"] = None
        data["done"] = (dims, np.zeros(spec.shape, dtype="int8"),
                        {"description": "1 where the point's values are written"})
        encoding["done"] = {"chunks": (min(rows, spec.shape[0]),) + spec.shape[1:], "_FillValue": None}
        s = spec.to_dict()
        attrs = {
            "title": "gyroviz parameter study",
            "gyroviz_version": version,
            "preset": spec.preset,
            "axes": " ".join(a.text() for a in spec.axes),
            "quantities": " ".join(spec.groups),
            "base_params": json.dumps(s["base"]),
            "solver": json.dumps(s["solver"]),
            "study": json.dumps(s),
            "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        }
        tmp = path.with_name(path.name + ".creating")
        ds = xr.Dataset(data, coords=coords, attrs=attrs)
        ds.to_zarr(str(tmp), mode="w", encoding=encoding, consolidated=True, zarr_format=2)
        tmp.rename(path)  # the store appears whole or not at all

    # writing -----------------------------------------------------------------------------------
    def pending(self) -> np.ndarray:
        """Flat indices of the points not yet done."""
        return np.flatnonzero(~self.done.ravel())

    def write(self, batch: BatchResult) -> int:
        """Record one batch now (values, then done flags); returns the number of new points."""
        n = self.add(batch)
        self.flush()
        return n

    def add(self, batch: BatchResult) -> int:
        """Take one batch into memory (written by the next `flush`); returns its new points."""
        idx = batch.index
        new = ~self.done.ravel()[idx] & ~self._held.ravel()[idx]
        if not new.any():
            return 0
        for k, v in batch.point.items():
            self.values[k].reshape(-1)[idx[new]] = v[new]
        for k, v in batch.line.items():
            self.values[k].reshape(-1)[batch.lines] = v
            self._lines_changed = True
        self._held.reshape(-1)[idx[new]] = True
        return int(new.sum())

    @property
    def held(self) -> int:
        """Points taken in but not yet written."""
        return int(self._held.sum())

    def flush(self) -> None:
        """Write the points taken in since the last flush: their values first, then `done`."""
        if not self._held.any():
            return
        rows = np.flatnonzero(self._held.reshape(self.spec.shape[0], -1).any(axis=1))
        r0, r1 = self._chunk_rows(int(rows.min()), int(rows.max()))
        for k, (_, _, kind, _) in variables(self.spec).items():
            if kind == "point":
                self._group[k][r0:r1] = self.values[k][r0:r1]
            elif self._lines_changed:
                self._group[k][...] = self.values[k]
        self.done |= self._held
        self._group["done"][r0:r1] = self.done[r0:r1].astype("int8")
        self._held[...] = False
        self._lines_changed = False

    def _chunk_rows(self, lo: int, hi: int) -> tuple[int, int]:
        """The rows [lo, hi] widened to whole chunks, so each chunk is rewritten whole."""
        rows = self._rows_per_chunk
        return (lo // rows) * rows, min(self.spec.shape[0], (hi // rows + 1) * rows)


def open_results(path: str | Path):
    """The results of a study as an xarray Dataset (values where `done` is 0 are missing)."""
    _require()
    import xarray as xr

    if not Path(path).exists():
        raise ParameterError(f"study results {str(path)!r} do not exist")
    return xr.open_zarr(str(path), consolidated=True)


def _long_name(name: str) -> str:
    return {"sigma": "detuning sigma", "c": "damping c1 = c2"}.get(name, name)


def _describe(d: dict) -> str:
    try:
        axes = ", ".join(f"{a['name']}={a['start']:g}:{a['stop']:g}:{a['points']}" for a in d["axes"])
        return f"{axes}; {' '.join(d['groups'])}"
    except (KeyError, TypeError):
        return "unreadable"


def fmt_duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    s = int(round(seconds))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else (f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s")
