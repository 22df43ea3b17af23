"""``piecewise``: per direction a low-speed slope, a high-speed slope and a knee between them.

The bleed (low-speed) and blow-off (high-speed) regimes of a passive damper, each a straight
line, the bilinear characteristic damper dyno sheets are read as (see e.g. J. C. Dixon, *The
Shock Absorber Handbook*, 2nd ed., Wiley, 2007, on valve characteristics)::

    f(u) = C_LS u - (C_LS - C_HS) * d * (softplus((u - v_k) / d) - softplus(-v_k / d)),  d = v_k / 10

for speed ``u = |v| >= 0`` per direction: slope C_LS below the knee velocity v_k, C_HS above it,
the corner rounded over a fifth of a knee velocity so that the residual is differentiable in
v_k (a sharp max would not be): sharp enough for a shim stack's knee (a wider rounding biased the
force near the knee by several percent on a production damper's table). f(0) = 0 exactly; for u >> v_k, f = C_HS u + (C_LS - C_HS) v_k.
Around the law, what every generic model adds (:mod:`isu_bench.identify.models.generic`): F_0, k x and the
Coulomb friction.
"""

from __future__ import annotations

import numpy as np

from isu_bench.identify.models.generic import (
    DamperLaw,
    GenericDamperEstimator,
    all_parameters,
    residual_for,
)
from isu_bench.identify.models.generic_summary import generic_section
from isu_bench.identify.models.registry import Model, ParameterInfo

ROUNDING = 0.1  # of the knee velocity: the width over which the corner is rounded


def _softplus(z):
    return np.fmax(z, 0.0) + np.log1p(np.exp(-np.fabs(z)))


def force(u, p):
    """The law's force [N] at speed ``u >= 0`` [m/s] (numpy or casadi)."""
    d = ROUNDING * p["v_knee"]
    bend = d * (_softplus((u - p["v_knee"]) / d) - _softplus(-p["v_knee"] / d))
    return p["C_LS"] * u - (p["C_LS"] - p["C_HS"]) * bend


def candidates(u_max: float) -> list[dict]:
    """Knee velocities to start from: 12 values from 3 % to 80 % of the largest speed."""
    return [{"v_knee": float(v)} for v in np.geomspace(0.03 * u_max, 0.8 * u_max, 12)]


def basis(u, nonlinear):
    """With the knee fixed the force is C_LS (u - s(u)) + C_HS s(u)."""
    vk = nonlinear["v_knee"]
    d = ROUNDING * vk
    s = d * (_softplus((u - vk) / d) - _softplus(-vk / d))
    return np.column_stack([u - s, s]), ("C_LS", "C_HS")


LAW = DamperLaw(
    parameters=(
        ParameterInfo("C_LS", "N s/m", "low-speed damping slope", 0.0, 1e7),
        ParameterInfo("C_HS", "N s/m", "high-speed damping slope", 0.0, 1e7),
        ParameterInfo("v_knee", "m/s", "knee velocity between the two slopes", 1e-4, 10.0),
    ),
    force=force, candidates=candidates, basis=basis,
)
RESIDUAL = residual_for(LAW)


class PiecewiseEstimator(GenericDamperEstimator):
    """:class:`~isu_bench.identify.models.generic.GenericDamperEstimator` of the piecewise law."""

    def __init__(self, **settings):
        super().__init__("piecewise", LAW, RESIDUAL, **settings)


MODEL = Model(
    name="piecewise",
    kind="damper",
    title="piecewise linear per direction: low-speed slope, high-speed slope, a rounded knee",
    description=(
        "A passive damper's force against stroke velocity read as two straight lines per direction, as a dyno sheet "
        "is: a low-speed slope (the bleed) and a high-speed slope (the blow-off) that meet at a knee velocity, the "
        "corner rounded over a tenth of the knee velocity so that the fit can move the knee. Compression and rebound "
        "each have their own slopes and knee. Around the curve, per test setting and oil temperature: a constant "
        "force (a mono-tube's gas force and the load cell's zero), a linear stiffness in parallel (kept only where "
        "the data show one) and a Coulomb friction smoothed over a few millimetres per second."
    ),
    equation=f"f(|v|) = C_LS |v| - (C_LS - C_HS) d (softplus((|v| - v_k)/d) - softplus(-v_k/d)), d = {ROUNDING:g} v_k, "
             "per direction; + F_0 + k x + F_c tanh(v/v_s)",
    parameters=all_parameters(LAW),
    estimator=PiecewiseEstimator,
    summary=generic_section,
)
