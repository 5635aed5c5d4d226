"""The viewer file of a recording, rebuilt on demand: ``gyroviz view NAME.mcap``.

`gyroviz run` without a viewer writes only the MCAP recording (every sample bit-exact);
the .rrd the Rerun viewer opens is drawn from it again, by `gyroviz replay`, when it is
first asked for, and kept beside it as NAME.rrd (`gyroviz clean --rrd` frees it again).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable


def rrd_for(mcap: str | Path, say: Callable[[str], None] = print) -> Path:
    """``NAME.rrd`` beside ``NAME.mcap``: the existing one, or one rebuilt from the recording.

    Raises
    ------
    RecordingError
        The recording cannot be read (damaged, truncated, live...).
    """
    from gyroviz.cli import build_parser
    from gyroviz.cli import replay_cmd

    mcap = Path(mcap)
    rrd = mcap.with_name(mcap.name[: -len(".mcap")] + ".rrd")
    if rrd.is_file():
        return rrd
    say(f"gyroviz view: rebuilding {rrd} from {mcap}")
    replay_cmd.run(build_parser().parse_args(["replay", str(mcap), "--save", str(rrd)]))
    return rrd
