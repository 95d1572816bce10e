"""Which advice mends a failed ISPH pressure solve? Runs dam-break cases whose Poisson solve
fails (SolverError) and retries each with one remedy the error message could give: more
iterations, a stronger solver or preconditioner, a smaller time-step factor alpha. Prints,
per case and remedy, whether the run completes and the largest relative residual.

    python benchmarks/ppe_failure_advice.py [--end-time 0.1]
"""

from __future__ import annotations

import argparse
import tempfile
import warnings
from pathlib import Path

import numpy as np

import sphkit
from sphkit.api.errors import SolverError

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "dam_break_isph.toml"
L12 = 0.146 / 12

#: failing cases: a name and the overrides that make the solve fail
CASES = {
    "jacobi, 50 sweeps": {"scheme.ppe.solver": "jacobi", "scheme.ppe.max_iterations": 50},
    "bicgstab, no preconditioner, 5 iterations": {
        "scheme.ppe.preconditioner": "none", "scheme.ppe.max_iterations": 5},
    "bicgstab + jacobi preconditioner, 10 iterations, fail_residual 1e-3": {
        "scheme.ppe.preconditioner": "jacobi", "scheme.ppe.max_iterations": 10,
        "scheme.ppe.fail_residual": 1e-3},
}


def remedies(case: dict) -> dict[str, dict]:
    its = case.get("scheme.ppe.max_iterations", 1000)
    return {
        "as is": {},
        "max_iterations x 10": {"scheme.ppe.max_iterations": its * 10},
        "solver = direct": {"scheme.ppe.solver": "direct"},
        "preconditioner = aggregation": {"scheme.ppe.solver": "bicgstab",
                                         "scheme.ppe.preconditioner": "aggregation"},
        "alpha 0.25 -> 0.1": {"scheme.alpha": 0.1},
        "alpha 0.25 -> 0.05": {"scheme.alpha": 0.05},
    }


def attempt(over: dict, end_time: float) -> str:
    base = {"scene.dx": L12, "run.end_time": end_time, "run.output_interval": end_time,
            "run.progress": False}
    cfg = sphkit.load_config(EXAMPLE, overrides={**base, **over})
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            ds = sphkit.run(cfg, output=Path(tmp) / "run.nc")
        except SolverError as exc:
            msg = str(exc)
            return "fails: " + msg[msg.index("at step"):msg.index(" s:") + 2]
        res = float(np.nanmax(ds.step_ppe_residual.values))
        return f"completes ({ds.attrs['steps']} steps, largest residual {res:.2g})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--end-time", type=float, default=0.1)
    args = ap.parse_args()
    print("| failing case | remedy | result |")
    print("|---|---|---|")
    for name, case in CASES.items():
        for remedy, over in remedies(case).items():
            print(f"| {name} | {remedy} | {attempt({**case, **over}, args.end_time)} |",
                  flush=True)


if __name__ == "__main__":
    main()
