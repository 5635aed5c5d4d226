"""`CallbackThread`: run a callback on a helper thread, beside the integration that feeds it.

The compiled integrator releases the GIL, so while it fills block k+1 the helper can spend
block k (write it to a file, say) on the other core. Calls keep their order and never
overlap; the first exception a call raises is re-raised in the integrating thread.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from typing import Literal

_STOP = object()
GIVE_UP = 2  # signals while waiting for the calls under way after which __exit__ stops waiting


class CallbackThread:
    """``with CallbackThread(fn) as call: call(*args)`` runs ``fn(*args)`` on a helper thread.

    At most `depth` calls wait; a further call blocks until one starts, so the helper never
    falls far behind. Leaving the block waits for every submitted call, also when it is left
    by an exception or Ctrl-C (a second Ctrl-C while it waits gives up, for a call that
    hangs); an exception that a call raised is raised there (or at the next `__call__`),
    and later calls are skipped. Callers that share state with the calls should still
    lock it: a signal at the wrong moment can leave the block before the wait begins.
    """

    def __init__(self, fn: Callable[..., None], depth: int = 2) -> None:
        self._fn = fn
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="gyroviz-callback", daemon=True)

    def __enter__(self) -> CallbackThread:
        self._thread.start()
        return self

    def __call__(self, *args) -> None:
        self.check()
        self._queue.put(args)

    def check(self) -> None:
        """Raise the exception a call raised, if any."""
        if self._error is not None:
            raise self._error

    def __exit__(self, exc_type, exc, tb) -> Literal[False]:
        # The calls under way may be writing a file that the caller closes next: wait for
        # them through one more Ctrl-C (or SIGTERM's SystemExit), then raise that; a second
        # one while waiting gives up, for a call that hangs.
        interrupts, stopped = [], False
        while True:
            try:
                if not stopped:
                    self._queue.put(_STOP)
                    stopped = True
                self._done.wait()  # not Thread.join: an interrupted join can mark a live thread stopped (3.11)
                break
            except (KeyboardInterrupt, SystemExit) as signalled:
                interrupts.append(signalled)
                if len(interrupts) == GIVE_UP:
                    signalled.add_note("gave up waiting for the callback under way")
                    raise
        if interrupts:
            raise interrupts[0]
        if exc_type is None:
            self.check()
        elif self._error is not None and exc is not None and exc is not self._error:  # keep the callback's too
            exc.add_note(f"the callback had failed before: {type(self._error).__name__}: {self._error}")
        return False

    def _serve(self) -> None:
        try:
            while (args := self._queue.get()) is not _STOP:
                if self._error is None:
                    try:
                        self._fn(*args)
                    except BaseException as exc:  # handed to the integrating thread
                        self._error = exc
        finally:
            self._done.set()
