"""What a damper fit derives for the tables and the report, as plain JSON-ready dicts.

Everything here is computed from the fit (parameters, covariance, residuals) and the runs it
read; the tables and the report only format it (they never refit):

- Table 9's cells: the model's mid-stroke force at each (temperature, current) with its
  standard error (delta method through the same residual function, differentiated by
  casadi), beside the force read off the measured cards (:func:`isu_bench.rig.readoff.mid_stroke_force`);
- each coefficient against temperature with the viscosity law of :mod:`isu_bench.rig.physics.oil`
  fitted to it, and the coefficients at Table 4's temperatures (fitted where a bin is,
  from the law elsewhere, with the law's standard error);
- the card symmetry check of the separation, force-velocity curves, one card per run,
  residual samples for plots, and the residuals' autocorrelation;
- per temperature bin and current, the equivalent damping coefficient at the test's peak speed
  and the forces at stated speeds (:mod:`isu_bench.identify.models.engineering`).

Forces are in newtons, speeds in m/s, as in every damper section of fit.json.
"""

from __future__ import annotations

import numpy as np

from isu_bench.identify.core.numbers import rounded, rounded_list
from isu_bench.identify.core.problem import point_function
from isu_bench.identify.core.stats import adequacy, autocorrelation, rounded_statistics
from isu_bench.identify.models import engineering
from isu_bench.rig import paper
from isu_bench.rig.errors import DataError
from isu_bench.rig.model import Isu
from isu_bench.rig.physics import oil
from isu_bench.identify.models.separation import load_ratio
from isu_bench.rig.physics.friction import seal_friction
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.readoff import mid_stroke_force

COEFFICIENTS = ("c_w", "K_w", "c_h")


class DamperSummary:
    """Derived quantities of an ``isu-vane`` fit (:class:`isu_bench.identify.models.vane.DamperFit`; see the module notes)."""

    def __init__(self, fit, *, residual_points: int = 400, card_points: int = 360):
        self.fit = fit
        self.setup = fit.setup
        self.solution = fit.solution
        self.unit = fit.setup.unit
        self.isu = Isu(self.unit)
        self.width = fit.setup.temperature_bin
        self.residual_points = residual_points
        self.card_points = card_points
        self.names = self.solution.names
        self.cov = self.solution.uncertainty.covariance
        # residuals per segment, and per record in sample order
        self.by_segment = list(zip(self.setup.pieces, self.solution.residuals))
        self.record_residual = {}
        for piece, r in self.by_segment:
            full = self.record_residual.setdefault(piece.record.path, np.full(piece.record.samples, np.nan))
            full[piece.mask] = r

    # --- small helpers ----------------------------------------------------------------------
    def index(self, name: str) -> int:
        return self.names.index(name)

    def local(self, nominal: float, current: float) -> list[int]:
        return ([self.index(f"{s}[{nominal:g}C]") for s in COEFFICIENTS]
                + [self.index("F_c"), self.index("mu_p"), self.index("F_0"), self.index(f"c_v[{current:.2f}A]")])

    def local_covariance(self, idx) -> np.ndarray | None:
        C = self.cov[np.ix_(idx, idx)].copy()
        fixed = [k for k, i in enumerate(idx) if not self.solution.specs[i].vary]
        for k in fixed:  # a fixed parameter without a covariance is exact
            if not np.isfinite(C[k, k]):
                C[k, :] = 0.0
                C[:, k] = 0.0
        return None if not np.all(np.isfinite(C)) else C

    def _damping_only(self, idx) -> np.ndarray:
        """The local parameters with the offset F_0 at 0: a card read at mid-stroke holds none of it."""
        p = self.solution.x[idx].copy()
        p[self.setup.structure.parameters.index("F_0")] = 0.0
        return p

    def mid_stroke_force(self, nominal: float, current: float, speed: float) -> tuple[float, float | None]:
        """Model force at mid-stroke and wheel speed ``speed`` [N], and its stderr [N].

        The card a bench reads there (Table 9): the damper, the seal friction and the gas
        spring's loss part (odd in the speed, taken out with the spring as known), no offset.
        """
        lever = float(self.isu.damper_lever(0.0))
        friction = float(seal_friction(speed, coulomb_force=1.0, smoothing_speed=self.unit.friction.smoothing_speed))
        d = np.array([lever * speed, lever, 0.0, friction, self.setup.mid_load * friction])
        idx = self.local(nominal, current)
        r, J = point_function(self.setup.structure)(self._damping_only(idx), d)
        force = -float(r) + self.setup.mid_loss * speed
        g = np.asarray(J, dtype=float).ravel()
        g[self.setup.structure.parameters.index("F_0")] = 0.0
        C = self.local_covariance(idx)
        se = None if C is None else float(np.sqrt(max(float(g @ C @ g), 0.0)))
        return force, se

    def mid_stroke_curve(self, nominal: float, current: float, speeds, x=None) -> np.ndarray:
        """Model force at mid-stroke over an array of wheel speeds [N] (numpy, the same residual), as :meth:`mid_stroke_force`.

        ``x``: the whole parameter vector to evaluate it at (default: the fitted one).
        """
        v = np.asarray(speeds, dtype=float)
        lever = float(self.isu.damper_lever(0.0))
        idx = self.local(nominal, current)
        local = (self.solution.x if x is None else np.asarray(x, dtype=float))[idx].copy()
        local[self.setup.structure.parameters.index("F_0")] = 0.0  # a card read at mid-stroke holds no offset
        params = dict(zip(self.setup.structure.parameters, local))
        shape = seal_friction(v, coulomb_force=1.0, smoothing_speed=self.unit.friction.smoothing_speed)
        data = {"arm_speed": lever * v, "lever": np.full_like(v, lever), "target": np.zeros_like(v), "friction": shape,
                "load": self.setup.mid_load * shape}
        return -np.asarray(self.setup.structure.evaluate(params, data), dtype=float) + self.setup.mid_loss * v

    def engineering(self, cells) -> dict:
        """Per cell (temperature bin and current), the equivalent damping and the forces at stated speeds."""
        rows = []
        for cell in cells:
            nominal, current = cell["temperature_C"], cell["current_A"]
            idx = self.local(nominal, current)
            v = np.concatenate([self.setup.separated[p.record.path].wheel_speed[p.mask] for p in self.setup.pieces
                                if p.nominal == nominal and round(float(p.record.conditions["current_A"]), 3) == current])
            rows.append({
                "label": f"{nominal:g}C, {current:.2f} A", "setting": f"{current:.2f} A", "temperature_C": nominal,
                "current_A": current,
                **engineering.engineering(lambda x, speeds: self.mid_stroke_curve(nominal, current, speeds, x),
                                          self.solution.x, self.local_covariance(idx), idx,
                                          [self.solution.specs[i].scale for i in idx], peak_speed=cell["peak_speed_m_s"],
                                          reach=(float(max(np.max(v), 0.0)), float(max(-np.min(v), 0.0)))),
            })
        return engineering.section(rows)

    # --- sections ----------------------------------------------------------------------------
    def temperatures(self) -> list[dict]:
        out = []
        for nominal, members in self.setup.bins:
            recs = {p.record.path.name: p.record for p in members}
            T = np.concatenate([p.record.data["temperature"][p.mask] for p in members if "temperature" in p.record.data]) \
                if any("temperature" in p.record.data for p in members) else np.array([nominal])
            y = np.concatenate([self.setup.separated[p.record.path].target[p.mask] for p in members])
            r = np.concatenate([res for piece, res in self.by_segment if piece in members])
            out.append({
                "temperature_C": float(nominal),
                "temperature_measured_C": rounded(float(np.mean(T))),
                "temperature_range_C": [rounded(float(T.min())), rounded(float(T.max()))],
                "currents_A": sorted({round(float(rec.conditions["current_A"]), 3) for rec in recs.values()}),
                "runs": sorted(recs),
                "samples": int(sum(p.samples for p in members)),
                "parameters": [f"{s}[{nominal:g}C]" for s in COEFFICIENTS],
                "statistics": rounded_statistics(y, r, 3, scale=1.0, unit="N"),
            })
        return out

    def currents(self) -> list[dict]:
        ch = self.setup.characteristic
        return [
            {"current_A": float(i), "opening_mm": rounded(o * 1e3), "parameter": f"c_v[{i:.2f}A]", "source": ch.source}
            for i, o in zip(self.setup.currents, self.setup.openings)
        ]

    def statistics(self) -> dict:
        y = np.concatenate([self.setup.separated[p.record.path].target[p.mask] for p, _ in self.by_segment])
        r = np.concatenate([res for _, res in self.by_segment])
        out = rounded_statistics(y, r, self.solution.n_estimated, scale=1.0, unit="N")
        u = self.solution.uncertainty
        out["residual_sd_N"] = rounded(np.sqrt(u.sigma2))
        out["covariance"] = ("Newey-West, Bartlett kernel, " f"{self.solution.hac_lags} lags" if u.method == "newey-west"
                             else "s^2 (J'J)^-1 (white residuals)")
        est = [i for i, s in enumerate(self.solution.specs) if s.vary and np.isfinite(u.iid_stderr[i])]
        ratio = [np.sqrt(self.cov[i, i]) / u.iid_stderr[i] for i in est if u.iid_stderr[i] > 0 and np.isfinite(self.cov[i, i])]
        out["stderr_over_white_stderr"] = rounded(float(np.median(ratio))) if ratio else None
        return out

    def runs(self) -> list[dict]:
        out = []
        for path, sep in self.setup.separated.items():
            rec = sep.record
            r = self.record_residual.get(path)
            used = np.isfinite(r) if r is not None else np.zeros(rec.samples, bool)
            row = {
                "file": path.name,
                "sha256": rec.sha256,
                "current_A": float(rec.conditions["current_A"]),
                "temperature_C": rec.conditions.get("temperature_C"),
                "temperature_measured_C": rounded(float(np.mean(rec.data["temperature"]))) if "temperature" in rec.data else None,
                "frequency_Hz": rounded(rec.conditions["frequency_Hz"]),
                "amplitude_mm": rounded(rec.conditions["amplitude_mm"]),
                "precharge_main_MPa": rec.conditions["precharge_main_MPa"],
                "precharge_sub_MPa": rec.conditions["precharge_sub_MPa"],
                "conditions_from": dict(rec.sources),
                "columns": {k: s.described for k, s in rec.columns.items()},
                "samples": rec.samples,
                "samples_used": int(used.sum()),
                "complete": rec.complete,
                "velocity": sep.velocity_source,
                "velocity_noise_mm_s": rounded(sep.velocity_noise * 1e3),
                "stop_samples": sep.stop_samples,
                "statistics": rounded_statistics(sep.target[used], r[used], 0, scale=1.0, unit="N") if used.any() else None,
                "readoff": self.readoff(rec),
                "notes": list(rec.notes),
            }
            out.append(row)
        return out

    def readoff(self, rec) -> dict:
        try:
            reading = mid_stroke_force(rec.data["time"], rec.data["stroke"], rec.data["force"],
                                       frequency=rec.conditions["frequency_Hz"])
        except DataError as exc:
            return {"force_N": None, "reason": str(exc)}
        return {"force_N": rounded(reading.damping_force), "cycle_sd_N": rounded(reading.spread),
                "cycles": reading.cycles_used}

    def cells(self, runs: list[dict]) -> list[dict]:
        by_file = {r["file"]: r for r in runs}
        out = []
        for nominal, members in self.setup.bins:
            T_meas = float(np.mean([p.measured for p in members]))
            for current in sorted({round(float(p.record.conditions["current_A"]), 3) for p in members}):
                mine = [p for p in members if round(float(p.record.conditions["current_A"]), 3) == current]
                speeds = [programs.get(p.record.program).centre_speed(p.record.conditions["amplitude_mm"],
                                                                       p.record.conditions["frequency_Hz"]) for p in mine]
                speed = float(np.mean(speeds))
                force, se = self.mid_stroke_force(nominal, current, speed)
                whole = [by_file[p.record.path.name]["readoff"] for p in mine if p.whole]
                measured = [w["force_N"] for w in whole if w.get("force_N") is not None]
                out.append({
                    "temperature_C": float(nominal),
                    "temperature_measured_C": rounded(T_meas),
                    "current_A": float(current),
                    "peak_speed_m_s": rounded(speed),
                    "force_N": rounded(force),
                    "force_stderr_N": rounded(se),
                    "force_N_measured": rounded(float(np.mean(measured))) if measured else None,
                    "measured_runs": len(measured),
                    "runs": sorted({p.record.path.name for p in mine}),
                    "speed_spread_pct": rounded(100 * (max(speeds) / min(speeds) - 1)),
                })
        return out

    def laws(self) -> dict:
        """Each coefficient against temperature and the viscosity law fitted to it."""
        m = self.unit.model
        kw = dict(nu40=m.oil.nu40, nu100=m.oil.nu100, reference_temperature=m.damper.law_reference_temperature)
        out = {}
        lo, hi = self.unit.temperature_range
        for symbol in COEFFICIENTS:
            idx = [self.index(f"{symbol}[{nominal:g}C]") for nominal, _ in self.setup.bins]
            T = np.array([self._measured(nominal) for nominal, _ in self.setup.bins])
            values = self.solution.x[idx]
            entry = {"temperature_measured_C": rounded_list(T), "value": rounded_list(values, 8),
                     "stderr": [rounded(np.sqrt(self.cov[i, i])) for i in idx], "unit": self.solution.specs[idx[0]].unit}
            if len(idx) < 2 or np.any(values <= 0):
                entry["law"] = None
                entry["reason"] = "the law needs two temperatures or more and positive values"
            else:
                degree = int(min(m.damper.law_degree, len(idx) - 1))
                law = oil.fit_coefficient_law(T, values, degree=degree, **kw)
                grid = np.linspace(lo, hi, 27)
                entry["law"] = {
                    "form": "ln c = a0 + a1 L + a2 L^2, L = ln(nu(T_ref)/nu(T)) (rig/physics/oil.py)",
                    "coefficients": rounded_list(law, 10), "degree": degree,
                    "reference_temperature_C": m.damper.law_reference_temperature,
                    "nu40_mm2_s": m.oil.nu40 * 1e6, "nu100_mm2_s": m.oil.nu100 * 1e6,
                    "max_deviation_pct": rounded(100 * oil.law_deviation(T, values, law, **kw)),
                    "curve": {"temperature_C": rounded_list(grid), "value": rounded_list(oil.coefficient_at(grid, law, **kw), 8)},
                }
            out[symbol] = entry
        return out

    def _measured(self, nominal):
        for n, members in self.setup.bins:
            if n == nominal:
                total = sum(p.samples for p in members)
                return sum(p.measured * p.samples for p in members) / total
        raise KeyError(nominal)

    def at_temperatures(self, temperatures) -> list[dict]:
        """c_w, K_w, c_h at given temperatures: fitted where a bin is, else from the law (with its stderr)."""
        m = self.unit.model
        kw = dict(nu40=m.oil.nu40, nu100=m.oil.nu100, reference_temperature=m.damper.law_reference_temperature)
        nominals = np.array([n for n, _ in self.setup.bins])
        T_bins = np.array([self._measured(n) for n in nominals])
        rows = []
        for T in temperatures:
            row = {"temperature_C": float(T)}
            near = np.flatnonzero(np.abs(nominals - T) <= self.width / 2)
            for symbol in COEFFICIENTS:
                if near.size:
                    i = self.index(f"{symbol}[{nominals[near[0]]:g}C]")
                    row[symbol] = rounded(self.solution.x[i], 8)
                    row[f"{symbol}_stderr"] = rounded(np.sqrt(self.cov[i, i]))
                    row["source"] = f"fit ({T_bins[near[0]]:.4g} C measured)"
                    continue
                idx = [self.index(f"{symbol}[{n:g}C]") for n in nominals]
                values = self.solution.x[idx]
                if len(idx) < 2 or np.any(values <= 0):
                    row[symbol], row[f"{symbol}_stderr"] = None, None
                    row["source"] = "not fitted (the law needs two temperatures or more)"
                    continue
                degree = int(min(m.damper.law_degree, len(idx) - 1))
                value, weights = _law_value(T, T_bins, values, degree, kw)
                C = self.cov[np.ix_(idx, idx)]
                grad = value * weights / values
                row[symbol] = rounded(value, 8)
                row[f"{symbol}_stderr"] = rounded(np.sqrt(max(grad @ C @ grad, 0.0))) if np.all(np.isfinite(C)) else None
                inside = T_bins.min() <= T <= T_bins.max()
                row["source"] = "viscosity law, " + ("interpolated" if inside else "extrapolated") + " (no run at this temperature)"
            rows.append(row)
        return rows

    def symmetry(self) -> dict:
        """The card symmetry check: residual parts even and odd in speed at the same stroke, per bin."""
        rows = []
        for nominal, members in self.setup.bins:
            even, odd, total = [], [], []
            for piece, r in self.by_segment:
                if piece not in members:
                    continue
                f = piece.record.data["stroke"][piece.mask]
                v = self.setup.separated[piece.record.path].wheel_speed[piece.mask]
                edges = np.linspace(f.min(), f.max(), 33)
                k = np.clip(np.digitize(f, edges) - 1, 0, 31)
                for b in range(32):
                    c = (k == b) & (v > 0)
                    e = (k == b) & (v < 0)
                    if c.sum() > 5 and e.sum() > 5:
                        mc, me = r[c].mean(), r[e].mean()
                        even.append(0.5 * (mc + me))
                        odd.append(0.5 * (mc - me))
                total.append(r)
            rows.append({
                "temperature_C": float(nominal),
                "even_rms_N": rounded(np.sqrt(np.mean(np.square(even)))) if even else None,
                "odd_rms_N": rounded(np.sqrt(np.mean(np.square(odd)))) if odd else None,
                "residual_rms_N": rounded(np.sqrt(np.mean(np.concatenate(total) ** 2))),
            })
        return {
            "text": "residual averaged in 32 stroke bins, compression and rebound apart: the even part is what the spring "
                    "and stop models leave behind, the odd part what the damper and friction models do",
            "per_temperature": rows,
        }

    def curves(self, cells) -> list[dict]:
        out = []
        for cell in cells:
            nominal, current, vmax = cell["temperature_C"], cell["current_A"], cell["peak_speed_m_s"]
            grid = np.linspace(0.0, 1.05 * vmax, 22)
            model = self.mid_stroke_curve(nominal, current, grid)
            v_all, y_all, r_all = [], [], []
            for piece, r in self.by_segment:
                if piece.nominal == nominal and round(float(piece.record.conditions["current_A"]), 3) == current:
                    sep = self.setup.separated[piece.record.path]
                    v_all.append(sep.wheel_speed[piece.mask])
                    y_all.append(sep.target[piece.mask])
                    r_all.append(r)
            v, y, r = (np.concatenate(a) for a in (v_all, y_all, r_all))
            edges = np.linspace(-1.05 * vmax, 1.05 * vmax, 43)
            k = np.digitize(v, edges) - 1
            centres, meas, mod, count = [], [], [], []
            for b in range(len(edges) - 1):
                sel = k == b
                if sel.sum() >= 3:
                    centres.append(0.5 * (edges[b] + edges[b + 1]))
                    meas.append(y[sel].mean())
                    mod.append((y[sel] - r[sel]).mean())
                    count.append(int(sel.sum()))
            out.append({
                "temperature_C": nominal, "current_A": current,
                "mid_stroke_model": {"speed_m_s": rounded_list(grid), "force_N": rounded_list(model)},
                "binned": {"speed_m_s": rounded_list(centres), "force_N_measured": rounded_list(meas), "force_N_model": rounded_list(mod),
                           "samples": count,
                           "text": "damping + friction force (measured minus spring and stops) and the model's, averaged "
                                   "over all strokes in 42 speed bins"},
            })
        return out

    def cards(self) -> list[dict]:
        out = []
        for path, sep in self.setup.separated.items():
            rec = sep.record
            r = self.record_residual.get(path)
            t = rec.data["time"]
            last = t >= t[-1] - 1.0 / rec.conditions["frequency_Hz"]
            sel = np.flatnonzero(last & np.isfinite(r))
            if sel.size < 10:
                continue
            sel = sel[:: max(1, int(np.ceil(sel.size / self.card_points)))]
            out.append({
                "file": path.name, "temperature_C": rec.conditions.get("temperature_C"),
                "current_A": float(rec.conditions["current_A"]),
                "stroke_mm": rounded_list(rec.data["stroke"][sel] * 1e3),
                "force_N": rounded_list(rec.data["force"][sel]),
                "model_N": rounded_list(rec.data["force"][sel] - r[sel]),
            })
        return out

    def residual_samples(self) -> dict:
        rows = []
        for path, sep in self.setup.separated.items():
            rec = sep.record
            r = self.record_residual.get(path)
            sel = np.flatnonzero(np.isfinite(r))
            sel = sel[:: max(1, int(np.ceil(sel.size / self.residual_points)))]
            T = rec.data["temperature"][sel] if "temperature" in rec.data else np.full(sel.size, rec.conditions["temperature_C"])
            rows.append({
                "file": path.name, "current_A": float(rec.conditions["current_A"]),
                "time_s": rounded_list(rec.data["time"][sel]), "stroke_mm": rounded_list(rec.data["stroke"][sel] * 1e3),
                "velocity_mm_s": rounded_list(sep.wheel_speed[sel] * 1e3), "temperature_C": rounded_list(T),
                "residual_N": rounded_list(r[sel]),
            })
        return {"points_per_run": self.residual_points, "runs": rows}

    def autocorrelation(self) -> dict:
        return autocorrelation(self.solution.residuals, 50)


def damper_section(fit, *, residual_points: int = 400) -> dict:
    """fit.json's ``damper`` section for an ``isu-vane`` fit (see :mod:`isu_bench.identify.io.fitfile`)."""
    summary = DamperSummary(fit, residual_points=residual_points)
    runs = summary.runs()
    cells = summary.cells(runs)
    y = np.concatenate([fit.setup.separated[p.record.path].target[p.mask] for p in fit.setup.pieces])
    v = np.concatenate([fit.setup.separated[p.record.path].wheel_speed[p.mask] for p in fit.setup.pieces])
    r = np.concatenate(fit.solution.residuals)
    return {
        "model": fit.setup.model,
        "layout": "vane",
        "adequacy": adequacy(y, r, v > 0, fit.solution.residuals) | {"unit": "N"},
        "temperatures": summary.temperatures(),
        "currents": summary.currents(),
        "friction": {"parameter": "F_c", "load_parameter": "mu_p", "side_load_ratio": load_ratio(fit.setup.unit),
                     "mid_stroke_load_N": fit.setup.mid_load,
                     "smoothing_speed_m_s": fit.setup.unit.friction.smoothing_speed, "mode": fit.setup.friction},
        "statistics": summary.statistics(),
        "correlation": fit.solution.correlation_dict(),
        "identifiability": fit.solution.identifiability_dict(),
        "runs": runs,
        "cells": cells,
        "engineering": summary.engineering(cells),
        "laws": summary.laws(),
        "table4": summary.at_temperatures(table4_temperatures()),
        "symmetry": summary.symmetry(),
        "curves": summary.curves(cells),
        "cards": summary.cards(),
        "residuals": summary.residual_samples(),
        "autocorrelation": summary.autocorrelation(),
    }


def _law_value(T, T_bins, values, degree, kw):
    """The law's value at T and d ln c(T) / d ln c_b per bin (a linear fit in log space)."""
    L = oil.log_fluidity(T_bins, **kw)
    V = np.vander(L, degree + 1, increasing=True)
    P = np.linalg.pinv(V)
    x = np.vander(np.atleast_1d(oil.log_fluidity(T, **kw)), degree + 1, increasing=True)[0]
    weights = x @ P
    return float(np.exp(weights @ np.log(values))), weights


def table4_temperatures() -> list[float]:
    """The temperatures of the paper's Table 4 (30, 50, 80, 110, 140 C)."""
    return [float(t) for t in paper.table4()["temperature_C"]]


__all__ = ["DamperSummary", "damper_section", "table4_temperatures"]
