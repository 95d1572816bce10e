"""Execution: run every case of a study as an independent process (or on a dask.distributed
cluster), and the :func:`compare` entry point that runs, merges, scores, trades and plots.

Each case writes its own netCDF file under ``<study>_cases/`` (the ordinary run layout of
:mod:`sphkit.engine.output`); a case that fails is recorded with its status and the others
finish. The study dataset and the case files follow the run's overwrite policy
(:mod:`sphkit.engine.output_policy`), checked before any case runs.
"""

from __future__ import annotations

import multiprocessing
import sys
import time as _time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import xarray as xr

from sphkit.api.errors import InstabilityError, OutputError, RunInterruptedError, SphkitError
from sphkit.study.merge import merge_cases, open_study, write_study
from sphkit.study.result import CaseResult, summary
from sphkit.study.scoring import format_costs, format_metrics, metrics_frame, study_metrics
from sphkit.study.spec import Study, available_cores, load_study
from sphkit.study.trade import format_trade, study_trade


# -- one case ------------------------------------------------------------------------------
def run_case(name: str, raw: dict[str, Any], source: str, output: str,
             threads: int | None = None, overwrite: bool = False) -> CaseResult:
    """Validate and run one case config (plain data) to ``output``; never raises for a
    failing run: the failure is the returned status. The top-level function every executor
    (local process pool, dask) calls.

    The wall time returned is the one the run's file records. Compilation is timed with
    numba's event API (the time its compiler lock is held: compiling, or loading a compiled
    loop from the cache), separately during assembly and during the run, so the stepping
    cost is the run's wall time minus the compilation inside the run call (the run's clock
    starts before its first compilation, so both windows hold the same compilations). The
    peak memory is the process's peak resident set while it ran this case. ``overwrite``
    lets the run replace an existing sphkit run file at ``output``."""
    t0 = _time.perf_counter()
    steps = None
    watermark = _reset_peak_memory()
    setup, loop = _CompileTimer(), _CompileTimer()
    try:
        from sphkit.engine.assembly import assemble
        from sphkit.engine.config import validate_config
        from sphkit.engine.runner import run_simulation

        if threads:
            import numba

            numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
        cfg = validate_config(raw, source=source)
        with setup:
            sim = assemble(cfg)
        with loop:
            run_simulation(sim, output, progress=False, overwrite=overwrite or None)
        steps = sim.step
        status = _file_attrs(output).get("status", "completed")
    except RunInterruptedError:
        raise  # a signal stops the study, not only this case
    except InstabilityError as exc:
        status = str(exc) if str(exc).startswith("unstable") else f"unstable: {exc}"
        steps = exc.step
    except Exception as exc:  # a failing case must not stop the study
        status = f"failed: {type(exc).__name__}: {exc}"
    wall = float(_file_attrs(output).get("wall_time", float("nan")))
    return CaseResult(name, output, status, steps, wall, _time.perf_counter() - t0,
                      _peak_memory(watermark), compile_time=setup.seconds + loop.seconds,
                      step_time=wall - loop.seconds)


class _CompileTimer:
    """Seconds numba holds its global compiler lock inside the ``with`` block (compiling a
    loop or loading it from the cache; nested acquisitions count once)."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._listener: Any = None

    def __enter__(self) -> _CompileTimer:
        from numba.core import event

        self._listener = event.TimingListener()
        event.register("numba:compiler_lock", self._listener)
        return self

    def __exit__(self, *exc: object) -> None:
        from numba.core import event

        event.unregister("numba:compiler_lock", self._listener)
        if self._listener.done:
            self.seconds = float(self._listener.duration)


def _file_attrs(path: str) -> dict[str, Any]:
    """The global attributes of a run file ({} if it cannot be read)."""
    try:
        import netCDF4

        with netCDF4.Dataset(path) as nc:
            return {k: nc.getncattr(k) for k in nc.ncattrs()}
    except (OSError, ImportError):
        return {}


def _reset_peak_memory() -> bool:
    """Reset the process's peak-RSS watermark (Linux: /proc/self/clear_refs); False if the
    platform does not allow it (the peak is then the process's since it started)."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _peak_memory(reset: bool) -> float:
    """Peak resident memory (MiB) since :func:`_reset_peak_memory`, or of the process."""
    if reset:
        try:
            with open("/proc/self/status") as f:
                for line in f:
                    if line.startswith("VmHWM:"):
                        return int(line.split()[1]) / 1024.0
        except OSError:
            pass
    try:
        import resource

        kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return kb / 1024.0 if sys.platform != "darwin" else kb / 2**20
    except ImportError:  # pragma: no cover - not Unix
        return float("nan")


@dataclass(frozen=True)
class _Job:
    index: int
    name: str
    args: tuple[Any, ...]

    def failed(self, why: str) -> CaseResult:
        return CaseResult(self.name, self.args[3], f"failed: {why}")


def _jobs(study: Study, threads: int | None, overwrite: bool = False) -> list[_Job]:
    return [_Job(c.index, c.name, (c.name, c.raw, str(study.base), str(c.output), threads,
                                   overwrite))
            for c in study.cases]


def check_study_outputs(study: Study, overwrite: bool = False) -> None:
    """Refuse the study before any case runs if its dataset or a case file may not be
    written (the overwrite policy of :func:`sphkit.engine.output_policy.check_output`): one
    OutputError naming every refused file."""
    from sphkit.engine.output_policy import check_output

    protect = (study.path, study.base)
    check_output(study.output, kind="study", overwrite=overwrite, protect=protect)
    refused = []
    for c in study.cases:
        try:
            check_output(c.output, kind="run", overwrite=overwrite, protect=protect)
        except OutputError as exc:
            refused.append(str(exc))
    if refused:
        more = f" (and {len(refused) - 3} more)" if len(refused) > 3 else ""
        raise OutputError(f"{len(refused)} case files of study {str(study.output)!r} may not "
                          "be written: " + "; ".join(refused[:3]) + more)


Report = Callable[[str], None]


def _case_line(res: CaseResult, done: int, total: int) -> str:
    width = len(str(total))
    head = f"[{done:>{width}}/{total}] {res.name}: "
    if res.ok:
        return head + f"{res.status}, {res.steps} steps in {res.wall_time:.1f} s"
    return head + f"FAILED after {res.total_time:.1f} s: {res.status}"


def run_cases(study: Study, report: Report | None = None,
              scheduler: str | Any | None = None, overwrite: bool = False
              ) -> list[CaseResult]:
    """Run every case; results in case order. ``scheduler`` (an address or a
    ``distributed.Client``) overrides the study's; otherwise local processes.
    ``overwrite`` lets each case replace its existing run file."""
    report = report or (lambda _line: None)
    sched = scheduler if scheduler is not None else study.scheduler
    total = len(study.cases)
    results: dict[int, CaseResult] = {}

    def done(job: _Job, res: CaseResult) -> None:
        results[job.index] = res
        report(_case_line(res, len(results), total))

    if sched is not None:
        _run_dask(_jobs(study, None, overwrite), sched, done)
    elif study.processes == 0:
        for job in _jobs(study, None, overwrite):
            done(job, run_case(*job.args))
    else:
        procs = min(study.processes, total)
        threads = max(1, available_cores() // procs)
        _run_local(_jobs(study, threads, overwrite), procs, done)
    return [results[c.index] for c in study.cases]


def _run_local(jobs: list[_Job], processes: int, done: Callable[[_Job, CaseResult], None],
               fn: Callable[..., CaseResult] = run_case) -> None:
    """A spawn-context process pool (numba and fork do not mix). If a worker dies (e.g. a
    segfault), the pool breaks for every case in it: those are rerun one per fresh process,
    so only the case that kills its process is reported as failed."""
    ctx = multiprocessing.get_context("spawn")
    retry: list[_Job] = []
    with ProcessPoolExecutor(max_workers=processes, mp_context=ctx) as pool:
        futures = {pool.submit(fn, *job.args): job for job in jobs}
        for fut in as_completed(futures):
            job = futures[fut]
            try:
                done(job, fut.result())
            except BrokenProcessPool:
                retry.append(job)
            except Exception as exc:  # e.g. a config that does not pickle
                done(job, job.failed(f"{type(exc).__name__}: {exc}"))
    for job in sorted(retry, key=lambda j: j.index):
        with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
            try:
                done(job, pool.submit(fn, *job.args).result())
            except BrokenProcessPool as exc:
                done(job, job.failed(f"the worker process died ({exc})"))


def _run_dask(jobs: list[_Job], scheduler: str | Any,
              done: Callable[[_Job, CaseResult], None]) -> None:
    """Submit :func:`run_case` per case to a dask.distributed cluster. Case files are
    written by the workers: the study's output directory must be on a file system they
    share with this process."""
    import uuid

    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise SphkitError("a scheduler was given but dask.distributed is not installed; "
                          "pip install 'sphkit[cluster]'") from None
    own = not isinstance(scheduler, Client)
    try:
        client = Client(scheduler, timeout="20s", set_as_default=False) if own else scheduler
    except (OSError, TimeoutError) as exc:
        raise SphkitError(f"could not connect to the dask scheduler {scheduler!r}: {exc}"
                          ) from None
    try:
        tag = uuid.uuid4().hex[:8]
        futures = {client.submit(run_case, *job.args, pure=False,
                                 key=f"sphkit-case-{job.index:03d}-{tag}"): job for job in jobs}
        for fut in dask_completed(list(futures), loop=client.loop):
            job = futures[fut]
            try:
                done(job, fut.result())
            except Exception as exc:  # e.g. distributed.KilledWorker
                done(job, job.failed(f"{type(exc).__name__}: {exc}"))
    finally:
        if own:
            client.close()


# -- the whole thing -----------------------------------------------------------------------
def _reporter(progress: bool | Report) -> Report:
    if callable(progress):
        return progress
    if progress:
        return lambda line: print(line, file=sys.stdout, flush=True)
    return lambda _line: None


def compare(study: str | Path | Study, *, overrides: dict[str, Any] | list[str] | None = None,
            output: str | Path | None = None, processes: int | None = None,
            scheduler: str | Any | None = None, plots: bool | None = None,
            progress: bool | Report = True, overwrite: bool = False) -> xr.Dataset:
    """Run a study: every case, merged along ``case``, scored and plotted.

    Writes ``<output>`` (netCDF; default ``<study stem>.nc`` in the working directory) with
    the metrics as group ``metrics``, ``<output stem>_metrics.csv``, the PNG plots next to
    it, and the per-case runs in ``<output stem>_cases/``. Returns the study dataset as
    saved. ``progress`` prints a line per case and a summary (or is called with each line);
    ``scheduler`` is a dask.distributed address (or Client); ``plots`` defaults to the
    study's ``plot.enabled``, and is skipped with a note if matplotlib is missing.

    An existing study dataset or case file is refused before any case runs (OutputError)
    unless ``overwrite`` is set and it is an sphkit file of that kind; the study file and the
    base config are never written over. The dataset is locked while the study runs.
    """
    report = _reporter(progress)
    if not isinstance(study, Study):
        study = load_study(study, overrides, output=output, processes=processes,
                           scheduler=scheduler if isinstance(scheduler, str) else None)
    elif overrides or output is not None or processes is not None:
        raise SphkitError("compare(): overrides, output and processes apply when loading; "
                          "pass them to load_study()")
    from sphkit.engine.output_policy import OutputLock

    check_study_outputs(study, overwrite)
    with OutputLock(study.output, what="sphkit compare"):
        check_study_outputs(study, overwrite)  # as it is now that the path is ours
        return _compare_locked(study, scheduler, plots, report, overwrite)


def _compare_locked(study: Study, scheduler: str | Any | None, plots: bool | None,
                    report: Report, overwrite: bool) -> xr.Dataset:
    sched = scheduler if scheduler is not None else study.scheduler
    report(study.describe(sched))
    results = run_cases(study, report, scheduler=sched, overwrite=overwrite)
    _score_write_plot(study, merge_cases(study, results), plots, report, overwrite)
    return open_study(study.output)


def _score_write_plot(study: Study, ds: xr.Dataset, plots: bool | None, report: Report,
                      overwrite: bool) -> None:
    """Score the merged study, write its file and metrics CSV, report, and plot."""
    met = study_metrics(ds, study.references)
    trade = study_trade(ds, met, study.trade) if study.trade is not None else None
    write_study(ds, study.output, met, trade, overwrite=overwrite)
    report(ds.attrs["summary"])
    report(f"wrote {study.output}")
    if met is not None:
        metrics_frame(met).to_csv(study.metrics_csv, index=False)
        report(format_metrics(met))
        report(f"wrote {study.metrics_csv}")
    costs = format_costs(ds)
    if costs:
        report(costs)
    if trade is not None:
        report(format_trade(trade))
    draw = study.spec.plot.enabled if plots is None else plots
    if draw:
        try:
            from sphkit.study.plots import plot_study

            files = plot_study(ds, met, directory=study.output.parent, stem=study.output.stem,
                               trade=trade)
        except ImportError:
            report("plots skipped: matplotlib is not installed (pip install 'sphkit[plot]')")
        else:
            report(f"wrote {len(files)} plots: " + ", ".join(str(f.name) for f in files))


__all__ = ["CaseResult", "check_study_outputs", "compare", "run_case", "run_cases", "summary"]
