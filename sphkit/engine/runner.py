"""The time loop: time-step control, output schedule, blow-up detection, progress bar."""

from __future__ import annotations

import json
import sys
import time as _time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sphkit.api.errors import (
    InstabilityError,
    OutputError,
    OutputWriteError,
    RunInterruptedError,
)
from sphkit.api.particles import FLUID
from sphkit.api.state import Simulation
from sphkit.engine.assembly import assemble, plan_of
from sphkit.engine.config import Config
from sphkit.engine.continuation import Resume, plan_continuation
from sphkit.engine.file_locking import warn_if_locked
from sphkit.engine.health import HealthMonitor
from sphkit.engine.interrupts import StopFlag
from sphkit.engine.limits import guard
from sphkit.engine.output import RunWriter, complete_part
from sphkit.engine.output_policy import OutputLock, check_output, lock_path
from sphkit.engine.profile import (
    HEALTH,
    OUTPUT,
    PROBES,
    PROGRESS,
    STARTUP,
    STATE_CHECK,
    STEP_START,
    TIME_STEP,
    StageProfile,
)
from sphkit.engine.registry import Registry
from sphkit.engine.restart_state import RestartWriter, capture
from sphkit.engine.runlog import CompileNotice, RunLog, tap_warnings
from sphkit.sph.jit import jit

if TYPE_CHECKING:  # pragma: no cover - xarray loads only where a dataset is read
    import xarray as xr

CHECKED = (("pos", "position"), ("vel", "velocity"), ("rho", "density"), ("p", "pressure"))


def default_output(config: Config) -> Path:
    """``run.output``, else ``<config file stem>.nc``, else ``<scene>.nc`` (in the cwd)."""
    if config.run.output:
        return Path(config.run.output)
    if config.source:
        return Path(Path(config.source).stem + ".nc")
    return Path(f"{config.scene.name}.nc")


def check_run_output(config: Config, output: str | Path, overwrite: bool | None = None
                     ) -> Path:
    """Refuse ``output`` before anything runs if the overwrite policy forbids it
    (:func:`sphkit.engine.output_policy.check_output`; ``overwrite`` defaults to
    ``run.overwrite``)."""
    ow = config.run.overwrite if overwrite is None else overwrite
    return check_output(output, kind="run", overwrite=ow, protect=(config.source,))


_EXP = 0x7FF0000000000000  # exponent bits of a float64; all set: inf or nan


@jit
def _first_bad(pos, vel, rho, p, bits_pos, bits_vel, bits_rho, bits_p, kind, limit2, x0, x1,
               y0, y1):
    """(0, -1) if the state is sound, else (code, row) of the first problem found:
    1 not finite, 2 too fast (fluid), 3 outside the domain (fluid).

    ``bits_*`` are the same float64 arrays viewed as int64 (``a.view(np.int64)``, no copy):
    finiteness is an integer test of the exponent bits, because the fastmath flags (nsz +
    reassoc imply no NaN to LLVM) fold a float ``isfinite`` to True."""
    e = np.int64(_EXP)
    for i in range(pos.shape[0]):
        if ((bits_pos[i, 0] & e) == e or (bits_pos[i, 1] & e) == e
                or (bits_vel[i, 0] & e) == e or (bits_vel[i, 1] & e) == e
                or (bits_rho[i] & e) == e or (bits_p[i] & e) == e):
            return 1, i
        if kind[i] == 0:
            if vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1] > limit2:
                return 2, i
            if pos[i, 0] < x0 or pos[i, 0] > x1 or pos[i, 1] < y0 or pos[i, 1] > y1:
                return 3, i
    return 0, -1


def _bits(arr: np.ndarray) -> np.ndarray:
    """An int64 view of a float64 array (a copy only if the array is not contiguous)."""
    return np.ascontiguousarray(arr).view(np.int64)


def check_state(sim: Simulation, speed_limit: float) -> None:
    """Raise InstabilityError naming step, time, particle and quantity if the state is bad:
    a non-finite position, velocity, density or pressure, a fluid speed above
    ``speed_limit`` (m/s) or a fluid particle outside the scene's domain."""
    ps = sim.particles
    (x0, x1), (y0, y1) = sim.setup.domain
    pos, vel, rho, p = ps.pos, ps.vel, ps.rho, ps.p
    code, _ = _first_bad(pos, vel, rho, p, _bits(pos), _bits(vel), _bits(rho), _bits(p),
                         ps.kind, speed_limit**2, x0, x1, y0, y1)
    if code == 0:
        return
    for field, label in CHECKED:
        arr = ps.fields[field]
        ok = np.isfinite(arr)
        if not ok.all():
            row = int(np.flatnonzero(~ok.reshape(len(ps), -1).all(axis=1))[0])
            raise InstabilityError(
                f"unstable at step {sim.step}, t = {sim.t:.6g} s: {label} of particle "
                f"{ps.id[row]} is {arr[row]} (not finite)", step=sim.step, time=sim.t,
                particle=int(ps.id[row]), quantity=label)
    fluid = ps.indices(FLUID)
    speed2 = np.einsum("ij,ij->i", ps.vel[fluid], ps.vel[fluid])
    k = int(np.argmax(speed2))
    if speed2[k] > speed_limit**2:
        row = fluid[k]
        raise InstabilityError(
            f"unstable at step {sim.step}, t = {sim.t:.6g} s: speed of particle {ps.id[row]} "
            f"is {np.sqrt(speed2[k]):.4g} m/s, above the bound {speed_limit:.4g} m/s "
            "(reduce the time step or its safety factor, or raise run.max_speed)",
            step=sim.step, time=sim.t, particle=int(ps.id[row]), quantity="speed")
    pos = ps.pos[fluid]
    out = (pos[:, 0] < x0) | (pos[:, 0] > x1) | (pos[:, 1] < y0) | (pos[:, 1] > y1)
    if out.any():
        row = fluid[int(np.flatnonzero(out)[0])]
        raise InstabilityError(
            f"unstable at step {sim.step}, t = {sim.t:.6g} s: particle {ps.id[row]} left the "
            f"domain [{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m at {ps.pos[row].tolist()}",
            step=sim.step, time=sim.t, particle=int(ps.id[row]), quantity="position")


class _Progress:
    def __init__(self, enabled: bool, end: float) -> None:
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=end, unit="s sim", file=sys.stderr, dynamic_ncols=True,
                            bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} s [{elapsed}<"
                            "{remaining}{postfix}]")
        self._shown = 0.0
        self._t0 = _time.perf_counter()

    def update(self, t: float, step: int) -> None:
        if self.bar is None:
            return
        now = _time.perf_counter()
        if now - self._shown < 0.25:
            return
        self._shown = now
        self.bar.n = t
        self.bar.set_postfix_str(f"{step} steps, {step / max(now - self._t0, 1e-9):.0f} steps/s",
                                 refresh=False)
        self.bar.refresh()

    def write(self, text: str) -> None:
        """A line on stderr above the bar (or alone, without a bar)."""
        if self.bar is not None:
            self.bar.write(text, file=sys.stderr)
        else:
            print(text, file=sys.stderr, flush=True)

    def close(self, t: float, step: int) -> None:
        if self.bar is not None:
            self._shown = 0.0
            self.update(t, step)
            self.bar.close()


class _ProbeSchedule:
    """Probe samples at t = k probe_dt without touching the time step.

    A step that crosses sample times is taken as the scheme proposes it; each sample in
    (t_n, t_n+1] is the linear interpolation of the probes evaluated before and after that
    step (where one side is NaN, e.g. a gauge with no fluid, the nearer side's value). So the
    probe interval changes no step and no frame, and a sample's error is that of linear
    interpolation in time, O(dt^2)."""

    def __init__(self, writer: RunWriter, sim: Simulation, interval: float, eps: float) -> None:
        self.writer = writer
        self.sim = sim
        self.interval = interval
        self.eps = eps
        self.k = 1  # index of the next sample time
        self._cache: tuple[int, float, list] | None = None

    def next_time(self) -> float:
        return self.k * self.interval

    def _values(self) -> list:
        sim = self.sim
        if self._cache is not None and self._cache[0] == sim.step and self._cache[1] == sim.t:
            return self._cache[2]
        vals = [np.asarray(pr(sim), dtype=float) for pr in self.writer.probes]
        self._cache = (sim.step, sim.t, vals)
        return vals

    def before_step(self, t_new: float) -> list | None:
        """The probes now if the step ending at ``t_new`` (s) crosses a sample time before
        its end (a sample at the end itself needs only the values after the step)."""
        if self.next_time() >= t_new - self.eps:
            return None
        return self._values()

    def after_step(self, t_old: float, before: list | None) -> None:
        """Write every sample in (t_old, t] interpolated between ``before`` and now."""
        sim = self.sim
        if self.next_time() > sim.t + self.eps:
            return
        after = self._values()
        span = sim.t - t_old
        while self.next_time() <= sim.t + self.eps:
            ts = self.next_time()
            if before is None or abs(ts - sim.t) <= self.eps or span <= 0:
                self.writer.write_probe_values(sim.t, after)
            else:
                w = min(max((ts - t_old) / span, 0.0), 1.0)
                vals = []
                for v0, v1 in zip(before, after, strict=True):
                    v = v0 + w * (v1 - v0)
                    near = v1 if w >= 0.5 else v0
                    vals.append(np.where(np.isfinite(v), v, near))
                self.writer.write_probe_values(ts, vals)
            self.k += 1


def run_simulation(sim: Simulation, output: str | Path, progress: bool | None = None,
                   overwrite: bool | None = None, profile: bool | None = None,
                   resume: Resume | None = None,
                   early_warnings: list[str] | None = None,
                   command: str | None = None) -> Path:
    """Step ``sim`` to ``run.end_time``, writing frames and probes to ``output``.

    The schedule: frames land on multiples of ``run.output_interval`` (only the step that
    crosses a frame time is shortened to end on it); probe samples are interpolated between
    steps (:class:`_ProbeSchedule`) and change no step. The health checks
    (:mod:`sphkit.engine.health`) run on every frame.

    The output follows the overwrite policy (``overwrite`` defaults to ``run.overwrite``) and
    is locked while the run writes it (:mod:`sphkit.engine.output_policy`). With ``profile``
    (default ``run.profile``) each section of the loop is timed (:mod:`sphkit.engine.profile`):
    the table lands in the file's ``profile`` attribute (JSON) and in
    ``sim.scheme.profile.summary``. SIGINT or SIGTERM
    end the run after the step in progress (RunInterruptedError, status ``interrupted at t = ...
    s (SIGINT)``); a failed write ends it with OutputWriteError, the file keeping its complete
    frames.

    With ``resume`` (:class:`sphkit.engine.continuation.Resume`, checked before) the run
    continues from a frame of an earlier run's file: ``output`` receives that file's frames
    up to it, the state is restored after the start-up work, and the loop steps on.

    A log beside the output (:mod:`sphkit.engine.runlog`, ``RUN.log``) records the command,
    (``command``, default this process's command line), config, versions, plan,
    ``early_warnings`` (those shown while the config was loaded and
    assembled) and every warning of the run, the health messages, the compilation time and
    the final status. With a progress bar, a first run says when numba starts compiling
    and how long it took.
    """
    lock = OutputLock(output).acquire()
    try:
        if resume is None:
            check_run_output(sim.config, output, overwrite)
        log = RunLog(output)
        status = ["failed"]
        show = sim.config.run.progress if progress is None else progress
        notice = CompileNotice()
        try:
            with StopFlag() as stop, tap_warnings(log=log), notice:
                log.start(sim.config, output, str(plan_of(sim)), early_warnings, command)
                return _run_locked(sim, Path(output), show, stop, log, notice, status,
                                   profile, resume)
        except BaseException as exc:
            if status[0] == "failed":
                status[0] = f"failed: {type(exc).__name__}: {exc}"
            raise
        finally:
            log.line(notice.summary())
            log.close(status[0])
    finally:
        lock.release()


def _run_locked(sim: Simulation, output: Path, progress: bool, stop: StopFlag, log: RunLog,
                notice: CompileNotice, final: list[str], profile: bool | None = None,
                resume: Resume | None = None) -> Path:
    """The time loop of :func:`run_simulation`; ``final[0]`` is set to the status the file
    records."""
    cfg = sim.config.run
    prof = StageProfile() if (cfg.profile if profile is None else profile) else None
    mark = prof.enter if prof is not None else None
    end = cfg.end_time
    eps = 1e-9 * end
    frame_dt = cfg.output_interval
    probe_dt = cfg.probe_interval or cfg.output_interval
    # the wall time starts before the first compilation (the guard asks the scheme's time
    # step), so that a study's stepping time, wall time minus compilation, stays >= 0
    wall0 = _time.perf_counter()
    guard(sim)  # [run.limits], the time-step floor and the scheme's warnings, before any file
    writer = (RunWriter(output, sim, started=wall0) if resume is None
              else resume.writer(sim))
    restart = RestartWriter(writer, enabled=cfg.restart == "frames")
    warn_if_locked(output)  # HDF5 loaded before sphkit turned its lock off: readers wait

    def close(status: str, **attrs: float | int | str | bool) -> None:
        final[0] = status
        writer.close(status, **attrs)

    scheme = sim.scheme
    status = "completed"
    bar = _Progress(progress, end)
    if progress:
        notice.say = bar.write
    health: HealthMonitor | None = None
    scheme.profile = prof
    builds0, build_s0 = sim.neighbors.builds, getattr(sim.neighbors, "build_seconds", 0.0)
    try:
        if mark:
            mark(STARTUP)
        scheme.initialise()
        if resume is None:  # the masses as the scheme set them
            writer.write_masses()
        limit = cfg.max_speed or scheme.speed_limit()
        check_state(sim, limit)
        health = HealthMonitor(sim, cfg.health)
        diag = scheme.diagnostics()
        values = health.measure(diag)  # the first measurement also finds the PPE residual
        writer.define_health(health.variables)
        probes = _ProbeSchedule(writer, sim, probe_dt, eps)
        per_step = health.needs_steps
        n_frame = 1
        dt_sum = 0.0
        if resume is None:
            writer.write_frame(sim, diag, values)
            health.judge(values)
            writer.write_probes(sim)
            restart.write(writer.frames - 1, *capture(sim, n_frame=n_frame, dt_sum=dt_sum,
                                                      probe_k=probes.k, health=health))
        else:  # the start-up work above as the run did it, then the frame's state
            n_frame, dt_sum = resume.restore(sim, health, probes)
            bar.update(sim.t, sim.step)
        interrupted = False
        while sim.t < end - eps:
            if stop:  # a signal arrived: end here, at the last frame written
                interrupted = True
                break
            if cfg.max_steps is not None and sim.step >= cfg.max_steps:
                status = f"stopped after max_steps = {cfg.max_steps}"
                break
            if mark:
                mark(TIME_STEP)
            next_frame = min(n_frame * frame_dt, end)
            dt = cfg.dt if cfg.dt is not None else scheme.time_step()
            if not np.isfinite(dt) or dt <= 0:
                raise InstabilityError(
                    f"unstable at step {sim.step}, t = {sim.t:.6g} s: time step is {dt}",
                    step=sim.step, time=sim.t, particle=None, quantity="time step")
            dt = min(dt, next_frame - sim.t)
            t_old = sim.t
            t_new = next_frame if abs(t_old + dt - next_frame) <= eps else t_old + dt
            if mark:
                mark(PROBES)
            before = probes.before_step(t_new)
            if mark:
                mark(STEP_START)
            scheme.step(dt)
            sim.t = t_new
            sim.step += 1
            if sim.step == 1:
                notice.report()  # most loops compile in the first force evaluation and step
            dt_sum += dt
            if mark:
                mark(OUTPUT)
            writer.add_step(sim.t, scheme.step_diagnostics())
            if mark:
                mark(STATE_CHECK)
            check_state(sim, limit)
            if mark:
                mark(HEALTH)
            if per_step:
                health.after_step(dt)
            if mark:
                mark(PROBES)
            probes.after_step(t_old, before)
            if sim.t >= n_frame * frame_dt - eps or sim.t >= end - eps:
                if mark:
                    mark(HEALTH)
                diag = scheme.diagnostics()
                values = health.measure(diag)
                if mark:
                    mark(OUTPUT)
                writer.write_frame(sim, diag, values)
                if mark:
                    mark(HEALTH)
                health.judge(values)
                n_frame = int(np.floor(sim.t / frame_dt + 1e-6)) + 1
                if mark:
                    mark(OUTPUT)
                restart.write(writer.frames - 1, *capture(
                    sim, n_frame=n_frame, dt_sum=dt_sum, probe_k=probes.k, health=health))
            if mark:
                mark(PROGRESS)
            bar.update(sim.t, sim.step)
        if prof is not None:
            prof.stop()
    except InstabilityError as exc:
        close(f"unstable: {exc}", steps=sim.step)
        bar.close(sim.t, sim.step)
        raise
    except OutputWriteError as exc:
        bar.close(sim.t, sim.step)
        close(f"aborted: {exc}", complete=False, steps=sim.step)
        raise
    except BaseException as exc:
        bar.close(sim.t, sim.step)
        close(f"aborted: {type(exc).__name__}: {exc}", complete=False, steps=sim.step)
        raise
    if interrupted:
        bar.close(sim.t, sim.step)
        last = writer.last_frame_time if writer.last_frame_time is not None else float("nan")
        status = (f"interrupted at t = {sim.t:.6g} s ({stop.signal_name}) after {sim.step} "
                  f"steps; {writer.frames} complete frames, the last at t = {last:.6g} s")
        close(status, steps=sim.step, mean_dt=dt_sum / max(sim.step, 1))
        raise RunInterruptedError(f"run interrupted by {stop.signal_name} at t = {sim.t:.6g} s; "
                             f"{output} keeps {writer.frames} complete frames (to t = "
                             f"{last:.6g} s)", signal_name=stop.signal_name or "",
                             signum=stop.signum, time=sim.t)
    bar.close(sim.t, sim.step)
    wall = _time.perf_counter() - wall0
    extra = {}
    if prof is not None:
        builds = sim.neighbors.builds - builds0
        prof.summary = prof.as_dict(sim.step, {
            "neighbor_builds": builds,
            "neighbor_build_s": getattr(sim.neighbors, "build_seconds", 0.0) - build_s0,
            "steps_per_build": sim.step / builds if builds else float("inf")})
        extra["profile"] = json.dumps(prof.summary)
    summary = health.summary()
    if summary:
        status = f"{status} with health warnings: {summary}"
        log.line(f"health: {summary}")
        health.warn()
    for note in health.notes:
        log.line(f"health note: {note}")
    close(status, steps=sim.step, mean_dt=dt_sum / max(sim.step, 1),
          neighbor_builds=sim.neighbors.builds,
          particle_steps_per_second=len(sim.particles) * sim.step / max(wall, 1e-9),
          health_notes="; ".join(health.notes),
          health_settings=json.dumps({k: [s.mode, s.bound]
                                      for k, s in health.settings.items()}), **extra)
    return Path(output)


def run(config: Config | str | Path, output: str | Path | None = None,
        overrides: list[str] | dict | None = None, progress: bool | None = None,
        registry: Registry | None = None, overwrite: bool | None = None) -> xr.Dataset:
    """Run a simulation and return its output as an xarray Dataset (also on disk).

    ``config`` is a :class:`sphkit.engine.config.Config` or a path to a config file.
    An existing output is refused (OutputError) unless ``overwrite`` (default
    ``run.overwrite``) is set and it is an sphkit run file.
    """
    from sphkit.engine.config import load_config

    with tap_warnings() as early:  # shown as usual, and copied into the run's log
        if not isinstance(config, Config):
            config = load_config(config, overrides=overrides, registry=registry)
        elif overrides:
            config = config.with_overrides(overrides, registry=registry)
        out = Path(output) if output is not None else default_output(config)
        check_run_output(config, out, overwrite)
        sim = assemble(config, registry=registry)
    run_simulation(sim, out, progress=progress, overwrite=overwrite, early_warnings=early)
    return open_run(out)


def continue_run(path: str | Path, output: str | Path | None = None,
                 overrides: list[str] | dict | None = None, from_time: float | None = None,
                 overwrite: bool = False, progress: bool | None = None,
                 registry: Registry | None = None) -> xr.Dataset:
    """Continue the run of the file ``path`` from a frame and return the continued run (the
    whole run, frames 0..k copied and the new ones) as an xarray Dataset.

    ``from_time`` (s) is a frame time of the file (default: its last frame with restart
    state, the last complete frame of an interrupted or killed run); ``overrides`` may
    change only the keys of :data:`sphkit.engine.continuation.SAFE_KEYS`, above all
    ``run.end_time``. The continuation is written to ``output`` (default
    ``<stem>_continued.nc`` beside the file); giving the file itself needs ``overwrite``.
    Every refusal is a :class:`sphkit.api.errors.ContinuationError` (or OutputError) raised
    before anything runs. docs/continue.md has the details."""
    plan = plan_continuation(path, overrides=overrides, from_time=from_time, output=output,
                             overwrite=overwrite, registry=registry)
    held = OutputLock(plan.source).acquire() if plan.staging is not None else None
    try:
        sim = assemble(plan.config, registry=registry)
        resume = Resume(plan)
        try:
            run_simulation(sim, plan.write_path, progress=progress, resume=resume)
        except (InstabilityError, RunInterruptedError):
            resume.finish()  # the file is closed and holds every complete frame
            raise
        resume.finish()
    finally:
        if held is not None:
            held.release()
    return open_run(plan.output)


#: reads of a file being written (its lock file exists) that fail are tried this many times,
#: waiting READ_RETRY_SECONDS x the attempt number between them: a read that overlaps the
#: writer's sync of a frame can fail ("NetCDF: HDF error"; measured 3 of 15 reads of a run
#: writing a frame every few ms, none on the next attempt)
READ_ATTEMPTS = 5
READ_RETRY_SECONDS = 0.1


def open_run(path: str | Path) -> xr.Dataset:
    """Load a run's netCDF file fully into memory (and close the file): only its complete
    frames, probe samples and steps (:func:`sphkit.engine.output.complete_part`), so a frame
    cut short by a kill is never presented as data.

    A file that a run is writing (its lock file exists) is read again if a read fails (up
    to :data:`READ_ATTEMPTS` times); if every attempt fails, OutputError names the run and
    says to set ``HDF5_USE_FILE_LOCKING=FALSE`` (HDF5's lock is then the likely cause: the
    writer loaded HDF5 with its lock on)."""
    import xarray as xr  # here, not at import: a run that writes its file needs no xarray

    lock = lock_path(path)
    for attempt in range(1, READ_ATTEMPTS + 1):
        try:
            with xr.open_dataset(path) as ds:
                return complete_part(ds).load()
        except (OSError, RuntimeError) as exc:
            if not lock.exists():
                raise
            if attempt == READ_ATTEMPTS:
                try:
                    holder = lock.read_text().strip()
                except OSError:
                    holder = "its lock file is gone"
                raise OutputError(
                    f"cannot read {str(path)!r} while a run writes it ({holder}) after "
                    f"{READ_ATTEMPTS} attempts: HDF5 locks a file it writes when the writer "
                    "loaded HDF5 before sphkit; set HDF5_USE_FILE_LOCKING=FALSE in the "
                    f"reader's environment before Python starts to read its complete frames "
                    f"({exc})") from None
            _time.sleep(READ_RETRY_SECONDS * attempt)
    raise AssertionError("unreachable")  # pragma: no cover
