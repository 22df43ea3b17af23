"""``isu-vane``: the ISU vane damper's coefficients per oil temperature from damping runs, Eq. (43).

Model of one sample (wheel travel f, wheel speed v, arm-end speed ds/dt = lever(f) v)::

    F_target = lever(f) A_e dp(ds/dt; c_w[T], K_w[T], c_h[T], c_v[i]) + (F_c + mu_p L(f, p)) tanh(v / v_s) + F_0

with ``dp`` from :func:`isu_bench.rig.physics.vane_damper.pressure_drop` (the twin's own closed form
of Eq. (43), called here with casadi symbols) and ``F_target`` the measured force minus the
spring and the stops (:mod:`isu_bench.identify.models.separation`), ``L(f, p)`` the seal friction's load
per unit of its pressure coefficient (the twin's load law at the gas pressure p,
:func:`isu_bench.identify.models.separation.load_basis`). Per temperature bin T: c_w, K_w, c_h; shared:
the seal friction's preload F_c and pressure coefficient mu_p, and a constant offset F_0;
fixed: c_v per control current i, from the valve
characteristic (valve runs, or the unit's valve table) through the unit's current-to-
opening map, its uncertainty passed on to the estimates.

Identifiability (docs/identification.md): ``(A_e - K_w)``, c_w and ``c_h + c_v`` share one scale the
damping force cannot see; the absolute c_v pins it, and at least two currents per
temperature are needed so that c_h and the scale do not trade off. The estimator refuses
otherwise. K_w is seen only through ``A_e - K_w``, so its relative error is that of
``A_e - K_w`` times ``(A_e - K_w) / K_w``.

F_0 is the load cell's zero, bounded to :data:`LOAD_CELL_ZERO` of the largest force: the ISU's
force at rest is its gas spring's, which the separation models, so an offset free to take any
value would hide a wrong spring (a conventional damper's force with an ISU's 24 kN spring taken
out); bounded, such a fit is left worse than a constant, and the adequacy gate refuses it.

Start values: the seal friction from a linear fit at low wheel speed (``F = (F_c + mu_p L)
tanh(v/v_s) + a v + b v|v|``), then, per temperature, the flow balance of Eq. (43), which is linear in
(c_w, K_w, c_h) once dp = F / (lever A_e), ds/dt and c_v are known (samples above a fifth
of the peak speed, where dp is well above the noise).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from isu_bench.identify.choices import FRICTION_MODES, TEMPERATURE_BIN_K
from isu_bench.identify.core.least_squares import ParameterSpec, Segment, Solution, least_squares
from isu_bench.identify.core.problem import CHUNK, Structure
from isu_bench.identify.errors import IdentifiabilityError
from isu_bench.identify.io.binning import Piece, group, measured_temperature, pieces_of
from isu_bench.identify.models import registry
from isu_bench.identify.models.registry import Model, ParameterInfo
from isu_bench.identify.models.separation import Separated, UnitSpring, load_basis, load_ratio, pressure_warnings, separate
from isu_bench.identify.models.valve import C_V_UNIT, ValveCharacteristic
from isu_bench.identify.models.vane_summary import damper_section
from isu_bench.rig.model import Isu
from isu_bench.rig.physics import vane_damper
from isu_bench.rig.unit import Unit

NAME = "isu-vane"  # the registry's name of this module's MODEL
HAC_MIN_LAGS = 20  # Newey-West lags at the least; twice the speed filter's window when longer
LOCAL = ("c_w", "K_w", "c_h", "F_c", "mu_p", "F_0", "c_v")
LOAD_CELL_ZERO = 0.05  # |F_0| at most this share of the largest force: a load cell's zero, never a spring
PARAMETERS = (
    ParameterInfo("c_w", "m^3/(s Pa)", "laminar gap coefficient, Eq. (39)", 0.0, np.inf, ("temperature",)),
    ParameterInfo("K_w", "m^2", "shear (Couette) flow coefficient, Eq. (39); below A_e", 0.0, np.inf, ("temperature",)),
    ParameterInfo("c_h", C_V_UNIT, "throttle orifice coefficient, Eq. (40)", 0.0, np.inf, ("temperature",)),
    ParameterInfo("F_c", "N", "seal friction's preload (its Coulomb force at zero load) at the wheel", 0.0, np.inf),
    ParameterInfo("mu_p", "1", "seal friction's pressure coefficient (the side load's held at the unit's ratio to it)",
                  0.0, np.inf),
    ParameterInfo("F_0", "N", f"constant offset: the load cell's zero, within {LOAD_CELL_ZERO:.0%} of the largest force"),
    ParameterInfo("c_v", C_V_UNIT, "valve coefficient of Eq. (38) per control current (held fixed)", 0.0, np.inf,
                  ("current",)),
)
INFO = {p.symbol: p for p in PARAMETERS}


def damper_residual(p, d, c):
    """Measured damping-plus-friction force minus the model's [N] (numpy or casadi)."""
    dp = vane_damper.pressure_drop(d["arm_speed"], area=c["area"], c_w=p["c_w"], K_w=p["K_w"], c_h=p["c_h"], c_v=p["c_v"])
    friction = p["F_c"] * d["friction"] + p["mu_p"] * d["load"]
    return d["target"] - (vane_damper.damper_force(dp, area=c["area"]) * d["lever"] + friction + p["F_0"])


def damper_structure(area: float) -> Structure:
    return Structure("damper", LOCAL, ("arm_speed", "lever", "target", "friction", "load"), (("area", float(area)),),
                     damper_residual)


@dataclass(frozen=True, eq=False)
class DamperProblemData:
    """Everything the damper fit set up, for the fit's summaries (and the benchmark)."""

    unit: Unit
    structure: Structure
    specs: tuple
    segments: tuple
    pieces: tuple  # Piece per segment
    separated: dict  # record path -> Separated
    bins: tuple  # (nominal, [Piece]) per temperature bin
    currents: tuple  # control currents [A]
    openings: np.ndarray
    c_v: np.ndarray
    c_v_covariance: np.ndarray
    characteristic: ValveCharacteristic
    fixed_covariance: np.ndarray
    friction: str
    notes: tuple
    temperature_bin: float
    mid_load: float  # the friction's load per unit of mu_p at mid-stroke, at the runs' gas pressure there [N]
    mid_loss: float  # the spring's loss at mid-stroke per unit of wheel speed, taken out with the spring [N/(m/s)]
    model: str = NAME  # the registry's name of the model (this module's MODEL)


@dataclass(frozen=True, eq=False)
class DamperFit:
    """Result of :meth:`DamperEstimator.fit`: the solution and the set-up it came from."""

    solution: Solution
    setup: DamperProblemData
    notes: tuple = field(default=())

    scale: str = ""  # what pinned the scale of the coefficients (fit.json's method section)

    def value(self, symbol: str, temperature: float) -> float:
        return self.solution.estimate(f"{symbol}[{temperature:g}C]").value

    # --- what the fit reads of every damper model's fit (the registry's contract) ---------------
    @property
    def pieces(self) -> tuple:
        return self.setup.pieces

    def measured(self, record) -> np.ndarray:
        """The force the model was fitted to [N]: the measured force with the spring and the stops taken out."""
        return self.setup.separated[record.path].target

    @property
    def warnings(self) -> tuple:
        return tuple(pressure_warnings(self.setup.separated.values()))

    @property
    def method(self) -> dict:
        """fit.json's method entries of the fit: what pinned the scale."""
        return {"scale": self.scale}

    @property
    def friction_text(self) -> str:
        """How the fit treated the seal friction, for a reader."""
        fr = self.setup.unit.friction
        return {
            "fit": ("fitted with the damper: a preload F_c and a part that grows with the main chamber's gas pressure "
                    "(coefficient mu_p, the piston's side load held at the unit's ratio to it), one F_c and one mu_p for "
                    f"every run, smoothed through zero over v_s = {fr.smoothing_speed * 1e3:g} mm/s from the unit"),
            "unit": (f"the unit's seal friction held fixed: F_c = {fr.coulomb_force:g} N and mu_p = "
                     f"{fr.pressure_coefficient:g}, v_s = {fr.smoothing_speed * 1e3:g} mm/s"),
            "none": "not modelled: the seal friction is counted into the damper's force",
        }[self.setup.friction]

    def to_dict(self, *, residual_points: int = 400) -> dict:
        """fit.json's ``damper`` section (plain types): see :mod:`isu_bench.identify.models.vane_summary`."""
        return damper_section(self, residual_points=residual_points)


class DamperEstimator:
    """Fit c_w, K_w, c_h per temperature (and the seal friction) to damping runs.

    Parameters
    ----------
    unit : Unit
        Geometry (A_e, the lever), current-to-opening map, spring, stops, friction's v_s.
    spring : object, optional
        Spring force source (``wheel_force(record)``, ``describe()``); the unit's gas spring
        when omitted (:class:`isu_bench.identify.separation.UnitSpring`).
    friction : {"fit", "unit", "none"}
        Fit the seal friction (its preload F_c and pressure coefficient mu_p), take the unit's, or
        leave friction out.
    temperature_bin : float
        Width of a temperature bin [K].
    min_samples : int
        Smallest piece of a run that forms a bin.
    max_iterations : int
    chunk : int
        Samples per casadi chunk.
    """

    def __init__(self, unit: Unit, *, spring=None, friction: str = "fit", temperature_bin: float = TEMPERATURE_BIN_K,
                 min_samples: int = 200, max_iterations: int = 200, chunk: int = CHUNK,
                 characteristic: ValveCharacteristic | None = None, scale: str = "", separated: dict | None = None):
        if friction not in FRICTION_MODES:
            raise ValueError(f"friction must be one of {', '.join(FRICTION_MODES)}")
        self.unit = unit
        self.spring = spring
        self.friction = friction
        self.temperature_bin = float(temperature_bin)
        self.min_samples = int(min_samples)
        self.max_iterations = int(max_iterations)
        self.chunk = int(chunk)
        self.characteristic = characteristic
        self.scale = scale
        self.separated = separated

    @classmethod
    def from_context(cls, context) -> "DamperEstimator":
        """The estimator a fit's :class:`~isu_bench.identify.models.registry.FitContext` asks for: the valve
        characteristic that pins the scale (:func:`resolve_scale`), the spring and the separated runs."""
        characteristic, scale = resolve_scale(context.cv_source, context.valve_fit, context.unit)
        return cls(context.unit, spring=context.spring, friction=MODEL.friction_for(context.friction),
                   temperature_bin=context.temperature_bin, characteristic=characteristic, scale=scale,
                   separated=context.separated)

    # --- set-up -----------------------------------------------------------------------------
    def setup(self, records, characteristic: ValveCharacteristic, *, separated: dict | None = None) -> DamperProblemData:
        """Separate, bin, check identifiability and build the parameters and segments.

        ``separated``: the records already separated with this estimator's spring (by path), when
        the caller fits other models to them too.
        """
        records = list(records)
        if not records:
            raise IdentifiabilityError("no damping runs to fit")
        for key, what, flag in (("current_A", "control current", "--current-a A"),
                                ("temperature_C", "oil temperature", "--temperature-c C")):
            lacking = [r.path.name for r in records if r.conditions.get(key) is None
                       and not (key == "temperature_C" and "temperature" in r.data)]
            if lacking:
                raise IdentifiabilityError(
                    f"the {NAME} model fits c_w, K_w, c_h per oil temperature with c_v per control current, but "
                    f"{len(lacking)} run(s) state no {what} ({', '.join(lacking[:3])}{', ...' if len(lacking) > 3 else ''}): "
                    f"give {flag}, or fit a damper model that needs neither (--model {_others()} or auto)")
        isu = Isu(self.unit)
        spring = self.spring or UnitSpring(isu)
        if separated is None:
            separated = {r.path: separate(r, isu, spring) for r in records}
        pieces, notes = pieces_of(records, width=self.temperature_bin, min_samples=self.min_samples)
        bins = group(pieces)
        currents = tuple(sorted({round(float(r.conditions["current_A"]), 3) + 0.0 for r in records}))
        openings, c_v, c_v_cov = characteristic.at_currents(self.unit, currents)
        _check_currents(bins, currents, c_v)
        stops = sum(s.stop_samples for s in separated.values())
        if stops:
            notes.append(f"{stops} sample(s) touch a stop; the unit's stop model was subtracted there")
        specs, segments, seg_pieces = self._parameters(bins, separated, currents, c_v, openings, characteristic)
        mid_load = _mid_load(isu, separated)
        mid_loss = float(np.median([spring.centre_loss(r.conditions) for r in records]))
        n = len(specs)
        fixed = np.full((n, n), np.nan)
        if np.any(c_v_cov):  # the unit's table carries no uncertainty: the c_v are then exact
            first_cv = n - len(currents)
            fixed[first_cv:, first_cv:] = c_v_cov
        return DamperProblemData(
            unit=self.unit, structure=damper_structure(self.unit.damper_area), specs=tuple(specs),
            segments=tuple(segments), pieces=tuple(seg_pieces), separated=separated, bins=tuple(bins.items()),
            currents=currents, openings=openings, c_v=c_v, c_v_covariance=c_v_cov, characteristic=characteristic,
            fixed_covariance=fixed, friction=self.friction, notes=tuple(notes), temperature_bin=self.temperature_bin,
            mid_load=mid_load, mid_loss=mid_loss,
        )

    def structure(self) -> Structure:
        return damper_structure(self.unit.damper_area)

    def fit(self, records, characteristic: ValveCharacteristic | None = None, *,
            separated: dict | None = None) -> DamperFit:
        """Fit the damping runs ``records`` with c_v per current from ``characteristic`` (``separated``: :meth:`setup`).

        Either defaults to the one the estimator was built with (:meth:`from_context`).
        """
        characteristic = characteristic or self.characteristic
        if characteristic is None:
            raise ValueError("no valve characteristic: give one, or build the estimator with from_context")
        setup = self.setup(records, characteristic, separated=self.separated if separated is None else separated)
        window = max((s.filter_window for s in setup.separated.values()), default=0)
        solution = least_squares(setup.structure, setup.segments, setup.specs, fixed_covariance=setup.fixed_covariance,
                                 chunk=self.chunk, max_iterations=self.max_iterations,
                                 hac_lags=max(HAC_MIN_LAGS, 2 * window))
        return DamperFit(solution=solution, setup=setup, notes=setup.notes, scale=self.scale)

    def _parameters(self, bins, separated, currents, c_v, openings, characteristic):
        area = self.unit.damper_area
        n_bins = len(bins)
        i_friction, i_load, i_offset = 3 * n_bins, 3 * n_bins + 1, 3 * n_bins + 2
        i_cv = {i: i_friction + 3 + k for k, i in enumerate(currents)}
        cv_of = dict(zip(currents, c_v))
        F_c0, mu0 = self._friction_start(separated)
        specs: list[ParameterSpec] = []
        segments, seg_pieces = [], []
        for b, (nominal, members) in enumerate(bins.items()):
            start, typical = _flow_balance_start(members, separated, cv_of, area, F_c0, mu0)
            labels = (("temperature_C", float(nominal)), ("temperature_measured_C", measured_temperature(members)))
            for k, symbol in enumerate(("c_w", "K_w", "c_h")):
                upper = area * (1 - 1e-9) if symbol == "K_w" else np.inf
                specs.append(ParameterSpec(f"{symbol}[{nominal:g}C]", symbol, INFO[symbol].unit, start[k], INFO[symbol].lower,
                                           min(upper, INFO[symbol].upper), True,
                                           typical[k], labels))
            for p in members:
                s = separated[p.record.path]
                current = round(float(p.record.conditions["current_A"]), 3)
                m = p.mask
                segments.append(Segment(
                    index=(3 * b, 3 * b + 1, 3 * b + 2, i_friction, i_load, i_offset, i_cv[current]),
                    data={"arm_speed": s.arm_speed[m], "lever": s.lever[m], "target": s.target[m],
                          "friction": s.friction_basis[m], "load": s.load_basis[m]},
                ))
                seg_pieces.append(p)
        fr = self.unit.friction
        specs.append(ParameterSpec(
            "F_c", "F_c", INFO["F_c"].unit, F_c0, INFO["F_c"].lower, INFO["F_c"].upper, self.friction == "fit", max(F_c0, fr.coulomb_force, 100.0),
            (("smoothing_speed_m_s", fr.smoothing_speed),),
            {"fit": "fit: the seal friction's preload", "unit": f"the unit's friction.coulomb_force ({self.unit.path.name})",
             "none": "friction left out (counted into the damper)"}[self.friction],
        ))
        typical_load = max(float(np.mean([np.mean(np.abs(s.load_basis)) for s in separated.values()])), 1e-300)
        specs.append(ParameterSpec(
            "mu_p", "mu_p", INFO["mu_p"].unit, mu0, INFO["mu_p"].lower, INFO["mu_p"].upper, self.friction == "fit",
            max(mu0, fr.pressure_coefficient, 0.1 * max(F_c0, 100.0) / typical_load),
            (("side_load_ratio", load_ratio(self.unit)),),
            {"fit": "fit: the seal friction's pressure coefficient, the side load's held at the unit's ratio to it",
             "unit": f"the unit's friction.pressure_coefficient ({self.unit.path.name})",
             "none": "friction left out (counted into the damper)"}[self.friction],
        ))
        target = np.concatenate([s.target for s in separated.values()])
        bound = LOAD_CELL_ZERO * float(np.max(np.abs(target)))
        start = float(np.clip(np.mean(target), -0.5 * bound, 0.5 * bound))
        specs.append(ParameterSpec("F_0", "F_0", INFO["F_0"].unit, start, -bound, bound, True, max(bound, 1.0), (),
                                   f"fit: a load cell's zero, within {LOAD_CELL_ZERO:.0%} of the largest force"))
        for i, o in zip(currents, openings):
            specs.append(ParameterSpec(f"c_v[{i:.2f}A]", "c_v", INFO["c_v"].unit, float(cv_of[i]), INFO["c_v"].lower,
                                       INFO["c_v"].upper, False,
                                       max(float(cv_of[i]), 1e-12), (("current_A", i), ("opening_mm", float(o * 1e3))),
                                       f"{characteristic.source} through the unit's current-to-opening map"))
        return specs, segments, seg_pieces

    def _friction_start(self, separated) -> tuple[float, float]:
        """(F_c, mu_p) to start from: the unit's, none, or a linear fit at low wheel speed."""
        fr = self.unit.friction
        if self.friction == "unit":
            return float(fr.coulomb_force), float(fr.pressure_coefficient)
        if self.friction == "none":
            return 0.0, 0.0
        rows, ys = [], []
        for s in separated.values():
            v = s.wheel_speed
            slow = np.abs(v) < 0.05 * np.max(np.abs(v))
            rows.append(np.column_stack([s.friction_basis[slow], s.load_basis[slow], v[slow], v[slow] * np.abs(v[slow])]))
            ys.append(s.target[slow])
        X, y = np.vstack(rows), np.concatenate(ys)
        if len(y) < 4:
            return 0.0, float(fr.pressure_coefficient)
        norm = np.maximum(np.max(np.abs(X), axis=0), 1e-300)
        coef = np.linalg.lstsq(X / norm, y, rcond=None)[0] / norm
        return max(float(coef[0]), 0.0), max(float(coef[1]), 0.0)


def _others() -> str:
    """The damper models a run without a current or an oil temperature can be fitted with (the registry's)."""
    return ", ".join(n for n in registry.names("damper") if not registry.get(n).needs_unit)


def _check_currents(bins, currents, c_v) -> None:
    cv_of = dict(zip(currents, c_v))
    for nominal, members in bins.items():
        mine = sorted({round(float(p.record.conditions["current_A"]), 3) for p in members})
        values = np.array([cv_of[i] for i in mine])
        distinct = np.unique(np.round(values / max(float(np.max(np.abs(values))), 1e-300), 9))
        if len(mine) < 2 or len(distinct) < 2:
            files = ", ".join(sorted({p.record.path.name for p in members})[:3])
            raise IdentifiabilityError(
                f"temperature {nominal:g} C: runs at {len(mine)} control current(s) only ({', '.join(f'{i:g} A' for i in mine)}: "
                f"{files}); with one valve setting c_h and the common scale of (A_e - K_w), c_w and c_h + c_v trade off "
                f"(docs/identification.md), so at least two currents per temperature are needed"
            )


def _mid_load(isu: Isu, separated: dict) -> float:
    """The friction's load per unit of mu_p at mid-stroke, at the gas pressure the runs have there [N]."""
    near = [s.pressure[np.abs(s.record.data["stroke"]) <= 0.05 * max(float(np.max(np.abs(s.record.data["stroke"]))), 1e-9)]
            for s in separated.values()]
    pressure = float(np.median(np.concatenate(near))) if any(n.size for n in near) else 0.0
    return float(load_basis(isu, np.array([0.0]), np.array([pressure]), 1.0)[0])


def _flow_balance_start(members: list[Piece], separated: dict, cv_of: dict, area: float, F_c0: float, mu0: float = 0.0):
    """Linear least squares on Eq. (43) for (c_w, K_w, c_h) of one temperature bin."""
    rows, rhs = [], []
    q_max, dp_max = 0.0, 0.0
    for p in members:
        s: Separated = separated[p.record.path]
        m = p.mask & (np.abs(s.wheel_speed) > 0.2 * np.max(np.abs(s.wheel_speed)))
        dp = (s.target[m] - F_c0 * s.friction_basis[m] - mu0 * s.load_basis[m]) / (s.lever[m] * area)
        ds = s.arm_speed[m]
        u = np.sign(dp) * np.sqrt(np.abs(dp))
        c_v = cv_of[round(float(p.record.conditions["current_A"]), 3)]
        rows.append(np.column_stack([dp, ds, u]))
        rhs.append(area * ds - c_v * u)
        q_max = max(q_max, float(np.max(np.abs(area * ds), initial=0.0)))
        dp_max = max(dp_max, float(np.max(np.abs(dp), initial=0.0)))
    X, y = np.vstack(rows), np.concatenate(rhs)
    dp_max = max(dp_max, 1.0)
    typical = np.array([q_max / dp_max, 0.1 * area, q_max / np.sqrt(dp_max)])
    coef = np.linalg.lstsq(X * typical, y, rcond=None)[0] * typical if len(y) >= 3 else typical.copy()
    floor = 1e-3 * typical
    start = np.array([
        max(coef[0], floor[0]),
        min(max(coef[1], floor[1]), 0.999 * area),
        max(coef[2], floor[2]),
    ])
    return start, np.maximum(np.abs(start), typical * 1e-2)


def resolve_scale(source: str, valve_fit, unit: Unit) -> tuple[ValveCharacteristic, str]:
    """The valve characteristic that pins the damper's scale (``--cv-source``), and a sentence saying which."""
    why = ("from damping runs alone (A_e - K_w), c_w and c_h + c_v are known only up to one common factor "
           "(docs/identification.md); an absolute c_v pins it")
    if source == "none":
        raise IdentifiabilityError(
            f"nothing pins the damper's scale (--cv-source none): {why}. Give valve runs (c_v against opening, "
            f"Table 3) or use the unit's valve table (--cv-source unit)"
        )
    if source == "valve-runs" and valve_fit is None:
        raise IdentifiabilityError(
            f"nothing pins the damper's scale: --cv-source valve-runs but there are no valve runs among the inputs; {why}"
        )
    if source in ("valve-runs", "auto") and valve_fit is not None:
        ch = valve_fit.characteristic()
    else:
        ch = ValveCharacteristic.from_unit(unit)
    text = (f"c_v per control current from {ch.detail}, through the unit's current-to-opening map "
            f"(valve.current_map of {unit.path.name}: {unit.valve.current_map.source})")
    return ch, text


MODEL = Model(
    name=NAME,
    kind="damper",
    title="ISU vane damper: laminar gaps, shear flow and throttle orifices in parallel with the valve",
    description=(
        "The vane damper of the in-arm suspension unit as the paper models it (Eq. 43). The oil the vane displaces "
        "flows through the laminar gaps around the vane (coefficient c_w), is carried along by the vane's motion (the "
        "shear flow, K_w), and passes the throttle orifices (c_h) and the proportional valve (c_v) in parallel; the "
        "pressure difference this takes, times the vane's effective area and the linkage's lever, is the damping force "
        "at the wheel. c_w, K_w and c_h are fitted per oil temperature. The valve's c_v per control current comes from "
        "the valve's characteristic through the unit's current-to-opening map and is held fixed: the damping force "
        "alone cannot tell the common scale of the coefficients, and the valve's absolute c_v pins it. The seal "
        "friction is fitted with the damper, and a constant offset takes the load cell's zero. The gas spring and the "
        "stops are taken out of the measured force before the fit."
    ),
    equation="Eq. (43) in its total-flow form, A_e ds/dt = c_w dp + K_w ds/dt + (c_h + c_v) sgn(dp) sqrt|dp|, plus "
             "seal friction (F_c + mu_p L(f, p)) tanh(v/v_s) and a constant F_0",
    parameters=PARAMETERS,
    estimator=DamperEstimator,
    summary=damper_section,
    needs_unit=True,
    friction_modes=FRICTION_MODES,
)
