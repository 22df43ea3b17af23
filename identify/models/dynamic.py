"""What every dynamic damper model shares: the backbone, the runs, the parameters' laws, the estimator, prediction.

A dynamic model (``lag``, ``maxwell``, ``bouc-wen``, ``spencer``) carries a state from sample to
sample, so that its force draws the loops a bench records rather than a single curve F(v). Each
model module gives a :class:`DynamicKind`: its states, its own parameters, its discretised step
and output (for :class:`~isu_bench.identify.core.dynamic.DynamicStructure`), how its start values
follow from the static fit, and how stiff it is (which sets the substeps). This module does the
rest, for all of them:

- **Backbone.** The static force law inside the model, per direction as the generic models
  have it (:mod:`isu_bench.identify.models.generic`): ``piecewise``, ``digressive`` or
  ``linear`` (one slope per direction), ``f(v) = f_c(max(v, 0)) - f_r(max(-v, 0))``, which is
  continuous through v = 0 since each law is 0 at rest.
- **Runs.** A conditioned run (whole steady cycles, the stroke zeroed, the speed estimated) is
  simulated whole, from its measured speed and stroke, after its first cycle once from a zero
  state (:data:`~isu_bench.identify.core.dynamic.SETTLE_CYCLES`): the first cycle is run twice, so
  the state at the run's first sample is the one a cycle leaves, not zero in the middle of a loop. Since a run is simulated whole it sits in one temperature bin, the one
  holding most of its samples.
- **Parameters as laws of the current.** Parameters are per *group* (test setting and
  temperature bin, as for the generic models); inside a group a run's control current
  (``--current-a``, a ``current_A`` column) is a number the parameters depend on: per parameter
  ``independent`` per current (the default), ``shared``, or a law (``linear``, ``quadratic``,
  ``exponential``, ``interpolate``: :mod:`isu_bench.identify.core.laws`). A law's coefficients are
  the parameter's values at a few fitted currents, bounded as the parameter is; a fit with a
  law predicts a current it was not given.
- **Start values** come from the static fit: the backbone's generic estimator per group and
  current gives the backbone's nonlinear parameter (knee, exponent), F_0, k and F_c; the
  model then finds its own (a lag's tau, a Bouc-Wen's yield displacement) on a small grid where
  the force is linear in the rest, by linear least squares, as the generic models start.
- **Estimation**: single shooting with forward sensitivities through casadi
  (:class:`~isu_bench.identify.core.dynamic.DynamicProblem`), the bounded Levenberg-Marquardt,
  Newey-West standard errors, the identifiability check. The substeps are set by the model's
  stiffness times the sample step at the start, and checked again at the solution (refitted
  from there with more substeps when the solution is stiffer).
- **Scores** are always the free-run force: the model simulated from the measured stroke and
  speed alone, never corrected by the measured force (no one-step-ahead prediction):
  R^2, NRMSE = RMSE / std(F), RMSE [N], RMSE / max|F|, per run and pooled.
- **Prediction** (:class:`DynamicPredictor`) runs a fitted model, from its fit record alone
  (plain JSON, SI units), on other runs: the held-out scores of a validation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
from scipy.optimize import lsq_linear

from isu_bench.identify.choices import TEMPERATURE_BIN_K
from isu_bench.identify.core.dynamic import CHUNK, SETTLE_CYCLES, DynamicStructure, Run, build_problem
from isu_bench.identify.core.laws import DEFAULT_LAW, LAWS, Law
from isu_bench.identify.core.least_squares import ParameterSpec, least_squares
from isu_bench.identify.core.numbers import rounded
from isu_bench.identify.core.solver import CONVERGED_COSINE, levenberg_marquardt
from isu_bench.identify.core.parameters import Estimate
from isu_bench.identify.errors import ConditionError, IdentifiabilityError
from isu_bench.identify.io.binning import Piece, pieces_of
from isu_bench.identify.io.signals import friction_basis, wheel_speed
from isu_bench.identify.models import digressive, piecewise
from isu_bench.identify.models.generic import (
    COMMON,
    DamperLaw,
    GenericDamperEstimator,
    group_label,
    residual_for,
)
from isu_bench.identify.models import registry
from isu_bench.identify.models.registry import FitContext, ParameterInfo
from isu_bench.rig.programs import registry as programs

SMOOTHING_SPEED = 0.005  # m/s, as the generic models' friction


def kind_of(name: str) -> "DynamicKind":
    """The dynamic model ``name``'s kind (its registry entry's estimator's); an ``IdentifiabilityError`` names the
    dynamic models."""
    model = registry.get(name) if name in registry.MODULES else None
    if model is None or not model.dynamic:
        dynamic = [n for n in registry.names("damper") if registry.get(n).dynamic]
        raise IdentifiabilityError(f"no dynamic model {name!r}; the dynamic models are {', '.join(dynamic)}")
    return model.estimator.kind


HAC_MIN_LAGS = 20
MAX_SUBSTEPS = 64
CURRENT_UNIT = "A"


# --- backbones -----------------------------------------------------------------------------------
def _linear_force(u, p):
    return p["C"] * u


LINEAR = DamperLaw(
    parameters=(ParameterInfo("C", "N s/m", "damping slope", 0.0, 1e8),),
    force=_linear_force,
    candidates=lambda u_max: [{}],
    basis=lambda u, nonlinear: (np.column_stack([u]), ("C",)),
)
_LINEAR_RESIDUAL = residual_for(LINEAR)
BACKBONES = {"piecewise": (piecewise.LAW, piecewise.RESIDUAL), "digressive": (digressive.LAW, digressive.RESIDUAL),
             "linear": (LINEAR, _LINEAR_RESIDUAL)}
NONLINEAR = {"piecewise": ("v_knee",), "digressive": ("n",), "linear": ()}


def backbone_symbols(backbone: str) -> tuple:
    law = BACKBONES[backbone][0]
    return tuple(f"{s.symbol}_{d}" for d in ("c", "r") for s in law.parameters)


def backbone_parameters(backbone: str) -> tuple:
    law = BACKBONES[backbone][0]
    return tuple(ParameterInfo(f"{s.symbol}_{d}", s.unit, f"{s.description} ({word})", s.lower, s.upper)
                 for d, word in (("c", "compression"), ("r", "rebound")) for s in law.parameters)


def backbone_force(backbone: str, v, p):
    """The backbone's force [N] at speed ``v`` [m/s] (numpy or casadi), ``p`` by symbol with ``_c``/``_r``."""
    law = BACKBONES[backbone][0]
    comp = {s.symbol: p[f"{s.symbol}_c"] for s in law.parameters}
    reb = {s.symbol: p[f"{s.symbol}_r"] for s in law.parameters}
    return law.force(np.fmax(v, 0.0), comp) - law.force(np.fmax(-v, 0.0), reb)


def backbone_basis(backbone: str, v, nonlinear: dict):
    """With the backbone's nonlinear parameters fixed (``nonlinear`` by symbol with ``_c``/``_r``) its force is
    ``B @ coefficients``: (B, coefficient symbols)."""
    law = BACKBONES[backbone][0]
    own = NONLINEAR[backbone]
    Bc, names = law.basis(np.fmax(v, 0.0), {n: nonlinear[f"{n}_c"] for n in own})
    Br, _ = law.basis(np.fmax(-v, 0.0), {n: nonlinear[f"{n}_r"] for n in own})
    return np.column_stack([Bc, -Br]), tuple(f"{n}_c" for n in names) + tuple(f"{n}_r" for n in names)


def backbone_slope(backbone: str, v, p) -> np.ndarray:
    """d f / d v [N s/m] at speeds ``v`` (numpy), by central differences."""
    v = np.asarray(v, dtype=float)
    h = 1e-6 * np.maximum(np.abs(v), 1e-3)
    return (backbone_force(backbone, v + h, p) - backbone_force(backbone, v - h, p)) / (2 * h)


# --- a model's description -----------------------------------------------------------------------
@dataclass(frozen=True)
class DynamicKind:
    """What a dynamic model module states (see the module notes).

    Attributes
    ----------
    name : str
    states : int
    inputs : tuple of str
        From ``speed``, ``stroke``, ``friction`` (the friction basis of the speed).
    own : tuple of ParameterInfo
        The model's own parameters.
    uses_backbone : bool
    friction : bool
        Whether the model has the Coulomb friction F_c tanh(v / v_s) (a Bouc-Wen element is one).
    step, output : callable
        ``make_step(backbone) -> step`` and ``make_output(backbone) -> output`` for the structure.
    start : callable
        ``start(backbone, data, static) -> dict``: the model's start values from the static fit
        (``static``: by symbol) and the data (:class:`StartData`).
    stiffness : callable
        ``stiffness(backbone, p, data) -> 1/s``: the largest rate of the state's dynamics.
    target : float
        Stiffness x substep the scheme keeps to (for accuracy: every scheme here is stable at any step).
    scheme : str
        The discretisation in words, for the record.
    fixed : tuple of str
        What is fixed or left out, and why (the record's ``fixed``).
    derived : callable, optional
        ``derived(p) -> dict``: other parametrisations of the same model (literature's), for the record.
    """

    name: str
    states: int
    inputs: tuple
    own: tuple
    uses_backbone: bool
    friction: bool
    step: Callable
    output: Callable
    start: Callable
    stiffness: Callable
    target: float
    scheme: str
    fixed: tuple = ()
    derived: Callable | None = None

    def symbols(self, backbone: str) -> tuple:
        common = ("F_0", "k") + (("F_c",) if self.friction else ())
        return (backbone_symbols(backbone) if self.uses_backbone else ()) + tuple(p.symbol for p in self.own) + common

    def parameter_info(self, backbone: str) -> dict:
        common = {c.symbol: c for c in COMMON if c.symbol != "F_c" or self.friction}
        back = {p.symbol: p for p in backbone_parameters(backbone)} if self.uses_backbone else {}
        return back | {p.symbol: p for p in self.own} | common


_STRUCTURES: dict = {}


def structure_of(kind: DynamicKind, backbone: str, substeps: int, smoothing_speed: float = SMOOTHING_SPEED):
    """The model's :class:`DynamicStructure` (one per model, backbone, substeps: the casadi cache key)."""
    key = (kind.name, backbone, int(substeps), float(smoothing_speed))
    if key not in _STRUCTURES:
        if backbone not in BACKBONES:
            raise IdentifiabilityError(f"no backbone {backbone!r}; the backbones are {', '.join(BACKBONES)}")
        funcs = _FUNCTIONS.setdefault((kind.name, backbone), (kind.step(backbone), kind.output(backbone)))
        _STRUCTURES[key] = DynamicStructure(
            name=f"{kind.name.replace('-', '_')}_{backbone}", parameters=kind.symbols(backbone), inputs=kind.inputs,
            states=kind.states, step=funcs[0], output=funcs[1],
            constants=(("substeps", int(substeps)), ("smoothing_speed", float(smoothing_speed))))
    return _STRUCTURES[key]


_FUNCTIONS: dict = {}


# --- runs ----------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class RunData:
    """One conditioned run as a dynamic model reads it."""

    record: object
    name: str
    speed: np.ndarray
    stroke: np.ndarray
    friction: np.ndarray
    force: np.ndarray
    time: np.ndarray
    step: float
    settle: int  # samples of the first cycle
    current: float | None
    setting: str | None
    temperature: float | None  # the bin's nominal temperature
    window: int  # the speed filter's window [samples]
    weight: float = 1.0  # each sample's residual weight (a thinned run's samples each stand for several)

    def columns(self) -> dict:
        return {"speed": self.speed, "stroke": self.stroke, "friction": self.friction, "force": self.force}

    @property
    def amplitude(self) -> float:
        return 0.5 * float(np.ptp(self.stroke))


def run_data(records, *, smoothing_speed: float = SMOOTHING_SPEED, temperature_bin: float = TEMPERATURE_BIN_K):
    """The damping records as :class:`RunData`, each in the temperature bin of most of its samples; notes."""
    records = programs.runs_of(records, programs.measuring("damper"))
    if not records:
        raise IdentifiabilityError("no runs of a damper to fit")
    pieces, _ = pieces_of(records, width=temperature_bin, min_samples=0)
    nominal = {}
    for p in pieces:
        best = nominal.get(p.record.path)
        if best is None or p.samples > best[1]:
            nominal[p.record.path] = (p.nominal, p.samples)
    out, notes = [], []
    for r in records:
        v, _, noise, window = wheel_speed(r, smoothing_speed=smoothing_speed)
        t = np.asarray(r.data["time"], dtype=float)
        step = float(np.median(np.diff(t))) if t.size > 1 else 0.0
        if r.cycles is not None and len(r.cycles) > 1:
            settle = int(r.cycles[1] - r.cycles[0])
        elif r.conditions.get("frequency_Hz"):
            settle = min(int(round(1.0 / (r.conditions["frequency_Hz"] * step))), r.samples)
        else:
            settle = 0
            notes.append(f"{r.path.name}: no cycle found to settle the state on: simulated from a zero state")
        temperature = nominal.get(r.path, (r.conditions.get("temperature_C"), 0))[0]
        bins = {round(float(x), 6) for x in np.asarray(r.data.get("temperature", []))}
        if len(bins) > 1 and max(bins) - min(bins) > temperature_bin:
            notes.append(f"{r.path.name}: its temperature spans {min(bins):.4g} to {max(bins):.4g} C; a dynamic model "
                         f"simulates a run whole, so it is fitted in the bin of most of its samples")
        setting = r.conditions.get("setting")
        out.append(RunData(
            record=r, name=r.path.name, speed=np.asarray(v, dtype=float), stroke=np.asarray(r.data["stroke"], float),
            friction=friction_basis(v, smoothing_speed=smoothing_speed, velocity_noise=noise),
            force=np.asarray(r.data["force"], dtype=float), time=t, step=step, settle=settle,
            current=r.conditions.get("current_A"), setting=None if setting is None else str(setting),
            temperature=temperature, window=int(window)))
    return out, notes


# --- start values --------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class StartData:
    """The runs of one group and current, for a model's start values."""

    runs: tuple
    backbone: str
    nonlinear: dict  # the backbone's nonlinear parameters from the static fit

    def stacked(self, settle: bool = True) -> list[tuple]:
        """Per run its arrays with the first cycle put in front (to settle a state on), and the samples to keep."""
        out = []
        for r in self.runs:
            n0 = r.settle if settle else 0
            idx = np.r_[np.arange(n0), np.arange(r.force.size)]
            out.append((r, idx, slice(n0, None)))
        return out


def linear_fit(columns, y, *, nonnegative: int = 0):
    """Least squares of ``y`` on the columns (each scaled to unit size first): (coefficients, SSE).

    The first ``nonnegative`` coefficients are kept at or above 0 (a backbone's slopes): clipping
    them after an unconstrained solve would leave the others fitted to a different curve.
    """
    X = np.column_stack(columns)
    norm = np.maximum(np.max(np.abs(X), axis=0), 1e-300)
    if nonnegative:
        lower = np.r_[np.zeros(nonnegative), np.full(X.shape[1] - nonnegative, -np.inf)]
        coef = lsq_linear(X / norm, y, bounds=(lower, np.inf)).x / norm
    else:
        coef = np.linalg.lstsq(X / norm, y, rcond=None)[0] / norm
    return coef, float(np.sum((y - X @ coef) ** 2))


def _static_values(backbone: str, runs, *, friction: str, smoothing_speed: float, temperature_bin: float):
    """The backbone's generic fit to the runs: values by symbol (sample-weighted over its groups) and statistics."""
    law, residual = BACKBONES[backbone]
    estimator = GenericDamperEstimator(f"{backbone}", law, residual, friction=friction, smoothing_speed=smoothing_speed,
                                       temperature_bin=max(temperature_bin, 1e3), min_samples=0)
    fit = estimator.fit([r.record for r in runs])
    sol = fit.solution
    values: dict = {}
    weights: dict = {}
    for seg, res in zip(fit.setup.segments, sol.residuals):
        for j, gi in enumerate(seg.index):
            sym = fit.setup.specs[gi].symbol
            values[sym] = values.get(sym, 0.0) + sol.x[gi] * res.size
            weights[sym] = weights.get(sym, 0) + res.size
    values = {k: v / weights[k] for k, v in values.items()}
    y = np.concatenate([seg.data["force"] for seg in fit.setup.segments])
    r = np.concatenate(sol.residuals)
    sst = float(np.sum((y - y.mean()) ** 2))
    stats = {"r2": 1.0 - float(r @ r) / sst if sst > 0 else None,
             "nrmse_pct": 100.0 * math.sqrt(float(r @ r) / sst) if sst > 0 else None}
    return values, stats


# --- the fit -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Group:
    """Runs sharing one set of laws: a test setting and a temperature bin."""

    setting: str | None
    temperature: float | None
    label: str
    runs: tuple  # indices into the run list
    currents: tuple  # the fitted currents (None: none stated)


def parameter_name(symbol: str, label: str, node) -> str:
    parts = [label] if label else []
    if node is not None:
        parts.append(f"{node:g} {CURRENT_UNIT}")
    return f"{symbol}[{','.join(parts)}]" if parts else symbol


@dataclass(frozen=True, eq=False)
class DynamicSetup:
    """Everything a dynamic fit set up, for its record and its predictions."""

    kind: DynamicKind
    backbone: str
    structure: DynamicStructure
    specs: tuple
    runs: tuple  # RunData
    groups: tuple
    laws: tuple  # per group: {symbol: (Law, tuple of global indices)}
    substeps: tuple  # per run
    settle_cycles: int
    smoothing_speed: float
    temperature_bin: float
    static: tuple  # per group and current: {"group", "current_A", "r2", "nrmse_pct"}
    notes: tuple

    def index(self, name: str) -> int:
        return [s.name for s in self.specs].index(name)


def free_run_scores(measured, model) -> dict:
    """R^2, NRMSE = RMSE / std(F) [%], RMSE [N] and RMSE / max|F| [%] of a free-run force against the measured."""
    y = np.asarray(measured, dtype=float)
    m = np.asarray(model, dtype=float)
    ok = np.isfinite(m)
    if not ok.all():
        return {"samples": int(y.size), "r2": None, "nrmse_pct": None, "rmse_n": None, "rmse_over_max_pct": None,
                "finite": False}
    r = y - m
    rmse = float(np.sqrt(np.mean(r * r))) if y.size else float("nan")
    std = float(np.std(y)) if y.size else 0.0
    peak = float(np.max(np.abs(y))) if y.size else 0.0
    return {"samples": int(y.size), "r2": 1.0 - (rmse / std) ** 2 if std > 0 else None,
            "nrmse_pct": 100.0 * rmse / std if std > 0 else None, "rmse_n": rmse,
            "rmse_over_max_pct": 100.0 * rmse / peak if peak > 0 else None, "finite": True}


@dataclass(frozen=True, eq=False)
class DynamicFit:
    """Result of :meth:`DynamicEstimator.fit`: the solution, what was set up, the scores."""

    solution: object
    setup: DynamicSetup
    scores: dict  # {"runs": [...], "pooled": {...}}
    validation: dict | None = None
    notes: tuple = field(default=())
    first_pass: dict | None = None  # the solver's report of the first pass on thinned runs, where there was one

    @property
    def model_force(self) -> list[np.ndarray]:
        """Each run's free-run model force [N]."""
        return [r.force - res for r, res in zip(self.setup.runs, self.solution.residuals)]

    # --- what a fit reads of every damper model's fit (the registry's contract) -----------------
    @property
    def pieces(self) -> tuple:
        """Per run (a run is simulated whole) its record and the mask of its samples: all of them."""
        return tuple(Piece(r.record, np.ones(r.force.size, dtype=bool), r.temperature, r.temperature)
                     for r in self.setup.runs)

    def measured(self, record) -> np.ndarray:
        """The force the model was fitted to [N]."""
        return record.data["force"]

    @property
    def warnings(self) -> tuple:
        report = self.solution.report
        out = [] if report.converged else [f"{self.setup.kind.name}: the solver did not converge ({report.message})"]
        weak = self.solution.identifiability_dict()["unidentifiable"]
        if weak:
            out.append(f"{self.setup.kind.name}: not identifiable from these runs: {', '.join(weak)}")
        return tuple(out)

    @property
    def method(self) -> dict:
        """fit.json's method entries of the fit: the scheme, the substeps, the settling."""
        return {"scheme": self.setup.kind.scheme, "substeps_max": int(max(self.setup.substeps)),
                "settle_cycles": self.setup.settle_cycles, "solver": self.solution.report.to_dict(),
                "first_pass": self.first_pass}

    @property
    def friction_text(self) -> str:
        """How the fit treated the friction, for a reader."""
        if not self.setup.kind.friction:
            return "no Coulomb term: the hysteretic state takes the friction's part of the loop"
        if all(not s.vary for s in self.setup.specs if s.symbol == "F_c"):
            return "not modelled: the friction is counted into the damper's force"
        return (f"fitted with the model: F_c tanh(v/v_s) outside the dynamics, per setting and temperature, "
                f"v_s = {self.setup.smoothing_speed * 1e3:g} mm/s")

    def to_dict(self) -> dict:
        """The fit's record (fit.json's damper section for a dynamic model, SI units)."""
        return dynamic_section(self)

    def predictor(self) -> "DynamicPredictor":
        return DynamicPredictor.from_dict(self.to_dict())

    def predict(self, records) -> dict:
        """Free-run prediction on other runs (see :meth:`DynamicPredictor.predict`)."""
        return self.predictor().predict(records)


class DynamicEstimator:
    """Fit a dynamic damper model to damping runs (see the module notes).

    Parameters
    ----------
    kind : DynamicKind, optional
        The model (a model's estimator class names its own).
    backbone : {"piecewise", "digressive", "linear"}
    laws : dict, optional
        Symbol -> law (:data:`~isu_bench.identify.core.laws.LAWS`) over the runs' currents; the
        others are ``independent`` (or the model's default).
    friction : {"fit", "none"}
        The Coulomb friction of the models that have one: fitted or left out.
    settle_cycles : int
        Times each run's first cycle is simulated before it.
    substeps : "auto" or int
    jit : "auto" or bool
    """

    kind: DynamicKind | None = None  # a model's estimator names its kind

    def __init__(self, kind: DynamicKind | None = None, *, backbone: str = "piecewise", laws: dict | None = None,
                 friction: str = "fit", smoothing_speed: float = SMOOTHING_SPEED,
                 temperature_bin: float = TEMPERATURE_BIN_K, settle_cycles: int = SETTLE_CYCLES, substeps="auto",
                 jit="auto", max_iterations: int = 100, chunk: int = CHUNK, defaults: dict | None = None,
                 two_pass: bool = True):
        if backbone not in BACKBONES:
            raise IdentifiabilityError(f"--backbone {backbone}: the backbones are {', '.join(BACKBONES)}")
        if friction not in ("fit", "none"):
            raise IdentifiabilityError(f"--friction {friction}: a dynamic model fits its friction or leaves it out "
                                       f"(fit, none)")
        kind = kind or type(self).kind
        if kind is None:
            raise TypeError("a DynamicEstimator needs a model's kind")
        self.kind, self.backbone = kind, backbone
        self.laws = dict(defaults or {}) | dict(laws or {})
        symbols = kind.symbols(backbone)
        for symbol, law in self.laws.items():
            if symbol not in symbols:
                raise IdentifiabilityError(f"law for {symbol!r}: the {kind.name} model with a {backbone} backbone has "
                                           f"the parameters {', '.join(symbols)}")
            if law not in LAWS:
                raise IdentifiabilityError(f"law {law!r} for {symbol}: the laws are {', '.join(LAWS)}")
        self.friction = friction
        self.smoothing_speed = float(smoothing_speed)
        self.temperature_bin = float(temperature_bin)
        self.settle_cycles = int(settle_cycles)
        self.substeps = substeps
        self.jit = jit
        self.max_iterations = int(max_iterations)
        self.chunk = int(chunk)
        self.two_pass = bool(two_pass)

    @classmethod
    def from_context(cls, context: FitContext) -> "DynamicEstimator":
        """The estimator a fit builds (the registry's contract): its friction, smoothing speed and temperature bin."""
        friction = context.friction if context.friction in ("fit", "none") else "fit"
        backbone = "piecewise"
        own = set((cls.kind.symbols(backbone)))
        laws = {s: law for s, law in (context.laws or {}).items() if s in own}
        return cls(friction=friction, smoothing_speed=context.smoothing_speed, temperature_bin=context.temperature_bin,
                   backbone=backbone, laws=laws)

    # --- set-up --------------------------------------------------------------------------------
    def _groups(self, runs) -> list[Group]:
        keys: dict = {}
        for i, r in enumerate(runs):
            key = (r.setting, None if r.temperature is None else round(float(r.temperature), 6))
            keys.setdefault(key, []).append(i)
        n_settings = len({k[0] for k in keys})
        n_temps = len({k[1] for k in keys if k[1] is not None})
        out = []
        for (setting, temperature), members in sorted(keys.items(), key=lambda kv: (str(kv[0][0]), kv[0][1] or 0.0)):
            currents = [runs[i].current for i in members]
            if any(c is None for c in currents) and any(c is not None for c in currents):
                missing = [runs[i].name for i in members if runs[i].current is None]
                raise ConditionError(f"some runs state a control current and these do not: {', '.join(missing[:5])}; "
                                     f"give --current-a for each file (or a current_A column)")
            levels = tuple(sorted({round(float(c), 9) for c in currents if c is not None})) or (None,)
            label = group_label(setting, temperature, settings=n_settings, temperatures=n_temps)
            out.append(Group(setting, temperature, label, tuple(members), levels))
        return out

    def setup(self, records) -> DynamicSetup:
        runs, notes = run_data(records, smoothing_speed=self.smoothing_speed, temperature_bin=self.temperature_bin)
        groups = self._groups(runs)
        symbols = self.kind.symbols(self.backbone)
        info = self.kind.parameter_info(self.backbone)
        specs, laws, static = [], [], []
        starts = []  # per group: {current: {symbol: value}}
        for g in groups:
            by_level = {}
            for level in g.currents:
                members = [runs[i] for i in g.runs if (runs[i].current is None and level is None)
                           or (level is not None and runs[i].current is not None and abs(runs[i].current - level) < 1e-9)]
                values, stats = _static_values(self.backbone, members, friction="fit" if self.kind.friction else "none",
                                               smoothing_speed=self.smoothing_speed,
                                               temperature_bin=self.temperature_bin)
                static.append({"group": g.label, "current_A": level, "backbone": self.backbone,
                               **{k: rounded(v) for k, v in stats.items()}})
                nonlinear = {k: v for k, v in values.items() if k.rsplit("_", 1)[0] in NONLINEAR[self.backbone]}
                start = self.kind.start(self.backbone, StartData(tuple(members), self.backbone, nonlinear), values)
                if self.friction == "none" or not self.kind.friction:
                    start.pop("F_c", None)
                by_level[level] = start
            starts.append(by_level)
            group_laws = {}
            for symbol in symbols:
                name = self.laws.get(symbol, DEFAULT_LAW)
                try:
                    law = Law.over(name, g.currents)
                except ValueError as exc:
                    raise IdentifiabilityError(f"{symbol}{f' [{g.label}]' if g.label else ''}: {exc}") from None
                lo, hi = info[symbol].lower, info[symbol].upper
                if name == "exponential":
                    lo = max(lo, 1e-12)
                fixed = symbol == "F_c" and self.friction == "none"
                values = {lvl: (0.0 if fixed else by_level[lvl][symbol]) for lvl in g.currents}
                node_values = law.start({(0.0 if k is None else k): v for k, v in values.items()}) \
                    if law.nodes != (None,) else np.array([values[None]])
                indices = []
                for node, value in zip(law.nodes, node_values):
                    value = float(np.clip(value, lo, hi))
                    scale = max(abs(value), _typical(symbol, by_level, info), 1e-12)
                    inside = 1e-3 * scale
                    if not fixed and np.isfinite(lo) and np.isfinite(hi) and hi - lo > 2 * inside:
                        value = min(max(value, lo + inside), hi - inside)
                    elif not fixed and np.isfinite(lo) and value <= lo:
                        value = lo + inside
                    labels = tuple((k, v) for k, v in (("setting", g.setting), ("temperature_C", g.temperature),
                                                       ("current_A", node)) if v is not None)
                    indices.append(len(specs))
                    specs.append(ParameterSpec(parameter_name(symbol, g.label, node), symbol, info[symbol].unit,
                                               0.0 if fixed else value, lo, hi, not fixed, scale, labels,
                                               "friction left out (--friction none)" if fixed else "fit"))
                group_laws[symbol] = (law, tuple(indices))
            laws.append(group_laws)
        substeps = self._substeps(runs, groups, laws, np.array([s.initial for s in specs]))
        structure = structure_of(self.kind, self.backbone, max(substeps), self.smoothing_speed)
        return DynamicSetup(kind=self.kind, backbone=self.backbone, structure=structure, specs=tuple(specs),
                            runs=tuple(runs), groups=tuple(groups), laws=tuple(laws), substeps=substeps,
                            settle_cycles=self.settle_cycles, smoothing_speed=self.smoothing_speed,
                            temperature_bin=self.temperature_bin, static=tuple(static), notes=tuple(notes))

    def _substeps(self, runs, groups, laws, theta) -> tuple:
        if self.substeps != "auto":
            return (int(self.substeps),) * len(runs)
        return needed_substeps(self.kind, self.backbone, _pairs(runs, groups, laws, theta))

    def problem(self, setup: DynamicSetup, *, coarse: bool = False):
        built = []
        for g, group_laws in zip(setup.groups, setup.laws):
            for i in g.runs:
                r = setup.runs[i]
                params = tuple((idx, law, r.current) for law, idx in (group_laws[s] for s in setup.structure.parameters))
                weight = None if r.weight == 1.0 else np.full(r.force.size, r.weight)
                built.append((i, Run(data=r.columns(), step=r.step, settle=r.settle, parameters=params, weight=weight)))
        runs = [run for _, run in sorted(built, key=lambda t: t[0])]
        chunk = self.chunk if not coarse else min(self.chunk, COARSE_CHUNK)
        return build_problem(lambda m: structure_of(self.kind, self.backbone, m, self.smoothing_speed), runs,
                             setup.substeps, len(setup.specs), chunk=chunk, settle_cycles=setup.settle_cycles,
                             jit=self.jit)

    def fit(self, records, *, validate=None) -> DynamicFit:
        """Fit the runs; ``validate``: other runs, predicted free-run and scored (the held-out scores).

        Two passes where the runs are long (see :func:`coarse_runs`): the solver first descends on
        the runs thinned to :data:`COARSE_POINTS` samples per cycle (the model simulated at that step,
        its substeps set for it), then polishes on every sample from there, its substeps set at the
        first pass's solution; the covariance and the scores are the full data's.
        """
        setup = self.setup(records)
        notes = list(setup.notes)
        x0 = np.array([s.initial for s in setup.specs])
        coarse = coarse_setup(self, setup, x0) if self.two_pass else None
        first = None
        if coarse is not None:
            x0, first = self._descend(coarse, x0)
            if self.substeps == "auto":
                setup = self._with_substeps(setup, needed_substeps(
                    self.kind, self.backbone, _pairs(setup.runs, setup.groups, setup.laws, x0), margin=SUBSTEP_MARGIN))
        solution = self._solve(setup, x0)
        if self.substeps == "auto":
            need = needed_substeps(self.kind, self.backbone, _pairs(setup.runs, setup.groups, setup.laws, solution.x))
            if any(n > m for n, m in zip(need, setup.substeps)):
                more = tuple(max(n, m) for n, m in zip(need, setup.substeps))
                stiffer = sum(n > m for n, m in zip(need, setup.substeps))
                notes.append(f"the solution's dynamics are stiffer than the start's in {stiffer} run(s): refitted from "
                             f"it with their substeps raised (up to {max(more)} per sample)")
                setup = self._with_substeps(setup, more)
                solution = self._solve(setup, solution.x)
        if first is not None:
            notes.append(f"first pass on {sum(r.force.size for r in coarse.runs)} of {sum(r.force.size for r in setup.runs)} "
                         f"samples ({COARSE_POINTS} per cycle at the least): {first.iterations} iterations, "
                         f"{first.evaluations} evaluations; then every sample")
        fit = DynamicFit(solution=solution, setup=setup, scores=_scores(setup, solution), notes=tuple(notes),
                         first_pass=None if first is None else first.to_dict())
        if validate:
            fit = replace(fit, validation=scores_only(fit.predict(validate)))
        return fit

    def _with_substeps(self, setup: DynamicSetup, substeps) -> DynamicSetup:
        substeps = tuple(int(m) for m in substeps)
        return replace(setup, substeps=substeps,
                       structure=structure_of(self.kind, self.backbone, max(substeps), self.smoothing_speed))

    def _descend(self, setup: DynamicSetup, x0):
        """The solver alone (no covariance) on ``setup`` from ``x0``: (solution vector, report)."""
        specs = [replace(s, initial=float(x)) for s, x in zip(setup.specs, x0)]
        problem = self.problem(replace(setup, specs=tuple(specs)), coarse=True)
        x, _, report = levenberg_marquardt(
            problem.normal_equations, np.asarray(x0, dtype=float), lower=[s.lower for s in specs],
            upper=[s.upper for s in specs], vary=[s.vary for s in specs], scale=[s.scale for s in specs],
            max_iterations=self.max_iterations, ftol=COARSE_FTOL, gtol=COARSE_GTOL, observations=problem.n_observations,
            statistical_tolerance=COARSE_STATISTICAL)
        return x, report

    def _solve(self, setup: DynamicSetup, x0):
        specs = [replace(s, initial=float(x)) for s, x in zip(setup.specs, x0)]
        problem = self.problem(replace(setup, specs=tuple(specs)))
        lags = max(HAC_MIN_LAGS, 2 * max((r.window for r in setup.runs), default=0))
        options = {"gtol": CONVERGED_COSINE, "statistical": True}
        return least_squares(None, (), specs, problem=problem, hac_lags=lags, max_iterations=self.max_iterations,
                             tolerances=options)


COARSE_POINTS = 100  # samples per cycle the first pass keeps at the least
COARSE_SHARE = 0.5  # a first pass only where it keeps at most this share of the samples
COARSE_FTOL, COARSE_GTOL = 1e-8, 1e-4  # the first pass stops earlier: the second polishes
COARSE_STATISTICAL = 0.1  # standard errors of the first pass's (its fewer samples' are several times the full's)
COARSE_CHUNK = 256  # samples per chunk of the first pass (its runs are short: less padding)
SUBSTEP_MARGIN = 1.25  # substeps chosen at the first pass's solution allow the stiffness to grow this much


def coarse_runs(runs) -> tuple:
    """The runs thinned to every q-th sample, ``q = samples per cycle // COARSE_POINTS`` per run (at least 1).

    Each kept sample's residual is weighted by sqrt(q), so that it stands for the q it replaces
    and the first pass's cost is the full cost's approximation (not one that weights a slow run
    like a fast one).

    The model is simulated at the thinned step (the speed linear in time between the kept samples,
    its substeps set for that step): at 100 points per cycle of a sinusoid the linear speed is
    within 5e-4 of the true one, enough to find the minimum the full data then polish. The speed
    itself was estimated on every sample (the filter is the full data's).
    """
    out = []
    for r in runs:
        cycle = r.settle or r.force.size
        q = max(1, cycle // COARSE_POINTS)
        if q == 1:
            out.append(r)
            continue
        out.append(replace(r, speed=r.speed[::q], stroke=r.stroke[::q], friction=r.friction[::q], force=r.force[::q],
                           time=r.time[::q], step=r.step * q, settle=-(-r.settle // q), window=max(1, r.window // q),
                           weight=math.sqrt(q)))
    return tuple(out)


def coarse_setup(estimator, setup: DynamicSetup, theta) -> DynamicSetup | None:
    """The set-up of the first pass (:func:`coarse_runs`), or None where thinning would not save enough."""
    runs = coarse_runs(setup.runs)
    if sum(r.force.size for r in runs) > COARSE_SHARE * sum(r.force.size for r in setup.runs):
        return None
    coarse = replace(setup, runs=runs)
    substeps = (needed_substeps(estimator.kind, estimator.backbone, _pairs(runs, setup.groups, setup.laws, theta))
                if estimator.substeps == "auto" else setup.substeps)
    return estimator._with_substeps(coarse, substeps)


def _typical(symbol: str, by_level: dict, info: dict) -> float:
    values = [abs(v[symbol]) for v in by_level.values() if symbol in v]
    return 1e-3 * max(values) if values else 1e-12


def run_parameters(group_laws: dict, theta, current) -> dict:
    """A run's parameters by symbol from the global vector (a law without a value there: its first node's)."""
    theta = np.asarray(theta, dtype=float)
    p = {}
    for symbol, (law, idx) in group_laws.items():
        try:
            p[symbol] = law.evaluate(theta[list(idx)], current)[0]
        except ValueError:
            p[symbol] = float(theta[idx[0]])
    return p


def _pairs(runs, groups, laws, theta) -> list:
    """Per run, in the runs' order: (its parameters at theta, the run)."""
    of = {i: group_laws for g, group_laws in zip(groups, laws) for i in g.runs}
    return [(run_parameters(of[i], theta, r.current), r) for i, r in enumerate(runs)]


def needed_substeps(kind: DynamicKind, backbone: str, pairs, *, margin: float = 1.0) -> tuple:
    """Per (parameters, run): the substeps per sample that keep stiffness x substep within the scheme's target,
    rounded up to a power of two (fewer distinct structures to build), at most :data:`MAX_SUBSTEPS`."""
    out = []
    for p, r in pairs:
        rate = margin * float(kind.stiffness(backbone, p, r))
        need = int(math.ceil(rate * r.step / kind.target)) if np.isfinite(rate) and rate > 0 else 1
        out.append(int(min(2 ** math.ceil(math.log2(max(need, 1))), MAX_SUBSTEPS)))
    return tuple(out)


def _scores(setup: DynamicSetup, solution) -> dict:
    rows, ys, ms = [], [], []
    for r, res in zip(setup.runs, solution.residuals):
        model = r.force - res
        rows.append({"file": r.name, "setting": r.setting, "current_A": r.current,
                     **{k: (rounded(v, 8) if isinstance(v, float) else v) for k, v in free_run_scores(r.force, model).items()}})
        ys.append(r.force)
        ms.append(model)
    pooled = free_run_scores(np.concatenate(ys), np.concatenate(ms))
    return {"runs": rows, "pooled": {k: (rounded(v, 8) if isinstance(v, float) else v) for k, v in pooled.items()}}


# --- the record and prediction -------------------------------------------------------------------
def dynamic_section(fit: DynamicFit) -> dict:
    """A dynamic fit's record (plain JSON types, SI units): enough to predict other runs from it alone."""
    setup, sol = fit.setup, fit.solution
    kind = setup.kind
    groups = []
    for g, group_laws in zip(setup.groups, setup.laws):
        groups.append({
            "label": g.label, "setting": g.setting, "temperature_C": g.temperature,
            "currents_A": [None if c is None else float(c) for c in g.currents],
            "runs": [setup.runs[i].name for i in g.runs],
            "laws": {s: law.to_dict() | {"parameters": [setup.specs[i].name for i in idx]}
                     for s, (law, idx) in group_laws.items()},
        })
    derived = []
    if kind.derived is not None:
        for g, group_laws in zip(setup.groups, setup.laws):
            for level in g.currents:
                p = {s: law.evaluate(sol.x[list(idx)], level)[0] for s, (law, idx) in group_laws.items()}
                derived.append({"group": g.label, "current_A": level, **{k: rounded(v) for k, v in kind.derived(p).items()}})
    return {
        "model": kind.name,
        "layout": "dynamic",
        "kind": "dynamic",
        "backbone": setup.backbone,
        "scheme": kind.scheme,
        "substeps": {r.name: m for r, m in zip(setup.runs, setup.substeps)},
        "settle_cycles": setup.settle_cycles,
        "smoothing_speed_m_s": setup.smoothing_speed,
        "temperature_bin_K": setup.temperature_bin,
        "units": "SI: N, m, s, A",
        "fixed": list(kind.fixed),
        "groups": groups,
        "parameters": {e.name: e.to_dict() for e in sol.estimates},
        "order": [s.name for s in setup.specs],
        "derived": derived,
        "scores": fit.scores,
        "static": list(setup.static),
        "validation": fit.validation,
        "solver": sol.report.to_dict(),
        "first_pass": fit.first_pass,
        "correlation": sol.correlation_dict(),
        "identifiability": sol.identifiability_dict(),
        "notes": list(fit.notes),
    }


@dataclass(frozen=True, eq=False)
class DynamicPredictor:
    """A fitted dynamic model rebuilt from its record, to run on other runs (free-run)."""

    kind: DynamicKind
    backbone: str
    settle_cycles: int
    smoothing_speed: float
    temperature_bin: float
    groups: tuple  # dicts of the record
    theta: np.ndarray
    names: tuple
    laws: tuple  # per group {symbol: (Law, indices)}

    @classmethod
    def from_dict(cls, section: dict) -> "DynamicPredictor":
        kind = kind_of(section["model"])
        names = tuple(section["order"])
        theta = np.array([section["parameters"][n]["value"] for n in names], dtype=float)
        at = {n: i for i, n in enumerate(names)}
        laws = tuple({s: (Law.from_dict(d), tuple(at[n] for n in d["parameters"])) for s, d in g["laws"].items()}
                     for g in section["groups"])
        return cls(kind=kind, backbone=section["backbone"], settle_cycles=int(section["settle_cycles"]), smoothing_speed=float(section["smoothing_speed_m_s"]),
                   temperature_bin=float(section["temperature_bin_K"]), groups=tuple(section["groups"]), theta=theta,
                   names=names, laws=laws)

    def _group_of(self, r: RunData) -> int:
        candidates = [k for k, g in enumerate(self.groups) if g["setting"] == r.setting
                      or (g["setting"] is None and len({x["setting"] for x in self.groups}) == 1)]
        if not candidates:
            fitted = ", ".join(sorted({str(g["setting"]) for g in self.groups}))
            raise IdentifiabilityError(f"{r.name}: setting {r.setting!r} was not fitted (the fit's settings: {fitted})")
        known = [k for k in candidates if self.groups[k]["temperature_C"] is not None]
        if not known or r.temperature is None:
            return candidates[0]
        best = min(known, key=lambda k: abs(self.groups[k]["temperature_C"] - r.temperature))
        if abs(self.groups[best]["temperature_C"] - r.temperature) > 0.5 * self.temperature_bin:
            fitted = ", ".join(f"{self.groups[k]['temperature_C']:g} C" for k in known)
            raise IdentifiabilityError(f"{r.name}: its oil at {r.temperature:g} C is in no fitted temperature bin "
                                       f"({fitted}, {self.temperature_bin:g} K wide)")
        return best

    def predict(self, records, *, jit="auto") -> dict:
        """Run the model on ``records`` (conditioned damping runs) from their measured stroke, speed and current.

        Returns ``{"runs": [per run: file, setting, current_A, samples, r2, nrmse_pct, rmse_n,
        rmse_over_max_pct], "pooled": {...}, "series": [per run {time_s, force_measured_n,
        force_model_n}], "notes": [...]}``. A current a law cannot give a value at (an
        ``independent`` parameter at a current it was not fitted at) is refused, naming it.
        """
        runs, notes = run_data(records, smoothing_speed=self.smoothing_speed, temperature_bin=self.temperature_bin)
        built = []
        symbols = self.kind.symbols(self.backbone)
        for r in runs:
            k = self._group_of(r)
            group_laws = self.laws[k]
            for s in symbols:
                law, idx = group_laws[s]
                try:
                    law.evaluate(self.theta[list(idx)], r.current)
                except ValueError as exc:
                    raise IdentifiabilityError(f"{r.name}: cannot predict {s} at "
                                               f"{'no current' if r.current is None else f'{r.current:g} A'}: "
                                               f"{exc}") from None
                if law.extrapolates(r.current):
                    notes.append(f"{r.name}: {s} extrapolated by its {law.name} law to {r.current:g} A (fitted "
                                 f"{law.levels[0]:g} to {law.levels[-1]:g} A)")
            params = tuple((group_laws[s][1], group_laws[s][0], r.current) for s in symbols)
            built.append(Run(data=r.columns(), step=r.step, settle=r.settle, parameters=params))
        pairs = [(run_parameters(self.laws[self._group_of(r)], self.theta, r.current), r) for r in runs]
        substeps = needed_substeps(self.kind, self.backbone, pairs)
        problem = build_problem(lambda m: structure_of(self.kind, self.backbone, m, self.smoothing_speed), built,
                                substeps, self.theta.size, settle_cycles=self.settle_cycles, jit=jit)
        model = problem.simulate(self.theta)
        rows, series = [], []
        for r, m in zip(runs, model):
            rows.append({"file": r.name, "setting": r.setting, "current_A": r.current, **free_run_scores(r.force, m)})
            series.append({"file": r.name, "time_s": r.time, "force_measured_n": r.force, "force_model_n": m})
        pooled = free_run_scores(np.concatenate([r.force for r in runs]), np.concatenate(model))
        return {"runs": rows, "pooled": pooled, "series": series, "substeps": list(substeps), "notes": notes}


def scores_only(prediction: dict) -> dict:
    """A prediction without its series (the held-out scores a fit record keeps)."""
    clean = lambda d: {k: (rounded(v, 8) if isinstance(v, float) else v) for k, v in d.items()}  # noqa: E731
    return {"runs": [clean(r) for r in prediction["runs"]], "pooled": clean(prediction["pooled"]),
            "notes": list(prediction["notes"])}


def estimate_of(fit: DynamicFit, symbol: str, *, group: str = "", current=None) -> Estimate:
    """The estimate of ``symbol`` in a group at a node current (its record's name)."""
    return fit.solution.estimate(parameter_name(symbol, group, current))


# --- whether a state could help ------------------------------------------------------------------
LOOP_BINS = 40  # speed bins per run of the loop screen


def loop_gain(series, *, bins: int = LOOP_BINS) -> float:
    """The NRMSE [% points] a loop could take out of a static fit's residual: the screen ``--model auto`` runs first.

    ``series``: per run ``(record, measured force, model force)`` (the static fit's, NaN where
    not fitted). A static curve gives one force per speed; a damper with a state gives two, one
    on each side of the stroke (a sinusoid passes each speed once at +x and once at -x), so a
    loop the curve misses shows in its residual as a difference between the sides at the same
    speed. Per run the residual's mean per speed bin (the curve's own misfit) and per speed bin
    and side are taken out; the gain is the pooled NRMSE of the first minus that of the second.
    Noise gains next to nothing (a mean over a bin's samples); a 4 ms lag on a dyno's damper
    several points.
    """
    sse_sym = sse_side = 0.0
    ys = []
    for rec, measured, model in series:
        ok = np.isfinite(model)
        if ok.sum() < 4 * bins:
            continue
        x = np.asarray(rec.data["stroke"], dtype=float)[ok]
        t = np.asarray(rec.data["time"], dtype=float)[ok]
        y = np.asarray(measured, dtype=float)[ok]
        r = y - np.asarray(model, dtype=float)[ok]
        v = np.gradient(x, t)
        edges = np.linspace(v.min(), v.max() + 1e-12, bins + 1)
        k = np.clip(np.digitize(v, edges) - 1, 0, bins - 1)
        side = (x > np.median(x)).astype(int)
        for labels, size in ((k, bins), (2 * k + side, 2 * bins)):
            count = np.bincount(labels, minlength=size)
            mean = np.bincount(labels, weights=r, minlength=size) / np.maximum(count, 1)
            sse = float(np.sum((r - mean[labels]) ** 2))
            if size == bins:
                sse_sym += sse
            else:
                sse_side += sse
        ys.append(y)
    if not ys:
        return math.inf  # nothing to screen: let the models decide
    y = np.concatenate(ys)
    sst = float(np.sum((y - y.mean()) ** 2))
    if not sst > 0:
        return 0.0
    return 100.0 * (math.sqrt(sse_sym / sst) - math.sqrt(sse_side / sst))
