"""`gyroviz clean [DIR]`: remove the recordings and viewer files the user asks for."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("clean", help="free disk space: remove old, surplus or incomplete recordings (dry run "
                                     "unless --yes)",
                       description="Choose files in DIR (default recordings/) that meet every criterion "
                                   "given, print them with their sizes, and remove them only with --yes. A "
                                   "file still being written is never touched.")
    p.add_argument("dir", nargs="?", default="recordings", metavar="DIR", help="folder (default recordings)")
    p.add_argument("--older-than", default=None, metavar="AGE", help="made more than AGE ago: 30d, 12h, 45m, 2w")
    p.add_argument("--keep-last", type=int, default=None, metavar="N",
                   help="keep the N newest recordings (each with its .rrd and .part files), choose the rest")
    p.add_argument("--incomplete", action="store_true",
                   help="only unfinished files: .part files, failed, interrupted, recovered, killed, damaged")
    p.add_argument("--rrd", action="store_true", help="only viewer files (.rrd); gyroviz view NAME.mcap rebuilds them")
    p.add_argument("--yes", action="store_true", help="remove them (without it: only show what would go)")
    p.set_defaults(func=run)


def run(args) -> int:
    from gyroviz.cli.listing_cmd import megabytes, state_of
    from gyroviz.recording.cleaning import parse_age, plan_clean, remove

    age = parse_age(args.older_than) if args.older_than is not None else None
    items = plan_clean(args.dir, older_than=age, keep_last=args.keep_last, incomplete=args.incomplete, rrd=args.rrd)
    total = sum(i.size for i in items)
    if not items:
        print(f"gyroviz clean: nothing in {args.dir} matches; nothing removed")
        return 0
    if not args.yes:
        print(f"gyroviz clean: would remove {len(items)} file{'s' if len(items) != 1 else ''} "
              f"({megabytes(total)}) from {args.dir}:")
        for i in items:
            print(f"  {i.path.name}  {megabytes(i.size)}  {state_of(i)}")
        print("  (dry run: nothing removed; add --yes to remove them)")
        return 0
    freed = 0
    for i, why in remove(items):
        print(f"  {'removed' if not why else why + ':'} {i.path.name}  {megabytes(i.size)}")
        freed += i.size if not why else 0
    print(f"gyroviz clean: freed {megabytes(freed)} in {args.dir}")
    return 0
