"""The plugin registry: entry-point discovery (group ``sphkit``), lookup by name, clear errors.

Discovery is a chain of small functions (find entry points, drop blocked ones, load each,
remember failures) so each can be tested with fake entry points. Built-in plugins load
through exactly the same path as third-party ones.

Environment:
  ``SPHKIT_DISABLE_PLUGIN_AUTOLOAD=1``  load no entry points (add modules by hand or with
                                       ``SPHKIT_PLUGINS=mod1,mod2``)
  ``SPHKIT_BLOCK_PLUGINS=a,b``          skip entry points by name (e.g. ``schemes``), every
                                       plugin of a kind and name as ``kind:name`` (e.g.
                                       ``rheology:cross``), or only the one a distribution or
                                       entry point registers as ``source:kind:name`` (e.g.
                                       ``my-dist:rheology:cross``): the form that settles a
                                       duplicate name by blocking only the offending plugin
"""

from __future__ import annotations

import importlib
import inspect
import os
import re
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from types import ModuleType

import pluggy
from pydantic import BaseModel

from sphkit.api import hooks as hookspecs
from sphkit.api.errors import PluginError, did_you_mean
from sphkit.api.plugins import (
    KINDS,
    Body,
    Boundary,
    Kernel,
    Options,
    Plugin,
    Rheology,
    Scene,
    Scheme,
    Transform,
)
from sphkit.api.probes import ProbePlugin

GROUP = "sphkit"
BASES: dict[str, type[Plugin]] = {
    "kernel": Kernel,
    "rheology": Rheology,
    "scheme": Scheme,
    "boundary": Boundary,
    "body": Body,
    "scene": Scene,
    "transform": Transform,
    "probe": ProbePlugin,
}
_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


@dataclass(frozen=True)
class Source:
    """Where a plugin came from: entry-point name, distribution and version."""

    entry_point: str
    distribution: str
    version: str


@dataclass(frozen=True)
class Entry:
    """One registered plugin."""

    kind: str
    name: str
    cls: type[Plugin]
    source: Source


@dataclass(frozen=True)
class LoadFailure:
    """An entry point that could not be loaded, kept so lookups can explain themselves."""

    entry_point: str
    error: str


def find_entry_points(group: str = GROUP) -> list[EntryPoint]:
    """All installed entry points of the sphkit group."""
    return list(entry_points(group=group))


def blocked_names(env: Mapping[str, str] = os.environ) -> set[str]:
    """The entry-point names, ``kind:name`` and ``source:kind:name`` plugins blocked by
    ``SPHKIT_BLOCK_PLUGINS``."""
    raw = env.get("SPHKIT_BLOCK_PLUGINS", "")
    return {item.strip() for item in raw.split(",") if item.strip()}


def autoload_disabled(env: Mapping[str, str] = os.environ) -> bool:
    """True when ``SPHKIT_DISABLE_PLUGIN_AUTOLOAD`` is set to a non-empty value."""
    return bool(env.get("SPHKIT_DISABLE_PLUGIN_AUTOLOAD", ""))


def drop_blocked(eps: Iterable[EntryPoint], blocked: set[str]) -> list[EntryPoint]:
    """Entry points whose name is not blocked."""
    return [ep for ep in eps if ep.name not in blocked]


def source_of(ep: EntryPoint) -> Source:
    """Distribution name and version of an entry point (``?`` when unknown)."""
    dist = getattr(ep, "dist", None)
    if dist is None:
        return Source(ep.name, "?", "?")
    return Source(ep.name, dist.metadata["Name"] or "?", dist.version or "?")


class Registry:
    """Plugin classes by kind and name.

    Hooks receive the registry and call :meth:`add`. A class may be passed wherever a name is
    accepted (:meth:`get`), so a notebook can use a plugin that is not installed.
    """

    def __init__(self, blocked: Iterable[str] = ()) -> None:
        self._entries: dict[str, dict[str, Entry]] = {k: {} for k in KINDS}
        self._failures: list[LoadFailure] = []
        self._blocked = set(blocked)
        self._blocked_hits: dict[tuple[str, str], str] = {}
        self._current = Source("<direct>", "?", "?")
        self._pm = pluggy.PluginManager(hookspecs.PROJECT)
        self._pm.add_hookspecs(hookspecs)

    # -- building ----------------------------------------------------------------------------
    def add(self, cls: type[Plugin]) -> None:
        """Register a plugin class after checking its shape; duplicates are errors."""
        check_plugin_class(cls)
        spec = self._blocking(cls.kind, cls.name, self._current)
        if spec:
            self._blocked_hits[(cls.kind, cls.name)] = spec
            return
        existing = self._entries[cls.kind].get(cls.name)
        if existing is not None and existing.cls is not cls:
            raise PluginError(_duplicate_message(cls.kind, cls.name, existing, cls,
                                                 self._current))
        self._entries[cls.kind][cls.name] = Entry(cls.kind, cls.name, cls, self._current)

    def _blocking(self, kind: str, name: str, source: Source) -> str:
        """The block-list item that blocks this plugin from this source, or ''."""
        for spec in (f"{kind}:{name}", f"{source.distribution}:{kind}:{name}",
                     f"{source.entry_point}:{kind}:{name}"):
            if spec in self._blocked:
                return spec
        return ""

    def load_module(self, module: ModuleType | str, source: Source | None = None) -> None:
        """Register the hook implementations of a module and run them against this registry."""
        if isinstance(module, str):
            module = importlib.import_module(module)
        name = source.entry_point if source else module.__name__
        if self._pm.is_registered(module):
            return
        if self._pm.has_plugin(name):
            name = f"{name}#{id(module)}"
        self._pm.register(module, name=name)
        self._current = source or Source(name, "?", "?")
        try:
            for impl in self._pm.hook.sphkit_register.get_hookimpls():
                if impl.plugin is module:
                    impl.function(registry=self)
        finally:
            self._current = Source("<direct>", "?", "?")

    def load_entry_points(self, eps: Iterable[EntryPoint]) -> None:
        """Load each entry point; a failure is remembered, not raised."""
        for ep in eps:
            try:
                module = ep.load()
            except Exception as exc:  # noqa: BLE001 - any import error is reported later
                self._failures.append(LoadFailure(ep.name, f"{type(exc).__name__}: {exc}"))
                continue
            try:
                self.load_module(module, source_of(ep))
            except PluginError:
                raise
            except Exception as exc:  # noqa: BLE001
                self._failures.append(LoadFailure(ep.name, f"{type(exc).__name__}: {exc}"))

    # -- lookup ------------------------------------------------------------------------------
    def get(self, kind: str, name: str | type[Plugin]) -> type[Plugin]:
        """The plugin class of ``kind`` called ``name`` (or ``name`` itself if it is a class)."""
        if kind not in KINDS:
            raise PluginError(f"unknown plugin kind {kind!r}; kinds are {', '.join(KINDS)}")
        if isinstance(name, type):
            check_plugin_class(name)
            if name.kind != kind:
                raise PluginError(f"{name.__name__} is a {name.kind} plugin, not a {kind}")
            return name
        try:
            return self._entries[kind][name].cls
        except KeyError:
            raise PluginError(self._unknown_message(kind, name)) from None

    def names(self, kind: str) -> list[str]:
        """Registered names of a kind, sorted."""
        return sorted(self._entries[kind])

    def entries(self) -> list[Entry]:
        """Every registered plugin, by kind then name."""
        return [self._entries[k][n] for k in KINDS for n in sorted(self._entries[k])]

    @property
    def failures(self) -> list[LoadFailure]:
        return list(self._failures)

    def _unknown_message(self, kind: str, name: str) -> str:
        known = self.names(kind)
        msg = (f"unknown {kind} plugin {name!r}.{did_you_mean(name, known)} "
               f"Registered {kind} plugins: {', '.join(known) or '(none)'}.")
        if self._failures:
            fails = "; ".join(f"{f.entry_point}: {f.error}" for f in self._failures)
            msg += f" Entry points that failed to load: {fails}."
        spec = self._blocked_hits.get((kind, name))
        if spec:
            msg += f" It is blocked by SPHKIT_BLOCK_PLUGINS ({spec})."
        return msg


def _describe(source: Source, cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__} (entry point {source.entry_point!r}, " \
           f"distribution {source.distribution})"


def _block_spec(kind: str, name: str, mine: Source, other: Source) -> str:
    """A ``SPHKIT_BLOCK_PLUGINS`` item that blocks the plugin from ``mine`` and not the one
    from ``other``: by distribution if they differ, else by entry point; '' if neither does."""
    if mine.distribution not in ("?", other.distribution):
        return f"{mine.distribution}:{kind}:{name}"
    if mine.entry_point != other.entry_point:
        return f"{mine.entry_point}:{kind}:{name}"
    return ""


def _duplicate_message(kind: str, name: str, existing: Entry, cls: type, source: Source) -> str:
    msg = (f"duplicate {kind} plugin name {name!r}: registered by "
           f"{_describe(existing.source, existing.cls)} and again by {_describe(source, cls)}."
           " Rename one of them")
    second = _block_spec(kind, name, source, existing.source)
    first = _block_spec(kind, name, existing.source, source)
    if second:
        msg += (f", or block only one: SPHKIT_BLOCK_PLUGINS={second} blocks the second"
                + (f", {first} the first" if first else ""))
    else:
        msg += " (both come from the same entry point, so no block list can tell them apart)"
    return msg + "."


def check_plugin_class(cls: type) -> None:
    """Reject a class that is not a well-formed plugin, with the reason."""
    if not isinstance(cls, type) or not issubclass(cls, Plugin):
        raise PluginError(f"{cls!r} is not a sphkit plugin class (subclass one of "
                          f"sphkit.api.plugins.{', '.join(b.__name__ for b in BASES.values())})")
    if cls.kind not in BASES or not issubclass(cls, BASES[cls.kind]):
        raise PluginError(f"{cls.__qualname__}: kind {cls.kind!r} must be one of {KINDS}")
    if not isinstance(cls.name, str) or not _NAME.match(cls.name):
        raise PluginError(f"{cls.__qualname__}: name {cls.name!r} must be lower_snake_case")
    opts = cls.Options
    if not (isinstance(opts, type) and issubclass(opts, BaseModel)):
        raise PluginError(f"{cls.kind} plugin {cls.name!r}: Options must be a pydantic model")
    if opts.model_config.get("extra") != "forbid" or not issubclass(opts, Options):
        raise PluginError(f"{cls.kind} plugin {cls.name!r}: Options must forbid extra keys "
                          "and refuse booleans for numbers (subclass "
                          "sphkit.api.plugins.Options)")
    if cls.kind == "kernel":
        for attr in ("f", "df"):
            fn = getattr(cls, attr, None)
            if not _is_jitted(fn):
                raise PluginError(
                    f"kernel plugin {cls.name!r}: {attr} = {fn!r} must be a numba-jitted "
                    "scalar function (decorate it with sphkit.sph.jit.jit): the pair loops "
                    "inline it into compiled code, where a plain Python function cannot run")
    if cls.kind == "probe" and cls.sample is ProbePlugin.sample:
        raise PluginError(f"probe plugin {cls.name!r}: sample(snapshot) must be defined (the "
                          "value of the probe for one snapshot of the particles)")
    if cls.kind == "rheology":
        sig = inspect.signature(cls.viscosity)
        if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
            raise PluginError(f"rheology plugin {cls.name!r}: viscosity takes no **kwargs")
    if cls.kind == "transform":
        _check_transform(cls)


def _check_transform(cls: type[Plugin]) -> None:
    """A transform overrides ``apply(x, values, case)`` with exactly those parameters."""
    if getattr(cls.apply, "__func__", None) is Transform.apply.__func__:
        raise PluginError(f"transform plugin {cls.name!r}: define the classmethod "
                          "apply(x, values, case) -> (x, values)")
    params = list(inspect.signature(cls.apply).parameters.values())
    if any(p.kind in (p.VAR_KEYWORD, p.VAR_POSITIONAL) for p in params) or len(params) != 3:
        raise PluginError(f"transform plugin {cls.name!r}: apply must take exactly "
                          f"(x, values, case); got {inspect.signature(cls.apply)}")


def _is_jitted(fn: object) -> bool:
    """A numba dispatcher (it has ``py_func``), or any callable while numba's JIT is off
    (``NUMBA_DISABLE_JIT=1``, when ``jit`` returns the plain function)."""
    if not callable(fn):
        return False
    if hasattr(fn, "py_func"):
        return True
    numba = sys.modules.get("numba")
    disabled = numba.config.DISABLE_JIT if numba is not None else os.environ.get(
        "NUMBA_DISABLE_JIT", "0") not in ("", "0")
    return bool(disabled)


def distribution_registry(distribution: str = "sphkit") -> Registry:
    """A registry of one distribution's entry points only (sphkit's own plugins by
    default), whatever else is installed: what generated docs and sphkit's own tests that
    enumerate the built-ins use."""
    reg = Registry()
    reg.load_entry_points(ep for ep in find_entry_points()
                          if source_of(ep).distribution == distribution)
    return reg


def build_registry(env: Mapping[str, str] = os.environ) -> Registry:
    """A registry loaded the way the environment says (autoload, block list, extra modules)."""
    blocked = blocked_names(env)
    reg = Registry(blocked=blocked)
    if not autoload_disabled(env):
        reg.load_entry_points(drop_blocked(find_entry_points(), blocked))
    for mod in filter(None, (m.strip() for m in env.get("SPHKIT_PLUGINS", "").split(","))):
        reg.load_module(mod)
    return reg


_DEFAULT: dict[str, Registry] = {}


def get_registry(refresh: bool = False) -> Registry:
    """The registry built from the current environment, built once per process and reused."""
    if refresh or "default" not in _DEFAULT:
        _DEFAULT["default"] = build_registry()
    return _DEFAULT["default"]
