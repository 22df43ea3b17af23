"""Two-chamber hydropneumatic spring, Eq. (10)-(19) of [1].

The main piston pushes oil against the gas of the main plenum chamber. The sub plenum
chamber is charged to a higher pressure behind a floating piston that rests on its stop
until the main pressure reaches the sub pressure; from then on (s > 0 in Eq. (10)) both
gas volumes are compressed together.

Coordinates
-----------
The paper's ``s`` (Eq. (10)) is the gas-column displacement in the main plenum chamber
measured from the transition point, where the main pressure has just reached the sub
chamber's. Gas heights ``h`` are volumes divided by the main plenum chamber's area
(Eq. (16) converts the sub chamber's height with (d_qf/d_qz)^2). Pressures in Pa.

Departures from the paper
-------------------------
- Eq. (11) sets the polytropic index m = 1 for s < 0. We use one index m in both regimes:
  with m = 1 (quasi-static) the model is the paper's, and an index rising toward adiabatic
  with excitation frequency (:func:`polytropic_index`) is what stiffens the spring at higher
  frequency, as Fig. 22 shows.
- The paper's spring is elastic. A gas that exchanges heat with its wall is not: over a
  cycle it gives back less work than it took, most at ``2 pi f tau`` near 1. We keep that
  loss (:func:`loss_time`, :func:`loss_pressure`): the pressure is the polytrope's plus
  ``eta dp/dt``, which for a small sinusoidal stroke is exactly the linear response of the
  complex index (:func:`complex_polytropic_index`), its real part the stiffness and its
  imaginary part the loss.
- Eq. (11) takes the state at s = 0 as the reference (p_f0, v_zf0) without saying how it
  follows from the pre-charges. :func:`reference_state` derives it: the gas is isothermal
  (at the wall temperature) at the centre of the excitation and polytropic about it, so the
  loops of different frequencies turn about the static point. With m = 1 this gives the
  isothermal spring of the pre-charges exactly, whatever the centre.

Reference: see :mod:`isu_bench.rig.physics`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def complex_polytropic_index(frequency, *, gamma, thermal_time_constant):
    """Complex polytropic index of a gas exchanging heat with its wall, ``(1 + i x gamma) / (1 + i x)``.

    The gas's energy balance with Newton cooling to a wall at fixed temperature,
    ``m c_v dT/dt = -p dV/dt - m c_v (T - T_w) / tau``, linearised about a mean state and
    driven sinusoidally at ``w = 2 pi f``, gives ``p'/p = -n* V'/V`` with this n*, x = w tau:
    1 (isothermal) when slow, gamma (adiabatic) when fast. The paper states only the two
    limits (Section 2.1 and Fig. 22); the law is ours.

    Parameters
    ----------
    frequency : array_like
        Excitation frequency [Hz].
    gamma : float
        Ratio of specific heats of the gas (1.4 for nitrogen) [-].
    thermal_time_constant : float
        Gas-to-wall heat-transfer time constant tau [s].

    Returns
    -------
    numpy.ndarray
        n* [-], complex: real part from 1 to gamma, imaginary part the loss.
    """
    x = 2.0 * np.pi * np.asarray(frequency, dtype=float) * thermal_time_constant
    return (1.0 + 1j * gamma * x) / (1.0 + 1j * x)


def polytropic_index(frequency, *, gamma, thermal_time_constant):
    """Storage part of the complex polytropic index, Re n* = (1 + gamma x^2) / (1 + x^2), x = 2 pi f tau.

    The index of the elastic polytrope (Eq. (12)/(17)) at an excitation frequency: what
    sets the spring's stiffness. The loss part, Im n*, enters through :func:`loss_time`.

    Parameters
    ----------
    frequency : array_like
        Excitation frequency [Hz].
    gamma : float
        Ratio of specific heats [-].
    thermal_time_constant : float
        Gas-to-wall heat-transfer time constant tau [s].

    Returns
    -------
    numpy.ndarray
        Polytropic index m [-], from 1 (quasi-static) to gamma.
    """
    x = 2.0 * np.pi * np.asarray(frequency, dtype=float) * thermal_time_constant
    return (1.0 + gamma * x**2) / (1.0 + x**2)


def loss_time(frequency, *, gamma, thermal_time_constant):
    """Loss time eta = Im n* / (w Re n*) = (gamma - 1) tau / (1 + gamma x^2), x = 2 pi f tau [s].

    The loss part of the complex index as a time: the gas pressure lags the elastic
    polytrope by ``p = p_e + eta dp_e/dt`` (:func:`loss_pressure`), whose loss tangent
    ``w eta`` is ``Im n* / Re n*`` (about 0.16 at x = 0.63). eta is finite at f = 0,
    where ``(gamma - 1) tau`` times a vanishing rate of pressure change leaves no loss.

    Parameters
    ----------
    frequency : array_like
        Excitation frequency [Hz].
    gamma : float
        Ratio of specific heats [-].
    thermal_time_constant : float
        Gas-to-wall heat-transfer time constant tau [s].

    Returns
    -------
    numpy.ndarray
        eta [s].
    """
    x = 2.0 * np.pi * np.asarray(frequency, dtype=float) * thermal_time_constant
    return (gamma - 1.0) * thermal_time_constant / (1.0 + gamma * x**2)


def loss_pressure(s, s_rate, *, p_f0, h_zf0, h_zf, m, loss_time):
    """Pressure the gas's heat exchange adds to the elastic polytrope, eta dp_e/ds ds/dt [Pa].

    For ``s = S sin(w t)`` small, the elastic pressure (:func:`gas_pressure` at m = Re n*)
    plus this term is ``p_f0 S / h Im(n* e^{i w t})``: the linear response of the complex
    index (:func:`complex_polytropic_index`). It is odd in ds/dt, so it opens the spring's
    loop and dissipates ``pi Im(n*) p_f0 S^2 / h`` per cycle and unit area; for larger
    strokes it follows the polytrope's local stiffness.

    Parameters
    ----------
    s : array_like
        Gas-column displacement from the transition point [m].
    s_rate : array_like
        Its rate ds/dt [m/s].
    p_f0, h_zf0, h_zf, m : float
        As for :func:`gas_pressure`.
    loss_time : float
        eta of :func:`loss_time` at the excitation frequency [s].

    Returns
    -------
    numpy.ndarray
        Loss pressure [Pa], with the sign of ds/dt.
    """
    return loss_time * gas_stiffness(s, p_f0=p_f0, h_zf0=h_zf0, h_zf=h_zf, m=m) * s_rate


def _as_array(s):
    """Lists and numbers as float arrays; arrays and casadi symbols as they are."""
    return np.asarray(s, dtype=float) if isinstance(s, (list, tuple, int, float)) else s


def gas_pressure(s, *, p_f0, h_zf0, h_zf, m):
    """Gas pressure of the two-chamber spring, Eq. (12) for s < 0 and Eq. (17) for s >= 0.

    Parameters
    ----------
    s : array_like
        Gas-column displacement from the transition point, compression positive [m].
    p_f0 : float
        Pressure at the transition point s = 0 [Pa].
    h_zf0 : float
        Main chamber gas height at s = 0, Eq. (12) [m].
    h_zf : float
        Combined gas height of both chambers at s = 0, Eq. (16) [m].
    m : float
        Polytropic index [-].

    Returns
    -------
    numpy.ndarray
        Pressure p [Pa]; continuous at s = 0, where it is p_f0.

    Notes
    -----
    Written with arithmetic and ``numpy.where`` only, so ``s`` may be a casadi symbol (the
    spring's identification calls this very function).
    """
    s = _as_array(s)
    h = np.where(s < 0.0, h_zf0, h_zf)
    return p_f0 * (1.0 - s / h) ** (-m)


def gas_stiffness(s, *, p_f0, h_zf0, h_zf, m):
    """dp/ds of the two-chamber spring, Eq. (15) and (19) divided by the piston area [Pa/m].

    ``m p / h (1 - s/h)^-1`` with h = h_zf0 for s < 0 and h_zf for s >= 0; it drops where
    the sub chamber takes part.
    """
    s = _as_array(s)
    h = np.where(s < 0.0, h_zf0, h_zf)
    p = p_f0 * (1.0 - s / h) ** (-m)
    return m * p / h / (1.0 - s / h)


def combined_height(h_zf0, *, h_f0, d_qf, d_qz):
    """Combined gas height of both chambers converted to the main chamber, Eq. (16) [m]."""
    return h_zf0 + (d_qf / d_qz) ** 2 * h_f0


def sub_chamber_pressure(s, p, *, p_f0):
    """Pressure in the sub chamber: at rest on its stop (p_f0) for s < 0, equal to p for s >= 0 [Pa]."""
    return np.where(np.asarray(s) < 0.0, p_f0, p)


@dataclass(frozen=True)
class ReferenceState:
    """The s = 0 state of Eq. (11) and where it lies along the piston's travel.

    Attributes
    ----------
    p_f0 : float
        Pressure at the transition point [Pa].
    v_zf0 : float
        Main chamber gas volume at the transition point [m^3].
    v_f0 : float
        Sub chamber gas volume at the transition point (on its stop) [m^3].
    transition_travel : float
        Piston travel from full rebound at which s = 0, l_f of Eq. (10) [m].
    """

    p_f0: float
    v_zf0: float
    v_f0: float
    transition_travel: float


def reference_state(
    precharge_main, precharge_sub, m, *, gas_volume_main, gas_volume_sub, piston_area, centre_travel
):
    """Reference state (p_f0, v_zf0) of Eq. (11) from the pre-charges, for index m.

    The chambers are charged at full rebound (piston travel 0): main gas ``gas_volume_main``
    at ``precharge_main``, sub gas ``gas_volume_sub`` at ``precharge_sub`` (higher). The gas
    is isothermal at the centre of the excitation ``centre_travel`` and polytropic with
    index m about it (see the module notes).

    Parameters
    ----------
    precharge_main, precharge_sub : float
        Pre-charge pressures, main below sub [Pa].
    m : float
        Polytropic index [-].
    gas_volume_main, gas_volume_sub : float
        Gas volumes at pre-charge [m^3].
    piston_area : float
        Area of the main piston, pi d_m^2 / 4 [m^2].
    centre_travel : float
        Piston travel from full rebound at the centre of the excitation [m].

    Returns
    -------
    ReferenceState
    """
    p_m0, p_s0 = float(precharge_main), float(precharge_sub)
    V_m0, V_s0, A = float(gas_volume_main), float(gas_volume_sub), float(piston_area)
    # isothermal transition (main pressure reaches the sub pre-charge)
    v_t_iso = V_m0 * p_m0 / p_s0
    l_t_iso = (V_m0 - v_t_iso) / A
    if centre_travel <= l_t_iso:
        v_mc = V_m0 - A * centre_travel
        p_c = p_m0 * V_m0 / v_mc
        v_sc = V_s0
    else:
        p_c = p_s0 * (v_t_iso + V_s0) / (v_t_iso + V_s0 - A * (centre_travel - l_t_iso))
        v_mc = V_m0 * p_m0 / p_c
        v_sc = V_s0 * p_s0 / p_c
    if p_c <= p_s0:
        # main gas alone at the centre; the sub gas is still at its pre-charge
        p_f0 = p_s0
    else:
        # both chambers at the centre; the floating piston lands when the sub gas is back at V_s0
        p_f0 = p_c * (p_s0 / p_c) ** m
    v_zf0 = v_mc * (p_c / p_f0) ** (1.0 / m)
    transition = centre_travel + (v_mc + v_sc - v_zf0 - V_s0) / A
    return ReferenceState(p_f0=p_f0, v_zf0=v_zf0, v_f0=V_s0, transition_travel=transition)
