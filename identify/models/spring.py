"""``gas-spring``: the two-chamber gas spring from stiffness runs (Fig. 22): gas volumes, m and friction.

Model of one sample (wheel travel f, wheel speed v; the vane damper is decoupled, as in the
paper's stiffness test)::

    F - F_stops(f, v) = (p_e(l(f)) + eta dp_e/dt) A_m dL/df + (F_c[k] + mu_p L(f, p)) tanh(v / v_s)

with l(f) the piston travel from full rebound (:meth:`isu_bench.rig.model.Isu.piston_travel`), dL/df
the motion ratio (the wheel force of Eq. (27) is F_s dL/df, virtual work), and p Eq. (12)
below and Eq. (17) above the transition point of Eq. (10)::

    s = (l - l_f) A_m / A_qz,   p_e = p_f0 (1 - s / h)^-m,   h = h_zf0 (s < 0), h_zf (s >= 0, Eq. (16))

``eta dp_e/dt`` is the gas's loss part, with eta the one m gives through the one-time-constant
law (:func:`isu_bench.identify.models.spring_model.loss_time_of_index`, the unit's gamma), and
``L(f, p)`` the seal friction's load per unit of its pressure coefficient (the twin's load
law, :func:`isu_bench.identify.models.separation.load_basis`, at the ``p_main`` column or, without one,
the unit's spring model).

Parameters, and why so
----------------------
- **Shared by every run**: the gas volumes at pre-charge (full rebound), V_main and V_sub.
  They are the unit's geometry, the same in every run; the paper's heights follow as
  h_main = V_main / A_qz and h_f0 = V_sub / A_qf.
- **Per main pre-charge and frequency** (runs with the same conditions share them): the
  polytropic index m, which is what the excitation frequency changes (and with it the loss),
  and the seal friction's preload F_c, with the load part the half gap between the
  compression and rebound curves (it may change with running time, Section 4.2).
- **Shared**: the seal friction's pressure coefficient mu_p (the side load's held at the
  unit's ratio to it), what the pressure's change along the stroke tells.
- **Derived per run, not fitted**: Eq. (11)'s reference state (p_f0, v_zf0, l_f) from the
  run's pre-charges, the gas volumes and m by the twin's own
  :func:`isu_bench.rig.physics.gas_spring.reference_state` (the gas isothermal at the centre of the
  excitation and polytropic about it); from it h_zf0, h_zf (Eq. (16)) and the wheel travel
  of the transition, with delta-method standard errors (:mod:`isu_bench.identify.models.spring_summary`).

Eq. (11)'s quantities are not fitted per run because a run that never reaches the
transition cannot tell them apart: p_f0, h_zf0 and l_f then lie on one polytrope, and any
point along it draws the same loop. The known pre-charge and the shared gas volume fix the
loop's level (the centre pressure is the pre-charge's Boyle compression), m its slope, F_c
its width; the sub volume and the transition are seen only in runs whose stroke reaches
the transition (the 8.8 and 9.5 MPa runs of the paper's test on the default unit). The fit
says, per run, whether the transition lies inside the stroke; where it does not, the run
holds no information on it and none is reported.

The residual is a :class:`~isu_bench.identify.core.problem.Structure` in Eq. (11)'s local parameters
(p_f0, v_zf0, v_f0, l_f, m, F_c, mu_p), one block per run; the shared parameters reach it through
the reference state (:class:`~isu_bench.identify.core.problem.MappedProblem`, the chain rule through the
twin's function). Friction's speed and its noise are handled as in the damper fit
(:mod:`isu_bench.identify.io.signals`); the first cycle (the fade-in, while the gas settles into its
periodic state) is left out.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import chebyshev

from isu_bench.identify.core.least_squares import ParameterSpec, Segment, Solution, least_squares
from isu_bench.identify.core.problem import CHUNK, MappedProblem, Problem, Structure
from isu_bench.identify.errors import IdentifiabilityError
from isu_bench.identify.io.records import Record
from isu_bench.identify.models.registry import Model, ParameterInfo
from isu_bench.identify.models.separation import NoSpring, load_ratio, separate
from isu_bench.identify.models.spring_model import LOAD_NAME, LOCAL, reference_locals, spring_structure, spring_unit
from isu_bench.identify.models.spring_summary import spring_section
from isu_bench.rig.model import Isu
from isu_bench.rig.unit import Unit

HAC_MIN_LAGS = 1  # Newey-West lags at the least (white residuals need none); else twice the speed filter's window
M_BOUNDS = (0.5, 2.5)  # wide around the physical 1..gamma, so that noise is never clipped
START_DEGREE = 8  # Chebyshev degree of the spring force in the start values' linear fit


@dataclass(frozen=True, eq=False)
class SpringRun:
    """One stiffness run reduced to the model's inputs (arrays over the samples fitted, SI).

    Attributes
    ----------
    record : Record
    group : int
        Index of its (pre-charge, frequency) condition.
    mask : numpy.ndarray
        Samples fitted (after the fade-in cycle).
    travel, ratio : numpy.ndarray
        Piston travel from full rebound [m] and motion ratio dL/df [-] at each sample.
    wheel_speed, friction : numpy.ndarray
        df/dt [m/s] and the friction per newton of Coulomb force [-].
    load, load_unit : numpy.ndarray
        The friction per unit of mu_p [N], and its load alone (without the speed's shape) [N].
    omega : float
        2 pi f of the run [rad/s].
    stops, target : numpy.ndarray
        Stop force taken out [N]; measured force minus it [N].
    velocity_source : str
    velocity_noise : float
    filter_window : int
    stop_samples : int
    """

    record: Record
    group: int
    mask: np.ndarray
    travel: np.ndarray
    ratio: np.ndarray
    wheel_speed: np.ndarray
    friction: np.ndarray
    load: np.ndarray
    load_unit: np.ndarray
    omega: float
    stops: np.ndarray
    target: np.ndarray
    velocity_source: str
    velocity_noise: float
    filter_window: int
    stop_samples: int

    @property
    def stroke(self) -> np.ndarray:
        return self.record.data["stroke"][self.mask]


@dataclass(frozen=True)
class Condition:
    """A (main pre-charge, sub pre-charge, frequency) of the stiffness test, and its label."""

    precharge_main: float  # [Pa]
    precharge_sub: float  # [Pa]
    frequency: float  # [Hz]
    label: str

    def labels(self) -> tuple:
        return (("precharge_main_MPa", self.precharge_main / 1e6), ("precharge_sub_MPa", self.precharge_sub / 1e6),
                ("frequency_Hz", self.frequency))


@dataclass(frozen=True, eq=False)
class SpringSetup:
    """Everything the spring fit set up, for its summaries."""

    unit: Unit
    structure: Structure
    specs: tuple
    runs: tuple  # SpringRun per segment
    conditions: tuple  # Condition per group
    centre_travel: float  # piston travel at the static position [m]
    sub_identifiable: bool
    notes: tuple
    problem: MappedProblem
    hac_lags: tuple

    def index(self, name: str) -> int:
        return [s.name for s in self.specs].index(name)

    def m_name(self, group: int) -> str:
        return f"m[{self.conditions[group].label}]"

    def friction_name(self, group: int) -> str:
        return f"F_c[{self.conditions[group].label}]"

    def static_load(self, group: int) -> float:
        """The friction's load per unit of mu_p at the static position in a condition's runs [N].

        A parabola in stroke through the load of the samples within 5 % of the stroke around the
        static position, at 0: the compression and rebound passes together, so that the loss's
        rise and fall of the pressure between them cancel.
        """
        f, load = [], []
        for r in self.runs:
            if r.group == group:
                near = np.abs(r.stroke) <= 0.05 * max(float(np.max(np.abs(r.stroke))), 1e-9)
                f.append(r.stroke[near])
                load.append(r.load_unit[near])
        f, load = np.concatenate(f), np.concatenate(load)
        if f.size < 3:
            return float(np.median(load)) if load.size else 0.0
        return float(np.polyval(np.polyfit(f, load, 2), 0.0))


@dataclass(frozen=True, eq=False)
class SpringFit:
    """Result of :meth:`SpringEstimator.fit`."""

    solution: Solution
    setup: SpringSetup
    notes: tuple = field(default=())

    @property
    def gas_volumes(self) -> tuple[float, float]:
        x = self.solution.x
        return float(x[0]), float(x[1])

    def identified_unit(self, *, gamma=None, thermal_time_constant=None) -> Unit:
        """The unit with the identified gas volumes (and, when given, polytropic law)."""
        v_main, v_sub = self.gas_volumes
        return spring_unit(self.setup.unit, gas_volume_main=v_main, gas_volume_sub=v_sub, gamma=gamma,
                           thermal_time_constant=thermal_time_constant)

    def to_dict(self, *, law: dict | None = None, loop_points: int = 360) -> dict:
        """fit.json's ``spring`` section (plain types): see :mod:`isu_bench.identify.models.spring_summary`."""
        return spring_section(self, law=law, loop_points=loop_points)


class SpringEstimator:
    """Fit the gas volumes and mu_p (shared), m and F_c per pre-charge and frequency to stiffness runs.

    Parameters
    ----------
    unit : Unit
        Geometry (kinematics, piston and chamber diameters), stops, friction's v_s; its gas
        volumes serve only where nothing in the data determines them (the sub volume when no
        run reaches the transition: then fixed and said so).
    skip_cycles : int
        Cycles left out at the start of each run (1: the fade-in), when at least one
        cycle remains after them.
    max_iterations : int
    chunk : int
    """

    def __init__(self, unit: Unit, *, skip_cycles: int = 1, max_iterations: int = 200, chunk: int = CHUNK):
        self.unit = unit
        self.skip_cycles = int(skip_cycles)
        self.max_iterations = int(max_iterations)
        self.chunk = int(chunk)

    # --- set-up -----------------------------------------------------------------------------
    @classmethod
    def from_context(cls, context) -> "SpringEstimator":
        """The estimator a fit's :class:`~isu_bench.identify.models.registry.FitContext` asks for (every cycle of the
        conditioned runs: conditioning has already dropped the fade-in)."""
        return cls(context.unit, skip_cycles=0)

    def setup(self, records) -> SpringSetup:
        records = list(records)
        if not records:
            raise IdentifiabilityError("no stiffness runs to fit")
        isu = Isu(self.unit)
        conditions, group_of = _conditions(records)
        notes: list[str] = []
        runs = [self._prepare(r, group_of[r.path], isu, notes) for r in records]
        centre = float(isu.piston_travel(0.0))
        structure = spring_structure(self.unit)
        starts = self._starts(runs, conditions, isu, centre, structure)
        v_main0, v_sub0, m0, friction0, load0, sub_seen = starts
        if not sub_seen:
            notes.append(
                "no run reaches the transition point (s = 0 of Eq. (10)) inside its stroke at the start values: the sub "
                "chamber's gas volume is not identifiable from these runs and is held at the unit's "
                f"({v_sub0 * 1e3:.4g} l)"
            )
        specs = self._specs(conditions, v_main0, v_sub0, m0, friction0, load0, sub_seen, runs)
        n_groups = len(conditions)
        segments, maps, lags = [], [], []
        n_local = len(LOCAL)
        for k, run in enumerate(runs):
            segments.append(Segment(index=tuple(range(n_local * k, n_local * (k + 1))),
                                    data=_data(run)))
            cond = conditions[run.group]
            outer = (0, 1, 2 + run.group, 2 + n_groups + run.group, 2 + 2 * n_groups)
            maps.append((outer, _run_map(cond, self.unit.piston_area, centre)))
            lags.append(max(HAC_MIN_LAGS, 2 * run.filter_window))
        inner = Problem(structure, segments, n_local * len(runs), chunk=self.chunk)
        problem = MappedProblem(inner, maps, len(specs), scale=[s.scale for s in specs])
        return SpringSetup(
            unit=self.unit, structure=structure, specs=tuple(specs), runs=tuple(runs), conditions=tuple(conditions),
            centre_travel=centre, sub_identifiable=sub_seen, notes=tuple(notes), problem=problem, hac_lags=tuple(lags),
        )

    def fit(self, records) -> SpringFit:
        """Fit the stiffness runs among ``records``."""
        setup = self.setup(records)
        solution = least_squares(setup.structure, None, setup.specs, problem=setup.problem,
                                 max_iterations=self.max_iterations, hac_lags=list(setup.hac_lags))
        return SpringFit(solution=solution, setup=setup, notes=setup.notes)

    def _prepare(self, record: Record, group: int, isu: Isu, notes: list) -> SpringRun:
        t, f = record.data["time"], record.data["stroke"]
        period = 1.0 / record.conditions["frequency_Hz"]
        mask = t >= t[0] + self.skip_cycles * period
        if t[-1] - t[0] < (self.skip_cycles + 1) * period - 1e-9 or mask.sum() < 50:
            mask = np.ones_like(t, dtype=bool)
            if self.skip_cycles:
                notes.append(f"{record.path.name}: less than {self.skip_cycles + 1} cycles; every sample fitted, the "
                             f"first cycle included")
        sep = separate(record, isu, NoSpring())  # speed, stops, friction and its load as the damper fit has them
        n_stop = int(np.count_nonzero(sep.stops[mask]))
        if n_stop:
            notes.append(f"{record.path.name}: {n_stop} sample(s) touch a stop; the unit's stop model was subtracted there")
        return SpringRun(
            record=record, group=group, mask=mask, travel=np.asarray(isu.piston_travel(f[mask]), dtype=float),
            ratio=np.asarray(isu.motion_ratio(f[mask]), dtype=float), wheel_speed=sep.wheel_speed[mask],
            friction=sep.friction_basis[mask], load=sep.load_basis[mask], load_unit=sep.load[mask],
            omega=2 * np.pi * record.conditions["frequency_Hz"], stops=sep.stops[mask], target=sep.target[mask],
            velocity_source=sep.velocity_source, velocity_noise=sep.velocity_noise, filter_window=sep.filter_window,
            stop_samples=n_stop,
        )

    # --- start values --------------------------------------------------------------------------
    def _starts(self, runs, conditions, isu: Isu, centre: float, structure: Structure):
        """Gas volumes, m and F_c to start from, from the data (see the module notes)."""
        from scipy.optimize import brentq  # here: scipy.optimize is a second of a fit's start

        n_groups = len(conditions)
        level, slope, friction, load = _linear_reading(runs, n_groups)
        area, ratio0 = self.unit.piston_area, float(isu.motion_ratio(0.0))
        v_unit_main, v_unit_sub = isu.gas_volumes()
        lowest = area * max(float(np.max(r.travel)) for r in runs)
        roots = []
        for g, cond in enumerate(conditions):
            pressure = level[g] / (area * ratio0)  # the centre pressure the measured loop says
            if not cond.precharge_main < pressure < cond.precharge_sub:
                continue  # the main gas alone at the centre is what the centre level pins
            def gap(v, g=g, cond=cond):
                u = spring_unit(self.unit, gas_volume_main=v, gas_volume_sub=v_unit_sub)
                return float(Isu(u).spring(0.0, precharge_main=cond.precharge_main, precharge_sub=cond.precharge_sub,
                                           m=1.0).wheel_force) - level[g]
            hi = max(lowest, centre * area) * 1e3
            lo = centre * area * (1 + 1e-9)
            if gap(lo) > 0 > gap(hi):
                roots.append(brentq(gap, lo, hi, xtol=1e-12, rtol=1e-10))
        v_main = float(np.median(roots)) if roots else float(v_unit_main)
        u0 = spring_unit(self.unit, gas_volume_main=v_main)
        m0 = np.empty(n_groups)
        for g, cond in enumerate(conditions):
            k1 = float(Isu(u0).spring_stiffness(0.0, precharge_main=cond.precharge_main,
                                                precharge_sub=cond.precharge_sub, m=1.0))
            m0[g] = np.clip(slope[g] / k1, 0.9, 1.8) if k1 > 0 and np.isfinite(slope[g]) else 1.2
        # the sub volume: a scan over a wide range where some run reaches the transition
        def reaches(v_sub):
            for r in runs:
                cond = conditions[r.group]
                loc = reference_locals((v_main, v_sub, m0[r.group], 0.0, 0.0), precharge_main=cond.precharge_main,
                                       precharge_sub=cond.precharge_sub, piston_area=area, centre_travel=centre)
                if r.travel.min() < loc[3] < r.travel.max():
                    return True
            return False

        grid = v_main * np.logspace(-1.3, 0.7, 41)
        seen = [v for v in grid if reaches(v)]
        if not seen:
            return v_main, float(v_unit_sub), m0, friction, load, False
        costs = [self._cost(runs, conditions, structure, (v_main, v, m0, friction, load), centre) for v in seen]
        return v_main, float(seen[int(np.argmin(costs))]), m0, friction, load, True

    def _cost(self, runs, conditions, structure, start, centre) -> float:
        v_main, v_sub, m0, friction, load = start
        total = 0.0
        for r in runs:
            cond = conditions[r.group]
            loc = reference_locals((v_main, v_sub, m0[r.group], friction[r.group], load), precharge_main=cond.precharge_main,
                                   precharge_sub=cond.precharge_sub, piston_area=self.unit.piston_area,
                                   centre_travel=centre)
            step = max(1, r.travel.size // 2000)
            data = {k: v[::step] for k, v in _data(r).items()}
            res = np.asarray(structure.evaluate(dict(zip(LOCAL, loc)), data), dtype=float)
            total += float(np.nansum(res**2)) * step if np.all(np.isfinite(res)) else np.inf
        return total

    def _specs(self, conditions, v_main0, v_sub0, m0, friction0, load0, sub_seen, runs) -> list[ParameterSpec]:
        fr = self.unit.friction
        specs = [
            ParameterSpec("V_gas_main", "V_main", "m^3", v_main0, 1e-3 * v_main0, np.inf, True, v_main0,
                          (("state", "main chamber gas at pre-charge, full rebound"),)),
            ParameterSpec("V_gas_sub", "V_sub", "m^3", v_sub0, 1e-3 * v_sub0, np.inf, sub_seen, v_sub0,
                          (("state", "sub chamber gas at pre-charge, on its stop"),),
                          "fit" if sub_seen else f"the unit's ({self.unit.path.name}): no run reaches the transition"),
        ]
        for g, cond in enumerate(conditions):
            specs.append(ParameterSpec(f"m[{cond.label}]", "m", "1", float(m0[g]), *M_BOUNDS, True, 1.0, cond.labels()))
        for g, cond in enumerate(conditions):
            specs.append(ParameterSpec(f"F_c[{cond.label}]", "F_c", "N", float(friction0[g]), 0.0, np.inf, True,
                                       max(float(friction0[g]), fr.coulomb_force, 100.0),
                                       (*cond.labels(), ("smoothing_speed_m_s", fr.smoothing_speed))))
        typical = max(float(np.mean([np.mean(np.abs(r.load_unit)) for r in runs])), 1e-300)
        specs.append(ParameterSpec(LOAD_NAME, "mu_p", "1", float(load0), 0.0, np.inf, True,
                                   max(float(load0), fr.pressure_coefficient, 0.1 * max(fr.coulomb_force, 100.0) / typical),
                                   (("side_load_ratio", load_ratio(self.unit)),),
                                   "fit: the seal friction's pressure coefficient, the side load's held at the unit's "
                                   "ratio to it"))
        return specs


def _data(run: SpringRun) -> dict:
    """A run's data columns for the residual (:data:`isu_bench.identify.models.spring_model.DATA`)."""
    return {"travel": run.travel, "ratio": run.ratio, "speed": run.wheel_speed,
            "omega": np.full(run.travel.size, run.omega), "friction": run.friction, "load": run.load,
            "target": run.target}


def _run_map(cond: Condition, piston_area: float, centre: float):
    def local_of(theta_run):
        return reference_locals(theta_run, precharge_main=cond.precharge_main, precharge_sub=cond.precharge_sub,
                                piston_area=piston_area, centre_travel=centre)
    return local_of


def _conditions(records) -> tuple[list[Condition], dict]:
    """The (pre-charge, frequency) conditions of the runs, in order, and each run's."""
    keys = {}
    for r in records:
        c = r.conditions
        key = (round(c["precharge_main_MPa"], 6), round(c["precharge_sub_MPa"], 6), float(f"{c['frequency_Hz']:.4g}"))
        keys.setdefault(key, []).append(r)
    subs = {k[1] for k in keys}
    ordered = sorted(keys)
    conditions, group_of = [], {}
    for g, key in enumerate(ordered):
        pm, ps, freq = key
        members = keys[key]
        frequency = float(np.mean([r.conditions["frequency_Hz"] for r in members]))
        label = f"{pm:g}MPa,{freq:g}Hz" + (f",sub {ps:g}MPa" if len(subs) > 1 else "")
        conditions.append(Condition(pm * 1e6, ps * 1e6, frequency, label))
        for r in members:
            group_of[r.path] = g
    return conditions, group_of


def _linear_reading(runs, n_groups):
    """Per condition: spring force and its slope at the static position [N, N/m], and F_c [N]; and mu_p.

    Linear least squares of the target on a Chebyshev polynomial in stroke and the friction
    basis; good to a few percent (the kink at the transition is smoothed over), which is
    what a start needs. The Coulomb force it reads is preload and load together; the start
    gives each half of it (mu_p from the median load of the runs), and the fit tells them
    apart.
    """
    level, slope, friction = np.full(n_groups, np.nan), np.full(n_groups, np.nan), np.zeros(n_groups)
    loads = []
    for g in range(n_groups):
        mine = [r for r in runs if r.group == g]
        f = np.concatenate([r.stroke for r in mine])
        half = max(float(np.max(np.abs(f))), 1e-6)
        x = f / half
        V = chebyshev.chebvander(x, START_DEGREE)
        X = np.column_stack([V, np.concatenate([r.friction for r in mine])])
        y = np.concatenate([r.target for r in mine])
        coef = np.linalg.lstsq(X, y, rcond=None)[0]
        level[g] = float(chebyshev.chebval(0.0, coef[:-1]))
        slope[g] = float(chebyshev.chebval(0.0, chebyshev.chebder(coef[:-1]))) / half
        friction[g] = max(float(coef[-1]), 0.0)
        loads.append(float(np.median(np.concatenate([r.load_unit for r in mine]))))
    load = float(np.median(loads))
    mu_p = 0.5 * float(np.median(friction)) / load if load > 0 else 0.0
    return level, slope, np.clip(friction - mu_p * np.asarray(loads), 0.0, None), mu_p


MODEL = Model(
    name="gas-spring",
    kind="spring",
    title="two-chamber gas spring: gas volumes shared, polytropic index and seal friction per pre-charge and frequency",
    description=(
        "The unit's two-chamber gas spring from stiffness runs with the damper decoupled (Eq. 10 to 19 and 27/30 "
        "through the linkage). The gas volumes of the main and the sub chamber are the unit's geometry and shared by "
        "every run; the polytropic index, which the excitation frequency changes, and the seal friction's preload are "
        "fitted per main pre-charge and frequency, the friction's pressure coefficient once for all. The gas pressure "
        "follows a polytrope from each run's pre-charge, with a loss part that lags the elastic pressure, and the sub "
        "chamber joins where the main chamber's pressure reaches its pre-charge. A law of the polytropic index against "
        "frequency is fitted to the indices, so that the spring can be taken out of damping runs at their frequency."
    ),
    equation="Eq. (10)-(19) and (27)/(30) through the linkage, plus seal friction F_c tanh(v/v_s)",
    parameters=(
        ParameterInfo("V_main", "m^3", "main chamber gas volume at pre-charge, full rebound", 0.0, np.inf),
        ParameterInfo("V_sub", "m^3", "sub chamber gas volume at pre-charge, on its stop", 0.0, np.inf),
        ParameterInfo("m", "1", "polytropic index", *M_BOUNDS, ("precharge_main", "frequency")),
        ParameterInfo("F_c", "N", "seal friction's Coulomb force at the wheel", 0.0, np.inf,
                      ("precharge_main", "frequency")),
        ParameterInfo("mu_p", "1", "seal friction's pressure coefficient (the side load's held at the unit's ratio to it)",
                      0.0, np.inf),
    ),
    estimator=SpringEstimator,
    summary=spring_section,
)
