"""Seal friction and the bump and rebound stops.

Seal friction is what keeps the compression and rebound curves of Fig. 22 of [1] apart
("because of the dynamic friction, the curves for compression and rehabilitation stroke do
not coincide"). The paper gives no law; ours has two parts, both Coulomb forces smoothed
through zero velocity with tanh, so that the force is continuous and the twin can be
integrated and differentiated::

    F_friction = [F_c + dL/df (mu_p p A_seal + mu_g |F_lat|)] tanh(v / v_s)      (at the wheel)

- ``F_c``: the seals' preload (their squeeze on the rod and piston), independent of the load;
  stated at the wheel, as a bench engineer reads it off a loop;
- ``mu_p p A_seal``: the gas pressure p presses the piston seal's lip (projected area
  A_seal) onto the cylinder wall; friction coefficient mu_p;
- ``mu_g |F_lat|``: the rod meets the piston at an angle to the cylinder axis, so the
  piston's guide carries the side load of Eq. (24) of [1], which grows with the cylinder
  force; friction coefficient mu_g.

The last two act at the piston and reach the wheel through the motion ratio dL/df
(virtual work). :func:`seal_friction` is the tanh law at the wheel, :func:`load_friction`
the piston's load-dependent force.

The stops (Fig. 9 of [1], missing from the text: "the stiffness and damping of the
stopper") are elastomer buffers that act beyond the ends of the travel: a progressive
spring ``k d (1 + (d/d_ref)^2)`` plus damping ``c d (dd/dt)`` proportional to the
penetration d, so that the stop force starts from zero and never pulls.

All forces act at the wheel, compression positive [N], unless a function says otherwise.

Reference: see :mod:`isu_bench.rig.physics`.
"""

from __future__ import annotations

import numpy as np


def seal_friction(wheel_speed, *, coulomb_force, smoothing_speed):
    """Seal friction at the wheel, F_c tanh(v / v_s) [N].

    Parameters
    ----------
    wheel_speed : array_like
        Wheel velocity, compression positive [m/s].
    coulomb_force : float or array_like
        Friction force at speeds well above v_s [N]; an array (one value per sample) when
        the force follows the load (see the module notes).
    smoothing_speed : float
        Speed v_s over which the force passes through zero [m/s].
    """
    return coulomb_force * np.tanh(np.asarray(wheel_speed, dtype=float) / smoothing_speed)


def load_friction(pressure, side_load, *, seal_area, pressure_coefficient, side_load_coefficient):
    """Load-dependent seal friction at the piston, mu_p p A_seal + mu_g |F_lat| [N].

    Parameters
    ----------
    pressure : array_like
        Pressure behind the piston seal (the main chamber's gas pressure) [Pa].
    side_load : array_like
        Side load of the piston on the cylinder wall, Eq. (24) of [1] [N].
    seal_area : float
        Projected area of the seal's lip that the pressure presses onto the wall [m^2].
    pressure_coefficient : float
        Friction coefficient of the seal lip on the wall, mu_p [-].
    side_load_coefficient : float
        Friction coefficient of the piston's guide on the wall, mu_g [-].

    Returns
    -------
    numpy.ndarray
        Friction force at speeds well above v_s, along the cylinder axis [N].
    """
    p = np.asarray(pressure, dtype=float)
    return pressure_coefficient * seal_area * p + side_load_coefficient * np.abs(np.asarray(side_load, dtype=float))


def stop_force(f, wheel_speed, *, bump_travel, rebound_travel, stiffness, reference_penetration, damping):
    """Force of the bump stop (f > bump_travel) and the rebound stop (f < rebound_travel) [N].

    Parameters
    ----------
    f : array_like
        Wheel travel from the static position, compression positive [m].
    wheel_speed : array_like
        Wheel velocity [m/s].
    bump_travel : float
        Travel at which the bump stop is touched (positive) [m].
    rebound_travel : float
        Travel at which the rebound stop is touched (negative) [m].
    stiffness : float
        Initial stiffness k of either stop [N/m].
    reference_penetration : float
        Penetration d_ref at which the secant stiffness has doubled [m].
    damping : float
        Damping per metre of penetration c [N s/m^2].

    Returns
    -------
    numpy.ndarray
        Stop force, positive at the bump stop, negative at the rebound stop [N].
    """
    f = np.asarray(f, dtype=float)
    v = np.asarray(wheel_speed, dtype=float)
    bump = np.maximum(f - bump_travel, 0.0)
    rebound = np.maximum(rebound_travel - f, 0.0)

    def buffer(d, closing_speed):
        spring = stiffness * d * (1.0 + (d / reference_penetration) ** 2)
        return np.maximum(spring + damping * d * closing_speed, 0.0)

    return buffer(bump, v) - buffer(rebound, -v)
