"""The shell commands of README.md and docs/getting-started.md work as written.

Every ```bash block of the two pages is read, continuation lines joined and ``&&`` chains
split. Then:

- every ``sphkit ...`` command must parse with the real argument parser, and the config or
  study file it names must validate with its ``--set`` overrides (``load_config`` /
  ``load_study``): a renamed option or key in the code breaks this test;
- the commands are then run, block by block in a fresh folder (so a block's ``run`` then
  ``plot`` chain works as a reader would type it), through ``sphkit.cli.main``: ``run``
  with the coarse ``--set`` of docs/scripts/example_pictures.py appended (its dx, one
  output interval: two frames), and ``plan``, ``plugins``, ``examples``, ``plot``,
  ``export``, ``probe`` as written; a run file that the block reads without making (``sphkit probe
  hydrostatic_tank.nc``) is first made from the example of that name, coarsely;
- ``compare`` and ``stability`` are only parsed and validated, and so is a ``plot`` of a
  study's dataset: a study or a bisection runs many cases (four landslides, a dozen probe
  runs), minutes even coarse; tests/test_study*.py and tests/test_stability*.py run them
  small;
- the other commands (``python3 -m venv``, ``pip install``, ``pytest``) set up the machine
  or run this suite: they are not run, but must be among those known here, so a new kind of
  command in the docs is noticed.
"""

from __future__ import annotations

import runpy
import shlex
import tomllib
from pathlib import Path

import pytest

from sphkit.cli import build_parser, main
from sphkit.engine.config import load_config, parse_overrides

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", ROOT / "docs" / "getting-started.md"]
SETUP = {"python3", "pip", ".", "pytest"}  # set up the machine or run the suite: not run
ONLY_VALIDATED = {"compare", "stability"}
SETTINGS = runpy.run_path(str(ROOT / "docs" / "scripts" / "example_pictures.py"),
                          run_name="settings")["SETTINGS"]


def bash_blocks(page: Path) -> list[list[list[str]]]:
    """The commands (argv lists) of each ```bash block of ``page``, comments dropped."""
    blocks, current = [], None
    for line in page.read_text().splitlines():
        if current is None:
            if line.strip() == "```bash":
                current = []
            continue
        if line.strip() == "```":
            blocks.append(current)
            current = None
            continue
        current.append(line)
    out = []
    for lines in blocks:
        text = "\n".join(lines).replace("\\\n", " ")
        cmds = []
        for line in text.splitlines():
            for part in line.split("&&"):
                argv = shlex.split(part, comments=True)
                if argv:
                    cmds.append(argv)
        out.append(cmds)
    return out


def all_commands() -> list[tuple[str, list[str]]]:
    return [(p.name, argv) for p in PAGES for block in bash_blocks(p) for argv in block]


SPHKIT = [(page, argv) for page, argv in all_commands() if argv[0] == "sphkit"]


def _sets(args) -> list[str]:
    return list(getattr(args, "set", None) or [])


def test_the_pages_have_commands_and_every_one_is_known():
    cmds = all_commands()
    assert len(SPHKIT) >= 15, SPHKIT
    assert {a[1] for _, a in SPHKIT} >= {"run", "plan", "plugins", "compare", "plot", "probe",
                                         "export", "stability", "examples"}
    unknown = [" ".join(a) for _, a in cmds if a[0] not in SETUP | {"sphkit"}]
    assert not unknown, f"commands this test does not know how to check: {unknown}"


@pytest.mark.parametrize("page, argv", SPHKIT, ids=[" ".join(a)[:70] for _, a in SPHKIT])
def test_each_sphkit_command_parses_and_its_file_validates(page, argv, monkeypatch):
    monkeypatch.chdir(ROOT)
    if argv[1:] == ["--version"]:
        with pytest.raises(SystemExit) as exit_:
            build_parser().parse_args(argv[1:])
        assert exit_.value.code == 0
        return
    args = build_parser().parse_args(argv[1:])  # SystemExit(2) fails the test
    sets = _sets(args)
    if args.command == "run" and args.continue_from is not None:
        # the run file is made by an earlier command of the page, from the example's config
        assert (ROOT / "examples" / f"{Path(args.continue_from).stem}.toml").is_file(), page
        from sphkit.engine.continuation import SAFE_KEYS

        keys = [k.split("=")[0].strip() for k in sets]
        assert all(any(k == s or k.startswith(s + ".") for s in SAFE_KEYS) for k in keys), keys
    elif args.command in ("run", "plan", "stability"):
        if Path(args.config).is_file():  # cases/dam_break.toml is made by `sphkit examples`
            load_config(args.config, overrides=sets or None)
        else:
            assert args.config == "cases/dam_break.toml", f"{page}: no file {args.config}"
    elif args.command == "compare":
        from sphkit.study.spec import load_study

        load_study(args.study, overrides=sets or None)
    if args.command == "stability":  # the bisected knobs are config keys taking those values
        load_config(args.config, overrides={**parse_overrides(sets), args.knob: args.range[0]})
        if args.against:
            load_config(args.config, overrides={args.against[0]: float(args.against[1])})


def _coarse(config: Path) -> list[str]:
    """``--set`` items for a coarse run of an example config: two frames (t = 0 and one
    output interval of the docs' picture settings)."""
    over, _ = SETTINGS[config.stem]
    over = {**over, "run.end_time": over["run.output_interval"]}
    return [x for k, v in over.items() for x in ("--set", f"{k}={v!r}")]


def _is_study(stem: str) -> bool:
    path = ROOT / "examples" / f"{stem}.toml"
    return path.is_file() and "base" in tomllib.loads(path.read_text())


def _make_run_file(nc: Path) -> None:
    config = ROOT / "examples" / f"{nc.stem}.toml"
    assert config.is_file(), f"no example makes {nc}"
    assert main(["run", str(config), "-o", str(nc), "--no-progress", *_coarse(config)]) == 0


def _run_block(commands: list[list[str]], tmp: Path) -> list[str]:
    """Run one block's sphkit commands in ``tmp``; return what was run and what only
    validated."""
    (tmp / "examples").symlink_to(ROOT / "examples")
    done = []
    for argv in commands:
        if argv[0] != "sphkit":
            continue
        line = " ".join(argv)
        if argv[1:] == ["--version"]:
            with pytest.raises(SystemExit) as exit_:
                main(argv[1:])
            assert exit_.value.code == 0, line
            done.append(f"ran: {line}")
            continue
        args = build_parser().parse_args(argv[1:])
        if args.command in ONLY_VALIDATED:
            done.append(f"validated: {line}")
            continue
        extra: list[str] = []
        if args.command == "run" and args.continue_from is not None:
            if not Path(args.continue_from).exists():
                _make_run_file(Path(args.continue_from))
            extra = ["--no-progress"]  # the coarse run file, continued as the page says
        elif args.command == "run":
            config = Path(args.config)
            stem = config.stem
            extra = [*_coarse(ROOT / "examples" / f"{stem}.toml"), "--no-progress"]
        elif args.command in ("plot", "export", "probe"):
            nc = Path(getattr(args, "dataset", None) or args.run)
            if _is_study(nc.stem):
                done.append(f"validated: {line}")
                continue
            if not nc.exists():
                _make_run_file(nc)
        if args.command == "plot" and "--dpi" not in argv:
            extra += ["--dpi", "40"]  # smaller pictures, same code path
        code = main([*argv[1:], *extra])
        assert code == 0, f"exit {code}: {line} {' '.join(extra)}"
        done.append(f"ran: {line}")
    return done


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_the_commands_run_block_by_block(page, tmp_path, monkeypatch, capsys):
    pytest.importorskip("matplotlib")
    pytest.importorskip("meshio")
    monkeypatch.setenv("HDF5_USE_FILE_LOCKING", "FALSE")
    report = []
    for i, block in enumerate(bash_blocks(page)):
        folder = tmp_path / f"block{i}"
        folder.mkdir()
        monkeypatch.chdir(folder)
        report += _run_block(block, folder)
    capsys.readouterr()
    ran = [r for r in report if r.startswith("ran:")]
    assert len(ran) >= 3, f"{page.name}: {report}"
