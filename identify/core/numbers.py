"""Numbers as fit.json stores them: rounded to significant digits, None where not finite."""

from __future__ import annotations

import math

import numpy as np


def rounded(x, digits: int = 6):
    """``x`` to ``digits`` significant digits as a float; None for None, NaN or infinity."""
    if x is None:
        return None
    x = float(x)
    return float(f"{x:.{digits}g}") if math.isfinite(x) else None


def rounded_list(values, digits: int = 6) -> list:
    """Values rounded to ``digits`` significant digits, None for non-finite (vectorised, flattened)."""
    a = np.asarray(values, dtype=float).ravel()
    out = a.copy()
    nz = np.isfinite(a) & (a != 0)
    scale = 10.0 ** (digits - 1 - np.floor(np.log10(np.abs(a[nz]))))
    out[nz] = np.round(a[nz] * scale) / scale
    return [float(v) if np.isfinite(v) else None for v in out.tolist()]


def finite_or_none(x):
    """A float for a finite number, None otherwise (JSON has no NaN)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None
