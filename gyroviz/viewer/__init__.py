"""The Rerun viewer of gyroviz: entity tree, bulk logging, default blueprint, sinks, snapshots.

Public API::

    from gyroviz.viewer import log_run, build_blueprint, open_sink, add_viewer_args, snapshot

    with open_sink(args, "paper-run") as sink:             # spawn / save / serve / connect
        info = show_run(sink, run, envelope, branches)      # log_run + the layout for what it logged

    info = log_run(run, envelope, branches, recording=rec)  # or by hand
    rec.send_blueprint(blueprint_for(info, run.params, response_plot=branches is not None))

`rerun` is imported only when one of these is called. See docs/viewer.md.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

# `snapshot` (standard library only) is the module's own name too: imported here, the
# function is bound before the module could be. Every other name is imported from its module
# on first use, so a command that needs only the sink's options (every command that shows
# something registers them) does not load the plots and the layout, a tenth of a second
# before `gyroviz run` can start integrating.
from gyroviz.viewer.snapshot import snapshot

_HOME = {"blueprint_for": "blueprint", "build_blueprint": "blueprint", "LogInfo": "log",
         "auto_exaggeration": "log", "log_run": "log", "Scale": "plots", "Scales": "plots",
         "choose_scales": "plots", "show_run": "show", "Sink": "sink", "add_viewer_args": "sink",
         "has_display": "sink", "open_sink": "sink", "rerun_executable": "sink"}

__all__ = ["LogInfo", "Scale", "Scales", "Sink", "add_viewer_args", "auto_exaggeration", "blueprint_for",
           "build_blueprint", "choose_scales", "has_display", "log_run", "open_sink", "rerun_executable",
           "show_run", "snapshot"]

if TYPE_CHECKING:
    from gyroviz.viewer.blueprint import blueprint_for, build_blueprint
    from gyroviz.viewer.log import LogInfo, auto_exaggeration, log_run
    from gyroviz.viewer.plots import Scale, Scales, choose_scales
    from gyroviz.viewer.show import show_run
    from gyroviz.viewer.sink import Sink, add_viewer_args, has_display, open_sink, rerun_executable


def __getattr__(name: str):
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'gyroviz.viewer' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"gyroviz.viewer.{home}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_HOME})
