"""Whether a fit can be vouched for: the gates every damper fit passes before it is reported.

- **R^2 below 0** (the model explains less than the signal's mean does): refused, exit 2. The
  usual causes are named: a sign convention (``--flip``), a column mapping or unit, a spring
  taken out that the bench does not have (``--spring``).
- **R^2 below 0.9 or NRMSE above 10 %**: reported with a warning, on stderr, in fit.json and as
  a red tile in the report, naming a better model where one was fitted.
- **A parameter beyond 10^6 times its start value**: a failed fit (the solver ran off along a
  direction the data do not hold), refused, naming the parameter.
- **The peak force of each file**, the number a dyno sheet quotes: the model's force at each
  file's peak velocity in compression and rebound (:func:`isu_bench.identify.characterize.cycle_peaks`,
  the same reading of the model's force as of the load cell's) more than
  :data:`PEAK_TOLERANCE` from the measured one is a warning naming the file. The check holds
  only where a file has data: beyond the fastest file's peak velocity the model extrapolates
  and nothing checks it.
- A solver that did not converge, parameters at a bound, a rank-deficient Jacobian, correlations
  above 0.9: warnings (:func:`solver_warnings`, :func:`identifiability_warnings`), but for the
  pairs the model makes correlated by its nature (the seal friction's preload and pressure
  coefficient), which are a note.
"""

from __future__ import annotations

import math

import numpy as np

from isu_bench.identify.characterize import DIRECTIONS, cycle_peaks
from isu_bench.identify.errors import IdentifyError

R2_REFUSED = 0.0
R2_WARNING = 0.9
NRMSE_WARNING = 10.0  # %
RUNAWAY = 1e6  # an estimate this many times its start value is a failed fit
PEAK_TOLERANCE = 0.05  # the model's peak force within 5 % of the measured one, per file and direction


class AdequacyError(IdentifyError):
    """A fit the tool cannot vouch for: worse than a constant, or parameters run away."""


def check_refusals(model: str, adequacy: dict, solution) -> None:
    """Refuse a fit worse than a constant or with a parameter run away (see the module notes).

    A parameter's reference is its start value, or its typical magnitude where the start is
    nearer 0 than that (a coefficient started at a bound's edge).
    """
    r2 = adequacy.get("r2")
    if r2 is None or not math.isfinite(r2) or r2 < R2_REFUSED:
        shown = "not a number" if r2 is None or not math.isfinite(r2) else f"{r2:.4g}"
        raise AdequacyError(
            f"the {model} model explains less than a constant (R^2 = {shown}): check the signs (--flip), the column "
            f"mapping and units (--column), and --spring (a gas spring taken out that the bench does not have)"
        )
    for spec, e in zip(solution.specs, solution.estimates):
        start = abs(e.initial) if math.isfinite(e.initial) else 0.0
        scale = max(start, abs(spec.scale), 1e-300)
        if e.vary and abs(e.value) > RUNAWAY * scale:
            raise AdequacyError(
                f"the {model} fit failed: {e.name} = {e.value:.3g} {e.unit} is more than {RUNAWAY:.0e} times its start "
                f"value {scale:.3g}, a direction the data do not hold; check the stroke's zero (--stroke-zero), the "
                f"column units and the model (--model)"
            )


def adequacy_warnings(model: str, adequacy: dict, better: dict | None = None) -> list[str]:
    """Warnings for a fit below the gates (see the module notes); ``better``: a model that does better."""
    r2, nrmse = adequacy.get("r2"), adequacy.get("nrmse_pct")
    low = []
    if r2 is not None and r2 < R2_WARNING:
        low.append(f"R^2 = {r2:.4g} < {R2_WARNING:g}")
    if nrmse is not None and nrmse > NRMSE_WARNING:
        low.append(f"NRMSE = {nrmse:.3g} % > {NRMSE_WARNING:g} %")
    if not low:
        return []
    text = f"the {model} model describes these data poorly ({', '.join(low)})"
    if better is not None:
        text += (f"; the {better['name']} model does better (R^2 = {better['r2']:.4g}, NRMSE = {better['nrmse_pct']:.3g} %): "
                 f"--model {better['name']}")
    return [text]


def peak_check(series) -> list[dict]:
    """The model's force against the measured one at each file's peak velocities (see the module notes).

    ``series``: per record, ``(record, measured, modelled)``, the force the model was fitted to
    and the model's (NaN where the record's samples were not fitted), per sample.
    """
    rows = []
    for record, measured, modelled in series:
        per = cycle_peaks(record.data["time"], record.data["stroke"], record.speed.values,
                          np.vstack([measured, modelled]), record.cycles)  # both at the same half-cycles
        for direction in DIRECTIONS:
            speeds, forces, _ = per[direction]
            if not speeds:
                continue
            F_seen, F_model = (float(f) for f in np.mean(forces, axis=0))
            sign = 1.0 if direction == "compression" else -1.0
            rows.append({"file": record.path.name, "direction": direction,
                         "velocity_m_s": round(sign * float(np.mean(speeds)), 6),
                         "measured_N": round(F_seen, 3), "model_N": round(F_model, 3),
                         "deviation_pct": round(100 * (F_model - F_seen) / abs(F_seen), 3) if F_seen else None})
    return rows


def peak_warnings(model: str, rows) -> list[str]:
    far = [r for r in rows if r["deviation_pct"] is not None and abs(r["deviation_pct"]) > 100 * PEAK_TOLERANCE]
    if not far:
        return []
    worst = max(far, key=lambda r: abs(r["deviation_pct"]))
    return [f"the {model} model misses the peak force of {len(far)} file and direction pair(s) by more than "
            f"{PEAK_TOLERANCE:.0%}: worst {worst['file']} in {worst['direction']} at {worst['velocity_m_s']:.3g} m/s, "
            f"model {worst['model_N']:.5g} N against {worst['measured_N']:.5g} N measured "
            f"({worst['deviation_pct']:+.1f} %): " + _listed(f"{r['file']} {r['direction']}" for r in far)]


SHOWN = 6  # names listed in one warning before "and N more"


def _listed(items) -> str:
    items = list(items)
    more = f" and {len(items) - SHOWN} more" if len(items) > SHOWN else ""
    return ", ".join(items[:SHOWN]) + more


def solver_warnings(what: str, solution) -> list[str]:
    out = []
    if not solution.report.converged:
        out.append(f"{what} fit: the solver did not converge ({solution.report.message})")
    bound = [e for e in solution.estimates if e.at_bound]
    if len(bound) == 1:
        e = bound[0]
        out.append(f"{what} fit: {e.name} = {e.value:.6g} {e.unit} sits at its bound; it has no standard error")
    elif bound:
        out.append(f"{what} fit: {len(bound)} parameters sit at a bound and have no standard error: "
                   + _listed(f"{e.name} = {e.value:.4g} {e.unit}" for e in bound))
    return out


EXPECTED_PAIRS = (frozenset({"F_c", "mu_p"}),)  # the seal friction's preload and load: both follow the pressure


def _expected(solution, pair) -> bool:
    symbol = {e.name: e.symbol for e in solution.estimates}
    return frozenset({symbol.get(pair["a"]), symbol.get(pair["b"])}) in EXPECTED_PAIRS


def identifiability_warnings(what: str, solution) -> list[str]:
    """A rank-deficient Jacobian, and correlations above 0.9 but the :data:`EXPECTED_PAIRS` (:func:`correlation_notes`)."""
    out = []
    ident = solution.identifiability_dict()
    if ident["rank_deficient"]:
        out.append(
            f"{what} fit: the Jacobian is rank deficient (singular-value ratio {ident['singular_value_ratio']:.2e}); "
            f"not identifiable from these data: {', '.join(ident['unidentifiable'])}"
        )
    flagged = [p for p in solution.correlation_dict()["flagged"] if not _expected(solution, p)]
    if len(flagged) <= 3:
        for pair in flagged:
            out.append(f"{what} fit: {pair['a']} and {pair['b']} are correlated (rho = {pair['rho']:+.3f}, |rho| > 0.9)")
    else:
        out.append(f"{what} fit: {len(flagged)} pairs of parameters are correlated with |rho| > 0.9 (fit.json's "
                   f"correlation lists them): " + _listed(f"{p['a']} and {p['b']} ({p['rho']:+.3f})" for p in flagged))
    return out


def correlation_notes(what: str, solution) -> list[str]:
    """The correlations the model makes by its nature (:data:`EXPECTED_PAIRS`): a note, their standard errors hold them."""
    pairs = [p for p in solution.correlation_dict()["flagged"] if _expected(solution, p)]
    if not pairs:
        return []
    return [f"{what} fit: the seal friction's preload and pressure coefficient trade off ("
            + _listed(f"{p['a']} and {p['b']}, rho = {p['rho']:+.3f}" for p in pairs)
            + "): both follow the gas pressure; their standard errors and intervals account for it"]
