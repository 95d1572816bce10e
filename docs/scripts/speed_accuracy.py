"""Regenerate docs/speed_accuracy.md ("Choosing speed or accuracy") and its figure.

Runs the four studies of docs/speed_accuracy/ (Taylor-Green, Poiseuille start-up, and the dam
break with each built-in scheme), each a base case and one knob changed at a time, through
``sphkit compare`` with one worker process (cases one after another, so that their wall times
compare), then reads back each study's trade (error, stepping wall time, Pareto marks, bounds)
and writes, per study, the table of cases, which knob buys most accuracy per second of
stepping, and which configurations are dominated.

    python docs/scripts/speed_accuracy.py [--only taylor_green poiseuille ...]

Takes about 15 minutes on 2 idle cores. Run it with nothing else on the machine: the cost
axis is wall time.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from sphkit.study.execution import compare  # noqa: E402
from sphkit.study.merge import open_trade  # noqa: E402
from sphkit.study.spec import load_study  # noqa: E402
from sphkit.study.trade import evaluate_saved  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
STUDIES = ROOT / "docs" / "speed_accuracy"
PAGE = ROOT / "docs" / "speed_accuracy.md"
STUDY_TITLES = {
    "taylor_green": "Taylor-Green vortex, Re = 100, WCSPH (t = 0.2 s)",
    "poiseuille": "Poiseuille start-up, WCSPH (2 viscous times)",
    "dam_break_wcsph": "Dam break (Koshizuka & Oka 1996), WCSPH (T = 3.5)",
    "dam_break_isph": "Dam break (Koshizuka & Oka 1996), three-step ISPH (T = 3.5)",
}
DENSITY = "density_error"


def _load() -> tuple[float, float]:
    """(1-min load average, number of cores) at this moment."""
    return os.getloadavg()[0], float(os.cpu_count() or 1)


def run_study(name: str, work: Path) -> dict:
    """Run one study with one worker process and return its trade, recomputed from the file."""
    out = work / f"{name}.nc"
    study = load_study(STUDIES / f"{name}.toml", output=out, processes=1)
    load_before = _load()[0]
    t0 = time.perf_counter()
    compare(study, plots=False, progress=lambda line: print(f"  {line}", flush=True))
    seconds = time.perf_counter() - t0
    ev = evaluate_saved(open_trade(out))
    values = ev["values"]
    cases = ev["cases"]
    rows = []
    for i, case in enumerate(cases):
        rows.append({
            "case": case,
            "error": float(ev["error"][i]),
            "cost": float(ev["cost"][i]),
            "density_error": float(values[DENSITY][i]) if DENSITY in values else math.nan,
            "steps": float(values["steps"][i]),
            "n_particles": float(values["n_particles"][i]),
            "rate": float(values["particle_steps_per_second"][i]),
            "pareto": int(ev["pareto"][i]),
            "meets": int(ev["meets"][i]),
        })
    return {"name": name, "error_name": str(open_trade(out).attrs["error"]),
            "bounds": [b.text for b in ev["bounds"]], "answer": ev["answer"], "rows": rows,
            "seconds": seconds, "load": [load_before, _load()[0]]}


def knob_effects(rows: list[dict]) -> list[dict]:
    """Each case against the base: the error and cost ratios and the accuracy bought per
    cost, gain = log(error_base / error) / log(cost / cost_base) (orders of magnitude of error
    per order of magnitude of cost; only meaningful where both change by more than noise)."""
    base = next(r for r in rows if r["case"] == "base")
    out = []
    for r in rows:
        if r["case"] == "base" or not (math.isfinite(r["error"]) and math.isfinite(r["cost"])):
            continue
        er, cr = r["error"] / base["error"], r["cost"] / base["cost"]
        if er < 1 and cr <= 1:
            verdict = "better and cheaper than the base"
        elif er >= 1 and cr >= 1:
            verdict = "worse and dearer than the base: dominated"
        elif er < 1:
            verdict = "buys accuracy"
        else:
            verdict = "saves time, loses accuracy"
        gain = (math.log(1 / er) / math.log(cr)) if abs(math.log(cr)) > 0.05 else math.nan
        out.append({"case": r["case"], "error_ratio": er, "cost_ratio": cr, "gain": gain,
                    "verdict": verdict})
    return out


def dominated_by(rows: list[dict]) -> dict[str, str]:
    """For each dominated case, the cheapest case with a smaller error and no larger cost."""
    out = {}
    for r in rows:
        if r["pareto"] != 0:
            continue
        better = [q for q in rows if q is not r and q["error"] <= r["error"]
                  and q["cost"] <= r["cost"] and math.isfinite(q["cost"])]
        if better:
            out[r["case"]] = min(better, key=lambda q: q["cost"])["case"]
    return out


def _g(x: float, digits: int = 3) -> str:
    return "-" if not math.isfinite(x) else f"{x:.{digits}g}"


def _pct(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{100 * x:.2f} %"


def study_section(res: dict) -> list[str]:
    rows, effects = res["rows"], {e["case"]: e for e in knob_effects(res["rows"])}
    dom = dominated_by(rows)
    lines = [f"## {STUDY_TITLES[res['name']]}", "",
             f"Study file `docs/speed_accuracy/{res['name']}.toml`; error: {res['error_name']}; "
             f"cost: stepping wall time (s, without compilation); bounds: "
             f"{' and '.join(res['bounds']) or 'none'}. "
             f"{len(rows)} cases in {res['seconds']:.0f} s, load average "
             f"{res['load'][0]:.2f} before and {res['load'][1]:.2f} after.", "",
             "| case | error | stepping (s) | particle-steps/s | density error | error x base |"
             " cost x base | gain | Pareto |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["cost"] if math.isfinite(r["cost"]) else math.inf)):
        e = effects.get(r["case"])
        mark = {1: "front", 0: f"dominated by {dom.get(r['case'], '?')}", -1: "no data"}
        lines.append(
            f"| {r['case']} | {_g(r['error'])} | {_g(r['cost'])} | {_g(r['rate'])} | "
            f"{_pct(r['density_error'])} | {_g(e['error_ratio']) if e else '1'} | "
            f"{_g(e['cost_ratio']) if e else '1'} | {_g(e['gain'], 2) if e else ''} | "
            f"{mark[r['pareto']]} |")
    buys = [e for e in effects.values() if e["verdict"] == "buys accuracy"
            and math.isfinite(e["gain"])]
    free = [e for e in effects.values() if e["verdict"].startswith("better and cheaper")]
    lines.append("")
    if free:
        lines.append("Better and cheaper than the base: "
                     + ", ".join(f"{e['case']} (error x {_g(e['error_ratio'])}, cost x "
                                 f"{_g(e['cost_ratio'])})" for e in free) + ".")
    if buys:
        best = max(buys, key=lambda e: e["gain"])
        lines.append(f"Most accuracy per second of the knobs that cost more: **{best['case']}** "
                     f"(gain {best['gain']:.2f}: error x {_g(best['error_ratio'])} for cost x "
                     f"{_g(best['cost_ratio'])}); then "
                     + ", ".join(f"{e['case']} ({e['gain']:.2f})" for e in
                                 sorted(buys, key=lambda e: -e["gain"]) if e is not best)
                     + ".")
    if dom:
        lines.append("Dominated (another case is at least as accurate and as cheap): "
                     + ", ".join(f"{c} by {d}" for c, d in dom.items()) + ".")
    lines += ["", f"`{res['answer']}`", ""]
    return lines


def summary(results: list[dict]) -> list[str]:
    """One row per study: the knob that buys most accuracy per second, the configurations
    that are dominated, and the answer line's case."""
    lines = ["## Summary", "",
             "| study | most accuracy per second (gain) | better and cheaper than the base | "
             "dominated | cheapest meeting the bounds |", "|---|---|---|---|---|"]
    for res in results:
        effects = knob_effects(res["rows"])
        buys = [e for e in effects if e["verdict"] == "buys accuracy"
                and math.isfinite(e["gain"])]
        best = max(buys, key=lambda e: e["gain"]) if buys else None
        free = [e["case"] for e in effects if e["verdict"].startswith("better and cheaper")]
        dom = dominated_by(res["rows"])
        answer = res["answer"]
        cheapest = (answer.split("answer: ", 1)[1].split(" is the cheapest")[0]
                    if " is the cheapest case" in answer else "none")
        lines.append(f"| {STUDY_TITLES[res['name']]} | "
                     + (f"{best['case']} ({best['gain']:.2f})" if best else "-") + " | "
                     + (", ".join(free) or "-") + " | " + (", ".join(dom) or "-") + " | "
                     + cheapest + " |")
    return lines + [""]


def figure(results: list[dict], path: Path) -> None:
    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 3.6), squeeze=False)
    for ax, res in zip(axes[0], results, strict=True):
        for r in res["rows"]:
            if not (math.isfinite(r["error"]) and math.isfinite(r["cost"])):
                continue
            colour = "C0" if r["pareto"] == 1 else "0.6"
            ax.loglog(r["cost"], r["error"], "o", color=colour,
                      mfc=colour if r["case"] != "base" else "none", ms=6)
            ax.annotate(r["case"], (r["cost"], r["error"]), fontsize=7,
                        xytext=(3, 3), textcoords="offset points")
        ax.set_title(STUDY_TITLES[res["name"]].split(",")[0] + (
            "" if "Dam" not in STUDY_TITLES[res["name"]] else
            (" ISPH" if "isph" in res["name"] else " WCSPH")), fontsize=9)
        ax.set_xlabel("stepping wall time (s)")
        ax.set_ylabel(res["error_name"])
        ax.grid(True, which="both", lw=0.3)
    fig.suptitle("error against cost: blue on the Pareto front, grey dominated, "
                 "open circle the base", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", choices=list(STUDY_TITLES), help="run these studies")
    args = ap.parse_args(argv)
    names = args.only or list(STUDY_TITLES)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            print(f"study {name}", flush=True)
            results.append(run_study(name, Path(tmp)))
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True).stdout.strip()
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    png = PAGE.with_suffix(".png")
    figure(results, png)
    (STUDIES / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    lines = [
        "# Choosing speed or accuracy", "",
        f"Generated by `docs/scripts/speed_accuracy.py` on {stamp} at commit {commit}, "
        f"{platform.machine()} with {os.cpu_count()} cores, cases one after another in one "
        "worker process; do not edit by hand. Every number comes from the four studies in "
        "`docs/speed_accuracy/`; each changes one knob of a base case at a time, so each row "
        "says what that knob alone costs and buys. Rerun one with "
        "`sphkit compare docs/speed_accuracy/<name>.toml` and read its trade with "
        "`sphkit plot <name>.nc`.", "",
        "How to read the tables: *error x base* and *cost x base* are the case's error and "
        "stepping time over the base case's; *gain* = log(error_base / error) / log(cost / "
        "cost_base), the orders of magnitude of error a knob removes per order of magnitude of "
        "time it adds (blank where the cost changes by less than 5 %, which is within the "
        "timing noise). A case is *dominated* when another case of its study is at least as "
        "accurate and at least as cheap; the answer line is the cheapest case meeting the "
        "study's bounds. Times are wall-clock seconds of one machine: the ratios carry over, "
        "the seconds do not.", "",
        f"![error against cost]({png.name})", "",
    ]
    lines += summary(results)
    for res in results:
        lines += study_section(res)
    PAGE.write_text("\n".join(lines))
    print(f"wrote {PAGE} and {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
