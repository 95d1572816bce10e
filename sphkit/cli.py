"""The ``sphkit`` command: run, plan, plugins, compare, plot, probe, export, stability."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from sphkit.api.errors import ConfigError, RunInterruptedError, SphkitError


def _cmd_run(args: argparse.Namespace) -> int:
    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config
    from sphkit.engine.runlog import tap_warnings
    from sphkit.engine.runner import check_run_output, default_output, run_simulation

    if args.continue_from is not None:
        return _continue(args)
    if args.config is None:
        raise ConfigError("sphkit run needs a config file, or --continue RUN.nc to continue "
                          "a run")
    if args.from_time is not None:
        raise ConfigError("--from-time applies to --continue RUN.nc only")
    with tap_warnings() as early:  # shown as usual, and copied into the run's log
        cfg = load_config(args.config, overrides=args.set or None)
        out = args.output or default_output(cfg)
        overwrite = True if args.overwrite else None
        check_run_output(cfg, out, overwrite)  # before compiling anything
        sim = assemble(cfg)
    path = run_simulation(sim, out, progress=False if args.no_progress else None,
                          overwrite=overwrite, profile=True if args.profile else None,
                          early_warnings=early, command=" ".join(["sphkit", *args.argv]))
    print(f"wrote {path} ({sim.step} steps to t = {sim.t:.6g} s, "
          f"{len(sim.particles)} particles)")
    prof = sim.scheme.profile
    if prof is not None and prof.summary is not None:
        from sphkit.engine.profile import format_profile

        print(format_profile(prof.summary))
    return 0


def _continue(args: argparse.Namespace) -> int:
    from sphkit.engine.continuation import default_continue_output
    from sphkit.engine.runner import continue_run

    if args.config is not None:
        raise ConfigError(f"sphkit run --continue {args.continue_from}: give no config file "
                          f"(got {args.config!r}); the run file holds its config, --set "
                          "run.end_time=... changes where it stops")
    ds = continue_run(args.continue_from, output=args.output, overrides=args.set or None,
                      from_time=args.from_time, overwrite=args.overwrite,
                      progress=False if args.no_progress else None)
    out = args.output or default_continue_output(args.continue_from)
    print(f"wrote {out} (continued {args.continue_from} from t = "
          f"{float(ds.attrs['continued_from_time']):.6g} s to t = "
          f"{float(ds['time'].values[-1]):.6g} s, {int(ds.attrs.get('steps', 0))} steps in all, "
          f"{ds.sizes['particle']} particles)")
    return 0


def _cmd_plan(args: argparse.Namespace) -> int:
    from sphkit.engine.assembly import plan
    from sphkit.engine.config import load_config

    print(plan(load_config(args.config, overrides=args.set or None)))
    return 0


def _cmd_plugins(args: argparse.Namespace) -> int:
    from sphkit.engine.registry import get_registry

    reg = get_registry()
    rows = [(e.name, e.kind, e.source.version, e.source.distribution, e.cls.description)
            for e in reg.entries()]
    head = ("name", "kind", "version", "distribution", "description")
    widths = [max(len(str(r[i])) for r in [head, *rows]) for i in range(4)]
    for r in [head, *rows]:
        print("  ".join(str(r[i]).ljust(widths[i]) for i in range(4)) + "  " + r[4])
    for f in reg.failures:
        print(f"failed to load entry point {f.entry_point!r}: {f.error}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from sphkit.study.execution import compare
    from sphkit.study.scoring import completed_mask
    from sphkit.study.spec import load_study

    study = load_study(args.study, overrides=args.set or None, output=args.output,
                       processes=args.processes, scheduler=args.scheduler)
    ds = compare(study, plots=False if args.no_plots else None,
                 progress=(lambda _line: None) if args.quiet else print,
                 overwrite=args.overwrite)
    if args.quiet:
        print(ds.attrs["summary"])
    if not completed_mask(ds).all():  # the reasons belong on stderr, quiet or not
        print(f"sphkit: {ds.attrs['summary']}", file=sys.stderr)
        return 1
    return 0


def _dataset_kind(path: str) -> str:
    """What ``sphkit plot`` was handed: ``"study"`` (a ``case`` dimension, from sphkit
    compare) or ``"run"`` (dims ``time`` and ``particle`` and the resolved config, from sphkit
    run); anything else is a ConfigError."""
    from pathlib import Path

    import netCDF4

    from sphkit.api.errors import ConfigError

    if not Path(path).is_file():
        raise ConfigError(f"dataset {path!r} does not exist")
    try:
        with netCDF4.Dataset(path) as nc:
            dims, attrs = set(nc.dimensions), set(nc.ncattrs())
            kind = getattr(nc, "kind", "")
    except OSError as exc:
        raise ConfigError(f"{path!r} is not a netCDF file of sphkit ({exc})") from None
    from sphkit.study.stability import KIND as STABILITY

    if kind == STABILITY:
        return "stability"
    if "case" in dims:
        return "study"
    if {"time", "particle"} <= dims and "config" in attrs:
        return "run"
    raise ConfigError(f"{path!r} is neither a study dataset (no case dimension), a stability "
                      "map (kind attribute) nor a run file (no time and particle dimensions and "
                      "config attribute); sphkit plot draws the output of sphkit compare, "
                      "sphkit stability or sphkit run")


#: options of ``sphkit plot`` that only one kind of file takes, and their defaults
_PLOT_ONLY = {"run": {"field": "speed", "animate": None, "fps": 10.0, "dpi": 100.0},
              "study": {"probe": None}, "stability": {}}


def _cmd_plot(args: argparse.Namespace) -> int:
    from sphkit.api.errors import ConfigError

    kind = _dataset_kind(args.dataset)
    for other, options in _PLOT_ONLY.items():
        given = [o for o, default in options.items() if getattr(args, o) != default]
        if other != kind and given:
            raise ConfigError(f"--{given[0]} applies to a {other} file; {args.dataset!r} "
                              f"is a {kind} file")
    return {"study": _plot_study, "run": _plot_run,
            "stability": lambda a: _plot_stability(a.dataset, a.output_dir)}[kind](args)


def _plot_run(args: argparse.Namespace) -> int:
    from pathlib import Path

    path = Path(args.dataset)
    out_dir = Path(args.output_dir) if args.output_dir else path.parent
    if args.animate is not None:
        from sphkit.post.animation import animate, default_animation

        target = Path(args.animate) if args.animate else default_animation(path)
        if not target.is_absolute() and args.output_dir:
            target = out_dir / target.name
        out = animate(path, field=args.field, output=target, times=args.times, fps=args.fps,
                      dpi=args.dpi, progress=True)
        print(f"wrote {out}")
        return 0
    from sphkit.post.snapshots import plot_snapshots

    files = plot_snapshots(path, field=args.field, times=args.times, directory=out_dir,
                           dpi=args.dpi)
    print(f"wrote {len(files)} snapshots: " + ", ".join(str(f) for f in files))
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from sphkit.api.errors import ConfigError

    if not args.vtk:
        raise ConfigError("sphkit export needs a format: --vtk (a .vtu per frame and a .pvd "
                          "collection for ParaView)")
    from sphkit.post.animation import progress_bar
    from sphkit.post.vtk import export_vtk

    bar = None

    def progress(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:
            bar = progress_bar(total, "exporting", enabled=not args.no_progress)
        bar.update(1)

    try:
        pvd = export_vtk(args.run, directory=args.output_dir, times=args.times,
                         fields=args.fields, progress=progress, overwrite=args.overwrite)
    finally:
        if bar is not None:
            bar.close()
    print(f"wrote {pvd} (open it in ParaView)")
    return 0


def _plot_study(args: argparse.Namespace) -> int:
    from pathlib import Path

    from sphkit.study.merge import open_metrics, open_study, open_trade
    from sphkit.study.scoring import format_costs, format_metrics
    from sphkit.study.trade import format_trade

    path = Path(args.dataset)  # _dataset_kind has checked it is a study dataset
    try:
        from sphkit.study.plots import plot_study
    except ImportError:
        raise SphkitError("sphkit plot needs matplotlib: pip install 'sphkit[plot]'") from None
    ds = open_study(path)
    met = open_metrics(path)
    trade = open_trade(path)
    out_dir = Path(args.output_dir) if args.output_dir else path.parent
    files = plot_study(ds, met, directory=out_dir, stem=path.stem, times=args.times,
                       probes=args.probe, trade=trade)
    print(ds.attrs.get("summary", ""))
    if met is not None:
        print(format_metrics(met))
    costs = format_costs(ds)
    if costs:
        print(costs)
    if trade is not None:
        print(format_trade(trade))
    print(f"wrote {len(files)} plots: " + ", ".join(str(f) for f in files))
    return 0


def _cmd_probe(args: argparse.Namespace) -> int:
    from pathlib import Path

    from sphkit.api.errors import ConfigError
    from sphkit.engine.config import parse_overrides
    from sphkit.engine.probe_replay import probe_tables, replay, to_csv

    if args.set and not args.probe:
        raise ConfigError("--set gives options of the probe named by --probe TYPE; "
                          "pass --probe")
    tables = probe_tables(args.probe, parse_overrides(args.set or []), args.name, args.probes)
    if args.output and Path(args.output).suffix.lower() not in (".nc", ".csv"):
        raise ConfigError(f"--output {args.output!r}: must end in .nc (netCDF) or .csv")
    ds = replay(args.run, tables)
    if args.output and args.output.lower().endswith(".nc"):
        ds.to_netcdf(args.output)
        print(f"wrote {args.output} ({ds.sizes['probe_time']} frames, probes "
              f"{', '.join(ds.data_vars)})")
    elif args.output:
        Path(args.output).write_text(to_csv(ds))
        print(f"wrote {args.output} ({ds.sizes['probe_time']} frames)")
    else:
        sys.stdout.write(to_csv(ds))
    return 0


def _plot_stability(path: str | os.PathLike[str], output_dir: str | None) -> int:
    """``sphkit plot`` of a stability dataset: the map's PNG and table from the file alone."""
    from pathlib import Path

    from sphkit.study.stability import format_map, open_stability, plot_stability

    src = Path(path)
    ds = open_stability(src)
    print(format_map(ds))
    out = (Path(output_dir) if output_dir else src.parent) / f"{src.stem}.png"
    try:
        print(f"wrote {plot_stability(ds, out)}")
    except ImportError:
        raise SphkitError("sphkit plot needs matplotlib: pip install 'sphkit[plot]'") from None
    return 0


def _cmd_stability(args: argparse.Namespace) -> int:
    from pathlib import Path

    from sphkit.engine.config import parse_overrides, parse_value
    from sphkit.study.stability import format_map, make_spec, plot_stability, stability_map

    lo, hi = args.range
    spec = make_spec(args.config, args.knob, lo, hi,
                     against=args.against[0] if args.against else None,
                     values=[parse_value(v) for v in args.against[1:]] if args.against else (),
                     tol=args.tol, overrides=parse_overrides(args.set) if args.set else None,
                     output=args.output, early_stop=not args.full_runs,
                     keep_runs=args.keep_runs)
    ds = stability_map(spec, processes=args.processes, progress=print)
    print(format_map(ds))
    print(f"wrote {spec.output}")
    if not args.no_plot:
        try:
            print(f"wrote {plot_stability(ds, Path(spec.output).with_suffix('.png'))}")
        except ImportError:
            print("plot skipped: matplotlib is not installed (pip install 'sphkit[plot]')")
    return 0


def _cmd_examples(args: argparse.Namespace) -> int:
    from sphkit.engine.examples import copy_examples, list_examples

    if not args.names and not args.all:
        examples = list_examples()
        width = max(len(e.name) for e in examples)
        for e in examples:
            print(f"{e.name.ljust(width)}  {e.kind:<6}  {e.description}")
        print("copy one with: sphkit examples NAME [-d DIR] (a study brings its base config)")
        return 0
    names = [e.name for e in list_examples()] if args.all else args.names
    for path in copy_examples(names, args.directory, overwrite=args.overwrite):
        print(path)
    return 0


def _version_line() -> str:
    """``sphkit X (python Y, numba Z, netCDF4 W with HDF5 V)``, without importing numba or
    netCDF4 (their versions come from the installed distributions)."""
    from importlib.metadata import PackageNotFoundError, version

    def v(dist: str) -> str:
        try:
            return version(dist)
        except PackageNotFoundError:
            return "not installed"

    return (f"sphkit {v('sphkit')} (python {sys.version.split()[0]}, numpy {v('numpy')}, "
            f"numba {v('numba')}, xarray {v('xarray')}, netCDF4 {v('netCDF4')})")


class _Version(argparse.Action):
    """``--version``: print :func:`_version_line` on one line (argparse's own version
    action wraps it) and exit 0."""

    def __call__(self, parser, namespace, values, option_string=None):  # noqa: ANN001
        print(_version_line())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sphkit", description=__doc__)
    p.add_argument("--version", action=_Version, nargs=0,
                   help="print the versions of sphkit and its main dependencies and exit")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a simulation config to a netCDF file")
    r.add_argument("config", nargs="?", help="config file (TOML, YAML or JSON)")
    r.add_argument("--continue", dest="continue_from", metavar="RUN.nc",
                   help="continue the run of this file from its last frame with restart "
                        "state (docs/continue.md); writes <RUN>_continued.nc unless -o")
    r.add_argument("--from-time", type=float, metavar="T",
                   help="with --continue: the frame time (s) to continue from")
    r.add_argument("-o", "--output", help="netCDF path (default: run.output or <config>.nc; "
                   "with --continue <RUN>_continued.nc)")
    r.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a config field, e.g. --set scene.dx=0.01 (repeatable)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--overwrite", action="store_true",
                   help="write over an existing sphkit run file at the output path "
                        "(as run.overwrite = true; never the config or a non-sphkit file)")
    r.add_argument("--profile", action="store_true",
                   help="time each section of the step and print the table at the end (as "
                        "run.profile = true; also in the run file's profile attribute)")
    r.set_defaults(func=_cmd_run)
    pl = sub.add_parser("plan", help="print the stages, terms and fields a config needs")
    pl.add_argument("config")
    pl.add_argument("--set", action="append", metavar="KEY=VALUE")
    pl.set_defaults(func=_cmd_plan)
    pg = sub.add_parser("plugins", help="list every registered plugin")
    pg.set_defaults(func=_cmd_plugins)
    c = sub.add_parser("compare", help="run a study: cases side by side, metrics, plots")
    c.add_argument("study", help="study file (TOML, YAML or JSON) naming a base config")
    c.add_argument("-o", "--output", help="study netCDF path (default: output or <study>.nc)")
    c.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a config field in every case (repeatable)")
    c.add_argument("--processes", type=int, metavar="N",
                   help="local worker processes (default: processes or the number of cores; "
                        "0: one after another in this process)")
    c.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a dask.distributed cluster, e.g. tcp://host:8786")
    c.add_argument("--no-plots", action="store_true", help="write no PNG plots")
    c.add_argument("--overwrite", action="store_true",
                   help="write over an existing study dataset and case files written by "
                        "sphkit (never the study file, the base config or other files)")
    c.add_argument("-q", "--quiet", action="store_true",
                   help="print only the summary line (no per-case lines or tables)")
    c.set_defaults(func=_cmd_compare)
    pt = sub.add_parser("plot", help="a run file: particle snapshots or an animation; a study "
                                     "dataset: redraw its plots, reprint its tables and the "
                                     "trade's answer line")
    pt.add_argument("dataset", help="a run's netCDF file (sphkit run) or a study's (sphkit "
                                    "compare)")
    pt.add_argument("--times", type=float, nargs="+", metavar="T",
                    help="a run: times (s) of the snapshots, nearest frame (default: first, "
                         "middle and last; with --animate: every frame); a study: probe times "
                         "(s) at which vector probes are drawn")
    pt.add_argument("--probe", action="append",
                    help="a study: draw only this probe variable (repeatable)")
    pt.add_argument("--field", default="speed",
                    help="a run: colour particles by this field (default speed, the velocity "
                         "magnitude; e.g. p, rho, mu)")
    pt.add_argument("--animate", nargs="?", const="", default=None, metavar="FILE",
                    help="a run: write an animation instead of snapshots (.mp4 through ffmpeg "
                         "if found, else .gif; default <run>.mp4 or <run>.gif)")
    pt.add_argument("--fps", type=float, default=10.0, help="animation frames per second")
    pt.add_argument("--dpi", type=float, default=100.0, help="a run: dots per inch of images")
    pt.add_argument("-d", "--output-dir", help="directory of the PNGs (default: the dataset's)")
    pt.set_defaults(func=_cmd_plot)
    pr = sub.add_parser("probe", help="sample probes after a run from its saved frames "
                                      "(CSV on stdout, or -o FILE.nc / FILE.csv)")
    pr.add_argument("run", help="the run's netCDF file (written by sphkit run)")
    pr.add_argument("--probe", metavar="TYPE",
                    help="probe plugin: point, line, elevation, wall_force (sphkit plugins)")
    pr.add_argument("--name", help="output variable of --probe (default: its type)")
    pr.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="an option of --probe, e.g. --set 'points=[[0.5, 0.1]]' (repeatable)")
    pr.add_argument("--probes", metavar="FILE",
                    help="a TOML/YAML/JSON file of [[probes]] tables, as in a config")
    pr.add_argument("-o", "--output", help="write FILE.nc (netCDF) or FILE.csv instead of "
                                           "printing CSV")
    pr.set_defaults(func=_cmd_probe)
    ex = sub.add_parser("export", help="export a run file for other tools (ParaView)")
    ex.add_argument("run", help="a run's netCDF file (written by sphkit run)")
    ex.add_argument("--vtk", action="store_true",
                    help="a .vtu per frame and a .pvd collection with the frame times")
    ex.add_argument("-d", "--output-dir",
                    help="directory of the files (default: <run>_vtk beside the run)")
    ex.add_argument("--times", type=float, nargs="+", metavar="T",
                    help="export only the frames nearest to these times (s)")
    ex.add_argument("--fields", nargs="+", metavar="NAME",
                    help="point data to write (default: every particle field)")
    ex.add_argument("--overwrite", action="store_true",
                    help="replace the .pvd and .vtu files of an earlier export (refused "
                         "otherwise)")
    ex.add_argument("--no-progress", action="store_true", help="no progress bar")
    ex.set_defaults(func=_cmd_export)
    st = sub.add_parser("stability", help="bisect a knob to its stability limit (health "
                                          "checks as the judge) and draw the map")
    st.add_argument("config")
    st.add_argument("--knob", required=True, metavar="KEY",
                    help="the real-valued option bisected, e.g. scheme.cfl")
    st.add_argument("--range", required=True, nargs=2, type=float, metavar=("LO", "HI"),
                    help="the interval bisected (values below the limit assumed clean)")
    st.add_argument("--against", nargs="+", metavar=("KEY2", "V"),
                    help="a second knob and its values, one row of the map each, e.g. "
                         "--against scene.dx 0.02 0.01")
    st.add_argument("--tol", type=float, default=0.05, metavar="REL",
                    help="stop when the bracket is narrower than REL times its flagged end "
                         "(default 0.05)")
    st.add_argument("-o", "--output", help="netCDF path (default: <config>_stability.nc); "
                                           "the map is drawn next to it as .png")
    st.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="override a config field in every probe run (repeatable)")
    st.add_argument("--processes", type=int, metavar="N",
                    help="worker processes, one row each (default: rows up to the cores; "
                         "0: in this process)")
    st.add_argument("--full-runs", action="store_true",
                    help="run flagged probes to their end (default: health checks in error "
                         "mode, a flagged probe stops at the first bound passed)")
    st.add_argument("--keep-runs", action="store_true",
                    help="keep every probe's netCDF file in <output>_runs/")
    st.add_argument("--no-plot", action="store_true", help="write no PNG")
    st.set_defaults(func=_cmd_stability)
    eg = sub.add_parser("examples", help="list the example configs shipped with sphkit, or "
                                         "copy some into a folder")
    eg.add_argument("names", nargs="*", metavar="NAME",
                    help="examples to copy, e.g. dam_break (none: list them all)")
    eg.add_argument("--all", action="store_true", help="copy every example")
    eg.add_argument("-d", "--directory", default=".",
                    help="folder to copy into (default: the current one; created if missing)")
    eg.add_argument("--overwrite", action="store_true",
                    help="replace files of the same name that differ from the example")
    eg.set_defaults(func=_cmd_examples)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; a SphkitError prints one paragraph and exits with status 2; a run ended
    by SIGINT or SIGTERM exits with 130 or 143 (128 + the signal number)."""
    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # for the run's log
    try:
        return args.func(args)
    except RunInterruptedError as exc:
        print(f"sphkit: {exc}", file=sys.stderr)
        return exc.exit_code
    except SphkitError as exc:
        print(f"sphkit: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sphkit: interrupted; frames written so far are kept", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
