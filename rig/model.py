"""The ISU on the bench: the physics of :mod:`isu_bench.rig.physics` composed for one unit.

The bench drives the wheel through its travel ``f`` (from the static position, compression
positive) and measures the force at the wheel::

    F = F_spring(f) + F_loss(f, df/dt) + F_damper(f, df/dt, T, i) + F_friction(f, df/dt, p) + F_stops(f, df/dt)

- the spring: gas pressure (Eq. (12)/(17)) on the main piston, through the linkage to the
  wheel (Eq. (22)-(27)), with the storage part of the complex polytropic index at the run's
  excitation frequency (:meth:`Isu.spring`);
- the spring's loss: the loss part of that index, the gas pressure's lag behind the elastic
  polytrope from its heat exchange with the wall (:meth:`Isu.spring_loss`);
- the damper: the vane damper is coaxial with the balance elbow, so its arm end moves at
  ``ds/dt = r_b d(alpha)/dt`` and its torque ``F_D r_b`` acts on the wheel through the
  elbow, ``F = F_D r_b / (r1 cos(alpha))`` (Eq. (1), (42));
- seal friction, part of it pressed on by the gas pressure p and the piston's side load
  (:meth:`Isu.friction`, :meth:`Isu.friction_parts`), and the stops
  (:mod:`isu_bench.rig.physics.friction`).

Each method is vectorised; nothing here is written twice. The linkage's quantities at a wheel
travel history are computed once (:func:`isu_bench.rig.physics.kinematics.state`; a long history inside
the travel is read from its table, :class:`isu_bench.rig.physics.kinematics.Table`, within 1e-10) and
kept for the next call with the same read-only array (a run's motion is made read-only before
its forces are computed), so that the spring, its loss, the friction and the lever of one run
share one evaluation of Eq. (1)-(9). The parts a bench's force holds
besides the damper's are public methods of their own, taking what a bench records (stroke,
wheel speed, excitation frequency, pre-charges, the main chamber's pressure), so that an
identification can take them out, or fit their coefficients, with the twin's own code.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from isu_bench.rig.physics import friction, gas_spring, kinematics, vane_damper
from isu_bench.rig.unit import Unit, damper_coefficients, valve_coefficient, valve_opening


TABLE_FROM = 2048  # samples: a longer travel history is read from the linkage's table
TABLE_MARGIN = 0.05  # m beyond the unit's travel that the table covers


@lru_cache(maxsize=8)
def _table(r1, alpha_i, l_E, theta_EO, l_OA, theta_A, l_AD, lo, hi) -> kinematics.Table:
    return kinematics.Table.build(lo - TABLE_MARGIN, hi + TABLE_MARGIN, alpha_i=alpha_i, r1=r1, l_E=l_E,
                                  theta_EO=theta_EO, l_OA=l_OA, theta_A=theta_A, l_AD=l_AD)


@dataclass(frozen=True)
class SpringState:
    """Gas spring state along a wheel-travel history (arrays in SI)."""

    p_main: np.ndarray  # [Pa]
    p_sub: np.ndarray  # [Pa]
    cylinder_force: np.ndarray  # gas force on the main piston [N]
    wheel_force: np.ndarray  # at the wheel [N]
    s: np.ndarray  # gas-column displacement from the transition, Eq. (10) [m]
    m: float  # polytropic index
    reference: gas_spring.ReferenceState
    h_zf0: float  # main chamber gas height at s = 0, Eq. (12) [m]
    h_zf: float  # combined gas height at s = 0, Eq. (16) [m]


@dataclass(frozen=True)
class SpringLoss:
    """The gas spring's loss part along a motion history (arrays in SI)."""

    pressure: np.ndarray  # added to the elastic gas pressure [Pa]
    cylinder_force: np.ndarray  # on the main piston [N]
    wheel_force: np.ndarray  # at the wheel [N]
    loss_time: float  # eta at the excitation frequency [s]


class Isu:
    """One unit's physics at the wheel.

    Parameters
    ----------
    unit : Unit
        A validated unit description (:func:`isu_bench.rig.unit.load_unit`).
    """

    def __init__(self, unit: Unit):
        self.unit = unit
        k = unit.kinematics
        self._geometry = dict(l_E=k.l_E, theta_EO=k.theta_EO, l_OA=k.l_OA, theta_A=k.theta_A, l_AD=k.l_AD)
        self._rebound_end = -k.static_stroke
        self._L0 = float(kinematics.piston_position(self.elbow_angle(self._rebound_end), **self._geometry))
        self.damper_area = unit.damper_area
        self.piston_area = unit.piston_area
        self._kept: dict = {}  # thread -> (read-only wheel travel array, its linkage state)

    def linkage(self, f) -> kinematics.State:
        """The linkage at wheel travels f (:func:`isu_bench.rig.physics.kinematics.state`); kept for a read-only array.

        A history of more than :data:`TABLE_FROM` samples inside the unit's travel (and its
        margin) is read from the linkage's table (:class:`isu_bench.rig.physics.kinematics.Table`, within
        1e-10 of the formulas); shorter ones and travels beyond it are computed. One array is
        kept per thread (threads simulate runs side by side), held so that its id is not reused,
        read-only so that it does not change.
        """
        thread = threading.get_ident()
        kept_f, kept = self._kept.get(thread, (None, None))
        if kept_f is f:
            return kept
        k = self.unit.kinematics
        arr = np.asarray(f, dtype=float)
        table = _table(k.r1, k.alpha_i, *self._geometry.values(), *self.unit.travel_range) if arr.size > TABLE_FROM else None
        if table is not None and table.covers(arr):
            out = table.at(arr)
        else:
            out = kinematics.state(self.elbow_angle(f), r1=k.r1, **self._geometry)
        if isinstance(f, np.ndarray) and not f.flags.writeable:
            if len(self._kept) >= 16:  # threads come and go: keep no more than a few runs' arrays
                self._kept = {}
            self._kept[thread] = (f, out)
        return out

    # --- kinematics -----------------------------------------------------------------
    def elbow_angle(self, f):
        """Elbow angle at wheel travel f, Eq. (1) [rad]."""
        k = self.unit.kinematics
        return kinematics.elbow_angle(f, r1=k.r1, alpha_i=k.alpha_i)

    def piston_travel(self, f):
        """Piston travel into the cylinder from full rebound [m]."""
        return self.linkage(f).piston_position - self._L0

    def motion_ratio(self, f):
        """Piston travel per wheel travel, d(L_ED)/df [-]."""
        return self.linkage(f).motion_ratio

    def damper_lever(self, f):
        """Damper arm-end speed per wheel speed, r_b d(alpha)/df; also wheel force per arm-end force [-]."""
        return self.unit.damper.arm_radius * self.linkage(f).angle_rate

    # --- gas spring -----------------------------------------------------------------
    def polytropic_index(self, frequency):
        """Elastic index m, the storage part of the complex index, at an excitation frequency (0: quasi-static) [-]."""
        g = self.unit.gas_spring
        return float(gas_spring.polytropic_index(frequency, gamma=g.gamma, thermal_time_constant=g.thermal_time_constant))

    def spring_loss_time(self, frequency):
        """Loss time eta of the gas at an excitation frequency, :func:`isu_bench.rig.physics.gas_spring.loss_time` [s]."""
        g = self.unit.gas_spring
        return float(gas_spring.loss_time(frequency, gamma=g.gamma, thermal_time_constant=g.thermal_time_constant))

    def gas_volumes(self):
        """Gas volumes at pre-charge, main and sub chamber [m^3]."""
        g = self.unit.gas_spring
        return np.pi * g.d_qz**2 / 4 * g.h_main, np.pi * g.d_qf**2 / 4 * g.h_f0

    def reference_state(self, *, precharge_main, precharge_sub, m, centre=0.0):
        """Eq. (11)'s reference state for an excitation centred on wheel travel ``centre``."""
        v_main, v_sub = self.gas_volumes()
        return gas_spring.reference_state(
            precharge_main,
            precharge_sub,
            m,
            gas_volume_main=v_main,
            gas_volume_sub=v_sub,
            piston_area=self.piston_area,
            centre_travel=float(self.piston_travel(centre)),
        )

    def spring(self, f, *, precharge_main, precharge_sub, m, centre=0.0) -> SpringState:
        """Gas pressures and spring force along a wheel-travel history.

        Parameters
        ----------
        f : array_like
            Wheel travel [m].
        precharge_main, precharge_sub : float
            Pre-charge pressures [Pa].
        m : float
            Polytropic index (see :meth:`polytropic_index`) [-].
        centre : float, keyword-only
            Wheel travel at the centre of the excitation [m].
        """
        g = self.unit.gas_spring
        ref = self.reference_state(precharge_main=precharge_main, precharge_sub=precharge_sub, m=m, centre=centre)
        area_qz = np.pi * g.d_qz**2 / 4
        h_zf0 = ref.v_zf0 / area_qz
        h_zf = gas_spring.combined_height(h_zf0, h_f0=ref.v_f0 / (np.pi * g.d_qf**2 / 4), d_qf=g.d_qf, d_qz=g.d_qz)
        s = (self.piston_travel(f) - ref.transition_travel) * self.piston_area / area_qz
        p = gas_spring.gas_pressure(s, p_f0=ref.p_f0, h_zf0=h_zf0, h_zf=h_zf, m=m)
        cylinder_force = p * self.piston_area  # Eq. (14)/(18)
        wheel = self.linkage(f).wheel_force(cylinder_force)
        return SpringState(
            p_main=p,
            p_sub=gas_spring.sub_chamber_pressure(s, p, p_f0=ref.p_f0),
            cylinder_force=cylinder_force,
            wheel_force=wheel,
            s=s,
            m=m,
            reference=ref,
            h_zf0=float(h_zf0),
            h_zf=float(h_zf),
        )

    def spring_loss(self, f, wheel_speed, *, precharge_main, precharge_sub, frequency, centre=0.0, state=None) -> SpringLoss:
        """The gas spring's loss part along a motion history: ``eta dp_e/dt`` (:func:`isu_bench.rig.physics.gas_spring.loss_pressure`).

        It is what the elastic spring of :meth:`spring` (at ``m = polytropic_index(frequency)``)
        leaves out: the pressure's lag from the gas's heat exchange with its wall, odd in the
        wheel speed, so that the spring's loop opens (most at ``2 pi f tau`` near 1).

        Parameters
        ----------
        f, wheel_speed : array_like
            Wheel travel [m] and speed [m/s].
        precharge_main, precharge_sub : float
            Pre-charge pressures [Pa].
        frequency : float
            The run's excitation frequency [Hz].
        centre : float, keyword-only
            Wheel travel at the centre of the excitation [m].
        state : SpringState, optional
            :meth:`spring` at the same f, pre-charges, centre and ``m = polytropic_index(frequency)``,
            when already computed.
        """
        g = self.unit.gas_spring
        m = self.polytropic_index(frequency)
        if state is None:
            state = self.spring(f, precharge_main=precharge_main, precharge_sub=precharge_sub, m=m, centre=centre)
        eta = self.spring_loss_time(frequency)
        area_qz = np.pi * g.d_qz**2 / 4
        s_rate = self.piston_area / area_qz * self.motion_ratio(f) * np.asarray(wheel_speed, dtype=float)
        pressure = gas_spring.loss_pressure(state.s, s_rate, p_f0=state.reference.p_f0, h_zf0=state.h_zf0, h_zf=state.h_zf,
                                            m=state.m, loss_time=eta)
        cylinder_force = pressure * self.piston_area
        wheel = self.linkage(f).wheel_force(cylinder_force)
        return SpringLoss(pressure=pressure, cylinder_force=cylinder_force, wheel_force=wheel, loss_time=eta)

    def gas_pressure(self, f, wheel_speed, *, precharge_main, precharge_sub, frequency, centre=0.0):
        """The main chamber's gas pressure along a motion history, elastic plus loss part (what p_main records) [Pa]."""
        state = self.spring(f, precharge_main=precharge_main, precharge_sub=precharge_sub,
                            m=self.polytropic_index(frequency), centre=centre)
        loss = self.spring_loss(f, wheel_speed, precharge_main=precharge_main, precharge_sub=precharge_sub,
                                frequency=frequency, centre=centre, state=state)
        return state.p_main + loss.pressure

    def spring_stiffness(self, f, *, precharge_main, precharge_sub, m, centre=0.0):
        """Wheel stiffness of the gas spring, Eq. (30) [N/m]."""
        g = self.unit.gas_spring
        state = self.spring(f, precharge_main=precharge_main, precharge_sub=precharge_sub, m=m, centre=centre)
        area_qz = np.pi * g.d_qz**2 / 4
        dp_ds = gas_spring.gas_stiffness(state.s, p_f0=state.reference.p_f0, h_zf0=state.h_zf0, h_zf=state.h_zf, m=m)
        # dP_s/d(piston travel) = A_m * dp/ds * ds/dl, with ds/dl = A_m / A_qz
        k_s = self.piston_area * dp_ds * self.piston_area / area_qz
        return kinematics.wheel_stiffness(
            state.cylinder_force, k_s, self.elbow_angle(f), r1=self.unit.kinematics.r1, **self._geometry
        )

    # --- damper ---------------------------------------------------------------------
    def valve_coefficient(self, current):
        """c_v at a control current, through the opening map and the valve table [m^3/(s Pa^0.5)]."""
        return valve_coefficient(self.unit, valve_opening(self.unit, current))

    def damper_pressure(self, f, wheel_speed, temperature, current):
        """Pressure difference across the vanes at wheel travel f and speed, Eq. (43) [Pa]."""
        return self.vane_pressure(self.damper_lever(f) * np.asarray(wheel_speed, dtype=float), temperature, current)

    def vane_pressure(self, arm_speed, temperature, current):
        """Pressure difference across the vanes at an arm-end speed ds/dt, Eq. (43) [Pa]."""
        c_w, K_w, c_h = damper_coefficients(self.unit, temperature)
        return vane_damper.pressure_drop(
            arm_speed, area=self.damper_area, c_w=c_w, K_w=K_w, c_h=c_h, c_v=self.valve_coefficient(current)
        )

    def damper_wheel_force(self, f, dp, *, lever=None):
        """Damper force at the wheel from its pressure difference: A_e dp r_b / (r1 cos(alpha)) [N].

        ``lever`` is :meth:`damper_lever` at f, when already known.
        """
        lever = self.damper_lever(f) if lever is None else lever
        return vane_damper.damper_force(dp, area=self.damper_area) * lever

    # --- friction and stops -----------------------------------------------------------
    def side_load(self, f, pressure):
        """Side load of the main piston on the cylinder wall at a gas pressure, Eq. (24) [N]."""
        return self.linkage(f).lateral_force(np.asarray(pressure, dtype=float) * self.piston_area)

    def friction_parts(self, wheel_speed, *, f, pressure) -> dict:
        """Seal friction at the wheel per unit of each of its coefficients (:mod:`isu_bench.rig.physics.friction`).

        ``friction = sum(coefficient * part)`` over the unit's ``coulomb_force`` [N],
        ``pressure_coefficient`` and ``side_load_coefficient`` [-], so that a fit can take
        the coefficients as unknowns with the twin's own load law.

        Parameters
        ----------
        wheel_speed : array_like
            Wheel speed [m/s].
        f : array_like, keyword-only
            Wheel travel [m].
        pressure : array_like, keyword-only
            The main chamber's gas pressure (the p_main column, or :meth:`gas_pressure`) [Pa].

        Returns
        -------
        dict
            ``"coulomb_force"``: tanh(v / v_s) [-]; ``"pressure_coefficient"``: dL/df p A_seal
            tanh(v / v_s) [N]; ``"side_load_coefficient"``: dL/df |F_lat| tanh(v / v_s) [N].
        """
        fr = self.unit.friction
        shape = friction.seal_friction(wheel_speed, coulomb_force=1.0, smoothing_speed=fr.smoothing_speed)
        ratio = self.motion_ratio(f)
        seal = friction.load_friction(pressure, 0.0, seal_area=fr.seal_area, pressure_coefficient=1.0, side_load_coefficient=0.0)
        guide = friction.load_friction(0.0, self.side_load(f, pressure), seal_area=0.0, pressure_coefficient=0.0,
                                       side_load_coefficient=1.0)
        return {"coulomb_force": shape, "pressure_coefficient": ratio * seal * shape, "side_load_coefficient": ratio * guide * shape}

    def friction(self, wheel_speed, *, f, pressure):
        """Seal friction at the wheel, ``[F_c + dL/df (mu_p p A_seal + mu_g |F_lat|)] tanh(v / v_s)`` [N].

        Parameters as for :meth:`friction_parts`.
        """
        fr = self.unit.friction
        load = friction.load_friction(pressure, self.side_load(f, pressure), seal_area=fr.seal_area,
                                      pressure_coefficient=fr.pressure_coefficient,
                                      side_load_coefficient=fr.side_load_coefficient)
        return friction.seal_friction(wheel_speed, coulomb_force=fr.coulomb_force + self.motion_ratio(f) * load,
                                      smoothing_speed=fr.smoothing_speed)

    def stops(self, f, wheel_speed):
        """Bump and rebound stop force at the wheel [N]."""
        lo, hi = self.unit.travel_range
        st = self.unit.stops
        return friction.stop_force(
            f,
            wheel_speed,
            bump_travel=hi,
            rebound_travel=lo,
            stiffness=st.stiffness,
            reference_penetration=st.reference_penetration,
            damping=st.damping,
        )
