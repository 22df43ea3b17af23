"""The fit of a set of runs, as ``isu identify fit`` does it: runs in, a :class:`~identify.result.FitResult` out.

:func:`fit_runs` reads the runs, fits the valve (c_v per opening, and per temperature when
the runs cover several), the gas spring (gas volumes, m and friction per pre-charge and
frequency, the law m(f); :mod:`identify.models.spring`) and the damper (c_w, K_w, c_h per
temperature, the seal friction) with c_v per current from the valve characteristic and,
when stiffness runs are among the inputs, the spring identified from them; each through its
entry of :mod:`identify.models.registry`. The result holds fit.json's content
(:mod:`identify.io.fitfile`). Which data pinned the damper's scale and which spring was
taken out are stated, and the fit is refused when nothing pins the scale (``--cv-source
none``, or ``valve-runs`` without valve runs) or the spring asked for is not there.
"""

from __future__ import annotations

import platform
import sys
from dataclasses import dataclass
from importlib import metadata

from identify.choices import CV_SOURCES, FRICTION_MODES, SPRING_SOURCES
from identify.errors import IdentifiabilityError
from identify.io.columns import ColumnMapping
from identify.io.fitfile import SCHEMA, SCHEMA_VERSION
from identify.io.records import ConditionFlags, check_unit_match, load_records
from identify.models import registry, separation
from identify.models.separation import UnitSpring, identified_spring
from identify.models.spring_summary import polytropic_law
from identify.models.valve import ValveCharacteristic
from identify.result import FitResult
from rig.model import Isu
from rig.runfiles import now_iso
from rig.unit import Unit

PACKAGES = ("isu-bench", "numpy", "scipy", "casadi", "pandas", "pyarrow", "pydantic")


@dataclass(frozen=True)
class FitSettings:
    """Settings of ``isu identify fit`` (see its --help)."""

    cv_source: str = "auto"
    spring: str = "auto"
    friction: str = "fit"
    temperature_bin: float = 5.0
    residual_points: int = 400

    def __post_init__(self):
        for name, value, choices in (("cv_source", self.cv_source, CV_SOURCES), ("spring", self.spring, SPRING_SOURCES),
                                     ("friction", self.friction, FRICTION_MODES)):
            if value not in choices:
                raise ValueError(f"{name} must be one of {', '.join(choices)}, not {value!r}")


def resolve_scale(source: str, valve_fit, unit: Unit) -> tuple[ValveCharacteristic, str]:
    """The valve characteristic that pins the damper's scale, and a sentence saying which."""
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


def damper_spring(source: str, spring_fit, law, unit: Unit):
    """The spring the damper fit takes out of the damping runs, and a warning when it is not the one asked for."""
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


def fit_runs(paths, *, unit: Unit, mapping: ColumnMapping | None = None, flags: ConditionFlags | None = None,
             settings: FitSettings | None = None, command: str | None = None) -> FitResult:
    """Fit the runs in ``paths``; the result's :meth:`~identify.result.FitResult.to_dict` is fit.json's content.

    Parameters
    ----------
    paths : list of path
        Run files, folders or campaign.json.
    unit : Unit
        The unit description (geometry, valve map, spring, stops).
    mapping : ColumnMapping, optional
        How a bench's own CSV columns map onto the run format's.
    flags : ConditionFlags or list of ConditionFlags, optional
        Conditions the files do not state (one for all, or one per file).
    settings : FitSettings, optional
    command : str, optional
        The command line, for provenance.
    """
    settings = settings or FitSettings()
    records, skipped = load_records(paths, unit=unit, mapping=mapping, flags=flags)
    valve_records = [r for r in records if r.program == "valve"]
    damping_records = [r for r in records if r.program == "damping"]
    stiffness_records = [r for r in records if r.program == "stiffness"]
    if not (valve_records or damping_records or stiffness_records):
        raise IdentifiabilityError("nothing to fit: no damping, stiffness or valve runs among the inputs")
    if settings.spring == "stiffness-runs" and damping_records and not stiffness_records:
        damper_spring(settings.spring, None, None, unit)  # refuses before any fitting
    warnings = check_unit_match(records, unit)
    notes = [f"{s.path.name}: not fitted ({s.reason})" for s in skipped]
    notes += [f"{r.path.name}: {n}" for r in records for n in r.notes]
    valve_model, spring_model, damper_model = (registry.get(n) for n in ("valve", "gas-spring", "isu-vane"))
    valve_fit = valve_model.estimator(temperature_bin=settings.temperature_bin).fit(valve_records) if valve_records else None
    parameters = {}
    if valve_fit is not None:
        for sol in (valve_fit.pooled, valve_fit.per_temperature):
            for e in (sol.estimates if sol is not None else ()):
                parameters[e.name] = e.to_dict()
        notes += valve_fit.notes
        warnings += _solver_warnings("valve", valve_fit.pooled)
    spring_section, method_spring, spring_fit, law = None, None, None, None
    if stiffness_records:
        spring_fit = spring_model.estimator(unit).fit(stiffness_records)
        law = polytropic_law(spring_fit)
        for e in (*spring_fit.solution.estimates, *law.get("estimates", ())):
            parameters[e.name] = e.to_dict()
        spring_section = spring_model.summary(spring_fit, law=law)
        notes += list(spring_fit.notes)
        warnings += _solver_warnings("spring", spring_fit.solution) + _identifiability_warnings("spring", spring_fit.solution)
        warnings += _law_warnings(law)
        warnings += [f"{r.path.name}: the sidecar marks the run as incomplete" for r in stiffness_records if not r.complete]
        method_spring = {"model": spring_model.notes, "solver": spring_fit.solution.report.to_dict()}
    damper_section, method_damper = None, None
    scale_text = None
    if damping_records:
        characteristic, scale_text = resolve_scale(settings.cv_source, valve_fit, unit)
        spring, spring_note = damper_spring(settings.spring, spring_fit, law, unit)
        if spring_note:
            warnings.append(spring_note)
        estimator = damper_model.estimator(unit, spring=spring, friction=settings.friction,
                                           temperature_bin=settings.temperature_bin)
        fit = estimator.fit(damping_records, characteristic)
        for e in fit.solution.estimates:
            parameters[e.name] = e.to_dict()
        damper_section = damper_model.summary(fit, residual_points=settings.residual_points)
        notes += list(fit.notes)
        warnings += _solver_warnings("damper", fit.solution) + _identifiability_warnings("damper", fit.solution)
        warnings += [f"{r.path.name}: the sidecar marks the run as incomplete" for r in damping_records if not r.complete]
        method_damper = {"separation": _separation_text(spring, settings.friction, unit),
                         "solver": fit.solution.report.to_dict()}
    return FitResult.from_dict({
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "created": now_iso(),
        "unit": _unit_section(unit),
        "method": {
            "model": f"{damper_model.name}: {damper_model.equation}; {valve_model.name}: {valve_model.equation}",
            "casadi": "residual built once per model structure as an MX graph over 2048-sample chunks, mapped over "
                      "blocks of chunks on two threads; data passed in through casadi's buffer interface; J'J and J'r "
                      "from casadi's AD; bounded Levenberg-Marquardt on them (identify/core/problem.py, "
                      "identify/core/solver.py)",
            "scale": scale_text,
            "cv_source": settings.cv_source,
            "spring_source": settings.spring,
            "friction": settings.friction,
            "temperature_bin_K": settings.temperature_bin,
            "damper": method_damper,
            "spring": method_spring,
        },
        "parameters": parameters,
        "valve": _valve_section(valve_fit, unit),
        "damper": damper_section,
        "spring": spring_section,
        "warnings": warnings,
        "notes": notes,
        "provenance": _provenance(records, skipped, unit, command),
    })


def _valve_section(valve_fit, unit: Unit) -> dict:
    if valve_fit is not None:
        return {"source": "valve runs", **valve_fit.to_dict()}
    ch = ValveCharacteristic.from_unit(unit)
    return {"source": "unit valve table", "detail": ch.detail, "openings_mm": [float(o * 1e3) for o in ch.openings],
            "c_v": [float(c) for c in ch.c_v], "c_v_unit": "m^3/(s Pa^0.5)"}


def _separation_text(spring, friction: str, unit: Unit) -> dict:
    return {
        "spring": spring.describe(),
        "stops": "the unit's bump and rebound stop model (rig.model.Isu.stops) subtracted; zero inside the travel",
        "friction": {
            "fit": f"fitted with the damper: F_c tanh(v/v_s) at the wheel, one F_c for all runs, v_s = "
                   f"{unit.friction.smoothing_speed * 1e3:g} mm/s from the unit",
            "unit": f"the unit's F_c = {unit.friction.coulomb_force:g} N, v_s = {unit.friction.smoothing_speed * 1e3:g} mm/s",
            "none": "not modelled: the seal friction is counted into the damper's force",
        }[friction],
        "velocity": "the velocity column, smoothed (Savitzky-Golay, cubic, 5 % of the period) when noisy; else the "
                    "stroke differentiated by the same filter; the friction's tanh averaged over the remaining noise",
        "text": " ".join((separation.__doc__ or "").split()),
    }


def _solver_warnings(what: str, solution) -> list[str]:
    out = []
    if not solution.report.converged:
        out.append(f"{what} fit: the solver did not converge ({solution.report.message})")
    for e in solution.estimates:
        if e.at_bound:
            out.append(f"{what} fit: {e.name} = {e.value:.6g} {e.unit} sits at its bound; it has no standard error")
    return out


def _identifiability_warnings(what: str, solution) -> list[str]:
    out = []
    ident = solution.identifiability_dict()
    if ident["rank_deficient"]:
        out.append(
            f"{what} fit: the Jacobian is rank deficient (singular-value ratio {ident['singular_value_ratio']:.2e}); "
            f"not identifiable from these data: {', '.join(ident['unidentifiable'])}"
        )
    for pair in solution.correlation_dict()["flagged"]:
        out.append(f"{what} fit: {pair['a']} and {pair['b']} are correlated (rho = {pair['rho']:+.3f}, |rho| > 0.9)")
    return out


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





def _unit_section(unit: Unit) -> dict:
    isu = Isu(unit)
    return {
        "file": str(unit.path), "sha256": unit.sha256, "name": unit.name,
        "damper_area_m2": unit.damper_area, "lever_mid_stroke": float(isu.damper_lever(0.0)),
        "max_current_A": unit.valve.max_current,
    }


def _provenance(records, skipped, unit: Unit, command) -> dict:
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    inputs = [
        {"path": str(r.path), "sha256": r.sha256, "program": r.program, "samples": r.samples, "fitted": True,
         "columns": {k: s.described for k, s in r.columns.items()}}
        for r in records
    ] + [{"path": str(s.path), "sha256": s.sha256, "program": s.program, "fitted": False, "reason": s.reason}
         for s in skipped]
    return {
        "command": command,
        "inputs": inputs,
        "unit_file": {"path": str(unit.path), "sha256": unit.sha256},
        "packages": versions,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
    }
