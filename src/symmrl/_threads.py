"""One function run in a daemon thread, for the two places that need it: `symmrl.train`
(a long compile or XLA call waited on while signal handlers still run) and
`symmrl.evaluation` (the conditions' programs compiled side by side)."""

from __future__ import annotations

import math
import threading
import time
from typing import Any


class Background:
    """``fn(*args)`` started in a daemon thread; `result` waits for it in short,
    interruptible steps (signal handlers run meanwhile) and re-raises its exception.
    ``seconds``: how long ``fn`` ran (NaN until it ends)."""

    def __init__(self, fn: Any, *args: Any, name: str = "symmrl-background"):
        self._out: dict[str, Any] = {}
        self.seconds = math.nan
        t0 = time.monotonic()

        def target():
            try:
                self._out["value"] = fn(*args)
            except BaseException as e:  # re-raised in the caller's thread
                self._out["error"] = e
            self.seconds = time.monotonic() - t0

        self._thread = threading.Thread(target=target, name=name, daemon=True)
        self._thread.start()

    def result(self) -> Any:
        while self._thread.is_alive():
            self._thread.join(0.2)
        if "error" in self._out:
            raise self._out["error"]
        return self._out["value"]


def in_thread(fn: Any, name: str = "symmrl-wait") -> Any:
    """``fn()`` run in a worker thread while the calling thread waits in short,
    interruptible steps, so signal handlers run during a long compile or XLA call."""
    return Background(fn, name=name).result()
