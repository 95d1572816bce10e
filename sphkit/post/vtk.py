"""ParaView export: one VTK unstructured-grid file (.vtu) per frame and a .pvd collection
that lists them with their times (s), written with meshio (the ``vtk`` extra).

Each .vtu holds the particles of one frame as points (z = 0: sphkit runs are 2D) with one
vertex cell each, so ParaView draws them without a glyph filter. Point data: every particle
field of the run (float64, in the run's units), ``velocity`` as a 3-vector (u, v, 0) in
m s-1, and ``kind`` and ``material`` as integer codes whose names the .pvd records in a
comment. The frame times are in the .pvd (meshio's .vtu writer writes no field data).
Frames are read one at a time (:func:`sphkit.post.reader.iter_frames`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import xarray as xr

from sphkit.api.errors import SphkitError
from sphkit.api.particles import KIND_NAMES
from sphkit.engine.output_policy import check_new_files
from sphkit.post.reader import (
    check_fields,
    frame_indices,
    iter_frames,
    kind_codes,
    material_codes,
    open_run_lazy,
    particle_fields,
)

#: point-data names the export adds beside the run's own fields
DERIVED_POINT_DATA = ("velocity", "kind", "material")


def _meshio():
    try:
        import meshio
    except ImportError:
        raise SphkitError("sphkit export --vtk needs meshio: pip install 'sphkit[vtk]'"
                          ) from None
    return meshio


def exportable_fields(ds: xr.Dataset) -> list[str]:
    """Fields written as point data by default: every particle field but the positions."""
    return [f for f in particle_fields(ds) if f not in ("x", "y")]


def export_vtk(run: str | Path, directory: str | Path | None = None,
               times: Sequence[float] | None = None, fields: Sequence[str] | None = None,
               progress: Callable[[int, int], None] | None = None,
               overwrite: bool = False) -> Path:
    """Write ``<stem>_NNNN.vtu`` per frame and ``<stem>.pvd`` into ``directory`` (default
    ``<run stem>_vtk`` beside the run file) and return the .pvd's path.

    ``times`` (s) picks the frames nearest to them (default every frame); ``fields`` limits
    the point data to those particle fields (default all; ``velocity``, ``kind`` and
    ``material`` are always written). ``progress(done, total)`` is called after each frame.
    Bad ``times`` or ``fields`` raise :class:`sphkit.api.errors.ConfigError` before any file
    is written; so does a .pvd or .vtu of the export that exists already, unless
    ``overwrite`` (the overwrite policy of docs/output.md)."""
    meshio = _meshio()
    run = Path(run)
    ds = open_run_lazy(run)
    try:
        names = (exportable_fields(ds) if fields is None
                 else list(dict.fromkeys(check_fields(ds, fields, "--fields"))))
        frames = frame_indices(ds, times)
        out = Path(directory) if directory is not None else run.with_name(f"{run.stem}_vtk")
        targets = [out / f"{run.stem}.pvd"] + [out / f"{run.stem}_{k:04d}.vtu" for k in frames]
        check_new_files(targets, overwrite=overwrite, what="export file",
                        hint="pass --overwrite (export_vtk(..., overwrite=True))")
        out.mkdir(parents=True, exist_ok=True)
        kind = kind_codes(ds)
        material, material_names = material_codes(ds)
        n = ds.sizes["particle"]
        cells = [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))]
        read = sorted({"x", "y", "u", "v", *names} & set(particle_fields(ds)))
        entries: list[tuple[float, str]] = []
        for i, (k, t, arr) in enumerate(iter_frames(ds, frames, read)):
            points = np.column_stack([arr["x"], arr["y"], np.zeros(n)])
            data = {f: arr[f] for f in names}
            data["velocity"] = np.column_stack([arr["u"], arr["v"], np.zeros(n)])
            data["kind"] = kind
            data["material"] = material
            mesh = meshio.Mesh(points, cells, point_data=data)
            name = f"{run.stem}_{k:04d}.vtu"
            meshio.write(out / name, mesh, file_format="vtu")
            entries.append((t, name))
            if progress is not None:
                progress(i + 1, len(frames))
        pvd = out / f"{run.stem}.pvd"
        write_pvd(pvd, entries, legend=_legend(material_names))
        return pvd
    finally:
        ds.close()


def _legend(material_names: list[str]) -> str:
    kinds = ", ".join(f"{i} {k}" for i, k in enumerate(KIND_NAMES))
    mats = ", ".join(f"{i} {m}" for i, m in enumerate(material_names))
    return f" point data codes: kind: {kinds}; material: {mats} "


def write_pvd(path: str | Path, entries: Sequence[tuple[float, str]], legend: str = ""
              ) -> Path:
    """Write a ParaView collection file listing ``(time in s, file name)`` entries."""
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    if legend:
        root.append(ET.Comment(legend))
    coll = ET.SubElement(root, "Collection")
    for t, name in entries:
        ET.SubElement(coll, "DataSet", timestep=repr(float(t)), group="", part="0",
                      file=name)
    ET.indent(root)
    path = Path(path)
    ET.ElementTree(root).write(path, xml_declaration=True, encoding="utf-8")
    return path


def read_pvd(path: str | Path) -> list[tuple[float, str]]:
    """``(time in s, file name)`` of each data set of a .pvd collection, in file order."""
    root = ET.parse(path).getroot()
    return [(float(d.get("timestep", "nan")), str(d.get("file")))
            for d in root.iter("DataSet")]
