"""Dam-break self-convergence of wcsph and isph_three_step (issue 13, target 2): the surge
front and the pressure on the downstream wall at 0.2 H at dx = L/24, L/48, L/96, the
largest differences between successive resolutions, their ratios, and the
Richardson-extrapolated values with their observed order.

    python docs/scripts/dam_break_convergence.py [--scheme wcsph isph_three_step]
        [--res 24 48 96] [--set scheme.artificial_viscosity_walls=false ...]
        [--scale scheme.artificial_viscosity=0.1] [--cache DIR]
    python docs/scripts/dam_break_convergence.py --write [--run] [--cache DIR]

Runs examples/dam_break.toml (wcsph) and examples/dam_break_isph.toml (isph_three_step) to
``END`` s with a ``point`` probe ``p_wall`` on the downstream wall (x = tank_length,
y = 0.2 H, ``include_walls = true``), frames every ``FRAME`` s, and prints the tables of
the runs asked for. Each finished run's file is kept in ``--cache`` (default
/tmp/dam_break_convergence) under a name from its settings and is reused, so the runs can be
spread over several invocations (one L/96 run takes about 25 minutes on a loaded 2-core
machine). ``--write`` writes docs/validation/dam_break_convergence.md, .json and the figures
from the runs of ``GROUPS`` found in the cache (``--run``: making the missing ones).
The statistics are
:mod:`sphkit.reference.dam_break` (what each one is and why it is defined that way).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import time
import tomllib
from pathlib import Path

import numpy as np

import sphkit
from sphkit.api.errors import InstabilityError
from sphkit.reference import dam_break as db

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = {"wcsph": ROOT / "examples" / "dam_break.toml",
            "isph_three_step": ROOT / "examples" / "dam_break_isph.toml"}
OUT = ROOT / "docs" / "validation"
L = 0.146  # m, column width (examples' scene.column_width)
H = 2 * L  # m, column height
TANK = 0.584  # m, tank length: the downstream wall's surface
END = 0.40  # s (T = t sqrt(2 g / L) = 4.64): past the impact (T ~ 2.6) and the run-up
FRAME = 0.01  # s between frames (the smoothed front is computed from frames)
PROBE = 0.0025  # s between probe samples (front, wall pressure)
P_WALL = {"name": "p_wall", "type": "point", "points": [[TANK, 0.2 * H]],
          "include_walls": True}


def case_path(scheme: str, n: int, extra: dict, cache: Path) -> Path:
    """The cache file of one run: scheme, resolution and a hash of the settings and the
    example file, so a changed example or override is a new run."""
    key = json.dumps([scheme, n, extra, END, FRAME, PROBE, P_WALL,
                      EXAMPLES[scheme].read_text()], sort_keys=True)
    return cache / f"db_{scheme}_{n}_{hashlib.sha256(key.encode()).hexdigest()[:12]}.nc"


def run_case(scheme: str, n: int, extra: dict, cache: Path, run: bool = True) -> dict:
    """Run (or reuse) one dam break at dx = L / n; the result's statistics as a dict.
    With ``run`` False a run missing from the cache is reported as not run."""
    path = case_path(scheme, n, extra, cache)
    meta = path.with_suffix(".json")
    if meta.exists():
        info = json.loads(meta.read_text())
        if info.get("status") != "ok" and not path.exists():
            return info
        return {**info, **stats(sphkit.open_run(path))}
    if not run:
        return {"scheme": scheme, "n": n, "extra": extra, "status": "not run",
                "message": "not run (not in the cache when the page was written)"}
    over = {"scene.dx": L / n, "run.end_time": END, "run.output_interval": FRAME,
            "run.probe_interval": PROBE, "run.progress": False, "probes": [P_WALL], **extra}
    cache.mkdir(parents=True, exist_ok=True)
    wall = time.perf_counter()
    try:
        ds = sphkit.run(EXAMPLES[scheme], overrides=over, output=path, overwrite=True)
    except InstabilityError as e:  # a result too: the page says where it stopped, and the
        # frames written before it count up to there
        info = {"scheme": scheme, "n": n, "extra": extra, "status": "unstable",
                "message": str(e), "frames": path.exists()}
        meta.write_text(json.dumps(info))
        return {**info, **stats(sphkit.open_run(path))} if info["frames"] else info
    info = {"scheme": scheme, "n": n, "extra": extra, "status": "ok",
            "particles": int(ds.sizes["particle"]), "steps": int(ds.attrs["steps"]),
            "wall_s": time.perf_counter() - wall}
    meta.write_text(json.dumps(info))
    return {**info, **stats(ds)}


#: wider running means of the wall pressure, reported beside the page's 0.2 in T
WIDER = (0.5, 1.0)


def stats(ds) -> dict:
    """:func:`sphkit.reference.dam_break.statistics` plus the wall pressure's running means
    over the ``WIDER`` widths (``p_wall_mean_<width>``)."""
    s = db.statistics(ds)
    if "p_wall" in s:
        for w in WIDER:
            s[f"p_wall_mean_{w:g}"] = db.running_mean(np.asarray(s["T"]),
                                                      np.asarray(s["p_wall"]), w).tolist()
    return s


def parse_set(items: list[str]) -> dict:
    """``["a.b=1"]`` to ``{"a.b": 1}``, values parsed as TOML (strings left as they are)."""
    out = {}
    for item in items:
        key, value = item.split("=", 1)
        try:
            out[key] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            out[key] = value
    return out


def settings(fixed: list[str], scaled: list[str], n: int) -> dict:
    """The overrides of a run at L/n: ``fixed`` as given, each of ``scaled`` times 24 / n."""
    extra = parse_set(fixed)
    extra.update({k: v * 24.0 / n for k, v in parse_set(scaled).items()})
    return extra


# windows (T) over which each statistic is compared between resolutions
WINDOWS = {"front": [(0.0, 3.0), (0.0, 2.5), (0.0, 2.0)],
           "front_mass": [(0.0, 3.0), (0.0, 2.5), (0.0, 2.0)],
           "p_wall_mean": [(2.0, 4.5)], "p_wall_mean_0.5": [(2.0, 4.5)],
           "p_wall_mean_1": [(2.0, 4.5)]}
NAMES = {"front": "front, furthest particle + dx/2 (Z)",
         "front_mass": f"front, mass quantile q = {db.MASS_FRACTION:g} (Z)",
         "p_wall_mean": f"p at (4L, 0.2H) / rho0 g H, running mean over {db.PRESSURE_WINDOW:g}"
                        " in T",
         "p_wall_mean_0.5": "the same, running mean over 0.5 in T",
         "p_wall_mean_1": "the same, running mean over 1 in T"}
RICHARDSON_T = {"front": [1.0, 1.5, 2.0, 2.5], "front_mass": [1.0, 1.5, 2.0, 2.5, 3.0],
                "p_wall_mean": [3.0, 3.5, 4.0, 4.4]}


def label(fixed: list[str], scaled: list[str]) -> str:
    parts = list(fixed) + [f"{k} x 24/n" for k in scaled]
    return ", ".join(parts) if parts else "example defaults"


def series(c: dict, key: str) -> tuple[np.ndarray, np.ndarray]:
    t = c["T_frame"] if key == "front_mass" else c["T"]
    return np.asarray(t), np.asarray(c[key], dtype=float)


def differences(cases: dict, key: str, window: tuple[float, float]) -> list[dict]:
    """:func:`sphkit.reference.dam_break.successive_differences` of ``key`` over the runs
    that finished."""
    return db.successive_differences({n: series(c, key) for n, c in cases.items()
                                      if key in c}, window)


def extrapolated(cases: dict, key: str, times: list[float]) -> list[dict]:
    """Richardson extrapolation of ``key`` at each of ``times`` over the three finest
    resolutions (:func:`sphkit.study.trade.richardson`)."""
    from sphkit.study.trade import richardson

    ns = sorted(n for n in cases if key in cases[n])
    if len(ns) < 3:
        return []
    out = []
    last = min(float(series(cases[n], key)[0][-1]) for n in ns)
    for t in (t for t in times if t <= last):
        q = [float(np.interp(t, *series(cases[n], key))) for n in ns]
        try:
            c = richardson([1.0 / n for n in ns], q)
        except ValueError:
            continue
        out.append({"T": t, "q": q, "extrapolated": c.extrapolated, "order": c.order,
                    "asymptotic": c.asymptotic})
    return out


def report(scheme: str, cases: dict, what: str) -> list[str]:
    """Markdown tables of one scheme and one set of settings."""
    lines = [f"### {scheme}: {what}", "",
             "| resolution | particles | steps | wall s (loaded machine) | status |",
             "|---|---|---|---|---|"]
    for n, c in sorted(cases.items()):
        if c.get("status") == "ok":
            lines.append(f"| L/{n} | {c['particles']} | {c['steps']} | {c['wall_s']:.0f} | ok |")
        else:
            lines.append(f"| L/{n} | | | | {c.get('message', c.get('status'))[:120]} |")
    lines += ["", "| statistic | window T | pair | largest difference | at T | mean difference "
              "| ratio |", "|---|---|---|---|---|---|---|"]
    for key, windows in WINDOWS.items():
        for w in windows:
            d = differences(cases, key, w)
            for k, e in enumerate(d):
                ratio = f"{d[k - 1]['max'] / e['max']:.2f}" if k else ""
                lines.append(f"| {NAMES[key]} | {w[0]:g}-{e['until']:g} | L/{e['pair'][0]}-L/"
                             f"{e['pair'][1]} | {e['max']:.4f} | {e['at']:.2f} | "
                             f"{e['mean']:.4f} | {ratio} |")
    rich = [(key, e) for key in RICHARDSON_T for e in extrapolated(cases, key,
                                                                   RICHARDSON_T[key])]
    if rich:
        lines += ["", "| statistic | T | values L/24, L/48, L/96 | Richardson | observed order "
                  "| monotone |", "|---|---|---|---|---|---|"]
        for key, e in rich:
            vals = ", ".join(f"{v:.4f}" for v in e["q"])
            lines.append(f"| {NAMES[key]} | {e['T']:g} | {vals} | {e['extrapolated']:.4f} | "
                         f"{e['order']:.2f} | {'yes' if e['asymptotic'] else 'no'} |")
    return lines + [""]


# what the page shows: (scheme, fixed overrides, overrides scaled with dx, resolutions)
GROUPS = [("wcsph", [], [], [24, 48, 96]),
          ("isph_three_step", [], [], [24, 48, 96]),
          ("wcsph", ["scheme.artificial_viscosity_walls=false"], [], [24, 48, 96]),
          ("wcsph", [], ["scheme.artificial_viscosity=0.1"], [24, 48]),
          ("wcsph", ["scheme.artificial_viscosity=0.0", "materials.water.rheology.mu=1.0"], [],
           [24, 48])]

INTRO = """# Dam break: self-convergence of the front and the wall pressure

Generated by `python docs/scripts/dam_break_convergence.py --write` (runs cached in
`--cache`; wall times on a loaded 2-core machine, not performance figures). Issue 13,
target 2: the largest front difference between successive resolutions L/24, L/48, L/96
shrinks by at least 1.5x per halving, with the Richardson-extrapolated front; the same for
the pressure on the downstream wall at 0.2 H.

Setup: examples/dam_break.toml (wcsph) and examples/dam_break_isph.toml (isph_three_step) to
t = {end} s (T = t sqrt(2g/L) = {T_end:.2f}), frames every {frame} s, probes every {probe} s,
with a `point` probe `p_wall` at (x, y) = (4L, 0.2H) = (0.584, 0.0584) m on the downstream
wall's surface, `include_walls = true` (docs/probes.md). Statistics
(`sphkit.reference.dam_break`):

- **front**: the scene's `front` probe, the furthest fluid particle + dx/2, over L: a
  maximum over particles, so one particle running ahead moves it, and its differences are
  those of a first-order, noisy statistic. Kept as it was.
- **front, mass quantile**: the x beyond which q = {q:g} of the fluid mass lies, each
  particle's mass spread over a slab dx wide (`mass_front`), computed from the frames: a
  functional of the mass distribution with the same continuum value at every resolution,
  exactly L (1 - q) on the initial lattice at any dx; it trails the tip by the length of the
  thinnest 1 % of the fluid.
- **wall pressure**: `p_wall` over rho0 g H, filtered by a centred running mean over
  {w:g} in T ({w_ms:.1f} ms); the impact spike is not convergent pointwise. Compared over
  T = 2-4.5 (the front reaches the wall at T ~ 2.6-3.2).

Differences are the largest |f(L/2n) - f(L/n)| over the window on a grid of step 0.01 in T
(series interpolated linearly), ratio = the previous pair's over this pair's (target >= 1.5).
Richardson: q = q* + C h^p through the three resolutions at a given T
(`sphkit.study.trade.richardson`, Celik et al. 2008); 'monotone' = the differences keep their
sign and shrink (otherwise the extrapolation is not in the asymptotic range and only shown).
"""


def figure(cases: dict, title: str, path: Path) -> None:
    """Both fronts and the filtered wall pressure against T, one line per resolution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    for n, c in sorted(cases.items()):
        if "front" not in c:
            continue
        line, = a.plot(*series(c, "front"), lw=1, label=f"L/{n} furthest particle")
        a.plot(*series(c, "front_mass"), "--", color=line.get_color(),
               label=f"L/{n} mass quantile")
        if "p_wall_mean" in c:
            b.plot(*series(c, "p_wall"), color=line.get_color(), lw=0.3, alpha=0.5)
            b.plot(*series(c, "p_wall_mean"), color=line.get_color(), label=f"L/{n}")
    a.set(xlabel="T = t sqrt(2g/L)", ylabel="Z = x/L", xlim=(0, 4.7))
    b.set(xlabel="T", ylabel="p / rho0 g H at (4L, 0.2H)", xlim=(2, 4.7), ylim=(-1, 3))
    a.legend(fontsize=7)
    b.legend(fontsize=7, title="thin: unfiltered", title_fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def summary(record: list[dict]) -> list[str]:
    """The verdict table: per scheme and settings, each statistic's largest differences and
    their ratio against the 1.5 of the target."""
    out = ["", "## Summary", "",
           "Largest differences L/24-L/48 and L/48-L/96 and their ratio (target >= 1.5; "
           "'-' where L/96 was not run).", "",
           "| scheme | settings | statistic | window T | L/24-L/48 | L/48-L/96 | ratio | target |",
           "|---|---|---|---|---|---|---|---|"]
    for g in record:
        what = label(g["set"], g["scaled"])
        for key, by_window in g["differences"].items():
            for w, d in by_window.items():
                if not d:
                    continue
                fine = f"{d[1]['max']:.4f}" if len(d) > 1 else "-"
                r = d[0]["max"] / d[1]["max"] if len(d) > 1 else math.nan
                verdict = "-" if math.isnan(r) else ("met" if r >= 1.5 else "not met")
                until = min(e["until"] for e in d)
                out.append(f"| {g['scheme']} | {what} | {NAMES[key]} | "
                           f"{w.split('-')[0]}-{until:g} | "
                           f"{d[0]['max']:.4f} | {fine} | {'-' if math.isnan(r) else f'{r:.2f}'}"
                           f" | {verdict} |")
    return out + [""]


def _diff(record: list[dict], scheme: str, fixed: list[str], key: str, window: str
          ) -> list[dict]:
    for g in record:
        if g["scheme"] == scheme and g["set"] == fixed and not g["scaled"]:
            return g["differences"][key][window]
    return []


def _pair(d: list[dict]) -> str:
    """'a then b (ratio r)' of a statistic's two largest differences (or the one run)."""
    if len(d) < 2:
        return f"{d[0]['max']:.3f} (L/24-L/48 only)" if d else "not run"
    return f"{d[0]['max']:.3f} then {d[1]['max']:.3f} (ratio {d[0]['max'] / d[1]['max']:.2f})"


def findings(record: list[dict]) -> list[str]:
    """What the tables say, in words, with their figures."""
    base, no_wall = [], ["scheme.artificial_viscosity_walls=false"]
    w = "wcsph"
    return ["## What the runs show", "",
            "- **Where the differences sit.** With the example defaults the largest front "
            "differences sit at the end of the window, just before the impact (T = 3): the "
            "fronts move apart steadily as they run, they do not jitter. The furthest-"
            "particle front converges up to T = 2 "
            f"({_pair(_diff(record, w, base, 'front', '0-2'))}) and not to T = 3 "
            f"({_pair(_diff(record, w, base, 'front', '0-3'))}); the mass-quantile front, "
            "free of the particle noise, does not converge either "
            f"({_pair(_diff(record, w, base, 'front_mass', '0-3'))}): the flow itself "
            "speeds up with refinement, a resolution-dependent resistance, not noise.",
            "- **What the resistance is.** Halving alpha with dx (fixed nu_art = alpha h c0 "
            "/ 8) doubles the L/24-L/48 difference instead of removing it, so the resistance "
            "scales with alpha, not with alpha h: Monaghan's term between fluid and the "
            "no-slip wall's particles (zero velocity) acts on the bottom rows as a bed "
            "friction whose stress goes with alpha c0 and not with h. Dropping those pairs "
            "(`scheme.artificial_viscosity_walls = false`, fluid pairs keep alpha = 0.1) "
            "gives a front difference L/24-L/48 over T <= 3 of "
            f"{_diff(record, w, no_wall, 'front', '0-3')[0]['max']:.3f} (furthest particle) "
            f"and {_diff(record, w, no_wall, 'front_mass', '0-3')[0]['max']:.3f} (mass "
            "quantile) against the defaults' "
            f"{_diff(record, w, base, 'front', '0-3')[0]['max']:.3f} and "
            f"{_diff(record, w, base, 'front_mass', '0-3')[0]['max']:.3f}; with L/96: "
            f"{_pair(_diff(record, w, no_wall, 'front', '0-3'))} and "
            f"{_pair(_diff(record, w, no_wall, 'front_mass', '0-3'))}. Without the wall "
            "friction the run-up on the downstream wall climbs higher: at L/48 and L/96 a "
            "particle leaves over the top of the tank wall (y = 0.365 and 0.370 m > "
            "tank_height 0.353 m) at t = 0.339 and 0.346 s (T = 3.92, 4.01), which ends "
            "the run; the pressure window of these runs ends there (the wall pressure, "
            "0.2 filter, to T = 3.91: "
            f"{_pair(_diff(record, w, no_wall, 'p_wall_mean', '2-4.5'))}). The example "
            "keeps the default (wall pairs included): with the option its 0.4 s runs at "
            "L/48 and L/96 stop there (a taller tank or an earlier end would be needed), "
            "and the pages generated from it would all change.",
            "- **Wall pressure.** wcsph's filtered pressure converges over T = 2-4.5 with "
            "the 0.2 filter "
            f"({_pair(_diff(record, w, base, 'p_wall_mean', '2-4.5'))}); wider filters "
            "shrink the differences but not as fast (0.5: "
            f"{_pair(_diff(record, w, base, 'p_wall_mean_0.5', '2-4.5'))}; 1: "
            f"{_pair(_diff(record, w, base, 'p_wall_mean_1', '2-4.5'))}). isph_three_step's "
            "wall pressure carries spikes of several rho0 g H after the impact at every "
            f"resolution ({_pair(_diff(record, 'isph_three_step', base, 'p_wall_mean', '2-4.5'))}"
            "), and its fronts converge at ratios 1.2-1.35 "
            f"({_pair(_diff(record, 'isph_three_step', base, 'front_mass', '0-3'))} for the "
            "mass front): its artificial viscosity also acts on wall pairs; the wall option "
            "exists for wcsph only.",
            "- **What the pressure ratio means.** The largest pressure difference sits at "
            "the impact (T ~ 3.3-3.5), the arrival time of the pressure rise, and halves; "
            "after it, the filtered values at a fixed T move with refinement at observed "
            "orders 0.3-0.6 (Richardson table), so the plateau after the impact is not yet "
            "in the asymptotic range.",
            "- **Richardson.** " + _orders(record, w, base, "example defaults") + " "
            + _orders(record, w, no_wall, "without the wall pairs")
            + " Where the orders are below 1 or scattered the extrapolated values are shown, "
            "not trusted: those sequences are not in the asymptotic range.", ""]


def _orders(record: list[dict], scheme: str, fixed: list[str], what: str) -> str:
    """The observed orders of both fronts and the extrapolated mass front at T = 3."""
    for g in record:
        if g["scheme"] == scheme and g["set"] == fixed and not g["scaled"]:
            parts = []
            for key, name in (("front", "furthest particle"), ("front_mass", "mass front")):
                o = [e["order"] for e in g["richardson"][key] if e["asymptotic"]]
                if o:
                    parts.append(f"{name} {min(o):.2f}-{max(o):.2f}")
            at3 = [e for e in g["richardson"]["front_mass"] if e["T"] == 3.0
                   and e["asymptotic"]]
            tail = (f"; the mass front extrapolated to Z = {at3[0]['extrapolated']:.4f} at "
                    f"T = 3 (L/96: {at3[0]['q'][-1]:.4f})") if at3 else ""
            return (f"{scheme}, {what}: monotone orders " + ", ".join(parts) + tail + ".")
    return ""


def write(args: argparse.Namespace) -> None:
    """Write docs/validation/dam_break_convergence.md and .json from the cached runs."""
    lines = [INTRO.format(end=END, T_end=END * math.sqrt(2 * 9.81 / L), frame=FRAME,
                          probe=PROBE, q=db.MASS_FRACTION, w=db.PRESSURE_WINDOW,
                          w_ms=1e3 * db.PRESSURE_WINDOW / math.sqrt(2 * 9.81 / L))]
    record = []
    for k, (scheme, fixed, scaled, res) in enumerate(GROUPS):
        cases = {n: run_case(scheme, n, settings(fixed, scaled, n), args.cache, args.run)
                 for n in res}
        lines += report(scheme, cases, label(fixed, scaled))
        name = f"dam_break_convergence_{k}.png"
        figure(cases, f"{scheme}: {label(fixed, scaled)}", OUT / name)
        lines += [f"![{scheme}]({name})", ""]
        record.append({"scheme": scheme, "set": fixed, "scaled": scaled,
                       "differences": {k: {f"{w[0]:g}-{w[1]:g}": differences(cases, k, w)
                                           for w in ws} for k, ws in WINDOWS.items()},
                       "richardson": {k: extrapolated(cases, k, t)
                                      for k, t in RICHARDSON_T.items()},
                       "runs": {n: {k: c.get(k) for k in ("status", "particles", "steps",
                                                          "wall_s", "message")}
                                for n, c in cases.items()}})
    lines[1:1] = summary(record) + findings(record)
    (OUT / "dam_break_convergence.md").write_text("\n".join(lines))
    (OUT / "dam_break_convergence.json").write_text(json.dumps(record, indent=1))
    print(f"wrote {OUT / 'dam_break_convergence.md'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scheme", nargs="+", default=list(EXAMPLES), choices=list(EXAMPLES))
    ap.add_argument("--res", nargs="+", type=int, default=[24, 48, 96])
    ap.add_argument("--set", nargs="*", default=[], help="overrides (TOML values)")
    ap.add_argument("--scale", nargs="*", default=[], metavar="KEY=V24",
                    help="a setting scaled with dx: V24 x 24 / n at L/n (e.g. "
                         "scheme.artificial_viscosity=0.1 keeps nu_art = alpha h c0 / 8 at its "
                         "L/24 value)")
    ap.add_argument("--cache", type=Path, default=Path("/tmp/dam_break_convergence"))
    ap.add_argument("--write", action="store_true",
                    help="write the page from the GROUPS runs in the cache")
    ap.add_argument("--run", action="store_true",
                    help="with --write: make the GROUPS runs missing from the cache")
    args = ap.parse_args()
    if args.write:
        write(args)
        return
    for scheme in args.scheme:
        for n in args.res:
            extra = settings(args.set, args.scale, n)
            c = run_case(scheme, n, extra, args.cache)
            print(scheme, n, extra, c.get("status"), c.get("wall_s"), flush=True)
    for scheme in args.scheme:
        cases = {n: run_case(scheme, n, settings(args.set, args.scale, n), args.cache)
                 for n in args.res}
        print("\n".join(report(scheme, cases, label(args.set, args.scale))))


if __name__ == "__main__":
    main()
