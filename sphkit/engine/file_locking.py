"""HDF5's file lock on a run file being written: whether a process holds it, and the warning
that readers are then locked out (sphkit turns the lock off in its processes, see
:mod:`sphkit`; docs/output.md has the measured behaviour)."""

from __future__ import annotations

import os
import warnings
from pathlib import Path


def hdf5_locks(path: str | Path) -> bool:
    """Whether a process holds an exclusive lock on ``path`` (HDF5's file lock, taken when
    it opens a file for writing with locking on): probed with a non-blocking shared
    ``flock`` on a new descriptor, released at once. False where ``flock`` is missing."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return False
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    except BlockingIOError:
        return True
    except OSError:
        return False
    finally:
        os.close(fd)


def warn_if_locked(path: str | Path) -> None:
    """Warn that readers cannot open ``path`` while it is written, if HDF5 locks it (HDF5
    was loaded before sphkit turned its lock off: see :mod:`sphkit`)."""
    if hdf5_locks(path):
        warnings.warn(
            f"HDF5 locks {str(path)!r} while this run writes it, so a reader cannot open it "
            "before the run ends unless the reader sets HDF5_USE_FILE_LOCKING=FALSE: netCDF4 "
            "or h5py was imported before sphkit, or HDF5_USE_FILE_LOCKING=TRUE is set "
            "(import sphkit first, or set HDF5_USE_FILE_LOCKING=FALSE before Python starts)",
            RuntimeWarning, stacklevel=2)
