"""``valve``: the proportional valve's coefficient c_v against opening (Eq. (38), Table 3) from flow runs.

Each sample of a valve run is a flow Q at a pressure difference dp and an opening x; the
residual is ``Q - c_v(x) sgn(dp) sqrt(|dp|)`` (:func:`isu_bench.rig.physics.valve.valve_flow`, the
twin's own function). :class:`ValveEstimator` fits

- c_v per opening, pooled over every temperature: the valve characteristic that pins the
  damper's scale (:class:`ValveCharacteristic`);
- when the runs cover several oil temperatures, c_v per opening *and* temperature, and a
  chi-square test of the paper's claim of "no temperature derating": per opening, the
  per-temperature values against the pooled one in units of their standard errors.

:class:`ValveCharacteristic` gives c_v at any opening by the same monotone interpolation
the twin uses (:func:`isu_bench.rig.physics.valve.flow_coefficient`), with the covariance carried
through it (linearised), or from the unit's valve table (no uncertainty) when there are no
valve runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import special as _special

from isu_bench.identify.choices import TEMPERATURE_BIN_K
from isu_bench.identify.core.least_squares import ParameterSpec, Segment, Solution, least_squares
from isu_bench.identify.core.problem import Structure
from isu_bench.identify.core.stats import fit_statistics
from isu_bench.identify.errors import IdentifiabilityError
from isu_bench.identify.io.binning import group, measured_temperature, pieces_of
from isu_bench.identify.models.registry import Model, ParameterInfo
from isu_bench.rig.physics import valve
from isu_bench.rig.unit import Unit, valve_opening

OPENING_RESOLUTION = 1e-6  # m: openings closer than this are one opening
C_V_UNIT = "m^3/(s Pa^0.5)"


def _valve_residual(p, d, c):
    return d["flow"] - valve.valve_flow(d["dp"], c_v=p["c_v"])


VALVE = Structure("valve", ("c_v",), ("dp", "flow"), (), _valve_residual)


@dataclass(frozen=True, eq=False)
class ValveCharacteristic:
    """c_v against opening: nodes, their covariance, and where they come from.

    Attributes
    ----------
    openings : numpy.ndarray
        Node openings [m], increasing.
    c_v : numpy.ndarray
        c_v at the nodes [m^3/(s Pa^0.5)].
    covariance : numpy.ndarray
        Covariance of the nodes (zeros for the unit's table).
    source : str
        ``"valve runs"`` or ``"unit valve table"``.
    detail : str
        What exactly, for fit.json.
    """

    openings: np.ndarray
    c_v: np.ndarray
    covariance: np.ndarray
    source: str
    detail: str

    @classmethod
    def from_unit(cls, unit: Unit) -> "ValveCharacteristic":
        t = unit.valve.flow_table
        n = len(t.opening)
        return cls(
            openings=np.asarray(t.opening, float), c_v=np.asarray(t.c_v, float), covariance=np.zeros((n, n)),
            source="unit valve table",
            detail=f"the unit's valve table (valve.flow_table of {unit.path.name}: {t.source})",
        )

    def at(self, openings) -> tuple[np.ndarray, np.ndarray]:
        """c_v at openings [m] and its covariance, through the monotone interpolation of the nodes."""
        openings = np.asarray(openings, dtype=float)
        lo, hi = self.openings[0], self.openings[-1]
        outside = (openings < lo - 1e-12) | (openings > hi + 1e-12)
        if outside.any():
            raise IdentifiabilityError(
                f"the valve characteristic ({self.source}) covers openings {lo * 1e3:g} to {hi * 1e3:g} mm, but the "
                f"currents need {openings.min() * 1e3:.4g} to {openings.max() * 1e3:.4g} mm; give valve runs over that range"
            )
        values = self._interpolate(self.c_v, openings)
        G = np.zeros((openings.size, self.c_v.size))
        if np.any(self.covariance):
            for j in range(self.c_v.size):
                h = 1e-6 * max(abs(self.c_v[j]), np.max(np.abs(self.c_v)) * 1e-3)
                up, down = self.c_v.copy(), self.c_v.copy()
                up[j] += h
                down[j] -= h
                G[:, j] = (self._interpolate(up, openings) - self._interpolate(down, openings)) / (2 * h)
        return values, G @ self.covariance @ G.T

    def _interpolate(self, nodes, openings):
        return valve.flow_coefficient(np.clip(openings, self.openings[0], self.openings[-1]),
                                      openings=self.openings, coefficients=nodes)

    def at_currents(self, unit: Unit, currents) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Openings (through the unit's current-to-opening map), c_v and covariance at control currents."""
        openings = np.asarray(valve_opening(unit, np.asarray(currents, dtype=float)), dtype=float)
        values, cov = self.at(openings)
        return openings, values, cov


@dataclass(frozen=True, eq=False)
class ValveFit:
    """Result of :meth:`ValveEstimator.fit`.

    Attributes
    ----------
    pooled : Solution
        c_v per opening over all temperatures.
    openings : numpy.ndarray
        The openings fitted [m].
    per_temperature : Solution or None
        c_v per opening and temperature (None with one temperature).
    temperatures : list of dict
        Per temperature bin: nominal and measured temperature, runs.
    derating : dict or None
        The "no temperature derating" test.
    statistics : dict
        Of the pooled fit, on the flow [m^3/s].
    files : list of str
    """

    pooled: Solution
    openings: np.ndarray
    per_temperature: Solution | None
    temperatures: list
    derating: dict | None
    statistics: dict
    files: list
    notes: list = field(default_factory=list)

    def characteristic(self) -> ValveCharacteristic:
        cov = np.nan_to_num(self.pooled.uncertainty.covariance, nan=0.0)
        values = np.array([e.value for e in self.pooled.estimates])
        return ValveCharacteristic(
            openings=self.openings, c_v=values, covariance=cov, source="valve runs",
            detail=f"c_v against opening fitted to {len(self.files)} valve run(s) ({', '.join(self.files[:4])}"
                   f"{', ...' if len(self.files) > 4 else ''})",
        )

    def to_dict(self) -> dict:
        return {
            "files": list(self.files),
            "openings_mm": [float(o * 1e3) for o in self.openings],
            "temperatures": self.temperatures,
            "parameters": [e.name for e in self.pooled.estimates],
            "parameters_per_temperature": [] if self.per_temperature is None else [e.name for e in self.per_temperature.estimates],
            "statistics": self.statistics,
            "solver": self.pooled.report.to_dict(),
            "derating": self.derating,
            "identifiability": self.pooled.identifiability_dict(),
            "notes": list(self.notes),
        }


class ValveEstimator:
    """Fit c_v per opening (and per temperature) to valve flow runs.

    Parameters
    ----------
    temperature_bin : float
        Width of the temperature bins [K] (see :mod:`isu_bench.identify.io.binning`).
    min_samples : int
        Smallest number of samples a temperature bin or opening must hold.
    """

    def __init__(self, *, temperature_bin: float = TEMPERATURE_BIN_K, min_samples: int = 20):
        self.temperature_bin = float(temperature_bin)
        self.min_samples = int(min_samples)

    @classmethod
    def from_context(cls, context) -> "ValveEstimator":
        """The estimator a fit's :class:`~isu_bench.identify.models.registry.FitContext` asks for."""
        return cls(temperature_bin=context.temperature_bin)

    def fit(self, records) -> ValveFit:
        records = list(records)
        if not records:
            raise IdentifiabilityError("no valve runs to fit")
        pieces, notes = pieces_of(records, width=self.temperature_bin, min_samples=self.min_samples)
        bins = group(pieces)
        all_openings = np.concatenate([_rounded(p.record.data["opening"][p.mask]) for p in pieces])
        openings = np.unique(all_openings)
        # one segment per piece and opening
        cells = []
        for t_index, (nominal, members) in enumerate(bins.items()):
            for p in members:
                o = _rounded(p.record.data["opening"])
                for j, x in enumerate(openings):
                    m = p.mask & (o == x)
                    if m.any():
                        cells.append((t_index, j, p.record.data["dp"][m], p.record.data["flow"][m]))
        pooled = self._solve(cells, openings, [(None, j) for j in range(len(openings))], [c[1] for c in cells])
        per_T, derating = None, None
        if len(bins) > 1:
            temps = list(bins)
            present = sorted({(t, j) for t, j, _, _ in cells})
            position = {key: k for k, key in enumerate(present)}
            per_T = self._solve(cells, openings, [(temps[t], j) for t, j in present],
                                [position[(c[0], c[1])] for c in cells])
            derating = _derating_test(pooled, per_T, present, openings, temps)
        y = np.concatenate([c[3] for c in cells])
        stats_ = fit_statistics(y, np.concatenate(pooled.residuals), pooled.n_estimated)
        temperatures = [
            {"temperature_C": float(T), "temperature_measured_C": measured_temperature(m),
             "runs": sorted({p.record.path.name for p in m})}
            for T, m in bins.items()
        ]
        return ValveFit(pooled=pooled, openings=openings, per_temperature=per_T, temperatures=temperatures,
                        derating=derating, statistics=stats_, files=sorted({r.path.name for r in records}), notes=notes)

    def _solve(self, cells, openings, keys, param_of) -> Solution:
        """One c_v per key (temperature or None, opening index); cell k feeds parameter param_of[k]."""
        specs = []
        for k, (T, j) in enumerate(keys):
            mine = [c for c, p in zip(cells, param_of) if p == k]
            start = valve_start(np.concatenate([c[2] for c in mine]), np.concatenate([c[3] for c in mine]))
            x = openings[j]
            name = f"c_v[{x * 1e3:.3f}mm]" if T is None else f"c_v[{x * 1e3:.3f}mm,{T:g}C]"
            labels = (("opening_mm", round(float(x * 1e3), 6)),) + (() if T is None else (("temperature_C", float(T)),))
            specs.append(ParameterSpec(name, "c_v", C_V_UNIT, start, 0.0, np.inf, True, max(start, 1e-9), labels))
        segments = [Segment(index=(p,), data={"dp": c[2], "flow": c[3]}) for c, p in zip(cells, param_of)]
        return least_squares(VALVE, segments, specs)


def valve_start(dp, flow) -> float:
    """c_v to start from: the flow's least-squares fit through the origin on sgn(dp) sqrt|dp| [m^3/(s Pa^0.5)]."""
    u = valve.valve_flow(np.asarray(dp, dtype=float), c_v=1.0)
    q = np.asarray(flow, dtype=float)
    return max(float(u @ q / (u @ u)), 0.0) if u @ u > 0 else 0.0


def valve_section(fit: "ValveFit") -> dict:
    """fit.json's ``valve`` section of a valve fit."""
    return {"source": "valve runs", **fit.to_dict()}


def _rounded(openings):
    return np.round(np.asarray(openings, dtype=float) / OPENING_RESOLUTION) * OPENING_RESOLUTION


def _derating_test(pooled: Solution, per_T: Solution, present, openings, temps) -> dict:
    rows, p_values = [], []
    for j, x in enumerate(openings):
        ref = pooled.estimates[j]
        mine = [(temps[t], per_T.estimates[k]) for k, (t, jj) in enumerate(present) if jj == j]
        usable = [(T, e) for T, e in mine if e.stderr]
        if len(usable) < 2 or ref.value <= 0 or ref.stderr is None:
            rows.append({"opening_mm": float(x * 1e3), "temperatures_C": [float(T) for T, _ in mine], "tested": False,
                         "reason": "c_v is 0 or has no standard error at this opening" if mine else "one temperature"})
            continue
        z = np.array([(e.value - ref.value) / e.stderr for _, e in usable])
        chi2 = float(z @ z)
        dof = len(usable) - 1
        p = float(_special.chdtrc(dof, chi2))
        p_values.append(p)
        rows.append({
            "opening_mm": float(x * 1e3), "temperatures_C": [float(T) for T, _ in usable], "tested": True,
            "chi2": chi2, "dof": dof, "p_value": p,
            "max_deviation_pct": float(100 * max(abs(e.value / ref.value - 1) for _, e in usable)),
        })
    n = len(p_values)
    significant = [r["opening_mm"] for r in rows if r.get("tested") and r["p_value"] < 0.05 / max(n, 1)]
    verdict = (
        "consistent with no temperature derating (no opening differs at 5 %, Bonferroni over openings)"
        if not significant else f"temperature derating at opening(s) {', '.join(f'{o:g} mm' for o in significant)}"
    )
    return {"openings": rows, "tests": n, "significant_openings_mm": significant, "verdict": verdict,
            "text": "per opening: chi-square of the per-temperature c_v against the pooled one, in standard errors"}


MODEL = Model(
    name="valve",
    kind="valve",
    title="proportional valve: c_v against opening, pooled over oil temperatures and per temperature",
    description=(
        "The proportional valve on a flow bench: at each opening the flow is the valve coefficient c_v times the "
        "square root of the pressure difference (Eq. 38). One c_v per opening is fitted to every oil temperature "
        "together, the valve characteristic that pins the damper's scale; where the runs cover several temperatures, "
        "one per opening and temperature too, and a test of whether the flow changes with temperature."
    ),
    equation="Eq. (38), Q = c_v sgn(dp) sqrt|dp|",
    parameters=(ParameterInfo("c_v", C_V_UNIT, "valve coefficient of Eq. (38) per opening (and oil temperature)", 0.0,
                              np.inf, ("opening", "temperature")),),
    estimator=ValveEstimator,
    summary=valve_section,
)
