"""Plugin discovery, registration checks and lookup errors."""

import types
from importlib.metadata import EntryPoint

import pytest

from sphkit import hookimpl
from sphkit.api.errors import PluginError
from sphkit.api.plugins import Options, Rheology
from sphkit.engine.registry import (
    Registry,
    autoload_disabled,
    blocked_names,
    build_registry,
    drop_blocked,
    find_entry_points,
    get_registry,
)


class FakeParams(Options):
    mu: float = 1.0


def make_rheology(name="fake_model"):
    class Fake(Rheology):
        Options = FakeParams
        description = "test model"
        needs_strain_rate = False

        @classmethod
        def viscosity(cls, shear_rate, params):
            return shear_rate * 0 + params.mu

    Fake.name = name
    return Fake


def plugin_module(*classes):
    mod = types.ModuleType("fake_plugin_module")

    @hookimpl
    def sphkit_register(registry):
        for c in classes:
            registry.add(c)

    mod.sphkit_register = sphkit_register
    return mod


def test_builtins_come_through_entry_points():
    names = {ep.name for ep in find_entry_points()}
    assert {"kernels", "rheology", "schemes", "boundaries", "scenes"} <= names
    reg = get_registry()
    entry = next(e for e in reg.entries() if e.name == "cubic_spline")
    assert entry.source.distribution == "sphkit"
    assert entry.source.entry_point == "kernels"


def test_every_kind_has_a_builtin():
    reg = get_registry()
    for kind in ("kernel", "rheology", "scheme", "boundary", "scene"):
        assert reg.names(kind), kind


def test_module_registration_and_lookup_by_name_or_class():
    reg = Registry()
    Fake = make_rheology()
    reg.load_module(plugin_module(Fake))
    assert reg.get("rheology", "fake_model") is Fake
    assert reg.get("rheology", Fake) is Fake  # a class is accepted where a name is


def test_duplicate_name_names_both_plugins():
    reg = Registry()
    reg.load_module(plugin_module(make_rheology("twin")))
    with pytest.raises(PluginError, match="duplicate rheology plugin name 'twin'") as info:
        reg.load_module(plugin_module(make_rheology("twin")))
    assert "registered by" in str(info.value) and "and again by" in str(info.value)


def test_unknown_name_lists_registered_and_suggests():
    reg = Registry()
    reg.load_module(plugin_module(make_rheology("carreau")))
    with pytest.raises(PluginError) as info:
        reg.get("rheology", "carrea")
    msg = str(info.value)
    assert "unknown rheology plugin 'carrea'" in msg
    assert "Did you mean 'carreau'" in msg and "Registered rheology plugins: carreau" in msg


def test_failed_entry_point_is_remembered_and_shown():
    reg = Registry()
    bad = EntryPoint(name="broken", value="no_such_module_xyz", group="sphkit")
    reg.load_entry_points([bad])
    assert reg.failures and reg.failures[0].entry_point == "broken"
    with pytest.raises(PluginError, match="broken: ModuleNotFoundError"):
        reg.get("scheme", "isph")


def test_malformed_plugins_are_rejected_at_registration():
    reg = Registry()

    class NoName(Rheology):
        Options = FakeParams

    with pytest.raises(PluginError, match="lower_snake_case"):
        reg.add(NoName)

    from pydantic import BaseModel

    class Loose(BaseModel):
        mu: float = 1.0

    Bad = make_rheology("loose")
    Bad.Options = Loose
    with pytest.raises(PluginError, match="must forbid extra keys"):
        reg.add(Bad)

    Kw = make_rheology("kwargs_model")
    Kw.viscosity = classmethod(lambda cls, shear_rate, params, **kw: shear_rate)
    with pytest.raises(PluginError, match=r"no \*\*kwargs"):
        reg.add(Kw)


def test_environment_switches():
    assert autoload_disabled({"SPHKIT_DISABLE_PLUGIN_AUTOLOAD": "1"})
    assert not autoload_disabled({})
    assert blocked_names({"SPHKIT_BLOCK_PLUGINS": "rheology, kernel:wendland_c2"}) == {
        "rheology", "kernel:wendland_c2"}
    eps = [EntryPoint("a", "x", "sphkit"), EntryPoint("b", "y", "sphkit")]
    assert [e.name for e in drop_blocked(eps, {"a"})] == ["b"]


def test_autoload_disabled_then_modules_by_env():
    reg = build_registry({"SPHKIT_DISABLE_PLUGIN_AUTOLOAD": "1"})
    assert reg.names("kernel") == []
    reg = build_registry({"SPHKIT_DISABLE_PLUGIN_AUTOLOAD": "1",
                          "SPHKIT_PLUGINS": "sphkit_plugins.kernels"})
    assert "cubic_spline" in reg.names("kernel") and reg.names("scheme") == []


def test_block_single_plugin_and_whole_entry_point():
    reg = build_registry({"SPHKIT_BLOCK_PLUGINS": "kernel:wendland_c2,schemes"})
    assert "wendland_c2" not in reg.names("kernel") and "cubic_spline" in reg.names("kernel")
    assert reg.names("scheme") == []
    with pytest.raises(PluginError, match="blocked by SPHKIT_BLOCK_PLUGINS"):
        reg.get("kernel", "wendland_c2")
