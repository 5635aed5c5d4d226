"""`gyroviz presets`: the named parameter sets and their values."""

from __future__ import annotations

from gyroviz.cli.common import print_json
from gyroviz.core.params import PARAM_NAMES
from gyroviz.presets import PARAM_NOTES, PRESETS


def register(sub) -> None:
    p = sub.add_parser("presets", help="list the presets and their values")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    table = {name: (pr, pr.params) for name, pr in PRESETS.items()}
    if args.json:
        print_json({name: {"description": pr.description, "tau_end": pr.tau_end, "params": params.to_dict()}
                    for name, (pr, params) in table.items()})
        return 0
    names = list(table)
    print(f"{'':>10}" + "".join(f"{n:>22}" for n in names))
    for key in PARAM_NAMES:
        print(f"{key:>10}" + "".join(f"{table[n][1].to_dict()[key]:>22.6g}" for n in names))
    print(f"{'tau_end':>10}" + "".join(f"{table[n][0].tau_end:>22.6g}" for n in names))
    print()
    for name, (pr, _) in table.items():
        print(f"{name:>20}: {pr.description}")
    print()
    for key, note in PARAM_NOTES.items():
        print(f"note: {note}")
    return 0
