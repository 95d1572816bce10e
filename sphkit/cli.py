"""The ``sphkit`` command: run, plan, plugins."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from sphkit.errors import SphkitError


def _cmd_run(args: argparse.Namespace) -> int:
    from sphkit.assembly import assemble
    from sphkit.config import load_config
    from sphkit.runner import default_output, run_simulation

    cfg = load_config(args.config, overrides=args.set or None)
    out = args.output or default_output(cfg)
    sim = assemble(cfg)
    path = run_simulation(sim, out, progress=False if args.no_progress else None)
    print(f"wrote {path} ({sim.step} steps to t = {sim.t:.6g} s, "
          f"{len(sim.particles)} particles)")
    return 0


def _cmd_plan(args: argparse.Namespace) -> int:
    from sphkit.assembly import plan
    from sphkit.config import load_config

    print(plan(load_config(args.config, overrides=args.set or None)))
    return 0


def _cmd_plugins(args: argparse.Namespace) -> int:
    from sphkit.registry import get_registry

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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sphkit", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a simulation config to a netCDF file")
    r.add_argument("config")
    r.add_argument("-o", "--output", help="netCDF path (default: run.output or <config>.nc)")
    r.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a config field, e.g. --set scene.dx=0.01 (repeatable)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_run)
    pl = sub.add_parser("plan", help="print the stages, terms and fields a config needs")
    pl.add_argument("config")
    pl.add_argument("--set", action="append", metavar="KEY=VALUE")
    pl.set_defaults(func=_cmd_plan)
    pg = sub.add_parser("plugins", help="list every registered plugin")
    pg.set_defaults(func=_cmd_plugins)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; a SphkitError prints one paragraph and exits with status 2."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except SphkitError as exc:
        print(f"sphkit: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sphkit: interrupted; frames written so far are kept", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
