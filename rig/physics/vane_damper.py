"""Controllable vane damper, Eq. (31)-(43) of [1], in the total-flow form.

Two vanes on the blade shaft sweep oil from the high- to the low-pressure chambers. The
displaced flow (Eq. (31)) leaves through the planar gaps (Eq. (39), ``c_w dp + K_w ds/dt``),
the constant throttle orifices (Eq. (40), ``c_h sqrt(dp)``) and the proportional valve
(Eq. (38), ``c_v sqrt(dp)``)::

    Q = A_e ds/dt = c_w dp + K_w ds/dt + (c_h + c_v) sgn(dp) sqrt(|dp|)      (Eq. (43))
    F_D = A_e dp                                                              (Eq. (42))
    A_e = b (D_w^2 - D_n^2) / (4 r_b)

where ds/dt is the tangential speed of the damper's connecting-arm end at radius r_b.

Departures from the paper
-------------------------
- Eq. (41) writes each chamber's flow, Eq. (43) the total flow with the same right-hand
  side: a factor of two apart. We use Eq. (43), the total flow, everywhere; coefficients
  quoted per chamber are half of ours.
- The square roots carry the sign of dp, ``sgn(dp) sqrt(|dp|)``, so that the model holds in
  both directions (the paper writes sqrt(dp)).

Every function here uses only arithmetic and numpy ufuncs, so it accepts casadi symbols as
well as arrays (see :mod:`isu_bench.rig.physics`).

Reference: see :mod:`isu_bench.rig.physics`.
"""

from __future__ import annotations

import numpy as np


def effective_area(*, vane_height, outer_diameter, inner_diameter, arm_radius):
    """Effective area A_e = b (D_w^2 - D_n^2) / (4 r_b) of Eq. (31) and (42) [m^2].

    Parameters
    ----------
    vane_height : float
        Height b of the vanes [m].
    outer_diameter, inner_diameter : float
        Outer and inner vane diameters D_w, D_n [m].
    arm_radius : float
        Length r_b of the damper's connecting arm, where its force and speed are taken [m].
    """
    return vane_height * (outer_diameter**2 - inner_diameter**2) / (4.0 * arm_radius)


def couette_coefficient(gap, *, vane_height, outer_diameter, inner_diameter, arm_radius):
    """K_w of the Couette drag in the damper's moving gaps, for a gap height h [m^2].

    Eq. (39)'s ``K_w ds/dt`` is the flow the moving walls drag through the gaps (Table 2 of
    [1]: gaps 2, 4, 6 and 7 move). A wall sliding at speed U past a gap of height h and
    width w drags ``U h w / 2`` with it, whatever the oil's viscosity. Per vane, turning at
    ``w = (ds/dt) / r_b``: the tip gap against the case (U = w D_w/2 over the vane height
    b), the shaft gap under the separator (U = w D_n/2 over b) and the two side gaps (U = w r
    from D_n/2 to D_w/2); for the two vanes::

        K_w = h [b (D_w + D_n) / 2 + (D_w^2 - D_n^2) / 4] / r_b

    Relative to the walls' boundaries each of these flows leaves the chamber the vane
    compresses (in the vane's frame the case moves away from it; the shaft carries oil from
    the compressed chamber under the separator into the next), so Couette drag makes K_w
    positive. The paper's Eq. (39) gives no law for K_w; this is ours.

    Parameters
    ----------
    gap : array_like
        Height of the moving gaps [m].
    vane_height : float
        Vane height b [m].
    outer_diameter, inner_diameter : float
        Vane diameters D_w, D_n [m].
    arm_radius : float
        Damper arm length r_b [m].
    """
    walls = vane_height * (outer_diameter + inner_diameter) / 2.0 + (outer_diameter**2 - inner_diameter**2) / 4.0
    return np.asarray(gap, dtype=float) * walls / arm_radius


def displaced_flow(arm_speed, *, area):
    """Flow swept by the vanes, Q = A_e ds/dt, Eq. (31) [m^3/s]."""
    return area * arm_speed


def pressure_drop(arm_speed, *, area, c_w, K_w, c_h, c_v):
    """Pressure difference across the vanes, Eq. (43) solved in closed form [Pa].

    With ``q = (A_e - K_w) ds/dt``, ``C = c_h + c_v`` and ``u = sgn(dp) sqrt(|dp|)`` the flow
    balance is ``c_w u |u| + C u = q``, whose root with the sign of q is

        u = 2 q / (C + sqrt(C^2 + 4 c_w |q|)),   dp = u |u|.

    This form is exact for c_w = 0 (dp = q|q|/C^2) and for C = 0 (dp = q / c_w), odd in
    ds/dt, continuous and monotone through ds/dt = 0.

    Parameters
    ----------
    arm_speed : array_like
        Tangential speed of the connecting-arm end, ds/dt [m/s].
    area : float
        Effective area A_e [m^2].
    c_w : float or array_like
        Laminar gap coefficient [m^3/(s Pa)].
    K_w : float or array_like
        Shear-flow coefficient [m^2]; must be below ``area``.
    c_h : float or array_like
        Throttle-orifice coefficient [m^3/(s Pa^0.5)].
    c_v : float or array_like
        Proportional-valve coefficient of Eq. (38) [m^3/(s Pa^0.5)].

    Returns
    -------
    numpy.ndarray
        dp [Pa], with the sign of ds/dt.
    """
    q = (area - K_w) * arm_speed
    C = c_h + c_v
    u = 2.0 * q / (C + np.sqrt(C * C + 4.0 * c_w * np.abs(q)))
    return u * np.abs(u)


def flow_balance_residual(dp, arm_speed, *, area, c_w, K_w, c_h, c_v):
    """Eq. (43) as a residual: displaced flow minus the flows through gaps, orifice and valve [m^3/s]."""
    root = np.sign(dp) * np.sqrt(np.abs(dp))
    return area * arm_speed - (c_w * dp + K_w * arm_speed + (c_h + c_v) * root)


def damper_force(dp, *, area):
    """Force at the connecting-arm end, F_D = A_e dp, Eq. (42) [N]."""
    return area * dp
