"""One line on stderr when a command compiles numba code, and how long compiling took.

numba keeps what it compiles in its cache, so this happens on the first run on a machine (or
after an upgrade); loading the cache is quick and silent. `install` waits for numba to be
imported by whatever needs it, so that a command that never uses numba never loads it.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys
import threading
import time

_state = {"installed": False, "told": False, "reported": False, "seconds": 0.0}
_depth = threading.local()
_lock = threading.Lock()


def active() -> bool:
    """Whether compiles are being reported (then other notices about them stay quiet)."""
    return bool(_state["installed"])


def _listen() -> None:
    from numba.core import event

    class Notice(event.Listener):
        def on_start(self, ev) -> None:
            depth = getattr(_depth, "n", 0)
            _depth.n = depth + 1
            if depth == 0:
                _depth.t0 = time.perf_counter()
                with _lock:
                    if not _state["told"]:
                        _state["told"] = True
                        sys.stderr.write("gyroviz: compiling numba code (first run on this machine only; "
                                         "from seconds to a minute)...\n")
                        sys.stderr.flush()

        def on_end(self, ev) -> None:
            _depth.n -= 1
            if _depth.n == 0:
                with _lock:
                    _state["seconds"] += time.perf_counter() - _depth.t0

    event.register("numba:compile", Notice())


def report() -> None:
    """The line with the time compiling took, if there was any compiling (once)."""
    if _state["told"] and not _state["reported"]:
        _state["reported"] = True
        sys.stderr.write(f"gyroviz: compiling took {_state['seconds']:.1f} s; numba keeps the result "
                         "for the next runs\n")
        sys.stderr.flush()


class _AfterNumba(importlib.abc.MetaPathFinder):
    """Starts listening as soon as the `numba` package has been imported."""

    def find_spec(self, name, path, target=None):
        if name != "numba":
            return None
        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or spec.loader is None:
            return spec
        run = spec.loader.exec_module

        def exec_module(module) -> None:
            run(module)
            _listen()

        spec.loader.exec_module = exec_module  # type: ignore[method-assign]  # wrap this one loader's method
        return spec


def install() -> None:
    """Report numba compiles on stderr from now on: one line when the first starts; `report`
    then gives the total time."""
    if _state["installed"]:
        return
    _state["installed"] = True
    if "numba" in sys.modules:
        _listen()
    else:
        sys.meta_path.insert(0, _AfterNumba())
