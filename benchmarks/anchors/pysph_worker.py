"""One timed run of PySPH's stock 2D dam break (``pysph.examples.dam_break_2d``), run by
PySPH's own python (the cached venv of ``pysph-install.sh``).

Usage: python pysph_worker.py [--fix-hm] [--label L] -- <dam_break_2d options>

``Application.setup()`` (which generates and compiles Cython on a cache miss) runs first and
untimed; then ``Solver.solve()`` alone is timed, with the load accounting of
:mod:`load` around it. Prints one line ``RESULT {json}`` with the figures and the settings
the run actually used (kernel, h/dx, CFL, integrator, XSPH, variable h, wall rows, output),
read from the objects PySPH built, so the report's list of differences is checked against
the run.

``--fix-hm``: the stock example computes h and m at import for its default dx, so ``--dx``
alone does not rescale them; the flag sets the module's h = hdx dx and m = rho0 dx^2 before
setup (what the project's earlier timing script did).
"""

import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from load import Timed  # noqa: E402


def _threads():
    try:
        from pysph.base.omp_threads import get_number_of_threads
        return get_number_of_threads()
    except Exception:  # pragma: no cover - an old PySPH
        return None


def _opt(argv, name, default):
    return argv[argv.index(name) + 1] if name in argv else default


def _wall_rows(app, dx):
    """Rows of boundary particles below the fluid's bottom (distinct y levels)."""
    import numpy as np

    arrays = {pa.name: pa for pa in app.particles}
    fluid, wall = arrays.get("fluid"), arrays.get("boundary")
    if fluid is None or wall is None or not wall.get_number_of_particles():
        return None
    y0 = float(np.min(fluid.y))
    below = np.asarray(wall.y)[np.asarray(wall.y) < y0 - 0.25 * dx]
    return int(len(np.unique(np.round(below / (0.5 * dx)))))


def _equations(app):
    """Every equation object of the run: PySPH's Groups, lists of them and the stages of a
    MultiStageEquations (SISPH) flattened."""
    out, todo = [], [getattr(app, "equations", None)]
    while todo:
        e = todo.pop(0)
        if e is None:
            continue
        if isinstance(e, (list, tuple)):
            todo[:0] = list(e)
        elif isinstance(getattr(e, "equations", None), list):
            todo[:0] = e.equations
        elif isinstance(getattr(e, "groups", None), list):
            todo[:0] = e.groups
        else:
            out.append(e)
    return out


def _settings(app, dx):
    """What the run uses, read from PySPH's objects (None where an attribute is absent)."""
    import numpy as np

    solver = app.solver
    scheme = getattr(app.scheme, "scheme", app.scheme)  # a SchemeChooser wraps the scheme
    fluid = [pa for pa in app.particles if pa.name == "fluid"][0]
    kernel = getattr(solver, "kernel", None)
    eqs = _equations(app)
    xsph = [float(getattr(e, "eps", 0.5)) for e in eqs if type(e).__name__ == "XSPHCorrection"]

    def attr(obj, *names):
        for n in names:
            if hasattr(obj, n):
                v = getattr(obj, n)
                return v if isinstance(v, (int, float, str, bool)) or v is None else repr(v)
        return None

    return {
        "code": "PySPH", "scheme": type(scheme).__name__,
        "kernel": type(kernel).__name__ if kernel is not None else None,
        "h_over_dx": float(np.mean(fluid.h)) / dx,
        "support_over_dx": (float(kernel.radius_scale) * float(np.mean(fluid.h)) / dx
                            if hasattr(kernel, "radius_scale") else None),
        "h_varies": bool(np.ptp(np.asarray(fluid.h)) > 1e-12 * float(np.mean(fluid.h))),
        # the CFL factor only where the step is adaptive (a fixed step never reads it)
        "cfl": attr(solver, "cfl") if getattr(solver, "adaptive_timestep", False) else None,
        "adaptive_dt": attr(solver, "adaptive_timestep"),
        "fixed_dt": None if getattr(solver, "adaptive_timestep", False) else attr(solver, "dt"),
        "dt_ramp_steps": attr(solver, "n_damp"),
        "integrator": type(solver.integrator).__name__,
        "xsph_eps": xsph[0] if xsph else None, "update_h": attr(scheme, "update_h"),
        "artificial_viscosity": attr(scheme, "alpha"), "delta_sph": attr(scheme, "delta_sph"),
        "c0": attr(scheme, "c0"),
        "equations": sorted({type(e).__name__ for e in eqs}),
        "wall_rows": _wall_rows(app, dx),
        "output": "none" if getattr(solver, "disable_output", False)
        else f"every {attr(solver, 'pfreq')} steps",
        "neighbour_rebuild": "every step (PySPH's NNPS is updated before every evaluation)",
    }


def main():
    argv = sys.argv[1:]
    fix_hm = "--fix-hm" in argv
    if fix_hm:
        argv.remove("--fix-hm")
    label = _opt(argv, "--label", "")
    if "--label" in argv:
        i = argv.index("--label")
        del argv[i:i + 2]
    if "--" in argv:
        argv = argv[argv.index("--") + 1:]

    import pysph.examples.dam_break_2d as db
    from compyle.config import get_config

    dx = float(_opt(argv, "--dx", db.dx))
    hdx = float(_opt(argv, "--hdx", db.hdx))
    scheme = _opt(argv, "--scheme", "wcsph")
    if fix_hm:
        db.h = hdx * dx
        db.m = dx ** 2 * db.ro
    app = db.DamBreak2D(fname="db2d_%s" % (label or scheme))
    app.setup(argv)
    dts = []
    app.solver.add_post_step_callback(lambda s: dts.append(s.dt))
    t_start = float(app.solver.t)
    settings = _settings(app, dx)  # before solve(): h varies in the run
    with Timed() as timed:
        app.solver.solve(show_progress=False)
    w = timed.window
    groups = {}
    try:
        app._write_profile_info()
        from compyle.profile import get_profile_info
        for _lvl, d in dict(get_profile_info()).items():
            for name, v in d.items():
                tail = name[len("AccelerationEval."):]
                if name.startswith("AccelerationEval.Group_") and "." not in tail:
                    groups[name.split(".")[-1]] = v["calls"]
    except Exception:  # pragma: no cover - profile info is optional
        pass
    steps = app.solver.count
    n = sum(pa.get_number_of_particles() for pa in app.particles)
    res = dict(
        label=label, code="PySPH", scheme=scheme, dx=dx, particles=n,
        fluid=[pa.get_number_of_particles() for pa in app.particles if pa.name == "fluid"][0],
        threads=_threads() if get_config().use_openmp else 1,
        openmp=bool(get_config().use_openmp), steps=steps,
        sim_time=float(app.solver.t) - t_start,
        dt_min=min(dts) if dts else None, dt_max=max(dts) if dts else None,
        evaluations_per_step=(max(groups.values()) / steps if groups and steps else None),
        **w.as_dict(), settings=settings)
    print("RESULT " + json.dumps(res))


if __name__ == "__main__":
    main()
