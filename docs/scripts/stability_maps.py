"""Regenerate docs/stability.md, its maps (docs/stability/*.png) and docs/stability/limits.json:
the stability limits of both built-in schemes (wcsph: scheme.cfl; isph_three_step:
scheme.alpha) on the dam break, Taylor-Green, Poiseuille and the Carreau-Yasuda landslide,
each at two coarse resolutions and a short end time, found by `sphkit stability`'s bisection
with the default health checks as the judge.

    python docs/scripts/stability_maps.py [--quick] [--processes N] [--only NAME ...]

Each map's figures are kept in docs/stability/<name>.json as it finishes; the page and
limits.json are assembled from those files once every map has one, so --only NAME reruns
one map and rewrites the page. --quick: one resolution per map and a wide tolerance, into a
temporary directory (a smoke test of the script, not the page's figures). The limits are
those of the settings on the page, not general limits.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sphkit.study.stability import make_spec, plot_stability, stability_map

ROOT = Path(__file__).resolve().parents[2]
EX = ROOT / "examples"
DOCS = ROOT / "docs"
OUT = DOCS / "stability"
L = 0.146  # dam-break column width, m

# the isph_three_step tables the validation pages use for these scenes
ISPH_LANDSLIDE = {"name": "isph_three_step", "artificial_viscosity": 0.05,
                  "density_relaxation": 0.0}


@dataclass
class Case:
    """One map: a scene and scheme, the knob's range, the resolutions (scene.dx, m) and the
    settings every probe shares."""

    name: str
    title: str
    example: str
    scheme: str
    knob: str
    lo: float
    hi: float
    dx: list[float]
    labels: list[str]
    overrides: dict[str, Any] = field(default_factory=dict)


def _cases() -> list[Case]:
    db = {"run.end_time": 0.25, "run.output_interval": 0.02, "run.probe_interval": 0.02}
    tg = {"run.end_time": 0.5, "run.output_interval": 0.05, "run.probe_interval": 0.05}
    po = {"run.end_time": 2.0e-3, "run.output_interval": 2.5e-4, "run.probe_interval": 2.5e-4}
    ls = {"run.end_time": 0.2, "run.output_interval": 0.05, "run.probe_interval": 0.05}
    return [
        Case("dam_break_wcsph", "dam break", "dam_break.toml", "wcsph", "scheme.cfl",
             0.2, 1.0, [L / 6, L / 8], ["L/6", "L/8"], db),
        Case("dam_break_isph", "dam break", "dam_break_isph.toml", "isph_three_step",
             "scheme.alpha", 0.1, 0.99, [L / 6, L / 8], ["L/6", "L/8"], db),
        Case("taylor_green_wcsph", "Taylor-Green", "taylor_green.toml", "wcsph",
             "scheme.cfl", 0.05, 1.0, [0.1, 0.05], ["10 x 10", "20 x 20"], tg),
        Case("taylor_green_isph", "Taylor-Green", "taylor_green.toml", "isph_three_step",
             "scheme.alpha", 0.1, 0.99, [0.1, 0.05], ["10 x 10", "20 x 20"],
             {**tg, "scheme": {"name": "isph_three_step"}}),
        Case("poiseuille_wcsph", "Poiseuille", "poiseuille.toml", "wcsph", "scheme.cfl",
             0.05, 1.0, [1.0e-4, 6.6666667e-5], ["10 rows", "15 rows"], po),
        # isph_three_step's viscous step limit alpha h^2 rho / mu is ~7x wcsph's: the map
        # runs one viscous time at 8 and 10 rows
        Case("poiseuille_isph", "Poiseuille", "poiseuille.toml", "isph_three_step",
             "scheme.alpha", 0.1, 0.99, [1.25e-4, 1.0e-4], ["8 rows", "10 rows"],
             {**po, "run.end_time": 1.0e-3, "scheme": {"name": "isph_three_step"}}),
        Case("landslide_wcsph", "Carreau-Yasuda landslide", "landslide.toml", "wcsph",
             "scheme.cfl", 0.2, 1.0, [0.1, 0.06], ["dx 0.1 m", "dx 0.06 m"], ls),
        Case("landslide_isph", "Carreau-Yasuda landslide", "landslide.toml",
             "isph_three_step", "scheme.alpha", 0.1, 0.99, [0.1, 0.06],
             ["dx 0.1 m", "dx 0.06 m"], {**ls, "scheme": ISPH_LANDSLIDE}),
    ]


def _num(v: float) -> str:
    return "-" if not np.isfinite(v) else f"{v:.3g}"


def _check(ds: Any, r: int) -> str:
    if str(ds["flag_check"].values[r]) == "config error":
        return f"not mapped: {ds['flag_status'].values[r]}"
    if not np.isfinite(ds["first_flagged"].values[r]):
        return "none in the range"
    check = str(ds["flag_check"].values[r])
    value, bound = float(ds["flag_value"].values[r]), float(ds["flag_bound"].values[r])
    if math.isfinite(value) and math.isfinite(bound):
        return f"{check} ({value:.3g} > {bound:.3g})"
    return check


def run_case(case: Case, tmp: Path, tol: float, processes: int | None,
             figures: Path) -> dict[str, Any]:
    t0 = time.perf_counter()
    spec = make_spec(EX / case.example, case.knob, case.lo, case.hi, against="scene.dx",
                     values=case.dx, tol=tol, overrides=case.overrides,
                     output=tmp / f"{case.name}.nc")
    ds = stability_map(spec, processes=processes,
                       progress=lambda line: print(f"  {case.name}: {line}", flush=True))
    png = plot_stability(ds, figures / f"{case.name}.png")
    rows = []
    for r, label in enumerate(case.labels):
        sel = ds["probe_row"].values == r
        rows.append({"resolution": label, "dx": case.dx[r],
                     "largest_clean": _json(ds["largest_clean"].values[r]),
                     "first_flagged": _json(ds["first_flagged"].values[r]),
                     "flag_check": (str(ds["flag_check"].values[r])
                                    if np.isfinite(ds["first_flagged"].values[r]) else None),
                     "flag_value": _json(ds["flag_value"].values[r]),
                     "flag_bound": _json(ds["flag_bound"].values[r]),
                     "flag_text": _check(ds, r),
                     "runs": int(ds["runs"].values[r]),
                     "probes": [{"value": float(v), "verdict": str(vd), "check": str(c),
                                 "steps": int(n), "status": str(st)}
                                for v, vd, c, n, st in zip(ds["value"].values[sel],
                                                           ds["verdict"].values[sel],
                                                           ds["check"].values[sel],
                                                           ds["steps"].values[sel],
                                                           ds["status"].values[sel],
                                                           strict=True)]})
    wall = time.perf_counter() - t0
    print(f"{case.name}: {wall:.0f} s", flush=True)
    res = {"name": case.name, "case": case.title, "scheme": case.scheme, "knob": case.knob,
           "range": [case.lo, case.hi], "example": f"examples/{case.example}",
           "overrides": case.overrides, "tol": tol, "rows": rows, "png": png.name,
           "wall_time": wall}
    (figures / f"{case.name}.json").write_text(json.dumps(res, indent=1) + "\n")
    return res


def _json(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def limits(results: list[dict[str, Any]]) -> dict[str, Any]:
    """Per scheme and knob: ``clean_everywhere`` (the smallest largest-clean value: clean in
    every case and resolution mapped), ``first_flagged_min`` (the smallest first-flagged
    value: some case was flagged there, named in ``flagged_by``) and ``flagged_everywhere``
    (the largest first-flagged value, None if some case was never flagged)."""
    out: dict[str, Any] = {}
    for res in results:
        key = f"{res['scheme']}:{res['knob']}"
        item = out.setdefault(key, {"scheme": res["scheme"], "knob": res["knob"],
                                    "clean_everywhere": None, "first_flagged_min": None,
                                    "flagged_by": None, "largest_clean_at_that_case": None,
                                    "flagged_everywhere": None, "per_case": []})
        for row in res["rows"]:
            if row["flag_check"] == "config error":
                continue  # not mapped: no limit to count
            item["per_case"].append({"case": res["case"], "resolution": row["resolution"],
                                     "largest_clean": row["largest_clean"],
                                     "first_flagged": row["first_flagged"],
                                     "flag_check": row["flag_check"]})
            f = row["first_flagged"]
            if f is not None and (item["first_flagged_min"] is None
                                  or f < item["first_flagged_min"]):
                item["first_flagged_min"] = f
                item["flagged_by"] = f"{res['case']} {row['resolution']}: {row['flag_text']}"
                item["largest_clean_at_that_case"] = row["largest_clean"]
        flags = [p["first_flagged"] for p in item["per_case"]]
        cleans = [p["largest_clean"] for p in item["per_case"]]
        item["flagged_everywhere"] = None if None in flags else max(flags)
        item["clean_everywhere"] = None if None in cleans else min(cleans)
        # the rows whose knob has a bracket in the range (not flagged at its low end, where
        # the resolution fails the check at any step, nor clean to its high end, where the
        # knob does not bind): the figures to refuse option values by
        both = [p for p in item["per_case"]
                if p["largest_clean"] is not None and p["first_flagged"] is not None]
        item["bracketed"] = {
            "rows": len(both), "of": len(item["per_case"]),
            "clean_in_all": min(p["largest_clean"] for p in both) if both else None,
            "flagged_in_all": max(p["first_flagged"] for p in both) if both else None,
            "first_flagged_min": min(p["first_flagged"] for p in both) if both else None,
            "range_of_limits": [min(p["first_flagged"] for p in both),
                                max(p["first_flagged"] for p in both)] if both else None}
    return out


def page(results: list[dict[str, Any]], lim: dict[str, Any], total: float,
         missing: list[str]) -> str:
    lines = [
        "# Stability maps: how far can the time step go?", "",
        "Generated by `python docs/scripts/stability_maps.py` "
        f"({total / 60:.0f} min of map wall time on a loaded 2-core machine); the limits are in "
        "[stability/limits.json](stability/limits.json), each map's probes in "
        "`docs/stability/<map>.json`. Each map comes from one `sphkit "
        "stability` call (below): for each resolution the time-step factor is bisected "
        "between the ends of its range until the bracket is narrower than "
        "the map's tolerance (below) times its flagged end, with the default health checks of "
        "[health.md](health.md) as the judge. A probe is **clean** when it completes without "
        "a health warning and without blowing up, **flagged** when a health check passes "
        "its bound, the run blows up (non-finite state, runaway speed, a particle leaving "
        "the domain) or a solve fails. The probes run their health checks in `error` mode, "
        "so a flagged probe stops at its first frame past a bound; the check named is the "
        "first one passed.", "",
        "**These limits hold for the settings below** (coarse resolutions, short end times, "
        "the examples' other options). A finer resolution, a longer run or another option "
        "can move them; run `sphkit stability` on your own config before you rely on a "
        "factor near a limit.", "",
        "## The command", "",
        "```",
        "sphkit stability CONFIG --knob KEY --range LO HI [--against KEY2 V1 V2 ...] "
        "[--tol REL] [-o OUT.nc]",
        "sphkit stability examples/dam_break.toml --knob scheme.cfl --range 0.2 1 \\",
        f"    --against scene.dx {L / 6:.6g} {L / 8:.6g} --set run.end_time=0.25 --tol 0.08",
        "sphkit plot dam_break_stability.nc      # redraws the map and reprints the table",
        "```", "",
        "Other options: `--set KEY=VALUE` (every probe), `--processes N` (rows in parallel; "
        "0: in this process), `--full-runs` (run flagged probes to their end, health checks "
        "in their configured mode), `--keep-runs` (keep each probe's netCDF in "
        "`OUT_runs/`), `--no-plot`. Knob values go through the config validation of `--set` "
        "before anything runs; an unknown key, LO >= HI, a value outside the option's range "
        "or a knob that is not a real number is an error. The bisection assumes the values "
        "below the limit are clean and those above flagged; every probe is in the dataset "
        "(dims `probe` and `row`: knob values, verdict, flagging check, its value and bound, "
        "when it was passed, steps, wall time, status), so a map that is not monotone "
        "shows it. A probe whose config is refused when its run is set up (e.g. a geometry "
        "a scheme cannot use at that resolution) ends its row without a bracket.", "",
        "From Python: `spec = sphkit.study.stability.make_spec(config, knob, lo, hi, "
        "against=..., values=[...], tol=..., overrides={...})` validates, "
        "`sphkit.study.stability.stability_map(spec)` runs and returns the dataset, "
        "`sphkit.study.stability.plot_stability(ds, path)` draws it; "
        "`sphkit.study.stability.bisect(judge, lo, hi, tol)` is the bisection alone, for any "
        "`judge(value) -> Verdict`.", "",
        "## Settings", "",
        "| case | scheme | example | end time | resolutions (scene.dx, m) | range | tol | "
        "other settings |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for res in results:
        over = {k: v for k, v in res["overrides"].items()
                if k not in ("run.end_time", "scheme")}
        rows = ", ".join(f"{r['resolution']} ({r['dx']:.4g})" for r in res["rows"])
        lines.append(f"| {res['case']} | {res['scheme']} | {res['example']} | "
                     f"{res['overrides']['run.end_time']:g} s | {rows} | {res['knob']} "
                     f"{res['range'][0]:g}-{res['range'][1]:g} | {res['tol']:g} | "
                     + ", ".join(f"{k} = {v:g}" for k, v in over.items()) + " |")
    lines += ["",
              "isph_three_step runs the same examples with `scheme = {name = "
              "\"isph_three_step\"}` (its defaults), except the dam break "
              "(examples/dam_break_isph.toml) and the landslide (artificial_viscosity = 0.05, "
              "density_relaxation = 0, as in examples/landslide_schemes.toml).", "",
              "## Limits", "",
              "| case | scheme | resolution | largest clean | first flagged | flagged by | "
              "runs |", "|---|---|---|---|---|---|---|"]
    for res in results:
        for row in res["rows"]:
            lines.append(f"| {res['case']} | {res['scheme']} ({res['knob']}) | "
                         f"{row['resolution']} | {_num(_nan(row['largest_clean']))} | "
                         f"{_num(_nan(row['first_flagged']))} | {row['flag_text']} | "
                         f"{row['runs']} |")
    lines += ["", "Over every case and resolution mapped (limits.json, `limits`):", ""]
    for item in lim.values():
        f, c = item["first_flagged_min"], item["clean_everywhere"]
        text = (f"clean in every row up to {_num(_nan(c))}; " if c is not None
                else "no value clean in every row (some row flagged at its low end); ")
        text += (f"first flagged at {f:.3g} ({item['flagged_by']})" if f is not None
                 else "never flagged in the range")
        g = item["flagged_everywhere"]
        text += (f"; flagged in every row from {g:.3g}" if g is not None
                 else "; some row never flagged in its range")
        lines.append(f"- {item['scheme']} `{item['knob']}`, every row: {text}")
        b = item["bracketed"]
        if b["rows"]:
            lines.append(f"- {item['scheme']} `{item['knob']}`, the {b['rows']} of {b['of']} "
                         f"rows with a bracket: clean in all up to {b['clean_in_all']:.3g}, "
                         f"flagged in all from {b['flagged_in_all']:.3g}; their first flagged "
                         f"values span {b['range_of_limits'][0]:.3g}-"
                         f"{b['range_of_limits'][1]:.3g}")
    lines += ["", "## Notes", "", *notes(results)]
    if missing:
        lines += ["", "Not mapped (the script did not finish them in its time budget): "
                  + ", ".join(missing) + "."]
    lines += ["", "## Maps", ""]
    for res in results:
        lines += [f"### {res['case']}, {res['scheme']}", "",
                  f"![{res['case']} {res['scheme']}](stability/{res['png']})", ""]
    return "\n".join(lines) + "\n"


def notes(results: list[dict[str, Any]]) -> list[str]:
    """What the table alone does not say: the scheme defaults that are flagged, and where
    the knob mapped is not the step limit that binds."""
    from sphkit.engine.config import load_config
    from sphkit_plugins.schemes.isph_three_step import ISPHOptions
    from sphkit_plugins.schemes.wcsph import WCSPHOptions

    default = {"scheme.cfl": WCSPHOptions().cfl, "scheme.alpha": ISPHOptions().alpha}
    out = []
    for res in results:
        d = default.get(res["knob"])
        bad = [r["resolution"] for r in res["rows"]
               if d is not None and r["first_flagged"] is not None and r["first_flagged"] <= d]
        low = [r for r in res["rows"] if r["largest_clean"] is None
               and r["first_flagged"] is not None and r["flag_check"] != "config error"]
        for r in low:
            out.append(f"- {res['case']}, {res['scheme']} at {r['resolution']}: flagged at the "
                       f"range's low end {res['knob']} = {r['first_flagged']:g} "
                       f"({r['flag_text']}): at this resolution the check fails at every step "
                       "the range allows, so this row bounds the resolution, not the step.")
        if bad:
            out.append(f"- {res['case']}, {res['scheme']}: the default {res['knob']} = {d:g} "
                       f"is past the limit at {', '.join(bad)} (these settings).")
        if res["scheme"] == "wcsph" and all(r["first_flagged"] is None for r in res["rows"]):
            cfg = load_config(ROOT / res["example"],
                              overrides={"scene.dx": res["rows"][0]["dx"]}).to_dict()
            h = cfg["kernel"]["h_over_dx"] * res["rows"][0]["dx"]
            mat = cfg["materials"][0]
            visc = cfg["scheme"]["viscous_factor"] * h * h * mat["density"] / mat[
                "rheology"]["mu"]
            c0 = cfg["scheme"]["sound_speed"]
            if c0 is not None:
                acoustic = h / c0
                out.append(f"- {res['case']}, wcsph: never flagged because the viscous step "
                           f"limit binds: at {res['rows'][0]['resolution']} dt <= "
                           f"viscous_factor h^2 rho / mu = {visc:.3g} s against cfl h / c0 = "
                           f"{acoustic:.3g} s at cfl = 1, so cfl changes no step above "
                           f"{visc / acoustic:.2g}; its knob is scheme.viscous_factor.")
    return out or ["- none"]


def _nan(v: float | None) -> float:
    return math.nan if v is None else v


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--processes", type=int, default=None)
    ap.add_argument("--only", nargs="+", metavar="NAME")
    ap.add_argument("--page", action="store_true",
                    help="run nothing: assemble the page and limits.json from the maps' JSON")
    ap.add_argument("--tol", type=float, default=0.08,
                    help="relative width of the bracket at which a bisection stops")
    args = ap.parse_args()
    tol = 0.25 if args.quick else args.tol
    every = _cases()
    by_name = {c.name: c for c in every}
    unknown = [n for n in args.only or () if n not in by_name]
    if unknown:
        ap.error(f"unknown map {unknown[0]!r}; maps: {', '.join(by_name)}")
    cases = [by_name[n] for n in args.only] if args.only else every  # in the order given
    if args.quick:
        for c in cases:
            c.dx, c.labels = c.dx[:1], c.labels[:1]
    if args.page:
        cases = []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        figures = Path(tmp) if args.quick else OUT
        figures.mkdir(parents=True, exist_ok=True)
        for case in cases:
            run_case(case, Path(tmp), tol, args.processes, figures)
    print(f"done in {time.perf_counter() - t0:.0f} s")
    if args.quick:
        return
    done = [OUT / f"{c.name}.json" for c in every]
    missing = [p.stem for p in done if not p.is_file()]
    if missing:
        print(f"no figures yet for {', '.join(missing)}: the page lists them as not mapped")
    results = [json.loads(p.read_text()) for p in done if p.is_file()]
    total = sum(r["wall_time"] for r in results)
    lim = limits(results)
    (OUT / "limits.json").write_text(json.dumps({"total_wall_time": total,
                                                 "limits": lim}, indent=1) + "\n")
    (DOCS / "stability.md").write_text(page(results, lim, total, missing))
    print(f"wrote {DOCS / 'stability.md'}")


if __name__ == "__main__":
    main()
