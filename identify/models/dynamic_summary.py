"""What a dynamic damper fit gives fit.json and the report beyond its record: plain JSON-ready dicts, SI units.

Built on :func:`~isu_bench.identify.models.dynamic.dynamic_section` (the record a prediction is
rebuilt from), for the ``dynamic`` layout:

- ``statistics``: of the free-run force over every sample (R^2, NRMSE, AIC, BIC, the covariance's
  kind), as the other layouts give them (the record's per-run free-run scores are ``scores``);
- ``adequacy``: what the fit's gates read (:func:`isu_bench.identify.core.stats.adequacy`), of
  the free-run force;
- ``loops``: per run its mean steady cycle (stroke, speed, measured force with its spread over
  the cycles, the model's free-run force), the loop a bench draws;
- ``backbones``: per group and fitted current the backbone plus the friction against speed (what a
  dyno sheet plots: no gas force, no stiffness, no state), with its standard error by the delta
  method through the parameters' laws, over the speeds the group's runs reached;
- ``laws``: per group and parameter its law, its fitted nodes (value and standard error) and its
  value on a grid of currents between the fitted ones (where the law gives one);
- ``residuals``: a few hundred residual samples per run, as the other layouts keep them;
- ``autocorrelation`` of the residuals.
"""

from __future__ import annotations

import numpy as np

from isu_bench.identify.core.numbers import rounded, rounded_list
from isu_bench.identify.core.stats import adequacy, autocorrelation, rounded_statistics
from isu_bench.identify.io.conditioning import mean_cycle
from isu_bench.identify.models.dynamic import DynamicFit, backbone_force, dynamic_section, run_parameters

CURVE_POINTS = 41
LAW_POINTS = 21
LOOP_POINTS = 200


def summary(fit: DynamicFit, *, residual_points: int = 400) -> dict:
    """fit.json's ``damper`` section of a dynamic model (the ``dynamic`` layout: see the module notes)."""
    setup, sol = fit.setup, fit.solution
    section = dynamic_section(fit)
    y = np.concatenate([r.force for r in setup.runs])
    res = list(sol.residuals)
    v = np.concatenate([r.speed for r in setup.runs])
    r = np.concatenate(res)
    u = sol.uncertainty
    stats = rounded_statistics(y, r, sol.n_estimated, scale=1.0, unit="N")
    stats["residual_sd_N"] = rounded(np.sqrt(u.sigma2))
    stats["covariance"] = (f"Newey-West, Bartlett kernel, {sol.hac_lags} lags" if u.method == "newey-west"
                           else "s^2 (J'J)^-1 (white residuals)")
    section["statistics"] = stats
    section["adequacy"] = adequacy(y, r, v > 0, res) | {"unit": "N"}
    section["loops"] = loops(fit)
    section["backbones"] = backbones(fit)
    section["laws_by_current"] = laws_by_current(fit)
    section["residuals"] = residual_samples(fit, residual_points)
    section["autocorrelation"] = autocorrelation(res, 50)
    return section


def loops(fit: DynamicFit) -> list[dict]:
    """Per run the mean steady cycle of stroke, speed, measured and model force (see the module notes)."""
    out = []
    for r, model in zip(fit.setup.runs, fit.model_force):
        rec = r.record
        if rec.cycles is None or len(rec.cycles) < 2:
            continue
        m = mean_cycle(rec, {"stroke": r.stroke, "speed": r.speed, "force": r.force, "model": model},
                       points=LOOP_POINTS)
        out.append({"file": r.name, "setting": r.setting, "current_A": r.current, "cycles": m["cycles"],
                    "stroke_mm": rounded_list(m["stroke"][0] * 1e3), "speed_m_s": rounded_list(m["speed"][0]),
                    "force_N": rounded_list(m["force"][0]), "force_std_N": rounded_list(m["force"][1]),
                    "model_N": rounded_list(m["model"][0])})
    return out


def _covariance(sol) -> np.ndarray:
    C = np.nan_to_num(np.array(sol.uncertainty.covariance, dtype=float))
    for i, spec in enumerate(sol.specs):
        if not spec.vary:
            C[i, :] = 0.0
            C[:, i] = 0.0
    return C


def _band(function, theta: np.ndarray, C: np.ndarray, scales) -> tuple[np.ndarray, np.ndarray]:
    """``function(theta)`` and its standard error by the delta method (central differences)."""
    value = np.asarray(function(theta), dtype=float)
    used = [i for i in range(theta.size) if C[i, i] > 0]
    G = np.zeros((value.size, len(used)))
    for j, i in enumerate(used):
        h = 1e-6 * max(abs(theta[i]), scales[i], 1e-12)
        up, down = theta.copy(), theta.copy()
        up[i] += h
        down[i] -= h
        G[:, j] = (np.asarray(function(up)) - np.asarray(function(down))) / (2 * h)
    Cu = C[np.ix_(used, used)]
    return value, np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", G, Cu, G), 0.0))


def backbones(fit: DynamicFit) -> list[dict]:
    """Per group and fitted current: the backbone plus the friction against speed, with its standard error."""
    setup, sol = fit.setup, fit.solution
    if not setup.kind.uses_backbone:
        return []
    theta = np.asarray(sol.x, dtype=float)
    C = _covariance(sol)
    scales = [s.scale for s in setup.specs]
    out = []
    for g, group_laws in zip(setup.groups, setup.laws):
        for level in g.currents:
            members = [setup.runs[i] for i in g.runs if _same(setup.runs[i].current, level)]
            vmax = max(float(np.max(np.abs(r.speed))) for r in members)
            grid = np.linspace(-vmax, vmax, CURVE_POINTS)

            def curve(x, grid=grid, group_laws=group_laws, level=level):
                p = run_parameters(group_laws, x, level)
                force = backbone_force(setup.backbone, grid, p)
                if "F_c" in p:
                    force = force + p["F_c"] * np.tanh(grid / setup.smoothing_speed)
                return force

            force, se = _band(curve, theta, C, scales)
            out.append({"group": g.label, "setting": g.setting, "temperature_C": g.temperature, "current_A": level,
                        "speed_m_s": rounded_list(grid), "force_N": rounded_list(force),
                        "force_stderr_N": rounded_list(se)})
    return out


def _same(a, b) -> bool:
    return (a is None and b is None) or (a is not None and b is not None and abs(a - b) < 1e-9)


def laws_by_current(fit: DynamicFit) -> list[dict]:
    """Per group and parameter: its law, its fitted nodes (value, standard error), its value over the currents."""
    setup, sol = fit.setup, fit.solution
    theta = np.asarray(sol.x, dtype=float)
    C = _covariance(sol)
    scales = [s.scale for s in setup.specs]
    out = []
    for g, group_laws in zip(setup.groups, setup.laws):
        known = [c for c in g.currents if c is not None]
        for symbol, (law, idx) in group_laws.items():
            nodes = [{"current_A": node, "parameter": setup.specs[i].name, "value": rounded(theta[i]),
                      "stderr": rounded(float(np.sqrt(C[i, i]))) if C[i, i] > 0 else None}
                     for node, i in zip(law.nodes, idx)]
            row = {"group": g.label, "symbol": symbol, "unit": setup.specs[idx[0]].unit, "law": law.name,
                   "nodes": nodes, "current_A": [], "value": [], "stderr": []}
            if len(known) > 1 and law.name != "independent":
                grid = np.linspace(known[0], known[-1], LAW_POINTS)

                def values(x, grid=grid, law=law, idx=idx):
                    return np.array([law.evaluate(x[list(idx)], c)[0] for c in grid])

                value, se = _band(values, theta, C, scales)
                row |= {"current_A": rounded_list(grid), "value": rounded_list(value), "stderr": rounded_list(se)}
            out.append(row)
    return out


def residual_samples(fit: DynamicFit, points: int) -> dict:
    rows = []
    for r, res in zip(fit.setup.runs, fit.solution.residuals):
        pick = np.arange(0, r.force.size, max(1, int(np.ceil(r.force.size / points))))
        data = r.record.data
        T = np.asarray(data["temperature"])[pick] if "temperature" in data else np.full(pick.size, np.nan)
        rows.append({"file": r.name, "time_s": rounded_list(r.time[pick]), "stroke_mm": rounded_list(r.stroke[pick] * 1e3),
                     "velocity_mm_s": rounded_list(r.speed[pick] * 1e3), "temperature_C": rounded_list(T),
                     "residual_N": rounded_list(res[pick])})
    return {"points_per_run": points, "runs": rows}
