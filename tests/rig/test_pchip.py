"""The numpy PCHIP interpolant against scipy's PchipInterpolator (extrapolate=False)."""

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from isu_bench.rig.physics.pchip import Pchip

TABLES = [
    ([0.0, 1.0], [2.0, 5.0]),
    ([0.0, 0.5, 1.7, 2.0, 4.0], [0.0, 0.2, 0.9, 1.0, 1.1]),  # increasing
    ([0.0, 0.3, 0.6, 1.0, 1.5, 2.5], [3.0, 2.0, 2.0, 0.5, 0.4, -1.0]),  # flat part, decreasing
    ([0.0, 1.0, 2.0, 3.0, 4.0], [0.0, 3.0, 1.0, 4.0, 0.0]),  # extrema: zero slopes there
    ([0.0, 0.1, 3.0], [0.0, 1.0, 1.05]),  # an end slope clipped to three secants
]


@pytest.mark.parametrize("x, y", TABLES)
def test_values_inside_at_the_knots_and_nan_outside_are_scipys(x, y):
    at = np.concatenate([np.linspace(x[0] - 0.5, x[-1] + 0.5, 401), x])
    expected = PchipInterpolator(np.array(x), np.array(y), extrapolate=False)(at)
    got = Pchip(x, y)(at)
    assert np.array_equal(np.isnan(got), np.isnan(expected))
    np.testing.assert_allclose(got[~np.isnan(got)], expected[~np.isnan(expected)], rtol=1e-13, atol=1e-14)


def test_a_table_that_does_not_increase_is_refused():
    with pytest.raises(ValueError, match="increasing"):
        Pchip([0.0, 0.0, 1.0], [1.0, 2.0, 3.0])
