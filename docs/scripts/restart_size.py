"""The size the restart state adds to a run file (docs/continue.md, 'What it costs').

Runs the WCSPH and ISPH dam-break examples at a coarse resolution with run.restart =
"frames" and "off" and writes the table between the markers of docs/continue.md.

    python docs/scripts/restart_size.py
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")

import sphkit  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "continue.md"
MARK = "<!-- restart-size -->"
CASES = (("dam_break.toml", "WCSPH dam break"), ("dam_break_isph.toml", "ISPH dam break"))
DX = 0.01  # m
RUN = {"scene.dx": DX, "run.end_time": 0.1, "run.output_interval": 0.02,
       "run.progress": False}


def measure() -> list[tuple[str, int, int, int, int]]:
    """(case, particles, frames, bytes with restart state, bytes without)."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for example, label in CASES:
            sizes = []
            for mode in ("frames", "off"):
                out = Path(tmp) / f"{mode}.nc"
                ds = sphkit.run(ROOT / "examples" / example, output=out,
                                overrides={**RUN, "run.restart": mode}, overwrite=True)
                sizes.append(out.stat().st_size)
            rows.append((label, ds.sizes["particle"], ds.sizes["time"], *sizes))
    return rows


def render(rows: list[tuple[str, int, int, int, int]]) -> str:
    lines = [f"| case (dx = {DX} m, {RUN['run.end_time']} s) | particles | frames | file, "
             "restart 'frames' | file, restart 'off' | restart state per frame and particle |",
             "|---|---|---|---|---|---|"]
    for label, n, frames, on, off in rows:
        per = (on - off) / (frames * n)
        lines.append(f"| {label} | {n} | {frames} | {on / 1e6:.2f} MB | {off / 1e6:.2f} MB | "
                     f"{per:.0f} bytes |")
    return "\n".join(lines)


def main() -> int:
    table = render(measure())
    text = PAGE.read_text()
    new = re.sub(rf"{re.escape(MARK)}.*?(?=\n\n)", f"{MARK}\n{table}", text, count=1,
                 flags=re.S)
    PAGE.write_text(new)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
