"""Pairs of runs (sphkit and an anchor), their ratios, the disturbed-pair rule, and the
printed report. Pure functions of the runs' result dicts, so they are tested with fakes.

A run's dict has at least ``particles``, ``steps``, ``sim_time`` (s simulated in the timed
window), ``wall_s``, ``cpu_s`` and ``other_cores`` (:mod:`benchmarks.anchors.load`).
"""

from __future__ import annotations

import statistics

#: a pair is disturbed (reported, excluded from the ratios) when other processes used more
#: than this many cores during either of its runs
MAX_OTHER_CORES = 0.05

#: the figures compared, each a function of a run's dict
FIGURES = {
    "sim_s_per_wall_s": lambda r: r["sim_time"] / r["wall_s"],
    "particle_steps_per_s": lambda r: r["particles"] * r["steps"] / r["wall_s"],
    "sim_s_per_cpu_s": lambda r: r["sim_time"] / r["cpu_s"],
    "particle_steps_per_cpu_s": lambda r: r["particles"] * r["steps"] / r["cpu_s"],
}
LABELS = {"sim_s_per_wall_s": "sim s / wall s", "particle_steps_per_s": "particle-steps / s",
          "sim_s_per_cpu_s": "sim s / CPU s", "particle_steps_per_cpu_s":
          "particle-steps / CPU s"}


def figures(run: dict) -> dict[str, float]:
    """Every figure of :data:`FIGURES` for one run."""
    return {k: f(run) for k, f in FIGURES.items()}


def order_of(pair: int) -> tuple[str, str]:
    """Which code runs first in pair ``pair`` (0-based): alternated, so that a drift of the
    machine's speed over the session tilts neither code."""
    return ("sphkit", "anchor") if pair % 2 == 0 else ("anchor", "sphkit")


def judge_pair(sphkit: dict, anchor: dict, max_other: float = MAX_OTHER_CORES) -> dict:
    """A pair's record: both runs, the ratios sphkit / anchor of every figure and whether
    it was disturbed (``other_cores`` above ``max_other`` in either run), with the reason."""
    why = [f"{name}: other processes used {r['other_cores']:.3f} cores (> {max_other:g})"
           for name, r in (("sphkit", sphkit), ("anchor", anchor))
           if r["other_cores"] > max_other]
    fs, fa = figures(sphkit), figures(anchor)
    return {"sphkit": {**sphkit, **fs}, "anchor": {**anchor, **fa},
            "ratios": {k: fs[k] / fa[k] for k in FIGURES if fa[k] > 0},
            "disturbed": bool(why), "why": "; ".join(why)}


def summarise(pairs: list[dict]) -> dict:
    """Ratios over the undisturbed pairs only: min, median, max of each, and how many pairs
    were kept and refused."""
    kept = [p for p in pairs if not p["disturbed"]]
    out: dict = {"kept": len(kept), "refused": len(pairs) - len(kept), "ratios": {}}
    for k in FIGURES:
        vals = [p["ratios"][k] for p in kept if k in p["ratios"]]
        if vals:
            out["ratios"][k] = {"min": min(vals), "median": statistics.median(vals),
                                "max": max(vals)}
    return out


def format_case(case: dict) -> str:
    """The printed report of one comparison: each run, each pair's ratios (a disturbed pair
    marked and left out), the summary, and the setup differences."""
    lines = [f"== {case['label']}: sphkit {case['sphkit_setup']['scheme']} vs "
             f"{case['anchor_setup']['code']} {case['anchor_setup']['scheme']} "
             f"({case['variant']} settings)"]
    head = (f"  {'pair':>4} {'code':<7} {'particles':>9} {'steps':>6} {'wall s':>8} "
            f"{'CPU s':>8} {'other cores':>11} {'sim s/wall s':>12} {'Mpart-steps/s':>13} "
            f"{'Mpart-steps/CPU s':>17}")
    lines.append(head)
    for i, p in enumerate(case["pairs"]):
        for code in p["order"]:
            r = p[code]
            lines.append(f"  {i:>4} {code:<7} {r['particles']:>9} {r['steps']:>6} "
                         f"{r['wall_s']:>8.2f} {r['cpu_s']:>8.2f} {r['other_cores']:>11.3f} "
                         f"{r['sim_s_per_wall_s']:>12.4g} "
                         f"{r['particle_steps_per_s'] / 1e6:>13.3f} "
                         f"{r['particle_steps_per_cpu_s'] / 1e6:>17.3f}")
        rat = "  ".join(f"{LABELS[k]} {v:.3f}" for k, v in p["ratios"].items())
        mark = f"  DISTURBED, excluded ({p['why']})" if p["disturbed"] else ""
        lines.append(f"  {i:>4} sphkit/anchor: {rat}{mark}")
    s = case["summary"]
    lines.append(f"  pairs kept {s['kept']}, refused {s['refused']}")
    if s["ratios"]:
        for k, v in s["ratios"].items():
            lines.append(f"  {LABELS[k]:>24}: sphkit/anchor median {v['median']:.3f} "
                         f"(min {v['min']:.3f}, max {v['max']:.3f})")
    else:
        lines.append("  no undisturbed pair: no ratio reported")
    lines.append("  differences that tilt the comparison:")
    for d in case["differences"]:
        lines.append(f"    - {d['setting']}: sphkit {d['sphkit']}; {case['anchor_setup']['code']} "
                     f"{d['anchor']} ({d['tilt']})")
    return "\n".join(lines)


#: the settings compared between the two setups: (key, what it is, how a difference tilts)
SETTINGS = (
    ("kernel", "kernel", "support and cost per pair differ by kernel"),
    ("h_over_dx", "h / dx", "pairs per particle grow as (h/dx)^2"),
    ("support_over_dx", "kernel support / dx", "pairs per particle grow as its square"),
    ("h_varies", "variable h", "updating h from the density is extra work per step, and "
                                "a varying h changes the pair count"),
    ("cfl", "CFL factor", "a larger factor takes fewer steps per simulated second"),
    ("fixed_dt", "fixed dt (s)", "a fixed step against an adaptive one"),
    ("integrator", "integrator", "force evaluations per step"),
    ("dt_ramp_steps", "time step ramped up over the first steps", "smaller steps at the "
                                                                   "start of the code that "
                                                                   "ramps"),
    ("xsph_eps", "XSPH", "an extra velocity-averaging pass in the code that has it"),
    ("artificial_viscosity", "artificial viscosity alpha", "a term in the force loop"),
    ("delta_sph", "delta-SPH", "a density-diffusion term in the pair loop of the code that "
                               "has it"),
    ("wall_rows", "wall rows", "more wall particles: more work, counted in particle-steps "
                               "but not in simulated s per wall s"),
    ("output", "output in the timed window", "writing costs the code that writes"),
    ("neighbour_rebuild", "neighbour rebuild rule", "a rebuild every step costs a search "
                                                    "per step; a skin costs extra pairs"),
)


def differences(sphkit: dict, anchor: dict) -> list[dict]:
    """Every compared setting where the two setups differ, and the measured ones: mean dt,
    force evaluations per step, particles and what the timed window holds. ``sphkit`` and
    ``anchor`` are run dicts with a ``settings`` dict each."""
    a, b = sphkit["settings"], anchor["settings"]
    out = []
    for key, what, tilt in SETTINGS:
        va, vb = a.get(key), b.get(key)
        if key == "kernel" and KERNELS.get(vb) == va:  # one function, two names
            continue
        same = (va == vb or (isinstance(va, float) and isinstance(vb, float)
                             and abs(va - vb) <= 1e-6 * max(abs(va), abs(vb))))
        if not same:
            out.append({"setting": what, "sphkit": _show(va), "anchor": _show(vb),
                        "tilt": tilt})
    da = sphkit["sim_time"] / max(sphkit["steps"], 1)
    db = anchor["sim_time"] / max(anchor["steps"], 1)
    if abs(da / db - 1) > 0.01:
        out.append({"setting": "mean dt (measured, s)", "sphkit": f"{da:.3g}",
                    "anchor": f"{db:.3g}", "tilt": f"sphkit's step is {da / db:.2f}x the "
                    "anchor's: simulated s per wall s scales with it"})
    ea, eb = sphkit.get("evaluations_per_step"), anchor.get("evaluations_per_step")
    if ea is not None and eb is not None and abs(ea - eb) > 0.05:
        out.append({"setting": "force evaluations per step (measured)", "sphkit": f"{ea:g}",
                    "anchor": f"{eb:.2f}", "tilt": "each evaluation is a pass over the pairs"})
    if sphkit["particles"] != anchor["particles"]:
        out.append({"setting": "particles", "sphkit": str(sphkit["particles"]),
                    "anchor": str(anchor["particles"]),
                    "tilt": "simulated s per wall s favours the smaller count; particle-steps"
                            " per s does not"})
    out.append({"setting": "timed window", "sphkit": "the whole run call: initialisation, "
                "first and last frame, probes, health checks, file close",
                "anchor": "Solver.solve() only", "tilt": "against sphkit"})
    return out


def _show(v: object) -> str:
    if v is None:
        return "none"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


#: sphkit's kernel for an anchor's kernel class (PySPH's WendlandQuintic is Wendland C2 in
#: 2D); an anchor kernel missing here keeps sphkit's own in the equal variant
KERNELS = {"WendlandQuintic": "wendland_c2", "CubicSpline": "cubic_spline"}
#: support radius in h of the anchors' kernels and of sphkit's
ANCHOR_SUPPORT = {"WendlandQuintic": 2.0, "CubicSpline": 2.0, "QuinticSpline": 3.0}
SPHKIT_SUPPORT = {"wendland_c2": 2.0, "cubic_spline": 2.0}


def equal_overrides(scheme: str, anchor: dict, sphkit_kernel: str = "wendland_c2") -> dict:
    """sphkit config overrides that match the anchor run's settings where sphkit has the
    knob: the kernel and h/dx (a kernel sphkit lacks: ``sphkit_kernel`` kept, at the h/dx
    that gives the anchor's support radius in dx), wall rows, the CFL factor (wcsph) and a
    fixed step (when the anchor's step did not vary)."""
    s = anchor["settings"]
    out: dict = {}
    kernel, hdx = s.get("kernel"), s.get("h_over_dx")
    if kernel in KERNELS:
        out["kernel.name"] = KERNELS[kernel]
        if hdx:
            out["kernel.h_over_dx"] = round(float(hdx), 6)
    elif hdx and kernel in ANCHOR_SUPPORT and sphkit_kernel in SPHKIT_SUPPORT:
        out["kernel.h_over_dx"] = round(
            float(hdx) * ANCHOR_SUPPORT[kernel] / SPHKIT_SUPPORT[sphkit_kernel], 6)
    if s.get("wall_rows"):
        out["boundary.layers"] = int(s["wall_rows"])
    if scheme == "wcsph" and isinstance(s.get("cfl"), (int, float)):
        out["scheme.cfl"] = float(s["cfl"])
    lo, hi = anchor.get("dt_min"), anchor.get("dt_max")
    if scheme == "isph" and lo and hi and abs(hi / lo - 1) < 1e-9:
        out["run.dt"] = float(lo)
    return out
