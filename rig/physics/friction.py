"""Seal friction and the bump and rebound stops.

Seal friction is what keeps the compression and rebound curves of Fig. 22 of [1] apart
("because of the dynamic friction, the curves for compression and rehabilitation stroke do
not coincide"). The paper gives no law; we use Coulomb friction smoothed through zero
velocity with tanh, so that the force is continuous and the twin can be integrated and
differentiated.

The stops (Fig. 9 of [1], missing from the text: "the stiffness and damping of the
stopper") are elastomer buffers that act beyond the ends of the travel: a progressive
spring ``k d (1 + (d/d_ref)^2)`` plus damping ``c d (dd/dt)`` proportional to the
penetration d, so that the stop force starts from zero and never pulls.

All forces act at the wheel, compression positive [N].

Reference: see :mod:`rig.physics`.
"""

from __future__ import annotations

import numpy as np


def seal_friction(wheel_speed, *, coulomb_force, smoothing_speed):
    """Seal friction at the wheel, F_c tanh(v / v_s) [N].

    Parameters
    ----------
    wheel_speed : array_like
        Wheel velocity, compression positive [m/s].
    coulomb_force : float
        Friction force at speeds well above v_s [N].
    smoothing_speed : float
        Speed v_s over which the force passes through zero [m/s].
    """
    return coulomb_force * np.tanh(np.asarray(wheel_speed, dtype=float) / smoothing_speed)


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
