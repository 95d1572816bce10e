"""Regenerate docs/validation/landslide.md and its figures: the Rzadkiewicz et al. (1997)
sand slide with four rheologies and with both schemes, the wave features at 0.4 s and 0.8 s,
a two-resolution check of the Carreau-Yasuda case, and the Heinrich (1992) rigid slide.

    python docs/scripts/landslide_validation.py [--quick] [--schemes wcsph isph_three_step]

About 30 minutes on 2 cores (--quick: coarser and shorter, for checking the script).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

import sphkit  # noqa: E402
from sphkit.engine.config import read_file  # noqa: E402
from sphkit.study.scoring import format_metrics  # noqa: E402
from sphkit.study.spec import study_from_dict  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
EX = ROOT / "examples"
OUT = ROOT / "docs" / "validation"


def wave_features(surface: np.ndarray, x: np.ndarray) -> dict[str, float]:
    """Trough (most negative elevation) and, ahead of it, the crest (largest elevation)."""
    ok = np.isfinite(surface)
    xs, eta = x[ok], surface[ok]
    k = int(np.argmin(eta))
    ahead = xs > xs[k]
    j = int(np.argmax(np.where(ahead, eta, -np.inf)))
    return {"trough": float(eta[k]), "x_trough": float(xs[k]), "crest": float(eta[j]),
            "x_crest": float(xs[j])}


def gauges(ds: xr.Dataset, i: int) -> np.ndarray:
    """x of the surface gauges of case i (a study may store them per case)."""
    x = ds["surface_x"]
    return x.isel(case=i).values if "case" in x.dims else x.values


def features_table(ds: xr.Dataset, label: str, times=(0.4, 0.8)) -> list[str]:
    rows = []
    for i, case in enumerate(ds.case.values):
        for t in times:
            k = int(np.argmin(np.abs(ds.probe_time.values - t)))
            eta = ds.surface.isel(case=i, probe_time=k).values
            f = wave_features(eta, gauges(ds, i))
            front = float(ds.sand_front.isel(case=i, probe_time=k))
            rows.append(f"| {label} | {case} | {t:.1f} | {f['trough']:.4f} | {f['x_trough']:.2f} "
                        f"| {f['crest']:.4f} | {f['x_crest']:.2f} | {front:.3f} |")
    return rows


def case_features(ds: xr.Dataset, times=(0.4, 0.8)) -> dict[float, dict[str, float]]:
    """Wave features and sand front of a single run at ``times``."""
    out = {}
    for t in times:
        k = int(np.argmin(np.abs(ds.probe_time.values - t)))
        f = wave_features(ds.surface.isel(probe_time=k).values, ds.surface_x.values)
        out[t] = {**f, "front": float(ds.sand_front.isel(probe_time=k))}
    return out


HEAD = ["| scheme | case | t (s) | trough (m) | trough x (m) | crest (m) | crest x (m) | "
        "sand front x (m) |", "|---|---|---|---|---|---|---|---|"]


def profile_plot(ds: xr.Dataset, name: str, title: str) -> str:
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for ax, t in zip(axes, (0.4, 0.8), strict=True):
        k = int(np.argmin(np.abs(ds.probe_time.values - t)))
        for i, case in enumerate(ds.case.values):
            ax.plot(gauges(ds, i), ds.surface.isel(case=i, probe_time=k).values,
                    label=str(case))
        ax.axhline(0.0, color="0.7", lw=0.8)
        ax.set(ylabel="elevation (m)", title=f"{title}, t = {t} s")
    axes[-1].set_xlabel("x from the shoreline (m)")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / name, dpi=110)
    plt.close(fig)
    return name


def heinrich(tmp: Path, quick: bool, scheme: str, table: dict) -> list[str]:
    over = {"scene.dx": 0.04, "scene.length": 3.0} if quick else {}
    ds = sphkit.run(EX / "heinrich.toml", output=tmp / f"heinrich_{scheme}.nc",
                    progress=False, overrides={**over, "scheme": table})
    t = ds.probe_time.values
    s = np.hypot(ds.prism_displacement_x.values, ds.prism_displacement_y.values)
    v = np.hypot(ds.prism_velocity_x.values, ds.prism_velocity_y.values)
    stop = float(t[np.flatnonzero(v > 0)[-1]]) if np.any(v > 0) else float("nan")
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 6))
    a.plot(t, s, label="displacement along the slope (m)")
    a.plot(t, v, label="speed (m/s)")
    a.set(xlabel="t (s)")
    a.legend()
    for tt in (0.5, 1.0, 2.0):
        k = int(np.argmin(np.abs(t - tt)))
        b.plot(ds.surface_x.values, ds.surface.isel(probe_time=k).values, label=f"t = {tt} s")
    b.set(xlabel="x from the shoreline (m)", ylabel="elevation (m)")
    b.legend()
    fig.tight_layout()
    fig.savefig(OUT / f"heinrich_{scheme}.png", dpi=110)
    plt.close(fig)
    k5 = int(np.argmin(np.abs(t - 0.5)))
    f5 = wave_features(ds.surface.isel(probe_time=k5).values, ds.surface_x.values)
    return [f"## Heinrich (1992) rigid slide with {scheme} (examples/heinrich.toml)", "",
            f"{ds.sizes['particle']} particles, {scheme} ({_settings(table)}), "
            f"{ds.attrs['steps']} steps in "
            f"{ds.attrs['wall_time']:.0f} s. The prism (250 kg per m) slides without friction "
            f"and stops at the foot after {s[-1]:.3f} m at t = {stop:.2f} s; its top speed is "
            f"{v.max():.3f} m/s. At t = 0.5 s the surface shows a trough of "
            f"{f5['trough']:.3f} m at x = {f5['x_trough']:.2f} m and a crest of "
            f"{f5['crest']:.3f} m at x = {f5['x_crest']:.2f} m. No digitised measurement is "
            "public, so the paper's r = 0.95 / RMSE = 0.0071 m cannot be recomputed here; the "
            "motion is checked against its own 1-DOF equation in tests/test_bodies.py and "
            "tests/test_isph_bodies.py.", "", f"![Heinrich, {scheme}](heinrich_{scheme}.png)",
            ""]


def _settings(table: dict) -> str:
    return ", ".join(f"{k} = {v}" for k, v in table.items() if k != "name")


def main() -> None:
    quick = "--quick" in sys.argv
    OUT.mkdir(parents=True, exist_ok=True)
    coarse = {"scene.dx": 0.05} if quick else {}
    lines = ["# Submarine landslides", "",
             "Generated by `python docs/scripts/landslide_validation.py`. Rzadkiewicz et al. "
             "(1997): sand triangle (legs 0.65 m, 1950 kg/m3) on a 45 degree slope in 1.6 m of "
             "water (examples/landslide.toml). The reference paper's Table 7 gives 800 kg/m3 "
             "for the sand, which is lighter than water and could not slide down: the "
             "experiment's 1950 kg/m3 is used. No digitised measurement is public, so the "
             "cases are compared with each other (statistics of eqs. 53-58 on the water level "
             "above the bed, against the Carreau-Yasuda case).", ""]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        wanted = sys.argv[sys.argv.index("--schemes") + 1:] if "--schemes" in sys.argv else [
            "isph_three_step", "wcsph"]
        tables = {"wcsph": {"name": "wcsph", "artificial_viscosity": 0.05, "delta": 0.1},
                  "isph_three_step": {"name": "isph_three_step", "artificial_viscosity": 0.05}}
        studies = [(name, EX / "landslide_rheologies.toml", {"scheme": tables[name]})
                   for name in wanted]
        table = [*HEAD]
        for scheme, path, over in studies:
            # the study varies the scheme table (one value); swap that value for this scheme's
            raw = read_file(path)
            raw["vary"]["scheme"] = [over["scheme"]]
            study = study_from_dict(raw, path.parent, path=path, overrides=coarse,
                                    output=tmp / f"rheo_{scheme}.nc")
            ds = sphkit.compare(study, progress=False)
            table += features_table(ds, scheme)
            png = profile_plot(ds, f"landslide_rheologies_{scheme}.png",
                               f"four sand rheologies, {scheme}")
            lines += [f"## Four rheologies with {scheme} (examples/landslide_rheologies.toml)",
                      "", "```", _metrics_text(ds), "```", "", f"![profiles]({png})", ""]
        lines += ["## Wave features", "",
                  "Trough: the lowest free surface; crest: the highest ahead of the trough; sand "
                  "front: the largest x reached by sand.", "", *table, ""]
        # two resolutions of the Carreau-Yasuda case, with each scheme
        conv = [*HEAD]
        spread = []
        for scheme, _, over in studies:
            feats = []
            for dx in ((0.05, 0.1) if quick else (0.04, 0.02)):
                ds = sphkit.run(EX / "landslide.toml", output=tmp / f"cy{scheme}{dx}.nc",
                                progress=False, overrides={"scene.dx": dx, "run.end_time": 0.8,
                                                           "scheme": over["scheme"]})
                feats.append(case_features(ds))
                ds = ds.expand_dims(case=[f"dx={dx}"])
                conv += features_table(ds, scheme)
            d = {key: max(abs(a[t][key] - b[t][key]) for t in a)
                 for a, b in [feats] for key in ("crest", "x_crest", "front", "trough")}
            spread.append(f"{scheme}: crest height within {d['crest']:.3f} m, crest position "
                          f"within {d['x_crest']:.2f} m, sand front within {d['front']:.3f} m, "
                          f"trough within {d['trough']:.3f} m")
        lines += ["## Carreau-Yasuda at two resolutions", "", *conv, "",
                  "Largest difference between the two resolutions over t = 0.4 and 0.8 s: "
                  + "; ".join(spread) + ". The trough converges least simply: near the "
                  "shoreline the water over the sand is only a few particles thick, and where a "
                  "gauge finds no water particle within dx of the surface its elevation comes "
                  "from a deeper particle.", ""]
        for scheme, _, over in studies:
            table = dict(over["scheme"])
            try:
                lines += heinrich(tmp, quick, scheme, table)
            except sphkit.SphkitError as exc:  # the page records a failed run
                lines += [f"## Heinrich (1992) rigid slide with {scheme}", "",
                          f"Failed: {exc}", ""]
    (OUT / "landslide.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {OUT / 'landslide.md'}")


def _metrics_text(ds: xr.Dataset) -> str:
    from sphkit.study.scoring import study_metrics

    return format_metrics(study_metrics(ds))


if __name__ == "__main__":
    main()
