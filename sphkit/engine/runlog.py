"""The run's log file beside its output (``RUN.nc`` -> ``RUN.log``): the command, the config
path, the versions, the plan summary, every warning, the health messages, the time numba
spent compiling and the final status, one timestamped line each, flushed as written (so a
killed run's log ends at what it was doing).

A log path that holds a file sphkit did not write (its first line is not :data:`HEADER`) is
left alone: the run writes no log and warns once.
"""

from __future__ import annotations

import os
import socket
import sys
import time as _time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TextIO

#: first words of every sphkit log (how a log is told from someone else's file)
HEADER = "sphkit run log"

#: distributions whose versions the log names
VERSIONED = ("sphkit", "numpy", "scipy", "numba", "xarray", "netCDF4", "pydantic")


def log_path(output: str | Path) -> Path:
    """The log of the run writing ``output``: the same path with suffix ``.log``."""
    return Path(output).with_suffix(".log")


def versions() -> dict[str, str]:
    """Python, the :data:`VERSIONED` distributions and the HDF5 and netCDF-C libraries."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": sys.version.split()[0]}
    for dist in VERSIONED:
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = "not installed"
    try:
        import netCDF4

        out["HDF5"] = netCDF4.__hdf5libversion__
        out["netCDF-C"] = netCDF4.__netcdf4libversion__
    except ImportError:  # pragma: no cover - netCDF4 is a core dependency
        pass
    return out


def _owned(path: Path) -> bool:
    """True if ``path`` does not exist or is an sphkit log (safe to replace)."""
    try:
        with path.open("r", encoding="utf-8", errors="replace") as fh:
            return fh.readline().startswith(HEADER)
    except FileNotFoundError:
        return True
    except OSError:
        return False


class RunLog:
    """Lines of one run's log (a no-op if the log path is someone else's file)."""

    def __init__(self, output: str | Path) -> None:
        self.path = log_path(output)
        self._fh: TextIO | None = None
        if not _owned(self.path):
            warnings.warn(f"not writing the run log {str(self.path)!r}: that file exists and "
                          "was not written by sphkit", RuntimeWarning, stacklevel=2)
            return
        try:
            self._fh = self.path.open("w", encoding="utf-8")
        except OSError as exc:
            warnings.warn(f"cannot write the run log {str(self.path)!r}: {exc}",
                          RuntimeWarning, stacklevel=2)
            return
        self._fh.write(f"{HEADER} (pid {os.getpid()} on {socket.gethostname()})\n")
        self._fh.flush()

    @property
    def active(self) -> bool:
        """Whether lines reach a file."""
        return self._fh is not None

    def line(self, text: str) -> None:
        """Append one line (UTC timestamp, then ``text``; continuation lines indented)."""
        if self._fh is None:
            return
        stamp = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
        body = str(text).rstrip("\n").replace("\n", "\n    ")
        try:
            self._fh.write(f"{stamp} {body}\n")
            self._fh.flush()
        except (OSError, ValueError):  # a full disk must not end the run: drop the log
            self._fh = None

    def start(self, config: Any, output: str | Path, plan_text: str | None = None,
              early_warnings: list[str] | None = None, command: str | None = None) -> None:
        """The opening lines: ``command`` (default: this process's command line), config,
        output, versions, plan, and the warnings emitted before the run started (config
        loading, assembly)."""
        if command is None:
            command = " ".join([Path(sys.argv[0]).name, *sys.argv[1:]])
        self.line(f"command: {command}")
        self.line(f"config: {config.source or '(built in memory)'}")
        self.line(f"output: {Path(output).resolve()}")
        self.line("versions: " + ", ".join(f"{k} {v}" for k, v in versions().items()))
        if plan_text:
            self.line("plan:\n" + plan_text)
        for w in early_warnings or []:
            self.warning(w)

    def warning(self, message: str) -> None:
        self.line(f"warning: {message}")

    def close(self, status: str) -> None:
        """The final status line, then close the file."""
        self.line(f"status: {status}")
        if self._fh is not None:
            with suppress(OSError):
                self._fh.close()
            self._fh = None


@contextmanager
def tap_warnings(sink: list[str] | None = None, log: RunLog | None = None
                 ) -> Iterator[list[str]]:
    """Record every warning shown inside the block as ``"Category: message"`` (into
    ``sink`` and ``log``) while still showing it as before."""
    seen = sink if sink is not None else []
    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
        text = f"{category.__name__}: {message}"
        seen.append(text)
        if log is not None:
            log.warning(text)
        shown(message, category, filename, lineno, file, line)

    warnings.showwarning = show
    try:
        yield seen
    finally:
        warnings.showwarning = shown


class CompileNotice:
    """Times numba's compilation inside the block and, if ``say`` is set, says when it
    starts (:data:`MESSAGE`) and, at :meth:`report`, how long it took; silent when every
    loop comes from numba's cache. Timed with numba's event API: the outermost
    ``numba:compile`` events (a cache miss: loading from the cache raises none), in wall
    seconds."""

    MESSAGE = ("compiling the pair loops (first run only: numba caches them for the next "
               "runs) ...")

    def __init__(self, say: Callable[[str], None] | None = None) -> None:
        self.say = say
        self.seconds = 0.0
        self._reported = False
        self.functions = 0
        self._depth = 0
        self._t0 = 0.0
        self._listener: Any = None

    def __enter__(self) -> CompileNotice:
        from numba.core import event

        notice = self

        class _Listener(event.Listener):
            def on_start(self, ev: Any) -> None:
                notice._start()

            def on_end(self, ev: Any) -> None:
                notice._end()

        self._listener = _Listener()
        event.register("numba:compile", self._listener)
        return self

    def _start(self) -> None:
        if self._depth == 0:
            if self.functions == 0 and self.say is not None:
                self.say(self.MESSAGE)
            self._t0 = _time.perf_counter()
            self.functions += 1
        self._depth += 1

    def _end(self) -> None:
        self._depth -= 1
        if self._depth == 0:
            self.seconds += _time.perf_counter() - self._t0

    def __exit__(self, *exc: object) -> None:
        from numba.core import event

        event.unregister("numba:compile", self._listener)

    def report(self) -> None:
        """Say (once) how long compiling took so far, if anything was compiled."""
        if self.functions and self.say is not None and not self._reported:
            self._reported = True
            self.say(f"compiled in {self.seconds:.1f} s")

    def summary(self) -> str:
        """One line for the log."""
        if not self.functions:
            return "compilation: none (every loop loaded from numba's cache)"
        return (f"compilation: {self.seconds:.2f} s wall compiling {self.functions} "
                "functions (cached for the next runs)")
