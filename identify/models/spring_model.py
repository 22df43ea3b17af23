"""The gas spring's residual and the twin's reference state, shared by its estimator and its summary.

The residual of one sample of a stiffness run (the damper decoupled) is the measured force
minus the stops, minus the gas spring's wheel force of Eq. (12)/(17) through the linkage
with its loss part, minus the seal friction; its local parameters are Eq. (11)'s reference
state (p_f0, v_zf0, v_f0, l_t), m, F_c and mu_p.

The loss part is the gas's heat exchange with its wall, ``p = p_e + eta dp_e/dt``
(:func:`isu_bench.rig.physics.gas_spring.loss_pressure`), with ``eta`` not a parameter of its own but
the one the one-time-constant law gives with m: ``m = (1 + gamma x^2) / (1 + x^2)`` fixes
``x = 2 pi f tau`` for the unit's gamma, and then ``eta w = (gamma - 1) x / (1 + gamma x^2)``
(:func:`loss_time_of_index`; the twin's :func:`isu_bench.rig.physics.gas_spring.polytropic_index` and
:func:`~isu_bench.rig.physics.gas_spring.loss_time` the other way round). The seal friction is the
twin's load law as in the damper fit (:mod:`isu_bench.identify.models.separation`): a preload F_c and
a pressure coefficient mu_p, its load read at the run's ``p_main`` column (or, without one,
the unit's spring model). :func:`reference_locals` maps the shared gas volumes, m and F_c onto
them with the twin's own :func:`isu_bench.rig.physics.gas_spring.reference_state`; :func:`spring_unit`
puts identified volumes (and a polytropic law) back into a unit, so that the twin's model
functions evaluate the identified spring.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from isu_bench.identify.core.problem import Structure
from isu_bench.rig.physics import gas_spring
from isu_bench.rig.unit import Unit

LOCAL = ("p_f0", "v_zf0", "v_f0", "l_t", "m", "F_c", "mu_p")
LOAD_NAME = "mu_p[spring]"  # the spring fit's pressure coefficient (the damper fit has a mu_p of its own)
DATA = ("travel", "ratio", "speed", "omega", "friction", "load", "target")


def loss_time_of_index(m, omega, *, gamma):
    """eta of the one-time-constant law at the index m it gives at ``omega = 2 pi f`` [s] (numpy or casadi).

    Inverts ``m = (1 + gamma x^2) / (1 + x^2)`` for ``x = omega tau`` (0 for m at or below 1,
    large as m nears gamma) and returns ``(gamma - 1) x / ((1 + gamma x^2) omega)``.
    """
    x2 = np.fmax(m - 1.0, 0.0) / np.fmax(gamma - m, 1e-9)
    x = np.sqrt(x2 + 1e-18)
    return (gamma - 1.0) * x / ((1.0 + gamma * x2) * omega)


def spring_residual(p, d, c):
    """Measured force minus stops, minus the gas spring's (elastic and loss) and the friction's wheel force [N]."""
    h_zf0 = p["v_zf0"] / c["area_main"]
    h_zf = gas_spring.combined_height(h_zf0, h_f0=p["v_f0"] / c["area_sub"], d_qf=c["d_qf"], d_qz=c["d_qz"])
    to_gas = c["piston_area"] / c["area_main"]
    s = (d["travel"] - p["l_t"]) * to_gas
    elastic = gas_spring.gas_pressure(s, p_f0=p["p_f0"], h_zf0=h_zf0, h_zf=h_zf, m=p["m"])
    eta = loss_time_of_index(p["m"], d["omega"], gamma=c["gamma"])
    loss = gas_spring.loss_pressure(s, d["ratio"] * d["speed"] * to_gas, p_f0=p["p_f0"], h_zf0=h_zf0, h_zf=h_zf, m=p["m"],
                                    loss_time=eta)
    friction = p["F_c"] * d["friction"] + p["mu_p"] * d["load"]
    return d["target"] - ((elastic + loss) * c["piston_area"] * d["ratio"] + friction)


def spring_structure(unit: Unit) -> Structure:
    g = unit.gas_spring
    constants = (
        ("piston_area", float(unit.piston_area)), ("area_main", float(np.pi * g.d_qz**2 / 4)),
        ("area_sub", float(np.pi * g.d_qf**2 / 4)), ("d_qf", float(g.d_qf)), ("d_qz", float(g.d_qz)),
        ("gamma", float(g.gamma)),
    )
    return Structure("spring", LOCAL, DATA, constants, spring_residual)


def spring_unit(unit: Unit, *, gas_volume_main=None, gas_volume_sub=None, gamma=None, thermal_time_constant=None) -> Unit:
    """The unit with its gas volumes (and the polytropic law) replaced: the identified spring as the twin's model.

    The heights of the unit file are the volumes over the chambers' areas, so that
    :meth:`isu_bench.rig.model.Isu.gas_volumes` gives the volumes back.
    """
    g = unit.gas_spring
    update = {}
    if gas_volume_main is not None:
        update["h_main"] = float(gas_volume_main) / (np.pi * g.d_qz**2 / 4)
    if gas_volume_sub is not None:
        update["h_f0"] = float(gas_volume_sub) / (np.pi * g.d_qf**2 / 4)
    if gamma is not None:
        update["gamma"] = float(gamma)
    if thermal_time_constant is not None:
        update["thermal_time_constant"] = float(thermal_time_constant)
    model = unit.model.model_copy(update={"gas_spring": g.model_copy(update=update)})
    return dataclasses.replace(unit, model=model)


def reference_locals(theta_run, *, precharge_main, precharge_sub, piston_area, centre_travel) -> np.ndarray:
    """Eq. (11)'s local parameters of one run from (V_main, V_sub, m, F_c, mu_p): the twin's reference state."""
    v_main, v_sub, m, friction, load = (float(x) for x in theta_run)
    ref = gas_spring.reference_state(precharge_main, precharge_sub, m, gas_volume_main=v_main, gas_volume_sub=v_sub,
                                     piston_area=piston_area, centre_travel=centre_travel)
    return np.array([ref.p_f0, ref.v_zf0, ref.v_f0, ref.transition_travel, m, friction, load])
