"""Calibration of the default unit to the paper's Tables 3 and 9 (``isu rig calibrate``).

Table 9 (measured on the bench) and Table 3 are the anchors the twin is calibrated to
(NOTES.md: the printed Table 4 cannot be honoured together with Table 9).

What is fitted
--------------
- The valve table: c_v of Eq. (38) at Table 3's openings from its printed flows,
  ``c_v = Q / sqrt(7 MPa)``. Nothing is fitted; the flows at 7 MPa are then Table 3's.
- The temperature law of each of c_w, K_w, c_h (``ln c = a0 + a1 L + a2 L^2`` in
  log-viscosity, :mod:`rig.physics.oil`): 9 numbers.
- The valve openings at Table 9's currents (0, 0.5, 0.8, 1.0, 1.2 A): 5 numbers. The 1.5 A
  point, which Table 9 does not print, continues the 1.0-1.2 A slope (floored at half the
  1.2 A opening).

Against the 20 cells of Table 9, read off simulated dynamometer cards exactly as
:mod:`rig.readoff` reads a bench's (noise-free runs at the paper's conditions, 10 cycles at
1 kHz, the oil heating under the bench's temperature control), the calibration minimises
the largest relative deviation (minimax, by SLSQP on the epigraph form, with a small
least-squares term that picks one point of the valley of equally good solutions), from a
fixed set of physically consistent starts (:data:`START_SHARES`), subject to:

- every coefficient non-decreasing with temperature over the oil's range (the paper: c_c,
  K_c and c_h "increase with increasing temperature");
- each of the three gap flows carrying at least its share of the displaced flow at every
  test point (:data:`MIN_SHARES`), so that each coefficient is identifiable from bench
  data: K_w is identified through ``A_e - K_w`` (Eq. (43)), so its relative error is that
  of ``A_e - K_w`` times ``(A_e - K_w) / K_w``, and it needs the largest share;
- openings falling with current, inside Table 3's range.

The card read-off is a closed form at the peak velocity plus a correction for what the
closed form leaves out (the oil's heating, the read-off's fit): the correction is measured
on full simulations and the minimax problem solved again until the correction settles.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from rig import paper
from rig.errors import UnitFileError
from rig.model import Isu
from rig.physics import oil, valve, vane_damper
from rig.runspec import damping_plan
from rig.programs import simulate
from rig.readoff import mid_stroke_force
from rig.unit import BASE_UNIT, DEFAULT_UNIT, unit_from_bytes

SCALES = {"c_w": 1e-10, "K_w": 1e-3, "c_h": 1e-7}  # typical magnitudes, for conditioning
NAMES = ("c_w", "K_w", "c_h")
MIN_OPENING_MM = 0.1
MIN_SHARES = {"c_w": 0.05, "K_w": 0.15, "c_h": 0.05}
TIE_BREAK = 1e-3  # weight of the least-squares term that makes the minimax optimum unique
# Starts of the minimax search: shares of the displaced flow (c_w, K_w, c_h) at the middle
# cell of Table 9 (80 C, 0.8 A); the valve takes the rest. Each start is a physically
# consistent unit that matches Table 9's 80 C row exactly with temperature-flat laws.
START_SHARES = ((0.3, 0.2, 0.2), (0.5, 0.2, 0.1), (0.2, 0.2, 0.3), (0.4, 0.3, 0.1), (0.3, 0.15, 0.3),
                (0.5, 0.15, 0.2), (0.2, 0.3, 0.2), (0.4, 0.15, 0.15))
CALIBRATION_CYCLES = 10
CALIBRATION_RATE_HZ = 1000.0


@dataclass(frozen=True)
class Calibration:
    """Result of :func:`calibrate`.

    Attributes
    ----------
    temperatures : numpy.ndarray
        Table 9's temperatures [C] (the coefficient table's rows).
    coefficients : dict
        name -> values at those temperatures (SI).
    valve_openings, valve_coefficients : numpy.ndarray
        The valve table [m], [m^3/(s Pa^0.5)].
    map_currents, map_openings : numpy.ndarray
        The current-to-opening map [A], [m].
    forces : numpy.ndarray
        Simulated read-off at Table 9's cells [kN], shape (n_T, n_i).
    paper_forces : numpy.ndarray
        Table 9 [kN].
    """

    temperatures: np.ndarray
    coefficients: dict
    valve_openings: np.ndarray
    valve_coefficients: np.ndarray
    map_currents: np.ndarray
    map_openings: np.ndarray
    forces: np.ndarray
    paper_forces: np.ndarray

    @property
    def deviation(self) -> np.ndarray:
        """Relative deviation from Table 9 per cell [-]."""
        return self.forces / self.paper_forces - 1.0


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
    """The complete unit file: the base's text with the calibrated tables appended."""
    t = cal_tables
    lines = [
        base_text.rstrip("\n"),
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


class _Problem:
    """The closed-form read-off of Table 9's cells and the calibration's constraints."""

    def __init__(self, isu: Isu, temperatures, currents, target, *, min_share, amplitude, frequency):
        u = isu.unit
        self.isu = isu
        self.target = target
        self.temperatures = temperatures
        self.currents = currents
        self.area = isu.damper_area
        self.lever = float(isu.damper_lever(0.0))
        self.peak_speed = 2 * np.pi * frequency * amplitude  # wheel speed at mid-stroke
        self.arm_speed = self.lever * self.peak_speed
        self.friction = float(isu.friction(self.peak_speed))
        self.oil = dict(nu40=u.oil.nu40, nu100=u.oil.nu100, reference_temperature=u.damper.law_reference_temperature)
        self.L = oil.log_fluidity(temperatures, **self.oil)
        self.L_ends = oil.log_fluidity(np.array([u.oil.min_temperature, u.oil.max_temperature]), **self.oil)
        self.valve_openings, self.valve_coefficients = valve_table()
        self.min_share = min_share
        self.correction = np.zeros_like(target)

    def start(self, shares, *, row=None, column=None):
        """A start with flat laws and the given flow shares that matches one Table 9 row exactly.

        The coefficients carry the shares at the middle cell; the openings are those at which
        the valve passes the rest of the flow at each current of that row.
        """
        row = len(self.temperatures) // 2 if row is None else row
        column = len(self.currents) // 2 if column is None else column
        displaced = self.area * self.arm_speed
        dp = (self.target[row] * 1e3 - self.friction) / (self.area * self.lever)  # Eq. (42) inverted
        s_w, s_k, s_h = shares
        c_w = s_w * displaced / dp[column]
        K_w = s_k * self.area
        c_h = s_h * displaced / np.sqrt(dp[column])
        c_v = (displaced - c_w * dp - K_w * self.arm_speed - c_h * np.sqrt(dp)) / np.sqrt(dp)
        grid = np.linspace(self.valve_openings[0], self.valve_openings[-1], 4001)
        c_v_grid = valve.flow_coefficient(grid, openings=self.valve_openings, coefficients=self.valve_coefficients)
        openings = np.interp(c_v, c_v_grid, grid) * 1e3
        levels = [np.log(c / SCALES[n]) for c, n in zip((c_w, K_w, c_h), NAMES)]
        lo, hi = np.array(self.bounds()).T
        return np.clip(np.r_[levels[0], 0, 0, levels[1], 0, 0, levels[2], 0, 0, openings], lo, hi)

    def unpack(self, p):
        laws = {n: p[3 * k : 3 * k + 3] for k, n in enumerate(NAMES)}
        coeffs = {n: SCALES[n] * np.exp(np.polynomial.polynomial.polyval(self.L, laws[n])) for n in NAMES}
        return laws, coeffs, p[9:14] * 1e-3

    def closed_form(self, p):
        _, c, openings = self.unpack(p)
        c_v = valve.flow_coefficient(openings, openings=self.valve_openings, coefficients=self.valve_coefficients)
        dp = vane_damper.pressure_drop(
            self.arm_speed, area=self.area, c_w=c["c_w"][:, None], K_w=c["K_w"][:, None], c_h=c["c_h"][:, None],
            c_v=c_v[None, :],
        )
        force = vane_damper.damper_force(dp, area=self.area) * self.lever + self.friction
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
        force, _ = self.closed_form(p)
        return ((force + self.correction) / self.target - 1.0).ravel()

    def constraints(self):
        def slopes(p):
            return np.concatenate([p[3 * k + 1] + 2 * p[3 * k + 2] * self.L_ends for k in range(3)])

        return [
            {"type": "ineq", "fun": lambda z: z[-1] - self.errors(z[:-1])},
            {"type": "ineq", "fun": lambda z: z[-1] + self.errors(z[:-1])},
            {"type": "ineq", "fun": lambda z: -np.diff(z[9:14])},
            {"type": "ineq", "fun": lambda z: (self.closed_form(z[:-1])[1] - self.min_share).ravel()},
            {"type": "ineq", "fun": lambda z: slopes(z[:-1])},
        ]

    def bounds(self):
        law = [(-15.0, 15.0), (-5.0, 5.0), (-5.0, 5.0)] * 3
        opening = [(MIN_OPENING_MM, float(self.valve_openings[-1] * 1e3))] * 5
        return law + opening

    def feasible(self, p, tol=1e-7) -> bool:
        return all(np.all(c["fun"](np.r_[p, 1.0]) >= -tol) for c in self.constraints()[2:])

    def minimax(self, p0):
        """The largest |deviation| minimised (epigraph form), ties broken by a small least-squares term.

        The cells that do not set the largest deviation leave a valley of equally good
        solutions; the term ``TIE_BREAK * sum(e^2)`` picks its least-squares point, so the
        calibration has one answer whatever the start.
        """
        t0 = float(np.max(np.abs(self.errors(p0))))
        res = minimize(
            lambda z: z[-1] + TIE_BREAK * float(np.sum(self.errors(z[:-1]) ** 2)),
            np.r_[p0, t0],
            method="SLSQP",
            bounds=self.bounds() + [(0.0, 1.0)],
            constraints=self.constraints(),
            options={"maxiter": 3000, "ftol": 1e-15},
        )
        return res.x[:-1]


def calibrate(base: Path = BASE_UNIT, *, starts=len(START_SHARES), min_shares=None, max_iterations=6, progress=None):
    """Calibrate the damper coefficients and the current map to Table 9 (see the module notes).

    Parameters
    ----------
    base : Path
        The base unit file (everything but the calibrated tables).
    starts : int, keyword-only
        How many of :data:`START_SHARES` to start the minimax search from.
    min_shares : dict, keyword-only
        Least share of the displaced flow each gap flow carries at every test point
        (default :data:`MIN_SHARES`).
    progress : callable, optional
        Called with a message after each stage.

    Returns
    -------
    tuple of (Calibration, str)
        The result and the complete unit file's text.
    """
    say = progress or (lambda msg: None)
    base = Path(base)
    try:
        base_text = base.read_text(encoding="utf-8")
        raw = tomllib.loads(base_text)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise UnitFileError(f"{base}: cannot read the base unit ({exc})") from None
    for section, key in (("damper", "coefficients"), ("valve", "flow_table"), ("valve", "current_map")):
        if key in raw.get(section, {}):
            raise UnitFileError(f"{base}: [{section}.{key}] is what the calibration writes; remove it from the base")

    temperatures, currents, target = paper.table9_grid()
    openings_table, c_v_table = valve_table()
    tc = paper.test_conditions()["damping"]
    amplitude, frequency = tc["amplitude_mm"] * 1e-3, tc["frequency_Hz"]
    max_current = float(raw["valve"]["max_current"]["value"])

    def tables(p, problem):
        laws, coeffs, openings = problem.unpack(p)
        map_currents, map_openings = extend_map(currents, openings, max_current)
        return {
            "temperatures": temperatures,
            **{n: coeffs[n] for n in NAMES},
            "valve_openings": openings_table,
            "valve_coefficients": c_v_table,
            "map_currents": map_currents,
            "map_openings": map_openings,
            "coefficients_source": (
                "calibrated to Table 9 by `isu rig calibrate` (rig/calibrate.py): minimax over Table 9's cells read "
                "off simulated cards; values lie on the law of rig/physics/oil.py"
            ),
            "valve_source": "Table 3's flows at 7 MPa under Eq. (38): c_v = Q / sqrt(7 MPa) (the printed c_v column is Q/dp)",
            "map_source": (
                "calibrated to Table 9 by `isu rig calibrate` at 0-1.2 A; the 1.5 A point continues the 1.0-1.2 A slope "
                "(Table 9 has no 1.5 A column)"
            ),
        }

    def build(p, problem):
        text = unit_text(base_text, tables(p, problem))
        return unit_from_bytes(text.encode(), DEFAULT_UNIT), text

    # the closed form needs only the geometry, friction and oil, which the calibration does not change
    geometry = Isu(_provisional_unit(base_text, temperatures, currents, max_current))
    shares = {**MIN_SHARES, **(min_shares or {})}
    problem = _Problem(geometry, temperatures, currents, target, min_share=np.array([shares[n] for n in NAMES])[:, None, None],
                       amplitude=amplitude, frequency=frequency)

    best = None
    for shares_at_start in START_SHARES[:starts]:
        p = problem.minimax(problem.start(shares_at_start))
        if not problem.feasible(p):
            continue
        worst = float(np.max(np.abs(problem.errors(p))))
        if best is None or worst < best[0]:
            best = (worst, p)
    if best is None:
        raise RuntimeError("calibration found no feasible start; widen the bounds or lower min_shares")
    p = best[1]
    say(f"closed-form minimax: largest deviation {best[0] * 100:.3f} %")

    plan = damping_plan(temperatures=temperatures, currents=currents, cycles=CALIBRATION_CYCLES)
    for iteration in range(max_iterations):
        unit, text = build(p, problem)
        forces = _read_off(Isu(unit), plan, temperatures, currents, frequency)
        closed, _ = problem.closed_form(p)
        new_correction = forces - closed
        change = float(np.max(np.abs(new_correction - problem.correction)))
        problem.correction = new_correction
        say(f"iteration {iteration + 1}: simulated read-off deviates at most {np.max(np.abs(forces / target - 1)) * 100:.3f} %,"
            f" correction moved {change * 1e3:.2f} N")
        if change < 1e-4:  # kN: a tenth of a newton
            break
        p = problem.minimax(p)
    unit, text = build(p, problem)
    forces = _read_off(Isu(unit), plan, temperatures, currents, frequency)
    t = tables(p, problem)
    result = Calibration(
        temperatures=temperatures,
        coefficients={n: t[n] for n in NAMES},
        valve_openings=openings_table,
        valve_coefficients=c_v_table,
        map_currents=t["map_currents"],
        map_openings=t["map_openings"],
        forces=forces,
        paper_forces=target,
    )
    return result, text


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
