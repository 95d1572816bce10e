"""The scene kit: named checks of a scene plugin's geometry, domain, periodicity and probes.

The geometry checks call ``build`` with the context a config makes (wall layers of the
boundary, h/dx, materials, gravity) and look at the particles it lays out; the probe check
assembles the scene with a scheme (default ``wcsph``) and evaluates every probe once.
Lengths in m.

=====================  ==========================================================================
check                  what is asserted
=====================  ==========================================================================
builds                 ``build`` returns a SceneSetup; two builds give identical particles
scales                 dx = ``Scene.dx(options)`` > 0; velocity and length scales finite, > 0;
                       domain intervals increasing
blocks_well_formed     kinds fluid / wall / body; positions (n, 2) finite; vel and pressure
                       one row per particle; every fluid block non-empty
materials_named        every fluid block's material is one the context defines; body blocks
                       carry a label and a density > 0
no_overlap             no two particles (of any kinds, across periodic seams too) closer than
                       ``min_distance`` dx (default 0.5): no duplicates, no wall in the fluid
inside_domain          every particle, walls and bodies included, inside the domain
periodic_closes        a periodic interval is a whole number of dx (to 1e-6), holds every
                       particle, and the lattice closes across it: the gap between the last
                       and first particles across the seam is within [0.5, 1.5] dx
probes_finite          probe names unique and non-empty, units strings; each evaluates to
                       finite values (one per point when it has points) on the assembled
                       simulation after ``initialise()``
=====================  ==========================================================================
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from sphkit.api.plugins import Scene, SceneSetup

from ._common import (
    Check,
    as_params,
    cached,
    make_config,
    metadata_check,
    options_checks,
    registry_with,
    xfail_marks,
)

#: "a whole number of spacings" to this relative tolerance
WHOLE = 1e-6
#: the gap across a periodic seam must lie in this range, in dx
SEAM_GAP = (0.5, 1.5)


def default_materials(scene_cls: type[Scene], options: Mapping[str, Any]) -> list[str]:
    """Material names a scene's options refer to: string options whose description starts
    with "material" (their value, else their default)."""
    names = []
    for name, info in scene_cls.Options.model_fields.items():
        if (info.description or "").lower().startswith("material") and info.annotation is str:
            value = options.get(name, info.alias and options.get(info.alias)) or info.default
            if isinstance(value, str) and value and value not in names:
                names.append(value)
    return names


def _scene_check_functions(cls: type[Scene], options: Mapping[str, Any],
                           config: Mapping[str, Any], min_distance: float) -> list[Check]:
    opts = dict(options)
    registry = cached(lambda: registry_with(cls))
    mats = [{"name": m, "density": 1000.0} for m in default_materials(cls, opts)]
    raw = {"scene": {"name": cls.name, **opts},
           "materials": mats or [{"name": "fluid", "density": 1000.0}], **dict(config)}

    def config_() -> Any:
        return make_config(raw, registry())

    cfg = cached(config_)

    def build() -> tuple[SceneSetup, Any]:
        from sphkit.engine.assembly import scene_context

        c = cfg()
        ctx = scene_context(c)
        return c.scene.cls.build(c.scene.options, ctx), ctx

    built = cached(build)

    def setup() -> SceneSetup:
        return built()[0]

    def all_particles() -> tuple[np.ndarray, np.ndarray]:
        s = setup()
        blocks = [b for b in s.blocks if len(b.pos)]
        pos = np.concatenate([np.asarray(b.pos, float).reshape(-1, 2) for b in blocks])
        kinds = np.concatenate([np.full(len(b.pos), b.kind, dtype=object) for b in blocks])
        return pos, kinds

    def builds() -> None:
        s = setup()
        assert isinstance(s, SceneSetup), f"{cls.name}: build() returned {type(s).__name__}"
        again, _ = build()  # a second, uncached build
        assert len(again.blocks) == len(s.blocks) and all(
            np.array_equal(a.pos, b.pos) for a, b in zip(again.blocks, s.blocks, strict=True)
        ), f"{cls.name}: two builds with the same options gave different particles"

    def scales() -> None:
        s = setup()
        dx = cls.dx(cfg().scene.options)
        assert math.isfinite(s.dx) and s.dx > 0, f"{cls.name}: setup.dx = {s.dx!r} m"
        assert math.isclose(s.dx, dx, rel_tol=1e-12), \
            f"{cls.name}: setup.dx = {s.dx!r} m but Scene.dx(options) = {dx!r} m"
        for what in ("velocity_scale", "length_scale"):
            v = getattr(s, what)
            assert math.isfinite(v) and v > 0, f"{cls.name}: {what} = {v!r} must be finite, > 0"
        for axis, (lo, hi) in zip("xy", s.domain, strict=True):
            assert math.isfinite(lo) and math.isfinite(hi) and lo < hi, \
                f"{cls.name}: domain along {axis} is [{lo!r}, {hi!r}] m (need lo < hi)"

    def blocks_well_formed() -> None:
        s = setup()
        assert s.blocks, f"{cls.name}: no blocks"
        for i, b in enumerate(s.blocks):
            where = f"{cls.name}: block {i} ({b.kind} {b.material or b.body!r})"
            assert b.kind in ("fluid", "wall", "body"), f"{where}: kind must be fluid/wall/body"
            pos = np.asarray(b.pos, dtype=float)
            assert pos.ndim == 2 and pos.shape[1] == 2, f"{where}: pos has shape {pos.shape}"
            assert np.isfinite(pos).all(), f"{where}: positions not finite"
            if b.kind == "fluid":
                assert len(pos), f"{where}: an empty fluid block (dimensions against dx?)"
            if b.vel is not None:
                v = np.asarray(b.vel, dtype=float)
                assert v.shape == pos.shape and np.isfinite(v).all(), \
                    f"{where}: vel must be finite with shape {pos.shape}, got {v.shape}"
            if b.pressure is not None:
                p = np.asarray(b.pressure, dtype=float)
                assert p.shape == (len(pos),) and np.isfinite(p).all(), \
                    f"{where}: pressure must be finite with shape ({len(pos)},), got {p.shape}"

    def materials_named() -> None:
        s, ctx = built()
        for i, b in enumerate(s.blocks):
            if b.kind == "fluid":
                assert b.material in ctx.materials, (
                    f"{cls.name}: fluid block {i} uses material {b.material!r}, not one the "
                    f"context defines ({', '.join(ctx.materials)})")
            if b.kind == "body":
                assert b.body, f"{cls.name}: body block {i} has no label (Block.body)"
                assert b.density is not None and b.density > 0, \
                    f"{cls.name}: body block {b.body!r} needs density > 0, got {b.density!r}"

    def no_overlap() -> None:
        from scipy.spatial import cKDTree

        s = setup()
        pos, kinds = all_particles()
        r = min_distance * s.dx
        pts, orig = [pos], [np.arange(len(pos))]
        for axis, per in enumerate(s.periodic):
            if per is None:
                continue
            lo, hi = per
            P = hi - lo
            base, idx = np.concatenate(pts), np.concatenate(orig)
            for sign, near in ((1.0, base[:, axis] < lo + r), (-1.0, base[:, axis] > hi - r)):
                ghost = base[near].copy()
                ghost[:, axis] += sign * P
                pts.append(ghost)
                orig.append(idx[near])
        allp, idx = np.concatenate(pts), np.concatenate(orig)
        pairs = cKDTree(allp).query_pairs(r, output_type="ndarray")
        if len(pairs):
            i, j = idx[pairs[:, 0]], idx[pairs[:, 1]]
            d = np.linalg.norm(allp[pairs[:, 0]] - allp[pairs[:, 1]], axis=1)
            k = int(np.argmin(d))
            raise AssertionError(
                f"{cls.name}: {len(pairs)} particle pairs closer than {min_distance} dx = "
                f"{r:.4g} m; closest: {kinds[i[k]]} at {pos[i[k]].tolist()} and {kinds[j[k]]} "
                f"at {pos[j[k]].tolist()} ({d[k] / s.dx:.3g} dx apart): overlapping blocks "
                "or duplicated particles")

    def inside_domain() -> None:
        s = setup()
        pos, kinds = all_particles()
        (x0, x1), (y0, y1) = s.domain
        out = (pos[:, 0] < x0) | (pos[:, 0] > x1) | (pos[:, 1] < y0) | (pos[:, 1] > y1)
        if out.any():
            k = int(np.flatnonzero(out)[0])
            raise AssertionError(
                f"{cls.name}: {int(out.sum())} particles outside the domain [{x0:g}, {x1:g}] x "
                f"[{y0:g}, {y1:g}] m, e.g. a {kinds[k]} particle at {pos[k].tolist()}")

    def periodic_closes() -> None:
        s = setup()
        pos, _ = all_particles()
        for axis, per in enumerate(s.periodic):
            if per is None:
                continue
            lo, hi = per
            name = "xy"[axis]
            n = (hi - lo) / s.dx
            assert hi > lo and abs(n - round(n)) <= WHOLE * max(1.0, n), (
                f"{cls.name}: the periodic interval along {name}, [{lo!r}, {hi!r}] m, is "
                f"{n:.8g} spacings dx = {s.dx!r} m, not a whole number")
            c = pos[:, axis]
            eps = 1e-9 * s.dx
            assert np.all((c >= lo - eps) & (c < hi + eps)), (
                f"{cls.name}: particles outside the periodic interval [{lo!r}, {hi!r}) m "
                f"along {name} (from {c.min()!r} to {c.max()!r})")
            low, high = c[c < lo + 2 * s.dx], c[c > hi - 2 * s.dx]
            if len(low) and len(high):
                gap = ((low.min() - lo) + (hi - high.max())) / s.dx
                assert SEAM_GAP[0] <= gap <= SEAM_GAP[1], (
                    f"{cls.name}: the lattice does not close across the periodic seam along "
                    f"{name}: the last and first particles are {gap:.4g} dx apart across it "
                    f"(expected about 1 dx)")

    def probes_finite() -> None:
        from sphkit.engine.assembly import assemble

        c = cfg()
        sim = assemble(c, registry=registry())
        sim.scheme.initialise()
        probes = sim.setup.probes
        names = [p.name for p in probes]
        assert len(set(names)) == len(names), f"{cls.name}: probe names repeat: {names}"
        for p in probes:
            assert isinstance(p.name, str) and p.name, f"{cls.name}: a probe has no name"
            assert isinstance(p.units, str), f"{cls.name}: probe {p.name!r} units not a string"
            value = np.asarray(p(sim), dtype=float)
            assert np.isfinite(value).all(), \
                f"{cls.name}: probe {p.name!r} evaluates to {value!r} on the initial state"
            if p.points is not None:
                pts = np.asarray(p.points)
                assert value.shape == (len(pts),), (
                    f"{cls.name}: probe {p.name!r} has {len(pts)} points but returned shape "
                    f"{value.shape}")

    return [metadata_check(cls, "scene"), *options_checks(cls, opts),
            ("builds", builds), ("scales", scales),
            ("blocks_well_formed", blocks_well_formed), ("materials_named", materials_named),
            ("no_overlap", no_overlap), ("inside_domain", inside_domain),
            ("periodic_closes", periodic_closes), ("probes_finite", probes_finite)]


def scene_checks(scene_cls: type[Scene], options: Mapping[str, Any] | None = None,
                 config: Mapping[str, Any] | None = None, min_distance: float = 0.5,
                 label: str | None = None, xfail: Mapping[str, str] | None = None
                 ) -> list[Any]:
    """The conformance checks of a scene plugin, as ``pytest.param`` objects.

    ``options`` is the scene table (without ``name``; default: the scene's defaults).
    ``config`` holds other top-level config tables the scene needs (e.g. ``gravity``,
    ``materials``, ``bodies``, ``scheme``); by default each material the options name
    (:func:`default_materials`) is defined at 1000 kg/m^3, gravity is (0, -9.81) m/s^2 and
    the scheme, kernel and boundary are the config defaults. ``min_distance`` is the closest
    two particles may be, in dx. ``xfail`` maps a check name to why it is known to fail.
    """
    label = label or scene_cls.name or scene_cls.__qualname__
    return as_params(label, _scene_check_functions(scene_cls, options or {}, config or {},
                                                   min_distance), xfail_marks(xfail))
