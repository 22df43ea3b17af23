"""The gas spring's residual and the twin's reference state, shared by its estimator and its summary.

The residual of one sample of a stiffness run (the damper decoupled) is the measured force
minus the stops, minus the gas spring's wheel force of Eq. (12)/(17) through the linkage,
minus the seal friction; its local parameters are Eq. (11)'s reference state (p_f0, v_zf0,
v_f0, l_t), m and F_c. :func:`reference_locals` maps the shared gas volumes, m and F_c onto
them with the twin's own :func:`rig.physics.gas_spring.reference_state`; :func:`spring_unit`
puts identified volumes (and a polytropic law) back into a unit, so that the twin's model
functions evaluate the identified spring.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from identify.core.problem import Structure
from rig.physics import gas_spring
from rig.unit import Unit

LOCAL = ("p_f0", "v_zf0", "v_f0", "l_t", "m", "F_c")
DATA = ("travel", "ratio", "friction", "target")


def spring_residual(p, d, c):
    """Measured force minus stops, minus the gas spring's and the friction's wheel force [N]."""
    h_zf0 = p["v_zf0"] / c["area_main"]
    h_zf = gas_spring.combined_height(h_zf0, h_f0=p["v_f0"] / c["area_sub"], d_qf=c["d_qf"], d_qz=c["d_qz"])
    s = (d["travel"] - p["l_t"]) * c["piston_area"] / c["area_main"]
    pressure = gas_spring.gas_pressure(s, p_f0=p["p_f0"], h_zf0=h_zf0, h_zf=h_zf, m=p["m"])
    return d["target"] - (pressure * c["piston_area"] * d["ratio"] + p["F_c"] * d["friction"])


def spring_structure(unit: Unit) -> Structure:
    g = unit.gas_spring
    constants = (
        ("piston_area", float(unit.piston_area)), ("area_main", float(np.pi * g.d_qz**2 / 4)),
        ("area_sub", float(np.pi * g.d_qf**2 / 4)), ("d_qf", float(g.d_qf)), ("d_qz", float(g.d_qz)),
    )
    return Structure("spring", LOCAL, DATA, constants, spring_residual)


def spring_unit(unit: Unit, *, gas_volume_main=None, gas_volume_sub=None, gamma=None, thermal_time_constant=None) -> Unit:
    """The unit with its gas volumes (and the polytropic law) replaced: the identified spring as the twin's model.

    The heights of the unit file are the volumes over the chambers' areas, so that
    :meth:`rig.model.Isu.gas_volumes` gives the volumes back.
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
    """Eq. (11)'s local parameters of one run from (V_main, V_sub, m, F_c): the twin's reference state."""
    v_main, v_sub, m, friction = (float(x) for x in theta_run)
    ref = gas_spring.reference_state(precharge_main, precharge_sub, m, gas_volume_main=v_main, gas_volume_sub=v_sub,
                                     piston_area=piston_area, centre_travel=centre_travel)
    return np.array([ref.p_f0, ref.v_zf0, ref.v_f0, ref.transition_travel, m, friction])
