"""Measure WCSPH's numerical viscosity on the inviscid Taylor-Green vortex and compare it with
the estimate ``sphkit plan`` states, nu_art = alpha h c0 / 8 (Monaghan 2005, 2D).

The mean kinetic energy of the Taylor-Green vortex in a periodic square of side L decays as
exp(-16 pi^2 nu t / L^2); a least-squares fit of ln E(t) over the run gives the effective
nu of a run with no physical viscosity (mu = 0). The run without artificial viscosity gives
the scheme's own dissipation (discretisation, particle shifting); the artificial viscosity's
share is the difference. Prints a markdown table (docs/health.md quotes it):

    python docs/scripts/numerical_viscosity.py [--dx 0.05 0.025] [--alpha 0 0.05 0.1 0.2]
"""

from __future__ import annotations

import argparse
import math
import tempfile
import warnings
from pathlib import Path

import numpy as np

import sphkit

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "taylor_green.toml"


def effective_viscosity(dx: float, alpha: float, end_time: float) -> tuple[float, float]:
    """(nu_eff fitted from the kinetic-energy decay, m^2/s; h c0 / 8, m^2/s)."""
    over = {"scene.dx": dx, "run.end_time": end_time, "run.output_interval": end_time,
            "run.probe_interval": end_time / 50, "run.progress": False,
            "materials.fluid.rheology.mu": 0.0, "scheme.artificial_viscosity": alpha}
    cfg = sphkit.load_config(EXAMPLE, overrides=over)
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = sphkit.run(cfg, output=Path(tmp) / "tg.nc")
    t = ds.probe_time.values
    e = ds.kinetic_energy.values
    slope = np.polyfit(t, np.log(e / e[0]), 1)[0]
    L = 1.0
    nu = -slope * L**2 / (16 * math.pi**2)
    h = cfg.kernel.h_over_dx * dx
    c0 = ds.attrs.get("sound_speed") or float(ds.sound_speed.values[0])
    return nu, h * c0 / 8.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dx", type=float, nargs="+", default=[0.05, 0.025])
    ap.add_argument("--alpha", type=float, nargs="+", default=[0.0, 0.05, 0.1, 0.2])
    ap.add_argument("--end-time", type=float, default=1.0)
    args = ap.parse_args()
    print("| dx (m) | alpha | nu_eff measured (m^2/s) | minus alpha = 0 | alpha h c0 / 8 | "
          "ratio |")
    print("|---|---|---|---|---|---|")
    for dx in args.dx:
        base = None
        for alpha in args.alpha:
            nu, hc8 = effective_viscosity(dx, alpha, args.end_time)
            if base is None:
                base = nu
            est = alpha * hc8
            extra = nu - base
            ratio = f"{extra / est:.2f}" if est > 0 else "-"
            print(f"| {dx:g} | {alpha:g} | {nu:.3e} | {extra:.3e} | {est:.3e} | {ratio} |",
                  flush=True)


if __name__ == "__main__":
    main()
