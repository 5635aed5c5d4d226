"""`gyroviz recover FILE.mcap.part`: a valid recording from what a killed or failed run left,
or from a damaged recording's samples before the damage."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("recover", help="rebuild a recording from the .mcap.part of a killed run",
                       description="Read an unfinished recording (NAME.mcap.part) up to its last complete "
                                   "chunk, CRCs checked, and write NAME.mcap from it, marked incomplete "
                                   "(status 'recovered'). The .part is removed only once the new file, "
                                   "read back with its CRCs checked, holds every sample, the metadata and "
                                   "the configuration it held (all it loses is the unfinished last chunk); "
                                   "otherwise, or with --keep, it is kept. A damaged recording (a chunk "
                                   "whose CRC fails) gives NAME-recovered.mcap with the samples before the "
                                   "damage, and is kept.")
    p.add_argument("file", metavar="FILE.mcap.part", help="the unfinished (or damaged) recording")
    p.add_argument("--out", default=None, metavar="FILE.mcap", help="where to write (default: NAME.mcap beside it)")
    p.add_argument("--keep", action="store_true", help="keep the .part file")
    p.set_defaults(func=execute)


def execute(args) -> int:
    from pathlib import Path

    from gyroviz.recording import load, recover

    out = recover(args.file, args.out, keep=args.keep)
    recording = load(out)
    print(f"gyroviz recover: wrote {out} ({out.stat().st_size / 1e6:.1f} MB): {len(recording.run):,} samples, "
          f"tau 0..{recording.run.tau[-1] if len(recording.run) else 0:.6g}, marked incomplete "
          f"({recording.status.get('message', '')})")
    if Path(args.file).exists():
        if args.keep:
            why = "as asked (--keep)"
        elif "damaged" in recording.status.get("message", ""):
            why = "it is damaged, and records past the damage may still be good"
        else:
            why = "it holds more than could be rebuilt (samples after a gap)"
        print(f"  kept {args.file}: {why}")
    else:
        print(f"  removed {args.file}: read back, {out.name} holds everything it held but the unfinished last chunk")
    return 0
