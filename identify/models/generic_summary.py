"""What a generic damper fit derives for fit.json, the report and the terminal: plain JSON-ready dicts.

Computed from the fit (parameters, covariance, residuals) and the conditioned runs it read:

- per group (setting and temperature bin): its runs, parameters and statistics;
- the force-velocity curve of the model, the law plus the friction (what a dyno sheet plots: no
  gas force, no stiffness), with its standard error by the delta method, beside the measured
  force minus the fitted F_0 and k x averaged in velocity bins;
- per group, the equivalent damping coefficient at its peak speed and the forces at stated speeds
  (:mod:`isu_bench.identify.models.engineering`);
- per run: statistics and its card, the mean steady cycle (stroke, measured force and model
  force averaged by phase, with the measured force's spread over the cycles);
- the adequacy of the fit (:func:`isu_bench.identify.core.stats.adequacy`), the residuals' autocorrelation,
  correlations and identifiability.
"""

from __future__ import annotations

import numpy as np

from isu_bench.identify.core.numbers import rounded, rounded_list
from isu_bench.identify.core.stats import adequacy, autocorrelation, rounded_statistics
from isu_bench.identify.io.conditioning import mean_cycle
from isu_bench.identify.models import engineering
from isu_bench.identify.models.generic import model_curve

CURVE_POINTS = 41
SPEED_BINS = 40


def _names(fit, group) -> dict:
    suffix = f"[{group.label}]" if group.label else ""
    return {s.symbol: fit.setup.index(f"{s.symbol}{suffix}") for s in fit.setup.specs if s.name.endswith(suffix)
            and s.name == f"{s.symbol}{suffix}"}


def generic_section(fit, *, residual_points: int = 400) -> dict:
    """fit.json's ``damper`` section for a generic model's fit (see :mod:`isu_bench.identify.io.fitfile`)."""
    setup, sol = fit.setup, fit.solution
    by_segment = list(zip(setup.pieces, sol.residuals))
    y = np.concatenate([p.record.data["force"][p.mask] for p, _ in by_segment])
    r = np.concatenate([res for _, res in by_segment])
    v = np.concatenate([setup.speed[p.record.path][0][p.mask] for p, _ in by_segment])
    groups, curves, engineering_rows = [], [], []
    cov = sol.uncertainty.covariance
    for grp in setup.groups:
        names = _names(fit, grp)
        mine = [(p, res) for p, res in by_segment if p in grp.pieces]
        gy = np.concatenate([p.record.data["force"][p.mask] for p, _ in mine])
        gr = np.concatenate([res for _, res in mine])
        groups.append({
            "label": grp.label, "setting": grp.setting, "temperature_C": grp.temperature,
            "temperature_measured_C": rounded(_measured(grp)), "runs": grp.runs,
            "samples": int(sum(p.samples for p in grp.pieces)),
            "parameters": [s.name for s in setup.specs if s.name in {setup.specs[i].name for i in names.values()}],
            "statistics": rounded_statistics(gy, gr, 0, scale=1.0, unit="N"),
        })
        curves.append(_curve(fit, grp, names, mine, cov))
        engineering_rows.append(_engineering(fit, grp, names, mine, cov))
    stats = rounded_statistics(y, r, sol.n_estimated, scale=1.0, unit="N")
    u = sol.uncertainty
    stats["residual_sd_N"] = rounded(np.sqrt(u.sigma2))
    stats["covariance"] = (f"Newey-West, Bartlett kernel, {sol.hac_lags} lags" if u.method == "newey-west"
                           else "s^2 (J'J)^-1 (white residuals)")
    return {
        "model": setup.model,
        "layout": "generic",
        "groups": groups,
        "friction": {"parameter": "F_c", "smoothing_speed_m_s": setup.smoothing_speed},
        "statistics": stats,
        "adequacy": adequacy(y, r, v > 0, [res for _, res in by_segment]) | {"unit": "N"},
        "correlation": sol.correlation_dict(),
        "identifiability": sol.identifiability_dict(),
        "curves": curves,
        "engineering": engineering.section(engineering_rows),
        "runs": _runs(fit, by_segment),
        "cards": _cards(fit, by_segment),
        "residuals": _residual_samples(fit, by_segment, residual_points),
        "autocorrelation": autocorrelation(sol.residuals, 50),
        "notes": list(fit.notes),
    }


def _measured(grp):
    known = [p for p in grp.pieces if p.measured is not None]
    total = sum(p.samples for p in known)
    return sum(p.measured * p.samples for p in known) / total if total else None


def _curve(fit, grp, names, mine, cov) -> dict:
    setup, x = fit.setup, fit.solution.x
    v = np.concatenate([setup.speed[p.record.path][0][p.mask] for p, _ in mine])
    vmax = float(np.max(np.abs(v)))
    grid = np.linspace(-vmax, vmax, CURVE_POINTS)
    model = model_curve(setup.law, x, grid, smoothing_speed=setup.smoothing_speed, names=names)
    idx = sorted(names.values())
    G = np.empty((grid.size, len(idx)))
    for j, i in enumerate(idx):  # delta method by central differences through the same function
        h = 1e-6 * max(abs(x[i]), setup.specs[i].scale)
        up, down = x.copy(), x.copy()
        up[i] += h
        down[i] -= h
        G[:, j] = (model_curve(setup.law, up, grid, smoothing_speed=setup.smoothing_speed, names=names)
                   - model_curve(setup.law, down, grid, smoothing_speed=setup.smoothing_speed, names=names)) / (2 * h)
    C = cov[np.ix_(idx, idx)].copy()
    fixed = [k for k, i in enumerate(idx) if not setup.specs[i].vary or not np.isfinite(C[k, k])]
    C[fixed, :] = 0.0
    C[:, fixed] = 0.0
    se = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", G, np.nan_to_num(C), G), 0.0))
    # measured: force minus the fitted F_0 and k x, averaged in speed bins
    F = np.concatenate([p.record.data["force"][p.mask] for p, _ in mine])
    s = np.concatenate([p.record.data["stroke"][p.mask] for p, _ in mine])
    res = np.concatenate([r for _, r in mine])
    net = F - x[names["F_0"]] - x[names["k"]] * s
    edges = np.linspace(-vmax, vmax, SPEED_BINS + 1)
    k = np.clip(np.digitize(v, edges) - 1, 0, SPEED_BINS - 1)
    centres, meas, spread, mod, count = [], [], [], [], []
    for b in range(SPEED_BINS):
        sel = k == b
        if sel.sum() >= 3:
            centres.append(float(np.mean(v[sel])))
            meas.append(float(np.mean(net[sel])))
            spread.append(float(np.std(net[sel])))
            mod.append(float(np.mean(net[sel] - res[sel])))
            count.append(int(sel.sum()))
    return {
        "label": grp.label, "setting": grp.setting, "temperature_C": grp.temperature,
        "model": {"speed_m_s": rounded_list(grid), "force_N": rounded_list(model), "force_stderr_N": rounded_list(se)},
        "binned": {"speed_m_s": rounded_list(centres), "force_N_measured": rounded_list(meas),
                   "force_std_N": rounded_list(spread), "force_N_model": rounded_list(mod), "samples": count,
                   "text": "measured force minus the fitted F_0 and k x, and the model's, averaged in speed bins"},
    }


def _engineering(fit, grp, names, mine, cov) -> dict:
    """The group's equivalent damping and forces at stated speeds (:mod:`isu_bench.identify.models.engineering`)."""
    setup = fit.setup
    v = np.concatenate([setup.speed[p.record.path][0][p.mask] for p, _ in mine])
    idx = sorted(names.values())
    C = cov[np.ix_(idx, idx)].copy()
    fixed = [k for k, i in enumerate(idx) if not setup.specs[i].vary or not np.isfinite(C[k, k])]
    C[fixed, :] = 0.0
    C[:, fixed] = 0.0

    def curve(x, speeds):
        return model_curve(setup.law, x, speeds, smoothing_speed=setup.smoothing_speed, names=names)

    return {"label": grp.label, "setting": grp.setting, "temperature_C": grp.temperature,
            **engineering.engineering(curve, fit.solution.x, C, idx, [setup.specs[i].scale for i in idx],
                                      peak_speed=float(np.max(np.abs(v))),
                                      reach=(float(max(np.max(v), 0.0)), float(max(-np.min(v), 0.0))))}


def _runs(fit, by_segment) -> list[dict]:
    setup = fit.setup
    out = {}
    for p, res in by_segment:
        rec = p.record
        row = out.setdefault(rec.path, {"file": rec.path.name, "sha256": rec.sha256,
                                        "setting": rec.conditions.get("setting"),
                                        "temperature_C": rec.conditions.get("temperature_C"),
                                        "frequency_Hz": rounded(rec.conditions.get("frequency_Hz")),
                                        "amplitude_mm": rounded(rec.conditions.get("amplitude_mm")),
                                        "conditions_from": dict(rec.sources),
                                        "columns": {k: s.described for k, s in rec.columns.items()},
                                        "samples": rec.samples, "velocity": setup.speed[rec.path][1],
                                        "velocity_noise_mm_s": rounded(setup.speed[rec.path][2] * 1e3),
                                        "_y": [], "_r": []})
        row["_y"].append(rec.data["force"][p.mask])
        row["_r"].append(res)
    rows = []
    for row in out.values():
        y, r = np.concatenate(row.pop("_y")), np.concatenate(row.pop("_r"))
        row["statistics"] = rounded_statistics(y, r, 0, scale=1.0, unit="N")
        rows.append(row)
    return rows


def _cards(fit, by_segment) -> list[dict]:
    """Per run: the mean steady cycle of stroke, measured and model force, with the measured spread."""
    full = {}
    for p, res in by_segment:
        rec = p.record
        model = full.setdefault(rec.path, (rec, np.full(rec.samples, np.nan)))[1]
        model[p.mask] = rec.data["force"][p.mask] - res
    out = []
    for rec, model in full.values():
        if rec.cycles is None or np.isnan(model).any():
            continue
        m = mean_cycle(rec, {"stroke": rec.data["stroke"], "force": rec.data["force"], "model": model})
        out.append({
            "file": rec.path.name, "setting": rec.conditions.get("setting"),
            "temperature_C": rec.conditions.get("temperature_C"), "cycles": m["cycles"],
            "stroke_mm": rounded_list(m["stroke"][0] * 1e3), "force_N": rounded_list(m["force"][0]),
            "force_std_N": rounded_list(m["force"][1]), "model_N": rounded_list(m["model"][0]),
        })
    return out


def _residual_samples(fit, by_segment, points: int) -> dict:
    rows = []
    for p, res in by_segment:
        rec = p.record
        idx = np.flatnonzero(p.mask)
        pick = np.arange(0, idx.size, max(1, int(np.ceil(idx.size / points))))
        sel = idx[pick]
        T = rec.data["temperature"][sel] if "temperature" in rec.data else np.full(sel.size, np.nan)
        rows.append({"file": rec.path.name, "time_s": rounded_list(rec.data["time"][sel]),
                     "stroke_mm": rounded_list(rec.data["stroke"][sel] * 1e3),
                     "velocity_mm_s": rounded_list(fit.setup.speed[rec.path][0][sel] * 1e3),
                     "temperature_C": rounded_list(T), "residual_N": rounded_list(res[pick])})
    return {"points_per_run": points, "runs": rows}
