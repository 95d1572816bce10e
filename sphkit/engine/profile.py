"""Where the time of a run goes: one clock that the runner and the scheme's stages mark.

A :class:`StageProfile` attributes wall time to named sections by marks, not by nesting:
:meth:`StageProfile.enter` ends the section in progress (adding the time since it was
entered) and starts the next. The runner marks its own sections (time step, state check,
probes, output, health checks, progress bar); a scheme marks its stages with
:meth:`sphkit.api.plugins.Scheme.ran`, by the names its ``stages()`` declares (a part may
follow, e.g. ``pressure Poisson equation: solve``). So no scheme writes a timer, and the
cost is one ``perf_counter`` call per mark: a few per step, never one inside a pair loop.
With profiling off (the default) a mark is one ``is not None`` test.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable

#: the runner's own sections, in the order a run meets them
STARTUP = "start-up (initialise, first frame)"
TIME_STEP = "time step"
STEP_START = "scheme step (before its first stage)"
STATE_CHECK = "state check"
PROBES = "probes"
OUTPUT = "output"
HEALTH = "health checks"
PROGRESS = "progress bar"
ENGINE_SECTIONS = (STARTUP, TIME_STEP, STEP_START, STATE_CHECK, PROBES, OUTPUT, HEALTH, PROGRESS)


class StageProfile:
    """Wall seconds and entries per section; ``clock`` returns seconds (a fake in tests)."""

    def __init__(self, clock: Callable[[], float] = time.perf_counter) -> None:
        self.clock = clock
        self.seconds: dict[str, float] = {}
        self.entries: dict[str, int] = {}
        self._current: str | None = None
        self._since = 0.0
        #: what the runner made of it at the end of the run (:meth:`as_dict`), else None
        self.summary: dict | None = None

    def enter(self, name: str) -> None:
        """End the section in progress (if any) and start ``name``."""
        now = self.clock()
        if self._current is not None:
            self.seconds[self._current] = (self.seconds.get(self._current, 0.0)
                                           + now - self._since)
        self._current = name
        self._since = now
        self.entries[name] = self.entries.get(name, 0) + 1

    def stop(self) -> None:
        """End the section in progress; the next :meth:`enter` starts counting again."""
        if self._current is None:
            return
        now = self.clock()
        self.seconds[self._current] = self.seconds.get(self._current, 0.0) + now - self._since
        self._current = None

    @property
    def total(self) -> float:
        """Seconds in all sections (s)."""
        return sum(self.seconds.values())

    def as_dict(self, steps: int = 0, extra: dict[str, float] | None = None) -> dict:
        """``{"sections": [{name, by, seconds, share, entries, ms_per_step}], "total_s",
        "steps", **extra}``, sections by decreasing time; ``by`` is "engine" for the
        runner's sections and "scheme" for the scheme's stages."""
        total = self.total
        rows = []
        for name, sec in sorted(self.seconds.items(), key=lambda kv: -kv[1]):
            rows.append({"name": name, "by": "engine" if name in ENGINE_SECTIONS else "scheme",
                         "seconds": sec, "share": sec / total if total > 0 else 0.0,
                         "entries": self.entries.get(name, 0),
                         "ms_per_step": 1e3 * sec / steps if steps else None})
        return {"sections": rows, "total_s": total, "steps": steps, **(extra or {})}

    def to_json(self, steps: int = 0, extra: dict[str, float] | None = None) -> str:
        return json.dumps(self.as_dict(steps, extra))


def format_profile(data: dict) -> str:
    """The table ``sphkit run --profile`` prints, from :meth:`StageProfile.as_dict` (or the
    ``profile`` attribute of a run file, read with ``json.loads``)."""
    steps = data.get("steps") or 0
    lines = [f"where the time went: {data['total_s']:.3f} s in {steps} steps "
             "(wall time by section; the first step includes loading compiled code)",
             f"  {'section':<44} {'by':<6} {'s':>9} {'share':>6} {'ms/step':>8} {'entries':>8}"]
    for r in data["sections"]:
        per = f"{r['ms_per_step']:8.3f}" if r.get("ms_per_step") is not None else f"{'':>8}"
        lines.append(f"  {r['name']:<44} {r['by']:<6} {r['seconds']:9.3f} "
                     f"{100 * r['share']:5.1f}% {per} {r['entries']:>8}")
    if "neighbor_builds" in data:
        lines.append(f"  neighbour list rebuilt {data['neighbor_builds']} times "
                     f"({data.get('neighbor_build_s', 0.0):.3f} s of the sections that called "
                     f"it), every {data.get('steps_per_build', float('nan')):.1f} steps")
    return "\n".join(lines)
