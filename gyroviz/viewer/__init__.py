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

from gyroviz.viewer.blueprint import blueprint_for, build_blueprint
from gyroviz.viewer.log import LogInfo, auto_exaggeration, log_run
from gyroviz.viewer.plots import Scale, Scales, choose_scales
from gyroviz.viewer.show import show_run
from gyroviz.viewer.sink import Sink, add_viewer_args, has_display, open_sink, rerun_executable
from gyroviz.viewer.snapshot import snapshot

__all__ = ["LogInfo", "Scale", "Scales", "Sink", "add_viewer_args", "auto_exaggeration", "blueprint_for",
           "build_blueprint", "choose_scales", "has_display", "log_run", "open_sink", "rerun_executable",
           "show_run", "snapshot"]
