"""Particle snapshots of a run (matplotlib, the ``plot`` extra): the particles of chosen
frames, fluid and body particles coloured by a field, wall particles grey, equal aspect, a
colour bar with the field's units. Each frame is read alone
(:func:`sphkit.post.reader.iter_frames`); the colour range is shared by every frame drawn.

:class:`ParticleFigure` is the drawing itself, reused frame after frame by
:mod:`sphkit.post.animation`.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from sphkit.api.errors import SphkitError
from sphkit.api.particles import KIND_NAMES
from sphkit.post.reader import (
    SPEED,
    check_dpi,
    check_fields,
    default_frames,
    field_label,
    field_units,
    frame_indices,
    iter_frames,
    kind_codes,
    open_run_lazy,
)

WALL_GREY = "0.62"
#: figure width in inches (WIDE_IN for domains more than about three times wider than
#: tall); the height follows the domain's aspect ratio
WIDTH_IN, WIDE_IN = 6.4, 9.6


def colour_fields(ds: xr.Dataset) -> list[str]:
    """The fields a snapshot can be coloured by: ``speed`` (|velocity|, derived) and every
    per-particle variable of the run."""
    from sphkit.post.reader import particle_fields

    return [SPEED, *particle_fields(ds)]


@dataclass
class Extent:
    """The region drawn (m) and the colour range (field units) over a set of frames."""

    xlim: tuple[float, float]
    ylim: tuple[float, float]
    clim: tuple[float, float]


def scan(ds: xr.Dataset, frames: Sequence[int], field: str) -> Extent:
    """Bounding box of every particle and the colour range of the non-wall particles over
    ``frames``, read one frame at a time."""
    wall = kind_codes(ds) == KIND_NAMES.index("wall")
    x0 = y0 = c0 = np.inf
    x1 = y1 = c1 = -np.inf
    for _, _, arr in iter_frames(ds, frames, sorted({"x", "y", field})):
        x, y, c = arr["x"], arr["y"], arr[field]
        x0, x1 = min(x0, np.nanmin(x)), max(x1, np.nanmax(x))
        y0, y1 = min(y0, np.nanmin(y)), max(y1, np.nanmax(y))
        cc = c[~wall & np.isfinite(c)]
        if cc.size:
            c0, c1 = min(c0, float(cc.min())), max(c1, float(cc.max()))
    if not np.isfinite(c0):
        c0, c1 = 0.0, 1.0
    if c1 <= c0:
        pad = max(abs(c0) * 1e-3, 1e-12)
        c0, c1 = c0 - pad, c1 + pad
    dx = float(ds.attrs.get("dx", 0.0))
    return Extent((float(x0 - dx), float(x1 + dx)), (float(y0 - dx), float(y1 + dx)),
                  (float(c0), float(c1)))


def _figure(**kw: Any) -> Any:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise SphkitError("particle snapshots need matplotlib: pip install 'sphkit[plot]'"
                          ) from None
    fig = Figure(**kw)
    FigureCanvasAgg(fig)
    return fig


class ParticleFigure:
    """One figure of particles, redrawn in place for each frame (no pyplot state).

    ``update(arrays, t)`` moves the particles to the frame's positions (m) and recolours
    them by ``field``; walls are drawn grey, markers sized to the initial spacing ``dx``."""

    def __init__(self, ds: xr.Dataset, field: str, extent: Extent, dpi: float = 100) -> None:
        self.field = field
        self.wall = kind_codes(ds) == KIND_NAMES.index("wall")
        (x0, x1), (y0, y1) = extent.xlim, extent.ylim
        aspect = (y1 - y0) / max(x1 - x0, 1e-300)
        width = WIDTH_IN if aspect >= 0.35 else WIDE_IN
        height = float(np.clip(0.8 * width * aspect + 0.9, 2.2, 9.0))
        self.fig = fig = _figure(figsize=(width, height), dpi=dpi, layout="constrained")
        ax = self.ax = fig.add_subplot()
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.ticklabel_format(style="sci", scilimits=(-2, 3), useMathText=True)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        self.walls = ax.scatter([], [], s=1, c=WALL_GREY, linewidths=0, label="wall")
        self.parts = ax.scatter([], [], s=1, c=[], cmap="viridis", vmin=extent.clim[0],
                                vmax=extent.clim[1], linewidths=0)
        units = field_units(ds, field)
        label = field_label(ds, field) + (f" ({units})" if units else "")
        fig.colorbar(self.parts, ax=ax, label=label, shrink=0.9)
        self.scene = _scene_name(ds)
        fig.canvas.draw()  # lay out once, so the marker size matches the axes' final scale
        box = ax.get_window_extent()
        points_per_m = box.width / dpi * 72.0 / (x1 - x0)
        size = (float(ds.attrs.get("dx", 0.0)) * points_per_m) ** 2
        self.walls.set_sizes([max(size, 0.05)])
        self.parts.set_sizes([max(size, 0.05)])

    def update(self, arrays: dict[str, np.ndarray], t: float) -> None:
        """Draw one frame: positions ``x``, ``y`` (m) and the colour field of ``arrays``."""
        xy = np.column_stack([arrays["x"], arrays["y"]])
        self.walls.set_offsets(xy[self.wall])
        self.parts.set_offsets(xy[~self.wall])
        self.parts.set_array(arrays[self.field][~self.wall])
        self.ax.set_title(f"{self.scene}   t = {t:.4g} s")

    def save(self, path: str | Path) -> Path:
        """Save the current frame as PNG."""
        self.fig.savefig(path, format="png")
        return Path(path)


def _scene_name(ds: xr.Dataset) -> str:
    try:
        return str(json.loads(ds.attrs["config"])["scene"]["name"])
    except (KeyError, ValueError, TypeError):
        return ""


def plot_snapshots(run: str | Path, field: str = SPEED, times: Sequence[float] | None = None,
                   directory: str | Path | None = None, dpi: float = 100,
                   stem: str | None = None) -> list[Path]:
    """Write one PNG per chosen frame, ``<stem>_<field>_NNNN.png`` (NNNN the frame index),
    and return their paths.

    ``field`` colours fluid and body particles (default ``speed``, |velocity| in m s-1);
    ``times`` (s) picks the nearest frames (default the first, middle and last);
    ``directory`` defaults to the run file's. An unknown field or a time outside the run
    raises :class:`sphkit.api.errors.ConfigError` before anything is drawn."""
    run = Path(run)
    ds = open_run_lazy(run)
    try:
        (field,) = check_fields(ds, [field], "--field", derived=[SPEED])
        dpi = check_dpi(dpi)
        frames = default_frames(ds) if times is None else frame_indices(ds, times)
        out = Path(directory) if directory is not None else run.parent
        out.mkdir(parents=True, exist_ok=True)
        stem = stem or run.stem
        pic = ParticleFigure(ds, field, scan(ds, frames, field), dpi=dpi)
        files = []
        for k, t, arr in iter_frames(ds, frames, sorted({"x", "y", field})):
            pic.update(arr, t)
            files.append(pic.save(out / f"{stem}_{field}_{k:04d}.png"))
        return files
    finally:
        ds.close()
