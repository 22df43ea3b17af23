"""Calibration of the unit's damper to the paper's Tables 3 and 9 (``isu rig calibrate``).

Table 9 (measured on the bench) and Table 3 are the anchors the twin is calibrated to
(the printed Table 4 cannot be honoured together with Table 9: docs/twin-validation.md).
Two parameter sets come out of it, from one base unit, named for what they are:

- ``law="calibrated"`` (``yang2016``): each of c_w, K_w, c_h follows its own quadratic in
  log-viscosity, free within identifiability floors. It reproduces Table 9 as closely as
  the twin's structure allows, and says nothing about flow regimes: its c_w hardly moves
  with viscosity and its c_h carries the temperature dependence.
- ``law="physical"`` (``yang2016-physical``): each coefficient follows the law of its flow
  regime, bounded by physics (:data:`LAMINAR_EXPONENT`, :data:`COUETTE_GAP_M`,
  :data:`ORIFICE_EXPONENT`), with no share floors:

  - c_w, laminar gap flow: ``c_w ~ nu^-a`` with a in [0.9, 1.1]. Poiseuille flow in a gap
    gives ``c_w = w h^3 / (12 rho nu l)``, a = 1; the oil's density falls about 8 % from 30
    to 140 C while nu falls 18.5x, which adds 0.03, and a developing entrance flow and the
    gap's shear heating take some off;
  - K_w, Couette drag of the moving gaps: independent of viscosity, positive, and no larger
    than the drag of gaps 5 to 200 um high (:func:`isu_bench.rig.physics.vane_damper.couette_coefficient`);
  - c_h, the throttle orifices: ``c_h ~ nu^-b`` with b in [0, 0.08]. An orifice's flow is
    inertial (b = 0) at high Reynolds numbers; a long hole adds a laminar loss in series, so
    ``dp = a Q^2 + k nu Q`` and its discharge coefficient rises with Reynolds number, which
    gives ``b = beta / sqrt(1 + beta^2)`` with ``beta = 32 C_d (l/d) / lambda`` (lambda the
    flow number d sqrt(2 dp/rho) / nu, Poiseuille's loss for the laminar part). For l/d up
    to 10 ("a ladder long hole", Section 2.2 of [1]), C_d 0.8 and lambda above 3200 (a
    1.5 mm hole at 5 MPa and 30 C), b stays below 0.08.
  - c_v, the valve: no temperature derating, as the paper says (Section 2.2).

What is fitted
--------------
- The valve table: c_v of Eq. (38) at Table 3's openings from its printed flows,
  ``c_v = Q / sqrt(7 MPa)``. Nothing is fitted; the flows at 7 MPa are then Table 3's.
- The temperature law of c_w, K_w, c_h, ``ln c = a0 + a1 L + a2 L^2`` in log-viscosity
  (:mod:`isu_bench.rig.physics.oil`): 9 numbers under ``calibrated``; under ``physical`` a2 = 0
  everywhere and K_w's a1 = 0 (5 numbers, a1 being the exponents above).
- The valve openings at Table 9's currents (0, 0.5, 0.8, 1.0, 1.2 A): 5 numbers. The 1.5 A
  point, which Table 9 does not print, continues the 1.0-1.2 A slope (floored at half the
  1.2 A opening).

Against Table 9's cells, read off simulated dynamometer cards exactly as :mod:`isu_bench.rig.readoff`
reads a bench's (noise-free runs at the paper's conditions, 10 cycles at 1 kHz, the oil
heating under the bench's temperature control), the calibration minimises the largest
relative deviation (minimax, by SLSQP on the epigraph form, with a small least-squares term
that picks one point of the valley of equally good solutions), from a fixed set of
physically consistent starts, subject to:

- openings falling with current, inside Table 3's range;
- under ``calibrated`` only: every coefficient non-decreasing with temperature over the
  oil's range (the paper: c_c, K_c and c_h "increase with increasing temperature"), and
  each of the three gap flows carrying at least its share of the displaced flow at every
  test point (:data:`MIN_SHARES`), so that each coefficient is identifiable from bench
  data (K_w is identified through ``A_e - K_w``, so it needs the largest share). The
  physical law needs neither: its exponents make every coefficient rise with temperature,
  and it lets a flow be as small as its regime makes it.

Out of sample: ``leave_out_temperature`` (``leave_out_current``) drops one row (column) of
Table 9 from the fit; the twin then predicts it. A dropped current's opening is
interpolated linearly in current between its neighbours (extrapolated from the two nearest
at an end). The constraints above hold at every test point of the program, dropped or not:
they are properties of the model, not of the data.

The card read-off is a closed form at the peak velocity (the damper, plus the seal friction
and the gas spring's loss at mid-stroke, which the read-off counts in) plus a correction
for what the closed form leaves out (the oil's heating, the read-off's fit): the correction
is measured on full simulations and the minimax problem solved again until it settles.
"""

from __future__ import annotations

import json
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from isu_bench.rig import paper
from isu_bench.rig.errors import IsuError, UnitFileError
from isu_bench.rig.model import Isu
from isu_bench.rig.physics import oil, valve, vane_damper
from isu_bench.rig.programs import simulate
from isu_bench.rig.readoff import mid_stroke_force
from isu_bench.rig.programs.damping import damping_plan
from isu_bench.rig.unit import BASE_UNIT, DEFAULT_UNIT, unit_from_bytes

LAWS = ("calibrated", "physical")
PHYSICAL_UNIT = DEFAULT_UNIT.with_name("yang2016-physical.toml")
UNIT_OF_LAW = {"calibrated": DEFAULT_UNIT, "physical": PHYSICAL_UNIT}
SCALES = {"c_w": 1e-10, "K_w": 1e-3, "c_h": 1e-7}  # typical magnitudes, for conditioning
NAMES = ("c_w", "K_w", "c_h")
MIN_OPENING_MM = 0.1
MIN_SHARES = {"c_w": 0.05, "K_w": 0.15, "c_h": 0.05}
TIE_BREAK = 1e-3  # weight of the least-squares term that makes the minimax optimum unique
# Starts of the minimax search: shares of the displaced flow (c_w, K_w, c_h) at the middle
# cell of Table 9 (80 C, 0.8 A); the valve takes the rest. Each start is a physically
# consistent unit that matches Table 9's middle row exactly with the law's start shape.
START_SHARES = ((0.3, 0.2, 0.2), (0.5, 0.2, 0.1), (0.2, 0.2, 0.3), (0.4, 0.3, 0.1), (0.3, 0.15, 0.3),
                (0.5, 0.15, 0.2), (0.2, 0.3, 0.2), (0.4, 0.15, 0.15))
# under the physical law K_w starts at its least Couette drag (share None)
PHYSICAL_START_SHARES = ((0.05, None, 0.1), (0.1, None, 0.2), (0.15, None, 0.3), (0.2, None, 0.2),
                         (0.05, None, 0.4), (0.3, None, 0.1))
# The physical law: bounds of a0, a1, a2 for each coefficient (None: free within the search's
# range); a bound (x, x) fixes the value. Exponents: see the module notes.
LAMINAR_EXPONENT = (0.9, 1.1)
ORIFICE_EXPONENT = (0.0, 0.08)
COUETTE_GAP_M = (5e-6, 200e-6)
CALIBRATION_CYCLES = 10
CALIBRATION_RATE_HZ = 1000.0


@dataclass(frozen=True)
class Calibration:
    """Result of :func:`calibrate`.

    Attributes
    ----------
    law : str
        ``"calibrated"`` or ``"physical"``.
    temperatures : numpy.ndarray
        Table 9's temperatures [C] (the coefficient table's rows).
    currents : numpy.ndarray
        Table 9's currents [A].
    coefficients : dict
        name -> values at those temperatures (SI).
    laws : dict
        name -> (a0, a1, a2) of ``ln(c / scale) = a0 + a1 L + a2 L^2`` (scales: :data:`SCALES`).
    valve_openings, valve_coefficients : numpy.ndarray
        The valve table [m], [m^3/(s Pa^0.5)].
    map_currents, map_openings : numpy.ndarray
        The current-to-opening map [A], [m].
    forces : numpy.ndarray
        Simulated read-off at Table 9's cells [kN], shape (n_T, n_i), the held-out ones included.
    paper_forces : numpy.ndarray
        Table 9 [kN].
    used : numpy.ndarray
        Which cells the calibration was fitted to (bool, shape (n_T, n_i)).
    """

    law: str
    temperatures: np.ndarray
    currents: np.ndarray
    coefficients: dict
    laws: dict
    valve_openings: np.ndarray
    valve_coefficients: np.ndarray
    map_currents: np.ndarray
    map_openings: np.ndarray
    forces: np.ndarray
    paper_forces: np.ndarray
    used: np.ndarray = field(repr=False)

    @property
    def deviation(self) -> np.ndarray:
        """Relative deviation from Table 9 per cell [-]."""
        return self.forces / self.paper_forces - 1.0

    @property
    def in_sample(self) -> float:
        """Largest |deviation| over the cells fitted [-]."""
        return float(np.max(np.abs(self.deviation[self.used])))

    @property
    def held_out(self) -> float | None:
        """Largest |deviation| over the cells left out [-], None when none were."""
        return float(np.max(np.abs(self.deviation[~self.used]))) if np.any(~self.used) else None


def valve_table() -> tuple[np.ndarray, np.ndarray]:
    """Table 3's openings [m] and c_v of Eq. (38) from its printed flows [m^3/(s Pa^0.5)]."""
    t3 = paper.table3()
    flow = t3["flow_l_min"].to_numpy(float) / 60e3
    return t3["opening_mm"].to_numpy(float) * 1e-3, valve.coefficient_from_flow(flow, paper.TABLE3_DP)


def extend_map(currents, openings, max_current):
    """Append the max-current point: the last segment's slope continued, floored at half the last opening."""
    slope = (openings[-1] - openings[-2]) / (currents[-1] - currents[-2])
    last = max(openings[-1] + slope * (max_current - currents[-1]), 0.5 * openings[-1])
    return np.r_[currents, max_current], np.r_[openings, last]


def _column(unit: str, values) -> str:
    return "{ unit = " + json.dumps(unit) + ", values = [" + ", ".join(repr(float(v)) for v in values) + "] }"


def unit_text(base_text: str, cal_tables: dict) -> str:
    """The complete unit file: the base's text (renamed when the tables say so) with the calibrated tables appended."""
    t = cal_tables
    text = base_text.rstrip("\n")
    if t.get("name"):
        text = _set_top_level(text, "name", t["name"])
        text = _set_top_level(text, "title", t["title"])
    lines = [
        text,
        "",
        "# ---- written by `isu rig calibrate` (rig/calibrate.py) from the base above and the paper's Tables 3 and 9 ----",
        "",
        "[damper.coefficients]",
        f"source = {json.dumps(t['coefficients_source'])}",
        f"temperature = {_column('C', t['temperatures'])}",
        f"c_w = {_column('m^3/(s Pa)', t['c_w'])}",
        f"K_w = {_column('m^2', t['K_w'])}",
        f"c_h = {_column('m^3/(s Pa^0.5)', t['c_h'])}",
        "",
        "[valve.flow_table]",
        f"source = {json.dumps(t['valve_source'])}",
        f"opening = {_column('mm', np.asarray(t['valve_openings']) * 1e3)}",
        f"c_v = {_column('m^3/(s Pa^0.5)', t['valve_coefficients'])}",
        "",
        "[valve.current_map]",
        f"source = {json.dumps(t['map_source'])}",
        f"current = {_column('A', t['map_currents'])}",
        f"opening = {_column('mm', np.asarray(t['map_openings']) * 1e3)}",
        "",
    ]
    return "\n".join(lines)


def _set_top_level(text: str, key: str, value: str) -> str:
    """Replace a top-level ``key = "..."`` line of a TOML text (before its first table)."""
    head, sep, rest = text.partition("\n[")
    new, n = re.subn(rf"^{key} = .*$", f"{key} = {json.dumps(value)}", head, count=1, flags=re.M)
    if n != 1:
        raise UnitFileError(f"the base unit has no top-level {key} to rename")
    return new + sep + rest


@dataclass(frozen=True)
class _Law:
    """Which law coefficients are fitted and within what; whether the identifiability constraints apply."""

    name: str
    bounds: tuple  # 9 (lo, hi) pairs: a0, a1, a2 for c_w, K_w, c_h
    constrained: bool  # share floors and monotone laws (the calibrated law)
    starts: tuple
    start_slopes: tuple  # a1 of c_w, K_w, c_h at the starts


def _law(name: str, unit) -> _Law:
    if name == "calibrated":
        return _Law(name, ((-15.0, 15.0), (-5.0, 5.0), (-5.0, 5.0)) * 3, True, START_SHARES, (0.0, 0.0, 0.0))
    d = unit.damper
    k_lo, k_hi = (float(np.log(vane_damper.couette_coefficient(
        h, vane_height=d.vane_height, outer_diameter=d.outer_diameter, inner_diameter=d.inner_diameter,
        arm_radius=d.arm_radius) / SCALES["K_w"])) for h in COUETTE_GAP_M)
    bounds = ((-15.0, 15.0), LAMINAR_EXPONENT, (0.0, 0.0),
              (k_lo, k_hi), (0.0, 0.0), (0.0, 0.0),
              (-15.0, 15.0), ORIFICE_EXPONENT, (0.0, 0.0))
    return _Law(name, bounds, False, PHYSICAL_START_SHARES, (1.0, 0.0, 0.0))


class _Problem:
    """The closed-form read-off of Table 9's cells and the calibration's constraints.

    The full parameter vector p holds the 9 law coefficients and the 5 openings [mm]; the
    search moves only its free entries (a bound (x, x) or a dropped current's opening is
    not free).
    """

    def __init__(self, isu: Isu, temperatures, currents, target, *, law: _Law, used, min_share, amplitude, frequency,
                 precharge_main, precharge_sub):
        u = isu.unit
        self.isu = isu
        self.law = law
        self.target = target
        self.used = used
        self.temperatures = temperatures
        self.currents = currents
        self.area = isu.damper_area
        self.lever = float(isu.damper_lever(0.0))
        self.peak_speed = 2 * np.pi * frequency * amplitude  # wheel speed at mid-stroke
        self.arm_speed = self.lever * self.peak_speed
        # what the mid-stroke read-off counts in besides the damper: the odd passive forces at f = 0
        # (the friction at the elastic pressure: the loss pressure's effect on it cancels between the passes)
        charges = dict(precharge_main=precharge_main, precharge_sub=precharge_sub)
        p_mid = float(isu.spring(0.0, **charges, m=isu.polytropic_index(frequency)).p_main)
        loss = isu.spring_loss(0.0, self.peak_speed, **charges, frequency=frequency)
        self.passive = float(isu.friction(self.peak_speed, f=0.0, pressure=p_mid)) + float(loss.wheel_force)
        self.oil = dict(nu40=u.oil.nu40, nu100=u.oil.nu100, reference_temperature=u.damper.law_reference_temperature)
        self.L = oil.log_fluidity(temperatures, **self.oil)
        self.L_ends = oil.log_fluidity(np.array([u.oil.min_temperature, u.oil.max_temperature]), **self.oil)
        self.valve_openings, self.valve_coefficients = valve_table()
        self.min_share = min_share
        self.correction = np.zeros_like(target)
        dropped = np.flatnonzero(~np.any(used, axis=0))
        self.dropped_column = int(dropped[0]) if dropped.size else None
        lo, hi = np.array(self.bounds()).T
        self.free = lo < hi
        if self.dropped_column is not None:
            self.free[9 + self.dropped_column] = False

    # --- the parameter vector ----------------------------------------------------------
    def bounds(self):
        opening = [(MIN_OPENING_MM, float(self.valve_openings[-1] * 1e3))] * 5
        return list(self.law.bounds) + opening

    def full(self, z, template):
        """The full vector from the free entries z (a dropped current's opening interpolated)."""
        p = np.array(template, dtype=float)
        p[self.free] = z
        if self.dropped_column is not None:
            p[9 + self.dropped_column] = self._interpolated_opening(p[9:14])
        return p

    def _interpolated_opening(self, openings_mm):
        k, i = self.dropped_column, self.currents
        keep = [j for j in range(len(i)) if j != k]
        if 0 < k < len(i) - 1:
            value = np.interp(i[k], i[keep], openings_mm[keep])
        else:
            near = keep[:2] if k == 0 else keep[-2:]
            slope = (openings_mm[near[1]] - openings_mm[near[0]]) / (i[near[1]] - i[near[0]])
            value = openings_mm[near[0]] + slope * (i[k] - i[near[0]])
        lo, hi = self.bounds()[9]
        return float(np.clip(value, lo, hi))

    def start(self, shares, *, row=None, column=None):
        """A start with the law's start shape and the given flow shares that matches one used Table 9 row exactly.

        The coefficients carry the shares at the middle cell of that row; the openings are
        those at which the valve passes the rest of the flow at each current of the row.
        """
        rows = np.flatnonzero(np.any(self.used, axis=1))
        cols = np.flatnonzero(np.any(self.used, axis=0))
        row = int(rows[np.argmin(np.abs(rows - len(self.temperatures) // 2))]) if row is None else row
        column = int(cols[np.argmin(np.abs(cols - len(self.currents) // 2))]) if column is None else column
        displaced = self.area * self.arm_speed
        dp = (self.target[row] * 1e3 - self.passive) / (self.area * self.lever)  # Eq. (42) inverted
        s_w, s_k, s_h = shares
        lo, hi = np.array(self.bounds()).T
        c_w = s_w * displaced / dp[column]
        K_w = s_k * self.area if s_k is not None else SCALES["K_w"] * np.exp(lo[3])
        c_h = s_h * displaced / np.sqrt(dp[column])
        c_v = np.maximum((displaced - c_w * dp - K_w * self.arm_speed - c_h * np.sqrt(dp)) / np.sqrt(dp), 0.0)
        grid = np.linspace(self.valve_openings[0], self.valve_openings[-1], 4001)
        c_v_grid = valve.flow_coefficient(grid, openings=self.valve_openings, coefficients=self.valve_coefficients)
        openings = np.interp(c_v, c_v_grid, grid) * 1e3
        p = []
        for c, n, slope in zip((c_w, K_w, c_h), NAMES, self.law.start_slopes):
            p += [np.log(c / SCALES[n]) - slope * self.L[row], slope, 0.0]
        return np.clip(np.r_[p, openings], lo, hi)

    def unpack(self, p):
        laws = {n: p[3 * k : 3 * k + 3] for k, n in enumerate(NAMES)}
        coeffs = {n: SCALES[n] * np.exp(np.polynomial.polynomial.polyval(self.L, laws[n])) for n in NAMES}
        return laws, coeffs, p[9:14] * 1e-3

    # --- the closed form and its constraints ---------------------------------------------
    def closed_form(self, p):
        _, c, openings = self.unpack(p)
        c_v = valve.flow_coefficient(openings, openings=self.valve_openings, coefficients=self.valve_coefficients)
        dp = vane_damper.pressure_drop(
            self.arm_speed, area=self.area, c_w=c["c_w"][:, None], K_w=c["K_w"][:, None], c_h=c["c_h"][:, None],
            c_v=c_v[None, :],
        )
        force = vane_damper.damper_force(dp, area=self.area) * self.lever + self.passive
        displaced = self.area * self.arm_speed
        shares = np.stack(
            [
                c["c_w"][:, None] * dp / displaced,
                np.broadcast_to(c["K_w"][:, None] * self.arm_speed / displaced, dp.shape),
                c["c_h"][:, None] * np.sqrt(np.abs(dp)) / displaced,
            ]
        )
        return force / 1e3, shares

    def errors(self, p):
        """Relative deviation of the corrected closed form at the cells fitted [-]."""
        force, _ = self.closed_form(p)
        return ((force + self.correction) / self.target - 1.0)[self.used]

    def outputs(self, p):
        """What the constraints bound, stacked: errors at the cells fitted, opening steps, and under
        ``calibrated`` the flow shares less their floors and the laws' slopes at the oil's range ends."""
        force, shares = self.closed_form(p)
        parts = [((force + self.correction) / self.target - 1.0)[self.used], -np.diff(p[9:14])]
        if self.law.constrained:
            parts.append((shares - self.min_share).ravel())
            parts.append(np.concatenate([p[3 * k + 1] + 2 * p[3 * k + 2] * self.L_ends for k in range(3)]))
        return np.concatenate(parts)

    def feasible(self, p, tol=1e-7) -> bool:
        return bool(np.all(self.outputs(p)[int(self.used.sum()):] >= -tol))

    def worst(self, p) -> float:
        return float(np.max(np.abs(self.errors(p))))

    def minimax(self, p0):
        """The largest |deviation| minimised (epigraph form), ties broken by a small least-squares term.

        The cells that do not set the largest deviation leave a valley of equally good
        solutions; the term ``TIE_BREAK * sum(e^2)`` picks its least-squares point, so the
        calibration has one answer whatever the start. The objective and every constraint
        share one forward-difference Jacobian of :meth:`outputs` per point.
        """
        template = np.array(p0, dtype=float)
        n_err = int(self.used.sum())
        z0 = template[self.free]
        bounds = [b for b, free in zip(self.bounds(), self.free) if free]
        upper = np.array([hi for _, hi in bounds])
        cache = {}

        def linearised(zt):
            key = zt.tobytes()
            if key not in cache:
                z = zt[:-1]
                g0 = self.outputs(self.full(z, template))
                steps = np.sqrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(z))
                steps = np.where(z + steps > upper, -steps, steps)  # step back from an upper bound
                J = np.empty((g0.size, z.size))
                for i, h in enumerate(steps):
                    dz = z.copy()
                    dz[i] += h
                    J[:, i] = (self.outputs(self.full(dz, template)) - g0) / (dz[i] - z[i])
                cache.clear()
                cache[key] = (g0, J)
            return cache[key]

        def objective(zt):
            e = linearised(zt)[0][:n_err]
            return zt[-1] + TIE_BREAK * float(e @ e)

        def objective_gradient(zt):
            g0, J = linearised(zt)
            return np.r_[2.0 * TIE_BREAK * g0[:n_err] @ J[:n_err], 1.0]

        def constraint(zt):
            g0 = linearised(zt)[0]
            return np.r_[zt[-1] - g0[:n_err], zt[-1] + g0[:n_err], g0[n_err:]]

        def constraint_jacobian(zt):
            _, J = linearised(zt)
            ones, rest = np.ones((n_err, 1)), np.zeros((J.shape[0] - n_err, 1))
            return np.block([[-J[:n_err], ones], [J[:n_err], ones], [J[n_err:], rest]])

        res = minimize(
            objective,
            np.r_[z0, self.worst(self.full(z0, template))],
            jac=objective_gradient,
            method="SLSQP",
            bounds=bounds + [(0.0, 1.0)],
            constraints=[{"type": "ineq", "fun": constraint, "jac": constraint_jacobian}],
            options={"maxiter": 3000, "ftol": 1e-15},
        )
        return self.full(res.x[:-1], template)


def _cell_mask(temperatures, currents, *, leave_out_temperature, leave_out_current) -> np.ndarray:
    used = np.ones((len(temperatures), len(currents)), dtype=bool)
    if leave_out_temperature is not None:
        hit = np.flatnonzero(np.isclose(temperatures, leave_out_temperature))
        if not hit.size:
            raise IsuError(f"--leave-out-temperature-c: {leave_out_temperature:g} C is not a row of Table 9; "
                           f"valid: {', '.join(f'{t:g}' for t in temperatures)}")
        used[hit[0], :] = False
    if leave_out_current is not None:
        hit = np.flatnonzero(np.isclose(currents, leave_out_current))
        if not hit.size:
            raise IsuError(f"--leave-out-current-a: {leave_out_current:g} A is not a column of Table 9; "
                           f"valid: {', '.join(f'{i:g}' for i in currents)}")
        used[:, hit[0]] = False
    return used


def calibrate(base: Path = BASE_UNIT, *, law="calibrated", leave_out_temperature=None, leave_out_current=None,
              starts=None, min_shares=None, max_iterations=6, progress=None):
    """Calibrate the damper coefficients and the current map to Table 9 (see the module notes).

    Parameters
    ----------
    base : Path
        The base unit file (everything but the calibrated tables).
    law : {"calibrated", "physical"}, keyword-only
        The coefficients' temperature law (see the module notes).
    leave_out_temperature : float, optional
        A Table 9 temperature [C] whose row is left out of the fit (validation).
    leave_out_current : float, optional
        A Table 9 current [A] whose column is left out of the fit (validation).
    starts : int, keyword-only
        How many of the law's starts to search from (default: all).
    min_shares : dict, keyword-only
        Under ``calibrated``: least share of the displaced flow each gap flow carries at every
        test point (default :data:`MIN_SHARES`).
    progress : callable, optional
        Called with a message after each stage.

    Returns
    -------
    tuple of (Calibration, str)
        The result and the complete unit file's text.
    """
    if law not in LAWS:
        raise IsuError(f"--law: {law!r} is not one of {', '.join(LAWS)}")
    say = progress or (lambda msg: None)
    base = Path(base)
    try:
        base_text = base.read_text(encoding="utf-8")
        raw = tomllib.loads(base_text)
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UnitFileError(f"{base}: cannot read the base unit ({exc})") from None
    for section, key in (("damper", "coefficients"), ("valve", "flow_table"), ("valve", "current_map")):
        if key in raw.get(section, {}):
            raise UnitFileError(f"{base}: [{section}.{key}] is what the calibration writes; remove it from the base")

    temperatures, currents, target = paper.table9_grid()
    used = _cell_mask(temperatures, currents, leave_out_temperature=leave_out_temperature,
                      leave_out_current=leave_out_current)
    openings_table, c_v_table = valve_table()
    tc = paper.test_conditions()["damping"]
    amplitude, frequency = tc["amplitude_mm"] * 1e-3, tc["frequency_Hz"]
    plan = damping_plan(temperatures=temperatures, currents=currents, cycles=CALIBRATION_CYCLES)
    try:
        max_current = float(raw["valve"]["max_current"]["value"])
    except (KeyError, TypeError):
        raise UnitFileError(f"{base}: [valve.max_current] missing (the calibration needs it)") from None

    # the closed form needs only the geometry, friction, spring and oil, which the calibration does not change
    geometry = Isu(_provisional_unit(base_text, temperatures, currents, max_current))
    spec = _law(law, geometry.unit)
    shares = {**MIN_SHARES, **(min_shares or {})}
    problem = _Problem(geometry, temperatures, currents, target, law=spec, used=used,
                       min_share=np.array([shares[n] for n in NAMES])[:, None, None], amplitude=amplitude,
                       frequency=frequency, precharge_main=plan[0].precharge_main_MPa * 1e6,
                       precharge_sub=plan[0].precharge_sub_MPa * 1e6)
    names = _names(raw, law, temperatures, currents, used)

    def tables(p):
        _, coeffs, openings = problem.unpack(p)
        map_currents, map_openings = extend_map(currents, openings, max_current)
        return {
            "temperatures": temperatures,
            **{n: coeffs[n] for n in NAMES},
            "valve_openings": openings_table,
            "valve_coefficients": c_v_table,
            "map_currents": map_currents,
            "map_openings": map_openings,
            **names,
            "coefficients_source": _coefficients_source(law, problem.unpack(p)[0], names["held_out_text"]),
            "valve_source": "Table 3's flows at 7 MPa under Eq. (38): c_v = Q / sqrt(7 MPa) (the printed c_v column is Q/dp)",
            "map_source": (
                f"calibrated to Table 9 by `isu rig calibrate --law {law}` at 0-1.2 A{names['held_out_text']}; the 1.5 A "
                "point continues the 1.0-1.2 A slope (Table 9 has no 1.5 A column)"
            ),
        }

    def build(p):
        text = unit_text(base_text, tables(p))
        return unit_from_bytes(text.encode(), DEFAULT_UNIT), text

    best = None
    for shares_at_start in spec.starts[: len(spec.starts) if starts is None else starts]:
        p = problem.minimax(problem.start(shares_at_start))
        if not problem.feasible(p):
            continue
        worst = problem.worst(p)
        if best is None or worst < best[0]:
            best = (worst, p)
    if best is None:
        raise RuntimeError("calibration found no feasible start; widen the bounds or lower min_shares")
    p = best[1]
    say(f"closed-form minimax ({law}): largest deviation {best[0] * 100:.3f} % over {int(used.sum())} cells")

    for iteration in range(max_iterations):
        unit, text = build(p)
        forces = _read_off(Isu(unit), plan, temperatures, currents, frequency)
        closed, _ = problem.closed_form(p)
        new_correction = forces - closed
        change = float(np.max(np.abs(new_correction - problem.correction)))
        problem.correction = new_correction
        say(f"iteration {iteration + 1}: simulated read-off deviates at most "
            f"{np.max(np.abs(forces / target - 1)[used]) * 100:.3f} % over the cells fitted, correction moved {change * 1e3:.2f} N")
        if change < 1e-4:  # kN: a tenth of a newton
            break
        p = problem.minimax(p)
    unit, text = build(p)
    forces = _read_off(Isu(unit), plan, temperatures, currents, frequency)
    t = tables(p)
    result = Calibration(
        law=law,
        temperatures=temperatures,
        currents=currents,
        coefficients={n: t[n] for n in NAMES},
        laws={n: tuple(float(a) for a in v) for n, v in problem.unpack(p)[0].items()},
        valve_openings=openings_table,
        valve_coefficients=c_v_table,
        map_currents=t["map_currents"],
        map_openings=t["map_openings"],
        forces=forces,
        paper_forces=target,
        used=used,
    )
    return result, text


def _names(raw, law, temperatures, currents, used) -> dict:
    """The output unit's name and title, and the held-out cells in words."""
    name, title = str(raw.get("name", "unit")), str(raw.get("title", ""))
    held = []
    rows = [t for t, row in zip(temperatures, used) if not row.any()]
    cols = [i for i, col in zip(currents, used.T) if not col.any()]
    held += [f"{t:g} C row" for t in rows] + [f"{i:g} A column" for i in cols]
    suffix = ("-physical" if law == "physical" else "") + "".join(f"-without-{t:g}C" for t in rows) + "".join(
        f"-without-{i:g}A" for i in cols)
    if not suffix:
        return {"name": None, "title": None, "held_out_text": ""}
    what = "flow-regime (physical) coefficient laws" if law == "physical" else "calibrated coefficient laws"
    note = f"; Table 9's {' and '.join(held)} left out of the fit (validation)" if held else ""
    return {"name": name + suffix, "title": f"{title}; {what}{note}", "held_out_text": note.replace("; ", ", ", 1)}


def _coefficients_source(law: str, laws: dict, held_out_text: str) -> str:
    if law == "calibrated":
        return ("calibrated to Table 9 by `isu rig calibrate` (rig/calibrate.py): minimax over Table 9's cells read "
                f"off simulated cards{held_out_text}; values lie on the law of rig/physics/oil.py")
    exponent = {n: float(laws[n][1]) for n in NAMES}
    return (
        f"calibrated to Table 9 by `isu rig calibrate --law physical` (rig/calibrate.py): minimax over Table 9's cells "
        f"read off simulated cards{held_out_text}, each coefficient on the law of its flow regime: c_w laminar, "
        f"c_w ~ nu^-{exponent['c_w']:.4f} (exponent bounded to {LAMINAR_EXPONENT[0]:g}-{LAMINAR_EXPONENT[1]:g}); K_w "
        f"Couette drag, independent of viscosity (bounded by gaps of {COUETTE_GAP_M[0] * 1e6:g}-{COUETTE_GAP_M[1] * 1e6:g} "
        f"um); c_h orifice, c_h ~ nu^-{exponent['c_h']:.4f} (exponent bounded to {ORIFICE_EXPONENT[0]:g}-"
        f"{ORIFICE_EXPONENT[1]:g}, a Reynolds-dependent discharge coefficient); no share floors"
    )


def differences(expected_text: str, actual_text: str, *, rtol=1e-6) -> list[str]:
    """Where two unit files differ: every value compared with a relative tolerance (optimiser round-off)."""
    out = []

    def walk(a, b, key):
        if isinstance(a, dict) and isinstance(b, dict):
            for k in sorted(set(a) | set(b)):
                if k not in a or k not in b:
                    out.append(f"{key}{k}: present in one file only")
                else:
                    walk(a[k], b[k], f"{key}{k}.")
        elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
            for i, (x, y) in enumerate(zip(a, b)):
                walk(x, y, f"{key}[{i}].")
        elif isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
            if not np.isclose(a, b, rtol=rtol, atol=0.0):
                out.append(f"{key.rstrip('.')}: {a!r} != {b!r}")
        elif a != b:
            out.append(f"{key.rstrip('.')}: {a!r} != {b!r}")

    walk(tomllib.loads(expected_text), tomllib.loads(actual_text), "")
    return out


def _provisional_unit(base_text, temperatures, currents, max_current):
    openings_table, c_v_table = valve_table()
    map_currents, map_openings = extend_map(currents, np.linspace(3e-3, 1e-3, len(currents)), max_current)
    tables = {
        "temperatures": temperatures,
        **{n: np.full(len(temperatures), SCALES[n]) for n in NAMES},
        "valve_openings": openings_table,
        "valve_coefficients": c_v_table,
        "map_currents": map_currents,
        "map_openings": map_openings,
        "coefficients_source": "provisional",
        "valve_source": "provisional",
        "map_source": "provisional",
    }
    return unit_from_bytes(unit_text(base_text, tables).encode(), DEFAULT_UNIT)


def _read_off(isu, plan, temperatures, currents, frequency) -> np.ndarray:
    """Table 9's cells read off noise-free simulated runs of the plan [kN]."""
    forces = np.empty((len(temperatures), len(currents)))
    for spec in plan:
        run = simulate(isu, spec, rate_hz=CALIBRATION_RATE_HZ, noise=0.0)
        c = run.columns
        reading = mid_stroke_force(c["time_s"], c["stroke_mm"], c["force_kN"], frequency=frequency)
        a = int(np.flatnonzero(np.isclose(temperatures, spec.temperature_C))[0])
        b = int(np.flatnonzero(np.isclose(currents, spec.current_A))[0])
        forces[a, b] = reading.damping_force
    return forces
