"""`export`: a recording's samples as CSV, Parquet or NumPy ``.npz``, for analysis elsewhere.

Every sample goes out exactly: CSV with the shortest decimal that reads back to the same
double (Arrow's writer), Parquet and ``.npz`` as raw float64. Columns: ``tau, t, phi, dphi,
theta, dtheta``, and for a run under a rate profile ``omega_z, domega_z, psi`` (the input rate,
its derivative and the substrate's turn, as recorded). Parquet and ``.npz`` also carry the
recording's metadata (parameters as exact reprs, solver settings) and closing status as JSON.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from gyroviz.errors import ParameterError, RecordingError
from gyroviz.recording.reader import load
from gyroviz.recording.writer import publish

FORMATS = ("csv", "parquet", "npz")
COLUMNS = ("tau", "t", "phi", "dphi", "theta", "dtheta")


def export(path: str | os.PathLike, fmt: str, out: str | os.PathLike | None = None) -> Path:
    """Write the samples of the recording `path` as `fmt` to `out` (default: NAME.FMT beside it).

    Parameters
    ----------
    path : path
        A gyroviz recording (read with every CRC checked; a damaged one is refused).
    fmt : {"csv", "parquet", "npz"}
    out : path, optional
        The file to write; never overwritten.

    Returns
    -------
    Path
        The written file.
    """
    if fmt not in FORMATS:
        raise ParameterError(f"--format {fmt!r} is not allowed: one of {', '.join(FORMATS)}")
    path = Path(path)
    final = Path(out) if out is not None else path.with_name(path.name.split(".mcap")[0] + f".{fmt}")
    if final.exists():
        raise RecordingError(f"{final} exists; it is never overwritten (give another --out)")
    recording = load(path)
    run = recording.run
    columns: dict[str, Any] = {"tau": run.tau, "t": run.t, "phi": run.phi, "dphi": run.dphi, "theta": run.theta,
               "dtheta": run.dtheta}
    rate = recording.rate_columns
    if rate is not None:  # a run under a rate profile: its input rate and the substrate's turn, as recorded
        columns.update(omega_z=rate.omega_z, domega_z=rate.domega_z, psi=rate.psi)
    info = {"metadata": recording.metadata, "status": recording.status}
    part = final.with_name(final.name + ".part")
    try:
        if fmt == "npz":
            with open(part, "xb") as f:
                np.savez(f, **columns, info=np.array(json.dumps(info)))
        else:
            import pyarrow as pa

            table = pa.table(columns)
            if fmt == "csv":
                import pyarrow.csv as pcsv

                with open(part, "xb") as f:
                    pcsv.write_csv(table, f)
            else:
                import pyarrow.parquet as pq

                table = table.replace_schema_metadata({"gyroviz": json.dumps(info)})
                with open(part, "xb") as f:
                    pq.write_table(table, f)
        publish(part, final)
    except FileExistsError:
        raise RecordingError(f"{part} exists (another export under way?); remove it or give another --out") from None
    except OSError as exc:
        part.unlink(missing_ok=True)
        if isinstance(exc, RecordingError):
            raise
        raise RecordingError(f"cannot write {final}: {exc.strerror or exc}") from None
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    return final
