"""What sphkit may write over, and who may write a path: the overwrite policy and the lock.

The policy (docs/output.md): an existing output is refused unless the user asks
(``--overwrite`` or ``run.overwrite = true``); a run never writes over its own config, nor
over an existing file sphkit did not write (checked from the netCDF attributes sphkit writes),
not even with overwrite. A study's dataset follows the same rules.

The lock is a file ``<output>.lock`` beside the output, created with ``O_EXCL`` and holding
the pid, host and start time of the run that writes the path; it is removed when the run
ends. A second run on the same path is refused and told which run holds it; a lock left by
a dead process on this host (a run killed with SIGKILL) is taken over with a warning.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import warnings
from datetime import UTC, datetime
from pathlib import Path
from typing import Literal

from sphkit.api.errors import OutputError

Kind = Literal["run", "study"]

#: how each kind of file says it came from sphkit (global attributes of the netCDF file)
_MARKS: dict[str, tuple[str, ...]] = {"run": ("sphkit_version", "config"),
                                      "study": ("sphkit_version", "study")}
_HINT = {"run": "pass --overwrite (sphkit run) or set run.overwrite = true",
         "study": "pass --overwrite (sphkit compare) or overwrite=True (sphkit.compare)"}


def lock_path(output: str | Path) -> Path:
    """The lock file of ``output``: ``<output>.lock`` in the same directory."""
    p = Path(output)
    return p.with_name(p.name + ".lock")


def sphkit_kind(path: str | Path) -> str | None:
    """``"run"`` or ``"study"`` if ``path`` is a netCDF file sphkit wrote, else None (a file
    of another kind, an unreadable or damaged file)."""
    try:
        import netCDF4

        with netCDF4.Dataset(path, "r") as nc:
            names = set(nc.ncattrs())
    except (OSError, RuntimeError, ValueError):
        return None
    for kind, marks in _MARKS.items():
        if all(m in names for m in marks):
            return kind
    return None


def check_output(path: str | Path, *, kind: Kind = "run", overwrite: bool = False,
                 protect: tuple[str | Path | None, ...] = ()) -> Path:
    """Refuse ``path`` as the output of a ``kind`` ("run" or "study") unless it is new, or
    an sphkit file of that kind and ``overwrite`` is set. ``protect`` lists files that are
    never written over (the config or study file). Raises OutputError naming the file, why
    and how to proceed; returns the path."""
    p = Path(path)
    OutputLock(p).check()
    for keep in protect:
        if keep is None:
            continue
        k = Path(keep)
        if p.resolve() == k.resolve() or (p.exists() and k.exists() and p.samefile(k)):
            raise OutputError(f"output {str(p)!r} is the {kind}'s own config file {str(k)!r}: "
                              "sphkit never writes over it (give a .nc path with -o or "
                              "run.output)")
    if not p.exists() and not p.is_symlink():
        _check_directory(p)
        return p
    if p.is_dir():
        raise OutputError(f"output {str(p)!r} is a directory; give a file path ending in .nc")
    found = sphkit_kind(p)
    if found != kind:
        what = (f"an sphkit {found} file, not a {kind} file" if found else
                "not a netCDF file written by sphkit (or it cannot be read)")
        raise OutputError(f"output {str(p)!r} exists and is {what}: sphkit does not write over "
                          "it, even with overwrite; choose another path, or move or delete the "
                          "file yourself")
    if not overwrite:
        raise OutputError(f"output {str(p)!r} exists (an sphkit {kind} file): to replace it, "
                          f"{_HINT[kind]}; or choose another path")
    return p


def check_new_files(paths: list[Path], *, overwrite: bool, what: str, hint: str) -> None:
    """Refuse to write ``paths`` (files an export derives from a run) where one exists,
    unless ``overwrite``: an OutputError naming the first and how many, with ``hint`` (how
    to ask for the overwrite). A directory in their place is refused even with overwrite."""
    existing = [p for p in paths if p.exists() or p.is_symlink()]
    for p in existing:
        if p.is_dir():
            raise OutputError(f"{what} {str(p)!r} is a directory; sphkit does not replace it")
    if existing and not overwrite:
        more = f" and {len(existing) - 1} more" if len(existing) > 1 else ""
        raise OutputError(f"{what} {str(existing[0])!r}{more} exist(s): to replace them, "
                          f"{hint}; or choose another directory")


def _check_directory(p: Path) -> None:
    """OutputError if the directory of a new output cannot be made or written."""
    anc = p.absolute().parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise OutputError(f"output {str(p)!r} cannot be written: its directory cannot be made "
                          f"({str(anc)!r} is a file)")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise OutputError(f"output {str(p)!r} cannot be written: directory {str(anc)!r} is "
                          "not writable")


def _alive(pid: int) -> bool:
    """Whether a process with this pid exists on this host."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


class OutputLock:
    """The lock of one output path (a context manager): ``acquire`` creates
    ``<output>.lock`` with O_EXCL or raises OutputError naming the run that holds it;
    ``release`` removes it (only if it is still ours)."""

    def __init__(self, output: str | Path, what: str = "sphkit run") -> None:
        self.output = Path(output)
        self.path = lock_path(output)
        self.what = what
        self.held = False
        self._stamp = ""

    def _create(self) -> bool:
        try:
            fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            return False
        except OSError as exc:  # a read-only directory, a missing permission
            raise OutputError(f"output {str(self.output)!r} cannot be written: creating its "
                              f"lock file {str(self.path)!r} failed ({exc.strerror})") from None
        info = {"pid": os.getpid(), "host": socket.gethostname(),
                "start": datetime.now(UTC).isoformat(timespec="seconds"),
                "what": self.what, "output": str(self.output.resolve())}
        self._stamp = json.dumps(info, sort_keys=True)
        with os.fdopen(fd, "w") as f:
            f.write(self._stamp + "\n")
        return True

    def _holder(self) -> dict | None:
        try:
            return json.loads(self.path.read_text())
        except (OSError, ValueError):
            return None

    def _refusal(self, info: dict | None) -> OutputError:
        if info is None:
            return OutputError(
                f"output {str(self.output)!r} is locked by {str(self.path)!r}, which cannot "
                "be read; if no sphkit run is writing this path, delete the lock file")
        return OutputError(
            f"output {str(self.output)!r} is being written by another {info.get('what', 'run')}"
            f" (pid {info.get('pid')} on host {info.get('host')}, started {info.get('start')}; "
            f"lock file {str(self.path)!r}): wait for it to finish or choose another path; if "
            "that run is gone, delete the lock file")

    def _stale(self, info: dict) -> bool:
        """A lock of a process that no longer exists on this host."""
        pid = info.get("pid")
        return (info.get("host") == socket.gethostname() and isinstance(pid, int) and pid > 0
                and not _alive(pid))

    def check(self) -> None:
        """OutputError if another live run holds the lock (without taking it): a lock of
        this process or a stale one passes (``acquire`` takes a stale one over)."""
        if not self.path.exists():
            return
        info = self._holder()
        if info is not None and (self._stale(info) or (
                info.get("pid") == os.getpid() and info.get("host") == socket.gethostname())):
            return
        if info is None and not self.path.exists():
            return
        raise self._refusal(info)

    def acquire(self) -> OutputLock:
        """Take the lock (a stale one of a dead pid on this host is taken over with a
        RuntimeWarning); OutputError if another live run holds it."""
        try:
            self.output.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"output {str(self.output)!r} cannot be written: its directory "
                              f"cannot be made ({exc.strerror})") from None
        for _ in range(2):
            if self._create():
                self.held = True
                return self
            info = self._holder()
            if info is not None and self._stale(info):
                warnings.warn(f"taking over the stale lock {str(self.path)!r} of a run that "
                              f"no longer exists (pid {info['pid']}, started "
                              f"{info.get('start')}); its file {str(self.output)!r} keeps its "
                              "complete frames", RuntimeWarning, stacklevel=3)
                with contextlib.suppress(FileNotFoundError):
                    self.path.unlink()
                continue
            raise self._refusal(info)
        raise OutputError(f"could not take the lock {str(self.path)!r} of {str(self.output)!r}"
                          " (another run took it at the same time)")

    def release(self) -> None:
        """Remove the lock file if this object holds it."""
        if not self.held:
            return
        self.held = False
        try:
            if self.path.read_text().strip() == self._stamp:
                self.path.unlink()
        except OSError:
            pass

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


__all__ = ["OutputLock", "check_output", "lock_path", "sphkit_kind"]
