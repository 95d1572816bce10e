"""Every registered rheology runs the conformance kit (a new plugin is tested the moment it
registers), and the kit itself catches broken rheologies."""

from typing import Any, ClassVar

import numpy as np
import pytest
from pydantic import ConfigDict, Field

from sphkit.api.plugins import Options, Rheology
from sphkit.engine.registry import get_registry
from sphkit.testing import Limit, rheology_checks

_reg = get_registry()
RHEOLOGIES = [_reg.get("rheology", n) for n in _reg.names("rheology")]


@pytest.mark.parametrize("check", [c for cls in RHEOLOGIES for c in rheology_checks(cls)])
def test_registered_rheology(check):
    check()


def test_builtins_are_registered():
    assert {"newtonian", "carreau_yasuda", "cross", "bingham", "herschel_bulkley",
            "power_law"} <= {cls.name for cls in RHEOLOGIES}


# -- the kit catches broken plugins --------------------------------------------------------------
class NaiveParams(Options):
    K: float = Field(gt=0.0, allow_inf_nan=False, description="consistency, Pa s^n")
    n: float = Field(gt=0.0, allow_inf_nan=False, description="flow index")


class NaivePowerLaw(Rheology):
    """K g^(n-1) without floor or cap: infinite at rest, a divide warning."""

    name = "naive_power_law"
    description = "broken on purpose"
    citation = "test"
    Options = NaiveParams
    monotone: ClassVar[str] = "non_increasing"
    example_params: ClassVar[dict[str, Any]] = {"K": 1.0, "n": 0.5}

    @classmethod
    def viscosity(cls, shear_rate, params):
        return params.K * np.asarray(shear_rate, dtype=float) ** (params.n - 1.0)

    @classmethod
    def max_viscosity(cls, params):
        return 1e3  # wrong: the naive law is unbounded

    @classmethod
    def limits(cls):
        return [Limit("n_one_is_K", {"n": 1.0}, (1.0, 2.0), "K"),
                Limit("wrong_on_purpose", {}, (1.0,), 2.0)]


class NoExample(Rheology):
    name = "no_example"
    description = "missing example_params"
    citation = "test"
    Options = NaiveParams

    @classmethod
    def viscosity(cls, shear_rate, params):
        return np.full(np.shape(shear_rate), params.K)


class LaxParams(Options):
    # sphkit's Options refuse inf and NaN; a plugin can undo that, and the kit notices
    model_config = ConfigDict(allow_inf_nan=True)  # merged with the parent's config
    mu: float = Field(description="viscosity, Pa s")  # no bounds, accepts nan
    c: float = Field(default=1.0, ge=0.0)  # undocumented, bound not enforced below


class Lax(Rheology):
    name = "lax"
    description = "lax options"
    citation = "test"
    Options = LaxParams
    monotone: ClassVar[str] = "non_decreasing"  # wrong: it decreases
    example_params: ClassVar[dict[str, Any]] = {"mu": 1.0}

    @classmethod
    def viscosity(cls, shear_rate, params):
        g = np.asarray(shear_rate, dtype=float)
        return params.mu / (1.0 + g)


def _checks(cls, **kw):
    return {p.id.split("-", 1)[1]: p.values[0] for p in rheology_checks(cls, **kw)}


def _fails(check, match):
    with pytest.raises(AssertionError, match=match):
        check()


def test_kit_catches_a_naive_power_law():
    checks = _checks(NaivePowerLaw)
    _fails(checks["finite_at_zero"], "floating-point warning")
    _fails(checks["finite_over_range"], "floating-point warning")
    _fails(checks["limit_wrong_on_purpose"], "wrong_on_purpose")
    checks["limit_n_one_is_K"]()
    checks["finite_at_large_rate"]()
    checks["options_reject_out_of_range"]()


def test_kit_catches_missing_example_params():
    checks = _checks(NoExample)
    _fails(checks["example_params"], "needs example_params")
    assert "finite_at_zero" not in checks
    _checks(NoExample, example={"K": 1.0, "n": 1.0})["finite_at_zero"]()


def test_kit_catches_lax_options_and_wrong_monotonicity():
    checks = _checks(Lax)
    _fails(checks["options_documented"], "missing for c")
    _fails(checks["options_reject_nan"], "allow_inf_nan")
    _fails(checks["monotone"], "declared non_decreasing")
    checks["options_reject_out_of_range"]()  # c's declared bound is enforced by pydantic
    checks["options_forbid_unknown_keys"]()


def test_ids_name_the_plugin_and_the_check():
    ids = [p.id for p in rheology_checks(RHEOLOGIES[0])]
    assert all(i.startswith(RHEOLOGIES[0].name + "-") for i in ids)
    assert len(ids) == len(set(ids))
    assert "carreau_yasuda-finite_at_zero" in [
        p.id for p in rheology_checks(_reg.get("rheology", "carreau_yasuda"))]
