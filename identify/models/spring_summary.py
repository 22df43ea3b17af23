"""What a spring fit derives: fit.json's ``spring`` section, the law m(f), the spring for the damper.

Everything is computed from the fit (parameters, covariance, residuals), the runs it read
and the twin's own functions at the identified values (:func:`isu_bench.identify.models.spring_model.spring_unit`:
the unit with the fitted gas volumes); the tables and the report only format it.

- **Per condition** (main pre-charge and frequency): m and F_c (with mu_p shared, the seal
  friction's pressure coefficient); Eq. (11)'s reference state
  (p_f0, h_zf0 of Eq. (12), h_zf of Eq. (16)) and the transition point of Eq. (10), as
  piston travel l_f and as wheel travel, with delta-method standard errors, where the
  transition lies inside the run's stroke; where it does not, no value and the reason.
- **Stiffness table**: the gas spring's wheel force and its wheel stiffness of Eq. (30)
  (:meth:`isu_bench.rig.model.Isu.spring_stiffness`) at the ends of the stroke and at the static
  position, with standard errors; the friction there (preload and load); the measured read-off at the static
  position (:func:`isu_bench.rig.readoff.mid_stroke_force`: the mean of the compression and rebound
  passes is the spring, half their difference the friction).
- **The law m(f)**: :func:`isu_bench.rig.physics.gas_spring.polytropic_index` (Re n* = (1 + gamma x^2) /
  (1 + x^2), x = 2 pi f tau: 1 when quasi-static, gamma when fast) fitted to the m per condition by
  generalised least squares with their covariance from the spring fit (they are correlated
  through the shared gas volume), so gamma and tau carry standard errors and a chi-square
  test of the law.
- Loops (the last cycle of each run, measured and model, decimated), force and stiffness
  curves, fit statistics per run, and a check of the gas pressures p_main and p_sub, where the
  runs have those columns (the fit reads p_main only as the friction's load), against the
  identified model's (elastic and loss part).
"""

from __future__ import annotations

import numpy as np
from scipy import special as _special

from isu_bench.identify.core.numbers import rounded, rounded_list
from isu_bench.identify.core.parameters import Estimate
from isu_bench.identify.core.solver import SolverReport, gradient_cosine
from isu_bench.identify.core.stats import RANK_RATIO, rounded_statistics
from isu_bench.identify.models.spring_model import LOAD_NAME, loss_time_of_index, reference_locals, spring_unit
from isu_bench.rig.errors import DataError
from isu_bench.rig.model import Isu
from isu_bench.rig.physics import gas_spring
from isu_bench.rig.readoff import mid_stroke_force

DIGITS = 10  # significant digits of derived values in fit.json (standard errors keep 6)
Z95 = float(_special.ndtri(0.975))  # the law's intervals: the m's covariance is known, not estimated
STEP = 1e-6  # relative central-difference step of the delta method


def delta(fun, x, idx, covariance, scale):
    """``fun(x)`` (an array) and its standard errors through the covariance of ``x[idx]``.

    Parameters without a covariance that the fit held fixed count as exact; an estimated one
    without (not identifiable) leaves the result without a standard error (None).
    """
    x = np.asarray(x, dtype=float)
    value = np.asarray(fun(x), dtype=float)
    C = np.asarray(covariance, dtype=float)[np.ix_(idx, idx)].copy()
    G = np.empty((value.size, len(idx)))
    for j, i in enumerate(idx):
        h = STEP * max(abs(x[i]), scale[i])
        up, down = x.copy(), x.copy()
        up[i] += h
        down[i] -= h
        G[:, j] = (np.asarray(fun(up), dtype=float) - np.asarray(fun(down), dtype=float)).ravel() / (2 * h)
    if not np.all(np.isfinite(C)):
        return value, None
    var = np.einsum("ij,jk,ik->i", G, C, G)
    return value, np.sqrt(np.maximum(var, 0.0)).reshape(value.shape)


class SpringSummary:
    """Derived quantities of a ``gas-spring`` fit (:class:`isu_bench.identify.models.spring.SpringFit`; see the module notes)."""

    def __init__(self, fit, *, loop_points: int = 360):
        self.fit = fit
        self.setup = fit.setup
        self.solution = fit.solution
        self.unit = fit.setup.unit
        self.isu = Isu(self.unit)
        self.loop_points = loop_points
        self.names = self.solution.names
        self.x = self.solution.x
        self.scale = np.array([s.scale for s in self.solution.specs])
        cov = self.solution.uncertainty.covariance.copy()
        for i, s in enumerate(self.solution.specs):  # held fixed without a covariance: exact
            if not s.vary and not np.isfinite(cov[i, i]):
                cov[i, :] = np.where(np.isfinite(cov[i, :]), cov[i, :], 0.0)
                cov[:, i] = np.where(np.isfinite(cov[:, i]), cov[:, i], 0.0)
        self.cov = cov
        g = self.unit.gas_spring
        self.area_main = np.pi * g.d_qz**2 / 4
        self.area_sub = np.pi * g.d_qf**2 / 4
        self.n_groups = len(self.setup.conditions)

    # --- helpers ---------------------------------------------------------------------------------
    def run_index(self, group: int) -> list[int]:
        """Global indices of (V_main, V_sub, m) of a condition."""
        return [0, 1, 2 + group]

    def runs_of(self, group: int):
        return [r for r in self.setup.runs if r.group == group]

    def model_unit(self, x):
        return spring_unit(self.unit, gas_volume_main=x[0], gas_volume_sub=x[1])

    def spring_at(self, x, group: int, f):
        """Gas-spring wheel force [N] and Eq. (30) wheel stiffness [N/m] at wheel travels f, for parameters x."""
        cond = self.setup.conditions[group]
        isu = Isu(self.model_unit(x))
        kw = dict(precharge_main=cond.precharge_main, precharge_sub=cond.precharge_sub, m=float(x[2 + group]))
        f = np.asarray(f, dtype=float)
        return (np.asarray(isu.spring(f, **kw).wheel_force, dtype=float),
                np.asarray(isu.spring_stiffness(f, **kw), dtype=float))

    def amplitude(self, group: int) -> float:
        return float(np.mean([r.record.conditions["amplitude_mm"] for r in self.runs_of(group)])) * 1e-3

    def wheel_travel(self, piston_travel: float) -> float | None:
        """The wheel travel where the piston stands at ``piston_travel`` [m], inside the unit's travel, else None."""
        lo, hi = self.unit.travel_range
        gap = lambda f: float(self.isu.piston_travel(f)) - piston_travel  # noqa: E731
        if gap(lo) > 0 or gap(hi) < 0:
            return None
        from scipy.optimize import brentq  # here: scipy.optimize is a second of a fit's start

        return brentq(gap, lo, hi, xtol=1e-12)

    def estimate(self, name: str) -> dict:
        return self.solution.estimate(name).to_dict()

    # --- sections -------------------------------------------------------------------------------
    def unit_section(self) -> dict:
        """The shared gas volumes and the paper's heights (h_main, h_f0 of Eq. (16))."""
        out = {"parameters": ["V_gas_main", "V_gas_sub"], "sub_identifiable": self.setup.sub_identifiable}
        for key, i, area, text in (("h_main", 0, self.area_main, "main chamber gas height at pre-charge, V_main / A_qz"),
                                   ("h_f0", 1, self.area_sub, "sub chamber gas height at pre-charge, V_sub / A_qf")):
            se = np.sqrt(self.cov[i, i]) if np.isfinite(self.cov[i, i]) else None
            out[f"{key}_mm"] = {"value": rounded(self.x[i] / area * 1e3, DIGITS), "stderr": rounded(None if se is None else se / area * 1e3),
                                "text": text}
        out["h_f0_in_main_mm"] = {
            "value": rounded(self.x[1] / self.area_main * 1e3, DIGITS),
            "text": "(d_qf/d_qz)^2 h_f0: the sub chamber's gas in main-chamber height, the step of Eq. (16)",
        }
        if not self.setup.sub_identifiable:
            out["note"] = ("no run reaches the transition inside its stroke: the sub chamber's volume is not identifiable "
                           "from these runs (held at the unit's value, without an uncertainty)")
        return out

    def conditions(self) -> list[dict]:
        out = []
        for g, cond in enumerate(self.setup.conditions):
            runs = self.runs_of(g)
            out.append({
                "label": cond.label,
                "precharge_main_MPa": rounded(cond.precharge_main / 1e6),
                "precharge_sub_MPa": rounded(cond.precharge_sub / 1e6),
                "frequency_Hz": rounded(cond.frequency),
                "amplitude_mm": rounded(self.amplitude(g) * 1e3),
                "runs": [r.record.path.name for r in runs],
                "parameters": {"m": self.setup.m_name(g), "F_c": self.setup.friction_name(g), "mu_p": LOAD_NAME},
                "loss_time_s": rounded(float(loss_time_of_index(float(self.x[2 + g]), 2 * np.pi * cond.frequency,
                                                                gamma=self.unit.gas_spring.gamma))),
                "transition": self.transition(g),
            })
        return out

    def transition(self, group: int) -> dict:
        """Eq. (10)'s transition point and Eq. (11)'s reference state of a condition, where the data hold them."""
        cond = self.setup.conditions[group]
        idx = self.run_index(group)

        def state(x):
            loc = reference_locals((x[0], x[1], x[2 + group], 0.0, 0.0), precharge_main=cond.precharge_main,
                                   precharge_sub=cond.precharge_sub, piston_area=self.unit.piston_area,
                                   centre_travel=self.setup.centre_travel)
            p_f0, v_zf0, v_f0, l_t = loc[:4]
            h_zf0 = v_zf0 / self.area_main
            h_zf = gas_spring.combined_height(h_zf0, h_f0=v_f0 / self.area_sub, d_qf=self.unit.gas_spring.d_qf,
                                              d_qz=self.unit.gas_spring.d_qz)
            return np.array([l_t, p_f0, h_zf0, h_zf])

        runs = self.runs_of(group)
        lo = min(float(r.travel.min()) for r in runs)
        hi = max(float(r.travel.max()) for r in runs)
        value = state(self.x)
        l_t = float(value[0])
        f_lo = min(float(r.stroke.min()) for r in runs)
        f_hi = max(float(r.stroke.max()) for r in runs)
        if lo < l_t < hi:
            value, se = delta(state, self.x, idx, self.cov, self.scale)
            f_t = self.wheel_travel(l_t)
            rate = float(self.isu.motion_ratio(f_t))  # d l / d f: the wheel travel's error from the piston's
            err = (lambda i, k=1.0: None if se is None else rounded(se[i] * k))
            return {
                "identifiable": True,
                "wheel_travel_mm": rounded(f_t * 1e3, DIGITS), "wheel_travel_stderr_mm": err(0, 1e3 / rate),
                "piston_travel_mm": rounded(l_t * 1e3, DIGITS), "piston_travel_stderr_mm": err(0, 1e3),
                "p_f0_MPa": rounded(value[1] / 1e6, DIGITS), "p_f0_stderr_MPa": err(1, 1e-6),
                "h_zf0_mm": rounded(value[2] * 1e3, DIGITS), "h_zf0_stderr_mm": err(2, 1e3),
                "h_zf_mm": rounded(value[3] * 1e3, DIGITS), "h_zf_stderr_mm": err(3, 1e3),
                "text": "the sub chamber takes part above this travel (s > 0 of Eq. (10)); h_zf0 of Eq. (12) and h_zf of "
                        "Eq. (16) are the gas heights there",
            }
        # outside the stroke: the runs hold no information on where it is
        F, _ = self.spring_at(self.x, group, np.array([f_lo, f_hi]))
        p_ends = F / (self.unit.piston_area * np.asarray(self.isu.motion_ratio(np.array([f_lo, f_hi]))))
        if l_t >= hi:
            where, bound = "bump", f_hi
            why = (f"the main pressure reaches only {p_ends[1] / 1e6:.4g} MPa at the stroke's bump end "
                   f"({f_hi * 1e3:.4g} mm), below the {value[1] / 1e6:.4g} MPa at which the sub chamber "
                   f"({cond.precharge_sub / 1e6:g} MPa pre-charge) joins")
        else:
            where, bound = "rebound", f_lo
            why = (f"the sub chamber takes part over the whole stroke (the pressure at its rebound end, "
                   f"{p_ends[0] / 1e6:.4g} MPa, is above the transition's)")
        return {
            "identifiable": False, "beyond": where, "bound_wheel_travel_mm": rounded(bound * 1e3),
            "reason": f"not identifiable from these runs: the transition lies beyond the stroke's {where} end; {why}. "
                      f"The loop is one polytrope, which any point along it would draw, so neither the transition, "
                      f"p_f0 nor the heights h_zf0 and h_zf there are reported",
        }

    def table(self) -> list[dict]:
        """The stiffness table: force and Eq. (30) stiffness at the ends of the stroke and the static position."""
        rows = []
        v_s = self.unit.friction.smoothing_speed
        for g, cond in enumerate(self.setup.conditions):
            A = self.amplitude(g)
            points = np.array([-A, 0.0, A])
            fun = (lambda x, g=g, points=points: np.concatenate(self.spring_at(x, g, points)))
            value, se = delta(fun, self.x, self.run_index(g), self.cov, self.scale)
            se = np.full(6, np.nan) if se is None else se
            i_fc = self.names.index(self.setup.friction_name(g))
            F_c = float(self.x[i_fc])
            F_c_se = float(np.sqrt(self.cov[i_fc, i_fc])) if np.isfinite(self.cov[i_fc, i_fc]) else np.nan
            peak = 2 * np.pi * cond.frequency * A
            mu_p = float(self.x[self.names.index(LOAD_NAME)])
            static_friction = (F_c + mu_p * self.setup.static_load(g)) * float(np.tanh(peak / v_s))
            measured = self.static_readoff(g)
            row = {
                "precharge_main_MPa": rounded(cond.precharge_main / 1e6), "frequency_Hz": rounded(cond.frequency),
                "m": rounded(self.x[2 + g], DIGITS), "m_stderr": rounded(np.sqrt(self.cov[2 + g, 2 + g])),
                "stroke_rebound_mm": rounded(-A * 1e3), "stroke_bump_mm": rounded(A * 1e3),
            }
            for k, where in enumerate(("rebound", "static", "bump")):
                row[f"force_{where}_kN"] = rounded(value[k] / 1e3, DIGITS)
                row[f"force_{where}_stderr_kN"] = rounded(se[k] / 1e3)
                row[f"stiffness_{where}_N_mm"] = rounded(value[3 + k] / 1e3, DIGITS)
                row[f"stiffness_{where}_stderr_N_mm"] = rounded(se[3 + k] / 1e3)
            row |= {
                "F_c_kN": rounded(F_c / 1e3, DIGITS), "F_c_stderr_kN": rounded(F_c_se / 1e3),
                "friction_static_kN": rounded(static_friction / 1e3, DIGITS),
                "force_static_kN_measured": measured["spring_kN"], "friction_static_kN_measured": measured["friction_kN"],
                "transition_wheel_travel_mm": self.transition(g).get("wheel_travel_mm"),
            }
            rows.append(row)
        return rows

    def static_readoff(self, group: int) -> dict:
        """The measured loop at the static position: mean of compression and rebound passes, and half their gap."""
        springs, frictions = [], []
        for r in self.runs_of(group):
            rec = r.record
            try:
                reading = mid_stroke_force(rec.data["time"] - rec.data["time"][0], rec.data["stroke"], rec.data["force"],
                                           frequency=rec.conditions["frequency_Hz"])
            except DataError:
                continue
            springs.append(0.5 * float(np.mean(reading.compression + reading.rebound)))
            frictions.append(reading.damping_force)
        if not springs:
            return {"spring_kN": None, "friction_kN": None}
        return {"spring_kN": rounded(float(np.mean(springs)) / 1e3), "friction_kN": rounded(float(np.mean(frictions)) / 1e3)}

    def curves(self, points: int = 121) -> list[dict]:
        out = []
        for g, cond in enumerate(self.setup.conditions):
            A = self.amplitude(g)
            f = np.linspace(-A, A, points)
            F, k = self.spring_at(self.x, g, f)
            out.append({"label": cond.label, "precharge_main_MPa": rounded(cond.precharge_main / 1e6),
                        "frequency_Hz": rounded(cond.frequency), "stroke_mm": rounded_list(f * 1e3), "force_kN": rounded_list(F / 1e3),
                        "stiffness_N_mm": rounded_list(k / 1e3)})
        return out

    def loops(self) -> list[dict]:
        """Per run: its last cycle, measured and model (spring, friction, stops), decimated, in time order."""
        out = []
        for run, r in zip(self.setup.runs, self.solution.residuals):
            rec = run.record
            t = rec.data["time"][run.mask]
            last = np.flatnonzero(t >= t[-1] - 1.0 / rec.conditions["frequency_Hz"])
            sel = last[:: max(1, int(np.ceil(last.size / self.loop_points)))]
            force = rec.data["force"][run.mask][sel]
            out.append({"stem": rec.path.stem, "file": rec.path.name, "label": self.setup.conditions[run.group].label,
                        "stroke_mm": rounded_list(run.stroke[sel] * 1e3), "force_kN": rounded_list((force - r[sel]) / 1e3),
                        "force_kN_measured": rounded_list(force / 1e3)})
        return out

    def runs(self) -> list[dict]:
        out = []
        for run, r in zip(self.setup.runs, self.solution.residuals):
            rec = run.record
            row = {
                "file": rec.path.name, "sha256": rec.sha256, "condition": self.setup.conditions[run.group].label,
                "precharge_main_MPa": rec.conditions["precharge_main_MPa"],
                "precharge_sub_MPa": rec.conditions["precharge_sub_MPa"],
                "frequency_Hz": rounded(rec.conditions["frequency_Hz"]), "amplitude_mm": rounded(rec.conditions["amplitude_mm"]),
                "conditions_from": dict(rec.sources), "columns": {k: s.described for k, s in rec.columns.items()},
                "samples": rec.samples, "samples_used": int(run.mask.sum()), "complete": rec.complete,
                "velocity": run.velocity_source, "velocity_noise_mm_s": rounded(run.velocity_noise * 1e3),
                "stop_samples": run.stop_samples, "statistics": rounded_statistics(run.target, r, 0),
                "pressures": self.pressure_check(run), "notes": list(rec.notes),
            }
            out.append(row)
        return out

    def pressure_check(self, run) -> dict | None:
        """The measured gas pressures (not used by the fit) against the identified model's [MPa]."""
        rec = run.record
        have = [q for q in ("p_main", "p_sub") if rec.has(q)]
        if not have:
            return None
        cond = self.setup.conditions[run.group]
        state = Isu(self.model_unit(self.x)).spring(run.stroke, precharge_main=cond.precharge_main,
                                                    precharge_sub=cond.precharge_sub, m=float(self.x[2 + run.group]))
        m = float(self.x[2 + run.group])
        eta = float(loss_time_of_index(m, run.omega, gamma=self.unit.gas_spring.gamma))
        rate = run.ratio * run.wheel_speed * self.unit.piston_area / self.area_main
        loss = gas_spring.loss_pressure(state.s, rate, p_f0=state.reference.p_f0, h_zf0=state.h_zf0, h_zf=state.h_zf,
                                        m=m, loss_time=eta)
        model = {"p_main": np.asarray(state.p_main, dtype=float) + loss,
                 "p_sub": np.asarray(state.p_sub, dtype=float) + np.where(state.s >= 0, loss, 0.0)}
        out = {"text": "gas pressures measured by the bench (the fit reads p_main only as the seal friction's load) "
                       "against the identified model's, elastic and loss part"}
        for q in have:
            diff = rec.data[q][run.mask] - model[q]
            out[q] = {"rmse_MPa": rounded(float(np.sqrt(np.mean(diff**2))) / 1e6), "bias_MPa": rounded(float(np.mean(diff)) / 1e6)}
        return out

    def statistics(self) -> dict:
        y = np.concatenate([r.target for r in self.setup.runs])
        res = np.concatenate(self.solution.residuals)
        out = rounded_statistics(y, res, self.solution.n_estimated)
        u = self.solution.uncertainty
        out["residual_sd_kN"] = rounded(np.sqrt(u.sigma2) / 1e3)
        out["covariance"] = ("Newey-West, Bartlett kernel, per run twice the speed filter's window in lags (at most "
                             f"{self.solution.hac_lags})" if u.method == "newey-west" else "s^2 (J'J)^-1 (white residuals)")
        return out


# --- the law m(f) --------------------------------------------------------------------------------
def polytropic_law(fit) -> dict:
    """gamma and tau of :func:`isu_bench.rig.physics.gas_spring.polytropic_index` fitted to the m per condition (GLS).

    Returns a dict with ``estimates`` (Estimate records of gamma and tau, or absent), the
    points, the curve with its 95 % band, the chi-square test, and ``reason`` when the law
    cannot be fitted (fewer than two frequencies, no m with a standard error).
    """
    sol, setup = fit.solution, fit.setup
    groups = [g for g in range(len(setup.conditions))
              if sol.estimates[2 + g].stderr is not None and np.isfinite(sol.uncertainty.covariance[2 + g, 2 + g])]
    points = [{"label": setup.conditions[g].label, "frequency_Hz": rounded(setup.conditions[g].frequency),
               "precharge_main_MPa": rounded(setup.conditions[g].precharge_main / 1e6), "m": rounded(sol.x[2 + g], DIGITS),
               "stderr": rounded(sol.estimates[2 + g].stderr), "parameter": setup.m_name(g)} for g in groups]
    out = {"form": "m = |(1 + i w tau gamma) / (1 + i w tau)|, w = 2 pi f (rig/physics/gas_spring.py, "
                   "polytropic_index): 1 quasi-static, gamma adiabatic",
           "points": points}
    f = np.array([setup.conditions[g].frequency for g in groups])
    if len(np.unique(np.round(f, 9))) < 2:
        out["reason"] = (f"the law needs m at two frequencies or more; the runs give "
                         f"{len(np.unique(np.round(f, 9)))}")
        return out
    m = sol.x[[2 + g for g in groups]]
    idx = [2 + g for g in groups]
    C = sol.uncertainty.covariance[np.ix_(idx, idx)]
    C = 0.5 * (C + C.T)
    w, V = np.linalg.eigh(C)
    w = np.maximum(w, np.max(w) * 1e-12)
    whiten = (V / np.sqrt(w)) @ V.T

    def model(theta, freq=f):
        return gas_spring.polytropic_index(freq, gamma=theta[0], thermal_time_constant=theta[1])

    def residual(theta):
        return whiten @ (m - model(theta))

    gamma0 = float(np.clip(np.max(m), 1.0 + 1e-3, 3.0))
    taus = np.logspace(-3, 3, 121)
    tau0 = float(taus[int(np.argmin([np.sum(residual(np.array([gamma0, t])) ** 2) for t in taus]))])
    lower, upper = np.array([1.0, 1e-6]), np.array([5.0, 1e6])
    from scipy.optimize import least_squares  # here: scipy.optimize is a second of a fit's start

    result = least_squares(residual, np.array([gamma0, tau0]), jac="3-point", bounds=(lower, upper),
                           x_scale=np.array([1.0, tau0]), xtol=1e-12, ftol=1e-12, gtol=1e-12)
    theta, cost, J = result.x, float(result.cost), result.jac
    H = J.T @ J
    report = SolverReport(
        method="scipy.optimize.least_squares (trust region reflective, 3-point Jacobian)", iterations=int(result.njev or 0),
        evaluations=int(result.nfev), converged=bool(result.success), message=str(result.message), cost=cost,
        gradient_cosine=gradient_cosine(J.T @ result.fun, H, cost, np.ones(2, dtype=bool)),
    )
    norm = 1.0 / np.sqrt(np.maximum(np.diag(H), 1e-300))
    s = np.linalg.svd(H * norm[:, None] * norm[None, :], compute_uv=False)
    ratio = float(np.sqrt(s[-1] / s[0])) if s[0] > 0 else 0.0
    at_bound = result.active_mask != 0
    identifiable = ratio > RANK_RATIO and not at_bound.any()
    cov = np.linalg.inv(H) if identifiable else np.full((2, 2), np.nan)
    chi2, dof = 2.0 * cost, m.size - 2
    estimates = []
    for j, (name, symbol, unit) in enumerate((("gamma", "gamma", "1"), ("tau", "tau", "s"))):
        se = float(np.sqrt(cov[j, j])) if identifiable else None
        note = ("" if identifiable else
                ("at its bound: no standard error" if at_bound[j] else
                 "not identifiable from these frequencies (rank-deficient Jacobian): no standard error"))
        estimates.append(Estimate(
            name=name, symbol=symbol, unit=unit, value=float(theta[j]), stderr=se,
            ci95=None if se is None else (float(theta[j] - Z95 * se), float(theta[j] + Z95 * se)),
            at_bound=bool(at_bound[j]), initial=float((gamma0, tau0)[j]), vary=True,
            labels=(("law", "polytropic_index"),), source="law fitted to the m per condition (GLS)", note=note,
        ))
    grid = np.logspace(np.log10(f.min() / 3), np.log10(f.max() * 3), 61)
    curve, band = model(theta, grid), None
    if identifiable:
        Jg = np.empty((grid.size, 2))
        for j in range(2):
            h = STEP * abs(theta[j])
            up, down = theta.copy(), theta.copy()
            up[j] += h
            down[j] -= h
            Jg[:, j] = (model(up, grid) - model(down, grid)) / (2 * h)
        band = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", Jg, cov, Jg), 0.0))
    out |= {
        "parameters": ["gamma", "tau"],
        "estimates": estimates,
        "covariance": None if not identifiable else [[float(v) for v in row] for row in cov],
        "correlation": None if not identifiable else rounded(cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1])),
        "chi2": rounded(chi2), "dof": int(dof),
        "p_value": rounded(float(_special.chdtrc(dof, chi2))) if dof > 0 else None,
        "singular_value_ratio": rounded(ratio),
        "solver": report.to_dict(),
        "curve": {"frequency_Hz": rounded_list(grid), "m": rounded_list(curve, 8),
                  "stderr": None if band is None else rounded_list(band)},
        "text": "generalised least squares on the m per condition with their covariance from the spring fit "
                "(correlated through the shared gas volume); 95 % intervals from the normal quantile, the m's "
                "covariance being known; chi2 tests the law",
    }
    return out


def spring_section(fit, *, law: dict | None = None, loop_points: int = 360) -> dict:
    """fit.json's ``spring`` section (see :mod:`isu_bench.identify.fitfile`); ``law`` from :func:`polytropic_law` when given."""
    summary = SpringSummary(fit, loop_points=loop_points)
    law = polytropic_law(fit) if law is None else law
    law_dict = {k: v for k, v in law.items() if k != "estimates"}
    return {
        "unit": summary.unit_section(),
        "conditions": summary.conditions(),
        "table": summary.table(),
        "law": law_dict,
        "statistics": summary.statistics(),
        "correlation": fit.solution.correlation_dict(),
        "identifiability": fit.solution.identifiability_dict(),
        "solver": fit.solution.report.to_dict(),
        "runs": summary.runs(),
        "curves": summary.curves(),
        "loops": summary.loops(),
        "notes": list(fit.notes),
    }

