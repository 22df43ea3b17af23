"""Parameters as full records (lmfit-style): value, bounds, vary, unit, start, standard error.

A :class:`ParameterSpec` is what an estimator sets up; an :class:`Estimate` is what the fit
returns, frozen, with :meth:`Estimate.to_dict` giving fit.json's record
``{value, stderr, relative_stderr, ci95, unit, at_bound, ...}``. Where a standard error is missing the record
says why (fixed, at a bound, not identifiable).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from isu_bench.identify.core.numbers import finite_or_none
from isu_bench.identify.core.stats import Uncertainty

AT_BOUND = 1e-9  # a parameter this close to a bound, relative to its scale, sits on it (no standard error)


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter of an estimator, before the fit.

    Attributes
    ----------
    name : str
        Unique id, e.g. ``c_w[30C]``.
    symbol : str
        The paper's symbol, e.g. ``c_w``.
    unit : str
        SI unit spelled out.
    initial : float
        Start value (SI).
    lower, upper : float
        Bounds.
    vary : bool
        False holds it at ``initial``.
    scale : float
        Typical magnitude (convergence test).
    labels : tuple of (str, value)
        Condition the parameter belongs to, e.g. ``(("temperature_C", 30.0),)``.
    source : str
        Where a fixed value comes from (``"valve runs"``), or ``"fit"``.
    """

    name: str
    symbol: str
    unit: str
    initial: float
    lower: float = -math.inf
    upper: float = math.inf
    vary: bool = True
    scale: float = 1.0
    labels: tuple = field(default=())
    source: str = "fit"


@dataclass(frozen=True)
class Estimate:
    """A fitted (or fixed) parameter: fit.json's record."""

    name: str
    symbol: str
    unit: str
    value: float
    stderr: float | None
    ci95: tuple | None
    at_bound: bool
    initial: float
    vary: bool
    labels: tuple
    source: str
    note: str = ""

    @property
    def relative_stderr(self) -> float | None:
        """|stderr / value|, or None without a standard error or at 0 (what the report's % column shows).

        A value below 1e-12 of its standard error is 0 at the estimate's precision (a coefficient
        at its bound of 0, left there by a rounding step): None, not a ratio of 1e16.
        """
        if self.stderr is None or abs(self.value) <= 1e-12 * abs(self.stderr):
            return None
        return abs(self.stderr / self.value)

    def to_dict(self) -> dict:
        return {
            "symbol": self.symbol,
            "value": finite_or_none(self.value),
            "stderr": finite_or_none(self.stderr),
            "relative_stderr": finite_or_none(self.relative_stderr),
            "ci95": None if self.ci95 is None else [finite_or_none(self.ci95[0]), finite_or_none(self.ci95[1])],
            "unit": self.unit,
            "at_bound": bool(self.at_bound),
            "initial": finite_or_none(self.initial),
            "vary": bool(self.vary),
            "labels": dict(self.labels),
            "source": self.source,
            "note": self.note,
        }

    @classmethod
    def from_dict(cls, name: str, d: dict) -> "Estimate":
        ci = d.get("ci95")
        return cls(
            name=name, symbol=d["symbol"], unit=d["unit"], value=float(d["value"]),
            stderr=None if d.get("stderr") is None else float(d["stderr"]),
            ci95=None if ci is None else (float(ci[0]), float(ci[1])), at_bound=bool(d["at_bound"]),
            initial=float(d["initial"]) if d.get("initial") is not None else float("nan"), vary=bool(d["vary"]),
            labels=tuple(d.get("labels", {}).items()), source=d.get("source", "fit"), note=d.get("note", ""),
        )


def at_bounds(specs, x) -> np.ndarray:
    """Which parameters sit on a bound (within :data:`AT_BOUND` = 1e-9 of their scale)."""
    out = np.zeros(len(specs), dtype=bool)
    for i, s in enumerate(specs):
        tol = AT_BOUND * s.scale
        out[i] = s.vary and (x[i] <= s.lower + tol or x[i] >= s.upper - tol)
    return out


def estimates(specs, x, unc: Uncertainty, bound_mask) -> list[Estimate]:
    """Estimate records from the solution and its uncertainty."""
    out = []
    stderr = unc.stderr
    weak = set(unc.unidentifiable)
    for i, s in enumerate(specs):
        se = float(stderr[i]) if np.isfinite(stderr[i]) else None
        note = ""
        if i in weak:
            se, note = None, "not identifiable from these data (rank-deficient Jacobian): no standard error"
        elif bound_mask[i]:
            bound = s.lower if x[i] <= s.lower + AT_BOUND * s.scale else s.upper
            se, note = None, f"at its bound ({bound:.6g} {s.unit}): no standard error"
        elif not s.vary:
            note = f"fixed: {s.source}" + ("" if se is not None else " (taken as exact: no uncertainty given)")
        ci = None if se is None else (float(x[i] - unc.t95 * se), float(x[i] + unc.t95 * se))
        out.append(Estimate(
            name=s.name, symbol=s.symbol, unit=s.unit, value=float(x[i]), stderr=se, ci95=ci,
            at_bound=bool(bound_mask[i]), initial=float(s.initial), vary=s.vary, labels=s.labels, source=s.source,
            note=note,
        ))
    return out
