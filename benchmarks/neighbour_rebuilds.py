"""How often the neighbour list is rebuilt over a dam break, and why: steps per rebuild,
the largest displacement per step and the pairs listed, per span of T = t sqrt(2 g / L).

Usage: python benchmarks/neighbour_rebuilds.py [--scheme wcsph|isph] [--dx DX] [--skin F]
                                               [--end-time S] [--spans 6]

Counts only (no timing): the rebuilds follow from the rule (sphkit.sph.neighbors: a
particle moved half the skin since the last build) and the flow, the same on any machine.
The dam break is examples/dam_break.toml (wcsph) or examples/dam_break_isph.toml, the
Koshizuka & Oka column.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {"wcsph": ROOT / "examples" / "dam_break.toml",
            "isph": ROOT / "examples" / "dam_break_isph.toml"}


def measure(scheme: str, dx: float | None, skin: float | None, end: float | None) -> dict:
    from sphkit.api.particles import FLUID
    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config

    over = {"run.progress": False}
    if dx:
        over["scene.dx"] = dx
    if skin is not None:
        over["run.neighbor_skin"] = skin
    cfg = load_config(EXAMPLES[scheme], overrides=over)
    end = end or cfg.run.end_time
    sim = assemble(cfg)
    nb, ps, sc = sim.neighbors, sim.particles, sim.scheme
    sc.initialise()
    rows = []  # per step: t, dt, rebuilt, max fluid speed x dt / dx, pairs
    while sim.t < end:
        dt = sc.time_step()
        before = nb.builds
        fluid = ps.kind == FLUID
        vmax = float(np.sqrt(np.max(np.einsum("ij,ij->i", ps.vel[fluid], ps.vel[fluid]))))
        sc.step(dt)
        sim.t += dt
        sim.step += 1
        rows.append((sim.t, dt, nb.builds - before, vmax * dt / sim.dx, nb.pair_count))
    width = cfg.scene.options.column_width
    return {"rows": np.array(rows), "T_per_s": math.sqrt(2 * 9.81 / width),
            "skin_over_support": nb.skin / nb.cutoff, "skin_over_dx": nb.skin / sim.dx,
            "particles": len(ps), "scheme": scheme, "dx": sim.dx}


def spans_of(m: dict, spans: int) -> list[dict]:
    """Per span of T: steps, rebuilds, steps per rebuild, the largest and the mean of the
    per-step largest fluid displacement (in dx) and the listed pairs per particle."""
    r = m["rows"]
    tt = r[:, 0] * m["T_per_s"]  # T = t sqrt(2 g / L)
    edges = np.linspace(0.0, tt[-1], spans + 1)
    out = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        sel = (tt > a) & (tt <= b)
        n, k = int(sel.sum()), int(r[sel, 2].sum())
        out.append({"T": [float(a), float(b)], "steps": n, "rebuilds": k,
                    "steps_per_rebuild": n / k if k else None,
                    "max_u_dt_over_dx": float(r[sel, 3].max()),
                    "mean_u_dt_over_dx": float(r[sel, 3].mean()),
                    "pairs_per_particle": float(r[sel, 4].mean() / m["particles"])})
    return out


def report(m: dict, spans: int) -> str:
    r = m["rows"]
    tt = r[:, 0] * m["T_per_s"]  # T = t sqrt(2 g / L)
    edges = np.linspace(0.0, tt[-1], spans + 1)
    lines = [f"{m['scheme']}, {m['particles']} particles, dx = {m['dx']:.5g} m, skin "
             f"{m['skin_over_support']:g} x support = {m['skin_over_dx']:.3f} dx",
             f"  {'T span':>11} {'steps':>6} {'rebuilds':>8} {'steps/rebuild':>13} "
             f"{'max u dt/dx':>11} {'mean u dt/dx':>12} {'pairs/particle':>14}"]
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        sel = (tt > a) & (tt <= b)
        n, k = int(sel.sum()), int(r[sel, 2].sum())
        rate = f"{n / k:.1f}" if k else "inf"
        lines.append(f"  {a:5.2f}-{b:5.2f} {n:>6} {k:>8} {rate:>13} {r[sel, 3].max():>11.4f} "
                     f"{r[sel, 3].mean():>12.4f} {r[sel, 4].mean() / m['particles']:>14.1f}")
    n, k = len(r), int(r[:, 2].sum())
    lines.append(f"  whole run: {n} steps, {k} rebuilds, {n / max(k, 1):.1f} steps per rebuild")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scheme", choices=sorted(EXAMPLES), default="wcsph")
    ap.add_argument("--dx", type=float)
    ap.add_argument("--skin", type=float, help="run.neighbor_skin (fraction of the support)")
    ap.add_argument("--end-time", type=float, help="s (default: the example's)")
    ap.add_argument("--spans", type=int, default=6)
    ap.add_argument("--json", type=Path, help="also write the spans here (for "
                    "benchmarks/anchors/page.py --rebuilds)")
    args = ap.parse_args()
    m = measure(args.scheme, args.dx, args.skin, args.end_time)
    print(report(m, args.spans))
    if args.json:
        import json

        keep = {k: v for k, v in m.items() if k != "rows"}
        args.json.write_text(json.dumps({**keep, "steps": len(m["rows"]),
                                         "rebuilds": int(m["rows"][:, 2].sum()),
                                         "spans": spans_of(m, args.spans)}, indent=1))


if __name__ == "__main__":
    main()
