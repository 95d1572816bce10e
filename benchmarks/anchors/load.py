"""The load on the machine during a timed window, from /proc/stat and the process's rusage.

Standard library only: the PySPH worker imports it from PySPH's own venv.

``other_cores`` is the CPU that *other* processes used while the window ran, in cores: the
machine's busy CPU seconds over the window (all cores, from the ``cpu`` line of /proc/stat)
minus the window's own CPU seconds (user + system of every thread of this process, from
``getrusage``), over the window's wall seconds. 0 on an idle machine; 1.0 means another
process held a whole core throughout.
"""

from __future__ import annotations

import os
import resource
import time
from dataclasses import dataclass


def busy_seconds(cpu_line: str, ticks_per_s: float) -> float:
    """Busy CPU seconds (all cores) from the aggregate ``cpu`` line of /proc/stat: user,
    nice, system, irq, softirq and steal (idle and iowait left out; guest time is already
    inside user)."""
    fields = cpu_line.split()
    if not fields or fields[0] != "cpu":
        raise ValueError(f"not the aggregate cpu line of /proc/stat: {cpu_line!r}")
    v = [int(x) for x in fields[1:9]]
    v += [0] * (8 - len(v))
    user, nice, system, idle, iowait, irq, softirq, steal = v
    return (user + nice + system + irq + softirq + steal) / ticks_per_s


def read_busy_seconds(path: str = "/proc/stat") -> float:
    """The machine's busy CPU seconds so far (:func:`busy_seconds` of the file's first line)."""
    with open(path) as f:
        return busy_seconds(f.readline(), os.sysconf("SC_CLK_TCK"))


def own_cpu_seconds() -> float:
    """User + system CPU seconds of this process, all its threads (getrusage)."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def other_cores(busy_s: float, own_cpu_s: float, wall_s: float) -> float:
    """Cores used by other processes over a window: (machine busy - own CPU) / wall, at
    least 0 (the two counters tick at different resolutions: 10 ms for /proc/stat)."""
    if wall_s <= 0:
        raise ValueError(f"wall time {wall_s} s: a window must last a positive time")
    return max(0.0, busy_s - own_cpu_s) / wall_s


@dataclass
class Window:
    """A timed window: wall seconds, own CPU seconds, machine busy seconds and the cores
    other processes used (:func:`other_cores`)."""

    wall_s: float
    cpu_s: float
    busy_s: float

    @property
    def other_cores(self) -> float:
        return other_cores(self.busy_s, self.cpu_s, self.wall_s)

    def as_dict(self) -> dict[str, float]:
        return {"wall_s": self.wall_s, "cpu_s": self.cpu_s, "machine_busy_s": self.busy_s,
                "other_cores": self.other_cores,
                "cpu_per_wall": self.cpu_s / self.wall_s if self.wall_s > 0 else 0.0}


class Timed:
    """``with Timed() as w: ...``, then ``w.window``: the load accounting of the block."""

    def __enter__(self) -> Timed:
        self._busy = read_busy_seconds()
        self._cpu = own_cpu_seconds()
        self._t = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        wall = time.perf_counter() - self._t
        cpu = own_cpu_seconds() - self._cpu
        self.window = Window(wall_s=wall, cpu_s=cpu, busy_s=read_busy_seconds() - self._busy)


def machine() -> dict[str, object]:
    """CPU model (/proc/cpuinfo), logical cores and the 1-minute load average now."""
    model = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"cpu": model, "cores": os.cpu_count(), "loadavg_1min": os.getloadavg()[0]}
