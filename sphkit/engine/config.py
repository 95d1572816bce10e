"""Validated configuration of a simulation: pydantic models, file loading, overrides.

Loading validates everything before anything is allocated or compiled. Each plugin's
section is validated by that plugin's own ``Options`` model; every error names the dotted
key, the value, what is allowed and the plugin that owns the key.
"""

from __future__ import annotations

import copy
import json
import re
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from sphkit.api.errors import ConfigError, PluginError, did_you_mean
from sphkit.api.plugins import Options, Plugin
from sphkit.api.strict import NumbersNotBooleans, Refused, bounded_repr
from sphkit.engine.registry import Registry, get_registry

PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
"""A finite number > 0."""


class _Strict(NumbersNotBooleans):
    """Base of the core's config tables: unknown keys, booleans given for numbers, and inf
    or NaN given for any number are errors."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


HealthMode = Literal["off", "warn", "error"]
MAX_SPEED = 1e150
"""Largest run.max_speed accepted, m/s: its square, 1e300, is still a finite float64."""


class HealthCheckConfig(_Strict):
    """Mode and bound of one health check; unset: the scheme's default (docs/health.md).

    In a file either a table (``density_error = { mode = "error", bound = 0.02 }``), a mode
    alone (``energy = "off"``) or a bound alone (``volume = 0.01``)."""

    mode: HealthMode | None = Field(
        None, description="off: not measured; warn: the run completes and its status says "
        "which check passed its bound, when and by how much; error: the run stops like a "
        "blow-up (default: the scheme's)")
    bound: PositiveFloat | None = Field(
        None, description="the value above which the check is flagged, dimensionless "
        "(default: the scheme's)")

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, value: Any) -> Any:
        if isinstance(value, bool):
            raise ValueError("must be a mode ('off', 'warn' or 'error'), a bound (a number) "
                             "or a table { mode = ..., bound = ... }, not a boolean")
        if isinstance(value, str):
            return {"mode": value}
        if isinstance(value, int | float) and not isinstance(value, bool):
            return {"bound": value}
        _known_keys(cls, value, "a health check")
        return value


def _known_keys(model: type[BaseModel], value: Any, what: str) -> None:
    """Unknown keys of a table are an error naming them, the closest key and the valid
    ones of this table (not of the file's top level)."""
    if not isinstance(value, dict):
        return
    valid = list(model.model_fields)
    bad = [k for k in value if k not in valid]
    if bad:
        raise ValueError(f"unknown key {bad[0]!r} of {what}.{did_you_mean(bad[0], valid)} "
                         f"Valid keys: {', '.join(valid)}")


def _check(meaning: str) -> Any:
    return Field(default_factory=HealthCheckConfig, description=meaning)


class HealthConfig(_Strict):
    """[run.health]: per check its mode (off / warn / error) and bound (docs/health.md)."""

    @model_validator(mode="before")
    @classmethod
    def _checks(cls, value: Any) -> Any:
        _known_keys(cls, value, "[run.health] (the health checks)")
        return value

    density_error: HealthCheckConfig = _check(
        "largest |rho - rho_0| / rho_0 per fluid material, each frame")
    energy: HealthCheckConfig = _check(
        "energy created: (E - E_0 - W) / E_0, E kinetic + potential + elastic, W the work of "
        "a body force along a periodic axis; not checked with moving walls or bodies")
    volume: HealthCheckConfig = _check("|V / V_0 - 1| per material, V = sum m / rho")
    mass: HealthCheckConfig = _check("|M / M_0 - 1| per material")
    ppe_residual: HealthCheckConfig = _check(
        "largest relative pressure-solve residual since the last frame (schemes that solve "
        "one)")
    free_surface: HealthCheckConfig = _check(
        "share of the fluid flagged free surface, where the fluid had no free surface at the "
        "start (schemes that flag one)")
    disorder: HealthCheckConfig = _check(
        "share of the fluid particles with a neighbour closer than 0.5 dx (pairing, "
        "clumping), each frame")


class LimitsConfig(_Strict):
    """[run.limits]: resource bounds past which a run is refused before it starts
    (:mod:`sphkit.engine.limits`)."""

    @model_validator(mode="before")
    @classmethod
    def _keys(cls, value: Any) -> Any:
        _known_keys(cls, value, "[run.limits] (the resource guards)")
        return value

    max_output_gb: PositiveFloat = Field(
        10.0, description="largest estimated output file, GB (1e9 bytes): frames x fields x "
        "particles x 8 bytes plus probe samples")
    max_steps_estimate: PositiveFloat = Field(
        1e8, description="largest estimated number of steps, end_time / the initial dt plus "
        "one per frame (run.max_steps, when set, caps the estimate)")


class RunConfig(_Strict):
    """Time loop and output settings."""

    end_time: PositiveFloat = Field(description="simulated time to reach, s")
    output_interval: PositiveFloat = Field(description="simulated time between frames, s")
    probe_interval: PositiveFloat | None = Field(
        None, description="simulated time between probe samples, s (default: output_interval)")
    dt: PositiveFloat | None = Field(
        None, description="fixed time step, s (default: the scheme's adaptive step)")
    max_steps: int | None = Field(None, gt=0, description="stop after this many steps")
    max_speed: PositiveFloat | None = Field(
        None, description="blow-up bound on particle speed, m/s (default: the scheme's)")
    output: str | None = Field(None, description="netCDF path (default: <config stem>.nc)")
    overwrite: bool = Field(
        False, description="write over an existing sphkit run file at the output path (never "
        "over the config itself or a file sphkit did not write)")
    output_precision: Literal["float64", "float32"] = Field(
        "float64", description="floating type of the per-particle fields in the file (x, y, "
        "u, v, p, rho, mu, shear_rate): float32 halves them and keeps 7 significant digits; "
        "time, mass, probes and diagnostics stay float64")
    output_compression: int = Field(
        1, ge=0, le=9, description="zlib (deflate) level of the per-particle fields, with "
        "the shuffle filter (0: uncompressed; docs/output.md has the measured sizes and "
        "write times)")
    progress: bool = Field(True, description="show a progress bar")
    profile: bool = Field(
        False, description="time each section of the step (the scheme's stages, output, "
        "probes, health checks) and write the table to the run file's profile attribute "
        "(JSON); sphkit run --profile sets it and prints the table")
    restart: Literal["frames", "off"] = Field(
        "frames", description="restart state for sphkit run --continue: 'frames' saves, at "
        "every frame, what a continued run needs to equal the uninterrupted one bit for bit "
        "(group 'restart' of the output); 'off' saves none (a smaller file that cannot be "
        "continued)")
    neighbor_skin: float | None = Field(
        None, ge=0.0, le=1.0,
        description="Verlet skin of the neighbour list as a fraction of the kernel support "
        "(default: the scheme's; wcsph 0.1, isph_three_step 0.05)")
    health: HealthConfig = Field(
        default_factory=HealthConfig,
        description="health checks: per check off / warn / error and a bound")
    limits: LimitsConfig = Field(
        default_factory=LimitsConfig,
        description="resource guards: largest estimated output and number of steps")

    @field_validator("max_speed")
    @classmethod
    def _speed_squares_finitely(cls, value: float | None) -> float | None:
        if value is not None and value > MAX_SPEED:
            raise ValueError(f"must be at most {MAX_SPEED:g} m/s (the blow-up test compares "
                             "squared speeds, and the square must be a finite number)")
        return value


class PluginChoice(BaseModel):
    """A resolved plugin section: its name, class and validated options."""

    model_config = ConfigDict(frozen=True, arbitrary_types_allowed=True)

    name: str
    cls: Any = Field(exclude=True)
    options: Any

    def dump(self) -> dict[str, Any]:
        return {"name": self.name, **self.options.model_dump(mode="json")}


class KernelChoice(PluginChoice):
    """Kernel section: a plugin plus the smoothing length ratio h/dx."""

    h_over_dx: float = 1.5

    def dump(self) -> dict[str, Any]:
        return {**super().dump(), "h_over_dx": self.h_over_dx}


class ProbeChoice(PluginChoice):
    """A resolved ``[[probes]]`` table: ``variable`` is the output variable it records,
    ``name`` the probe plugin (its ``type`` in the file)."""

    variable: str

    def dump(self) -> dict[str, Any]:
        return {"name": self.variable, "type": self.name,
                **self.options.model_dump(mode="json")}


class Material(BaseModel):
    """A fluid material: its name, reference density and rheology."""

    model_config = ConfigDict(frozen=True, arbitrary_types_allowed=True)

    name: str
    density: float
    rheology: PluginChoice

    def dump(self) -> dict[str, Any]:
        return {"name": self.name, "density": self.density,
                "rheology": {"model": self.rheology.name,
                             **self.rheology.options.model_dump(mode="json")}}


class _RawMaterial(_Strict):
    name: str = Field(pattern=r"^[A-Za-z][A-Za-z0-9_\-]*$",
                      description="material name used by scenes")
    density: PositiveFloat = Field(description="reference density rho_0, kg/m^3")
    rheology: dict[str, Any] = Field(
        default_factory=lambda: {"model": "newtonian", "mu": 0.0},
        description="rheology table: model = <rheology plugin> and its parameters")


class _RawConfig(_Strict):
    run: RunConfig
    scene: dict[str, Any] = Field(description="scene table: name = <scene plugin> and options")
    scheme: dict[str, Any] = Field(default_factory=lambda: {"name": "wcsph"},
                                   description="scheme table: name = <scheme plugin>")
    kernel: dict[str, Any] = Field(default_factory=lambda: {"name": "cubic_spline"},
                                   description="kernel table: name and h_over_dx")
    boundary: dict[str, Any] = Field(default_factory=lambda: {"name": "dummy_particles"},
                                     description="boundary table: name = <boundary plugin>")
    materials: list[_RawMaterial] = Field(min_length=1, description="[[materials]] tables")
    bodies: list[dict[str, Any]] = Field(default_factory=list, description="[[bodies]] tables")
    gravity: tuple[float, float] = Field((0.0, -9.81), description="body force, m/s^2")
    probes: list[dict[str, Any]] = Field(
        default_factory=list, description="[[probes]] tables: name = <output variable>, "
        "type = <probe plugin> and its options (docs/probes.md)")

    @field_validator("materials")
    @classmethod
    def _unique_names(cls, mats: list[_RawMaterial]) -> list[_RawMaterial]:
        names = [m.name for m in mats]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"material names must be unique; repeated: {sorted(dup)}")
        return mats


class Config(BaseModel):
    """A fully validated simulation configuration (frozen)."""

    model_config = ConfigDict(frozen=True, arbitrary_types_allowed=True)

    run: RunConfig
    scene: PluginChoice
    scheme: PluginChoice
    kernel: KernelChoice
    boundary: PluginChoice
    materials: tuple[Material, ...]
    bodies: tuple[PluginChoice, ...] = ()
    gravity: tuple[float, float]
    source: str | None = None
    probes: tuple[ProbeChoice, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The resolved config (defaults filled in) as plain data; loads back to an equal Config."""
        out = {
            "run": self.run.model_dump(mode="json"),
            "scene": self.scene.dump(),
            "scheme": self.scheme.dump(),
            "kernel": self.kernel.dump(),
            "boundary": self.boundary.dump(),
            "materials": [m.dump() for m in self.materials],
            "bodies": [b.dump() for b in self.bodies],
            "gravity": list(self.gravity),
        }
        if self.probes:  # only when set, so configs without probes keep their old form
            out["probes"] = [p.dump() for p in self.probes]
        return out

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    def material(self, name: str) -> Material:
        for m in self.materials:
            if m.name == name:
                return m
        raise ConfigError(f"unknown material {name!r}.{did_you_mean(name, self.material_names)}"
                          f" Defined materials: {', '.join(self.material_names)}")

    @property
    def material_names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.materials)

    def with_overrides(self, overrides: dict[str, Any] | list[str],
                       registry: Registry | None = None) -> Config:
        """A new Config with dotted-key overrides applied and everything validated again."""
        raw = self.to_dict()
        items = parse_overrides(overrides) if isinstance(overrides, list) else overrides
        for key, value in items.items():
            set_dotted(raw, key, value)
        return validate_config(raw, registry=registry, source=self.source)


# -- reading -------------------------------------------------------------------------------
MAX_FILE_BYTES = 8 * 2**20
"""Largest config or study file read, bytes (a config is a few kB)."""
MAX_VALUES = 100_000
"""Most values (table entries and list items, YAML aliases counted at every use) a loaded
file or a --set value may hold."""
MAX_DEPTH = 64
"""Deepest nesting of tables and lists a loaded file or a --set value may have."""


def read_file(path: str | Path) -> dict[str, Any]:
    """Parse a TOML, YAML or JSON file (UTF-8 text) into plain data.

    Refused with a :class:`ConfigError`: a missing path or a directory, an unreadable file,
    a file over :data:`MAX_FILE_BYTES`, bytes that are not UTF-8 text (a binary file, a
    Latin-1 file), a syntax error, and data with more than :data:`MAX_VALUES` values or
    nested deeper than :data:`MAX_DEPTH` (a YAML alias bomb)."""
    path = Path(path)
    where = f"config file {str(path)!r}"
    if path.is_dir():
        raise ConfigError(f"{where} is a directory, not a config file")
    if not path.is_file():
        raise ConfigError(f"{where} does not exist")
    suffix = path.suffix.lower()
    if suffix not in (".toml", ".yaml", ".yml", ".json"):
        raise ConfigError(f"{where}: unknown format {suffix!r}; use .toml, .yaml, .yml or "
                          ".json")
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ConfigError(f"{where} is {size} bytes; a config file may be at most "
                              f"{MAX_FILE_BYTES} bytes")
        blob = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{where} cannot be read: {exc.strerror or exc}") from None
    text = decode_text(blob, where)
    try:
        if suffix == ".toml":
            data: Any = tomllib.loads(text)
        elif suffix == ".json":
            data = json.loads(text)
        else:
            import yaml

            data = yaml.safe_load(text)
    except RecursionError:
        raise ConfigError(f"{where} nests tables or lists too deeply to parse") from None
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, ValueError) as exc:
        raise ConfigError(f"{where} could not be parsed: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - yaml errors (yaml is imported lazily)
        raise ConfigError(f"{where} could not be parsed: {bounded_repr(str(exc), 600)[1:-1]}"
                          ) from None
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must hold a table/mapping at top level; got "
                          f"{type(data).__name__}")
    check_size(data, where)
    return data


def decode_text(blob: bytes, where: str) -> str:
    """``blob`` as UTF-8 text (a BOM is dropped), or a ConfigError saying what it is."""
    if b"\x00" in blob[:8192]:
        raise ConfigError(f"{where} is a binary file (it holds NUL bytes), not a TOML, YAML "
                          "or JSON text")
    try:
        return blob.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = blob[: exc.start].count(b"\n") + 1
        raise ConfigError(f"{where} is not UTF-8 text: byte 0x{blob[exc.start]:02x} on line "
                          f"{line} (byte {exc.start}) cannot be decoded; save the file as "
                          "UTF-8 (a Latin-1 file, or a binary one?)") from None


def check_size(data: Any, where: str) -> None:
    """Refuse data with more than :data:`MAX_VALUES` values or deeper than
    :data:`MAX_DEPTH`; shared sub-objects (YAML aliases) count at every use, and the walk
    stops at the limit, so an alias bomb is refused in milliseconds."""
    count = 0
    stack: list[tuple[Any, int]] = [(data, 0)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise ConfigError(f"{where}: tables and lists nest deeper than {MAX_DEPTH} "
                              "levels; a config nests a few")
        if isinstance(node, dict):
            items: Any = node.values()
        elif isinstance(node, list | tuple):
            items = node
        else:
            continue
        count += len(node)
        if count > MAX_VALUES:
            raise ConfigError(f"{where}: holds more than {MAX_VALUES} values (YAML aliases "
                              "counted at every use); a config holds a few hundred")
        stack.extend((child, depth + 1) for child in items)


def load_config(path: str | Path, overrides: list[str] | dict[str, Any] | None = None,
                registry: Registry | None = None) -> Config:
    """Load and validate a simulation config file (TOML, YAML or JSON).

    ``overrides`` are dotted keys (``{"scene.dx": 0.01}`` or ``["scene.dx=0.01"]``) applied
    before validation; a list of materials is addressed by material name
    (``materials.water.density``).
    """
    raw = read_file(path)
    if overrides:
        items = parse_overrides(overrides) if isinstance(overrides, list) else overrides
        for key, value in items.items():
            set_dotted(raw, key, value)
    return validate_config(raw, registry=registry, source=str(path))


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["a.b=1", "c=x"]`` to ``{"a.b": 1, "c": "x"}``; values parse as TOML, else strings."""
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"override {item!r} must look like dotted.key=value")
        key, value = item.split("=", 1)
        out[key.strip()] = parse_value(value.strip())
        check_size(out[key.strip()], f"override {key.strip()!r}")
    return out


def parse_value(text: str) -> Any:
    """Interpret a command-line value as TOML (number, bool, array, inline table), else str."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        return text


def set_dotted(raw: dict[str, Any], key: str, value: Any) -> None:
    """Set ``raw[a][b]... = value`` for ``key = "a.b..."``; lists of tables match by name."""
    parts = key.split(".")
    node: Any = raw
    for depth, part in enumerate(parts[:-1]):
        node = _child(node, part, ".".join(parts[: depth + 1]))
    last = parts[-1]
    if isinstance(node, list):
        node[_list_index(node, last, key)] = value
    elif isinstance(node, dict):
        node[last] = copy.deepcopy(value)
    else:
        raise ConfigError(f"override {key!r}: {'.'.join(parts[:-1])!r} is not a table")


def _child(node: Any, part: str, where: str) -> Any:
    if isinstance(node, dict):
        return node.setdefault(part, {})
    if isinstance(node, list):
        return node[_list_index(node, part, where)]
    raise ConfigError(f"override key {where!r}: parent is a value, not a table")


def _list_index(items: list[Any], part: str, where: str) -> int:
    names = [it.get("name") for it in items if isinstance(it, dict)]
    for i, it in enumerate(items):
        if isinstance(it, dict) and it.get("name") == part:
            return i
    if part.isdigit() and int(part) < len(items):
        return int(part)
    raise ConfigError(f"override key {where!r}: no entry named {part!r}."
                      f"{did_you_mean(part, [n for n in names if n])} Entries: {names}")


# -- validation ----------------------------------------------------------------------------
def validate_config(raw: dict[str, Any], registry: Registry | None = None,
                    source: str | None = None) -> Config:
    """Validate plain data (as read from a file) into a :class:`Config`."""
    reg = registry or get_registry()
    if not isinstance(raw, dict):
        raise ConfigError(f"a config must be a table/mapping; got {bounded_repr(raw)}")
    try:
        base = _RawConfig.model_validate(raw)
    except ValidationError as exc:
        raise ConfigError(_by_material_name(format_validation_error(exc, "", _RawConfig, None),
                                            raw)) from None
    materials = []
    for i, mat in enumerate(base.materials):
        rheo = dict(mat.rheology)
        if "model" not in rheo:
            raise ConfigError(f"materials.{mat.name}.rheology needs model = <rheology plugin>; "
                              f"registered: {', '.join(reg.names('rheology'))}")
        model = rheo.pop("model")
        choice = resolve_plugin(reg, "rheology", model, rheo, f"materials.{mat.name}.rheology",
                                name_key="model")
        materials.append(Material(name=mat.name, density=mat.density, rheology=choice))
        del i
    kernel_raw = dict(base.kernel)
    h_over_dx = kernel_raw.pop("h_over_dx", 1.5)
    if (isinstance(h_over_dx, bool) or not isinstance(h_over_dx, int | float)
            or not 0.5 <= float(h_over_dx) <= 4.0):
        flag = isinstance(h_over_dx, bool)
        shown = str(h_over_dx).lower() if flag else bounded_repr(h_over_dx)
        raise ConfigError(f"kernel.h_over_dx = {shown}: must be a number in [0.5, 4]"
                          + (", not a boolean" if flag else "")
                          + " (smoothing length over initial particle spacing)")
    kname = _pop_name(kernel_raw, "kernel")
    kchoice = resolve_plugin(reg, "kernel", kname, kernel_raw, "kernel",
                             table_keys=("name", "h_over_dx"))
    bodies = []
    for j, body in enumerate(base.bodies):
        body = dict(body)
        bodies.append(resolve_plugin(reg, "body", _pop_name(body, f"bodies.{j}"), body,
                                     f"bodies.{j}"))
    sections = {}
    for kind, key in (("scene", "scene"), ("scheme", "scheme"), ("boundary", "boundary")):
        sec = dict(getattr(base, key))
        sections[key] = resolve_plugin(reg, kind, _pop_name(sec, key), sec, key)
    return Config(
        run=base.run,
        scene=sections["scene"],
        scheme=sections["scheme"],
        kernel=KernelChoice(name=kchoice.name, cls=kchoice.cls, options=kchoice.options,
                            h_over_dx=float(h_over_dx)),
        boundary=sections["boundary"],
        materials=tuple(materials),
        bodies=tuple(bodies),
        gravity=base.gravity,
        source=source,
        probes=resolve_probes(reg, base.probes),
    )


def _by_material_name(message: str, raw: dict[str, Any]) -> str:
    """``materials.0.density`` written as ``materials.water.density`` (the name a --set
    override uses) where entry 0 has a name."""
    mats = raw.get("materials")
    if not isinstance(mats, list):
        return message

    def name(match: re.Match[str]) -> str:
        i = int(match.group(1))
        entry = mats[i] if i < len(mats) else None
        label = entry.get("name") if isinstance(entry, dict) else None
        if isinstance(label, str) and re.fullmatch(r"[A-Za-z][A-Za-z0-9_\-]*", label):
            return f"materials.{label}"
        return match.group(0)

    return re.sub(r"\bmaterials\.(\d+)\b", name, message)


#: output variable names of a run that a [[probes]] name may not take
RESERVED_NAMES = ("time", "particle", "kind", "material", "mass", "probe_time", "step",
                  "step_time", "x", "y", "u", "v", "p", "rho", "mu", "shear_rate")
_VARIABLE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def resolve_probes(reg: Registry, tables: list[dict[str, Any]]) -> tuple[ProbeChoice, ...]:
    """Validate ``[[probes]]`` tables: each needs ``name`` (the output variable: a letter,
    then letters, digits, _; unique, not a core variable) and ``type`` (a probe plugin), the
    rest validated by that plugin's options. Errors are addressed ``probes.<name>``."""
    out: list[ProbeChoice] = []
    seen: dict[str, int] = {}
    for j, table in enumerate(tables):
        table = dict(table)
        var = table.pop("name", None)
        where = f"probes.{var}" if isinstance(var, str) and var else f"probes.{j}"
        if not isinstance(var, str) or not _VARIABLE.match(var):
            raise ConfigError(f"{where}.name = {var!r}: each [[probes]] table needs name = "
                              "<output variable>, a letter then letters, digits or _")
        if var in RESERVED_NAMES:
            raise ConfigError(f"{where}.name = {var!r}: taken by a variable of every run "
                              f"({', '.join(RESERVED_NAMES)}); choose another name")
        if var in seen:
            raise ConfigError(f"{where}.name = {var!r}: repeated (probes {seen[var]} and {j}); "
                              "probe names must be unique")
        seen[var] = j
        if "type" not in table:
            raise ConfigError(f"{where} needs type = <probe plugin>; registered: "
                              f"{', '.join(reg.names('probe')) or '(none)'}")
        kind = table.pop("type")
        choice = resolve_plugin(reg, "probe", kind, table, where, name_key="type")
        out.append(ProbeChoice(name=choice.name, cls=choice.cls, options=choice.options,
                               variable=var))
    return tuple(out)


def _pop_name(section: dict[str, Any], path: str) -> str:
    if "name" not in section:
        raise ConfigError(f"{path} needs name = <plugin name>; a table that is given replaces "
                          "the default one, name included")
    name = section.pop("name")
    if not isinstance(name, str):
        raise ConfigError(f"{path}.name = {bounded_repr(name)}: must be a plugin name (a "
                          "string)")
    return name


def resolve_plugin(reg: Registry, kind: str, name: str | type[Plugin], values: dict[str, Any],
                   path: str, name_key: str = "name",
                   table_keys: tuple[str, ...] | None = None) -> PluginChoice:
    """Look up a plugin and validate ``values`` with its Options model; ``table_keys``
    (default: ``name_key``) are the keys of the table that are not options."""
    try:
        cls = reg.get(kind, name)
    except PluginError as exc:
        raise ConfigError(f"{path}.{name_key} = {bounded_repr(name)}: {exc}") from None
    try:
        options = cls.Options.model_validate(values)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(
            exc, path, cls.Options, cls,
            table_keys=(name_key,) if table_keys is None else table_keys)) from None
    return PluginChoice(name=cls.name, cls=cls, options=options)


def format_validation_error(exc: ValidationError, prefix: str, model: type[BaseModel],
                            plugin: type[Plugin] | None,
                            table_keys: tuple[str, ...] = ()) -> str:
    """One paragraph per problem: dotted key, value (quoted within
    :data:`sphkit.api.strict.REPR_CHARS` characters), what is allowed, owning plugin.

    An unknown key lists the valid keys of the table it is in (``table_keys`` are keys of
    ``model``'s own table that are not its fields, such as a plugin table's ``name``)."""
    owner = f" ({plugin.kind} plugin {plugin.name!r})" if plugin else ""
    lines: list[str] = []
    merged: dict[str, int] = {}  # dotted path -> index in lines, for union members
    first: dict[int, str] = {}  # index in lines -> the message written there
    for err in exc.errors():
        loc = _without_union_tags([str(p) for p in err["loc"]])
        dotted = ".".join([prefix, *loc] if prefix else loc) or prefix
        table = _table_model(model, loc[:-1])
        field_desc = _field_description(table or model, loc[-1:] if table else loc)
        value = err.get("input")
        if err["type"] == "extra_forbidden":
            valid = [f.alias or name for name, f in (table or model).model_fields.items()]
            if table is model or len(loc) <= 1:
                valid = [*table_keys, *valid]
            lines.append(f"unknown key {dotted!r}{owner}.{did_you_mean(loc[-1], valid)} "
                         f"Valid keys: {', '.join(valid) or '(none)'}.")
            continue
        if err["type"] == "missing":
            lines.append(f"{dotted} is required{owner}{field_desc}.")
            continue
        msg = (value.why if isinstance(value, Refused)
               else err["msg"].removeprefix("Value error, "))
        shown = repr(value) if isinstance(value, Refused) else bounded_repr(value)
        if dotted in merged:  # another member of a union: one line, its options joined
            i = merged[dotted]
            if msg not in lines[i]:
                lines[i] = lines[i].replace(f": {first[i]}", f": {first[i]}, or "
                                            f"{msg[:1].lower()}{msg[1:]}", 1)
            continue
        merged[dotted] = len(lines)
        first[len(lines)] = msg
        lines.append(f"{dotted} = {shown}: {msg}{field_desc}{owner}.")
    return "\n".join(lines)


_UNION_TAG = re.compile(r"^(?:[a-z_-]*\[.*\]|float|int|str|bool|bytes|none|list|dict|tuple|"
                        r"(?:constrained|function|lax|json|literal|nullable|model)-.*)$")


def _without_union_tags(loc: list[str]) -> list[str]:
    """``loc`` without the union-member tags pydantic inserts (``dict[str,any]``,
    ``constrained-float``, ``function-after[...]``); discriminator values (a model's
    tag such as ``rectangle``) and field names stay."""
    return [p for p in loc if not _UNION_TAG.match(p)] or loc


def _table_model(model: type[BaseModel], loc: list[str]) -> type[BaseModel] | None:
    """The pydantic model of the table at ``loc`` inside ``model`` (list indices skipped; in
    a union of models, the member a discriminator tag in ``loc`` names, else the first that
    has the key), or None when ``loc`` leaves the models (a free dict)."""
    candidates: list[type[BaseModel]] = [model]
    for part in loc:
        if part.isdigit():
            continue
        tagged = [m for m in candidates if _tag_of(m) == part]
        if tagged:
            candidates = tagged
            continue
        info = next((f for m in candidates for name, f in m.model_fields.items()
                     if (f.alias or name) == part), None)
        if info is None:
            return None
        candidates = _models_in(info.annotation)
        if not candidates:
            return None
    return candidates[0]


def _tag_of(model: type[BaseModel]) -> str | None:
    """The value of a single-valued Literal field (a discriminator), if the model has one."""
    for f in model.model_fields.values():
        args = getattr(f.annotation, "__args__", ())
        if getattr(f.annotation, "__origin__", None) is Literal and len(args) == 1:
            return str(args[0])
    return None


def _models_in(annotation: Any, depth: int = 0) -> list[type[BaseModel]]:
    """The pydantic model classes inside an annotation (``X | None``, ``list[X | Y]``)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    if depth > 4:
        return []
    return [m for arg in getattr(annotation, "__args__", ()) or ()
            for m in _models_in(arg, depth + 1)]


def _model_in(annotation: Any) -> type[BaseModel] | None:
    """The first pydantic model class inside an annotation."""
    found = _models_in(annotation)
    return found[0] if found else None


def _field_description(model: type[BaseModel], loc: list[str]) -> str:
    if not loc:
        return ""
    by_key = {f.alias or name: f for name, f in model.model_fields.items()}
    info = by_key.get(loc[0]) or model.model_fields.get(loc[0])
    if info is None or not info.description:
        return ""
    return f" ({loc[0]}: {info.description})"


__all__ = ["Config", "HealthCheckConfig", "HealthConfig", "Material", "Options", "PluginChoice",
           "ProbeChoice", "RunConfig", "load_config", "validate_config", "read_file", "set_dotted",
           "parse_overrides"]
