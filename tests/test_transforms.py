"""Transforms are a plugin kind: registered through entry points, checked at registration,
named by studies, resolved through the registry only."""

from __future__ import annotations

import numpy as np
import pytest

from sphkit.api import CaseInfo, Transform
from sphkit.api.errors import ConfigError, PluginError
from sphkit.engine import registry as registry_mod
from sphkit.engine.registry import Registry, build_registry, distribution_registry
from sphkit.study.spec import load_study, resolve_transform

BASE = """
[run]
end_time = 0.05
output_interval = 0.025
[scene]
name = "dam_break"
column_width = 0.1
column_height = 0.2
tank_length = 0.4
tank_height = 0.3
dx = 0.02
[[materials]]
name = "water"
density = 1000.0
"""


class Doubled(Transform):
    """Doubles the values; the abscissa unchanged (a test transform)."""

    name = "doubled"
    description = "values times two"

    @classmethod
    def apply(cls, x, values, case):
        return np.asarray(x), 2.0 * np.asarray(values)


def test_the_built_in_transform_registers_through_its_entry_point():
    reg = distribution_registry("sphkit")
    assert reg.names("transform") == ["dam_break_front"]
    (entry,) = [e for e in reg.entries() if e.kind == "transform"]
    assert entry.source.entry_point == "transforms" and entry.source.distribution == "sphkit"
    assert entry.cls.__module__.startswith("sphkit_plugins.transforms")


def test_dam_break_front_leaves_a_series_without_finite_samples_unchanged():
    fn = resolve_transform("dam_break_front").apply
    x, z = np.array([0.0, 0.1]), np.array([np.nan, np.nan])
    x2, z2 = fn(x, z, CaseInfo("c", {"gravity": [0.0, -9.81]}))
    assert np.array_equal(x2, x) and np.isnan(z2).all()


def test_dam_break_front_uses_the_case_gravity():
    fn = resolve_transform("dam_break_front").apply
    T, Z = fn(np.array([0.0, 1.0]), np.array([0.5, 1.0]),
              CaseInfo("c", {"gravity": [0.0, -4.0]}))
    assert np.allclose(T, [0.0, 4.0]) and np.allclose(Z, [1.0, 2.0])  # sqrt(2 * 4 / 0.5) = 4


class NoApply(Transform):
    name = "no_apply"


class TwoArgs(Transform):
    name = "two_args"

    @classmethod
    def apply(cls, x, values):
        return x, values


class Kwargs(Transform):
    name = "kwargs"

    @classmethod
    def apply(cls, x, values, case, **kw):
        return x, values


@pytest.mark.parametrize("cls, message", [
    (NoApply, r"transform plugin 'no_apply': define the classmethod apply\(x, values, case\)"),
    (TwoArgs, r"apply must take exactly \(x, values, case\); got \(x, values\)"),
    (Kwargs, r"apply must take exactly \(x, values, case\); got \(x, values, case, \*\*kw\)"),
])
def test_a_malformed_transform_is_refused_at_registration(cls, message):
    with pytest.raises(PluginError, match=message):
        Registry().add(cls)


def test_a_transform_of_another_kind_is_not_a_transform():
    reg = Registry()
    reg.add(Doubled)
    assert reg.get("transform", "doubled") is Doubled
    with pytest.raises(PluginError, match="unknown rheology plugin 'doubled'"):
        reg.get("rheology", "doubled")


def test_a_registered_third_party_transform_is_what_a_study_names(tmp_path, monkeypatch):
    reg = build_registry()
    reg.add(Doubled)
    monkeypatch.setitem(registry_mod._DEFAULT, "default", reg)
    (tmp_path / "base.toml").write_text(BASE)
    study = tmp_path / "study.toml"
    study.write_text('base = "base.toml"\nnames = ["a", "b"]\n'
                     'reference = { case = "b", probe = "front", transform = "doubled" }\n'
                     '[vary]\n"scene.dx" = [0.02, 0.01]\n')
    st = load_study(study)
    fn = st.references[0].transform_fn()
    assert fn is not None
    x, y = fn(np.array([0.0, 1.0]), np.array([1.0, 3.0]), CaseInfo("a", {}))
    assert y.tolist() == [2.0, 6.0]
    monkeypatch.setitem(registry_mod._DEFAULT, "default", build_registry())
    with pytest.raises(ConfigError, match="unknown transform plugin 'doubled'"):
        load_study(study)


def test_a_blocked_transform_says_it_is_blocked(monkeypatch):
    reg = build_registry({"SPHKIT_BLOCK_PLUGINS": "transform:dam_break_front"})
    with pytest.raises(ConfigError, match=r"It is blocked by SPHKIT_BLOCK_PLUGINS "
                                          r"\(transform:dam_break_front\)"):
        resolve_transform("dam_break_front", registry=reg)
