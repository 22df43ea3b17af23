"""The fit of a set of runs, as ``isu identify fit`` does it: runs in, a :class:`~isu_bench.identify.result.FitResult` out.

:func:`fit_runs` reads the runs and conditions those of programs that drive the wheel
(:mod:`isu_bench.identify.io.conditioning`: signs, zero, steady window, frequency, velocity, temperature
per cycle). Each model of :mod:`isu_bench.identify.models.registry` gets the runs its entry applies to:
the valve's (c_v per opening, and per temperature when the runs cover several) and the gas
spring's (from stiffness runs) where the runs are an ISU's (a unit is given, or the files are the
twin's or a CAN session's), then the damper's, with the model asked for (``--model``):

- by default ``registry.UNIT_DEFAULT`` for an ISU's runs (the vane damper of Eq. (43)) and, for
  any other damper, ``auto``: every damper model the runs allow (one that needs a unit only with a
  unit), compared (parameters, R^2, NRMSE, AIC, BIC from the residuals in newtons, so that they
  compare), the best by BIC kept and all recorded;
- the spring (the one identified from stiffness runs, else the unit's) and the stops are taken
  out of an ISU's damping runs once, for every damper model (:mod:`isu_bench.identify.models.separation`).

Every damper model is fitted the same way, through its entry: its estimator built from the fit's
context (:class:`~isu_bench.identify.models.registry.FitContext`), its fit record, its summary. The
chosen fit passes the adequacy gates (:mod:`isu_bench.identify.adequacy`); a fit worse than a constant or
with parameters run away is refused. The model-free characterisation (:mod:`isu_bench.identify.characterize`)
comes with every fit of damper runs. Which data pinned an ISU damper's scale and which spring was
taken out are stated, and the fit is refused when nothing pins the scale (``--cv-source none``, or
``valve-runs`` without valve runs) or the spring asked for is not there.
"""

from __future__ import annotations

import dataclasses
import os
import platform
import sys
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from isu_bench.identify import adequacy as gates
from isu_bench.identify import batch, characterize
from isu_bench.identify.choices import CV_SOURCES, FRICTION_MODES, SPRING_SOURCES, TEMPERATURE_BIN_K
from isu_bench.identify.core.stats import fit_statistics
from isu_bench.identify.errors import IdentifiabilityError
from isu_bench.identify.io.columns import ColumnMapping
from isu_bench.identify.io.conditioning import ConditioningSettings, base_path
from isu_bench.identify.io.fitfile import SCHEMA, SCHEMA_VERSION
from isu_bench.identify.io.records import FLAGS, ConditionFlags, check_unit_match
from isu_bench.identify.models import registry, separation
from isu_bench.identify.models.generic import SMOOTHING_SPEED
from isu_bench.identify.models.separation import NoSpring, UnitSpring, identified_spring
from isu_bench.identify.models.spring_summary import polytropic_law
from isu_bench.identify.models.valve import ValveCharacteristic
from isu_bench.identify.result import FitResult
from isu_bench.rig.model import Isu
from isu_bench.rig.paper import test_conditions
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.fileio import now_iso
from isu_bench.rig.unit import Unit, unit_reference

PACKAGES = ("isu-bench", "numpy", "scipy", "casadi", "pandas", "pyarrow", "pydantic")


@dataclass(frozen=True)
class FitSettings:
    """Settings of ``isu identify fit`` (see its --help)."""

    model: str | None = None  # None: registry.default_damper (the ISU's vane damper for an ISU's runs, auto otherwise)
    cv_source: str = "auto"
    spring: str = "auto"
    friction: str = "fit"
    temperature_bin: float = TEMPERATURE_BIN_K
    residual_points: int = 400
    conditioning: ConditioningSettings = field(default_factory=ConditioningSettings)
    name: str | None = None
    laws: tuple = ()  # (symbol, law) per --law: a dynamic model's parameters as laws of the current
    validate: tuple = ()  # paths of runs held out of the fit and predicted free-run by the model kept

    def __post_init__(self):
        for name, value, choices in (("cv_source", self.cv_source, CV_SOURCES), ("spring", self.spring, SPRING_SOURCES),
                                     ("friction", self.friction, FRICTION_MODES)):
            if value not in choices:
                raise ValueError(f"{name} must be one of {', '.join(choices)}, not {value!r}")
        if self.model is not None and self.model not in registry.model_choices():
            raise ValueError(f"model must be one of {', '.join(registry.model_choices())}, not {self.model!r}")


def damper_spring(source: str, spring_fit, law, unit: Unit):
    """The spring the damper fit takes out of the damping runs, and a warning when it is not the one asked for."""
    if source == "none":
        return NoSpring(), None
    if source == "unit" or (source == "auto" and spring_fit is None):
        return UnitSpring(Isu(unit)), None
    if spring_fit is None:
        raise IdentifiabilityError("--spring stiffness-runs but there are no stiffness runs among the inputs; "
                                   "give stiffness runs or use --spring unit")
    spring, reason = identified_spring(spring_fit, law)
    if spring is not None:
        return spring, None
    if source == "stiffness-runs":
        raise IdentifiabilityError(f"--spring stiffness-runs: {reason}, so m at the damping runs' frequency is "
                                   f"unknown; give stiffness runs at two frequencies or more, or use --spring unit")
    return UnitSpring(Isu(unit)), f"the damper fit takes the unit's spring out: {reason}"


def fit_runs(paths=None, *, unit: Unit | None, mapping: ColumnMapping | None = None,
             flags: ConditionFlags | list | None = None, settings: FitSettings | None = None,
             command: str | None = None, relative_to=None, plan=None, runner=None) -> FitResult:
    """Fit the runs in ``paths``; the result's :meth:`~isu_bench.identify.result.FitResult.to_dict` is fit.json's content.

    Parameters
    ----------
    paths : list of path
        Run files, folders or campaign.json.
    unit : Unit or None
        The ISU's description (geometry, valve map, spring, stops); None for a damper that is not
        an ISU (a conventional dyno's files).
    mapping : ColumnMapping, optional
        How a bench's own CSV columns map onto the run format's.
    flags : ConditionFlags or list of ConditionFlags, optional
        Conditions the files do not state (one for all, or one per file).
    settings : FitSettings, optional
    command : str, optional
        The command line, for provenance.
    relative_to : path, optional
        The folder fit.json goes to: a user's unit file is named relative to it (the current folder
        when omitted), never by a machine's absolute path.
    plan : ReadingPlan, optional
        How each file is read (:func:`isu_bench.identify.io.manifest.reading_plan`: a manifest's or
        the files' names' settings, flips and parts), instead of ``paths``, ``mapping`` and ``flags``;
        fit.json records it.
    runner : isu_bench.rig.cluster.Runner, optional
        Where the independent work runs (each file's reading and conditioning, each group of a
        generic damper model: :mod:`isu_bench.identify.batch`); in this process when omitted.
    """
    settings = settings or FitSettings()
    mapping = mapping or ColumnMapping()
    relative_to = Path.cwd() if relative_to is None else Path(relative_to)
    if plan is not None and plan.flips:  # a manifest's flips, each scoped to its file
        settings = dataclasses.replace(settings, conditioning=dataclasses.replace(
            settings.conditioning, flips=(*settings.conditioning.flips, *plan.flips)))
    smoothing = unit.friction.smoothing_speed if unit is not None else SMOOTHING_SPEED
    records, _, conditioned, conditioning = batch.read_conditioned(
        paths, unit=unit, mapping=mapping, flags=flags, plan=plan, settings=settings.conditioning,
        smoothing_speed=smoothing, travel=None if unit is None else unit.travel_range, runner=runner)
    valve_model, spring_model = registry.sole("valve"), registry.sole("spring")
    valve_records = valve_model.records_for(records)
    damping_raw = _measuring(records, "damper")
    stiffness_raw = spring_model.records_for(records)
    if not (valve_records or damping_raw or stiffness_raw):
        raise IdentifiabilityError("nothing to fit: no damping, stiffness or valve runs among the inputs")
    spring_source = _spring_source(settings.spring, unit)
    if unit is None:
        _refuse_unit_choices(settings)
    if spring_source == "stiffness-runs" and damping_raw and not stiffness_raw:
        damper_spring(spring_source, None, None, unit)  # refuses before any fitting
    damping_records = _measuring(conditioned, "damper")
    damping_records, held_out = _held_out(damping_records, settings.validate)
    stiffness_records = spring_model.records_for(conditioned)
    warnings = check_unit_match(records, unit)
    notes = [f"{r.path.name}: {n}" for r in records for n in r.notes]
    notes += [f"{c['file']}: {n}" for c in conditioning for n in c["notes"]]
    if plan is not None:
        notes += plan.notes()
    elif isinstance(flags, list):  # say which file took which value
        notes += [f"{r.path.name}: given " + ", ".join(f"{FLAGS[k]} {v:g}" if isinstance(v, float) else f"{FLAGS[k]} {v}"
                                                   for k, v in dataclasses.asdict(f).items() if v is not None and k in FLAGS)
                  for r, f in zip(records, flags) if any(v is not None for k, v in dataclasses.asdict(f).items() if k in FLAGS)]
    warnings += [w for c in conditioning for w in c["warnings"]]
    context = registry.FitContext(unit=unit, spring=None, separated=None, valve_fit=None, cv_source=settings.cv_source,
                                  friction=settings.friction, temperature_bin=settings.temperature_bin,
                                  smoothing_speed=smoothing, runner=runner, laws=dict(settings.laws))
    parameters, method = {}, {}
    valve_fit = None
    if valve_records:
        valve_fit = valve_model.estimator.from_context(context).fit(valve_records)
        for sol in (valve_fit.pooled, valve_fit.per_temperature):
            for e in (sol.estimates if sol is not None else ()):
                parameters[e.name] = e.to_dict()
        notes += valve_fit.notes
        warnings += gates.solver_warnings("valve", valve_fit.pooled)
        method["valve"] = f"{valve_model.name}: {valve_model.equation}"
    spring_section, spring_fit, law = None, None, None
    if stiffness_records:
        spring_fit = spring_model.estimator.from_context(context).fit(stiffness_records)
        law = polytropic_law(spring_fit)
        for e in (*spring_fit.solution.estimates, *law.get("estimates", ())):
            parameters[e.name] = e.to_dict()
        spring_section = spring_model.summary(spring_fit, law=law)
        notes += list(spring_fit.notes)
        warnings += (gates.solver_warnings("spring", spring_fit.solution)
                     + gates.identifiability_warnings("spring", spring_fit.solution) + _law_warnings(law))
        notes += gates.correlation_notes("spring", spring_fit.solution)
        warnings += [f"{r.path.name}: the sidecar marks the run as incomplete" for r in stiffness_records if not r.complete]
        method["spring"] = {**spring_model.definition(), "solver": spring_fit.solution.report.to_dict()}
    damper_section, comparison, characterisation = None, None, None
    if damping_records:
        context = dataclasses.replace(context, valve_fit=valve_fit)
        chosen, comparison, spring = _fit_damper(damping_records, unit, settings, spring_source, spring_fit, law,
                                                 context, warnings, held_out)
        model, fit = chosen["model"], chosen["fit"]
        damper_section = chosen["section"]
        for e in fit.solution.estimates:
            parameters[e.name] = e.to_dict()
        used = model.friction_for(settings.friction)
        if used != settings.friction:
            notes.append(f"--friction {settings.friction} is not a mode of the {model.name} model (it takes "
                         f"{', '.join(model.friction_modes)}): it fits its own friction ({used})")
        notes += chosen["notes"] + list(fit.notes) + gates.correlation_notes(f"damper ({model.name})", fit.solution)
        warnings += chosen["warnings"]
        warnings += [f"{r.path.name}: the sidecar marks the run as incomplete" for r in damping_records if not r.complete]
        method["damper"] = {**model.definition(), "model": model.name, **fit.method,
                            "separation": _separation_text(spring, fit.friction_text, unit),
                            "solver": fit.solution.report.to_dict()}
        characterisation = characterize.to_json(characterize.characterisation(damping_records,
                                                                              temperature_bin=settings.temperature_bin))
    return FitResult.wrap({
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "created": now_iso(),
        "context": _context(unit, damping_raw, damper_section, settings),
        "unit": None if unit is None else _unit_section(unit, relative_to),
        "method": {
            **method,
            "casadi": "residual built once per model structure as an MX graph over 2048-sample chunks, mapped over "
                      "blocks of chunks on two threads; data passed in through casadi's buffer interface; J'J and J'r "
                      "from casadi's AD; bounded Levenberg-Marquardt on them (identify/core/problem.py, "
                      "identify/core/solver.py)",
            "cv_source": settings.cv_source,
            "spring_source": spring_source,
            "friction": settings.friction,
            "temperature_bin_K": settings.temperature_bin,
        },
        "reading": plan.to_dict(relative_to) if plan is not None else {
            **mapping.to_dict(), "flags": _flags_record(flags, records), "manifests": []},
        "conditioning": {"settings": settings.conditioning.to_dict(), "runs": conditioning},
        "parameters": parameters,
        "valve": _valve_section(valve_model, valve_fit, unit),
        "damper": damper_section,
        "models": comparison,
        "characterisation": characterisation,
        "spring": spring_section,
        "warnings": warnings,
        "notes": notes,
        "provenance": _provenance(records, unit, command, relative_to),
    })


def _measuring(records, kind: str) -> list:
    """The records of the programs that measure ``kind`` (the damper, the spring, the valve)."""
    return programs.runs_of(records, programs.measuring(kind))


def _spring_source(asked: str, unit: Unit | None) -> str:
    if unit is None:
        if asked in ("unit", "stiffness-runs"):
            raise IdentifiabilityError(f"--spring {asked}: there is no unit, so no gas spring to take out; give --unit "
                                       f"for an ISU's runs, or leave --spring out (none)")
        return "none"
    return asked


def _refuse_unit_choices(settings: FitSettings) -> None:
    """Choices that name a unit's part refused when there is no unit (they would be silently ignored)."""
    if settings.friction == "unit":
        raise IdentifiabilityError("--friction unit: there is no unit, so no unit's seal friction to hold; give --unit "
                                   "for an ISU's runs, or --friction fit (the default) or none")
    if settings.cv_source != "auto":
        raise IdentifiabilityError(f"--cv-source {settings.cv_source}: c_v pins the scale of an ISU's vane damper, and "
                                   f"there is no unit; give --unit for an ISU's runs, or leave --cv-source out")


def _held_out(records, validate) -> tuple[list, list]:
    """The damping records split into those fitted and those held out (``--validate``: files, or a part's file)."""
    if not validate:
        return list(records), []
    wanted = {Path(p).resolve() for p in validate}
    held = [r for r in records if Path(base_path(r.path)).resolve() in wanted or Path(r.path).resolve() in wanted]
    found = {Path(base_path(r.path)).resolve() for r in held} | {Path(r.path).resolve() for r in held}
    missing = [str(p) for p in validate if Path(p).resolve() not in found]
    if missing:
        raise IdentifiabilityError(f"--validate {missing[0]}: not among the damping runs read (give it among the run "
                                   f"files too, so that it is read with their flags)")
    kept = [r for r in records if r not in held]
    if not kept:
        raise IdentifiabilityError("--validate holds out every damping run: nothing is left to fit")
    return kept, held


def _check_laws(laws, models) -> None:
    """``--law`` refused where no model fitted has the parameter, or only static models are fitted."""
    if not laws:
        return
    dynamic = [m for m in models if m.dynamic]
    if not dynamic:
        raise IdentifiabilityError(f"--law {laws[0][0]}={laws[0][1]}: the laws of the current are the dynamic models' "
                                   f"({', '.join(n for n in registry.names('damper') if registry.get(n).dynamic)}), and "
                                   f"the models fitted ({', '.join(m.name for m in models)}) are static: give --model "
                                   f"auto or a dynamic model")
    symbols = {s for m in dynamic for s in m.estimator.kind.symbols("piecewise")}
    for symbol, _ in laws:
        if symbol not in symbols:
            raise IdentifiabilityError(f"--law {symbol}=...: no parameter {symbol!r} in "
                                       f"{', '.join(m.name for m in dynamic)}; the parameters are "
                                       f"{', '.join(sorted(symbols))}")


def _fit_damper(records, unit, settings: FitSettings, spring_source, spring_fit, law, context, warnings, held_out=()):
    """Fit the damping runs with the model(s) asked for; the chosen one, the comparison, the spring taken out.

    Under ``auto`` the static models are fitted first and the best by BIC is the static choice;
    then the dynamic models, and the best of them by BIC is kept only where its NRMSE is at least
    :data:`~isu_bench.identify.models.registry.DYNAMIC_MARGIN_PCT` points below the static
    choice's (not tried at all where the static choice leaves less than that). The chosen model,
    if dynamic, predicts the held-out runs free-run (``validation``)."""
    spring = None
    if unit is not None:
        spring, spring_note = damper_spring(spring_source, spring_fit, law, unit)
        if spring_note:
            warnings.append(spring_note)
    try:
        models = registry.dampers(settings.model, unit_given=unit is not None)
    except LookupError as exc:
        raise IdentifiabilityError(str(exc.args[0])) from None
    # the spring and stops taken out once, for every model fitted to the runs
    separated = None if unit is None else {r.path: separation.separate(r, Isu(unit), spring) for r in records}
    context = dataclasses.replace(context, spring=spring, separated=separated)
    fits, failed = {}, {}

    def attempt(model):
        try:
            fits[model.name] = _fit_one(model, records, dataclasses.replace(context, fitted=dict(
                (name, entry["fit"]) for name, entry in fits.items())), settings)
        except (IdentifiabilityError, gates.AdequacyError) as exc:  # a model the data cannot fit; the next may
            if len(models) == 1 and model is models[0]:
                raise
            failed[model.name] = str(exc)

    _check_laws(settings.laws, models)
    statics = [m for m in models if not m.dynamic]
    dynamics = [m for m in models if m.dynamic]
    choice = []
    for model in statics:
        attempt(model)
    best_static = min((n for n in fits), key=lambda n: fits[n]["compare"]["bic"], default=None)
    if dynamics and best_static is not None and fits[best_static]["compare"]["nrmse_pct"] < registry.DYNAMIC_MARGIN_PCT:
        choice.append(f"model choice: the dynamic models were not tried: the static {best_static} model leaves NRMSE "
                      f"{fits[best_static]['compare']['nrmse_pct']:.3g} %, less than the "
                      f"{registry.DYNAMIC_MARGIN_PCT:g}-point margin a dynamic model must gain")
        dynamics = []
    elif dynamics and best_static is not None and settings.model == registry.AUTO:
        from isu_bench.identify.models.dynamic import loop_gain

        gain = loop_gain(_fitted_series(fits[best_static]["fit"]))
        if gain < registry.LOOP_SCREEN_PCT:
            choice.append(f"model choice: the dynamic models were not tried: the static {best_static} model's residual "
                          f"holds no loop (its two sides of the stroke at one speed differ by {gain:.2g} NRMSE points, "
                          f"less than {registry.LOOP_SCREEN_PCT:g}); --model NAME fits one")
            dynamics = []
    if settings.model is None and unit is None and best_static is not None:  # the default: say when a loop is left
        from isu_bench.identify.models.dynamic import loop_gain

        gain = loop_gain(_fitted_series(fits[best_static]["fit"]))
        if gain >= registry.DYNAMIC_MARGIN_PCT:
            choice.append(f"model choice: the static {best_static} model's residual holds a loop (its two sides of the "
                          f"stroke at one speed differ by {gain:.2g} NRMSE points): --model auto weighs the dynamic "
                          f"models (lag, maxwell, bouc-wen, spencer) against it")
    for model in dynamics:
        attempt(model)
    if not fits:
        raise IdentifiabilityError("no model could be fitted: " + "; ".join(f"{n}: {why}" for n, why in failed.items()))
    best = min(fits, key=lambda n: fits[n]["compare"]["bic"])
    fitted_dynamic = [m.name for m in dynamics if m.name in fits]
    if best_static is not None and fitted_dynamic:
        best_dynamic = min(fitted_dynamic, key=lambda n: fits[n]["compare"]["bic"])
        s_nrmse, d_nrmse = fits[best_static]["compare"]["nrmse_pct"], fits[best_dynamic]["compare"]["nrmse_pct"]
        if registry.dynamic_wins(s_nrmse, d_nrmse):
            best = best_dynamic
            choice.append(f"model choice: kept the dynamic {best_dynamic} model (the best dynamic one by BIC): NRMSE "
                          f"{d_nrmse:.3g} % against the static {best_static} model's {s_nrmse:.3g} %, more than the "
                          f"{registry.DYNAMIC_MARGIN_PCT:g}-point margin")
        else:
            best = best_static
            choice.append(f"model choice: kept the static {best_static} model: the best dynamic one by BIC, "
                          f"{best_dynamic}, leaves NRMSE {d_nrmse:.3g} % against {s_nrmse:.3g} %, less than the "
                          f"{registry.DYNAMIC_MARGIN_PCT:g}-point margin better")
    chosen = fits[best]
    chosen["notes"] = choice
    gates.check_refusals(best, chosen["section"]["adequacy"], chosen["fit"].solution)
    better = None
    if gates.adequacy_warnings(best, chosen["section"]["adequacy"]) and len(models) == 1:
        # the model asked for describes the data poorly: would another do better?
        others = [m for m in registry.dampers(registry.AUTO, unit_given=unit is not None)
                  if m.name != best and not m.dynamic and not chosen["model"].dynamic]
        for model in others:
            attempt(model)
        rivals = [fits[m.name]["compare"] | {"name": m.name} for m in others if m.name in fits]
        rivals = [r for r in rivals if r["r2"] > chosen["compare"]["r2"]]
        better = max(rivals, key=lambda r: r["r2"]) if rivals else None
    poor = gates.adequacy_warnings(best, chosen["section"]["adequacy"], better)
    peaks = gates.peak_check(_fitted_series(chosen["fit"]))
    poor += gates.peak_warnings(best, peaks)
    chosen["section"]["adequacy"]["peaks"] = peaks
    chosen["section"]["adequacy"]["warnings"] = poor
    chosen["warnings"] = chosen["warnings"] + poor
    if held_out:
        _validate(chosen, held_out)
    comparison = [{"name": n, **fits[n]["compare"], "chosen": n == best, "failed": None,
                   "parameters_estimated": fits[n]["fit"].solution.n_estimated,
                   "adequacy": fits[n]["section"]["adequacy"],
                   "parameters": {e.name: e.to_dict() for e in fits[n]["fit"].solution.estimates}} for n in fits]
    comparison += [{"name": n, "chosen": False, "failed": why} for n, why in failed.items()]
    return chosen, comparison, spring


def _validate(chosen: dict, held_out) -> None:
    """The held-out runs predicted free-run by the chosen model: its section's ``validation``."""
    model = chosen["model"]
    if not model.dynamic:
        chosen["notes"].append(f"--validate: the {len(held_out)} held-out run(s) were left out of the fit; the static "
                               f"{model.name} model kept is not run free on them (only a dynamic model predicts runs)")
        return
    from isu_bench.identify.models.dynamic import scores_only

    chosen["section"]["validation"] = scores_only(chosen["fit"].predict(held_out))
    pooled = chosen["section"]["validation"]["pooled"]
    if pooled["nrmse_pct"] is None or pooled["r2"] is None:
        chosen["warnings"] = [*chosen["warnings"], f"--validate: the {model.name} model's free run on the held-out "
                                                   f"runs is not finite"]
        return
    chosen["notes"].append(f"--validate: {len(held_out)} held-out run(s) predicted free-run by the {model.name} model: "
                           f"pooled NRMSE {pooled['nrmse_pct']:.3g} %, R^2 {pooled['r2']:.4f}")


def _fitted_series(fit) -> list:
    """Per damping record: (record, the force fitted, the model's force; NaN where not fitted)."""
    residuals = np.concatenate(fit.solution.residuals)
    out, k = {}, 0
    for p in fit.pieces:
        rec = p.record
        if rec.path not in out:
            out[rec.path] = (rec, np.asarray(fit.measured(rec), dtype=float), np.full(rec.samples, np.nan))
        _, measured, modelled = out[rec.path]
        n = int(np.count_nonzero(p.mask))
        modelled[p.mask] = measured[p.mask] - residuals[k : k + n]
        k += n
    return list(out.values())


def _fit_one(model, records, context, settings: FitSettings) -> dict:
    """One damper model fitted through its entry: estimator, fit record, summary, statistics in newtons, warnings."""
    context = dataclasses.replace(context, friction=model.friction_for(settings.friction))
    fit = model.estimator.from_context(context).fit(model.records_for(records))
    section = model.summary(fit, residual_points=settings.residual_points)
    y = np.concatenate([fit.measured(p.record)[p.mask] for p in fit.pieces])
    r = np.concatenate(fit.solution.residuals)
    s = fit_statistics(y, r, fit.solution.n_estimated)
    compare = {k: s[k] for k in ("r2", "nrmse_pct", "aic", "bic", "observations")}
    warnings = (gates.solver_warnings(f"damper ({model.name})", fit.solution)
                + gates.identifiability_warnings(f"damper ({model.name})", fit.solution) + list(fit.warnings))
    return {"model": model, "fit": fit, "section": section, "compare": compare, "warnings": warnings}


def _context(unit, damping_raw, damper_section, settings: FitSettings) -> dict:
    """What was tested: an ISU or another damper, and whether the runs are the paper's damping test on an ISU."""
    paper = False
    if unit is not None and damping_raw and damper_section:
        d = test_conditions()["damping"]
        paper = all(abs(r.conditions["frequency_Hz"] / d["frequency_Hz"] - 1) < 0.02
                    and abs(r.conditions["amplitude_mm"] / d["amplitude_mm"] - 1) < 0.02 for r in damping_raw
                    if r.conditions.get("frequency_Hz") and r.conditions.get("amplitude_mm"))
    name = settings.name or (unit.name if unit is not None else "damper")
    return {"kind": "isu" if unit is not None else "damper", "paper": bool(paper), "name": name}


def _flags_record(flags, records) -> list[dict]:
    """The conditions given on the command line per file, so that the report reads the files as the fit did."""
    per_file = flags if isinstance(flags, list) else [flags or ConditionFlags()] * len(records)
    return [{"path": str(r.path), **{k: v for k, v in dataclasses.asdict(f).items() if v is not None}}
            for r, f in zip(records, per_file)]


def _valve_section(valve_model, valve_fit, unit: Unit | None) -> dict | None:
    if valve_fit is not None:
        return valve_model.summary(valve_fit)
    if unit is None:
        return None
    ch = ValveCharacteristic.from_unit(unit)
    return {"source": "unit valve table", "detail": ch.detail, "openings_mm": [float(o * 1e3) for o in ch.openings],
            "c_v": [float(c) for c in ch.c_v], "c_v_unit": "m^3/(s Pa^0.5)"}


VELOCITY_TEXT = ("the velocity column, smoothed (Savitzky-Golay, cubic, 5 % of the period) when noisy; else the stroke "
                 "differentiated by the same filter; the friction's shape averaged over the velocity's remaining noise")


def _separation_text(spring, friction: str, unit: Unit | None) -> dict:
    """What was taken out of the measured force before the damper model saw it, in words for a reader."""
    if unit is None:
        return {"spring": {"spring": "none", "text": "nothing taken out: no unit, so no gas spring; the model's constant "
                                                      "force and linear stiffness take the gas force"},
                "stops": "none (no unit)", "velocity": VELOCITY_TEXT, "friction": friction,
                "text": separation.READER_TEXT_NO_UNIT}
    return {"spring": spring.describe(), "stops": separation.STOPS_TEXT, "friction": friction, "velocity": VELOCITY_TEXT,
            "text": separation.READER_TEXT}


def _law_warnings(law: dict) -> list[str]:
    if law.get("reason"):
        return [f"spring fit: no law m(f): {law['reason']}"]
    out = [f"spring fit: {e.name} of the law m(f) has no standard error ({e.note})" for e in law["estimates"] if e.stderr is None]
    if not law["solver"]["converged"]:
        out.append(f"spring fit: the solver of the law m(f) did not converge ({law['solver']['message']})")
    if law.get("p_value") is not None and law["p_value"] < 0.01:
        out.append(f"spring fit: the law m(f) does not describe the m per condition within their errors "
                   f"(chi2 = {law['chi2']:.4g} for {law['dof']} degrees of freedom, p = {law['p_value']:.2g})")
    return out


def _unit_section(unit: Unit, relative_to: Path) -> dict:
    isu = Isu(unit)
    ref = unit_reference(unit, relative_to)
    return {
        "name": ref["name"], "sha256": ref["sha256"], "file": ref["file"],
        "damper_area_m2": unit.damper_area, "lever_mid_stroke": float(isu.damper_lever(0.0)),
        "max_current_A": unit.valve.max_current,
    }


def _from(path: Path, folder: Path) -> str | None:
    """``path`` relative to fit.json's folder (POSIX separators), or None on another drive."""
    try:
        return Path(os.path.relpath(Path(path).resolve(), Path(folder).resolve())).as_posix()
    except ValueError:
        return None


def _provenance(records, unit: Unit | None, command, relative_to: Path) -> dict:
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    inputs, seen = [], {}
    for r in records:  # one entry per file: the parts a file was cut into on reading share it
        path = base_path(r.path) if r.part is not None else r.path
        if path in seen:
            seen[path]["samples"] += r.samples
            continue
        seen[path] = {"path": str(path), "from_fit": _from(path, relative_to), "sha256": r.sha256, "program": r.program,
                      "samples": r.samples, "columns": {k: s.described for k, s in r.columns.items()}}
        inputs.append(seen[path])
    return {
        "command": command,
        "inputs": inputs,
        "unit_file": None if unit is None else unit_reference(unit, relative_to),
        "packages": versions,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
    }
