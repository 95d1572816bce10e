"""Signals during a run: SIGINT and SIGTERM set a flag that the time loop reads after each
step, so a run ends at a frame boundary and never inside a netCDF call (netCDF4's
attribute lookups swallow a KeyboardInterrupt raised inside them). SIGXFSZ is ignored so a
file-size limit makes the write fail with EFBIG (an error sphkit reports) instead of killing
the process in the middle of a frame.

A second SIGINT while the first is pending raises KeyboardInterrupt at once (for a step
that takes too long); the file then still presents only complete frames.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType
from typing import Any


class StopFlag:
    """Installs the handlers on ``__enter__`` (main thread only: elsewhere, e.g. in a dask
    worker thread, signals stay as they are) and restores the previous ones on exit.
    ``signal_name`` is the first signal received (None while there is none)."""

    HANDLED = ("SIGINT", "SIGTERM")

    def __init__(self) -> None:
        self.signal_name: str | None = None
        self.signum = 0
        self._previous: dict[int, Any] = {}

    def __bool__(self) -> bool:
        return self.signal_name is not None

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        if self.signal_name is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        if self.signal_name is None:
            self.signal_name = signal.Signals(signum).name
            self.signum = signum

    def __enter__(self) -> StopFlag:
        if threading.current_thread() is not threading.main_thread():
            return self
        for name in self.HANDLED:
            num = getattr(signal, name)
            self._previous[num] = signal.signal(num, self._handler)
        if hasattr(signal, "SIGXFSZ"):
            self._previous[signal.SIGXFSZ] = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        return self

    def __exit__(self, *exc: object) -> None:
        for num, old in self._previous.items():
            signal.signal(num, old if old is not None else signal.SIG_DFL)
        self._previous = {}


__all__ = ["StopFlag"]
