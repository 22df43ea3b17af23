"""What every generic damper model shares: the force around its law, the estimator, the fit record.

A generic model describes a damper by its force against stroke velocity, compression (v > 0)
and rebound (v < 0) each with its own law ``f(|v|; theta)`` (the model's :class:`DamperLaw`),
plus what a dyno's load cell measures besides the damping force::

    F = F_0 + k x + F_c tanh(v / v_s) + f_c(v; theta_c)   (v > 0)
    F = F_0 + k x + F_c tanh(v / v_s) - f_r(-v; theta_r)  (v < 0)

with x the stroke from its zero (:mod:`isu_bench.identify.io.conditioning`), everything compression
positive, in newtons. ``F_0`` is the constant force a mono-tube's gas and the load cell's zero
add; ``k`` a linear stiffness (the gas spring of a mono-tube, the bench's compliance) that opens
the F-v loop, kept only where the data identify it (its estimate at least
:data:`K_SIGNIFICANCE` standard errors from zero; else it is held at 0 and the fit says so);
``F_c`` a Coulomb friction smoothed over :data:`SMOOTHING_SPEED`, seen through the velocity's
noise (:func:`isu_bench.identify.io.signals.friction_basis`).

On an ISU's runs with its gas spring taken out (``separated``: the fit's context hands the
estimator the runs separated once for every model), what is left of ``F_0`` is the
load cell's zero and of ``k`` a residual of the spring: each is bounded to
:data:`SEPARATED_SHARE` of the group's largest force (``k`` at the stroke's largest excursion),
as the vane model bounds its F_0, so that neither can stand in for the spring.

Parameters are estimated per test setting and temperature bin (a *group*); runs of a group
share them. Start values: for each candidate of the law's nonlinear parameters (a knee
velocity, an exponent) the force is linear in the rest, so linear least squares over a grid
gives a start close to the optimum; the best candidate starts the casadi fit.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from isu_bench.identify.choices import TEMPERATURE_BIN_K
from isu_bench.identify.core.least_squares import ParameterSpec, Segment, Solution, least_squares
from isu_bench.identify.core.problem import CHUNK, Structure
from isu_bench.identify.errors import IdentifiabilityError
from isu_bench.identify.io.binning import group, measured_temperature, pieces_of
from isu_bench.identify.io.records import setting_label
from isu_bench.identify.io.signals import friction_basis, wheel_speed
from isu_bench.identify.models.registry import ParameterInfo
from isu_bench.identify.models.separation import pressure_warnings

SMOOTHING_SPEED = 0.005  # m/s: the Coulomb friction's tanh reaches 76 % at 5 mm/s
K_SIGNIFICANCE = 2.0  # standard errors from zero for the stiffness to be kept
HAC_MIN_LAGS = 20  # Newey-West lags at the least; twice the speed filter's window when longer
SEPARATED_SHARE = 0.05  # of the largest force: F_0 and k x at most this on runs with the spring taken out
START_SAMPLES = 20_000  # samples of a group the start values' linear least squares uses at most
# a law coefficient's scale is at least its typical size (the force's spread over the largest speed): one that starts
# at its bound of 0 would otherwise count a step of a few N s/m as many times its size, and through the solver's trust
# region hold every other parameter's step back (the digressive fit of bench_dyno: 37 evaluations, 18 with this)
SCALE_SHARE = 1.0
DIRECTIONS = (("c", "compression"), ("r", "rebound"))
COMMON = (
    ParameterInfo("F_0", "N", "constant force: gas force and load-cell zero, compression positive", -1e5, 1e5,
                  ("setting", "temperature")),
    ParameterInfo("k", "N/m", "linear stiffness in parallel (gas spring, compliance)", -1e7, 1e7,
                  ("setting", "temperature")),
    ParameterInfo("F_c", "N", "Coulomb friction, smoothed over v_s", 0.0, 1e5, ("setting", "temperature")),
)


@dataclass(frozen=True)
class DamperLaw:
    """One direction's force law of a generic model (compression and rebound each get their own).

    Attributes
    ----------
    parameters : tuple of ParameterInfo
        Per direction; the fit's symbols get ``_c`` and ``_r``.
    force : callable
        ``force(u, p) -> F``: the force at speed ``u >= 0`` [N], ``p`` by symbol; numpy- and
        casadi-compatible, differentiable in ``p``.
    candidates : callable
        ``candidates(u_max) -> list of dict``: values of the law's nonlinear parameters to start from.
    basis : callable
        ``basis(u, nonlinear) -> (matrix, names)``: with the nonlinear parameters fixed, the
        force is ``matrix @ coefficients``; ``names`` are the coefficients' symbols.
    """

    parameters: tuple
    force: Callable
    candidates: Callable
    basis: Callable


def residual_for(law: DamperLaw) -> Callable:
    """The generic residual (measured minus model force [N]) around one law, for :class:`Structure`."""

    def residual(p, d, c):
        comp = {s.symbol: p[f"{s.symbol}_c"] for s in law.parameters}
        reb = {s.symbol: p[f"{s.symbol}_r"] for s in law.parameters}
        v = d["speed"]
        up = d["compression"]  # 1 where v > 0: the direction is data, not a parameter
        damping = up * law.force(np.fmax(v, 0.0), comp) - (1.0 - up) * law.force(np.fmax(-v, 0.0), reb)
        return d["force"] - (p["F_0"] + p["k"] * d["stroke"] + p["F_c"] * d["friction"] + damping)

    return residual


def local_symbols(law: DamperLaw) -> tuple:
    return tuple(f"{s.symbol}_{d}" for d, _ in DIRECTIONS for s in law.parameters) + tuple(c.symbol for c in COMMON)


def structure_for(name: str, law: DamperLaw, residual: Callable) -> Structure:
    return Structure(name, local_symbols(law), ("speed", "compression", "stroke", "friction", "force"), (), residual)


def all_parameters(law: DamperLaw) -> tuple:
    """The registry's parameter list: the law's per direction, then the common ones."""
    out = []
    for d, word in DIRECTIONS:
        for s in law.parameters:
            out.append(ParameterInfo(f"{s.symbol}_{d}", s.unit, f"{s.description} ({word})", s.lower, s.upper,
                                     ("setting", "temperature"), s.start))
    return (*out, *COMMON)


@dataclass(frozen=True)
class Group:
    """Runs sharing one set of parameters: a test setting and a temperature bin."""

    setting: str | None
    temperature: float | None
    pieces: tuple
    label: str

    @property
    def runs(self) -> list[str]:
        return sorted({p.record.path.name for p in self.pieces})


@dataclass(frozen=True, eq=False)
class GenericSetup:
    """Everything a generic fit set up, for its summary."""

    model: str
    law: DamperLaw
    structure: Structure
    specs: tuple
    segments: tuple
    pieces: tuple  # per segment
    groups: tuple
    speed: dict  # record path -> (speed, source, noise, window)
    friction: dict  # record path -> friction basis
    smoothing_speed: float
    notes: tuple
    temperature_bin: float
    friction_mode: str = "fit"
    warnings: tuple = ()

    def index(self, name: str) -> int:
        return [s.name for s in self.specs].index(name)


@dataclass(frozen=True, eq=False)
class GenericFit:
    """Result of :meth:`GenericDamperEstimator.fit`."""

    solution: Solution
    setup: GenericSetup
    notes: tuple = field(default=())
    warnings: tuple = field(default=())  # runs whose p_main disagrees with the spring taken out (separated runs)

    # --- what the fit reads of every damper model's fit (the registry's contract) ---------------
    @property
    def pieces(self) -> tuple:
        return self.setup.pieces

    def measured(self, record) -> np.ndarray:
        """The force the model was fitted to [N] (with the spring and the stops taken out on an ISU's runs)."""
        return record.data["force"]

    @property
    def method(self) -> dict:
        """fit.json's method entries of the fit (none beyond the entry's)."""
        return {}

    @property
    def friction_text(self) -> str:
        """How the fit treated the friction, for a reader."""
        if self.setup.friction_mode == "none":
            return "not modelled: the friction is counted into the damper's force"
        return (f"fitted with the model: F_c tanh(v/v_s) at the wheel, per setting and temperature, "
                f"v_s = {self.setup.smoothing_speed * 1e3:g} mm/s")


def group_label(setting, temperature, *, settings: int, temperatures: int) -> str:
    parts = []
    if settings > 1 or (setting is not None and settings == 1 and temperatures == 0):
        parts.append(str(setting))
    if temperature is not None and temperatures >= 1:
        parts.append(f"{temperature:g}C")
    return ",".join(parts)


class GenericDamperEstimator:
    """Fit one generic damper law per setting and temperature bin to damping runs.

    Parameters
    ----------
    name : str
        The model's registry name.
    law : DamperLaw
    residual : callable
        :func:`residual_for` of the law, built once at import (the structure's cache key).
    friction : {"fit", "none"}
        Fit the Coulomb friction, or leave it out (held at 0).
    smoothing_speed : float
        v_s [m/s].
    temperature_bin : float
        Width of a temperature bin [K].
    separated : dict, optional
        Record path -> the record with an ISU's gas spring and stops taken out
        (:class:`~isu_bench.identify.models.separation.Separated`): the model is fitted to that force,
        and F_0 and k are bounded (see the module notes).
    """

    def __init__(self, name: str, law: DamperLaw, residual: Callable, *, friction: str = "fit",
                 smoothing_speed: float = SMOOTHING_SPEED, temperature_bin: float = TEMPERATURE_BIN_K,
                 min_samples: int = 200, max_iterations: int = 200, chunk: int = CHUNK, separated: dict | None = None):
        if friction not in ("fit", "none"):
            raise IdentifiabilityError(f"--friction {friction}: a generic damper model fits its friction or leaves it "
                                       f"out (fit, none); 'unit' needs a unit's friction")
        self.name, self.law, self.residual = name, law, residual
        self.friction = friction
        self.smoothing_speed = float(smoothing_speed)
        self.temperature_bin = float(temperature_bin)
        self.min_samples = int(min_samples)
        self.max_iterations = int(max_iterations)
        self.chunk = int(chunk)
        self.separated = separated

    @classmethod
    def from_context(cls, context) -> "GenericDamperEstimator":
        """The estimator a fit's :class:`~isu_bench.identify.models.registry.FitContext` asks for (a subclass's)."""
        return cls(friction=context.friction, smoothing_speed=context.smoothing_speed,
                   temperature_bin=context.temperature_bin, separated=context.separated)

    def setup(self, records) -> GenericSetup:
        records = list(records)
        if not records:
            raise IdentifiabilityError("no damping runs to fit")
        warnings = ()
        if self.separated is not None:  # an ISU's runs: the force with the spring and the stops taken out
            warnings = tuple(pressure_warnings(self.separated[r.path] for r in records))
            records = [dataclasses.replace(r, data={**r.data, "force": self.separated[r.path].target}) for r in records]
        pieces, notes = pieces_of(records, width=self.temperature_bin, min_samples=self.min_samples)
        speed = {r.path: wheel_speed(r, smoothing_speed=self.smoothing_speed) for r in records}
        friction = {r.path: friction_basis(speed[r.path][0], smoothing_speed=self.smoothing_speed,
                                           velocity_noise=speed[r.path][2]) for r in records}
        groups = self._groups(pieces)
        specs, segments, seg_pieces = [], [], []
        n_local = len(local_symbols(self.law))
        for g, grp in enumerate(groups):
            bounds = self._bounds(grp)
            start, scale = self._start(grp, speed, friction, bounds)
            labels = []
            if grp.setting is not None:
                labels.append(("setting", grp.setting))
            if grp.temperature is not None:
                labels += [("temperature_C", float(grp.temperature)),
                           ("temperature_measured_C", measured_temperature(list(grp.pieces)))]
            suffix = f"[{grp.label}]" if grp.label else ""
            for info in all_parameters(self.law):
                vary = not (info.symbol == "F_c" and self.friction == "none")
                value = start[info.symbol] if vary else 0.0
                lo, hi = bounds[info.symbol]
                specs.append(ParameterSpec(f"{info.symbol}{suffix}", info.symbol, info.unit, float(value), lo, hi, vary,
                                           float(scale[info.symbol]), tuple(labels),
                                           "fit" if vary else "friction left out (--friction none)"))
            for p in grp.pieces:
                m = p.mask
                v = speed[p.record.path][0][m]
                segments.append(Segment(
                    index=tuple(range(g * n_local, (g + 1) * n_local)),
                    data={"speed": v, "compression": (v > 0).astype(float), "stroke": p.record.data["stroke"][m],
                          "friction": friction[p.record.path][m], "force": p.record.data["force"][m]},
                ))
                seg_pieces.append(p)
        structure = structure_for(self.name, self.law, self.residual)
        return GenericSetup(model=self.name, law=self.law, structure=structure, specs=tuple(specs),
                            segments=tuple(segments), pieces=tuple(seg_pieces), groups=tuple(groups), speed=speed,
                            friction=friction, smoothing_speed=self.smoothing_speed, notes=tuple(notes),
                            temperature_bin=self.temperature_bin, friction_mode=self.friction, warnings=warnings)

    def fit(self, records) -> GenericFit:
        setup = self.setup(records)
        window = max((s[3] for s in setup.speed.values()), default=0)
        lags = max(HAC_MIN_LAGS, 2 * window)
        solution = least_squares(setup.structure, setup.segments, setup.specs, chunk=self.chunk,
                                 max_iterations=self.max_iterations, hac_lags=lags)
        notes = list(setup.notes)
        weak = [i for i, (s, e) in enumerate(zip(setup.specs, solution.estimates))
                if s.symbol == "k" and s.vary and (e.stderr is None or abs(e.value) < K_SIGNIFICANCE * e.stderr)]
        if weak:
            specs = list(setup.specs)
            for i in weak:
                e = solution.estimates[i]
                specs[i] = ParameterSpec(specs[i].name, "k", specs[i].unit, 0.0, specs[i].lower, specs[i].upper, False,
                                         specs[i].scale, specs[i].labels,
                                         "not identified by the data: held at 0")
                shown = "no standard error" if e.stderr is None else f"{e.value:.4g} +/- {e.stderr:.2g} N/m"
                notes.append(f"{specs[i].name}: the stiffness is not identified ({shown}, less than "
                             f"{K_SIGNIFICANCE:g} standard errors from 0): held at 0")
            x = solution.x.copy()
            specs = [ParameterSpec(s.name, s.symbol, s.unit, float(0.0 if i in weak else x[i]), s.lower, s.upper, s.vary,
                                   s.scale, s.labels, s.source) for i, s in enumerate(specs)]
            setup = dataclasses.replace(setup, specs=tuple(specs))
            solution = least_squares(setup.structure, setup.segments, setup.specs, chunk=self.chunk,
                                     max_iterations=self.max_iterations, hac_lags=lags)
        return GenericFit(solution=solution, setup=setup, notes=tuple(notes), warnings=setup.warnings)

    # --- set-up --------------------------------------------------------------------------------
    def _groups(self, pieces) -> list[Group]:
        keys = {}
        for p in pieces:
            keys.setdefault(setting_label(p.record), []).append(p)
        settings = sorted(keys, key=lambda s: (s is None, str(s)))
        out = []
        n_temps = len({p.nominal for p in pieces if p.nominal is not None})
        for s in settings:
            for nominal, members in group(keys[s]).items():
                out.append(Group(s, nominal, tuple(members), group_label(s, nominal, settings=len(settings),
                                                                          temperatures=n_temps)))
        return out

    def _bounds(self, grp: Group) -> dict:
        """Each parameter's bounds in the group: the registry's, F_0 and k narrowed on separated runs."""
        out = {info.symbol: (info.lower, info.upper) for info in all_parameters(self.law)}
        if self.separated is not None:
            force = max(float(np.max(np.abs(p.record.data["force"][p.mask]))) for p in grp.pieces)
            reach = max(float(np.max(np.abs(p.record.data["stroke"][p.mask]))) for p in grp.pieces)
            zero = max(SEPARATED_SHARE * force, 1.0)
            out["F_0"] = (-zero, zero)
            out["k"] = (-zero / max(reach, 1e-6), zero / max(reach, 1e-6))
        return out

    def _start(self, grp: Group, speed: dict, friction: dict, bounds: dict):
        """Start values of one group: linear least squares over the law's candidates (see the module notes)."""
        v = np.concatenate([speed[p.record.path][0][p.mask] for p in grp.pieces])
        x = np.concatenate([p.record.data["stroke"][p.mask] for p in grp.pieces])
        phi = np.concatenate([friction[p.record.path][p.mask] for p in grp.pieces])
        F = np.concatenate([p.record.data["force"][p.mask] for p in grp.pieces])
        step = max(1, v.size // START_SAMPLES)  # a start needs no more samples than this
        v, x, phi, F = v[::step], x[::step], phi[::step], F[::step]
        up = v > 0
        u_max = float(np.max(np.abs(v))) or 1.0
        common = np.column_stack([np.ones_like(v), x] + ([phi] if self.friction == "fit" else []))
        candidates = self.law.candidates(u_max)
        # the force is linear in the rest once the nonlinear parameters are held: the blocks of the normal
        # equations of each candidate and direction, once, so that a pair of candidates costs a small solve
        blocks, bases = [], []
        for c in candidates:
            Bc, names = self.law.basis(np.where(up, v, 0.0), c)
            Br = -self.law.basis(np.where(up, 0.0, -v), c)[0]
            bases.append((Bc, Br))
            blocks.append(((Bc.T @ Bc, Bc.T @ common, Bc.T @ F), (Br.T @ Br, Br.T @ common, Br.T @ F)))
        nb = len(names)
        symbols = ([f"{n}_{d}" for d, _ in DIRECTIONS for n in names] + ["F_0", "k"]
                   + (["F_c"] if self.friction == "fit" else []))
        limits = [bounds[s] for s in symbols]
        gram_m, proj_m, energy = common.T @ common, common.T @ F, float(F @ F)

        def linear_fit(i: int, j: int):
            """(sse, coefficients) with compression's nonlinear parameters candidate i's and rebound's j's."""
            (cc, cm, cf), (rr, rm, rf) = blocks[i][0], blocks[j][1]
            cr = bases[i][0].T @ bases[j][1]
            G = np.block([[cc, cr, cm], [cr.T, rr, rm], [cm.T, rm.T, gram_m]])
            b = np.concatenate([cf, rf, proj_m])
            coef = _bounded_normal_solve(G, b, limits)
            return energy - 2.0 * coef @ b + coef @ G @ coef, coef

        # the candidates shared by both directions, then each direction's own with the other's held
        best = min(((linear_fit(k, k), k, k) for k in range(len(candidates))), key=lambda t: t[0][0])
        for direction in ((1, 0, 1) if len(candidates) > 1 else ()):
            for k in range(len(candidates)):
                pair = (best[1], k) if direction else (k, best[2])
                trial = linear_fit(*pair)
                if trial[0] < best[0][0]:
                    best = (trial, *pair)
        (_, coef), i_c, i_r = best
        nonlinear, nonlinear_c, nonlinear_r = candidates[i_c], candidates[i_c], candidates[i_r]
        start = {}
        for k, (d, _) in enumerate(DIRECTIONS):
            for j, name in enumerate(names):
                start[f"{name}_{d}"] = coef[k * nb + j]
            for key, value in (nonlinear_c if d == "c" else nonlinear_r).items():
                start[f"{key}_{d}"] = value
        start["F_0"], start["k"] = coef[2 * nb], coef[2 * nb + 1]
        start["F_c"] = coef[2 * nb + 2] if self.friction == "fit" else 0.0
        f_scale = max(float(np.std(F)), 1.0)
        scale = {"F_0": f_scale, "k": f_scale / max(float(np.ptp(x)), 1e-6), "F_c": f_scale}
        for info in all_parameters(self.law):
            lo, hi = bounds[info.symbol]
            declared = info.start is not None  # a start the model declares wins over the data's
            value = float(np.clip(info.start if declared else start[info.symbol], lo, hi))
            if info.symbol not in scale:  # the law's: a coefficient's typical size, or a nonlinear one's own
                typical = abs(value) if info.symbol.rsplit("_", 1)[0] in nonlinear else f_scale / u_max ** 1
                scale[info.symbol] = max(abs(value), SCALE_SHARE * typical, 1e-12)
            inside = 1e-3 * scale[info.symbol]  # a start on a bound would be held there
            start[info.symbol] = float(min(max(value, lo + inside), hi - inside))
        return start, scale


def _bounded_normal_solve(G, b, bounds) -> np.ndarray:
    """The least-squares coefficients of normal equations ``G c = b``, each inside its (lower, upper).

    A coefficient that comes out of its bounds is held at the bound and the rest solved again
    (at most once per coefficient): a start outside them (a negative linear coefficient beside a
    too-steep power law) would be clipped to a point far from the optimum that the solver then
    crawls back from. The equations are scaled to a unit diagonal first.
    """
    lower = np.array([lo for lo, _ in bounds], dtype=float)
    upper = np.array([hi for _, hi in bounds], dtype=float)
    d = np.sqrt(np.maximum(np.diag(G), 1e-300))
    Gs, bs = G / d[:, None] / d[None, :], b / d
    z = np.zeros(len(b))  # the coefficients times d
    held = np.zeros(len(b), dtype=bool)
    for _ in range(len(b)):
        free = ~held
        rhs = bs[free] - Gs[np.ix_(free, held)] @ z[held]
        z[free] = np.linalg.lstsq(Gs[np.ix_(free, free)], rhs, rcond=1e-12)[0]
        coef = z / d
        out = free & ((coef < lower) | (coef > upper))
        if not out.any():
            break
        worst = np.flatnonzero(out)[np.argmax((np.maximum(lower - coef, coef - upper) * d)[out])]
        z[worst] = np.clip(coef[worst], lower[worst], upper[worst]) * d[worst]
        held[worst] = True
    return z / d


def model_curve(law: DamperLaw, x: np.ndarray, speeds, *, smoothing_speed: float, names: dict) -> np.ndarray:
    """The model's force-velocity curve [N] at ``speeds`` [m/s]: the law and the friction (no F_0, no k x)."""
    v = np.asarray(speeds, dtype=float)
    comp = {s.symbol: x[names[f"{s.symbol}_c"]] for s in law.parameters}
    reb = {s.symbol: x[names[f"{s.symbol}_r"]] for s in law.parameters}
    damping = np.where(v > 0, law.force(np.fmax(v, 0.0), comp), -law.force(np.fmax(-v, 0.0), reb))
    return damping + x[names["F_c"]] * np.tanh(v / smoothing_speed)
