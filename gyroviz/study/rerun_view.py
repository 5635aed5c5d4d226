"""Study maps in Rerun: each map as a labelled image (hover names the class) beside its figure."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import numpy as np

from gyroviz.core.study import CLASSES


def _hex(c: str) -> tuple[int, int, int]:
    c = c.lstrip("#")
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)


def _grid(ds, var):
    """The map as rows (top = largest y) x columns, and the names of the y and x axes; rows
    repeated so the picture is at least 0.6 times as high as wide."""
    dims = ds[var].dims
    x = "sigma" if "sigma" in dims else dims[0]
    y = [d for d in dims if d != x][0]
    z = ds[var].transpose(y, x).values[::-1]
    k = max(1, int(round(0.6 * z.shape[1] / z.shape[0])))
    return np.repeat(z, k, axis=0), y, x


def save_rerun(path: str | Path, rrd: str | Path, figures: Sequence[Path] = ()) -> Path:
    """Write the maps of the study at `path` to the Rerun recording `rrd`."""
    import rerun as rr
    import rerun.blueprint as rrb
    from matplotlib import colormaps

    from gyroviz.study.maps import critical_damping
    from gyroviz.study.store import open_results

    ds = open_results(path).load()
    rec = rr.RecordingStream("gyroviz_study")
    rec.save(str(rrd))
    lines = [f"# {ds.attrs.get('title', 'study')}", "", f"preset: `{ds.attrs.get('preset', '')}`",
             f"axes: `{ds.attrs.get('axes', '')}`", f"quantities: `{ds.attrs.get('quantities', '')}`",
             f"points done: {int(ds['done'].sum())} of {ds['done'].size}", "",
             "Maps: the vertical axis grows upwards, the horizontal to the right; hover a pixel for its class."]
    if "n_stable" in ds and ds["n_stable"].ndim == 2:
        z, y, x = _grid(ds, "n_stable")
        colours = ["#d62728", "#e8e8e8", "#6baed6", "#08519c", "#3f007d"]
        names = ["0 stable: modulated"] + ["1 stable state"] + [f"{k} stable states" for k in range(2, 5)]
        # class ids start at 1: id 0 is drawn transparent by Rerun
        rec.log("uniqueness", rr.AnnotationContext([rr.AnnotationInfo(id=k + 1, label=names[k], color=_hex(colours[k]))
                                                   for k in range(5)]), static=True)
        rec.log("uniqueness/n_stable", rr.SegmentationImage(z.astype(np.uint8) + 1), static=True)
        cc = critical_damping(ds)
        lines.append(f"uniqueness: {y} vertical, {x} horizontal; unique from {y} = {cc!r}")
    if "basin" in ds and ds["basin"].ndim == 2:
        z, y, x = _grid(ds, "basin")
        palette = ["#bbbbbb", "#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b"]
        rec.log("basins", rr.AnnotationContext(
            [rr.AnnotationInfo(id=1, label="none (modulated)", color=_hex(palette[0]))]
            + [rr.AnnotationInfo(id=k + 2, label=f"stable state {k}", color=_hex(palette[k + 1])) for k in range(5)]),
            static=True)
        rec.log("basins/state", rr.SegmentationImage((z.astype(np.int16) + 2).astype(np.uint8)), static=True)
        lines.append(f"basins: {y} vertical, {x} horizontal")
    if "settle_tau" in ds and ds["settle_tau"].ndim == 2:
        z, y, x = _grid(ds, "settle_tau")
        cls, _, _ = _grid(ds, "class")
        ok = np.isfinite(z) & (cls == 0)
        lz = np.log10(np.where(ok, z, np.nan))
        lo, hi = (np.nanmin(lz), np.nanmax(lz)) if ok.any() else (0.0, 1.0)
        rgb = colormaps["viridis"]((lz - lo) / max(hi - lo, 1e-12))[..., :3]
        rgb[cls == 1] = (1.0, 0.5, 0.05)
        rgb[cls == 2] = (0.84, 0.15, 0.16)
        rgb[~ok & (cls != 1) & (cls != 2)] = 0.0
        rec.log("settling/settle_tau", rr.Image((rgb * 255).astype(np.uint8)), static=True)
        lines.append(f"settling: log10 settling tau from {lo:.3g} (dark) to {hi:.3g} (yellow); orange "
                     f"{CLASSES[1]}, red {CLASSES[2]}")
    for f in figures:
        rec.log(f"figures/{Path(f).stem}", rr.EncodedImage(path=f), static=True)
    lines.append("")
    lines.append("study: `" + json.dumps(json.loads(ds.attrs["study"])["axes"]) + "`")
    views = [rrb.Spatial2DView(origin=o, name=n) for o, n in
             (("uniqueness", "stable steady states"), ("settling", "settling time"), ("basins", "basins"))
             if any(line.startswith(o) for line in lines)]
    views += [rrb.Spatial2DView(origin=f"figures/{Path(f).stem}", name=Path(f).stem) for f in figures]
    rec.send_blueprint(rrb.Blueprint(rrb.Horizontal(rrb.Grid(*views), rrb.TextDocumentView(origin="summary"),
                                                    column_shares=[3, 1]), collapse_panels=True))
    rec.set_time("t", duration=0.0)  # one time point, so the viewer (and a snapshot) has a timeline
    rec.log("summary", rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN))
    rec.flush()
    rec.disconnect()
    return Path(rrd)
