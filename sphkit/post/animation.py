"""Animations of a run: every frame (or those chosen) drawn by
:class:`sphkit.post.snapshots.ParticleFigure` and encoded as mp4 through ffmpeg where
``shutil.which("ffmpeg")`` finds it, else as a gif through matplotlib's PillowWriter.
Particle data is read one frame at a time; a progress bar (tqdm if installed, else a plain
counter on stderr) counts the frames.

The gif writer keeps each rendered image (width x height x 4 bytes) until it writes the
file; the mp4 writer streams them to ffmpeg.
"""

from __future__ import annotations

import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sphkit.api.errors import ConfigError, SphkitError
from sphkit.post.reader import (
    SPEED,
    check_dpi,
    check_fields,
    frame_indices,
    iter_frames,
    open_run_lazy,
)
from sphkit.post.snapshots import ParticleFigure, scan

FORMATS = (".mp4", ".gif")


class _Counter:
    """A plain progress counter for when tqdm is not installed."""

    def __init__(self, total: int, desc: str) -> None:
        self.total, self.n, self.desc = total, 0, desc

    def update(self, k: int = 1) -> None:
        self.n += k
        print(f"\r{self.desc}: frame {self.n}/{self.total}", end="", file=sys.stderr)

    def close(self) -> None:
        print(file=sys.stderr)


class _Silent:
    def update(self, k: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def progress_bar(total: int, desc: str, enabled: bool = True) -> Any:
    """A tqdm bar of ``total`` frames, a plain counter without tqdm, nothing if disabled."""
    if not enabled:
        return _Silent()
    try:
        from tqdm import tqdm
    except ImportError:
        return _Counter(total, desc)
    return tqdm(total=total, desc=desc, unit="frame")


def _writer(suffix: str, fps: float) -> Any:
    try:
        from matplotlib import animation
    except ImportError:
        raise SphkitError("animations need matplotlib: pip install 'sphkit[plot]'") from None
    if suffix == ".mp4":
        if shutil.which("ffmpeg") is None:
            raise ConfigError("an mp4 animation needs ffmpeg on the PATH, which was not "
                              "found; ask for a .gif instead (or install ffmpeg)")
        return animation.FFMpegWriter(fps=fps, codec="libx264",
                                      extra_args=["-pix_fmt", "yuv420p"])
    try:
        import PIL  # noqa: F401
    except ImportError:
        raise SphkitError("a gif animation needs pillow (installed with matplotlib)"
                          ) from None
    return animation.PillowWriter(fps=fps)


def default_animation(run: str | Path) -> Path:
    """``<run stem>.mp4`` beside the run if ffmpeg is on the PATH, else ``<run stem>.gif``."""
    run = Path(run)
    return run.with_suffix(".mp4" if shutil.which("ffmpeg") else ".gif")


def animate(run: str | Path, field: str = SPEED, output: str | Path | None = None,
            times: Sequence[float] | None = None, fps: float = 10, dpi: float = 100,
            progress: bool = True) -> Path:
    """Write an animation of the run's frames (those nearest to ``times`` in s, default
    every frame) coloured by ``field``, to ``output`` (.mp4 or .gif; default
    :func:`default_animation`), at ``fps`` frames per second; return its path."""
    run = Path(run)
    out = Path(output) if output is not None else default_animation(run)
    if out.suffix not in FORMATS:
        raise ConfigError(f"animation file {str(out)!r}: the suffix must be one of "
                          f"{', '.join(FORMATS)}; got {out.suffix!r}")
    if not fps > 0:
        raise ConfigError(f"--fps {fps}: must be a positive number of frames per second")
    ds = open_run_lazy(run)
    try:
        (field,) = check_fields(ds, [field], "--field", derived=[SPEED])
        dpi = check_dpi(dpi)
        frames = frame_indices(ds, times)
        writer = _writer(out.suffix, fps)
        pic = ParticleFigure(ds, field, scan(ds, frames, field), dpi=dpi)
        out.parent.mkdir(parents=True, exist_ok=True)
        bar = progress_bar(len(frames), f"animating {run.name}", progress)
        try:
            with writer.saving(pic.fig, str(out), dpi):
                for _, t, arr in iter_frames(ds, frames, sorted({"x", "y", field})):
                    pic.update(arr, t)
                    writer.grab_frame()
                    bar.update(1)
        finally:
            bar.close()
        return out
    finally:
        ds.close()
