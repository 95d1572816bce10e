"""Statistics of eqs. 53-58 on series whose values follow by hand."""

import numpy as np
import pytest

from sphkit.api.errors import SphkitError
from sphkit.reference import metrics

M = np.array([1.0, 2.0, 3.0, 4.0])


def test_perfect_agreement():
    s = metrics.all_metrics(M, M)
    assert s["r"] == pytest.approx(1.0) and s["NSE"] == pytest.approx(1.0)
    assert s["MAE"] == s["RMSE"] == s["NRMSE"] == s["eL2"] == 0.0


def test_constant_offset():
    """p = m + 0.5: r = 1, MAE = RMSE = 0.5, NRMSE = 0.5/2.5, NSE = 1 - 4*0.25/5,
    eL2 = sqrt(4*0.25/30)."""
    s = metrics.all_metrics(M, M + 0.5)
    assert s["r"] == pytest.approx(1.0)
    assert s["MAE"] == pytest.approx(0.5) and s["RMSE"] == pytest.approx(0.5)
    assert s["NRMSE"] == pytest.approx(0.2)
    assert s["NSE"] == pytest.approx(0.8)
    assert s["eL2"] == pytest.approx(np.sqrt(1.0 / 30.0))


def test_mean_prediction_has_zero_nse_and_anticorrelation():
    assert metrics.nse(M, np.full(4, M.mean())) == pytest.approx(0.0)
    assert metrics.pearson_r(M, -M) == pytest.approx(-1.0)


def test_bad_input_is_an_error():
    with pytest.raises(SphkitError, match="equal length"):
        metrics.rmse(M, M[:3])
    with pytest.raises(SphkitError, match="NaN"):
        metrics.mae(M, np.array([1.0, np.nan, 3.0, 4.0]))


def test_table_lists_every_case():
    rows = {"a": metrics.all_metrics(M, M), "b": metrics.all_metrics(M, M + 1)}
    text = metrics.format_table(rows)
    assert text.splitlines()[0].split()[:3] == ["case", "r", "MAE"]
    assert len(text.splitlines()) == 3


def test_shipped_reference_data_load_with_their_header_names():
    from sphkit.reference import data

    ko = data.load("dambreak_front_KO1996_experiment_pysph")
    assert ko.dtype.names == ("T_t_sqrt_2g_over_L", "Z_z_over_L")
    assert len(ko) == 9 and ko[0][0] == 0.0 and ko[-1][1] == 3.624
    for name in data.available():
        arr = data.load(name)
        assert np.all(np.isfinite(arr[arr.dtype.names[0]])), name
