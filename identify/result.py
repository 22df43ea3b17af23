"""The result of a fit, in lmfit's manner: one frozen record with parameters, statistics, warnings and a report.

:class:`FitResult` is what :func:`identify.fit.fit_runs` returns and what a fit.json holds:

- :attr:`FitResult.parameters`: every parameter by id as an
  :class:`~identify.core.parameters.Estimate` (value, standard error, 95 % interval, unit,
  whether it sits at a bound, its start, and a note where an uncertainty is missing);
- :attr:`FitResult.statistics`: the goodness of fit of each part (valve, damper, spring);
- :attr:`FitResult.warnings`: what the fit cannot vouch for;
- :meth:`FitResult.to_dict`: fit.json's content (plain JSON types), :meth:`FitResult.from_dict`
  back; :meth:`FitResult.fit_report`: the text ``isu identify fit`` prints (value +- standard
  error (%), correlations, the reason an uncertainty is missing).

A Python user needs neither the command line nor fit.json::

    from identify.fit import fit_runs
    from rig.unit import load_unit

    result = fit_runs(["runs/"], unit=load_unit())
    print(result.fit_report())
    result.parameters["c_w[30C]"].value
"""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass, field
from types import MappingProxyType

from identify.core.parameters import Estimate


@dataclass(frozen=True, eq=False)
class FitResult:
    """A fit's result (see the module notes); build it with :meth:`from_dict`."""

    content: MappingProxyType = field(repr=False)
    parameters: MappingProxyType
    warnings: tuple

    @classmethod
    def from_dict(cls, data: dict) -> "FitResult":
        """The result of fit.json's content (a deep copy is kept: later changes to ``data`` do not reach it)."""
        data = copy.deepcopy(data)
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

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"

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
    lines.append("[[Fit]] " + ", ".join(f"{n} {p} run(s)" for p, n in sorted(programs.items()))
                 + (f" -> {out}" if out else ""))
    params = fit["parameters"]
    valve = fit["valve"]
    if valve.get("source") == "valve runs":
        st = valve["statistics"]
        lines.append(f"[[Valve]] c_v against opening, {st['observations']} samples, fit {st['fit_pct']:.4g} %, "
                     f"R^2 {st['r2']:.6f}")
        for name in valve["parameters"]:
            lines.append(parameter_line(name, params[name]))
        if valve.get("derating"):
            lines.append(f"    temperature derating: {valve['derating']['verdict']}")
    damper = fit.get("damper")
    if damper:
        st = damper["statistics"]
        solver = fit["method"]["damper"]["solver"]
        lines.append(
            f"[[Damper]] {st['observations']} samples, {st['parameters']} estimated, RMSE {st['rmse']:.4g} kN, "
            f"NRMSE {st['nrmse_pct']:.3g} %, R^2 {st['r2']:.6f}, {solver['iterations']} iterations ({solver['message']})"
        )
        lines.append(f"    scale: {fit['method']['scale']}")
        lines.append(f"    standard errors: {st['covariance']}")
        for b in damper["temperatures"]:
            for name in b["parameters"]:
                lines.append(parameter_line(name, params[name]))
        lines.append(parameter_line("F_c", params["F_c"]))
        for c in damper["currents"]:
            lines.append(parameter_line(c["parameter"], params[c["parameter"]]) + f"  (opening {c['opening_mm']:.4g} mm)")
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


def spring_report(fit: dict) -> list[str]:
    """The spring's part of the terminal report: gas volumes, m and F_c per condition, transitions, the law."""
    spring, params = fit["spring"], fit["parameters"]
    st, solver = spring["statistics"], spring["solver"]
    lines = [
        f"[[Spring]] {st['observations']} samples, {st['parameters']} estimated, RMSE {st['rmse']:.4g} kN, "
        f"NRMSE {st['nrmse_pct']:.3g} %, R^2 {st['r2']:.6f}, {solver['iterations']} iterations ({solver['message']})",
        f"    standard errors: {st['covariance']}",
    ]
    for name in spring["unit"]["parameters"]:
        lines.append(parameter_line(name, params[name]))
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
