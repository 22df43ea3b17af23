"""Savitzky-Golay smoothing and differentiation in numpy, as ``scipy.signal.savgol_filter`` does them (``mode="interp"``).

Written out here because importing ``scipy.signal`` for these two functions (it brings
``scipy.stats`` and ``scipy.ndimage`` with it) took longer than reading a campaign's CSV files:
a fit is a new process each time. The filter is the least-squares polynomial of ``order`` over
a centred window of ``window`` samples (Savitzky and Golay, 1964), applied as a convolution in
the interior; the first and last ``window // 2`` samples take the polynomial fitted to the first
or last ``window`` samples, as scipy's ``interp`` mode does. tests/identify/test_savgol.py
checks both against scipy.
"""

from __future__ import annotations

from math import factorial

import numpy as np


def savgol_coeffs(window: int, order: int, deriv: int = 0, delta: float = 1.0) -> np.ndarray:
    """The convolution weights of the ``deriv``-th derivative of the window's fitted polynomial at its centre.

    Parameters
    ----------
    window : int
        Odd number of samples, greater than ``order``.
    order : int
        Degree of the polynomial.
    deriv : int
        Order of the derivative (0: the smoothed value).
    delta : float
        Sample spacing, in the unit the derivative is per.
    """
    if window % 2 != 1 or order >= window:
        raise ValueError(f"window must be odd and greater than order; got window {window}, order {order}")
    half = window // 2
    if deriv > order:
        return np.zeros(window)
    x = np.arange(half, -half - 1, -1, dtype=float)  # reversed: weights for a convolution
    A = x ** np.arange(order + 1, dtype=float)[:, None]
    y = np.zeros(order + 1)
    y[deriv] = factorial(deriv) / delta**deriv
    return np.linalg.lstsq(A, y, rcond=None)[0]


def savgol_filter(x, window: int, order: int, deriv: int = 0, delta: float = 1.0) -> np.ndarray:
    """``x`` smoothed (or differentiated) by the Savitzky-Golay filter; the ends from the polynomial of the end window."""
    x = np.asarray(x, dtype=float)
    if window > x.size:
        raise ValueError(f"window ({window}) must not be longer than the signal ({x.size} samples)")
    y = np.convolve(x, savgol_coeffs(window, order, deriv, delta), mode="same")
    half = window // 2
    positions = np.arange(window, dtype=float)
    for start, target in ((0, slice(0, half)), (x.size - window, slice(x.size - half, x.size))):
        poly = np.polyfit(positions, x[start : start + window], order)
        if deriv:
            poly = np.polyder(poly, deriv)
        at = np.arange(target.start - start, target.stop - start, dtype=float)
        y[target] = np.polyval(poly, at) / delta**deriv
    return y
