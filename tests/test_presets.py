"""The shipped sand presets are valid rheology tables and behave as their comments say."""

import tomllib
from pathlib import Path

import numpy as np
import pytest

from sphkit.engine.config import resolve_plugin
from sphkit.engine.registry import get_registry

PRESETS = tomllib.loads((Path(__file__).resolve().parents[1] / "examples" / "presets" /
                         "sand.toml").read_text())


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_preset_validates_and_is_shear_thinning(name):
    table = dict(PRESETS[name])
    choice = resolve_plugin(get_registry(), "rheology", table.pop("model"), table, name)
    mu = choice.cls.viscosity(np.array([0.0, 0.1, 1.0, 10.0, 100.0]), choice.options)
    assert np.all(np.isfinite(mu)) and np.all(mu > 0)
    assert np.all(np.diff(mu) <= 0)


def test_cross_preset_is_the_shao_lo_form():
    """mu = (mu_0 + K mu_B g) / (1 + K g) with K = mu_0 / tau_y, tau_y = 250 Pa."""
    t = dict(PRESETS["cross_ataie_shobeyri_2008"])
    choice = resolve_plugin(get_registry(), "rheology", t.pop("model"), t, "cross")
    g = np.array([0.5, 5.0, 50.0])
    mu_0, mu_b, tau_y = 100.0, 0.1, 250.0
    K = mu_0 / tau_y
    np.testing.assert_allclose(choice.cls.viscosity(g, choice.options),
                               (mu_0 + K * mu_b * g) / (1 + K * g), rtol=1e-12)
