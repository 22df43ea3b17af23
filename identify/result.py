"""The result of a fit, in lmfit's manner: one frozen record with parameters, statistics, warnings and a report.

:class:`FitResult` is what :func:`isu_bench.identify.fit.fit_runs` returns and what a fit.json holds:

- :attr:`FitResult.parameters`: every parameter by id as an
  :class:`~isu_bench.identify.core.parameters.Estimate` (value, standard error, 95 % interval, unit,
  whether it sits at a bound, its start, and a note where an uncertainty is missing);
- :attr:`FitResult.statistics`: the goodness of fit of each part (valve, damper, spring);
- :attr:`FitResult.warnings`: what the fit cannot vouch for;
- :meth:`FitResult.to_dict`: fit.json's content (plain JSON types), :meth:`FitResult.from_dict`
  back; :meth:`FitResult.fit_report`: the text ``isu identify fit`` prints (value +- standard
  error (%), correlations, the reason an uncertainty is missing).

A Python user needs neither the command line nor fit.json::

    from isu_bench.identify.fit import fit_runs
    from isu_bench.rig.unit import load_unit

    result = fit_runs(["runs/"], unit=load_unit())
    print(result.fit_report())
    result.parameters["c_w[30C]"].value
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from types import MappingProxyType

from isu_bench.identify.core.parameters import Estimate
from isu_bench.rig.fileio import json_bytes


@dataclass(frozen=True, eq=False)
class FitResult:
    """A fit's result (see the module notes); build it with :meth:`from_dict`."""

    content: MappingProxyType = field(repr=False)
    parameters: MappingProxyType
    warnings: tuple

    @classmethod
    def from_dict(cls, data: dict) -> "FitResult":
        """The result of fit.json's content (a deep copy is kept: later changes to ``data`` do not reach it)."""
        return cls.wrap(copy.deepcopy(data))

    @classmethod
    def wrap(cls, data: dict) -> "FitResult":
        """The result of a content the caller gives up (the fit's own, freshly built): kept as it is, not copied."""
        params = {name: Estimate.from_dict(name, rec) for name, rec in data.get("parameters", {}).items()}
        return cls(content=MappingProxyType(data), parameters=MappingProxyType(params),
                   warnings=tuple(data.get("warnings", ())))

    @property
    def statistics(self) -> dict:
        """Goodness of fit per part that was fitted (``valve``, ``damper``, ``spring``): RMSE, NRMSE, R^2, AIC, BIC."""
        out = {}
        for part in ("valve", "damper", "spring"):
            section = self.content.get(part)
            if isinstance(section, dict) and section.get("statistics"):
                out[part] = copy.deepcopy(section["statistics"])
        return out

    def to_dict(self) -> dict:
        """fit.json's content (a copy: plain JSON types)."""
        return copy.deepcopy(dict(self.content))

    def json_bytes(self) -> bytes:
        """fit.json's bytes (no copy of the content is made)."""
        return json_bytes(dict(self.content))

    def to_json(self) -> str:
        return self.json_bytes().decode()

    def fit_report(self, *, out=None) -> str:
        """The terminal report ``isu identify fit`` prints; ``out`` names the fit.json it went to."""
        return fit_report(self.content, out=out)

    def __getitem__(self, key):
        return self.content[key]


def _fmt(x, digits=5):
    return "n/a" if x is None else f"{x:.{digits}g}"


def parameter_line(name: str, p: dict) -> str:
    value, se = p["value"], p["stderr"]
    if se is not None and value:
        spread = f"+/- {se:.2g} ({100 * abs(se / value):.2g} %)"
    elif se is not None:
        spread = f"+/- {se:.2g}"
    else:
        spread = f"({p['note']})" if p.get("note") else "(no standard error)"
    labels = p.get("labels", {})
    where = f"  at {labels['temperature_measured_C']:.4g} C" if "temperature_measured_C" in labels else ""
    return f"    {name:<18s} = {_fmt(value, 6):>12s} {spread} {p['unit']}{where}"


def fit_report(fit: dict, *, out=None) -> str:
    lines = []
    prov = fit["provenance"]
    programs = {}
    for item in prov["inputs"]:
        programs[item["program"]] = programs.get(item["program"], 0) + 1
    context = fit.get("context") or {}
    lines.append(f"[[Fit]] {context.get('name', '')}: " if context.get("name") else "[[Fit]] ")
    lines[-1] += (", ".join(f"{n} {p} run(s)" for p, n in sorted(programs.items())) + (f" -> {out}" if out else ""))
    lines += conditioning_report(fit)
    params = fit["parameters"]
    valve = fit.get("valve") or {}
    if valve.get("source") == "valve runs":
        st = valve["statistics"]
        lines.append(f"[[Valve]] c_v against opening, {st['observations']} samples, fit {st['fit_pct']:.4g} %, "
                     f"R^2 {st['r2']:.6f}")
        for name in valve["parameters"]:
            lines.append(parameter_line(name, params[name]))
        if valve.get("derating"):
            lines.append(f"    temperature derating: {valve['derating']['verdict']}")
    if fit.get("models") and len(fit["models"]) > 1:
        lines += models_report(fit["models"])
    damper = fit.get("damper")
    if damper:
        lines += LAYOUTS.get(damper.get("layout"), head_report)(fit)
        flagged = damper["correlation"]["flagged"]
        lines.append("[[Correlations]] " + ("none with |rho| > 0.9" if not flagged else ""))
        for pair in flagged:
            lines.append(f"    C({pair['a']}, {pair['b']}) = {pair['rho']:+.3f}")
        ident = damper["identifiability"]
        lines.append(f"    singular-value ratio of the scaled Jacobian: {ident['singular_value_ratio']:.3g}"
                     + (" (rank deficient)" if ident["rank_deficient"] else ""))
    spring = fit.get("spring")
    if spring:
        lines += spring_report(fit)
    if fit["warnings"]:
        lines.append("[[Warnings]]")
        lines += [f"    {w}" for w in fit["warnings"]]
    return "\n".join(lines)


def conditioning_report(fit: dict) -> list[str]:
    """One line per conditioned run: its steady window, signs, zero, frequency and temperature."""
    runs = (fit.get("conditioning") or {}).get("runs") or []
    if not runs:
        return []
    lines = ["[[Conditioning]] steady window, signs, stroke zero, frequency, temperature per run"]
    for c in runs:
        w, T = c["window"], c.get("temperature")
        temp = "" if not T else (f", {T['range_C'][0]:.4g} C" if T["range_C"][0] == T["range_C"][1]
                                 else f", {T['range_C'][0]:.4g}-{T['range_C'][1]:.4g} C")
        flips = f", flipped {'+'.join(c['flips'])}" if c["flips"] else ""
        lines.append(f"    {c['file']}: {w['cycles']} cycles {w['start_s']:.4g}-{w['end_s']:.4g} s ({w['how']}), "
                     f"{c['frequency_Hz']['value']:.4g} Hz, +-{c['amplitude_mm']['value']:.4g} mm, zero "
                     f"{c['stroke_zero']['offset_mm']:.4g} mm ({c['stroke_zero']['mode']}){flips}{temp}, "
                     f"{c['energy_J_per_cycle']:.4g} J per cycle")
    return lines


def models_report(models: list) -> list[str]:
    lines = ["[[Models]] compared by BIC (residuals in newtons)",
             f"    {'model':<12s} {'params':>6s} {'R^2':>10s} {'NRMSE %':>8s} {'AIC':>14s} {'BIC':>14s}"]
    for m in sorted(models, key=lambda m: (m.get("failed") is not None, m.get("bic") or 0.0)):
        if m.get("failed"):
            lines.append(f"    {m['name']:<12s} failed: {m['failed']}")
            continue
        lines.append(f"    {m['name']:<12s} {m['parameters_estimated']:>6d} {m['r2']:>10.6f} {m['nrmse_pct']:>8.3g} "
                     f"{m['aic']:>14.6g} {m['bic']:>14.6g}" + ("   <- kept" if m["chosen"] else ""))
    return lines


def _damper_head(fit: dict, second: str) -> list[str]:
    """The damper fit's first lines: its size and statistics, ``second``, the standard errors, the adequacy."""
    damper = fit["damper"]
    st, solver = damper["statistics"], fit["method"]["damper"]["solver"]
    title = fit["method"]["damper"].get("title")
    return [
        f"[[Damper]] {damper['model']}" + (f" ({title})" if title else "") + f": {st['observations']} samples, "
        f"{st['parameters']} estimated, RMSE {st['rmse']:.4g} {st.get('unit', 'N')}, NRMSE {st['nrmse_pct']:.3g} %, R^2 {st['r2']:.6f}, {solver['iterations']} "
        f"iterations ({solver['message']})",
        f"    {second}",
        f"    standard errors: {st['covariance']}",
        *_adequacy_line(damper),
    ]


def vane_report(fit: dict) -> list[str]:
    damper, params = fit["damper"], fit["parameters"]
    lines = _damper_head(fit, f"scale: {fit['method']['damper']['scale']}")
    for b in damper["temperatures"]:
        for name in b["parameters"]:
            lines.append(parameter_line(name, params[name]))
    lines += [parameter_line(name, params[name]) for name in ("F_c", "mu_p", "F_0") if name in params]
    for c in damper["currents"]:
        lines.append(parameter_line(c["parameter"], params[c["parameter"]]) + f"  (opening {c['opening_mm']:.4g} mm)")
    return lines


def generic_report(fit: dict) -> list[str]:
    damper, params = fit["damper"], fit["parameters"]
    lines = _damper_head(fit, fit["method"]["damper"]["equation"])
    for g in damper["groups"]:
        where = ", ".join(x for x in (g["setting"], None if g["temperature_C"] is None else
                                      f"{g['temperature_measured_C']:.4g} C measured") if x)
        lines.append(f"  [{g['label'] or 'all runs'}] {where or 'one setting, temperature unknown'}: "
                     f"{len(g['runs'])} run(s), R^2 {g['statistics']['r2']:.5f}")
        for name in g["parameters"]:
            lines.append(parameter_line(name, params[name]))
    return lines


def head_report(fit: dict) -> list[str]:
    """A damper section of a layout without a renderer here: its statistics, and the chosen model's parameters."""
    params = fit["parameters"]
    chosen = next((m for m in fit.get("models") or () if m.get("chosen")), {})
    return (_damper_head(fit, fit["method"]["damper"]["equation"])
            + [parameter_line(name, params[name]) for name in chosen.get("parameters", {}) if name in params])


def dynamic_report(fit: dict) -> list[str]:
    """A dynamic model's part: its scheme, its groups' parameters per current with their laws, the held-out scores."""
    damper, params = fit["damper"], fit["parameters"]
    lines = _damper_head(fit, fit["method"]["damper"]["equation"])
    lines.append(f"    free run ({damper['scheme']}; {damper['settle_cycles']} settling cycle(s) before each run)")
    for g in damper["groups"]:
        laws = {s: law["law"] for s, law in g["laws"].items() if law["law"] != "independent"}
        currents = [c for c in g["currents_A"] if c is not None]
        lines.append(f"  [{g['label'] or 'all runs'}] {len(g['runs'])} run(s)"
                     + (f" at {', '.join(f'{c:g}' for c in currents)} A" if currents else "")
                     + (f"; laws of the current: {', '.join(f'{s} {n}' for s, n in laws.items())}" if laws else ""))
        for law in g["laws"].values():
            for name in law["parameters"]:
                lines.append(parameter_line(name, params[name]))
    for text in damper["fixed"]:
        lines.append(f"    fixed: {text}")
    held = damper.get("validation")
    if held:
        p = held["pooled"]
        lines.append(f"[[Held out]] {len(held['runs'])} run(s) predicted free-run: pooled NRMSE {_fmt(p['nrmse_pct'], 3)} %, "
                     f"R^2 {_fmt(p['r2'], 5)}")
        for r in held["runs"]:
            lines.append(f"    {r['file']}: NRMSE {_fmt(r['nrmse_pct'], 3)} %, R^2 {_fmt(r['r2'], 5)}, RMSE "
                         f"{_fmt(r['rmse_n'], 4)} N")
    return lines


LAYOUTS = {"vane": vane_report, "generic": generic_report, "dynamic": dynamic_report}  # a damper section's layout -> its part of the report


def _adequacy_line(damper: dict) -> list[str]:
    a = damper.get("adequacy")
    if not a:
        return []
    unit = a.get("unit", "")
    return [f"    adequacy: R^2 {a['r2']:.5f}, NRMSE {a['nrmse_pct']:.3g} %, residual asymmetry "
            f"{a['residual_asymmetry_pct']:+.3g} % (compression RMS {a['rms_residual_compression']:.4g} {unit}, rebound "
            f"{a['rms_residual_rebound']:.4g} {unit}), lag-1 autocorrelation {a['lag1_autocorrelation']:.3g}"]


def spring_report(fit: dict) -> list[str]:
    """The spring's part of the terminal report: gas volumes and mu_p, m and F_c per condition, transitions, the law."""
    spring, params = fit["spring"], fit["parameters"]
    st, solver = spring["statistics"], spring["solver"]
    lines = [
        f"[[Spring]] {st['observations']} samples, {st['parameters']} estimated, RMSE {st['rmse']:.4g} kN, "
        f"NRMSE {st['nrmse_pct']:.3g} %, R^2 {st['r2']:.6f}, {solver['iterations']} iterations ({solver['message']})",
        f"    standard errors: {st['covariance']}",
    ]
    for name in spring["unit"]["parameters"]:
        lines.append(parameter_line(name, params[name]))
    shared = {c["parameters"].get("mu_p") for c in spring["conditions"]} - {None}
    lines += [parameter_line(name, params[name]) for name in sorted(shared)]
    unit = spring["unit"]
    lines.append(f"    heights: h_main = {_fmt(unit['h_main_mm']['value'])} mm, h_f0 = {_fmt(unit['h_f0_mm']['value'])} mm"
                 + ("" if unit["sub_identifiable"] else f" ({unit['note']})"))
    for c in spring["conditions"]:
        t = c["transition"]
        where = (f"transition at {_fmt(t['wheel_travel_mm'])} +/- {_fmt(t['wheel_travel_stderr_mm'], 2)} mm wheel travel"
                 if t["identifiable"] else f"transition beyond the stroke's {t['beyond']} end (not identifiable)")
        lines.append(f"    {c['label']}: {where}")
        for key in ("m", "F_c"):
            lines.append("    " + parameter_line(c["parameters"][key], params[c["parameters"][key]]))
    law = spring["law"]
    if law.get("reason"):
        lines.append(f"[[Law m(f)]] not fitted: {law['reason']}")
    else:
        lines.append(f"[[Law m(f)]] {law['form']}; chi2 {law['chi2']:.4g} for {law['dof']} dof (p = {_fmt(law['p_value'], 3)})")
        for name in law["parameters"]:
            lines.append(parameter_line(name, params[name]))
    return lines
