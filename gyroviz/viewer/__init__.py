"""The Rerun viewer of gyroviz: entity tree, bulk logging, default blueprint, sinks, snapshots.

Public API::

    from gyroviz.viewer import log_run, build_blueprint, open_sink, add_viewer_args, snapshot

    with open_sink(args, "paper-run") as sink:             # spawn / save / serve / connect
        info = log_run(run, envelope, branches, recording=sink.rec)
        sink.send_blueprint(build_blueprint(exaggerate=info.exaggerate))

`rerun` is imported only when one of these is called. See docs/viewer.md.
"""

from __future__ import annotations

from gyroviz.viewer.blueprint import build_blueprint
from gyroviz.viewer.log import LogInfo, auto_exaggeration, log_run
from gyroviz.viewer.sink import Sink, add_viewer_args, has_display, open_sink, rerun_executable
from gyroviz.viewer.snapshot import snapshot

__all__ = ["LogInfo", "Sink", "add_viewer_args", "auto_exaggeration", "build_blueprint", "has_display",
           "log_run", "open_sink", "rerun_executable", "snapshot"]
