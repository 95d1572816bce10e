"""The layout picture of docs/geometry.md: the particles that examples/geometry_obstacle.toml
lays out, before any step, with the outline of every block of its config.

Usage (from the repository root)::

    python docs/scripts/geometry_layout.py     # writes docs/geometry_layout.png

Fluid particles are coloured by the block that keeps them (the first listed wins an
overlap), wall particles grey; each block's outline is drawn dashed, so the fluid removed
where the floor layer overlaps the column and the wedge shows as the empty space inside the
outlines. The scene is built at dx = 0.02 m (the example's dx is 0.01 m) so single particles
can be seen; the script prints the particle count of each block.
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "examples" / "geometry_obstacle.toml"
OUT = ROOT / "docs" / "geometry_layout.png"
DX = 0.02  # m


def outline(block: dict) -> list[tuple[float, float]]:
    """The closed outline (m) of a block of the geometry scene's config."""
    if block["shape"] == "polygon":
        pts = [tuple(v) for v in block["vertices"]]
    else:
        x0, y0, x1, y1 = block["x0"], block["y0"], block["x1"], block["y1"]
        pts = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    return [*pts, pts[0]]


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sphkit.engine.assembly import build_scene
    from sphkit.engine.config import load_config

    cfg = load_config(CONFIG, overrides={"scene.dx": DX})
    setup = build_scene(cfg)
    raw = cfg.scene.options.model_dump()
    fig, ax = plt.subplots(figsize=(9.6, 5.0), dpi=80)
    colours = ["tab:blue", "tab:cyan"]
    fluid = [b for b in setup.blocks if b.kind == "fluid"]
    for i, (block, spec) in enumerate(zip(fluid, raw["fluids"], strict=True)):
        ax.scatter(block.pos[:, 0], block.pos[:, 1], s=9, color=colours[i % 2],
                   label=f"fluids[{i}] ({spec['shape']}): {len(block.pos)} particles")
        print(f"fluids[{i}]: {len(block.pos)} particles")
    walls = [b for b in setup.blocks if b.kind == "wall"]
    for block in walls:
        ax.scatter(block.pos[:, 0], block.pos[:, 1], s=9, color="0.6",
                   label=f"walls: {len(block.pos)} particles")
        print(f"walls: {len(block.pos)} particles")
    for i, spec in enumerate(raw["fluids"]):
        xs, ys = zip(*outline(spec), strict=True)
        ax.plot(xs, ys, "--", color=colours[i % 2], lw=1.2)
    for spec in raw["walls"]:
        xs, ys = zip(*outline(spec), strict=True)
        ax.plot(xs, ys, "--", color="k", lw=1.0)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"examples/geometry_obstacle.toml at dx = {DX} m: the blocks (dashed) and "
                 "the particles laid out", fontsize=10)
    ax.legend(loc="upper center", fontsize=8)
    fig.tight_layout()
    tmp = OUT.with_suffix(".rgba.png")
    fig.savefig(tmp)
    plt.close(fig)
    from PIL import Image

    with Image.open(tmp) as im:
        im.convert("RGB").quantize(256).save(OUT, optimize=True)
    tmp.unlink()
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
