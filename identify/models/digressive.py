"""``digressive``: per direction a linear term plus a power law in speed below 1.

A damper whose force rises ever more slowly with speed (blow-off valves opening) is described
by the power law ``F = c v^n`` with n < 1, the "digressive" characteristic (see e.g. J. C.
Dixon, *The Shock Absorber Handbook*, 2nd ed., Wiley, 2007); a linear term takes the high-speed
slope::

    f(u) = c1 u + c2 ((u + e)^n - e^n),   e = 1e-4 m/s

per direction, for ``u = |v|``. The offset ``e`` (a tenth of a millimetre per second) keeps the
law's derivative in n finite at rest (``u^n ln u`` has none at u = 0) and f(0) = 0 exactly;
above a few mm/s it changes nothing measurable. Around the law, what every generic model adds
(:mod:`isu_bench.identify.models.generic`): F_0, k x and the Coulomb friction.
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

OFFSET = 1e-4  # m/s


def force(u, p):
    """The law's force [N] at speed ``u >= 0`` [m/s] (numpy or casadi)."""
    return p["c1"] * u + p["c2"] * ((u + OFFSET) ** p["n"] - OFFSET ** p["n"])


def candidates(u_max: float) -> list[dict]:
    """Exponents to start from, 0.15 to 1."""
    return [{"n": float(n)} for n in np.linspace(0.15, 1.0, 12)]


def basis(u, nonlinear):
    n = nonlinear["n"]
    return np.column_stack([u, (u + OFFSET) ** n - OFFSET ** n]), ("c1", "c2")


LAW = DamperLaw(
    parameters=(
        ParameterInfo("c1", "N s/m", "linear damping coefficient", 0.0, 1e7),
        ParameterInfo("c2", "N (s/m)^n", "coefficient of the power law", 0.0, 1e8),
        ParameterInfo("n", "1", "exponent of the power law (below 1: digressive)", 0.02, 1.5),
    ),
    force=force, candidates=candidates, basis=basis,
)
RESIDUAL = residual_for(LAW)


class DigressiveEstimator(GenericDamperEstimator):
    """:class:`~isu_bench.identify.models.generic.GenericDamperEstimator` of the digressive law."""

    def __init__(self, **settings):
        super().__init__("digressive", LAW, RESIDUAL, **settings)


MODEL = Model(
    name="digressive",
    kind="damper",
    title="linear plus power law per direction (digressive for n < 1)",
    description=(
        "A damper whose force rises ever more slowly with stroke velocity, as blow-off valves open: per direction a "
        "linear term (the high-speed slope) plus a power of the velocity with an exponent below 1 (digressive; above 1 "
        "progressive). Compression and rebound each have their own three numbers. Around the curve, per test setting "
        "and oil temperature: a constant force (a mono-tube's gas force and the load cell's zero), a linear stiffness "
        "in parallel (kept only where the data show one) and a Coulomb friction smoothed over a few millimetres per "
        "second."
    ),
    equation="f(|v|) = c1 |v| + c2 ((|v| + e)^n - e^n), e = 1e-4 m/s, per direction; + F_0 + k x + F_c tanh(v/v_s)",
    parameters=all_parameters(LAW),
    estimator=DigressiveEstimator,
    summary=generic_section,
)
