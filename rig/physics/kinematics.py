"""Kinematics of the ISU's balance elbow and actuating cylinder, Eq. (1)-(9) and (21)-(30) of [1].

The mechanism is the planar one of Fig. 2 of [1]. Point O (the origin) is the balance-elbow
axis; the elbow carries the road wheel C at radius ``r1`` and the actuating cylinder, whose
centreline passes through E at distance ``l_E`` from O, perpendicular to OE. The connecting
rod is hinged at A, fixed to the hull, and meets the main piston at D, on the centreline, at
distance ``l_AD`` from A. As the wheel rises the elbow turns, the centreline moves past A and
the rod pushes the piston along the cylinder.

Conventions (the paper's figure is missing from the text, so these are ours)
-----------------------------------------------------------------------------
- ``f`` is the wheel travel from the static position [m], positive in compression (wheel
  up). Eq. (1) gives the elbow angle ``alpha`` [rad] from the horizontal, increasing with f.
- ``theta_E = theta_EO + alpha``: E turns with the elbow, so ``theta_EO`` is E's mounting
  angle measured from the elbow line OC (Eq. (8) has d(theta_E)/df = d(alpha)/df).
- The moment arm ``a`` of the wheel load in Eq. (21)-(30) is the elbow radius ``r1``, so the
  wheel load F acts with moment ``F r1 cos(alpha)`` about O.
- All angles in radians, lengths in metres, forces in newtons.

Departures from the paper
-------------------------
- Eq. (9) differentiates x_D with respect to b and c only; ``a = 1/sin^2(theta_E)`` also
  changes with the elbow angle, so :func:`piston_point_derivative` adds d(x_D)/da * da/df.
  Without that term Eq. (9) is not the derivative of Eq. (5) (checked by finite differences
  in the tests).
- Eq. (4)-(6) are written with ``1/tan(theta)``; we use ``cos/sin`` so that a centreline at
  theta_E = 90 deg is not a special case. theta_E must stay away from 0 and 180 deg.

Reference: see :mod:`isu_bench.rig.physics`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def elbow_angle(f, *, r1, alpha_i):
    """Balance-elbow angle from wheel travel, Eq. (1) of [1].

    Parameters
    ----------
    f : array_like
        Wheel travel from the static position, compression positive [m].
    r1 : float
        Radius of the balance elbow, axis O to wheel axle C [m].
    alpha_i : float
        Elbow angle at the static position, from the horizontal [rad].

    Returns
    -------
    numpy.ndarray
        Elbow angle alpha [rad].
    """
    return np.arcsin(np.sin(alpha_i) + np.asarray(f, dtype=float) / r1)


def elbow_angle_rate(alpha, *, r1):
    """d(alpha)/df = 1 / (r1 cos(alpha)), the derivative of Eq. (1) [rad/m]."""
    return 1.0 / (r1 * np.cos(alpha))


def wheel_point(alpha, *, r1):
    """Point C, the road-wheel axle, Eq. (3) of [1]; returns (x_C, y_C) [m]."""
    return r1 * np.cos(alpha), r1 * np.sin(alpha)


def cylinder_point(alpha, *, l_E, theta_EO):
    """Point E, foot of the cylinder centreline, Eq. (2) of [1]; returns (x_E, y_E) [m]."""
    theta_E = theta_EO + alpha
    return l_E * np.cos(theta_E), l_E * np.sin(theta_E)


def elbow_cylinder_intersection(alpha, *, l_E, theta_EO):
    """Point B, where the cylinder centreline crosses the elbow line OC, Eq. (4) of [1].

    Returns (x_B, y_B) [m].
    """
    x_E, y_E = cylinder_point(alpha, l_E=l_E, theta_EO=theta_EO)
    theta_E = theta_EO + alpha
    cot = np.cos(theta_E) / np.sin(theta_E)
    x_B = (x_E * cot + y_E) / (cot + np.tan(alpha))
    return x_B, x_B * np.tan(alpha)


def hinge_point(*, l_OA, theta_A):
    """Point A, the rod's hinge on the hull: (l_OA cos(theta_A), l_OA sin(theta_A)) [m]."""
    return l_OA * np.cos(theta_A), l_OA * np.sin(theta_A)


def _quadratic(alpha, l_E, theta_EO, l_OA, theta_A, l_AD):
    """Coefficients a, b, c of Eq. (6) and the pieces they are made of."""
    x_A, y_A = hinge_point(l_OA=l_OA, theta_A=theta_A)
    x_E, y_E = cylinder_point(alpha, l_E=l_E, theta_EO=theta_EO)
    theta_E = theta_EO + alpha
    sin_E = np.sin(theta_E)
    cot = np.cos(theta_E) / sin_E
    k = x_E * cot + y_E  # intercept of the centreline y = -x cot + k
    a = 1.0 / sin_E**2
    b = -2.0 * (x_A + cot * (k - y_A))
    c = x_A**2 + (k - y_A) ** 2 - l_AD**2
    return a, b, c, cot, k, x_A, y_A, x_E, y_E


def piston_point(alpha, *, l_E, theta_EO, l_OA, theta_A, l_AD):
    """Point D, the rod's ball joint on the main piston, Eq. (5)-(6) of [1].

    D is the intersection of the circle of radius ``l_AD`` about A with the cylinder
    centreline, taking the root with the plus sign as the paper does.

    Returns
    -------
    tuple of numpy.ndarray
        (x_D, y_D) [m]. NaN where the rod cannot reach the centreline.
    """
    a, b, c, cot, k, *_ = _quadratic(alpha, l_E, theta_EO, l_OA, theta_A, l_AD)
    disc = b * b - 4.0 * a * c
    with np.errstate(invalid="ignore"):
        x_D = (-b + np.sqrt(disc)) / (2.0 * a)
    return x_D, -x_D * cot + k


def piston_point_derivative(alpha, *, r1, l_E, theta_EO, l_OA, theta_A, l_AD):
    """d(x_D)/df and d(y_D)/df, Eq. (9) of [1] with the missing da/df term added [m/m]."""
    a, b, c, cot, k, x_A, y_A, x_E, y_E = _quadratic(alpha, l_E, theta_EO, l_OA, theta_A, l_AD)
    root = np.sqrt(b * b - 4.0 * a * c)
    x_D = (-b + root) / (2.0 * a)
    # derivatives with respect to the elbow angle (theta_E = theta_EO + alpha)
    dk = -cot * k
    da = -2.0 * a * cot
    db = -2.0 * (-a * (k - y_A) + cot * dk)
    dc = 2.0 * (k - y_A) * dk
    dxD = ((b / root - 1.0) * db - 2.0 * a / root * dc) / (2.0 * a) + (-c / (a * root) - x_D / a) * da
    dyD = a * (x_D - x_E) - cot * (dxD + y_E) + x_E
    rate = elbow_angle_rate(alpha, r1=r1)
    return dxD * rate, dyD * rate


def cylinder_point_derivative(alpha, *, r1, l_E, theta_EO):
    """d(x_E)/df and d(y_E)/df = (-y_E, x_E) d(alpha)/df, Eq. (8) of [1] [m/m]."""
    x_E, y_E = cylinder_point(alpha, l_E=l_E, theta_EO=theta_EO)
    rate = elbow_angle_rate(alpha, r1=r1)
    return -y_E * rate, x_E * rate


def elbow_cylinder_intersection_derivative(alpha, *, r1, l_E, theta_EO):
    """d(x_B)/df and d(y_B)/df, Eq. (7) of [1] taken literally: (-y_B, x_B) d(alpha)/df.

    Eq. (7) treats B as a point fixed on the elbow (it turns about O with it); since B is
    the crossing of two lines that both turn with the elbow, that holds exactly.
    """
    x_B, y_B = elbow_cylinder_intersection(alpha, l_E=l_E, theta_EO=theta_EO)
    rate = elbow_angle_rate(alpha, r1=r1)
    return -y_B * rate, x_B * rate


def piston_position(alpha, *, l_E, theta_EO, l_OA, theta_A, l_AD):
    """L_ED, distance from E to D along the cylinder centreline [m] (used in Eq. (23))."""
    x_D, y_D = piston_point(alpha, l_E=l_E, theta_EO=theta_EO, l_OA=l_OA, theta_A=theta_A, l_AD=l_AD)
    x_E, y_E = cylinder_point(alpha, l_E=l_E, theta_EO=theta_EO)
    return np.hypot(x_D - x_E, y_D - y_E)


def piston_position_derivative(alpha, *, r1, l_E, theta_EO, l_OA, theta_A, l_AD):
    """d(L_ED)/df [m/m]: the rate at which the piston moves along the cylinder per wheel travel."""
    geometry = dict(l_E=l_E, theta_EO=theta_EO, l_OA=l_OA, theta_A=theta_A, l_AD=l_AD)
    x_D, y_D = piston_point(alpha, **geometry)
    x_E, y_E = cylinder_point(alpha, l_E=l_E, theta_EO=theta_EO)
    dxD, dyD = piston_point_derivative(alpha, r1=r1, **geometry)
    dxE, dyE = cylinder_point_derivative(alpha, r1=r1, l_E=l_E, theta_EO=theta_EO)
    L = np.hypot(x_D - x_E, y_D - y_E)
    return ((x_D - x_E) * (dxD - dxE) + (y_D - y_E) * (dyD - dyE)) / L


def wheel_force(cylinder_force, alpha, *, r1, l_E, theta_EO, l_OA, theta_A, l_AD):
    """Vertical wheel force from the actuating cylinder's axial force, Eq. (22), (23) and (27) of [1].

    The cylinder force F_s (the gas pressure on the main piston, Eq. (14)/(18)) is the axial
    component of the rod force F_g, Eq. (23); F_g's moment about O balances the wheel load's,
    Eq. (21)/(26), which gives the suspension force F of Eq. (27).

    Parameters
    ----------
    cylinder_force : array_like
        Axial force of the gas on the main piston, F_s = P_s [N].
    alpha : array_like
        Elbow angle [rad].

    Returns
    -------
    numpy.ndarray
        Wheel force F [N], positive when it pushes the wheel down (the suspension carries
        the load). Its magnitude equals F_s * d(L_ED)/df (virtual work).
    """
    geometry = dict(l_E=l_E, theta_EO=theta_EO, l_OA=l_OA, theta_A=theta_A, l_AD=l_AD)
    F_g = rod_force(cylinder_force, alpha, **geometry)
    x_A, y_A = hinge_point(l_OA=l_OA, theta_A=theta_A)
    x_D, y_D = piston_point(alpha, **geometry)
    return -F_g * (x_A * y_D - y_A * x_D) / (r1 * l_AD * np.cos(alpha))


def rod_force(cylinder_force, alpha, *, l_E, theta_EO, l_OA, theta_A, l_AD):
    """Connecting-rod force F_g from the cylinder's axial force F_s, Eq. (23) of [1] solved for F_g [N]."""
    geometry = dict(l_E=l_E, theta_EO=theta_EO, l_OA=l_OA, theta_A=theta_A, l_AD=l_AD)
    x_A, y_A = hinge_point(l_OA=l_OA, theta_A=theta_A)
    x_D, y_D = piston_point(alpha, **geometry)
    x_E, y_E = cylinder_point(alpha, l_E=l_E, theta_EO=theta_EO)
    L_ED = np.hypot(x_D - x_E, y_D - y_E)
    dot = (x_D - x_E) * (x_D - x_A) + (y_D - y_E) * (y_D - y_A)
    return np.asarray(cylinder_force) * l_AD * L_ED / dot


def lateral_force(cylinder_force, alpha, *, l_E, theta_EO, l_OA, theta_A, l_AD):
    """Side load of the main piston on the cylinder wall, F_c = sqrt(F_g^2 - F_s^2), Eq. (24) of [1] [N]."""
    F_g = rod_force(cylinder_force, alpha, l_E=l_E, theta_EO=theta_EO, l_OA=l_OA, theta_A=theta_A, l_AD=l_AD)
    return np.sqrt(np.maximum(F_g**2 - np.asarray(cylinder_force) ** 2, 0.0))


def wheel_stiffness(cylinder_force, cylinder_stiffness, alpha, *, r1, l_E, theta_EO, l_OA, theta_A, l_AD):
    """Suspension stiffness k = dF/df at the wheel, Eq. (25), (29) and (30) of [1].

    Parameters
    ----------
    cylinder_force : array_like
        Axial gas force on the main piston F_s [N].
    cylinder_stiffness : array_like
        Its derivative with respect to piston travel, k_s = dP_s/ds, Eq. (15)/(19) [N/m].
    alpha : array_like
        Elbow angle [rad].

    Returns
    -------
    numpy.ndarray
        Wheel stiffness [N/m].
    """
    geometry = dict(l_E=l_E, theta_EO=theta_EO, l_OA=l_OA, theta_A=theta_A, l_AD=l_AD)
    F_s = np.asarray(cylinder_force, dtype=float)
    x_A, y_A = hinge_point(l_OA=l_OA, theta_A=theta_A)
    x_D, y_D = piston_point(alpha, **geometry)
    x_E, y_E = cylinder_point(alpha, l_E=l_E, theta_EO=theta_EO)
    dxD, dyD = piston_point_derivative(alpha, r1=r1, **geometry)
    dxE, dyE = cylinder_point_derivative(alpha, r1=r1, l_E=l_E, theta_EO=theta_EO)
    L_ED = np.hypot(x_D - x_E, y_D - y_E)
    dL_ED = piston_position_derivative(alpha, r1=r1, **geometry)
    dot = (x_D - x_E) * (x_D - x_A) + (y_D - y_E) * (y_D - y_A)
    F_g = F_s * l_AD * L_ED / dot
    # Eq. (25); dF_s/df = k_s ds/df where the piston moves by |dL_ED/df| per wheel travel.
    dF_s = np.asarray(cylinder_stiffness) * np.abs(dL_ED)
    d_dot = (2 * x_D - x_A - x_E) * dxD + (x_A - x_D) * dxE + (2 * y_D - y_A - y_E) * dyD + (y_A - y_D) * dyE
    dF_g = l_AD * (L_ED * dF_s + F_s * dL_ED) / dot - F_g * d_dot / dot
    F = -F_g * (x_A * y_D - y_A * x_D) / (r1 * l_AD * np.cos(alpha))
    rate = elbow_angle_rate(alpha, r1=r1)
    # Eq. (30)
    return F * np.tan(alpha) * rate + (
        (y_A * x_D - x_A * y_D) * dF_g + F_g * (y_A * dxD - x_A * dyD)
    ) / (r1 * l_AD * np.cos(alpha))


@dataclass(frozen=True)
class State:
    """The linkage at a set of elbow angles, every quantity the ISU's force needs, computed once (arrays).

    Attributes
    ----------
    alpha : numpy.ndarray
        Elbow angle [rad].
    angle_rate : numpy.ndarray
        d(alpha)/df [rad/m].
    piston_position : numpy.ndarray
        L_ED [m] (:func:`piston_position`).
    motion_ratio : numpy.ndarray
        d(L_ED)/df [-] (:func:`piston_position_derivative`).
    rod_factor : numpy.ndarray
        Rod force per cylinder force, F_g / F_s (:func:`rod_force`) [-].
    wheel_factor : numpy.ndarray
        Wheel force per cylinder force (:func:`wheel_force`) [-].
    """

    alpha: np.ndarray
    angle_rate: np.ndarray
    piston_position: np.ndarray
    motion_ratio: np.ndarray
    rod_factor: np.ndarray
    wheel_factor: np.ndarray

    def wheel_force(self, cylinder_force):
        """:func:`wheel_force` at these angles [N]."""
        return np.asarray(cylinder_force) * self.wheel_factor

    def lateral_force(self, cylinder_force):
        """:func:`lateral_force` at these angles [N]."""
        F_s = np.asarray(cylinder_force)
        F_g = F_s * self.rod_factor
        return np.sqrt(np.maximum(F_g**2 - F_s**2, 0.0))


def state(alpha, *, r1, l_E, theta_EO, l_OA, theta_A, l_AD) -> State:
    """The linkage at ``alpha``: the formulas of :func:`piston_point`, :func:`piston_point_derivative`,
    :func:`piston_position_derivative`, :func:`rod_force` and :func:`wheel_force`, sharing their
    pieces instead of computing Eq. (6)'s quadratic once per function."""
    alpha = np.asarray(alpha, dtype=float)
    a, b, c, cot, k, x_A, y_A, x_E, y_E = _quadratic(alpha, l_E, theta_EO, l_OA, theta_A, l_AD)
    root = np.sqrt(b * b - 4.0 * a * c)
    x_D = (-b + root) / (2.0 * a)
    y_D = -x_D * cot + k
    dk = -cot * k
    da = -2.0 * a * cot
    db = -2.0 * (-a * (k - y_A) + cot * dk)
    dc = 2.0 * (k - y_A) * dk
    dxD_da = ((b / root - 1.0) * db - 2.0 * a / root * dc) / (2.0 * a) + (-c / (a * root) - x_D / a) * da
    dyD_da = a * (x_D - x_E) - cot * (dxD_da + y_E) + x_E
    rate = elbow_angle_rate(alpha, r1=r1)
    dxD, dyD = dxD_da * rate, dyD_da * rate
    dxE, dyE = -y_E * rate, x_E * rate
    ux, uy = x_D - x_E, y_D - y_E
    L_ED = np.hypot(ux, uy)
    ratio = (ux * (dxD - dxE) + uy * (dyD - dyE)) / L_ED
    dot = ux * (x_D - x_A) + uy * (y_D - y_A)
    rod = l_AD * L_ED / dot
    wheel = -rod * (x_A * y_D - y_A * x_D) / (r1 * l_AD * np.cos(alpha))
    return State(alpha=alpha, angle_rate=rate, piston_position=L_ED, motion_ratio=ratio, rod_factor=rod,
                 wheel_factor=wheel)


@dataclass(frozen=True)
class Table:
    """:func:`state` on a fine uniform grid of wheel travel, read back by linear interpolation.

    With ``points`` nodes over the travel the interpolation's error is ``h^2 / 8`` times the
    quantities' curvature: below 1e-10 of their values for 65,537 nodes over a 0.3 m travel,
    far below any sensor's resolution, at a tenth of the trigonometry's cost.
    """

    start: float
    step: float
    grid: State

    @classmethod
    def build(cls, lo, hi, *, alpha_i, points=65537, **linkage) -> "Table":
        f = np.linspace(lo, hi, points)
        return cls(float(lo), float(f[1] - f[0]), state(elbow_angle(f, r1=linkage["r1"], alpha_i=alpha_i), **linkage))

    def covers(self, f) -> bool:
        n = self.grid.alpha.size
        return bool(f.size) and float(np.min(f)) >= self.start and float(np.max(f)) <= self.start + (n - 1) * self.step

    def at(self, f) -> State:
        """The state at travels ``f`` inside the table (:meth:`covers`)."""
        x = (np.asarray(f, dtype=float) - self.start) / self.step
        i = np.minimum(x.astype(np.intp), self.grid.alpha.size - 2)
        w = x - i

        def read(a):
            lo = a[i]
            return lo + w * (a[i + 1] - lo)

        g = self.grid
        return State(alpha=read(g.alpha), angle_rate=read(g.angle_rate), piston_position=read(g.piston_position),
                     motion_ratio=read(g.motion_ratio), rod_factor=read(g.rod_factor), wheel_factor=read(g.wheel_factor))
