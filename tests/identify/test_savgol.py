"""The numpy Savitzky-Golay filter against scipy.signal's, smoothing and differentiating."""

import numpy as np
import pytest
from scipy import signal

from isu_bench.identify.io.savgol import savgol_coeffs, savgol_filter


@pytest.mark.parametrize("window, deriv, delta", [(5, 0, 1.0), (21, 0, 1.0), (21, 1, 1e-3), (51, 1, 3.3e-3), (7, 2, 0.5)])
def test_the_filter_and_its_weights_are_scipys(window, deriv, delta):
    rng = np.random.default_rng(window)
    t = np.arange(600) * delta
    x = np.sin(2 * np.pi * 0.9 * t / (600 * delta) * 5) + 0.05 * rng.normal(size=t.size)
    expected = signal.savgol_filter(x, window, 3, deriv=deriv, delta=delta)
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(savgol_filter(x, window, 3, deriv=deriv, delta=delta), expected, rtol=0, atol=1e-11 * scale)
    np.testing.assert_allclose(savgol_coeffs(window, 3, deriv=deriv, delta=delta),
                               signal.savgol_coeffs(window, 3, deriv=deriv, delta=delta), rtol=1e-10, atol=1e-12)


def test_a_window_longer_than_the_signal_is_refused():
    with pytest.raises(ValueError, match="11"):
        savgol_filter(np.zeros(10), 11, 3)
