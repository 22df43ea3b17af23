"""Electro-hydraulic proportional valve of the vane damper, Eq. (36)-(38) and Table 3 of [1].

Eq. (38) gives the valve's flow as ``Q_v = c_v sqrt(dp)`` with a coefficient c_v that depends
on the valve opening only ("no temperature derating", Section 2.2). Table 3 lists, at
dp = 7 MPa, c_v and the flow against the opening.

Departure from the paper
------------------------
Table 3's printed c_v column is the flow divided by dp (a linear law: 0.12e-9 m^3/(s Pa) x
7e6 Pa = 50.4 l/min), not the coefficient of Eq. (38). We keep Eq. (38) and derive its
coefficient from the printed flows, ``c_v = Q / sqrt(7 MPa)``; :func:`printed_coefficient`
gives the printed column's meaning (Q/dp) for comparison (docs/paper-notes.md).

The opening is set by the control current; current closes the valve (Table 9's damping
force rises with current). :func:`opening_from_current` is a monotone map from a table
(the valve's datasheet curve, calibrated to Table 9 for the default unit).

Reference: see :mod:`isu_bench.rig.physics`.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from isu_bench.rig.physics.pchip import Pchip


def valve_flow(dp, *, c_v):
    """Flow through the valve, Q_v = c_v sgn(dp) sqrt(|dp|), Eq. (38) [m^3/s].

    Parameters
    ----------
    dp : array_like
        Pressure difference across the valve [Pa].
    c_v : float or array_like
        Flow coefficient [m^3/(s Pa^0.5)].
    """
    return c_v * np.sign(dp) * np.sqrt(np.abs(dp))


def coefficient_from_flow(flow, dp):
    """Eq. (38) solved for its coefficient, c_v = Q / sqrt(dp) [m^3/(s Pa^0.5)].

    Parameters
    ----------
    flow : array_like
        Flow [m^3/s].
    dp : array_like
        Pressure difference, positive [Pa].
    """
    return np.asarray(flow, dtype=float) / np.sqrt(np.asarray(dp, dtype=float))


def printed_coefficient(flow, dp):
    """What Table 3's printed c_v column holds: Q / dp [m^3/(s Pa)] (see the module notes)."""
    return np.asarray(flow, dtype=float) / np.asarray(dp, dtype=float)


@lru_cache(maxsize=64)
def _pchip(x: tuple, y: tuple) -> Pchip:
    return Pchip(x, y)  # NaN outside the table


def _monotone_table(x, y, name):
    x = tuple(np.asarray(x, dtype=float).ravel().tolist())
    y = tuple(np.asarray(y, dtype=float).ravel().tolist())
    if len(x) != len(y) or len(x) < 2:
        raise ValueError(f"{name}: need two tables of the same length (at least 2 points)")
    if np.any(np.diff(x) <= 0):
        raise ValueError(f"{name}: the abscissae must increase strictly")
    return _pchip(x, y)


def flow_coefficient(opening, *, openings, coefficients):
    """Valve coefficient c_v of Eq. (38) at any opening, from a table [m^3/(s Pa^0.5)].

    Monotone piecewise-cubic (PCHIP) interpolation between the table's points, so a
    monotone table gives a monotone, smooth characteristic without overshoot.

    Parameters
    ----------
    opening : array_like
        Valve opening [m], inside the table's range.
    openings : array_like
        Table openings, strictly increasing [m].
    coefficients : array_like
        c_v at the table openings [m^3/(s Pa^0.5)].
    """
    value = _monotone_table(openings, coefficients, "valve table")(np.asarray(opening, dtype=float))
    if np.any(np.isnan(value)):
        raise ValueError(f"valve opening outside the table's range [{openings[0]}, {openings[-1]}] m")
    return value


def opening_from_current(current, *, currents, openings):
    """Valve opening against control current, monotone (PCHIP) through a table [m].

    Parameters
    ----------
    current : array_like
        Control current, inside the table's range [A].
    currents : array_like
        Table currents, strictly increasing [A].
    openings : array_like
        Openings at the table currents, decreasing (current closes the valve) [m].
    """
    value = _monotone_table(currents, openings, "current-to-opening map")(np.asarray(current, dtype=float))
    if np.any(np.isnan(value)):
        raise ValueError(f"control current outside the map's range [{currents[0]}, {currents[-1]}] A")
    return value
