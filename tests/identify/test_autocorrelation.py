"""The pooled residual autocorrelation against numpy's own correlation, segment by segment."""

import numpy as np

from isu_bench.identify.core.stats import autocorrelation


def test_pooled_over_segments_without_crossing_them():
    rng = np.random.default_rng(3)
    segments = [rng.normal(size=n) + 0.3 for n in (400, 7, 1, 0, 250)]
    max_lag = 20
    num = np.zeros(max_lag + 1)
    den = 0.0
    for r in segments:
        if not r.size:
            continue
        c = r - r.mean()
        full = np.correlate(c, c, mode="full")[c.size - 1:]  # lags 0 .. n-1
        k = min(max_lag + 1, full.size)
        num[:k] += full[:k]
        den += float(c @ c)
    got = autocorrelation(segments, max_lag)
    np.testing.assert_allclose(got["acf"], num / den, rtol=1e-12, atol=1e-15)
    assert got["acf"][0] == 1.0
    assert got["band95"] == 1.96 / np.sqrt(658)
