"""Plugin discovery, registration checks and lookup errors."""

import sys
import types
from importlib.metadata import EntryPoint

import pytest

from sphkit import hookimpl
from sphkit.api.errors import PluginError
from sphkit.api.plugins import Options, Rheology, Scheme
from sphkit.engine import registry as registry_module
from sphkit.engine.registry import (
    Registry,
    Source,
    autoload_disabled,
    blocked_names,
    build_registry,
    distribution_registry,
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


def test_duplicate_is_settled_by_blocking_only_the_offender():
    """The message's suggested SPHKIT_BLOCK_PLUGINS item blocks the second plugin and keeps
    the first (a plain kind:name would block both)."""
    first, second = make_rheology("twin"), make_rheology("twin")
    src_a = Source("models_a", "dist-a", "1.0")
    src_b = Source("models_b", "dist-b", "2.0")
    reg = Registry()
    reg.load_module(plugin_module(first), src_a)
    with pytest.raises(PluginError) as info:
        reg.load_module(plugin_module(second), src_b)
    msg = str(info.value)
    assert "SPHKIT_BLOCK_PLUGINS=dist-b:rheology:twin blocks the second" in msg
    assert "dist-a:rheology:twin the first" in msg
    spec = msg.split("SPHKIT_BLOCK_PLUGINS=")[1].split()[0]
    reg = build_registry({"SPHKIT_DISABLE_PLUGIN_AUTOLOAD": "1", "SPHKIT_BLOCK_PLUGINS": spec})
    reg.load_module(plugin_module(first), src_a)
    reg.load_module(plugin_module(second), src_b)  # blocked: no error
    assert reg.get("rheology", "twin") is first
    # the same distribution, two entry points: blocked by entry-point name
    reg = Registry(blocked={"models_b:rheology:twin"})
    reg.load_module(plugin_module(first), Source("models_a", "dist", "1"))
    reg.load_module(plugin_module(second), Source("models_b", "dist", "1"))
    assert reg.get("rheology", "twin") is first
    # blocked everywhere: the lookup says by which item
    reg = Registry(blocked={"dist-a:rheology:twin"})
    reg.load_module(plugin_module(first), src_a)
    with pytest.raises(PluginError, match=r"blocked by SPHKIT_BLOCK_PLUGINS \(dist-a:rheology"):
        reg.get("rheology", "twin")


def test_kernel_functions_must_be_jitted():
    from sphkit.api.plugins import Kernel
    from sphkit_plugins.kernels.cubic_spline import CubicSpline

    class PlainPython(Kernel):
        name = "plain_python"
        description = "kernel with plain Python functions"
        support = 2.0
        sigma2d = CubicSpline.sigma2d

        @staticmethod
        def f(q):
            return max(2.0 - q, 0.0) ** 3

        df = CubicSpline.df

    with pytest.raises(PluginError, match="f = .* must be a numba-jitted scalar function"):
        Registry().add(PlainPython)
    PlainPython.f = CubicSpline.f
    Registry().add(PlainPython)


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


def _from_sphkit(reg, kind):
    return [e.name for e in reg.entries() if e.kind == kind and e.source.distribution == "sphkit"]


def test_block_single_plugin_and_whole_entry_point():
    reg = build_registry({"SPHKIT_BLOCK_PLUGINS": "kernel:wendland_c2,schemes"})
    assert "wendland_c2" not in reg.names("kernel") and "cubic_spline" in reg.names("kernel")
    assert _from_sphkit(reg, "scheme") == []  # other distributions may add schemes
    with pytest.raises(PluginError, match="blocked by SPHKIT_BLOCK_PLUGINS"):
        reg.get("kernel", "wendland_c2")


# a third-party plugin package, as an installed entry point would bring it
class ThirdPartyScheme(Scheme):
    name = "third_party_scheme"
    description = "a scheme from another distribution"


def _third_party_module():
    mod = types.ModuleType("sphkit_test_third_party")

    @hookimpl
    def sphkit_register(registry):
        registry.add(ThirdPartyScheme)
        registry.add(make_rheology("third_party_model"))

    mod.sphkit_register = sphkit_register
    return mod


@pytest.fixture
def third_party_installed(monkeypatch):
    """sphkit's entry points plus one of another distribution."""
    monkeypatch.setitem(sys.modules, "sphkit_test_third_party", _third_party_module())
    real = registry_module.find_entry_points
    extra = EntryPoint(name="third_party", value="sphkit_test_third_party", group="sphkit")
    monkeypatch.setattr(registry_module, "find_entry_points", lambda group="sphkit": [
        *real(group), extra])


def test_own_tests_hold_with_third_party_plugins(third_party_installed):
    reg = build_registry({})
    assert "third_party_scheme" in reg.names("scheme")
    blocked = build_registry({"SPHKIT_BLOCK_PLUGINS": "schemes"})
    # blocking sphkit's 'schemes' entry point leaves every other distribution's schemes
    assert _from_sphkit(blocked, "scheme") == [] and "third_party_scheme" in blocked.names(
        "scheme")
    own = distribution_registry("sphkit")
    assert "third_party_scheme" not in own.names("scheme")
    assert "third_party_model" not in own.names("rheology")
    assert {"wcsph", "isph_three_step"} <= set(own.names("scheme"))
    # the generated config reference lists sphkit's own plugins only
    import runpy
    from pathlib import Path

    docs = Path(__file__).resolve().parents[1] / "docs"
    mod = runpy.run_path(str(docs / "scripts" / "config_reference.py"), run_name="check")
    text = mod["render"]()
    assert "third_party" not in text
    assert text == (docs / "config.md").read_text()
