"""One picture of the particles of every example: docs/examples.md and docs/examples/*.png.

Each examples/*.toml that is a run config (not a study: no ``base`` key) is run at the coarse
resolution and short end time of ``SETTINGS`` (``--set`` overrides, listed on the page), and
one snapshot of its last frame is drawn with :func:`sphkit.post.snapshots.plot_snapshots`.
The page gives, per example, the header comment of its config (what it is), the command that
runs it, the picture and the commands that made the picture.

Usage (from the repository root)::

    python docs/scripts/example_pictures.py              # every example, then the page
    python docs/scripts/example_pictures.py dam_break    # some (the page keeps the others)
    python docs/scripts/example_pictures.py --page-only  # the page from examples.json

The docs site build (``mkdocs build``, docs/hooks/sphkit_site.py) runs every example the same way
into a build folder and shows those fresh pictures, so a broken example breaks the build.

Every example, run one after another in one process, took 10 to 20 minutes on a loaded
shared machine (numba compilation included); examples.json records each run's particles,
steps and last frame time, and the page is rendered from it.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
OUT = ROOT / "docs" / "examples"
PAGE = ROOT / "docs" / "examples.md"
RESULTS = OUT / "examples.json"
DPI = 80

#: example -> (``--set`` overrides for a coarse, short run, colour field of the picture)
SETTINGS: dict[str, tuple[dict[str, object], str]] = {
    "dam_break": ({"scene.dx": 0.0146, "run.end_time": 0.3, "run.output_interval": 0.05},
                  "speed"),
    "dam_break_isph": ({"scene.dx": 0.0146, "run.end_time": 0.3, "run.output_interval": 0.05},
                       "speed"),
    "heinrich": ({"scene.dx": 0.04, "run.end_time": 0.6, "run.output_interval": 0.1},
                 "speed"),
    "hydrostatic_tank": ({"scene.dx": 0.04, "run.end_time": 1.0, "run.output_interval": 0.25},
                         "p"),
    "hydrostatic_tank_carreau": ({"scene.dx": 0.05, "run.end_time": 2.0,
                                  "run.output_interval": 0.5}, "p"),
    "landslide": ({"scene.dx": 0.04, "run.end_time": 0.4, "run.output_interval": 0.1},
                  "speed"),
    "lid_driven_cavity": ({"scene.dx": 0.05, "run.end_time": 3.0, "run.output_interval": 1.0},
                          "speed"),
    "lid_driven_cavity_re1000": ({"scene.dx": 0.05, "run.end_time": 3.0,
                                  "run.output_interval": 1.0}, "speed"),
    "poiseuille": ({"scene.dx": 1.0e-4, "run.end_time": 3.0e-3, "run.output_interval": 1.0e-3},
                   "u"),
    "poiseuille_carreau": ({"scene.dx": 1.0e-4, "run.end_time": 3.0e-3,
                            "run.output_interval": 1.0e-3}, "mu"),
    "geometry_obstacle": ({"scene.dx": 0.02, "run.end_time": 0.6, "run.output_interval": 0.1},
                          "speed"),
    "couette": ({"scene.dx": 1.0e-4, "run.end_time": 2.0e-3, "run.output_interval": 5.0e-4},
                "u"),
    "two_fluids_sand_water": ({"run.end_time": 1.0, "run.output_interval": 0.25}, "p"),
    "taylor_green": ({"scene.dx": 0.05, "run.end_time": 0.5, "run.output_interval": 0.1},
                     "speed"),
}


def run_configs() -> list[Path]:
    """Every example that is a run config (a study names a ``base``)."""
    files = sorted(EXAMPLES.glob("*.toml"))
    return [p for p in files if "base" not in tomllib.loads(p.read_text())]


def header(path: Path) -> str:
    """The config's leading comment, without its ``Run:`` lines, as one paragraph."""
    lines = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        text = line.lstrip("#").strip()
        if text.startswith("Run:"):
            continue
        lines.append(text)
    return " ".join(t for t in lines if t)


def _set_args(over: dict[str, object]) -> str:
    return " ".join(f"--set {k}={v!r}" for k, v in sorted(over.items()))


def picture(name: str, workdir: Path, out: Path = OUT) -> dict:
    """Run one example coarsely and draw its last frame as ``out/<name>.png``; return what the
    page reports (particles, steps, status, last time, field, overrides, wall time in s)."""
    import time

    import sphkit
    from sphkit.post.snapshots import plot_snapshots

    over, field = SETTINGS[name]
    nc = workdir / f"{name}.nc"
    t0 = time.perf_counter()
    ds = sphkit.run(EXAMPLES / f"{name}.toml", output=nc,
                    overrides={**over, "run.progress": False})
    t_last = float(ds["time"].values[-1])
    info = {"particles": int(ds.sizes["particle"]), "steps": int(ds.attrs["steps"]),
            "status": str(ds.attrs["status"]), "time": t_last, "field": field,
            "overrides": over}
    ds.close()
    for old in out.glob(f"{name}_*.png"):
        old.unlink()
    (png,) = plot_snapshots(nc, field=field, times=[t_last], directory=out, dpi=DPI)
    final = out / f"{name}.png"
    _small_png(png, final)
    png.unlink()
    info["png"] = final.name
    info["png_bytes"] = final.stat().st_size
    info["seconds"] = round(time.perf_counter() - t0, 1)
    return info


def run_examples(names: list[str], out: Path, log=print) -> dict[str, dict]:
    """Run the named examples one after another (in this process, so numba's compiled loops
    are shared) and draw their pictures into ``out``; ``log`` gets one line per example."""
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            r = results[name] = picture(name, Path(tmp), out)
            log(f"{name}: {r['particles']} particles, {r['steps']} steps, {r['status']}, "
                f"{r['png_bytes']} bytes, {r['seconds']:.0f} s")
    return results


def _small_png(src: Path, dst: Path) -> None:
    """Save ``src`` as a 256-colour PNG (about a third of the size of matplotlib's RGBA)."""
    from PIL import Image

    with Image.open(src) as im:
        im.convert("RGB").quantize(256).save(dst, optimize=True)


def render(results: dict[str, dict], *, site: bool = False) -> str:
    """docs/examples.md from the recorded results; ``site``: the docs site's version, with
    each config shown verbatim and links into the site instead of the repository."""
    examples = "`sphkit examples`" if site else "[examples/](../examples/)"
    out = ["# Examples",
           "",
           f"Every run config in {examples}, with one picture of its particles",
           "(fluid and body particles coloured by a field, wall particles grey). The pictures",
           "come from coarse, short runs, so they show what each scene is, not its validated",
           "result: [validation/](validation/README.md) has those. They are made by",
           "`python docs/scripts/example_pictures.py`, which runs each example with the",
           "overrides listed under its picture, draws the last frame with `sphkit plot` and",
           "saves it as a 256-colour PNG ([visualise.md](visualise.md) tells how to draw,",
           "animate and export any run); the docs site's build runs them all again, so every",
           "picture there comes from the example as it is. `sphkit examples NAME` copies an",
           "example out of an installed sphkit.",
           "The studies (`sphkit compare` files naming a `base`) are in [studies.md](studies.md)"
           + ("; the site's build validates each of their cases without running them." if site
              else "."),
           ""]
    for path in run_configs():
        name = path.stem
        r = results.get(name)
        out += [f"## {name}", "", header(path), "", "```bash",
                f"sphkit run examples/{name}.toml", "```", ""]
        if site:
            out += [f'??? note "{name}.toml"', "", "    ```toml",
                    *[f"    {line}".rstrip() for line in path.read_text().splitlines()],
                    "    ```", ""]
        if r is None:
            out += ["(no picture yet: run `python docs/scripts/example_pictures.py "
                    f"{name}`)", ""]
            continue
        field = r["field"]
        out += [f"![{name}: particles at t = {r['time']:.4g} s coloured by {field}]"
                f"(examples/{r['png']})", "",
                f"Picture: {r['particles']} particles, {r['steps']} steps to "
                f"t = {r['time']:.4g} s ({r['status']}), coloured by `{field}`, made with",
                "", "```bash",
                f"sphkit run examples/{name}.toml {_set_args(r['overrides'])} -o {name}.nc",
                f"sphkit plot {name}.nc --field {field} --times {r['time']:.6g} --dpi {DPI}",
                "```", ""]
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="examples to redo (default: every one)")
    ap.add_argument("--page-only", action="store_true", help="rewrite the page from JSON")
    args = ap.parse_args()
    os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")
    results = json.loads(RESULTS.read_text()) if RESULTS.is_file() else {}
    configs = check_settings()
    names = args.names or configs
    unknown = sorted(set(names) - set(configs))
    if unknown:
        raise SystemExit(f"not a run example: {unknown}; run examples are {configs}")
    if not args.page_only:
        for name, r in run_examples(names, OUT).items():
            r.pop("seconds")  # a timing on a shared machine: printed, not recorded
            results[name] = r
        RESULTS.write_text(json.dumps(results, indent=1, sort_keys=True) + "\n")
    PAGE.write_text(render(results))
    print(f"wrote {PAGE}")


def check_settings() -> list[str]:
    """The run examples' names; every one must have its coarse settings in SETTINGS."""
    configs = [p.stem for p in run_configs()]
    missing = sorted(set(configs) - set(SETTINGS))
    if missing:
        raise SystemExit(f"no picture settings for {missing}: add them to SETTINGS")
    return configs


if __name__ == "__main__":
    main()
