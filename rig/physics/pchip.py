"""Monotone piecewise-cubic (PCHIP) interpolation of a table, in numpy.

The interpolant of Fritsch and Carlson (1980) with the slopes of Fritsch and Butland (1984),
as ``scipy.interpolate.PchipInterpolator`` builds it (weighted harmonic means of the secants
inside, a shape-preserving three-point formula at the ends), evaluated as its cubic Hermite
pieces; NaN outside the table (``extrapolate=False``). Written out because importing
``scipy.interpolate`` for this one table took a second of every fit's start on a 2-core machine;
tests/rig/test_pchip.py checks it against scipy.
"""

from __future__ import annotations

import numpy as np


class Pchip:
    """The PCHIP interpolant of ``y`` over increasing ``x``; call it on values to interpolate."""

    def __init__(self, x, y):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.ndim != 1 or x.shape != y.shape or x.size < 2 or np.any(np.diff(x) <= 0):
            raise ValueError("Pchip needs increasing x and y of one length, at least 2 points")
        h = np.diff(x)
        m = np.diff(y) / h
        self.x, self.y, self.h, self.m = x, y, h, m
        self.d = _slopes(h, m)

    def __call__(self, at) -> np.ndarray:
        at = np.asarray(at, dtype=float)
        i = np.clip(np.searchsorted(self.x, at, side="right") - 1, 0, self.h.size - 1)
        h, m, d0, d1 = self.h[i], self.m[i], self.d[i], self.d[i + 1]
        t = at - self.x[i]
        c2 = (3 * m - 2 * d0 - d1) / h
        c3 = (d0 + d1 - 2 * m) / (h * h)
        value = ((c3 * t + c2) * t + d0) * t + self.y[i]
        return np.where((at >= self.x[0]) & (at <= self.x[-1]), value, np.nan)


def _slopes(h, m):
    if m.size == 1:
        return np.array([m[0], m[0]])
    d = np.zeros(m.size + 1)
    flat = (np.sign(m[1:]) != np.sign(m[:-1])) | (m[1:] == 0) | (m[:-1] == 0)
    w1 = 2 * h[1:] + h[:-1]
    w2 = h[1:] + 2 * h[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        harmonic = (w1 / m[:-1] + w2 / m[1:]) / (w1 + w2)
    d[1:-1] = np.where(flat, 0.0, 1.0 / np.where(flat, 1.0, harmonic))
    d[0] = _end_slope(h[0], h[1], m[0], m[1])
    d[-1] = _end_slope(h[-1], h[-2], m[-1], m[-2])
    return d


def _end_slope(h0, h1, m0, m1) -> float:
    d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    if np.sign(d) != np.sign(m0):
        return 0.0
    if np.sign(m0) != np.sign(m1) and abs(d) > 3 * abs(m0):
        return 3 * m0
    return float(d)
