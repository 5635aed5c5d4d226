"""`gyroviz export FILE.mcap --format csv|parquet|npz`: a recording's samples for other tools."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("export", help="write a recording's samples as CSV, Parquet or NumPy .npz",
                       description="Write every sample of a recording (tau, t, phi, dphi, theta, dtheta) "
                                   "exactly: CSV with the shortest decimals that read back to the same "
                                   "doubles, Parquet and .npz as float64 with the parameters and status "
                                   "as JSON metadata. The recording is read with every CRC checked.")
    p.add_argument("file", metavar="FILE.mcap", help="the recording")
    p.add_argument("--format", required=True, choices=("csv", "parquet", "npz"), help="output format")
    p.add_argument("--out", default=None, metavar="FILE", help="output file (default: NAME.FORMAT beside it)")
    p.set_defaults(func=run)


def run(args) -> int:
    from gyroviz.recording.export import export

    out = export(args.file, args.format, args.out)
    print(f"gyroviz export: wrote {out} ({out.stat().st_size / 1e6:.1f} MB)")
    return 0
