"""Comparisons of runs with the shipped reference data (used by tests, examples, docs)."""

from __future__ import annotations

import numpy as np
import xarray as xr

from sphkit.reference import data, metrics

KO = "dambreak_front_KO1996_experiment_pysph"
MM = "dambreak_front_MM1952_n2-2_a2.25in_pysph"


def dam_break_front(ds: xr.Dataset, g: float = 9.81) -> tuple[np.ndarray, np.ndarray]:
    """Surge front of a dam-break run in Koshizuka-Oka variables: T = t sqrt(2g/L), Z = z/L,
    with L the initial column width as laid out (the front at t = 0)."""
    z = ds["front"].values
    L = float(z[0])
    return ds["probe_time"].values * np.sqrt(2 * g / L), z / L


def front_statistics(ds: xr.Dataset, reference: str = KO, t_max: float = 3.0,
                     g: float = 9.81) -> dict[str, float]:
    """Metrics of the computed front against a shipped experiment, at the experiment's
    times up to ``t_max`` (T = t sqrt(2g/L)); the run is interpolated to those times."""
    ref = data.load(reference)
    names = ref.dtype.names
    t_ref, z_ref = ref[names[0]], ref[names[1]]
    keep = t_ref <= t_max + 1e-12
    T, Z = dam_break_front(ds, g)
    if T[-1] < t_ref[keep][-1]:
        raise ValueError(f"run ends at T = {T[-1]:.3g}, before the last reference time "
                         f"{t_ref[keep][-1]:.3g}")
    return metrics.all_metrics(z_ref[keep], np.interp(t_ref[keep], T, Z))
